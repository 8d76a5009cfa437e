"""Benchmark: demon updates per second of the vectorised Horde against the per-update Python loop.

Both functions do the same work (Algorithm 1, lines 6-10): the same history (uvfa.data.experience.random_walk
on four_rooms), the same training goals (uvfa.learn.horde.split_goals) and the same update draws
(uvfa.learn.horde.draw_updates), seeded as the horde stage seeds them.

    uvfa.learn.horde.train_horde        goal-parallel: one numpy round per position in each goal's draws
    uvfa.learn.horde.train_horde_loop   one Python iteration per update

Choice of work sizes: the loop's cost per update does not depend on how many updates it runs (each
iteration touches one (goal, state, action) entry), so it runs on a prefix of the draws,
``--loop-updates`` (default 200,000, ~1-2 s), and is reported per update; the vectorised version
runs the full ``--updates`` (default 1,000,000, as horde.updates in params.yaml). For a like-for-like
row the vectorised version also runs that same prefix, and its result on the prefix must equal the
loop's exactly (np.array_equal): the two are the same computation, in a different order of
commuting updates. Pass ``--loop-updates`` equal to ``--updates`` to time the loop on all of it.

Timings are the best of ``--repeats`` runs (wall clock, time.perf_counter), setup excluded. The
vectorised version's rate grows with the number of demons (each numpy round updates every goal
at once, and there are about updates / goals rounds); the loop's does not. ``--sweep 0.25,0.5,0.9``
repeats the comparison at several training-goal fractions to show this (``--goals-count 8,17,34,61``
does the same by number of demons).

Run from the repository root:  python benchmarks/horde.py [--sweep 0.25,0.5,0.9]
Exit status 1 when a result differs between the two versions.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from dataclasses import dataclass

import numpy as np

from uvfa.data.experience import History, random_walk
from uvfa.envs.gridworld import grid_mdp, load_layout
from uvfa.learn.horde import draw_updates, split_goals, train_horde, train_horde_loop


@dataclass
class Row:
    name: str
    updates: int
    seconds: float

    @property
    def rate(self) -> float:
        return self.updates / self.seconds


@dataclass
class Comparison:
    fraction: float
    n_goals: int
    loop: Row
    vec_prefix: Row
    vec_full: Row
    equal: bool


def best_of(repeats: int, fn) -> tuple[float, np.ndarray]:
    """The shortest wall time of ``repeats`` calls of ``fn`` and the last result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def compare(history: History, n_states: int, n_actions: int, fraction: float, args: argparse.Namespace) -> Comparison:
    rng = np.random.default_rng(args.seed)  # as the horde stage: one generator for the split and the draws
    train, _ = split_goals(n_states, fraction, rng)
    t_draws, g_draws = draw_updates(len(history), len(train), args.updates, rng)
    n_loop = min(args.loop_updates, args.updates)
    t_pre, g_pre = t_draws[:n_loop], g_draws[:n_loop]

    def vec(t, g):
        return lambda: train_horde(history, train, n_states, n_actions, args.lr, t, g, progress=False)

    loop_s, q_loop = best_of(
        args.repeats, lambda: train_horde_loop(history, train, n_states, n_actions, args.lr, t_pre, g_pre)
    )
    pre_s, q_pre = best_of(args.repeats, vec(t_pre, g_pre))
    if n_loop == args.updates:
        full_s = pre_s
    else:
        full_s, _ = best_of(args.repeats, vec(t_draws, g_draws))
    return Comparison(
        fraction=fraction,
        n_goals=len(train),
        loop=Row("loop (train_horde_loop)", n_loop, loop_s),
        vec_prefix=Row("vectorised, same prefix", n_loop, pre_s),
        vec_full=Row("vectorised (train_horde)", args.updates, full_s),
        equal=bool(np.array_equal(q_loop, q_pre)),
    )


def print_comparison(c: Comparison) -> None:
    print(f"{'method':<26} {'updates':>11} {'seconds':>9} {'updates/s':>12} {'us/update':>10}")
    rows = (c.loop, c.vec_full) if c.loop.updates == c.vec_full.updates else (c.loop, c.vec_prefix, c.vec_full)
    for row in rows:
        print(f"{row.name:<26} {row.updates:>11,} {row.seconds:>9.3f} {row.rate:>12,.0f} {1e6 / row.rate:>10.3f}")
    print(f"equal on the common {c.loop.updates:,}-update prefix (np.array_equal): {'yes' if c.equal else 'NO'}")
    print(
        f"ratio of updates/s, vectorised / loop: {c.vec_full.rate / c.loop.rate:.1f}x "
        f"({c.vec_prefix.rate / c.loop.rate:.1f}x on the same prefix)"
    )


def print_sweep(rows: list[Comparison], updates: int) -> None:
    print(
        f"{'fraction':>8} {'goals':>5} {'loop upd/s':>12} {'vec upd/s':>12} {'ratio':>7} {'ratio prefix':>12} {'equal':>5}"
    )
    for c in rows:
        print(
            f"{c.fraction:>8.2f} {c.n_goals:>5} {c.loop.rate:>12,.0f} {c.vec_full.rate:>12,.0f} "
            f"{c.vec_full.rate / c.loop.rate:>6.1f}x {c.vec_prefix.rate / c.loop.rate:>11.1f}x {'yes' if c.equal else 'NO':>5}"
        )
    print(
        f"(vectorised on {updates:,} updates, loop on the first {rows[0].loop.updates:,}; "
        "'ratio prefix': both on that prefix)"
    )


def fractions(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated fractions, got {text!r}") from None
    if not values or not all(0 < v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"fractions must lie in (0, 1), got {text!r}")
    return values


def counts(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated goal counts, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError(f"expected comma-separated goal counts, got {text!r}")
    return values


def positive_int(text: str) -> int:
    value = int(text.replace("_", ""))
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--updates",
        type=positive_int,
        default=1_000_000,
        help="demon updates b2 of the vectorised run (default 1,000,000)",
    )
    p.add_argument(
        "--loop-updates",
        type=positive_int,
        default=200_000,
        help="updates of the loop: a prefix of the same draws (default 200,000; at most --updates)",
    )
    p.add_argument(
        "--goals", type=float, default=0.5, help="training-goal fraction, as horde.train_goal_fraction (default 0.5)"
    )
    sweep = p.add_mutually_exclusive_group()
    sweep.add_argument(
        "--sweep",
        type=fractions,
        default=None,
        metavar="F1,F2,...",
        help="compare at each of these training-goal fractions instead (e.g. 0.25,0.5,0.9)",
    )
    sweep.add_argument(
        "--goals-count",
        type=counts,
        default=None,
        metavar="N1,N2,...",
        help="compare at each of these numbers of training goals (demons) instead (e.g. 8,17,34,61)",
    )
    p.add_argument("--steps", type=positive_int, default=20_000, help="transitions b1 in the history (default 20,000)")
    p.add_argument("--episode-length", type=positive_int, default=100)
    p.add_argument("--gamma", type=float, default=0.9)
    p.add_argument("--lr", type=float, default=0.5)
    p.add_argument("--repeats", type=positive_int, default=3, help="take the best of this many runs (default 3)")
    p.add_argument("--seed", type=int, default=1, help="seed of the goal split and the draws (default 1)")
    p.add_argument("--history-seed", type=int, default=0, help="seed of the random walk (default 0)")
    args = p.parse_args()
    if not 0 < args.goals < 1:
        p.error(f"--goals must lie in (0, 1), got {args.goals}")

    layout = load_layout("four_rooms")
    mdp = grid_mdp(layout, args.gamma)
    if args.goals_count is not None:
        bad = [n for n in args.goals_count if not 1 <= n <= mdp.n_states - 1]
        if bad:
            p.error(f"--goals-count: each count must lie in [1, {mdp.n_states - 1}], got {bad[0]}")
        args.sweep = [n / mdp.n_states for n in args.goals_count]  # split_goals rounds this back to n
    for f in args.sweep or [args.goals]:
        if not 1 <= round(f * mdp.n_states) <= mdp.n_states - 1:
            p.error(f"training-goal fraction {f} of {mdp.n_states} states leaves no training or no test goal")
    history = random_walk(mdp, layout, args.steps, args.episode_length, np.random.default_rng(args.history_seed))
    print(
        f"Horde benchmark: four_rooms ({mdp.n_states} states, {mdp.n_actions} actions), history of {len(history):,} "
        f"transitions, lr {args.lr}, best of {args.repeats}"
    )
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    if args.sweep is None:
        c = compare(history, mdp.n_states, mdp.n_actions, args.goals, args)
        print(f"{c.n_goals} training goals (fraction {args.goals})\n")
        print_comparison(c)
        results = [c]
    else:
        print()
        results = [compare(history, mdp.n_states, mdp.n_actions, f, args) for f in args.sweep]
        print_sweep(results, args.updates)
    if not all(c.equal for c in results):
        print("error: train_horde and train_horde_loop differ on the same draws", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
