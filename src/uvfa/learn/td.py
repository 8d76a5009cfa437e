"""The one TD core of the three Q-learning learners: the tabular Horde (:mod:`uvfa.learn.horde`,
Algorithm 1 lines 6-10), the neural Horde (:mod:`uvfa.learn.neural_horde`, section 5.1) and direct
bootstrapping of a UVFA (:mod:`uvfa.learn.bootstrap`, section 5.3, Equation 1).

All three move Q(s_t, a_t, g) toward the same Q-learning target (Algorithm 1 line 9; Equation 1)

    y = r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g)

with section 4's pseudo-reward r_g = R_g(s_t, a_t, s_{t+1}) (1 iff s_{t+1} = g and
gamma_ext(s_t) != 0) and pseudo-discount gamma_g(s_{t+1}) (0 at s_{t+1} = g, else
gamma_ext(s_{t+1})), both given as data (:func:`uvfa.core.goals.pseudo_reward` and
:func:`uvfa.core.goals.pseudo_discount` compute them): at the goal the target is the reward alone.

    q_learning_target  the target y, on numpy arrays (tabular demons) or torch tensors (networks)
    td_loss            the elementwise loss of TD errors delta = Q - y: huber, mse (0.5 delta^2), squared
    TargetNetwork      Q^target: the model itself, or a frozen copy refreshed every k updates (DQN)
    params_finite      True iff every parameter entry is finite
    DivergenceGuard    records each update's loss, raises DivergenceError at the first non-finite
                       loss or parameter

The learning curves of the neural learners are :class:`uvfa.learn.training.Recorder`'s
:class:`uvfa.learn.training.LearningCurve`.
"""

from __future__ import annotations

import copy
import math
import sys
from typing import TYPE_CHECKING, Iterable

import numpy as np

from uvfa.core.errors import UvfaError

# torch is imported where a tensor is handled, not here: the tabular Horde uses q_learning_target on numpy arrays,
# and a stage that runs only it should not pay torch's import (~4 s on a 2-core machine).
if TYPE_CHECKING:
    import torch
    from torch import nn

#: The kinds of :func:`td_loss`.
TD_LOSSES = ("huber", "mse", "squared")

__all__ = [
    "TD_LOSSES",
    "DivergenceError",
    "DivergenceGuard",
    "TargetNetwork",
    "params_finite",
    "q_learning_target",
    "td_loss",
]


# ---------------------------------------------------------------------------------------------
# The target
# ---------------------------------------------------------------------------------------------


def q_learning_target(q_next, reward, discount, validate: bool = True):
    """The Q-learning target of Algorithm 1 line 9 and Equation 1 (section 5.3):

        y = r_g + gamma_g(s_{t+1}) * max_a' Q(s_{t+1}, a', g)

    q_next: (..., A) Q(s_{t+1}, ., g), the values of the state entered (of the target network, if
    any); reward: (...) r_g = R_g(s_t, a_t, s_{t+1}); discount: (...) gamma_g(s_{t+1}), section 4's
    pseudo-discount (0 at s_{t+1} = g, so there y = r_g). The leading shape (...) is any batch of
    transitions and goals, () for one: (G, A) / (G,) for a round of tabular demons, (B, G, A) /
    (B, G) for a neural Horde, (B, A) / (B,) or (K, B, A) / (K, B) for a UVFA. Returns (...), in
    the inputs' dtype.

    All three floating point and of one kind: numpy arrays / scalars (float64 for the tabular
    demons) or torch tensors (computed as is: call it under no_grad for a semi-gradient target).
    Shapes must match exactly (no broadcasting); anything else is a ValueError. validate=False
    skips these checks (not the formula), for a hot loop that calls it on inputs of one shape and
    dtype and validated the first call (the tabular Horde: ~10 us a round). Pure.
    """
    is_tensor = _is_tensor(q_next)
    if validate:
        _check_target_inputs(is_tensor, q_next, reward, discount)
    best = q_next.amax(dim=-1) if is_tensor else q_next.max(axis=-1)
    return reward + discount * best


def _is_tensor(x) -> bool:
    """isinstance(x, torch.Tensor), without importing torch: if no module has imported it, x is no tensor."""
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def _check_target_inputs(is_tensor: bool, q_next, reward, discount) -> None:
    for name, x in (("q_next", q_next), ("reward", reward), ("discount", discount)):
        if _is_tensor(x) is not is_tensor:
            raise ValueError(
                "q_next, reward and discount must be all torch tensors or all numpy arrays, got "
                f"{type(q_next).__name__}, {type(reward).__name__} and {type(discount).__name__}"
            )
        if is_tensor:
            floating = x.is_floating_point()
        elif isinstance(x, (np.ndarray, np.generic)):
            floating = x.dtype.kind == "f"
        else:
            raise ValueError(f"{name} must be a numpy array or torch tensor, got {type(x).__name__}")
        if not floating:
            raise ValueError(f"{name} must hold floats, got dtype {x.dtype}")
    if q_next.ndim < 1 or q_next.shape[-1] < 1:
        raise ValueError(
            f"q_next must be (..., A) with A >= 1 actions on its last axis, got shape {tuple(q_next.shape)}"
        )
    lead = q_next.shape[:-1]
    if reward.shape != lead or discount.shape != lead:
        raise ValueError(
            f"reward and discount must be q_next's shape without its action axis, {tuple(lead)}, got "
            f"{tuple(reward.shape)} and {tuple(discount.shape)} (q_next {tuple(q_next.shape)})"
        )


# ---------------------------------------------------------------------------------------------
# The loss
# ---------------------------------------------------------------------------------------------


def td_loss(delta: torch.Tensor, kind: str) -> torch.Tensor:
    """Elementwise loss of TD errors delta = Q(s_t, a_t, g) - y (y from :func:`q_learning_target`).

    kind: 'mse' 0.5 delta^2 (so one plain SGD step on a one-hot demon is the tabular update
    Q <- Q + lr (y - Q) of Algorithm 1 line 10); 'huber' equal to it for |delta| <= 1 and
    |delta| - 0.5 beyond (DQN's error clipping; the neural Horde, section 5.1 / supplement C);
    'squared' delta^2, Equation 1's (Q - y)^2 as direct bootstrapping minimises it (section 5.3).
    delta: a floating tensor of any shape. Returns the same shape.
    """
    if kind not in TD_LOSSES:
        raise ValueError(f"loss must be one of {', '.join(TD_LOSSES)}, got {kind!r}")
    import torch

    if not isinstance(delta, torch.Tensor) or not delta.is_floating_point():
        raise ValueError(
            f"delta must be a floating torch tensor, got {type(delta).__name__} {getattr(delta, 'dtype', '')}"
        )
    if kind == "mse":
        return 0.5 * delta * delta
    if kind == "squared":
        return delta**2
    return torch.nn.functional.huber_loss(delta, torch.zeros_like(delta), reduction="none", delta=1.0)


# ---------------------------------------------------------------------------------------------
# The target network
# ---------------------------------------------------------------------------------------------


class TargetNetwork:
    """Q^target of the target (DQN's target network; sections 5.1 and 5.3).

    every = 0: ``net`` is the model itself (targets from the current weights); every = k > 0:
    ``net`` is a frozen copy (no gradient) taken now, refreshed by ``refresh(step)`` after every
    k-th update (step % k == 0).
    """

    def __init__(self, model: nn.Module, every: int):
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 0:
            raise ValueError(f"every must be an integer >= 0 (0 = no target network), got {every!r}")
        self.model, self.every = model, int(every)
        self.frozen = copy.deepcopy(model).requires_grad_(False) if self.every > 0 else None

    @property
    def net(self) -> nn.Module:
        """The network the targets are computed with."""
        return self.frozen if self.frozen is not None else self.model

    def refresh(self, step: int) -> None:
        """Called after update ``step`` (1-based): Q^target <- Q when step % every == 0."""
        if self.frozen is not None and step % self.every == 0:
            self.frozen.load_state_dict(self.model.state_dict())


# ---------------------------------------------------------------------------------------------
# The divergence guard
# ---------------------------------------------------------------------------------------------


class DivergenceError(UvfaError):
    """A TD learner diverged: its loss or a parameter became NaN or infinite.

    Attributes: ``step`` (the 1-based update at which it was seen), ``loss_history`` (list of the
    minibatch loss of every update up to and including ``step``) and ``config`` (the learner's
    config: a :class:`uvfa.learn.bootstrap.BootstrapConfig` or
    :class:`uvfa.learn.neural_horde.NeuralHordeConfig`). The caller should write no model.
    """

    def __init__(self, message: str, step: int, loss_history: list[float], config):
        super().__init__(message)
        self.step = step
        self.loss_history = loss_history
        self.config = config


def params_finite(params: Iterable[torch.Tensor]) -> bool:
    """True iff every entry of every tensor in ``params`` is finite (no NaN, no inf).

    One sum per tensor decides the usual case (~20x cheaper than isfinite().all() on the Atari
    torso): a finite total means every entry is finite. Only a non-finite total (a NaN or inf
    entry, or finite entries whose sum overflows) is checked entry by entry.
    """
    import torch

    params = [p.detach() for p in params]
    if not params or bool(torch.stack([p.sum() for p in params]).sum().isfinite()):
        return True
    return all(bool(p.isfinite().all()) for p in params)


class DivergenceGuard:
    """The divergence check of a TD learner: the loss at every update, the parameters every ``check_every``.

    learner: its name in the message ('neural horde'); unit: what a step is called ('update');
    config: carried by the DivergenceError. ``loss_history`` holds every update's loss. check_every: the
    parameters are checked after every ``check_every``-th update and after the last (``params(..., last=True)``);
    a parameter that turns non-finite in between makes the next loss non-finite, which the every-update loss check
    reports, so k > 1 only moves the report by at most k updates and the result of a run that does not diverge
    is the same.
    """

    def __init__(self, learner: str, config, unit: str = "update", check_every: int = 1):
        if isinstance(check_every, bool) or not isinstance(check_every, int) or check_every < 1:
            raise ValueError(f"check_every must be an integer >= 1, got {check_every!r}")
        self.learner, self.config, self.unit, self.check_every = learner, config, unit, check_every
        self.loss_history: list[float] = []

    def _fail(self, step: int, what: str) -> DivergenceError:
        return DivergenceError(
            f"{self.learner} diverged at {self.unit} {step}: {what}", step, self.loss_history, self.config
        )

    def loss(self, step: int, loss: torch.Tensor) -> float:
        """Record update ``step``'s (scalar) loss; return it as a float, or raise DivergenceError if
        it is not finite."""
        value = float(loss.detach())
        self.loss_history.append(value)
        if not math.isfinite(value):
            raise self._fail(step, f"the TD loss is {value}")
        return value

    def params(self, step: int, params: Iterable[torch.Tensor], last: bool = False) -> None:
        """After update ``step``'s optimiser step, when ``step`` is a multiple of ``check_every`` or ``last``:
        raise DivergenceError unless :func:`params_finite`."""
        if (step % self.check_every and not last) or params_finite(params):
            return
        raise self._fail(step, "a parameter became non-finite (NaN or inf)")
