"""A Horde of tabular Q-learning demons, one per training goal, learned off-policy (Algorithm 1, lines 6-10).

Each update picks a random transition t of the history and a random training goal g
(lines 7-8) and moves Q_g(s_t, a_t) toward the Q-learning target (line 9)

    R_g(s_t, a_t, s_{t+1}) + gamma_g(s_{t+1}) max_a' Q_g(s_{t+1}, a')

with the pseudo-reward and pseudo-discount of section 4 (:func:`uvfa.learn.td.q_learning_target`,
the target of every TD learner here). :func:`train_horde` is that sequential loop compiled with
numba (``cache=True``: the compiled kernel is kept on disk, so a stage pays the compile once), each
goal's updates in the order drawn (goal by goal: demons share nothing, so updates of different goals
commute); it does the plain loop's arithmetic in the same order (float64, no fast-math, so no
reassociation and no fused multiply-add), and its result equals
:func:`train_horde_loop`'s, the straightforward Python loop, entry for entry (np.array_equal:
tests/test_horde.py). benchmarks/horde.py times both beside the earlier goal-parallel numpy rounds.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from tqdm import tqdm

from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.data.experience import History
from uvfa.learn.td import q_learning_target

#: Draws per call of the compiled kernel of train_horde_given (one curve point each; the progress bar moves between
#: calls); memory does not grow with b2.
CHUNK = 1 << 20
#: Draws per call of train_horde's kernel: a block's draws and their goal-sorted order (about 1.5 MB) stay in the L2
#: cache between the kernel's passes over them (benchmarks/horde.py: about 1.1x over blocks of 2^20).
BLOCK = 1 << 16


def draw_updates(
    n_transitions: int, n_goals: int, updates: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Lines 7-8 for every update at once: (b2,) transition indices and (b2,) goal indices (into G_T)."""
    return rng.integers(n_transitions, size=updates), rng.integers(n_goals, size=updates)


def goal_shards(n_goals: int, shards: int) -> list[np.ndarray]:
    """The sharding rule of a tabular Horde: the goal indices 0..G-1 in ``shards`` contiguous blocks of near-equal
    size (np.array_split), each (G_k,) int64; a demon's updates touch only its own table, so each block trains
    apart and the blocks concatenated in order are the whole Horde (uvfa.cluster.horde runs them on Ray)."""
    if isinstance(n_goals, bool) or not isinstance(n_goals, (int, np.integer)) or n_goals < 1:
        raise ValueError(f"n_goals must be an integer >= 1, got {n_goals!r}")
    if isinstance(shards, bool) or not isinstance(shards, (int, np.integer)) or not 1 <= shards <= n_goals:
        raise ValueError(f"shards must be an integer in [1, {n_goals}] (one goal at least per shard), got {shards!r}")
    return [block.astype(np.int64) for block in np.array_split(np.arange(n_goals), int(shards))]


def shard_draws(t_draws: np.ndarray, g_draws: np.ndarray, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One shard's part of lines 7-8: the (transition, goal) draws whose goal lies in ``block`` (a contiguous
    (G_k,) block of :func:`goal_shards`), in the order drawn, with the goal renumbered 0..G_k-1 into the block."""
    block = np.asarray(block, dtype=np.int64)
    if block.ndim != 1 or len(block) == 0 or np.any(np.diff(block) != 1):
        raise ValueError(f"block must be a non-empty contiguous (G_k,) range of goal indices, got {block!r}")
    g_draws = np.asarray(g_draws)
    keep = (g_draws >= block[0]) & (g_draws <= block[-1])
    return np.asarray(t_draws)[keep], g_draws[keep] - block[0]


def _targets_inputs(history: History, goals: np.ndarray):
    return history.state, history.action, history.next_state, history.discount, history.state_discount


def _horde_updates(q, goals, sa_all, sn_all, gn_all, disc_all, gstart_all, lr, t_draws, g_draws):
    """Lines 7-10 for the draws, in place on q (G, S, A), with the plain loop's arithmetic (compiled by
    :func:`_compiled`). sa_all: (T,) s_t * A + a_t, the flat index of Q_g(s_t, a_t); gn_all: (T,) achieved(s_{t+1})
    (History.next_achieved).

    The draws are taken goal by goal, each goal's in the order drawn: an update of goal g reads and writes Q_g only,
    so updates of different goals commute and this order gives the sequential loop's result entry for entry; it
    keeps one demon's table (S x A floats) in the L1 cache while its updates run. The goals' draws are grouped by a
    stable counting sort, O(b2). Returns -1, or before any update 0 if a t_draws entry is outside [0, T), 1 if a
    g_draws entry is outside [0, G) (the range check of the draws, done in the sort's passes over them).
    """
    n_goals, n_states, n_actions = q.shape
    starts = np.zeros(n_goals + 1, dtype=np.int64)
    for i in range(g_draws.shape[0]):
        if g_draws[i] < 0 or g_draws[i] >= n_goals:
            return 1
        if t_draws[i] < 0 or t_draws[i] >= sn_all.shape[0]:
            return 0
        starts[g_draws[i] + 1] += 1
    for gi in range(n_goals):
        starts[gi + 1] += starts[gi]
    order = np.empty(t_draws.shape[0], dtype=np.int64)  # the draws' transitions, goal by goal, each in draw order
    fill = starts[:-1].copy()
    for i in range(t_draws.shape[0]):
        gi = g_draws[i]
        order[fill[gi]] = t_draws[i]
        fill[gi] += 1
    flat = q.reshape(n_goals, n_states * n_actions)
    for gi in range(n_goals):
        goal, q_g = goals[gi], flat[gi]
        for j in range(starts[gi], starts[gi + 1]):
            t = order[j]
            sn = sn_all[t]
            if gn_all[t] == goal:  # section 4: R_g = 1 on entering g (from a state of gamma_ext != 0), gamma_g(g) = 0
                reward = 1.0 if gstart_all[t] != 0 else 0.0
                discount = 0.0
            else:
                reward = 0.0
                discount = disc_all[t]
            row = sn * n_actions
            best = q_g[row]
            for b in range(1, n_actions):
                if q_g[row + b] > best:
                    best = q_g[row + b]
            target = reward + discount * best  # line 9 (uvfa.learn.td.q_learning_target)
            k = sa_all[t]
            old = q_g[k]
            q_g[k] = old + lr * (target - old)
    return -1


@functools.cache
def _compiled(fn):
    """``fn`` compiled by numba (imported on first use: stages that train no Horde do not pay its import)."""
    import numba

    from uvfa.core import jit_cache  # noqa: F401  (numba's cache locator, named by NUMBA_CACHE_LOCATOR_CLASSES)

    return numba.njit(cache=True, nogil=True)(fn)


def _check_horde_inputs(history: History, goals, n_states: int, n_actions: int, lr, t_draws, g_draws):
    """Index arrays as the kernel reads them (int64, in range: it does not check bounds), or a ValueError; the draws'
    range is checked by the kernel itself (:func:`_horde_updates`), in its passes over them."""
    if not isinstance(history, History):
        raise ValueError(f"history must be a History, got {type(history).__name__}")
    if isinstance(lr, bool) or not isinstance(lr, (int, float, np.floating)) or not math.isfinite(lr):
        raise ValueError(f"lr must be a finite number, got {lr!r}")
    goals, t_draws, g_draws = (np.ascontiguousarray(x, dtype=np.int64) for x in (goals, t_draws, g_draws))
    if goals.ndim != 1 or t_draws.ndim != 1 or t_draws.shape != g_draws.shape:
        raise ValueError(
            f"goals must be (G,) and t_draws, g_draws (b2,) each, got shapes {goals.shape}, {t_draws.shape}, "
            f"{g_draws.shape}"
        )
    arrays = {"state": history.state, "next_state": history.next_state, "action": history.action}
    limits = {"goals": (goals, n_states)}
    limits.update(
        {f"history.{k}": (np.asarray(v), n_actions if k == "action" else n_states) for k, v in arrays.items()}
    )
    _check_ranges(limits)
    return goals, t_draws, g_draws


def _check_ranges(limits: dict) -> None:
    """ValueError unless every index array lies in [0, n): limits maps a name to (array, n). The kernels read
    indices unchecked."""
    for name, (x, n) in limits.items():
        if x.size and (x.min() < 0 or x.max() >= n):
            raise ValueError(f"{name} must lie in [0, {n}), got range [{x.min()}, {x.max()}]")


def train_horde(
    history: History,
    goals: np.ndarray,
    n_states: int,
    n_actions: int,
    lr: float,
    t_draws: np.ndarray,
    g_draws: np.ndarray,
    progress: bool | None = None,
) -> np.ndarray:
    """Train one tabular demon per goal on the given draws, in the order drawn (compiled).

    goals: (G,) training goals (goal indices, compared with history.next_achieved; states where goals are states);
    t_draws, g_draws: (b2,) transition and goal-index draws.
    Returns Q: (G, S, A), initialised to 0. Equal, entry for entry, to :func:`train_horde_loop`.
    """
    goals, t_draws, g_draws = _check_horde_inputs(history, goals, n_states, n_actions, lr, t_draws, g_draws)
    s_all, a_all, sn_all, disc_all, gstart_all = (
        np.ascontiguousarray(x, dtype=dt)
        for x, dt in zip(_targets_inputs(history, goals), (np.int64, np.int64, np.int64, np.float64, np.float64))
    )
    gn_all = np.ascontiguousarray(history.next_achieved, dtype=np.int64)
    q = np.zeros((len(goals), n_states, n_actions))
    sa_all = s_all * n_actions + a_all
    n = len(t_draws)
    with tqdm(
        total=n, desc="horde", unit="upd", disable=None if progress is None else not progress, mininterval=1.0
    ) as bar:
        for lo in range(0, n, BLOCK):
            hi = min(lo + BLOCK, n)
            bad = _compiled(_horde_updates)(
                q, goals, sa_all, sn_all, gn_all, disc_all, gstart_all, float(lr), t_draws[lo:hi], g_draws[lo:hi]
            )
            if bad >= 0:
                _check_ranges({"t_draws": (t_draws, len(history)), "g_draws": (g_draws, len(goals))})
            bar.update(hi - lo)
    return q


def train_horde_loop(
    history: History,
    goals: np.ndarray,
    n_states: int,
    n_actions: int,
    lr: float,
    t_draws: np.ndarray,
    g_draws: np.ndarray,
) -> np.ndarray:
    """The straightforward version of lines 6-10: one Python iteration per update. Returns (G, S, A)."""
    s_all, a_all, sn_all, disc_all, gstart_all = _targets_inputs(history, goals)
    gn_draws, goal_draws = np.asarray(history.next_achieved)[t_draws], goals[g_draws]
    reward = pseudo_reward(gn_draws, goal_draws, gstart_all[t_draws])  # (b2,) r_g of each update
    discount = pseudo_discount(gn_draws, goal_draws, disc_all[t_draws])  # (b2,) gamma_g(s_{t+1})
    q = np.zeros((len(goals), n_states, n_actions))
    for i, (t, gi) in enumerate(zip(t_draws.tolist(), g_draws.tolist())):
        s, a, sn = s_all[t], a_all[t], sn_all[t]
        target = q_learning_target(q[gi, sn], reward[i], discount[i], validate=i == 0)  # line 9
        old = q[gi, s, a]
        q[gi, s, a] = old + lr * (target - old)
    return q


# ---------------------------------------------------------------------------------------------
# Demons of goals that are not states: pseudo-rewards and pseudo-discounts given as data
# ---------------------------------------------------------------------------------------------


def _given_updates(q, s_all, a_all, sn_all, reward, discount, valid, lr, t_draws):
    """Lines 7-10 for each drawn transition in order, every demon g in turn (in place on q (G, S, A)), with r_g and
    gamma_g(s_{t+1}) read from (T, G) arrays; a demon whose ``valid[t, g]`` is False is not updated. Returns the sum
    of squared TD errors of the updates made and their count (compiled by :func:`_compiled`)."""
    n_goals, n_actions = q.shape[0], q.shape[2]
    sq, made = 0.0, 0
    for i in range(t_draws.shape[0]):
        t = t_draws[i]
        s, a, sn = s_all[t], a_all[t], sn_all[t]
        for gi in range(n_goals):
            if not valid[t, gi]:
                continue
            best = q[gi, sn, 0]
            for b in range(1, n_actions):
                if q[gi, sn, b] > best:
                    best = q[gi, sn, b]
            target = reward[t, gi] + discount[t, gi] * best  # line 9 (uvfa.learn.td.q_learning_target)
            old = q[gi, s, a]
            q[gi, s, a] = old + lr * (target - old)
            sq += (target - old) * (target - old)
            made += 1
    return sq, made


def train_horde_given(
    state: np.ndarray,
    action: np.ndarray,
    next_state: np.ndarray,
    reward: np.ndarray,
    discount: np.ndarray,
    valid: np.ndarray,
    n_states: int,
    n_actions: int,
    lr: float,
    t_draws: np.ndarray,
    chunk: int = CHUNK,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tabular demons (Algorithm 1, lines 6-10) for goals that are not states, e.g. Ms Pacman's pellets (section 5.2).

    state, action, next_state: (T,) the history's s_t (a table index: Pacman's cell), a_t and s_{t+1};
    reward, discount: (T, G) r_g(s_t, a_t, s_{t+1}) and gamma_g(s_{t+1}) of every transition and goal (for a
    pellet: :func:`uvfa.envs.ms_pacman.pseudo_rewards`); valid: (T, G) bool, whether s_t is a state of demon g's
    problem at all (a pellet already eaten in s_t is not: a table over cells cannot tell "pellet gone" from "pellet
    there", so those transitions are left out rather than pulling Q_g toward 0). t_draws: (b2,) transition draws
    (line 7), in order; every demon learns from each drawn transition, as a Horde's demons all learn from the one
    stream of experience (so line 8's goal draw is "every goal"). Compiled like :func:`train_horde` (float64, no
    fast-math). Returns Q (G, S, A) from 0, and per ``chunk`` of draws the sum of squared TD errors (K,) and the
    number of demon updates made (K,).
    """
    if isinstance(lr, bool) or not isinstance(lr, (int, float, np.floating)) or not math.isfinite(lr):
        raise ValueError(f"lr must be a finite number, got {lr!r}")
    s_all, a_all, sn_all, t_draws = (
        np.ascontiguousarray(x, dtype=np.int64) for x in (state, action, next_state, t_draws)
    )
    reward, discount = (np.ascontiguousarray(x, dtype=np.float64) for x in (reward, discount))
    valid = np.ascontiguousarray(valid, dtype=np.bool_)
    n_t = len(s_all)
    if not (a_all.shape == sn_all.shape == (n_t,)) or reward.ndim != 2 or reward.shape[0] != n_t:
        raise ValueError(
            f"state, action, next_state must be (T,) and reward (T, G), got {s_all.shape}, {a_all.shape}, "
            f"{sn_all.shape}, {reward.shape}"
        )
    if discount.shape != reward.shape or valid.shape != reward.shape:
        raise ValueError(
            f"reward, discount and valid must be equal (T, G), got {reward.shape}, {discount.shape}, {valid.shape}"
        )
    if t_draws.ndim != 1:
        raise ValueError(f"t_draws must be (b2,), got {t_draws.shape}")
    limits = {
        "state": (s_all, n_states),
        "next_state": (sn_all, n_states),
        "action": (a_all, n_actions),
        "t_draws": (t_draws, n_t),
    }
    _check_ranges(limits)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ValueError(f"chunk must be a positive integer, got {chunk!r}")
    q = np.zeros((reward.shape[1], n_states, n_actions))
    kernel = _compiled(_given_updates)
    sq, made = [], []
    for lo in range(0, len(t_draws), chunk):
        a, b = kernel(q, s_all, a_all, sn_all, reward, discount, valid, float(lr), t_draws[lo : lo + chunk])
        sq.append(a)
        made.append(b)
    return q, np.array(sq), np.array(made, dtype=np.int64)
