"""Benchmark: demon updates per second of the tabular Horde: plain loop, numpy rounds and numba, side by side.

The three do the same work (Algorithm 1, lines 6-10): the same history (uvfa.data.experience.random_walk
on four_rooms), the same training goals (uvfa.learn.horde.split_goals) and the same update draws
(uvfa.learn.horde.draw_updates), seeded as the horde stage seeds them.

    uvfa.learn.horde.train_horde_loop   the straightforward version: one Python iteration per update
    train_horde_rounds (below)          the earlier train_horde: one numpy round per position in each goal's draws
    uvfa.learn.horde.train_horde        the loop compiled with numba (cache=True), today's

The loop's cost per update does not depend on how many updates it runs, so it runs on a prefix of the
draws, ``--loop-updates`` (default 200,000), and is reported per update; the others run the full
``--updates`` (default 1,000,000, as horde.updates in params.yaml). On that prefix both other results
must equal the loop's exactly (np.array_equal). "drawing the updates" times draw_updates for all the
updates (the stage draws them once before training).

Timings are the best of ``--repeats`` runs (wall clock, time.perf_counter), setup and the numba compile
excluded (the kernel is loaded before timing; cache=True keeps it on disk between runs). ``--sweep
0.25,0.5,0.9`` repeats the comparison at several training-goal fractions (``--goals-count 8,17,34,61`` by
number of demons).

Run from the repository root:  python benchmarks/horde.py [--sweep 0.25,0.5,0.9]
Exit status 1 when a result differs from the loop's.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from uvfa.core.goals import pseudo_discount, pseudo_reward, split_goals
from uvfa.data.experience import History, random_walk
from uvfa.envs.gridworld import grid_mdp, load_layout
from uvfa.learn.horde import CHUNK, draw_updates, train_horde, train_horde_loop
from uvfa.learn.td import q_learning_target


def train_horde_rounds(
    history: History,
    goals: np.ndarray,
    n_states: int,
    n_actions: int,
    lr: float,
    t_draws: np.ndarray,
    g_draws: np.ndarray,
    progress: bool | None = None,
) -> np.ndarray:
    """The earlier uvfa.learn.horde.train_horde (kept here to time against): one demon per goal, goal-parallel.

    Demons never read each other's values, so updates of different goals commute: one numpy round per position
    in each goal's own sequence of draws gives exactly the sequential loop's result.

    goals: (G,) training goal states; t_draws, g_draws: (b2,) transition and goal-index draws.
    Returns Q: (G, S, A), initialised to 0. Equal, entry for entry, to train_horde_loop.
    """
    s_all, a_all, sn_all = history.state, history.action, history.next_state
    disc_all, gstart_all = history.discount, history.state_discount
    q = np.zeros((len(goals), n_states, n_actions))
    rows = np.arange(len(goals))
    n = len(t_draws)
    with tqdm(
        total=n, desc="horde", unit="upd", disable=None if progress is None else not progress, mininterval=1.0
    ) as bar:
        for lo in range(0, n, CHUNK):
            t_c, g_c = t_draws[lo : lo + CHUNK], g_draws[lo : lo + CHUNK]
            # Lay the chunk's draws out as a (K, G) table: column g holds goal g's draws in order.
            order = np.argsort(g_c, kind="stable")
            counts = np.bincount(g_c, minlength=len(goals))
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            g_sorted = g_c[order]
            position = np.arange(len(g_c)) - starts[g_sorted]
            k_max = int(counts.max(initial=0))
            table = np.full((k_max, len(goals)), -1, dtype=np.int64)
            table[position, g_sorted] = t_c[order]
            active = table >= 0
            t_tab = np.where(active, table, 0)
            # Everything that does not depend on Q, computed for the whole table at once.
            s_tab, a_tab, sn_tab = s_all[t_tab], a_all[t_tab], sn_all[t_tab]
            goal_states = goals[None, :]
            r_tab = pseudo_reward(sn_tab, goal_states, gstart_all[t_tab])
            d_tab = pseudo_discount(sn_tab, goal_states, disc_all[t_tab])
            alpha_tab = np.where(active, lr, 0.0)
            for k in range(k_max):
                s, a, sn = s_tab[k], a_tab[k], sn_tab[k]
                target = q_learning_target(q[rows, sn], r_tab[k], d_tab[k], validate=k == 0)  # (G,), line 9
                old = q[rows, s, a]
                q[rows, s, a] = old + alpha_tab[k] * (target - old)
            bar.update(len(t_c))
    return q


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
    draw: Row  # drawing the updates (uvfa.learn.horde.draw_updates)
    loop: Row
    rounds: Row
    compiled: Row
    equal: bool  # the compiled and the numpy rounds' results on the loop's prefix equal the loop's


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
    state = rng.bit_generator.state
    draw_s, (t_draws, g_draws) = best_of(
        args.repeats, lambda: draw_updates(len(history), len(train), args.updates, rng)
    )
    rng.bit_generator.state = state  # the draws the stage would make
    t_draws, g_draws = draw_updates(len(history), len(train), args.updates, rng)
    n_loop = min(args.loop_updates, args.updates)
    t_pre, g_pre = t_draws[:n_loop], g_draws[:n_loop]
    train_horde(history, train, n_states, n_actions, args.lr, t_pre[:1], g_pre[:1], progress=False)  # load the kernel

    def run(fn, t, g):
        return lambda: fn(history, train, n_states, n_actions, args.lr, t, g, progress=False)

    loop_s, q_loop = best_of(
        args.repeats, lambda: train_horde_loop(history, train, n_states, n_actions, args.lr, t_pre, g_pre)
    )
    rounds_s, _ = best_of(args.repeats, run(train_horde_rounds, t_draws, g_draws))
    compiled_s, _ = best_of(args.repeats, run(train_horde, t_draws, g_draws))
    equal = all(np.array_equal(q_loop, run(fn, t_pre, g_pre)()) for fn in (train_horde, train_horde_rounds))
    return Comparison(
        fraction=fraction,
        n_goals=len(train),
        draw=Row("drawing the updates", args.updates, draw_s),
        loop=Row("plain loop (train_horde_loop)", n_loop, loop_s),
        rounds=Row("numpy rounds (earlier)", args.updates, rounds_s),
        compiled=Row("numba (train_horde)", args.updates, compiled_s),
        equal=equal,
    )


def print_comparison(c: Comparison) -> None:
    print(f"{'method':<30} {'updates':>11} {'seconds':>9} {'updates/s':>14} {'ns/update':>10} {'x loop':>8}")
    for row in (c.loop, c.rounds, c.compiled, c.draw):
        print(
            f"{row.name:<30} {row.updates:>11,} {row.seconds:>9.4f} {row.rate:>14,.0f} {1e9 / row.rate:>10.1f} "
            f"{row.rate / c.loop.rate:>7.1f}x"
        )
    print(
        f"numba and numpy rounds equal the loop on its {c.loop.updates:,}-update prefix (np.array_equal): "
        f"{'yes' if c.equal else 'NO'}"
    )


def print_sweep(rows: list[Comparison], updates: int) -> None:
    print(
        f"{'fraction':>8} {'goals':>5} {'loop upd/s':>12} {'rounds upd/s':>13} {'numba upd/s':>13} "
        f"{'rounds/loop':>11} {'numba/loop':>10} {'draw s':>8} {'equal':>5}"
    )
    for c in rows:
        print(
            f"{c.fraction:>8.2f} {c.n_goals:>5} {c.loop.rate:>12,.0f} {c.rounds.rate:>13,.0f} {c.compiled.rate:>13,.0f} "
            f"{c.rounds.rate / c.loop.rate:>10.1f}x {c.compiled.rate / c.loop.rate:>9.1f}x {c.draw.seconds:>8.4f} "
            f"{'yes' if c.equal else 'NO':>5}"
        )
    print(f"(rounds and numba on {updates:,} updates, the loop on the first {rows[0].loop.updates:,})")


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
        print("error: train_horde or the numpy rounds differ from train_horde_loop on the same draws", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
