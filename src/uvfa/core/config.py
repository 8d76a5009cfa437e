"""Typed configs: one frozen dataclass per ``params.yaml`` section.

Each field's meaning is its attribute docstring (the string right below it); docs/params.md is
generated from these by scripts/params_doc.py.

``from_mapping`` builds a config from a plain mapping, refusing unknown keys and
values outside their allowed range with a :class:`~uvfa.core.errors.ConfigError` that
names the param (``section.key``) and what is allowed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping, TypeVar

from uvfa.core.errors import ConfigError
from uvfa.core.validate import (
    check_choice,
    check_half_open_unit,
    check_open_unit,
    check_positive,
    check_positive_int,
    check_seed,
)

C = TypeVar("C")

DEVICES = ("cpu", "cuda")
FEATURES = ("coords", "onehot", "observation")


@dataclass(frozen=True)
class EnvConfig:
    """``env``: which gridworld, and its external discount."""

    name: str = "four_rooms"
    """``four_rooms``; ``file`` (a gridworld layout file, ``env.layout_file``); a built-in LavaWorld:
    ``one_room_7x7``, ``two_rooms_7x7``, ``three_rooms_7x7``, ``two_rooms_10x10``; or ``lava_file`` (a LavaWorld
    layout file) (uvfa.envs.world)."""
    layout_file: str = "layouts/example.txt"
    """layout file under ``layouts/``, used when ``name`` is ``file`` (gridworld: ``w`` wall, space free) or
    ``lava_file`` (LavaWorld: ``w . L D E``, see uvfa.envs.lavaworld)."""
    gamma: float = 0.9
    """external discount gamma_ext, in (0, 1); the paper does not state it for gridworlds (0.95 only for Ms Pacman)."""

    def validate(self) -> None:
        check_open_unit("env.gamma", self.gamma)


@dataclass(frozen=True)
class GenerateConfig:
    """``generate``: the behaviour policy's history (Algorithm 1, lines 2-5)."""

    steps: int = 20000
    """b1: transitions logged by the uniform random behaviour policy."""
    episode_length: int = 100
    """steps before the episode is cut and the agent restarts at a uniformly drawn state."""
    seed: int = 0
    """seed of the behaviour policy's actions and of the restarts."""

    def validate(self) -> None:
        check_positive_int("generate.steps", self.steps)
        check_positive_int("generate.episode_length", self.episode_length)
        check_seed("generate.seed", self.seed)


@dataclass(frozen=True)
class HordeConfig:
    """``horde``: one tabular or neural Q-learning demon per training goal (Algorithm 1, lines 6-10)."""

    train_goal_fraction: float = 0.5
    """fraction of states drawn (seeded) as training goals G_T, one demon each; the rest are test goals; in (0, 1)."""
    demons: str = "tabular"
    """``tabular`` (one table per goal over state indices) or ``neural`` (Q-networks over the logged pixel
    observations: one shared MLP torso with a 4-action head per demon; uvfa.learn.neural_horde)."""
    updates: int = 1000000
    """b2 of tabular demons: demon updates, each on a random transition and a random training goal."""
    lr: float = 0.5
    """tabular Q-learning step size alpha, in (0, 1] (the paper does not state it)."""
    seed: int = 1
    """seed of the goal split, the update draws and the neural demons' initialisation."""
    neural_updates: int = 5000
    """b2 of neural demons: minibatch updates, each updating every demon on ``neural_batch_size`` transitions."""
    neural_batch_size: int = 32
    """B: transitions per neural update."""
    neural_lr: float = 0.001
    """Adam learning rate of the neural demons."""
    neural_hidden: int = 128
    """width of the two hidden ReLU layers of the neural demons' shared torso."""
    neural_loss: str = "huber"
    """TD loss of the neural demons: ``huber`` | ``mse``."""
    neural_target_update_every: int = 500
    """0 = no target network; k = targets from a copy refreshed every k updates (neural demons)."""
    device: str = "cpu"
    """``cpu`` | ``cuda``, for the neural demons."""

    def validate(self) -> None:
        check_open_unit("horde.train_goal_fraction", self.train_goal_fraction)
        check_choice("horde.demons", self.demons, ("tabular", "neural"))
        check_positive_int("horde.updates", self.updates)
        check_half_open_unit("horde.lr", self.lr)
        check_seed("horde.seed", self.seed)
        check_positive_int("horde.neural_updates", self.neural_updates)
        check_positive_int("horde.neural_batch_size", self.neural_batch_size)
        check_positive("horde.neural_lr", self.neural_lr)
        check_positive_int("horde.neural_hidden", self.neural_hidden)
        check_choice("horde.neural_loss", self.neural_loss, ("huber", "mse"))
        if isinstance(self.neural_target_update_every, bool) or self.neural_target_update_every < 0:
            raise ConfigError(
                f"horde.neural_target_update_every: must be an integer >= 0, got {self.neural_target_update_every!r}"
            )
        check_choice("horde.device", self.device, DEVICES)


@dataclass(frozen=True)
class FactoriseConfig:
    """``factorise``: rank-n factorisation M ~ phi_hat^T psi_hat (Algorithm 1, line 17)."""

    rank: int = 7
    """n: the embedding dimension, 1 <= n <= min(#transitions, #training goals)."""

    def validate(self) -> None:
        check_positive_int("factorise.rank", self.rank, what="an integer >= 1")


@dataclass(frozen=True)
class RegressConfig:
    """``regress``: embedding networks phi(s, a), psi(g) regressed onto phi_hat, psi_hat (lines 18-24)."""

    steps: int = 10000
    """b3: regression updates, each a minibatch for phi and one for psi."""
    lr: float = 0.005
    """Adam learning rate (supplement B: 0.005)."""
    batch_size: int = 20
    """minibatch size (supplement B: 20)."""
    hidden: int = 128
    """width of each of the two hidden ReLU layers of phi and of psi (supplement B: 128)."""
    state_features: str = "onehot"
    """state input of phi: ``onehot`` (of the cell), ``coords`` (row, col scaled to [0, 1], and the room in
    multi-room worlds) or ``observation`` (the flattened pixel observation, section 4.2); joined with a one-hot of
    the action (uvfa.envs.world.World.features)."""
    goal_features: str = "coords"
    """goal input of psi, the same kinds: ``onehot``, ``coords`` or ``observation`` (the goal as a desired state
    grid)."""
    seed: int = 2
    """seed of initialisation and minibatch draws."""
    device: str = "cpu"
    """``cpu`` | ``cuda`` (an error if no CUDA device is present)."""
    log_every: int = 100
    """steps per point of the loss curve."""

    def validate(self) -> None:
        check_positive_int("regress.steps", self.steps)
        check_positive("regress.lr", self.lr)
        check_positive_int("regress.batch_size", self.batch_size)
        check_positive_int("regress.hidden", self.hidden)
        check_choice("regress.state_features", self.state_features, FEATURES)
        check_choice("regress.goal_features", self.goal_features, FEATURES)
        check_seed("regress.seed", self.seed)
        check_choice("regress.device", self.device, DEVICES)
        check_positive_int("regress.log_every", self.log_every)


@dataclass(frozen=True)
class EvaluateConfig:
    """``evaluate``: MSE against Q* and policy quality (supplement A)."""

    tau: float = 0.05
    """soft-max temperature of the policy-quality criterion, > 0 (supplement A: 0.05)."""
    figure_goals: int = 3
    """number of test goals drawn in the value-map figure (reports/figures/value_maps.png)."""
    device: str = "cpu"
    """``cpu`` | ``cuda``."""

    def validate(self) -> None:
        check_positive("evaluate.tau", self.tau)
        check_positive_int("evaluate.figure_goals", self.figure_goals, what="an integer >= 1")
        check_choice("evaluate.device", self.device, DEVICES)


@dataclass(frozen=True)
class BootstrapStageConfig:
    """``bootstrap``: a Q-form UVFA learned straight from the MCAP history by Equation 1 (section 5.3).

    No Horde: for a random transition and a random goal, Q(s_t, a_t, g) moves toward
    r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g) (uvfa.learn.bootstrap.train_bootstrap). Goals are all states.
    """

    steps: int = 10000
    """updates (the paper: 10^4 for Fig. 11)."""
    batch_size: int = 16
    """transitions per update."""
    goal_batch: int = 1000
    """0 = one random goal per transition (Equation 1's sampling taken literally); k >= 1 = k distinct random goals
    shared by the batch's transitions, capped at the number of goals. The default 1000 means all goals: every
    transition then carries the reward of the goal it reached, which the literal sampling almost never draws
    (measured in the README)."""
    lr: float = 0.001
    """Adam learning rate."""
    target_update_every: int = 0
    """0 = targets from the model itself; k = from a copy refreshed every k updates."""
    held_out_fraction: float = 0.25
    """seeded fraction of (s, g) pairs never updated, in [0, 1)."""
    h: str = "distance"
    """``distance`` (h = gamma_h ** ||phi(s, a) - psi(g)||_2, in (0, 1]) | ``dot``."""
    gamma_h: float = 0.9
    """base of the distance h, in (0, 1)."""
    rank: int = 15
    """n: the embedding size."""
    hidden: int = 128
    """width of the two hidden ReLU layers of phi and psi."""
    state_features: str = "onehot"
    """state input of phi: ``onehot`` | ``coords`` | ``observation``, as in ``regress``."""
    goal_features: str = "onehot"
    """goal input of psi: ``onehot`` | ``coords`` | ``observation``, as in ``regress``."""
    tau: float = 0.05
    """policy-quality temperature."""
    seed: int = 3
    """seed of initialisation, the held-out pairs and the minibatches."""
    device: str = "cpu"
    """``cpu`` | ``cuda``."""
    log_every: int = 100
    """updates per point of the loss curve (reports/bootstrap/loss.csv)."""

    def validate(self) -> None:
        check_positive_int("bootstrap.steps", self.steps)
        check_positive_int("bootstrap.batch_size", self.batch_size)
        if isinstance(self.goal_batch, bool) or self.goal_batch < 0:
            raise ConfigError(f"bootstrap.goal_batch: must be an integer >= 0, got {self.goal_batch!r}")
        check_positive("bootstrap.lr", self.lr)
        if isinstance(self.target_update_every, bool) or self.target_update_every < 0:
            raise ConfigError(
                f"bootstrap.target_update_every: must be an integer >= 0, got {self.target_update_every!r}"
            )
        if not 0.0 <= self.held_out_fraction < 1.0:
            raise ConfigError(f"bootstrap.held_out_fraction: must lie in [0, 1), got {self.held_out_fraction}")
        check_choice("bootstrap.h", self.h, ("distance", "dot"))
        check_open_unit("bootstrap.gamma_h", self.gamma_h)
        check_positive_int("bootstrap.rank", self.rank)
        check_positive_int("bootstrap.hidden", self.hidden)
        check_choice("bootstrap.state_features", self.state_features, FEATURES)
        check_choice("bootstrap.goal_features", self.goal_features, FEATURES)
        check_positive("bootstrap.tau", self.tau)
        check_seed("bootstrap.seed", self.seed)
        check_choice("bootstrap.device", self.device, DEVICES)
        check_positive_int("bootstrap.log_every", self.log_every)


SECTIONS: dict[str, type] = {
    "env": EnvConfig,
    "generate": GenerateConfig,
    "horde": HordeConfig,
    "factorise": FactoriseConfig,
    "regress": RegressConfig,
    "evaluate": EvaluateConfig,
    "bootstrap": BootstrapStageConfig,
}


def from_mapping(cls: type[C], section: str, values: Mapping[str, Any] | None) -> C:
    """Build and validate ``cls`` from ``values`` (the ``section`` of params.yaml)."""
    if values is None:
        values = {}
    if not isinstance(values, Mapping):
        raise ConfigError(f"{section}: expected a mapping of keys to values, got {type(values).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(f"{section}.{unknown[0]}: unknown key; allowed keys of '{section}' are {', '.join(fields)}")
    kwargs = {}
    for name, value in values.items():
        kwargs[name] = _coerce(f"{section}.{name}", value, type(getattr(cls(), name)))
    config = cls(**kwargs)
    config.validate()
    return config


def _coerce(param: str, value: Any, kind: type) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{param}: must be true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{param}: must be an integer, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{param}: must be a number, got {value!r}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{param}: must be a string, got {value!r}")
        return value
    if kind is tuple:  # a sweep: a non-empty list of numbers, or of strings
        numbers = isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        )
        strings = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
        if not value or not (numbers or strings):
            raise ConfigError(f"{param}: must be a non-empty list of numbers or of names, got {value!r}")
        if len(set(value)) != len(value):
            raise ConfigError(f"{param}: has repeated values {value!r}")
        return tuple(value)
    raise TypeError(kind)  # pragma: no cover - a dataclass field of another type
