"""Typed configs: one frozen dataclass per ``params.yaml`` section.

Each field declares its default and its check (``param(default, check, ...)``, uvfa.core.validate), and
its meaning is its attribute docstring (the string right below it), or, for a field that other configs have too, the
doc of the shared field it is declared with (uvfa.core.validate); docs/params.md is generated from these by
scripts/params_doc.py.

``from_mapping`` builds a config from a plain mapping, refusing unknown keys and
values outside their allowed range with a :class:`~uvfa.core.errors.ConfigError` that
names the param (``section.key``) and what is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, TypeVar

from uvfa.core import validate
from uvfa.core.errors import ConfigError
from uvfa.core.validate import (
    Config,
    Fields,
    check_choice,
    check_flag,
    check_fraction,
    check_half_open_unit,
    check_int,
    check_open_unit,
    check_positive,
    check_positive_int,
    check_seed,
    param,
)

C = TypeVar("C")

#: the devices and the input kinds of the learners (uvfa.core.validate's, which the shared fields check against)
DEVICES = validate.DEVICES
FEATURES = validate.FEATURES


#: the ``env`` keys of a ``gym`` world (recorded in the artefacts' provenance only when ``env.name`` is gym)
GYM_KEYS = ("id", "kwargs", "seed", "actions", "max_states", "goal", "state_key")


def check_actions(param: str, value: Any) -> None:
    if any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in value) or len(set(value)) != len(value):
        raise ConfigError(
            f"{param}: must be a list of distinct action indices >= 0 (empty: every action), got {list(value)}"
        )


@dataclass(frozen=True)
class EnvConfig(Config):
    """``env``: which world, and its external discount."""

    section: ClassVar[str] = "env"

    name: str = "four_rooms"
    """a registered world (uvfa.envs.world.WORLDS): ``four_rooms``; supplement D's ``four_rooms_8x8`` and
    ``open_grid_8x8``; ``file`` (a gridworld layout file, ``env.layout_file``); a built-in LavaWorld:
    ``one_room_7x7``, ``two_rooms_7x7``, ``three_rooms_7x7``, ``two_rooms_10x10``, ``two_rooms_10x10_portal``
    (supplement D's, entry cells beside their doors); ``lava_file`` (a LavaWorld layout file); or ``gym`` (any deterministic, discrete-action
    Gymnasium world, ``env.id``, enumerated by breadth-first search: uvfa.envs.gym_world)."""
    layout_file: str = "layouts/example.txt"
    """layout file under ``layouts/``, used when ``name`` is ``file`` (gridworld: ``w`` wall, space free) or
    ``lava_file`` (LavaWorld: ``w . L D E``, see uvfa.envs.lavaworld)."""
    gamma: float = Fields.gamma()
    observations: bool = param(True, check_flag)
    """write the pixel observations: every state's in ``data/env/observations.parquet`` (env stage) and each
    transition's in the MCAP log (generate stage), which the neural demons (``horde.demons: neural``) learn from.
    false: the table has its columns and no rows, and the log state indices only. A 100 x 100 gridworld's
    observations are S x H x W x C = 3.4 x 10^8 table rows; features the learners compute from the layout
    (``observation`` included) do not need them. A ``gym`` world's table holds the env's own observations,
    flattened, which its neural demons read; its log holds state indices only."""
    id: str = "MiniGrid-FourRooms-v0"
    """gym: the registered Gymnasium id (``MiniGrid-*`` and ``BabyAI-*`` register on import of minigrid)."""
    kwargs: dict = param({})
    """gym: keyword arguments passed to ``gym.make`` (a mapping)."""
    seed: int = param(0, check_seed)
    """gym: the reset seed, which fixes a procedurally generated layout; the states are those reachable from it."""
    actions: tuple = param((), check_actions)
    """gym: the env's action indices kept, in order (their index in this list is the pipeline's action); empty:
    every action. Minigrid's FourRooms with [0, 1, 2] (left, right, forward) has 1,040 states at seed 0."""
    max_states: int = param(100_000, check_positive_int)
    """gym: refuse a world with more reachable states than this (the enumeration stops as it passes it)."""
    goal: str = "agent_cell"
    """gym: the achieved-goal function: ``agent_cell`` (Minigrid: the agent's (row, col), so a goal is a cell,
    whatever the heading, key or door), or ``module:function`` taking the unwrapped env and returning a hashable
    value; a goal is one such value, the set of states that achieve it."""
    state_key: str = "minigrid"
    """gym: the state's identity: ``minigrid`` (Minigrid's own ``hash()``: grid, agent cell and heading), or
    ``module:function`` taking the unwrapped env and returning a hashable value."""


@dataclass(frozen=True)
class GenerateConfig(Config):
    """``generate``: the behaviour policy's history (Algorithm 1, lines 2-5)."""

    section: ClassVar[str] = "generate"

    steps: int = param(20000, check_positive_int)
    """b1: transitions logged by the uniform random behaviour policy."""
    episode_length: int = Fields.episode_length()
    seed: int = param(0, check_seed)
    """seed of the behaviour policy's actions and of the restarts."""


@dataclass(frozen=True)
class HordeConfig(Config):
    """``horde``: one tabular or neural Q-learning demon per training goal (Algorithm 1, lines 6-10)."""

    section: ClassVar[str] = "horde"

    train_goal_fraction: float = Fields.train_goal_fraction(suffix=" (the training goals G_T get a demon each)")
    demons: str = param("tabular", check_choice, ("tabular", "neural"))
    """``tabular`` (one table per goal over state indices) or ``neural`` (Q-networks over the logged pixel
    observations, a gym world's over the env's observation of each logged state from the env stage's table: one
    shared MLP torso with an A-action head per demon; uvfa.learn.neural_horde)."""
    updates: int = param(1000000, check_positive_int)
    """b2 of tabular demons: demon updates, each on a random transition and a random training goal."""
    lr: float = param(0.5, check_half_open_unit)
    """tabular Q-learning step size alpha, in (0, 1] (the paper does not state it)."""
    seed: int = param(1, check_seed)
    """seed of the goal split, the update draws and the neural demons' initialisation."""
    test_goals: int = param(0, check_int, 0)
    """test goals scored downstream (ground truth, evaluate, bootstrap's scores): 0 = every state that is not a
    training goal; k > 0 = a seeded sample of k of them (generator [seed, 1]: the demons do not depend on it). A
    large world needs it: Q* costs S x A floats a goal."""
    neural_updates: int = param(5000, check_positive_int)
    """b2 of neural demons: minibatch updates, each updating every demon on ``neural_batch_size`` transitions."""
    neural_batch_size: int = param(32, check_positive_int)
    """B: transitions per neural update."""
    neural_lr: float = param(0.001, check_positive)
    """Adam learning rate of the neural demons."""
    neural_hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of the neural demons' shared torso."""
    neural_loss: str = param("huber", check_choice, ("huber", "mse"))
    """TD loss of the neural demons: ``huber`` | ``mse``."""
    neural_target_update_every: int = Fields.target_update_every(500, suffix=" (neural demons)")
    device: str = Fields.device(suffix=", for the neural demons")
    workers: int = param(1, check_positive_int)
    """Ray tasks the Horde is split into by goal (uvfa.cluster.horde); 1 = one process, no Ray. Tabular demons:
    the same tables as 1, entry for entry. Neural demons: each block of goals a shared-torso Horde of its own
    seeded seed + its index, another model than 1's (docs/cluster.md). A local Ray with that many CPUs, or the
    cluster at RAY_ADDRESS."""


@dataclass(frozen=True)
class MatrixConfig(Config):
    """``matrix``: the rows of the value matrix M (Algorithm 1, lines 11-16)."""

    section: ClassVar[str] = "matrix"

    rows: str = param("transitions", check_choice, ("transitions", "distinct"))
    """``transitions``: one row per transition of the history, M[t, g] = Q_g(s_t, a_t), as Algorithm 1 writes it
    (a pair visited k times is k equal rows, so the factorisation and the regression weigh it k times);
    ``distinct``: one row per distinct (s_t, a_t) of the history, each weighed once (t: its first transition,
    count: its transitions), so M has at most S x A rows whatever the history's length."""


@dataclass(frozen=True)
class FactoriseConfig(Config):
    """``factorise``: rank-n factorisation M ~ phi_hat^T psi_hat (Algorithm 1, line 17)."""

    section: ClassVar[str] = "factorise"

    rank: int = Fields.rank(suffix=", 1 <= n <= min(#transitions, #training goals)")


@dataclass(frozen=True)
class RegressConfig(Config):
    """``regress``: embedding networks phi(s, a), psi(g) regressed onto phi_hat, psi_hat (lines 18-24)."""

    section: ClassVar[str] = "regress"

    steps: int = param(10000, check_positive_int)
    """b3: regression updates, each a minibatch for phi and one for psi."""
    lr: float = Fields.lr()
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    state_features: str = Fields.state_features(
        suffix="; joined with a one-hot of the action (uvfa.envs.world.World.features)"
    )
    goal_features: str = Fields.goal_features()
    seed: int = param(2, check_seed)
    """seed of initialisation and minibatch draws."""
    device: str = Fields.device()
    log_every: int = Fields.log_every()
    fused_adam: bool = param(True, check_flag)
    """Adam's fused kernel (uvfa.learn.training.adam): the same update rule as the per-parameter loop (false) to
    float rounding, at about half the stage's time; the section-4 experiments keep the loop they were recorded with."""
    compiled: bool = param(True, check_flag)
    """phi and psi regressed by one numba kernel with the gradient written out (uvfa.learn.kernels.regress_updates;
    what it covers and how it matches false, autograd over the two networks: the docstring of uvfa.learn.kernels),
    at a fraction of the per-step cost (per-op overhead, not arithmetic, dominates minibatches of 20); needs device
    cpu, and ``fused_adam`` applies only to false."""


@dataclass(frozen=True)
class EvaluateConfig(Config):
    """``evaluate``: MSE against Q* and policy quality (supplement A)."""

    section: ClassVar[str] = "evaluate"

    tau: float = Fields.tau()
    figure_goals: int = Fields.figure_goals(suffix=" (reports/figures/value_maps.png)")
    device: str = Fields.device()


@dataclass(frozen=True)
class BootstrapStageConfig(Config):
    """``bootstrap``: a Q-form UVFA learned straight from the MCAP history by Equation 1 (section 5.3).

    No Horde: for a random transition and a random goal, Q(s_t, a_t, g) moves toward
    r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g) (uvfa.learn.bootstrap.train_bootstrap). Goals are all states.
    """

    section: ClassVar[str] = "bootstrap"

    steps: int = param(10000, check_positive_int)
    """updates (the paper: 10^4 for Fig. 11)."""
    batch_size: int = Fields.transition_batch_size(16)
    goal_batch: int = Fields.goal_batch(
        1000,
        suffix=". The default 1000 means all goals: every transition then carries the reward of the goal it reached, "
        "which the literal sampling almost never draws (measured in the README)",
    )
    lr: float = Fields.lr(0.001)
    target_update_every: int = Fields.target_update_every()
    held_out_fraction: float = param(0.25, check_fraction)
    """seeded fraction of (s, g) pairs never updated, in [0, 1)."""
    h: str = param("distance", check_choice, ("distance", "dot"))
    """``distance`` (h = gamma_h ** ||phi(s, a) - psi(g)||_2, in (0, 1]) | ``dot``."""
    gamma_h: float = param(0.9, check_open_unit)
    """base of the distance h, in (0, 1)."""
    rank: int = Fields.rank(15, check_positive_int)
    hidden: int = Fields.hidden()
    state_features: str = Fields.state_features()
    goal_features: str = Fields.goal_features("onehot")
    tau: float = Fields.tau()
    seed: int = param(3, check_seed)
    """seed of initialisation, the held-out pairs and the minibatches."""
    device: str = Fields.device()
    log_every: int = Fields.log_every(suffix=" (reports/bootstrap/loss.csv)")
    compiled: bool = param(True, check_flag)
    """the updates as one numba kernel with the gradient written out (uvfa.learn.kernels.bootstrap_updates; what it
    covers and how it matches false, autograd: the docstring of uvfa.learn.kernels), at about a fifth of the
    per-update cost; needs target_update_every 0, goal_batch >= 1 and device cpu."""


SECTIONS: dict[str, type] = {
    "env": EnvConfig,
    "generate": GenerateConfig,
    "horde": HordeConfig,
    "matrix": MatrixConfig,
    "factorise": FactoriseConfig,
    "regress": RegressConfig,
    "evaluate": EvaluateConfig,
    "bootstrap": BootstrapStageConfig,
}


def nearest(name: Any, allowed) -> str:
    """`` (did you mean 'x'?)`` for the allowed name closest to ``name``, or an empty string."""
    close = difflib.get_close_matches(str(name), [str(a) for a in allowed], n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def check_keys(cls: type, section: str, values: Any) -> Mapping[str, Any]:
    """``values`` (the ``section`` of a params file; None: no keys) as a mapping of ``cls``'s fields: a ConfigError
    unless it is a mapping, or naming its first key (in the file's order) that is no field of ``cls``, with the
    nearest field and every allowed one."""
    if values is None:
        return {}
    if not isinstance(values, Mapping):
        raise ConfigError(f"{section}: expected a mapping of keys to values, got {type(values).__name__}")
    fields = [f.name for f in dataclasses.fields(cls)]
    for key in values:  # YAML keys need not be strings
        if key not in fields:
            raise ConfigError(
                f"{section}.{key}: unknown key{nearest(key, fields)}; allowed keys of '{section}' are {', '.join(fields)}"
            )
    return values


def from_mapping(cls: type[C], section: str, values: Mapping[str, Any] | None) -> C:
    """Build and validate ``cls`` from ``values`` (the ``section`` of params.yaml; keys checked by
    :func:`check_keys`)."""
    values = check_keys(cls, section, values)
    kwargs = {}
    for name, value in values.items():
        default = getattr(cls(), name)
        kwargs[name] = _coerce(f"{section}.{name}", value, type(default), default)
    return cls(**kwargs)  # a Config validates itself on construction


def _coerce(param: str, value: Any, kind: type, default: Any = None) -> Any:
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
        try:
            return float(value)
        except OverflowError:  # an integer beyond the float range (YAML reads integers of any size)
            raise ConfigError(
                f"{param}: must be a number within the float range, got an integer of {len(str(abs(value)))} digits"
            ) from None
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{param}: must be a string, got {value!r}")
        return value
    if kind is dict:  # a mapping of names to values (env.kwargs)
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise ConfigError(f"{param}: must be a mapping of names to values, got {value!r}")
        return dict(value)
    if kind is tuple and default == () and isinstance(value, (list, tuple)) and not value:
        return ()  # an empty list where the default is empty (env.actions: [] keeps every action)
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
