"""uvfa.learn.td, the one TD core: the Q-learning target (Algorithm 1 line 9, Equation 1) by hand on
numpy and torch, the three TD losses by hand, the target network, the divergence guard, and the
checks at the door."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

import uvfa.learn as learn
import uvfa.learn.bootstrap as bootstrap
import uvfa.learn.neural_horde as neural_horde
from uvfa.core.errors import UvfaError
from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.learn.td import (
    TD_LOSSES,
    DivergenceError,
    DivergenceGuard,
    TargetNetwork,
    params_finite,
    q_learning_target,
    td_loss,
)

# Three transitions, two actions: an ordinary one (gamma 0.9), one entering the goal (gamma_g = 0,
# r = 1) and one with gamma 0.5. Targets by hand: 0.9 * 0.5, 1 + 0 * 0.9, 0.5 * 0.4.
Q_NEXT = [[0.2, 0.5], [0.9, 0.1], [0.4, 0.4]]
REWARD = [0.0, 1.0, 0.0]
DISCOUNT = [0.9, 0.0, 0.5]
TARGET = [0.45, 1.0, 0.2]


# --- q_learning_target -------------------------------------------------------------------------


def test_target_by_hand_numpy():
    y = q_learning_target(np.array(Q_NEXT), np.array(REWARD), np.array(DISCOUNT))
    assert isinstance(y, np.ndarray) and y.dtype == np.float64 and y.shape == (3,)
    np.testing.assert_allclose(y, TARGET, rtol=0, atol=1e-15)


def test_target_by_hand_torch_equals_numpy():
    y = q_learning_target(torch.tensor(Q_NEXT), torch.tensor(REWARD), torch.tensor(DISCOUNT))
    assert isinstance(y, torch.Tensor) and y.dtype == torch.float32 and tuple(y.shape) == (3,)
    torch.testing.assert_close(y, torch.tensor(TARGET))
    y64 = q_learning_target(
        torch.tensor(Q_NEXT, dtype=torch.float64),
        torch.tensor(REWARD, dtype=torch.float64),
        torch.tensor(DISCOUNT, dtype=torch.float64),
    )
    # The same formula on either kind of array: bit-identical in float64.
    assert np.array_equal(y64.numpy(), q_learning_target(np.array(Q_NEXT), np.array(REWARD), np.array(DISCOUNT)))


def test_at_the_goal_the_target_is_the_reward_alone():
    """gamma_g(g) = 0: whatever Q(g, ., g) holds (here huge), the target is r_g exactly."""
    q_next = np.array([[1e6, -3.0], [7.0, 2.0]])
    reward, discount = np.array([1.0, 0.0]), np.array([0.0, 0.0])
    assert np.array_equal(q_learning_target(q_next, reward, discount), [1.0, 0.0])


def test_target_with_section_4_pseudo_reward_and_discount():
    """The chain 0 - 1 - 2, goal 2, gamma_ext = 0.9 except where noted; Q(s', a', g) = 0.1 s' + 0.01 a'.

    0 -> 1: r = 0, gamma_g(1) = 0.9: y = 0.9 * max(0.1, 0.11) = 0.099.
    1 -> 2 (the goal): r = 1, gamma_g(2) = 0: y = 1.
    1 -> 2 leaving an externally terminal state (gamma_ext(1) = 0): r = 0, gamma_g(2) = 0: y = 0.
    """
    state_discount = np.array([0.9, 0.9, 0.0])  # gamma_ext(s_t)
    next_state = np.array([1, 2, 2])
    discount_ext = np.array([0.9, 0.9, 0.9])  # gamma_ext(s_{t+1})
    goal = 2
    reward = pseudo_reward(next_state, goal, state_discount)
    discount = pseudo_discount(next_state, goal, discount_ext)
    q_next = 0.1 * next_state[:, None] + 0.01 * np.arange(2)[None, :]
    y = q_learning_target(q_next, reward, discount)
    np.testing.assert_allclose(y, [0.9 * 0.11, 1.0, 0.0], rtol=0, atol=1e-15)
    assert y[1] == 1.0 and y[2] == 0.0


def test_target_leading_shapes():
    """() for one transition, (K, B) for K goals by B transitions; the max is over the last axis."""
    y = q_learning_target(np.array([0.3, 0.8, 0.1]), np.float64(0.0), np.float64(0.5))
    assert np.ndim(y) == 0 and y == 0.4
    q = torch.arange(24, dtype=torch.float32).reshape(2, 3, 4)  # max over a' is the last entry: 4 k + 3
    y = q_learning_target(q, torch.zeros(2, 3), torch.full((2, 3), 0.5))
    assert torch.equal(y, 0.5 * torch.tensor([[3.0, 7.0, 11.0], [15.0, 19.0, 23.0]]))


def test_validate_false_is_the_same_formula():
    args = np.array(Q_NEXT), np.array(REWARD), np.array(DISCOUNT)
    assert np.array_equal(q_learning_target(*args, validate=False), q_learning_target(*args))


@pytest.mark.parametrize(
    "q_next, reward, discount, message",
    [
        (np.float64(1.0), np.float64(0.0), np.float64(0.9), r"q_next must be \(\.\.\., A\)"),
        (np.zeros((3, 0)), np.zeros(3), np.zeros(3), r"A >= 1 actions"),
        (
            np.zeros((3, 2)),
            np.zeros(2),
            np.zeros(3),
            r"reward and discount must be q_next's shape .*\(3,\), got \(2,\)",
        ),
        (np.zeros((3, 2)), np.zeros(3), np.zeros((3, 1)), r"reward and discount must be .* got \(3,\) and \(3, 1\)"),
        (np.zeros(3), np.zeros(3), np.zeros(3), r"reward and discount must be q_next's shape .*\(\)"),
        (torch.zeros(3, 2), np.zeros(3), torch.zeros(3), "all torch tensors or all numpy arrays"),
        (np.zeros((3, 2)), torch.zeros(3), np.zeros(3), "all torch tensors or all numpy arrays"),
        (np.zeros((3, 2), dtype=np.int64), np.zeros(3), np.zeros(3), "q_next must hold floats"),
        (torch.zeros(3, 2), torch.zeros(3, dtype=torch.int64), torch.zeros(3), "reward must hold floats"),
        (np.zeros((3, 2)), [0.0, 0.0, 0.0], np.zeros(3), "reward must be a numpy array or torch tensor, got list"),
    ],
)
def test_target_bad_inputs(q_next, reward, discount, message):
    with pytest.raises(ValueError, match=message):
        q_learning_target(q_next, reward, discount)


# --- td_loss -----------------------------------------------------------------------------------

DELTA = [-3.0, -1.0, -0.5, 0.0, 0.5, 2.0]


@pytest.mark.parametrize(
    "kind, expected",
    [
        ("mse", [4.5, 0.5, 0.125, 0.0, 0.125, 2.0]),  # 0.5 d^2
        ("huber", [2.5, 0.5, 0.125, 0.0, 0.125, 1.5]),  # 0.5 d^2 for |d| <= 1, |d| - 0.5 beyond
        ("squared", [9.0, 1.0, 0.25, 0.0, 0.25, 4.0]),  # d^2
    ],
)
def test_td_loss_by_hand(kind, expected):
    delta = torch.tensor(DELTA)
    out = td_loss(delta, kind)
    assert out.shape == delta.shape and out.dtype == torch.float32
    assert torch.equal(out, torch.tensor(expected))  # exact: every value is a short binary fraction


def test_td_loss_kinds_and_bad_inputs():
    assert TD_LOSSES == ("huber", "mse", "squared")
    with pytest.raises(ValueError, match="loss must be one of huber, mse, squared, got 'l1'"):
        td_loss(torch.zeros(2), "l1")
    with pytest.raises(ValueError, match="delta must be a floating torch tensor, got ndarray"):
        td_loss(np.zeros(2), "mse")
    with pytest.raises(ValueError, match="delta must be a floating torch tensor"):
        td_loss(torch.zeros(2, dtype=torch.int64), "huber")


def test_td_loss_gradient_is_the_td_error():
    """mse: d/dQ 0.5 (Q - y)^2 = Q - y; huber clips it to [-1, 1]; squared doubles it."""
    for kind, expected in (("mse", DELTA), ("huber", [-1.0, -1.0, -0.5, 0.0, 0.5, 1.0]), ("squared", None)):
        delta = torch.tensor(DELTA, requires_grad=True)
        td_loss(delta, kind).sum().backward()
        want = torch.tensor(expected) if expected is not None else 2 * torch.tensor(DELTA)
        assert torch.equal(delta.grad, want), kind


# --- target network ----------------------------------------------------------------------------


def test_target_network_is_the_model_without_a_period():
    model = nn.Linear(2, 1)
    target = TargetNetwork(model, 0)
    assert target.net is model and target.frozen is None
    target.refresh(5)  # nothing to refresh
    assert target.net is model


def test_target_network_is_frozen_between_refreshes():
    model = nn.Linear(2, 1)
    target = TargetNetwork(model, 2)
    assert target.net is not model and not any(p.requires_grad for p in target.net.parameters())
    before = target.net.weight.detach().clone()
    with torch.no_grad():
        model.weight.add_(1.0)
    target.refresh(1)  # 1 % 2 != 0: still the old copy
    assert torch.equal(target.net.weight, before)
    target.refresh(2)
    assert torch.equal(target.net.weight, model.weight.detach())
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="every must be an integer >= 0"):
            TargetNetwork(model, bad)


# --- the divergence guard ----------------------------------------------------------------------


def test_params_finite():
    w = [torch.ones(3), torch.zeros(2, 2)]
    assert params_finite(w) and params_finite([])
    assert not params_finite([torch.ones(3), torch.tensor([0.0, float("nan")])])
    assert not params_finite([torch.tensor([float("inf"), 1.0])])
    assert not params_finite([torch.tensor([float("inf")]), torch.tensor([float("-inf")])])  # sum NaN
    # Finite weights whose sum overflows float32 are finite: checked entry by entry.
    huge = torch.full((4,), 3e38)
    assert not torch.isfinite(huge.sum()) and params_finite([huge])
    model = nn.Linear(3, 2)
    assert params_finite(model.parameters())


def test_guard_passes_finite_values_and_keeps_the_history():
    config = object()
    guard = DivergenceGuard("tabular", config)
    assert guard.loss(1, torch.tensor(0.25)) == 0.25
    assert guard.loss(2, torch.tensor(1.5, requires_grad=True)) == 1.5
    guard.params(2, nn.Linear(2, 2).parameters())
    assert guard.loss_history == [0.25, 1.5]


def test_guard_raises_on_a_non_finite_loss():
    config = object()
    guard = DivergenceGuard("direct bootstrapping", config, unit="step")
    guard.loss(1, torch.tensor(0.5))
    with pytest.raises(DivergenceError, match=r"^direct bootstrapping diverged at step 2: the TD loss is inf$") as info:
        guard.loss(2, torch.tensor(float("inf")))
    err = info.value
    assert isinstance(err, UvfaError)
    assert err.step == 2 and err.loss_history == [0.5, float("inf")] and err.config is config


def test_guard_raises_on_nan_params():
    model = nn.Linear(2, 2)
    with torch.no_grad():
        model.weight[0, 1] = float("nan")
    config = object()
    guard = DivergenceGuard("neural horde", config)
    guard.loss(1, torch.tensor(0.125))
    with pytest.raises(
        DivergenceError, match="^neural horde diverged at update 1: a parameter became non-finite"
    ) as info:
        guard.params(1, model.parameters())
    assert info.value.step == 1 and info.value.loss_history == [0.125] and info.value.config is config


def test_guard_checks_params_every_k_updates_and_at_the_last():
    model = nn.Linear(2, 2)
    with torch.no_grad():
        model.weight[0, 1] = float("nan")
    guard = DivergenceGuard("direct bootstrapping", object(), unit="step", check_every=4)
    for step in (1, 2, 3, 5):
        guard.params(step, model.parameters())  # not a multiple of 4: not checked
    with pytest.raises(DivergenceError, match="diverged at step 4: a parameter"):
        guard.params(4, model.parameters())
    with pytest.raises(DivergenceError, match="diverged at step 7: a parameter"):
        guard.params(7, model.parameters(), last=True)
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="check_every must be an integer >= 1"):
            DivergenceGuard("x", None, check_every=bad)


# --- one definition, re-exported -----------------------------------------------------------------


def test_the_learners_use_the_one_core():
    assert bootstrap.DivergenceError is DivergenceError and neural_horde.DivergenceError is DivergenceError
    assert bootstrap.bootstrap_targets is q_learning_target
    assert neural_horde.td_loss is td_loss
    for name in (
        "DivergenceError",
        "DivergenceGuard",
        "TargetNetwork",
        "params_finite",
        "q_learning_target",
        "td_loss",
    ):
        assert name in learn.__all__ and getattr(learn, name) is getattr(learn.td, name)
