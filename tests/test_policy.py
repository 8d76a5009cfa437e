"""Soft-max policy, exact policy evaluation and normalised policy quality (supplement A)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uvfa.core.policy import (
    evaluate_policy,
    mean_return,
    policy_quality,
    policy_values,
    quality_of_values,
    softmax_policy,
)
from uvfa.core.truth import value_iteration
from uvfa.envs.gridworld import grid_mdp

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3


# --------------------------------------------------------------------------- softmax


def test_softmax_rows_sum_to_one_and_match_loop():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(3, 5, 4))
    for tau in (0.05, 1.0, 7.0):
        pi = softmax_policy(q, tau)
        assert pi.shape == q.shape
        np.testing.assert_allclose(pi.sum(axis=-1), 1.0, rtol=0, atol=1e-12)
        for idx in np.ndindex(q.shape[:-1]):
            e = [math.exp(x / tau) for x in q[idx]]
            np.testing.assert_allclose(pi[idx], [x / sum(e) for x in e], rtol=1e-9, atol=1e-300)


def test_softmax_by_hand_and_stable():
    pi = softmax_policy(np.array([0.0, math.log(3.0)]), 1.0)
    np.testing.assert_allclose(pi, [0.25, 0.75])
    # huge values do not overflow
    pi = softmax_policy(np.array([1000.0, 1000.0, 0.0]), 0.01)
    assert np.all(np.isfinite(pi))
    np.testing.assert_allclose(pi, [0.5, 0.5, 0.0], atol=1e-300)
    # constant rows give exactly the uniform policy
    np.testing.assert_array_equal(softmax_policy(np.full((2, 4), 3.7), 0.05), np.full((2, 4), 0.25))


@pytest.mark.parametrize("tau", [0.0, -1.0, float("nan")])
def test_softmax_bad_tau(tau):
    with pytest.raises(ValueError, match="tau"):
        softmax_policy(np.zeros((2, 4)), tau)


# --------------------------------------------------------------------------- exact evaluation


def _evaluate_loop(mdp, goals, pi, sweeps=3000):
    """Iterative policy evaluation with plain loops, per goal."""
    out = np.zeros((len(goals), mdp.n_states))
    for gi, g in enumerate(goals):
        v = np.zeros(mdp.n_states)
        for _ in range(sweeps):
            new = np.zeros_like(v)
            for s in range(mdp.n_states):
                for a in range(mdp.n_actions):
                    sn = mdp.next_state[s, a]
                    r = 1.0 if (sn == g and mdp.gamma_ext[s] != 0) else 0.0
                    d = 0.0 if sn == g else mdp.gamma_ext[sn]
                    new[s] += pi[gi, s, a] * (r + d * v[sn])
            done = np.abs(new - v).max() < 1e-14
            v = new
            if done:
                break
        out[gi] = v
    return out


@pytest.mark.parametrize("method", ["auto", "dense", "sparse"])
def test_evaluate_policy_matches_loop_random_mdp(make_random_mdp, method):
    rng = np.random.default_rng(2)
    mdp = make_random_mdp(rng, n_states=6, n_actions=3, terminal=1)
    goals = np.array([0, 2, 5])
    pi = rng.dirichlet(np.ones(3), size=(3, 6))
    v = evaluate_policy(mdp, goals, pi, method)
    assert v.shape == (3, 6)
    np.testing.assert_allclose(v, _evaluate_loop(mdp, goals, pi), atol=1e-10)


def test_sparse_and_dense_solves_agree_on_a_rooms_world(monkeypatch):
    """The 32 x 32 rooms layout (1,048 states, above DENSE_MAX_STATES: auto is sparse), goals in two blocks."""
    from uvfa.core import policy
    from uvfa.envs.gridworld import load_layout

    mdp = grid_mdp(load_layout("file", Path(__file__).parents[1] / "layouts" / "rooms_32x32.txt"), 0.9)
    assert mdp.n_states == 1048 > policy.DENSE_MAX_STATES
    rng = np.random.default_rng(4)
    goals = np.array([0, 500, 1047])
    pi = rng.dirichlet(np.ones(4), size=(3, mdp.n_states))
    monkeypatch.setattr(policy, "SPARSE_BLOCK_ENTRIES", 2 * mdp.n_states * 4)  # blocks of 2 goals, then 1
    sparse, dense = evaluate_policy(mdp, goals, pi), evaluate_policy(mdp, goals, pi, "dense")
    np.testing.assert_allclose(sparse, dense, rtol=0, atol=1e-12)
    assert sparse.min() > 0  # every state reaches every goal with some probability: not a vacuous comparison


def test_evaluate_policy_bad_input(corridor4_mdp):
    pi = np.full((1, 4, 4), 0.25)
    with pytest.raises(ValueError, match="method must be one of auto, dense, sparse"):
        evaluate_policy(corridor4_mdp, np.array([1]), pi, "lu")
    with pytest.raises(ValueError, match=r"pi must be \(G, S, A\) = \(2, 4, 4\)"):
        evaluate_policy(corridor4_mdp, np.array([1, 2]), pi)


def test_evaluate_policy_matches_loop_corridor(make_corridor):
    layout = make_corridor(5)
    mdp = grid_mdp(layout, 0.8)
    rng = np.random.default_rng(9)
    goals = np.arange(5)
    pi = rng.dirichlet(np.ones(4), size=(5, 5))
    np.testing.assert_allclose(evaluate_policy(mdp, goals, pi), _evaluate_loop(mdp, goals, pi), atol=1e-10)


def test_evaluate_uniform_policy_two_cell_corridor_by_hand(make_corridor):
    mdp = grid_mdp(make_corridor(2), 0.9)
    pi = np.full((1, 2, 4), 0.25)
    v = evaluate_policy(mdp, np.array([1]), pi)
    # v0 = 1/4 * 1 + 3/4 * 0.9 * v0                    -> v0 = 10/13
    # v1 = 3/4 * 1 (staying re-enters g) + 1/4 * 0.9 * v0 -> v1 = 12/13
    np.testing.assert_allclose(v[0], [10 / 13, 12 / 13], atol=1e-12)
    # averaged over start states other than the goal: just state 0
    np.testing.assert_allclose(mean_return(mdp, np.array([1]), pi), [10 / 13], atol=1e-12)


def test_greedy_policy_of_qstar_has_value_vstar(corridor4_mdp, four_rooms_mdp):
    for mdp, goals in ((corridor4_mdp, np.arange(4)), (four_rooms_mdp, np.array([0, 33, 67]))):
        q = value_iteration(mdp, goals)
        greedy = np.eye(mdp.n_actions)[q.argmax(axis=2)]
        np.testing.assert_allclose(evaluate_policy(mdp, goals, greedy), q.max(axis=2), atol=1e-10)


def test_mean_return_excludes_goal(corridor4_mdp):
    goals = np.array([3, 0])
    q = value_iteration(corridor4_mdp, goals)
    greedy = np.eye(4)[q.argmax(axis=2)]
    # goal 3: V* = [0.81, 0.9, 1, (1 at goal, excluded)] -> mean 2.71 / 3
    # goal 0: V* = [(excluded), 1, 0.9, 0.81]
    np.testing.assert_allclose(mean_return(corridor4_mdp, goals, greedy), [2.71 / 3, 2.71 / 3], atol=1e-12)


# --------------------------------------------------------------------------- policy quality


def test_policy_quality_of_qstar_is_one_and_constant_is_zero(four_rooms_mdp):
    goals = np.arange(68)
    q_star = value_iteration(four_rooms_mdp, goals)
    quality = policy_quality(q_star, q_star, four_rooms_mdp, goals, 0.05)
    assert quality.shape == (68,)
    np.testing.assert_allclose(quality, 1.0, rtol=0, atol=1e-12)
    constant = policy_quality(np.full_like(q_star, 0.3), q_star, four_rooms_mdp, goals, 0.05)
    np.testing.assert_array_equal(constant, np.zeros(68))


def test_policy_quality_between_zero_and_one_for_noisy_q(four_rooms_mdp):
    goals = np.array([5, 60])
    q_star = value_iteration(four_rooms_mdp, goals)
    noisy = q_star + np.random.default_rng(0).normal(scale=0.05, size=q_star.shape)
    quality = policy_quality(noisy, q_star, four_rooms_mdp, goals, 0.05)
    assert np.all(quality > 0) and np.all(quality < 1)
    # an anti-optimal Q (minimising) scores below random
    assert np.all(policy_quality(-q_star, q_star, four_rooms_mdp, goals, 0.05) < 0)


def test_policy_quality_two_cell_corridor_by_hand(make_corridor):
    mdp = grid_mdp(make_corridor(2), 0.9)
    goals = np.array([1])
    tau = 0.1
    q_star = value_iteration(mdp, goals)
    np.testing.assert_allclose(q_star[0, 0], [0.9, 1.0, 0.9, 0.9], atol=1e-12)

    # From state 0 only the policy's probability p of "right" matters (entering g ends the return):
    #   v0 = p + 0.9 (1 - p) v0  ->  v0 = p / (1 - 0.9 (1 - p)).
    def v0(p):
        return p / (1 - 0.9 * (1 - p))

    e = math.exp(-1.0)  # (0.9 - 1.0) / tau
    p_star = 1 / (1 + 3 * e)
    q_hat = np.zeros_like(q_star)
    q_hat[0, 0] = [0.0, 0.05, 0.0, 0.0]  # prefers "right", less sharply than Q*
    z = np.exp(np.array([0.0, 0.5, 0.0, 0.0]))
    p_hat = z[1] / z.sum()
    expected = (v0(p_hat) - v0(0.25)) / (v0(p_star) - v0(0.25))
    assert v0(0.25) == pytest.approx(10 / 13)
    got = policy_quality(q_hat, q_star, mdp, goals, tau)
    np.testing.assert_allclose(got, [expected], rtol=1e-10)
    assert 0.3 < expected < 0.6
    # preferring "up" instead scores below the random policy
    q_hat[0, 0] = [1.0, 0.5, 0.0, 0.0]
    z = np.exp(np.array([0.0, -5.0, -10.0, -10.0]))
    p_bad = z[1] / z.sum()
    expected_bad = (v0(p_bad) - v0(0.25)) / (v0(p_star) - v0(0.25))
    np.testing.assert_allclose(policy_quality(q_hat, q_star, mdp, goals, tau), [expected_bad], rtol=1e-10)
    assert expected_bad < 0


def test_policy_values_are_the_three_solves_behind_policy_quality(four_rooms_mdp):
    """policy_values + quality_of_values is policy_quality's arithmetic, bit for bit; v_star / v_rand are the
    soft-max of Q* and the uniform policy evaluated directly."""
    goals = np.array([0, 17, 40])
    q_star = value_iteration(four_rooms_mdp, goals)
    q_hat = q_star + np.random.default_rng(3).normal(0, 0.05, q_star.shape)
    v_hat, v_star, v_rand = policy_values(q_hat, q_star, four_rooms_mdp, goals, 0.05)
    np.testing.assert_array_equal(v_star, evaluate_policy(four_rooms_mdp, goals, softmax_policy(q_star, 0.05)))
    np.testing.assert_array_equal(v_rand, evaluate_policy(four_rooms_mdp, goals, np.full_like(q_star, 0.25)))
    np.testing.assert_array_equal(
        quality_of_values(v_hat, v_star, v_rand, goals), policy_quality(q_hat, q_star, four_rooms_mdp, goals, 0.05)
    )
    with pytest.raises(ValueError, match="same shape"):
        policy_values(q_hat[:2], q_star, four_rooms_mdp, goals, 0.05)


def test_policy_quality_nan_when_no_policy_beats_random():
    from uvfa.core.mdp import TabularMDP

    # every action leads to the same state: all policies are equal
    mdp = TabularMDP(next_state=np.array([[1, 1], [1, 1]]), gamma_ext=np.array([0.9, 0.9]))
    goals = np.array([1])
    q_star = value_iteration(mdp, goals)
    quality = policy_quality(q_star, q_star, mdp, goals, 0.05)
    assert np.isnan(quality).all()


def test_policy_quality_shape_mismatch(corridor4_mdp):
    q = np.zeros((1, 4, 4))
    with pytest.raises(ValueError, match="same shape"):
        policy_quality(q, np.zeros((2, 4, 4)), corridor4_mdp, np.array([0]), 0.05)
    with pytest.raises(ValueError, match="same shape"):
        policy_quality(np.zeros((1, 4, 3)), q, corridor4_mdp, np.array([0]), 0.05)


# --------------------------------------------------------------------------- evaluate (uvfa.core.metrics)


def test_per_goal_metrics_hand_case(make_corridor):
    from uvfa.core.metrics import per_goal_metrics

    mdp = grid_mdp(make_corridor(2), 0.9)
    goals = np.array([1, 0])
    q_star = value_iteration(mdp, goals)
    q_hat = q_star.copy()
    q_hat[0, 0, 0] += 0.4  # goal 1: one of 8 entries off by 0.4 -> MSE 0.16 / 8 = 0.02
    q_hat[1] = 0.0  # goal 0: constant -> policy quality 0
    out = per_goal_metrics(q_hat, q_star, mdp, goals, 0.05)
    assert set(out) == {"mse", "policy_quality"}
    np.testing.assert_allclose(out["mse"], [0.02, np.mean(q_star[1] ** 2)], rtol=1e-12)
    # Q*_0 = [[1, 0.9, 1, 1], [0.9, 0.9, 0.9, 1]] (state 0 is the goal): MSE of 0 is (4 * 1 + 4 * 0.81) / 8 = 0.905
    np.testing.assert_allclose(q_star[1], [[1, 0.9, 1, 1], [0.9, 0.9, 0.9, 1]], atol=1e-12)
    np.testing.assert_allclose(out["mse"][1], 0.905, rtol=1e-12)
    assert out["policy_quality"][1] == 0.0
    np.testing.assert_allclose(out["policy_quality"], policy_quality(q_hat, q_star, mdp, goals, 0.05))
    # exact Q* everywhere: MSE 0, quality 1
    exact = per_goal_metrics(q_star, q_star, mdp, goals, 0.05)
    np.testing.assert_array_equal(exact["mse"], [0.0, 0.0])
    np.testing.assert_allclose(exact["policy_quality"], [1.0, 1.0])


def test_summarise_hand_case():
    from uvfa.core.metrics import summarise

    mse = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    quality = np.array([0.5, np.nan, 1.0, 0.0, 0.2])
    split = np.array(["train", "test", "train", "test", "test"])
    out = summarise(mse, quality, split)
    assert list(out) == ["test", "train"]
    assert out["train"] == {"goals": 2, "mse": 2.0, "policy_quality": 0.75}
    assert out["test"]["goals"] == 3
    assert out["test"]["mse"] == pytest.approx(16 / 3)
    assert out["test"]["policy_quality"] == pytest.approx(0.1)  # NaN goals are left out
    assert all(isinstance(v, (int, float)) for d in out.values() for v in d.values())
