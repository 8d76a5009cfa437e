"""A test hook that holds one experiment cell mid-run until it is killed (tests/test_cluster.py).

Python imports ``sitecustomize`` at start-up from the first folder of ``sys.path`` that has one; the test puts
this folder on ``PYTHONPATH`` with ``UVFA_TEST_HOLD_DIR`` set for the cell commands it sends to Ray. The first
``stages/cell.py`` process to start then

1. writes its pid to ``<hold dir>/held`` (by a hard link, so only one process wins and the file is never seen
   half-written),
2. writes a half-written ``--out`` file (a killed cell must leave none behind), and
3. waits for a signal: the test SIGKILLs the Ray worker above it, and the cell dies with its worker
   (``PR_SET_PDEATHSIG``, uvfa.cluster.cells).

Every later cell process (a retry) runs as usual. The test synchronises on the ``held`` file, not on a sleep.
Without ``UVFA_TEST_HOLD_DIR`` this module does nothing.
"""

import os
import signal
import sys

#: Seconds a held cell waits before it gives up (SIGALRM ends it), should the test never kill its worker.
HOLD_LIMIT_S = 180


def _hold(folder: str) -> None:
    argv = sys.orig_argv[1:]
    if not argv or not argv[0].replace(os.sep, "/").endswith("stages/cell.py"):
        return
    mine = os.path.join(folder, f"held.{os.getpid()}")
    with open(mine, "w") as f:
        f.write(str(os.getpid()))
    try:
        os.link(mine, os.path.join(folder, "held"))
    except FileExistsError:
        return  # another cell was held already: run as usual
    finally:
        os.unlink(mine)
    if "--out" in argv:
        out = argv[argv.index("--out") + 1]
        os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
        with open(out, "w") as f:
            f.write("half-written\n")
    signal.alarm(HOLD_LIMIT_S)
    while True:
        signal.pause()


if os.environ.get("UVFA_TEST_HOLD_DIR"):
    _hold(os.environ["UVFA_TEST_HOLD_DIR"])
