"""The V(s, g) form's one-step lookahead through the model (section 4.1, supplement D) and the policy-quality floors."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.core.mdp import TabularMDP
from uvfa.core.metrics import floors, q_of_form, split_floors, split_scores, values_of_form
from uvfa.core.policy import policy_quality
from uvfa.core.truth import lookahead_q, value_iteration

# two states, action 0 stays, action 1 switches; gamma_ext 0.9 in both
SWITCH = TabularMDP(next_state=np.array([[0, 1], [1, 0]]), gamma_ext=np.array([0.9, 0.9]))


def test_lookahead_by_hand():
    # goal 1, V = (0.5, 0.2): Q(s, a) = R_1(s, a, s') + gamma_1(s') V(s'), gamma_1(1) = 0
    q = lookahead_q(np.array([[0.5, 0.2]]), SWITCH, np.array([1]))
    np.testing.assert_allclose(q[0], [[0.9 * 0.5, 1.0], [1.0, 0.9 * 0.5]], rtol=0, atol=1e-15)


def test_lookahead_of_v_star_is_q_star(make_random_mdp):
    for seed in range(3):
        mdp = make_random_mdp(np.random.default_rng(seed))
        goals = np.arange(mdp.n_states)
        q_star = value_iteration(mdp, goals)
        np.testing.assert_allclose(lookahead_q(q_star.max(axis=2), mdp, goals), q_star, rtol=0, atol=1e-10)


def test_lookahead_bad_shapes():
    with pytest.raises(ValueError, match=r"v must be \(G, S\) = \(1, 2\)"):
        lookahead_q(np.zeros((2, 2)), SWITCH, np.array([1]))
    with pytest.raises(ValueError, match="goals must be 1-D"):
        lookahead_q(np.zeros((1, 2)), SWITCH, np.array([[1]]))


def test_q_of_form():
    q = np.random.default_rng(0).random((1, 2, 2))
    np.testing.assert_array_equal(q_of_form(q, "Q", SWITCH, np.array([1])), q)
    np.testing.assert_array_equal(
        q_of_form(q[..., 0], "V", SWITCH, np.array([1])), lookahead_q(q[..., 0], SWITCH, np.array([1]))
    )
    with pytest.raises(ValueError, match="form must be one of V, Q"):
        q_of_form(q, "W", SWITCH, np.array([1]))


def test_floors(four_rooms_mdp):
    goals = np.arange(four_rooms_mdp.n_states)
    q_star = value_iteration(four_rooms_mdp, goals)
    train = np.zeros(goals.size, dtype=bool)
    train[::2] = True
    for form in ("V", "Q"):
        out = floors(q_star, four_rooms_mdp, goals, train, form, 0.05)
        assert set(out) == ({"random", "goal_blind", "lookahead_zero"} if form == "V" else {"random", "goal_blind"})
        np.testing.assert_array_equal(out["random"], 0.0)  # uniform is the 0 of policy quality
        assert 0.0 < np.nanmean(out["goal_blind"]) < 0.5
    # the goal-blind mean of one training goal that is the goal itself is Q* (V*, then lookahead): quality 1
    one = np.array([5])
    for form in ("V", "Q"):
        out = floors(q_star[one], four_rooms_mdp, one, np.array([True]), form, 0.05)
        np.testing.assert_allclose(out["goal_blind"], 1.0, rtol=1e-12)
    # lookahead with V = 0 acts on the one-step pseudo-reward only: uniform except beside the goal
    zero = floors(q_star, four_rooms_mdp, goals, train, "V", 0.05)["lookahead_zero"]
    expected = policy_quality(
        lookahead_q(np.zeros((goals.size, goals.size)), four_rooms_mdp, goals), q_star, four_rooms_mdp, goals, 0.05
    )
    np.testing.assert_array_equal(zero, expected)
    assert 0.0 < np.nanmean(zero) < np.nanmean(floors(q_star, four_rooms_mdp, goals, train, "V", 0.05)["goal_blind"])


def test_floors_bad_input(four_rooms_mdp):
    goals = np.arange(4)
    q = np.zeros((4, four_rooms_mdp.n_states, 4))
    with pytest.raises(ValueError, match="train marks no goal"):
        floors(q, four_rooms_mdp, goals, np.zeros(4, dtype=bool), "V", 0.05)
    with pytest.raises(ValueError, match="q_star must be"):
        floors(q[:3], four_rooms_mdp, goals, np.ones(4, dtype=bool), "V", 0.05)
    with pytest.raises(ValueError, match="form must be"):
        floors(q, four_rooms_mdp, goals, np.ones(4, dtype=bool), "X", 0.05)


def test_split_floors_columns_and_values(four_rooms_mdp):
    goals = np.arange(four_rooms_mdp.n_states)
    q_star = value_iteration(four_rooms_mdp, goals)
    train, test = goals[::2], goals[1::2]
    v = split_floors(q_star, four_rooms_mdp, {"train": train, "test": test}, train, "V", 0.05)
    assert list(v) == [f"floor_{n}_{s}" for s in ("train", "test") for n in ("random", "goal_blind", "lookahead_zero")]
    # the same numbers as floors() on the split's goals, with the mean over the training goals
    is_train = np.isin(goals, train)
    direct = floors(q_star, four_rooms_mdp, goals, is_train, "V", 0.05)
    assert v["floor_goal_blind_test"] == pytest.approx(float(np.nanmean(direct["goal_blind"][test])), rel=1e-12)
    assert v["floor_lookahead_zero_train"] == pytest.approx(
        float(np.nanmean(direct["lookahead_zero"][train])), rel=1e-12
    )
    q = split_floors(q_star, four_rooms_mdp, {"all": goals}, goals, "Q", 0.05)
    assert np.isnan(q["floor_lookahead_zero_all"]) and q["floor_random_all"] == 0.0


def test_values_of_form():
    q = np.arange(12.0).reshape(1, 3, 4)
    np.testing.assert_array_equal(values_of_form(q, "V"), [[3.0, 7.0, 11.0]])  # max over the last axis
    assert values_of_form(q, "Q") is q
    with pytest.raises(ValueError, match="form must be one of V, Q"):
        values_of_form(q, "W")


def test_split_scores_by_hand():
    # SWITCH, goals = states: from either state one action enters g, which pays 1 and ends, so V*_g(s) = 1
    q_star = value_iteration(SWITCH, np.arange(2))
    v_star = values_of_form(q_star, "V")
    np.testing.assert_allclose(v_star, 1.0, rtol=0, atol=1e-12)
    half = v_star * 0.5  # off by 0.5 * V*
    for form, table in (("V", half), ("Q", q_star * 0.5)):
        out = split_scores(table, form, q_star, SWITCH, {"a": [0], "b": [1]}, 0.05, acted_mse=True)
        assert list(out) == [f"{c}_{s}" for s in ("a", "b") for c in ("mse", "mse_q", "policy_quality")]
        truth = values_of_form(q_star, form)
        assert out["mse_a"] == pytest.approx(float(((table[0] - truth[0]) ** 2).mean()), rel=1e-15)
        if form == "V":
            assert out["mse_a"] == pytest.approx(0.25, rel=1e-12)  # (0.5 - 1)^2 in both states
        acted = q_of_form(table[[1]], form, SWITCH, np.array([1]))
        assert out["mse_q_b"] == pytest.approx(float(((acted - q_star[[1]]) ** 2).mean()), rel=1e-15)
    exact = split_scores(v_star, "V", q_star, SWITCH, {"all": [0, 1]}, 0.05)
    assert list(exact) == ["mse_all", "policy_quality_all"]  # no mse_q without acted_mse
    assert exact["mse_all"] == 0.0 and exact["policy_quality_all"] == pytest.approx(1.0, abs=1e-12)


def test_split_scores_bad_shape(four_rooms_mdp):
    q_star = value_iteration(four_rooms_mdp, np.arange(four_rooms_mdp.n_states))
    with pytest.raises(ValueError, match=r"values must be \(68, 68\) for form V"):
        split_scores(q_star, "V", q_star, four_rooms_mdp, {"all": [0]}, 0.05)
