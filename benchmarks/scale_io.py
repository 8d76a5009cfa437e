"""Benchmark: the two costs that grew with a 10^4-state world, each against its straightforward version.

1. Ground truth: ``uvfa.core.truth.value_iteration`` (compiled sweeps, uvfa.core.vi_kernel) against numpy's
   vectorised Jacobi iteration (uvfa.core.truth.value_iteration_numpy: the truth stage's code before session 9), on ``--goals`` goals of a
   rooms world (default layouts/rooms_32x32.txt); the results must be equal bit for bit.
2. Reading the MCAP log: ``uvfa.data.experience.read_mcap`` (messages cut out of each chunk) against the mcap
   reader's ``iter_messages`` (log-time order, the reader before session 9), on a random walk of ``--steps``
   transitions of that world, without pixels (as ``env.observations: false`` logs it); the states must be equal.

Wall clock (time.perf_counter), best of ``--repeats``, after one untimed call of each (numba's compile or cache
load, imports). Run from the repository root:  python benchmarks/scale_io.py [--steps 200000] [--goals 150]
Exit status 1 when a result differs.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))
import _common  # noqa: E402, F401  (the stages' kernel pins, before numpy's BLAS and numba load)

from uvfa.core.truth import value_iteration, value_iteration_numpy  # noqa: E402
from uvfa.data.experience import TOPIC, random_walk, read_mcap, write_mcap  # noqa: E402
from uvfa.envs.world import make_world  # noqa: E402


def iter_messages_states(path: Path) -> np.ndarray:
    """The straightforward read: the mcap reader's iter_messages (log-time order), each message's JSON decoded."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        payloads = [m.data for _, _, m in make_reader(stream).iter_messages(topics=[TOPIC])]
    records = json.loads(b"[" + b",".join(payloads) + b"]")
    return np.array([r["state"] for r in records], dtype=np.int64)


def best(fn, repeats: int) -> tuple[float, object]:
    out, times = fn(), []  # the untimed first call
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--layout", default="layouts/rooms_32x32.txt")
    p.add_argument("--goals", type=int, default=150)
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    world = make_world("file", str(ROOT / args.layout), 0.9)
    goals = np.linspace(0, world.n_states - 1, min(args.goals, world.n_states)).round().astype(np.int64)
    ok = True

    t_np, q_np = best(lambda: value_iteration_numpy(world.mdp, goals), args.repeats)
    t_nb, q_nb = best(lambda: value_iteration(world.mdp, goals), args.repeats)
    equal = np.array_equal(q_np, q_nb)
    ok &= equal
    print(f"value iteration, {len(goals)} goals x {world.n_states} states x {world.n_actions} actions:")
    print(f"  numpy Jacobi sweeps   {t_np:9.4f} s")
    print(
        f"  compiled sweeps       {t_nb:9.4f} s   {t_np / t_nb:6.1f}x   equal bit for bit: {'yes' if equal else 'NO'}"
    )

    history = random_walk(world.mdp, world, args.steps, 100, np.random.default_rng(0))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.mcap"
        t_write, _ = best(lambda: write_mcap(path, history, {"benchmark": "scale_io"}), 1)
        t_iter, s_iter = best(lambda: iter_messages_states(path), args.repeats)
        t_read, h = best(lambda: read_mcap(path), args.repeats)
    equal = np.array_equal(s_iter, h.state) and np.array_equal(h.state, history.state)
    ok &= equal
    print(f"MCAP log of {args.steps} transitions (no pixels), written in {t_write:.3f} s:")
    print(f"  iter_messages + JSON  {t_iter:9.4f} s")
    print(
        f"  read_mcap             {t_read:9.4f} s   {t_iter / t_read:6.1f}x   same states: {'yes' if equal else 'NO'}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
