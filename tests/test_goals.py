"""Pseudo-reward and pseudo-discount of section 4."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.core.goals import pseudo_discount, pseudo_reward


@pytest.mark.parametrize(
    "next_state, goal, gamma_s, expected",
    [
        (3, 3, 0.9, 1.0),  # s' == g, s not terminal
        (2, 3, 0.9, 0.0),  # s' != g
        (3, 3, 0.0, 0.0),  # s' == g but gamma_ext(s) == 0: no reward
        (2, 3, 0.0, 0.0),
        (0, 0, 1e-300, 1.0),  # any non-zero discount counts
        (5, 5, -0.0, 0.0),  # negative zero is zero
    ],
)
def test_pseudo_reward_scalar(next_state, goal, gamma_s, expected):
    out = pseudo_reward(np.array(next_state), np.array(goal), gamma_s)
    assert out.dtype == np.float64
    assert out.shape == ()
    assert float(out) == expected


@pytest.mark.parametrize(
    "state, goal, gamma_s, expected",
    [
        (3, 3, 0.9, 0.0),  # at the goal: 0
        (2, 3, 0.9, 0.9),  # elsewhere: gamma_ext(s)
        (2, 3, 0.0, 0.0),  # externally terminal elsewhere
        (3, 3, 0.0, 0.0),
        (1, 4, 0.37, 0.37),
    ],
)
def test_pseudo_discount_scalar(state, goal, gamma_s, expected):
    out = pseudo_discount(np.array(state), np.array(goal), gamma_s)
    assert out.dtype == np.float64
    assert float(out) == expected


def test_pseudo_reward_broadcasting():
    next_state = np.array([[0, 1, 2], [2, 2, 0]])  # (2, 3)
    goals = np.array([0, 2])[:, None, None]  # (2, 1, 1)
    gamma_s = np.array([0.9, 0.0, 0.9])  # (3,): gamma_ext of the state left, per column
    out = pseudo_reward(next_state, goals, gamma_s)
    assert out.shape == (2, 2, 3)
    expected = np.zeros((2, 2, 3))
    for gi, g in enumerate([0, 2]):
        for i in range(2):
            for j in range(3):
                expected[gi, i, j] = float(next_state[i, j] == g and gamma_s[j] != 0)
    np.testing.assert_array_equal(out, expected)
    # by hand: goal 0 hit at (0, 0) and (1, 2); goal 2 hit at (0, 2), (1, 0); (1, 1) has gamma 0
    assert out[0].tolist() == [[1, 0, 0], [0, 0, 1]]
    assert out[1].tolist() == [[0, 0, 1], [1, 0, 0]]


def test_pseudo_discount_broadcasting():
    state = np.arange(4)  # (4,)
    goals = np.array([1, 3])[:, None]  # (2, 1)
    gamma = np.array([0.9, 0.8, 0.0, 0.7])
    out = pseudo_discount(state, goals, gamma)
    assert out.shape == (2, 4)
    np.testing.assert_array_equal(out, [[0.9, 0.0, 0.0, 0.7], [0.9, 0.8, 0.0, 0.0]])


def test_scalar_gamma_broadcasts_over_arrays():
    out = pseudo_discount(np.array([0, 1, 2]), np.array(1), 0.5)
    np.testing.assert_array_equal(out, [0.5, 0.0, 0.5])
    out = pseudo_reward(np.array([0, 1, 2]), np.array(1), 0.5)
    np.testing.assert_array_equal(out, [0.0, 1.0, 0.0])


def test_incompatible_shapes_raise():
    with pytest.raises(ValueError):
        pseudo_reward(np.zeros(3, int), np.zeros(4, int), 0.9)
    with pytest.raises(ValueError):
        pseudo_discount(np.zeros(3, int), np.zeros(2, int), np.ones(3))
