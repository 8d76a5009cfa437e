"""What the protocol modules share: a cell's world, its checks, its row params, the model's tables, curve points.

Every cell builds its own world by name from the one registry (uvfa.envs.world.WORLDS, ``env`` and, for the
layout-file worlds, ``layout_file``, a path relative to experiments/, where the cell stages run) and its ground truth
Q* (``World.q_star``, value iteration over every goal, supplement A). Rows are plain dicts of the params that made
them (:func:`row_params`) and the measured numbers, so the same params and seed give the same row.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.core.metrics import FORMS, q_from_afterstate
from uvfa.core.validate import (
    REQUIRED,
    Config,
    Fields,
    SharedField,
    check_at_least,
    check_choice,
    check_flag,
    check_int_list,
    check_nonempty,
    check_positive_int,
    param,
)
from uvfa.envs.world import (
    FEATURE_KINDS,
    NAME_BUILT_WORLDS,
    NAMED_WORLDS,
    STATE_GOAL_NAMES,
    World,
    make_world,
)

__all__ = [
    "WORLD_ORDER",
    "CellResult",
    "ExperimentFields",
    "Single",
    "Sweep",
    "rows_only",
    "FILE_ENVS",
    "SHARING_ARCHS",
    "TWO_STREAM_ARCHS",
    "PointEvaluator",
    "WorldConfig",
    "check_env",
    "check_features_list",
    "check_forms",
    "check_goal_set_arch",
    "check_layout_file",
    "check_named_env",
    "check_rank",
    "check_samples",
    "experiment_world",
    "goal_inputs",
    "model_q",
    "q_table",
    "row_params",
    "two_stage_start",
]

#: the two-stream architectures that two-stage training fits with separate phi and psi targets (Figs. 7, 8, 12)
TWO_STREAM_ARCHS = ("two_stream", "partially_symmetric")
#: phi and psi share their first layer: the same features in both
SHARING_ARCHS = ("partially_symmetric",)
#: psi's input kinds where goals are sets of states (World.goal_features; ``observation`` needs goals that are
#: states)
GOAL_SET_FEATURES = ("onehot", "coords")
#: the files a user draws: env ``file`` (a gridworld layout) or ``lava_file`` (a LavaWorld layout) with ``layout_file``
FILE_ENVS = ("file", "lava_file")


def row_params(cfg) -> dict:
    """The scalar params of a config, for every result row (the sweep lists are left out: each row
    carries its own sweep value)."""
    return {k: v for k, v in asdict(cfg).items() if not isinstance(v, tuple)}


# --- checks of the params ----------------------------------------------------------------------------------------


def check_forms(param: str, values: tuple) -> None:
    """A non-empty list of distinct forms (uvfa.core.metrics.FORMS)."""
    check_nonempty(param, values, "form", check_choice, FORMS)
    if len(set(values)) != len(values):
        raise ConfigError(f"{param}: each form at most once, got {list(values)}")


def check_features_list(param: str, values: tuple) -> None:
    """A non-empty list of distinct feature kinds (uvfa.envs.world.FEATURE_KINDS)."""
    check_nonempty(param, values, "feature kind", check_choice, FEATURE_KINDS)
    if len(set(values)) != len(values):
        raise ConfigError(f"{param}: each feature kind at most once, got {list(values)}")


def check_samples(param: str, values: tuple) -> None:
    """Curve points: a non-empty list of distinct integers >= 1."""
    check_nonempty(param, values, "sample count")
    check_int_list(param, values, 1)
    if len({int(v) for v in values}) != len(values):
        raise ConfigError(f"{param}: each sample count at most once, got {list(values)}")


def check_rank(param: str, rank: int, rows: int, cols: int) -> None:
    """The one rank check of every factorisation: rank n at most min(rows, cols) of its matrix."""
    if rank > min(rows, cols):
        raise ConfigError(f"{param}: rank {rank} exceeds the {rows} x {cols} data matrix; lower it")


def check_env(param: str, name: str) -> None:
    """A registered world by name (uvfa.envs.world.NAMED_WORLDS): a built-in name, ``file`` or ``lava_file``, or a
    named gym world such as ``minigrid_fourrooms`` (goals as sets of states); a bare ``gym`` needs the root
    pipeline's ``env`` keys."""
    if name == "gym":
        raise ConfigError(
            f"{param}: 'gym' needs its env keys (id, actions, ...), which only the root pipeline's params take; name a "
            f"registered gym world instead ({', '.join(n for n in NAMED_WORLDS if n not in STATE_GOAL_NAMES)})"
        )
    check_choice(param, name, NAMED_WORLDS)


def check_named_env(param: str, name: str) -> None:
    """A registered world that its name alone builds (uvfa.envs.world.NAME_BUILT_WORLDS: the built-in gridworlds and
    LavaWorlds, the named gym worlds): the sections without a ``layout_file`` take these."""
    check_env(param, name)
    check_choice(param, name, NAME_BUILT_WORLDS)


def check_layout_file(section: str, env: str, layout_file: str) -> None:
    """``layout_file`` names a file when ``env`` is one of :data:`FILE_ENVS` (it is read only then; the cell stage
    depends on the file it names whatever ``env`` is, since experiments/dvc.yaml interpolates it)."""
    if env in FILE_ENVS and not layout_file:
        raise ConfigError(
            f"{section}.layout_file: required when env is {env} (a path relative to experiments/, "
            "e.g. ../layouts/example.txt)"
        )


# --- the fields the experiments' sections share, each declared once (uvfa.core.validate.Fields for the others) ---------------


class ExperimentFields:
    """The fields that several of experiments/params.yaml's sections have, each a uvfa.core.validate.SharedField
    called in place (``lava_goals: bool = ExperimentFields.lava_goals()``), and :meth:`layout_file`."""

    @staticmethod
    def layout_file(when: str = "env is ``file`` / ``lava_file``") -> Any:
        """The ``layout_file`` field of a section whose world may be a layout file, read ``when`` (a condition on
        the section's other fields)."""
        return param(
            "../layouts/example.txt",
            doc=f"the layout file when {when}: a path relative to experiments/ (where its stage runs). Its stage "
            "depends on this file whatever the world (dvc.yaml names it), so it must exist.",
        )

    world = SharedField(
        "four_rooms",
        check_env,
        doc="""the world, any registered one by name (uvfa.envs.world.WORLDS): a built-in gridworld (four_rooms, ...)
        or LavaWorld (one_room_7x7, ...), ``file`` / ``lava_file`` (a gridworld / LavaWorld layout file,
        ``layout_file``), or a named gym world (minigrid_fourrooms, ...; goals as sets of states).""",
    )
    named_world = SharedField(
        REQUIRED,
        check_named_env,
        doc="""the world by name, any registered one that its name alone builds (no layout file): a built-in LavaWorld
        (``one_room_7x7`` | ``two_rooms_7x7`` | ``three_rooms_7x7`` | ``two_rooms_10x10``; the default is the
        paper's), a gridworld (``four_rooms``, ...) or a named gym world (``minigrid_fourrooms``, ...).""",
    )
    goal_set_features = SharedField(
        "onehot",
        check_choice,
        GOAL_SET_FEATURES,
        doc="""psi's input where the world's goals are sets of states (a gym world: a goal is the agent's cell),
        whose goals have no one observation to read (section 4.2 draws a goal as its state's observation):
        ``onehot`` of the goal's cell (the goal drawn as one lit cell of the map) or ``coords``; our choice, the
        paper has no such world. Unused where goals are states (psi reads what phi reads).""",
    )
    lava_goals = SharedField(
        False,
        check_flag,
        doc="""whether lava cells count as goals (the paper does not say; only a LavaWorld has lava); false: they are
        not goals (they stay states, rows of the data).""",
    )
    seeds = SharedField(10, check_positive_int, doc="seeds 0..seeds-1 in every cell.")
    seed_sweep = SharedField((0, 1, 2, 3, 4), check_int_list, 0, doc="the sweep: one DVC cell per seed.")
    same_features = SharedField(
        "observation",
        check_choice,
        FEATURE_KINDS,
        doc="""the input of phi and psi, the same for states and goals: ``observation`` (pixels; a goal drawn as the
        desired state's grid, section 4.2: the paper's), ``onehot`` or ``coords``.""",
    )
    state_features = Fields.state_features.variant("onehot", check_choice, FEATURE_KINDS)
    goal_features = Fields.goal_features.variant("coords", check_choice, FEATURE_KINDS)
    eval_every = SharedField(100, check_positive_int, doc="updates per curve point.")
    fine_tune_steps = SharedField(
        0,
        check_at_least,
        0,
        doc="""updates of section 3.1's optional third stage, end-to-end fine-tuning on the training goals' values
        after stage 2.""",
    )


# --- the world ---------------------------------------------------------------------------------------------------


def experiment_world(section: str, env: str, layout_file: str, gamma: float) -> World:
    """The World ``env`` names (uvfa.envs.world.make_world; ``layout_file`` read for file and lava_file, a path
    relative to the working directory: experiments/ for the cell stages); errors name ``<section>.env``,
    ``<section>.layout_file`` or ``<section>.gamma``."""
    check_layout_file(section, env, layout_file)
    try:
        return make_world(env, layout_file or None, gamma)
    except ConfigError as exc:  # make_world and load_layout name the root pipeline's env.* keys: ours instead
        names = {
            "env.layout_file": f"{section}.layout_file",
            "env.name": f"{section}.env",
            "env.gamma": f"{section}.gamma",
        }
        if exc.param in names:
            raise exc.renamed(names) from None
        raise ConfigError(f"{section}.layout_file: {exc}") from None  # a layout file's own error


def goal_inputs(world: World, x_states: np.ndarray, goal_set_kind: str, goals: np.ndarray | None = None) -> np.ndarray:
    """(K, F_g) float32: psi's input of ``goals`` (K,; None: every goal) where phi reads ``x_states`` (S, F).

    Where goals are states, the goal's own state features, rows of ``x_states`` (section 4.2: psi reads the goal's
    observation as phi reads the state's); where goals are sets of states, World.goal_features of
    ``goal_set_kind`` (``goal_set_features``: a goal has no one observation)."""
    if world.goals_are_states:
        return x_states if goals is None else x_states[np.asarray(goals, dtype=np.int64)]
    return world.goal_features(goal_set_kind, goals)


class WorldConfig(Config):
    """The world fields a section has (``env``, ``layout_file``): checked together."""

    def check_together(self) -> None:
        check_layout_file(self.section, self.env, self.layout_file)


# --- the model's tables ------------------------------------------------------------------------------------------


def q_table(model, x_states: np.ndarray, x_goals: np.ndarray) -> np.ndarray:
    """The model's table of every (goal, state) as float64: (G, S) for a V-form model, (G, S, A) for a Q-form one
    (use :func:`model_q` for the Q a V model's policy acts on through the world's model)."""
    import torch

    with torch.no_grad():
        return model.table(torch.from_numpy(x_states), torch.from_numpy(x_goals)).double().numpy()


def model_q(model, x_states: np.ndarray, x_goals: np.ndarray, mdp) -> np.ndarray:
    """(G, S, A): the Q the model's policy acts on, for either form (a V model's through
    uvfa.core.metrics.q_from_afterstate)."""
    out = q_table(model, x_states, x_goals)
    return q_from_afterstate(out, mdp) if model.form == "V" else out


def check_goal_set_arch(param: str, arch: str, env: str) -> None:
    """An ``arch`` that shares phi's first layer with psi (:data:`SHARING_ARCHS`, section 3) needs goals that are
    states, with the states' inputs: a ConfigError naming ``param`` on a world whose goals are sets of states
    (``env`` not in uvfa.envs.world.STATE_GOAL_NAMES, where psi reads ``goal_set_features``)."""
    if arch in SHARING_ARCHS and env not in STATE_GOAL_NAMES:
        raise ConfigError(
            f"{param}: {arch} shares phi's first layer with psi (section 3), so goals must be states; {env!r}'s "
            "goals are sets of states (psi reads goal_set_features): use two_stream"
        )


def check_shared_inputs(arch: str, x_states: np.ndarray, x_goals: np.ndarray, param: str = "arch") -> None:
    """A partially symmetric model shares phi's first layer with psi: states and goals need the same features."""
    if arch in SHARING_ARCHS and x_states.shape[1] != x_goals.shape[1]:
        raise ConfigError(
            f"{param}: {arch} shares the first layer of phi and psi (section 3), so states and goals need the same "
            f"features; got {x_states.shape[1]} state and {x_goals.shape[1]} goal features"
        )


def two_stage_start(
    arch: str,
    form: str,
    x_states: np.ndarray,
    x_goals: np.ndarray,
    q_star: np.ndarray,
    train: np.ndarray,
    rank: int,
    hidden: int,
    seed: int,
    n_actions: int,
    arch_param: str = "arch",
    rank_param: str = "rank",
    timings: dict | None = None,
) -> tuple[Any, Any, Any]:
    """Stage 1 of two-stage training (section 3.1): the rank-n SVD of the training goals' data matrix
    (uvfa.core.matrix.data_matrix: form ``V`` the S x G_T matrix of V* = max_a Q*, section 4.1's M of (s, g) pairs,
    phi targets (S, n); form ``Q`` the (S * A) x G_T matrix of Q*, phi targets (S, A, n)), and a fresh dot-product
    model of ``arch`` for stage 2, initialised from torch seed ``seed``. ``arch_param`` / ``rank_param`` name the
    params in errors; ``timings``, when given, gets ``stage1_seconds`` (the data matrix and its SVD, without the
    model's initialisation). Returns (model, targets, generator): the generator goes on to draw stage 2's
    minibatches."""
    import torch

    from uvfa.core.matrix import data_matrix
    from uvfa.learn.training import factor_targets
    from uvfa.models.architectures import build_uvfa

    if form not in FORMS:
        raise ConfigError(f"form: must be one of {', '.join(FORMS)}, got {form!r}")
    check_shared_inputs(arch, x_states, x_goals, arch_param)
    start = time.perf_counter()
    matrix = data_matrix(q_star, train, form)
    check_rank(rank_param, rank, *matrix.shape)
    targets = factor_targets(matrix, rank, n_actions=n_actions if form == "Q" else None)
    if timings is not None:  # the SVD timed apart: the paper's Fig. 3 leaves stage 1 out of its time axis
        timings["stage1_seconds"] = time.perf_counter() - start
    generator = torch.Generator().manual_seed(seed)
    model = build_uvfa(
        arch, form, "dot", x_states.shape[1], x_goals.shape[1], n_actions, rank, hidden, generator=generator
    )
    return model, targets, generator


class PointEvaluator:
    """An ``eval_fn`` for train_two_stage / train_e2e that measures only at the listed steps.

    The trainer calls it every ``every`` steps (the gcd of the points) and at the last; it counts the calls, so
    it knows the step, and stores ``measure(model)`` in ``results[step]`` at the listed ones only.
    """

    def __init__(self, points, measure):
        self.points = sorted({int(p) for p in points})
        self.every = functools.reduce(math.gcd, self.points)
        self.measure = measure
        self.calls = 0
        self.results: dict[int, dict] = {}

    def __call__(self, model) -> dict:
        self.calls += 1
        step = self.calls * self.every
        if step in self.points:
            self.results[step] = self.measure(model)
        return {}


# --- what a protocol module declares: its sweeps and single runs, each with its report ---------------------------


@dataclass(frozen=True)
class CellResult:
    """A cell's rows (the cell CSV) and its extra outputs: name -> DataFrame (a CSV) or state dict (``model``)."""

    rows: list[dict]
    extras: dict[str, Any] = field(default_factory=dict)


#: what a sweep's report is given besides its folder and rows: suffix -> the listed cells' files with that suffix
#: (``""`` the rows themselves, ``"_timings"`` ...), each checked to exist
CellFiles = Callable[[str], list[Path]]


@dataclass(frozen=True)
class Sweep:
    """One sweep of experiments/dvc.yaml, declared by its protocol module.

    config: the section's dataclass; key: the params list swept; value: the type of one item of it;
    run(cfg, value) -> CellResult; column: the rows' column that holds the swept value; cell_file: a cell's CSV
    name, ``{}`` the value; folder: under the report root; sort_by: the results' row order (the columns present,
    first to last); report(out, results, cell_files): writes the figure and any table beside results.csv in
    ``out`` from the collected, sorted rows; extras: the names of the extra outputs (``--<name>-out`` of the cell
    stage); with_extras(results, cell_files): the collected rows with columns of the extra outputs joined on, before
    results.csv is written (None: the rows as they are); also: further params lists the sweep's DVC matrix crosses
    with ``key`` (experiments/dvc.yaml: one matrix key each, after ``key``'s), so that a cell is one value of each
    and ``value`` is their values joined by ``-`` as DVC names the cell (``run-seed``); only ``key``'s values may
    hold a ``-``.
    """

    config: type
    key: str
    value: type
    run: Callable[[Any, Any], CellResult]
    column: str
    cell_file: str
    folder: str
    sort_by: tuple[str, ...]
    report: Callable[[Path, Any, CellFiles], None]
    extras: tuple[str, ...] = ()
    with_extras: Callable[[Any, CellFiles], Any] | None = None
    also: tuple[str, ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        """The params lists the sweep's cells cross: ``key`` and ``also``, in the matrix's order."""
        return (self.key, *self.also)


@dataclass(frozen=True)
class Single:
    """A single run of experiments/dvc.yaml (no cells): its section's dataclass and report(cfg, out), which
    computes and writes everything in ``out``."""

    config: type
    report: Callable[[Any, Path], None]


#: the row order of the sweeps that build their own world per seed (LavaWorld, bootstrapping, supplement D)
WORLD_ORDER = ("method", "run", "held_out_fraction", "samples", "b1", "seed", "step", "b3")


def rows_only(fn: Callable[[Any, Any], list[dict]]) -> Callable[[Any, Any], CellResult]:
    """A cell whose function returns only rows: fn(cfg, value)."""
    return lambda cfg, value: CellResult(fn(cfg, value))
