"""Run a stage script as its own process, forked from the test process (no fresh interpreter).

A stage's start-up is mostly imports (numpy, pandas, pyarrow, torch: 0.5 to 2 s on these machines, several
seconds under load); the test process has loaded them already. ``run_stage`` forks it, and the child runs the
script as ``__main__`` (``runpy``) with its own argv, working folder, environment and stdout/stderr, and exits
with the script's status: what a user sees from ``python stages/<name>.py ...`` (status, one ``error:`` line,
no traceback, files written), at the cost of a fork. An uncaught exception prints its traceback and exits 1,
as the interpreter does. Tests of the start-up itself (the kernel pins) still spawn a real interpreter.
"""

from __future__ import annotations

import os
import runpy
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

STAGES = Path(__file__).resolve().parents[1] / "stages"


def load_script(relpath: str):
    """A script of the repository (``scripts/params_doc.py``, ``benchmarks/noop_repro.py``, ...) as a module, not
    run as ``__main__``: its functions for a test to call."""
    import importlib.util

    path = STAGES.parent / relpath
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: What the stages import, loaded once here so that each fork starts with it (the whole point of forking).
PRELOAD = (
    "_common",  # first, as in a stage: it sets the kernel pins before numpy and torch load
    "numpy",
    "pandas",
    "pyarrow.parquet",
    "torch",
    "matplotlib.pyplot",
    "uvfa.core",
    "uvfa.envs",
    "uvfa.data",
    "uvfa.models",
    "uvfa.learn",
    "uvfa.plots.pipeline",
)
_preloaded = False


def preload() -> None:
    """Import PRELOAD into this process (once)."""
    global _preloaded
    if not _preloaded:
        import importlib

        sys.path.insert(0, str(STAGES))
        os.environ.setdefault("MPLBACKEND", "Agg")
        for name in PRELOAD:
            importlib.import_module(name)
        _preloaded = True


def run_stage(script: Path | str, args: list[str], cwd: Path, env: dict[str, str], timeout: float):
    """``subprocess.CompletedProcess`` of ``python <script> <args>`` run in a fork of this process."""
    script = str(script)
    preload()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: never returns into the test process
            code = 1
            try:
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                sys.stdout = open(1, "w", closefd=False, buffering=1)
                sys.stderr = open(2, "w", closefd=False, buffering=1)
                os.chdir(cwd)
                os.environ.clear()
                os.environ.update(env)
                sys.argv = [script, *args]
                sys.path.insert(0, str(Path(script).parent))
                try:
                    runpy.run_path(script, run_name="__main__")
                    code = 0
                except SystemExit as exc:
                    if exc.code is None or isinstance(exc.code, int):
                        code = exc.code or 0
                    else:
                        print(exc.code, file=sys.stderr)
                        code = 1
                except BaseException:
                    traceback.print_exc()
                    code = 1
            finally:
                try:
                    sys.stdout.flush()
                    sys.stderr.flush()
                finally:
                    os._exit(code)
        deadline = time.monotonic() + timeout
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                os.kill(pid, 9)
                os.waitpid(pid, 0)
                raise subprocess.TimeoutExpired([script, *args], timeout)
            time.sleep(0.005)
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(
            [script, *args], os.waitstatus_to_exitcode(status), out.read().decode(), err.read().decode()
        )
