"""Ground truth Q* by value iteration, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.core.mdp import TabularMDP
from uvfa.core.truth import goal_tables, value_iteration, value_iteration_numpy
from uvfa.envs.gridworld import grid_mdp

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3


def test_corridor_mdp_by_hand(corridor4_mdp):
    # 1 x 4 corridor, states 0..3 left to right; up/down always stay put
    np.testing.assert_array_equal(corridor4_mdp.next_state, [[0, 1, 0, 0], [1, 2, 1, 0], [2, 3, 2, 1], [3, 3, 3, 2]])


def test_value_iteration_corridor_goal_right_end(corridor4_mdp):
    q = value_iteration(corridor4_mdp, np.array([3]))
    assert q.shape == (1, 4, 4)
    # V*(3) = 1 (any staying action re-enters the goal), V*(2) = 1, V*(1) = 0.9, V*(0) = 0.81
    #                 up     right  down   left
    expected = np.array(
        [
            [0.729, 0.81, 0.729, 0.729],  # s = 0: right -> 1 gives 0.9 * V(1); stay gives 0.9 * V(0)
            [0.81, 0.9, 0.81, 0.729],  # s = 1: right -> 2 gives 0.9 * V(2) = 0.9
            [0.9, 1.0, 0.9, 0.81],  # s = 2: right enters the goal: reward 1, gamma_g(g) = 0
            [1.0, 1.0, 1.0, 0.9],  # s = 3 (goal): staying re-enters g (reward 1); left gives 0.9 * V(2)
        ]
    )
    np.testing.assert_allclose(q[0], expected, rtol=0, atol=1e-12)


def test_value_iteration_corridor_goal_in_middle(corridor4_mdp):
    q = value_iteration(corridor4_mdp, np.array([1, 0]))
    expected_goal1 = np.array(
        [
            [0.9, 1.0, 0.9, 0.9],  # s = 0: right enters g = 1
            [1.0, 0.9, 1.0, 0.9],  # s = 1 = g: up/down re-enter g; right -> 2, left -> 0, V = 1 there
            [0.9, 0.81, 0.9, 1.0],  # s = 2: left enters g
            [0.81, 0.81, 0.81, 0.9],  # s = 3: V(3) = 0.9
        ]
    )
    expected_goal0 = np.array(
        [
            [1.0, 0.9, 1.0, 1.0],
            [0.9, 0.81, 0.9, 1.0],
            [0.81, 0.729, 0.81, 0.9],
            [0.729, 0.729, 0.729, 0.81],
        ]
    )
    np.testing.assert_allclose(q[0], expected_goal1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[1], expected_goal0, rtol=0, atol=1e-12)


def test_value_iteration_externally_terminal_goal():
    # two states, 0 <-> 1 via action 1; action 0 stays. State 0 is externally terminal.
    mdp = TabularMDP(next_state=np.array([[0, 1], [1, 0]]), gamma_ext=np.array([0.0, 0.5]))
    q = value_iteration(mdp, np.array([1, 0]))
    # goal 1: from 0, R = 0 because gamma_ext(0) = 0; gamma_g(1) = 0, so Q(0, 1) = 0.
    #         Q(0, 0) = 0 + gamma_g(0) * V(0) = 0 (gamma_ext(0) = 0).
    #         from 1: staying gives R = 1; moving to 0 gives 0 + gamma_g(0) * V(0) = 0.
    np.testing.assert_array_equal(q[0], [[0.0, 0.0], [1.0, 0.0]])
    # goal 0: from 1, action 1 enters 0: R = 1 (gamma_ext(1) = 0.5 != 0); staying: 0.5 * V(1) = 0.5
    #         from 0: staying "enters" 0 but gamma_ext(0) = 0: R = 0; moving to 1: 0 + 0.5 * V(1) = 0.5
    np.testing.assert_allclose(q[1], [[0.0, 0.5], [0.5, 1.0]], atol=1e-12)


def _bellman_residual(mdp, goals, q):
    out = np.zeros(len(goals))
    for gi, g in enumerate(goals):
        for s in range(mdp.n_states):
            for a in range(mdp.n_actions):
                sn = mdp.next_state[s, a]
                r = 1.0 if (sn == g and mdp.gamma_ext[s] != 0) else 0.0
                d = 0.0 if sn == g else mdp.gamma_ext[sn]
                out[gi] = max(out[gi], abs(q[gi, s, a] - (r + d * q[gi, sn].max())))
    return out


def test_value_iteration_satisfies_bellman_on_four_rooms(four_rooms_mdp):
    goals = np.array([0, 17, 40, 67])
    q = value_iteration(four_rooms_mdp, goals)
    assert q.shape == (4, 68, 4)
    assert _bellman_residual(four_rooms_mdp, goals, q).max() < 1e-11
    # deterministic moves: V*(s) = gamma^(d(s, g) - 1) for s != g, and 1 at the goal
    v = q.max(axis=2)
    np.testing.assert_allclose(v[np.arange(4), goals], 1.0)
    assert np.all(v <= 1.0 + 1e-12) and np.all(v > 0)
    # state 1 is next to state 0: V = 1; state 2 is two steps away: 0.9
    assert v[0, 1] == pytest.approx(1.0) and v[0, 2] == pytest.approx(0.9)


def test_value_iteration_matches_per_goal_calls(four_rooms_mdp):
    goals = np.array([3, 50, 9])
    together = value_iteration(four_rooms_mdp, goals)
    for gi, g in enumerate(goals):
        np.testing.assert_allclose(value_iteration(four_rooms_mdp, np.array([g]))[0], together[gi], atol=1e-12)


def test_value_iteration_non_convergence_raises(four_rooms_mdp):
    with pytest.raises(RuntimeError, match="did not converge"):
        value_iteration(four_rooms_mdp, np.array([0]), tol=0.0, max_iterations=3)


def test_goal_tables_vs_loop(make_random_mdp):
    rng = np.random.default_rng(4)
    mdp = make_random_mdp(rng, n_states=7, n_actions=3, terminal=2)
    goals = np.array([0, 1, 4, 6, 4])
    reward, discount = goal_tables(mdp, goals)
    assert reward.shape == discount.shape == (5, 7, 3)
    for gi, g in enumerate(goals):
        for s in range(7):
            for a in range(3):
                sn = mdp.next_state[s, a]
                assert reward[gi, s, a] == (1.0 if sn == g and mdp.gamma_ext[s] != 0 else 0.0)
                assert discount[gi, s, a] == (0.0 if sn == g else mdp.gamma_ext[sn])
    assert reward.sum() > 0  # the case is not vacuous


def test_goal_tables_corridor_by_hand(corridor4_mdp):
    reward, discount = goal_tables(corridor4_mdp, np.array([3]))
    np.testing.assert_array_equal(reward[0], [[0, 0, 0, 0], [0, 0, 0, 0], [0, 1, 0, 0], [1, 1, 1, 0]])
    np.testing.assert_allclose(discount[0], [[0.9] * 4, [0.9] * 4, [0.9, 0.0, 0.9, 0.9], [0.0, 0.0, 0.0, 0.9]])


def test_value_iteration_matches_loop_on_random_mdp(make_random_mdp):
    rng = np.random.default_rng(11)
    mdp = make_random_mdp(rng, n_states=6, n_actions=3, terminal=1)
    goals = np.arange(6)
    q = value_iteration(mdp, goals)
    # plain loop value iteration
    q_loop = np.zeros((6, 6, 3))
    for _ in range(2000):
        new = np.zeros_like(q_loop)
        for gi, g in enumerate(goals):
            for s in range(6):
                for a in range(3):
                    sn = mdp.next_state[s, a]
                    r = 1.0 if (sn == g and mdp.gamma_ext[s] != 0) else 0.0
                    d = 0.0 if sn == g else mdp.gamma_ext[sn]
                    new[gi, s, a] = r + d * q_loop[gi, sn].max()
        if np.abs(new - q_loop).max() == 0:
            break
        q_loop = new
    np.testing.assert_allclose(q, q_loop, atol=1e-10)


def test_value_iteration_gamma_dependence(corridor4):
    for gamma in (0.5, 0.99):
        q = value_iteration(grid_mdp(corridor4, gamma), np.array([3]))
        assert q[0, 0, RIGHT] == pytest.approx(gamma**2)
        assert q[0, 0, UP] == pytest.approx(gamma**3)
        assert q[0, 3, LEFT] == pytest.approx(gamma)


def test_value_iteration_in_goal_blocks_equals_one_block(four_rooms_mdp):
    """block_entries bounds the (goal, state, action) entries iterated at once: blocks of 1 and 5 goals give Q*
    of the same goals as one block, to the iteration's tolerance (each block stops on its own largest change)."""
    goals = np.array([3, 0, 67, 20, 41, 12, 8])
    whole = value_iteration(four_rooms_mdp, goals)
    entries = four_rooms_mdp.n_states * four_rooms_mdp.n_actions
    for per_block in (1, 5):
        np.testing.assert_allclose(
            value_iteration(four_rooms_mdp, goals, block_entries=per_block * entries), whole, rtol=0, atol=1e-11
        )
    np.testing.assert_array_equal(value_iteration(four_rooms_mdp, goals[2:3]), whole[2:3])


def test_value_iteration_block_smaller_than_one_goal_still_solves(corridor4_mdp):
    np.testing.assert_allclose(
        value_iteration(corridor4_mdp, np.arange(4), block_entries=1),
        value_iteration(corridor4_mdp, np.arange(4)),
        atol=1e-11,
    )


def test_compiled_sweeps_are_numpys_jacobi_iteration_bit_for_bit(make_random_mdp, four_rooms_mdp):
    rng = np.random.default_rng(4)
    for _ in range(10):
        mdp = make_random_mdp(rng, n_states=int(rng.integers(2, 25)), n_actions=int(rng.integers(1, 5)), terminal=1)
        goals = rng.integers(mdp.n_states, size=4)
        np.testing.assert_array_equal(value_iteration(mdp, goals), value_iteration_numpy(mdp, goals))
    goals = np.arange(four_rooms_mdp.n_states)
    np.testing.assert_array_equal(value_iteration(four_rooms_mdp, goals), value_iteration_numpy(four_rooms_mdp, goals))


def test_value_iteration_that_does_not_converge_says_so(four_rooms_mdp):
    with pytest.raises(RuntimeError, match="did not converge"):
        value_iteration(four_rooms_mdp, np.array([0]), max_iterations=3)
