"""Benchmark: writing and reading an MCAP history of 10^5 transitions with pixel observations.

The issue (LavaWorld) asks that a log of 10^5 transitions with observations is written and read
back in under 10 seconds each. This writes what the generate stage writes (uvfa.data.experience.write_mcap
after with_observations: /transitions with both observations packed per message, and /observation
as foxglove.RawImage) for a random walk on the chosen LavaWorld, reads it back with read_mcap, and
checks that the observations survive exactly. Timings are wall clock (time.perf_counter), best of
``--repeats``; the random walk itself is not timed.

Run from the repository root:  python benchmarks/mcap_observations.py [--steps 100000] [--env three_rooms_7x7]
Exit status 1 when the round trip is not exact or a timing is over --limit seconds.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from uvfa.data.experience import random_walk, read_mcap, with_observations, write_mcap
from uvfa.envs.world import ENV_NAMES, make_world


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--env", default="three_rooms_7x7", choices=[n for n in ENV_NAMES if n not in ("file", "lava_file")])
    p.add_argument("--episode-length", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--limit", type=float, default=10.0, help="seconds allowed for each of write and read")
    args = p.parse_args()
    world = make_world(args.env, None, 0.9)
    history = random_walk(world.mdp, world, args.steps, args.episode_length, np.random.default_rng(0))
    history = with_observations(history, world.observations, world.channels)
    write_s, read_s = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "transitions.mcap"
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            write_mcap(path, history, {"stage": "benchmark"})
            write_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            back = read_mcap(path)
            read_s.append(time.perf_counter() - t0)
        size = path.stat().st_size
    exact = (
        np.array_equal(back.observation, history.observation)
        and np.array_equal(back.next_observation, history.next_observation)
        and np.array_equal(back.state, history.state)
    )
    obs_shape = "x".join(str(d) for d in world.observations.shape[1:])
    print(f"env {args.env}, {args.steps} transitions, observation {obs_shape}, {os.cpu_count()} CPUs")
    print(f"write_mcap: {min(write_s):.2f} s (best of {args.repeats}; all {', '.join(f'{x:.2f}' for x in write_s)})")
    print(f"read_mcap:  {min(read_s):.2f} s (best of {args.repeats}; all {', '.join(f'{x:.2f}' for x in read_s)})")
    print(f"file size:  {size / 1e6:.1f} MB; round trip exact: {exact}")
    ok = exact and min(write_s) < args.limit and min(read_s) < args.limit
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
