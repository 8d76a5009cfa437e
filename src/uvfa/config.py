"""Typed configs: one frozen dataclass per ``params.yaml`` section.

``from_mapping`` builds a config from a plain mapping, refusing unknown keys and
values outside their allowed range with a :class:`~uvfa.errors.ConfigError` that
names the param (``section.key``) and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, TypeVar

from uvfa.errors import ConfigError

C = TypeVar("C")

DEVICES = ("cpu", "cuda")
FEATURES = ("coords", "onehot", "observation")


@dataclass(frozen=True)
class EnvConfig:
    """``env``: which gridworld, and its external discount.

    name: ``four_rooms``, ``file`` (a gridworld layout file), a built-in LavaWorld (``one_room_7x7``,
        ``two_rooms_7x7``, ``three_rooms_7x7``, ``two_rooms_10x10``) or ``lava_file`` (uvfa.envs).
    layout_file: layout file under ``layouts/``, used when name is ``file`` (gridworld: ``w`` wall,
        space free) or ``lava_file`` (LavaWorld: ``w . L D E``, see uvfa.lavaworld).
    gamma: external discount gamma_ext in (0, 1); the paper does not state it for gridworlds.
    """

    name: str = "four_rooms"
    layout_file: str = "layouts/example.txt"
    gamma: float = 0.9

    def validate(self) -> None:
        _open_unit("env.gamma", self.gamma)


@dataclass(frozen=True)
class GenerateConfig:
    """``generate``: the behaviour policy's history (Algorithm 1, lines 2-5).

    steps: b1, the number of transitions logged.
    episode_length: steps before the episode is cut and the agent restarts at a random state.
    seed: seed of the behaviour policy and the restarts.
    """

    steps: int = 20000
    episode_length: int = 100
    seed: int = 0

    def validate(self) -> None:
        _positive_int("generate.steps", self.steps)
        _positive_int("generate.episode_length", self.episode_length)
        _seed("generate.seed", self.seed)


@dataclass(frozen=True)
class HordeConfig:
    """``horde``: one tabular Q-learning demon per training goal (Algorithm 1, lines 6-10).

    train_goal_fraction: fraction of states drawn (seeded) as training goals G_T, in (0, 1).
    demons: ``tabular`` (one table per goal over state indices) or ``neural`` (Q-networks over the
        logged pixel observations, one shared MLP torso with a 4-action head per demon; uvfa.neural_horde).
    updates: b2 of tabular demons, the number of demon updates, each on a random transition and a random goal.
    lr: tabular Q-learning step size alpha in (0, 1] (the paper does not state it).
    seed: seed of the goal split, the update draws and the neural demons' initialisation.
    neural_updates: neural demons' minibatch updates (each updates every demon on B transitions).
    neural_batch_size: B, transitions per neural update.
    neural_lr: Adam learning rate of the neural demons.
    neural_hidden: width of the two hidden ReLU layers of the shared torso.
    neural_loss: ``huber`` or ``mse`` TD loss.
    neural_target_update_every: 0 = no target network, k = targets from a copy refreshed every k updates.
    device: ``cpu`` or ``cuda`` for the neural demons.
    """

    train_goal_fraction: float = 0.5
    demons: str = "tabular"
    updates: int = 1000000
    lr: float = 0.5
    seed: int = 1
    neural_updates: int = 5000
    neural_batch_size: int = 32
    neural_lr: float = 0.001
    neural_hidden: int = 128
    neural_loss: str = "huber"
    neural_target_update_every: int = 500
    device: str = "cpu"

    def validate(self) -> None:
        _open_unit("horde.train_goal_fraction", self.train_goal_fraction)
        _choice("horde.demons", self.demons, ("tabular", "neural"))
        _positive_int("horde.updates", self.updates)
        _half_open_unit("horde.lr", self.lr)
        _seed("horde.seed", self.seed)
        _positive_int("horde.neural_updates", self.neural_updates)
        _positive_int("horde.neural_batch_size", self.neural_batch_size)
        _positive_float("horde.neural_lr", self.neural_lr)
        _positive_int("horde.neural_hidden", self.neural_hidden)
        _choice("horde.neural_loss", self.neural_loss, ("huber", "mse"))
        if isinstance(self.neural_target_update_every, bool) or self.neural_target_update_every < 0:
            raise ConfigError(f"horde.neural_target_update_every: must be an integer >= 0, got {self.neural_target_update_every!r}")
        _choice("horde.device", self.device, DEVICES)


@dataclass(frozen=True)
class FactoriseConfig:
    """``factorise``: rank-n factorisation M ~ phi_hat^T psi_hat (Algorithm 1, line 17).

    rank: n, the embedding dimension; at most min(#transitions, #training goals).
    """

    rank: int = 7

    def validate(self) -> None:
        _positive_int("factorise.rank", self.rank, what="an integer >= 1")


@dataclass(frozen=True)
class RegressConfig:
    """``regress``: embedding networks phi(s, a), psi(g) regressed onto phi_hat, psi_hat (lines 18-24).

    steps: b3, the number of regression updates (each a minibatch for phi and one for psi).
    lr: Adam learning rate (supplement B: 0.005).
    batch_size: minibatch size (supplement B: 20).
    hidden: width of each of the two hidden ReLU layers (supplement B: 128).
    state_features: state input of phi, ``onehot`` (of the cell), ``coords`` (normalised row, col, and
        room in multi-room worlds) or ``observation`` (the flattened pixel observation, section 4.2);
        phi's input is these features joined with a one-hot of the action (uvfa.envs.World.features).
    goal_features: goal input of psi, the same kinds: ``observation`` is the goal as a desired state grid.
    seed: seed of initialisation and minibatch draws.
    device: ``cpu`` or ``cuda``.
    log_every: steps per point of the loss curve.
    """

    steps: int = 10000
    lr: float = 0.005
    batch_size: int = 20
    hidden: int = 128
    state_features: str = "onehot"
    goal_features: str = "coords"
    seed: int = 2
    device: str = "cpu"
    log_every: int = 100

    def validate(self) -> None:
        _positive_int("regress.steps", self.steps)
        _positive_float("regress.lr", self.lr)
        _positive_int("regress.batch_size", self.batch_size)
        _positive_int("regress.hidden", self.hidden)
        _choice("regress.state_features", self.state_features, FEATURES)
        _choice("regress.goal_features", self.goal_features, FEATURES)
        _seed("regress.seed", self.seed)
        _choice("regress.device", self.device, DEVICES)
        _positive_int("regress.log_every", self.log_every)


@dataclass(frozen=True)
class EvaluateConfig:
    """``evaluate``: MSE against Q* and policy quality (supplement A).

    tau: soft-max temperature of the policy-quality criterion (supplement A: 0.05).
    figure_goals: number of test goals drawn in the value-map figure.
    device: ``cpu`` or ``cuda``.
    """

    tau: float = 0.05
    figure_goals: int = 3
    device: str = "cpu"

    def validate(self) -> None:
        _positive_float("evaluate.tau", self.tau)
        _positive_int("evaluate.figure_goals", self.figure_goals, what="an integer >= 1")
        _choice("evaluate.device", self.device, DEVICES)


@dataclass(frozen=True)
class BootstrapStageConfig:
    """``bootstrap``: a Q-form UVFA learned straight from the MCAP history by Equation 1 (section 5.3).

    No Horde: for a random transition and a random goal, Q(s_t, a_t, g) moves toward
    r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g) (uvfa.bootstrap.train_bootstrap). Goals are all states.
    steps: updates (the paper: 10^4 for Fig. 11); batch_size: transitions per update; goal_batch: 0 = one
    random goal per transition (Equation 1's sampling taken literally), k >= 1 = k distinct random goals
    shared by the batch's transitions, capped at the number of goals (the default 1000 means all goals:
    every transition then carries the reward of the goal it reached, which the literal sampling almost
    never draws; measured in the README); lr: Adam learning rate; target_update_every: 0 = targets from the model itself, k =
    from a copy refreshed every k updates; held_out_fraction: seeded fraction of (s, g) pairs never
    updated, in [0, 1); h: ``distance`` (h = gamma ** ||phi(s, a) - psi(g)||_2, in (0, 1], the default)
    or ``dot``; gamma_h: the base of the distance h; rank: n, the embedding size; hidden: width of
    the two hidden ReLU layers; state_features / goal_features: as in ``regress``; tau: policy-quality
    temperature; seed; device; log_every: updates per point of the loss curve.
    """

    steps: int = 10000
    batch_size: int = 16
    goal_batch: int = 1000
    lr: float = 0.001
    target_update_every: int = 0
    held_out_fraction: float = 0.25
    h: str = "distance"
    gamma_h: float = 0.9
    rank: int = 15
    hidden: int = 128
    state_features: str = "onehot"
    goal_features: str = "onehot"
    tau: float = 0.05
    seed: int = 3
    device: str = "cpu"
    log_every: int = 100

    def validate(self) -> None:
        _positive_int("bootstrap.steps", self.steps)
        _positive_int("bootstrap.batch_size", self.batch_size)
        if isinstance(self.goal_batch, bool) or self.goal_batch < 0:
            raise ConfigError(f"bootstrap.goal_batch: must be an integer >= 0, got {self.goal_batch!r}")
        _positive_float("bootstrap.lr", self.lr)
        if isinstance(self.target_update_every, bool) or self.target_update_every < 0:
            raise ConfigError(f"bootstrap.target_update_every: must be an integer >= 0, got {self.target_update_every!r}")
        if not 0.0 <= self.held_out_fraction < 1.0:
            raise ConfigError(f"bootstrap.held_out_fraction: must lie in [0, 1), got {self.held_out_fraction}")
        _choice("bootstrap.h", self.h, ("distance", "dot"))
        _open_unit("bootstrap.gamma_h", self.gamma_h)
        _positive_int("bootstrap.rank", self.rank)
        _positive_int("bootstrap.hidden", self.hidden)
        _choice("bootstrap.state_features", self.state_features, FEATURES)
        _choice("bootstrap.goal_features", self.goal_features, FEATURES)
        _positive_float("bootstrap.tau", self.tau)
        _seed("bootstrap.seed", self.seed)
        _choice("bootstrap.device", self.device, DEVICES)
        _positive_int("bootstrap.log_every", self.log_every)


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
        raise ConfigError(
            f"{section}.{unknown[0]}: unknown key; allowed keys of '{section}' are {', '.join(fields)}"
        )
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
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        strings = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
        if not value or not (numbers or strings):
            raise ConfigError(f"{param}: must be a non-empty list of numbers or of names, got {value!r}")
        if len(set(value)) != len(value):
            raise ConfigError(f"{param}: has repeated values {value!r}")
        return tuple(value)
    raise TypeError(kind)  # pragma: no cover - a dataclass field of another type


def _positive_int(param: str, value: int, what: str = "a positive integer") -> None:
    if value < 1:
        raise ConfigError(f"{param}: must be {what}, got {value}")


def _positive_float(param: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{param}: must be a number > 0, got {value}")


def _open_unit(param: str, value: float) -> None:
    if not (0.0 < value < 1.0):
        raise ConfigError(f"{param}: must lie in (0, 1), got {value}")


def _half_open_unit(param: str, value: float) -> None:
    if not (0.0 < value <= 1.0):
        raise ConfigError(f"{param}: must lie in (0, 1], got {value}")


MAX_SEED = 2**63 - 1  # torch.Generator.manual_seed and numpy both take this range


def _seed(param: str, value: int) -> None:
    if not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{param}: must be an integer in [0, 2**63 - 1], got {value}")


def _choice(param: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{param}: must be one of {', '.join(allowed)}, got {value!r}")
