"""The Horde of tabular demons: vectorised vs loop, convergence to Q*, the goal split, gamma_ext(s_t)."""

from __future__ import annotations

import numpy as np
import pytest

import uvfa.learn.horde as horde
from uvfa.core.errors import ConfigError
from uvfa.core.goals import split_goals
from uvfa.core.truth import value_iteration
from uvfa.data.experience import History, random_walk
from uvfa.envs.gridworld import grid_mdp
from uvfa.learn.horde import draw_updates, train_horde, train_horde_loop


def _history_from_arrays(state, action, next_state, episode, discount, state_discount=None) -> History:
    state = np.asarray(state, dtype=np.int64)
    n = len(state)
    zeros = np.zeros(n, dtype=np.int64)
    return History(
        t=np.arange(n, dtype=np.int64),
        episode=np.asarray(episode, dtype=np.int64),
        state=state,
        row=zeros,
        col=zeros,
        action=np.asarray(action, dtype=np.int64),
        next_state=np.asarray(next_state, dtype=np.int64),
        next_row=zeros,
        next_col=zeros,
        reward=np.zeros(n),
        discount=np.asarray(discount, dtype=np.float64),
        state_discount=np.full(n, 0.9) if state_discount is None else np.asarray(state_discount, dtype=np.float64),
    )


@pytest.fixture(scope="module")
def four_rooms_history(four_rooms, four_rooms_mdp):
    return random_walk(four_rooms_mdp, four_rooms, 3000, 50, np.random.default_rng(0))


# --------------------------------------------------------------------------- vectorised == loop


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_train_horde_equals_loop(four_rooms_history, seed):
    rng = np.random.default_rng(seed)
    goals = np.sort(rng.choice(68, size=6, replace=False))
    t_draws, g_draws = draw_updates(len(four_rooms_history), len(goals), 4000, rng)
    lr = [0.5, 1.0, 0.1, 0.37][seed]
    q_vec = train_horde(four_rooms_history, goals, 68, 4, lr, t_draws, g_draws, progress=False)
    q_loop = train_horde_loop(four_rooms_history, goals, 68, 4, lr, t_draws, g_draws)
    assert q_vec.shape == (6, 68, 4)
    np.testing.assert_array_equal(q_vec, q_loop)
    assert np.count_nonzero(q_vec) > 0  # the comparison is not vacuous


def test_train_horde_equals_loop_with_idle_goals(four_rooms_history):
    rng = np.random.default_rng(7)
    goals = np.array([2, 11, 30, 44, 58, 67])
    t_draws = rng.integers(len(four_rooms_history), size=3000)
    g_draws = rng.choice(np.array([1, 4]), size=3000)  # goals 0, 2, 3, 5 get no draws
    q_vec = train_horde(four_rooms_history, goals, 68, 4, 0.5, t_draws, g_draws, progress=False)
    q_loop = train_horde_loop(four_rooms_history, goals, 68, 4, 0.5, t_draws, g_draws)
    np.testing.assert_array_equal(q_vec, q_loop)
    assert not q_vec[[0, 2, 3, 5]].any()
    assert q_vec[[1, 4]].any()


def test_train_horde_equals_loop_with_externally_terminal_states(make_random_mdp):
    rng = np.random.default_rng(3)
    mdp = make_random_mdp(rng, n_states=9, n_actions=3, terminal=3)
    layout_cells = np.zeros((9, 2), dtype=np.int64)

    class _Layout:  # random_walk only reads ``cells``
        cells = layout_cells

    history = random_walk(mdp, _Layout, 2000, 15, rng)
    assert (history.discount == 0).any()
    goals = np.array([0, 1, 4, 8])
    t_draws, g_draws = draw_updates(len(history), len(goals), 5000, rng)
    q_vec = train_horde(history, goals, 9, 3, 0.3, t_draws, g_draws, progress=False)
    q_loop = train_horde_loop(history, goals, 9, 3, 0.3, t_draws, g_draws)
    np.testing.assert_array_equal(q_vec, q_loop)


@pytest.mark.parametrize("chunk", [1, 7, 64])
def test_train_horde_equals_loop_across_chunks(four_rooms_history, monkeypatch, chunk):
    rng = np.random.default_rng(100 + chunk)
    goals = np.array([0, 20, 40, 60])
    t_draws, g_draws = draw_updates(len(four_rooms_history), len(goals), 1500, rng)
    expected = train_horde_loop(four_rooms_history, goals, 68, 4, 0.5, t_draws, g_draws)
    unchunked = train_horde(four_rooms_history, goals, 68, 4, 0.5, t_draws, g_draws, progress=False)
    monkeypatch.setattr(horde, "BLOCK", chunk)
    chunked = train_horde(four_rooms_history, goals, 68, 4, 0.5, t_draws, g_draws, progress=False)
    np.testing.assert_array_equal(chunked, expected)
    np.testing.assert_array_equal(unchunked, expected)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(t_draws=np.array([0, 3000])), r"t_draws must lie in \[0, 3000\)"),
        (dict(g_draws=np.array([0, -1])), r"g_draws must lie in \[0, 2\)"),
        (dict(goals=np.array([1, 68])), r"goals must lie in \[0, 68\)"),
        (dict(g_draws=np.array([0])), "t_draws, g_draws"),
        (dict(lr=float("nan")), "lr must be a finite number"),
        (dict(n_actions=3), r"history.action must lie in \[0, 3\)"),
    ],
)
def test_train_horde_refuses_out_of_range_input(four_rooms_history, change, message):
    """The compiled kernel does not check bounds: train_horde checks every index before it runs."""
    kwargs = dict(
        goals=np.array([1, 2]), n_states=68, n_actions=4, lr=0.5, t_draws=np.array([0, 1]), g_draws=np.array([0, 1])
    )
    kwargs.update(change)
    with pytest.raises(ValueError, match=message):
        train_horde(four_rooms_history, progress=False, **kwargs)


def test_train_horde_no_draws(four_rooms_history):
    empty = np.zeros(0, dtype=np.int64)
    q = train_horde(four_rooms_history, np.array([1, 2]), 68, 4, 0.5, empty, empty, progress=False)
    np.testing.assert_array_equal(q, np.zeros((2, 68, 4)))


def test_train_horde_single_update_by_hand():
    # transitions: 0 -(a1)-> 1 (entering goal 1), then 1 -(a0)-> 0
    history = _history_from_arrays([0, 1], [1, 0], [1, 0], [0, 0], [0.9, 0.9])
    goals = np.array([1])
    q = train_horde(history, goals, 2, 2, 0.5, np.array([0]), np.array([0]), progress=False)
    assert q[0, 0, 1] == 0.5  # 0 + 0.5 * (1 + 0 - 0)
    assert np.count_nonzero(q) == 1
    # then transition 1 -> 0 bootstraps from Q(0, .): 0 + 0.9 * 0.5 = 0.45, times lr 0.5
    q = train_horde(history, goals, 2, 2, 0.5, np.array([0, 1]), np.array([0, 0]), progress=False)
    assert q[0, 1, 0] == pytest.approx(0.225)
    q_loop = train_horde_loop(history, goals, 2, 2, 0.5, np.array([0, 1]), np.array([0, 0]))
    np.testing.assert_array_equal(q, q_loop)


def test_draw_updates_deterministic_and_in_range():
    a = draw_updates(100, 5, 1000, np.random.default_rng(3))
    b = draw_updates(100, 5, 1000, np.random.default_rng(3))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[0].shape == a[1].shape == (1000,)
    assert a[0].min() >= 0 and a[0].max() < 100
    assert a[1].min() >= 0 and a[1].max() < 5
    assert len(np.unique(a[1])) == 5


# --------------------------------------------------------------------------- convergence


def test_demons_converge_to_qstar(four_rooms, four_rooms_mdp):
    history = random_walk(four_rooms_mdp, four_rooms, 20000, 100, np.random.default_rng(0))
    # the history covers every state-action pair
    assert len(np.unique(history.state * 4 + history.action)) == 68 * 4
    goals = np.array([0, 30, 45, 67])
    t_draws, g_draws = draw_updates(len(history), len(goals), 100_000, np.random.default_rng(1))
    q = train_horde(history, goals, 68, 4, 1.0, t_draws, g_draws, progress=False)
    q_star = value_iteration(four_rooms_mdp, goals)
    np.testing.assert_allclose(q, q_star, rtol=0, atol=1e-6)


def test_demons_converge_with_small_step_corridor(make_corridor):
    layout = make_corridor(4)
    mdp = grid_mdp(layout, 0.9)
    history = random_walk(mdp, layout, 400, 20, np.random.default_rng(5))
    goals = np.array([0, 3])
    t_draws, g_draws = draw_updates(len(history), len(goals), 60_000, np.random.default_rng(6))
    q = train_horde(history, goals, 4, 4, 0.5, t_draws, g_draws, progress=False)
    np.testing.assert_allclose(q, value_iteration(mdp, goals), rtol=0, atol=1e-6)


# --------------------------------------------------------------------------- goal split


@pytest.mark.parametrize("n_states, fraction, n_train", [(68, 0.5, 34), (68, 0.25, 17), (10, 0.34, 3), (3, 0.5, 2)])
def test_split_goals_sizes_disjoint_cover(n_states, fraction, n_train):
    train, test = split_goals(n_states, fraction, np.random.default_rng(0))
    assert len(train) == n_train and len(test) == n_states - n_train
    assert len(np.intersect1d(train, test)) == 0
    np.testing.assert_array_equal(np.sort(np.concatenate([train, test])), np.arange(n_states))
    assert np.all(np.diff(train) > 0) and np.all(np.diff(test) > 0)


def test_split_goals_deterministic_per_seed():
    a = split_goals(68, 0.5, np.random.default_rng(1))
    b = split_goals(68, 0.5, np.random.default_rng(1))
    c = split_goals(68, 0.5, np.random.default_rng(2))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize(
    "n_states, fraction", [(68, 0.001), (68, 0.999), (2, 0.1), (2, 0.9), (1, 0.5), (10, 0.0), (10, 1.0)]
)
def test_split_goals_needs_train_and_test(n_states, fraction):
    with pytest.raises(ConfigError, match="horde.train_goal_fraction"):
        split_goals(n_states, fraction, np.random.default_rng(0))


# --------------------------------------------------------------------------- gamma_ext(s_t)


def test_state_discount_random_walk_matches_mdp(make_random_mdp):
    rng = np.random.default_rng(8)
    mdp = make_random_mdp(rng, n_states=8, n_actions=2, terminal=2)

    class _Layout:
        cells = np.zeros((8, 2), dtype=np.int64)

    history = random_walk(mdp, _Layout, 500, 10, rng)
    g = history.state_discount
    np.testing.assert_array_equal(g, mdp.gamma_ext[history.state])
    # within an episode, s_t's discount is the one logged for s_{t+1} of the step before
    same = history.episode[1:] == history.episode[:-1]
    np.testing.assert_array_equal(g[1:][same], history.discount[:-1][same])
    # a state of gamma_ext = 0 is never the start of a logged transition
    assert not (g == 0).any()


def test_no_pseudo_reward_when_leaving_an_externally_terminal_state():
    """R_g(s, a, s') needs gamma_ext(s) != 0 (section 4): entering g from such a state pays nothing."""
    history = _history_from_arrays([0, 0], [0, 0], [1, 1], [0, 1], [0.9, 0.9], state_discount=[0.0, 0.9])
    goals = np.array([1])
    for fn in (train_horde, train_horde_loop):
        kwargs = {"progress": False} if fn is train_horde else {}
        q_blocked = fn(history, goals, 2, 1, 1.0, np.array([0]), np.array([0]), **kwargs)
        q_paid = fn(history, goals, 2, 1, 1.0, np.array([1]), np.array([0]), **kwargs)
        assert q_blocked[0, 0, 0] == 0.0
        assert q_paid[0, 0, 0] == 1.0


def test_given_rewards_horde_equals_a_plain_loop_and_skips_invalid_pairs():
    """train_horde_given (compiled) against the update written out in Python, on a 3-state, 2-goal history with
    hand-set rewards, discounts and a validity mask: every demon learns from each drawn transition, in goal order,
    and an invalid (t, g) pair changes nothing."""
    from uvfa.learn.horde import train_horde_given

    rng = np.random.default_rng(0)
    state, action, nxt = np.array([0, 1, 2, 1]), np.array([1, 0, 1, 0]), np.array([1, 2, 0, 0])
    reward = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    discount = np.array([[0.9, 0.0], [0.0, 0.9], [0.9, 0.9], [0.9, 0.0]])
    valid = np.array([[True, True], [True, False], [True, True], [False, True]])
    t_draws = rng.integers(4, size=500)
    q, sq, made = train_horde_given(state, action, nxt, reward, discount, valid, 3, 2, 0.3, t_draws, chunk=200)
    expect, n, total = np.zeros((2, 3, 2)), 0, 0.0
    for t in t_draws:
        for g in range(2):
            if valid[t, g]:
                target = reward[t, g] + discount[t, g] * expect[g, nxt[t]].max()
                total += (target - expect[g, state[t], action[t]]) ** 2
                expect[g, state[t], action[t]] += 0.3 * (target - expect[g, state[t], action[t]])
                n += 1
    assert np.array_equal(q, expect)
    assert made.sum() == n == valid[t_draws].sum() and len(made) == 3
    np.testing.assert_allclose(sq.sum(), total, rtol=1e-12)
    # hand-computed: goal 1 from state 0 with action 1 pays 1 and stops (discount 0), so Q -> 1
    assert abs(q[1, 0, 1] - 1.0) < 1e-9
    with pytest.raises(ValueError, match="t_draws must lie in"):
        train_horde_given(state, action, nxt, reward, discount, valid, 3, 2, 0.3, np.array([4]))
    with pytest.raises(ValueError, match="equal \\(T, G\\)"):
        train_horde_given(state, action, nxt, reward, discount[:, :1], valid, 3, 2, 0.3, t_draws)
