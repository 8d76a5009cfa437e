"""The paper's four-rooms experiments (sections 3-4), one function per sweep cell.

Each cell function takes its typed config and the sweep value, builds its world (``env``, ``layout_file``,
``gamma``: the paper's four-rooms by default, or a user's layout file) and its ground truth Q* (value iteration,
supplement A), and returns one row per seed and setting: plain dicts of the params that made the row and the
measured numbers (no timings, so the same params and seed give the same row), with the floors beside them
(uvfa.core.metrics.split_floors). The stage scripts ``stages/cell.py`` (through :mod:`uvfa.experiments.registry`)
and ``stages/report.py`` do the file work. Fig. 4 (a single run) takes the root pipeline's truth tables.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.core.factorise import svd_factorise
from uvfa.core.matrix import q_matrix
from uvfa.core.mdp import TabularMDP
from uvfa.core.metrics import FORMS, q_of_form, split_floors, split_scores, values_of_form
from uvfa.core.validate import (
    Config,
    check_at_least,
    check_choice,
    check_each,
    check_flag,
    check_int_list,
    check_nonempty,
    check_open_unit,
    check_positive,
    check_positive_int,
    param,
)
from uvfa.envs.gridworld import parse_layout
from uvfa.envs.world import (
    BUILTIN_STATE_GOAL_NAMES,
    ENV_NAMES,
    GRID_NAMES,
    NAMED_WORLDS,
    STATE_GOAL_NAMES,
    World,
    make_world,
)
from uvfa.envs.world import FEATURE_KINDS as WORLD_FEATURES


def row_params(cfg) -> dict:
    """The scalar params of a config, for every result row (the sweep lists are left out: each row
    carries its own sweep value)."""
    return {k: v for k, v in asdict(cfg).items() if not isinstance(v, tuple)}


# ------------------------------------------------------------------------------------------
# Neural UVFAs on four-rooms: interpolation (Fig. 7), extrapolation (Fig. 8), learning curves (Fig. 3)
# ------------------------------------------------------------------------------------------
#
# The world: each section names it (``env``: a built-in name of uvfa.envs.world.make_world or ``file`` /
# ``lava_file`` with ``layout_file``, a path relative to experiments/, where the cell stages run), its Q* is
# value iteration (supplement A), every state a goal; the default is the paper's four-rooms with gamma 0.9, the
# world of the root pipeline's truth stage. Both forms of section 3: ``V`` approximates V*_g(s) (phi(s) -> n,
# stage 1 the rank-n SVD of the S x G_T matrix of V*, section 4.1's M of (s, g) pairs) and acts through the world's
# deterministic model, Q_hat(s, a, g) = R_g(s, a, T(s, a)) + gamma_g(T(s, a)) V_hat(T(s, a), g)
# (uvfa.core.metrics.q_of_form); ``Q`` approximates Q*_g(s, a) (phi(s) -> A x n, stage 1 the SVD of the
# (S * A) x G_T matrix of Q*). Every row carries the floors (uvfa.core.metrics.split_floors) of its goal splits.

FEATURE_KINDS = WORLD_FEATURES  # onehot | coords | observation (uvfa.envs.world.World.features)
FIG3_METHODS = ("e2e_concat", "e2e_dot", "two_stage_dot")
FIG7_ARCHS = ("two_stream", "partially_symmetric")
FIG8_ARCHS = ("partially_symmetric", "two_stream")
SHARING_ARCHS = ("partially_symmetric",)  # phi and psi share their first layer: the same features in both


def check_fig3_method(param: str, value: str) -> None:
    """One method of the Fig. 3 sweep (:data:`FIG3_METHODS`)."""
    if value not in FIG3_METHODS:
        raise ConfigError(f"{param}: each must be one of {', '.join(FIG3_METHODS)}, got {value!r}")


def check_forms(param: str, values: tuple) -> None:
    """A non-empty list of distinct forms (uvfa.core.metrics.FORMS)."""
    check_nonempty(param, values, "form", check_choice, FORMS)
    if len(set(values)) != len(values):
        raise ConfigError(f"{param}: each form at most once, got {list(values)}")


def check_features_list(param: str, values: tuple) -> None:
    """A non-empty list of distinct feature kinds (:data:`FEATURE_KINDS`)."""
    check_nonempty(param, values, "feature kind", check_choice, FEATURE_KINDS)
    if len(set(values)) != len(values):
        raise ConfigError(f"{param}: each feature kind at most once, got {list(values)}")


def check_samples(param: str, values: tuple) -> None:
    """Curve points: a non-empty list of distinct integers >= 1."""
    check_nonempty(param, values, "sample count")
    check_int_list(param, values, 1)
    if len({int(v) for v in values}) != len(values):
        raise ConfigError(f"{param}: each sample count at most once, got {list(values)}")


#: the files a user draws: env ``file`` (a gridworld layout) or ``lava_file`` (a LavaWorld layout) with ``layout_file``
FILE_ENVS = ("file", "lava_file")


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


def check_state_goal_env(param: str, name: str) -> None:
    """A registered world whose goals are states (uvfa.envs.world.STATE_GOAL_NAMES): the experiments whose psi reads
    a goal's observation, as the state's (section 4.2), take these."""
    if name in ENV_NAMES and name not in STATE_GOAL_NAMES:
        raise ConfigError(
            f"{param}: {name!r} is a world whose goals are sets of states, and this experiment's psi reads the goal's "
            f"observation (section 4.2); it takes {', '.join(STATE_GOAL_NAMES)}"
        )
    check_choice(param, name, ENV_NAMES)


def check_named_env(param: str, name: str) -> None:
    """A registered world that its name alone builds and whose goals are states (uvfa.envs.world.
    BUILTIN_STATE_GOAL_NAMES: the built-in LavaWorlds, four_rooms, ...): these experiments' psi reads the goal's
    observation (section 4.2), and they take no layout file."""
    check_state_goal_env(param, name)
    check_choice(param, name, BUILTIN_STATE_GOAL_NAMES)


def check_grid_env(param: str, name: str) -> None:
    """A gridworld (its rooms are what Fig. 8 splits): ``four_rooms`` or ``file``."""
    check_choice(param, name, GRID_NAMES)


def check_layout_file(section: str, env: str, layout_file: str) -> None:
    """``layout_file`` names a file when ``env`` is one of :data:`FILE_ENVS` (it is read only then; the cell stage
    depends on the file it names whatever ``env`` is, since experiments/dvc.yaml interpolates it)."""
    if env in FILE_ENVS and not layout_file:
        raise ConfigError(
            f"{section}.layout_file: required when env is {env} (a path relative to experiments/, "
            "e.g. ../layouts/example.txt)"
        )


def experiment_world(section: str, env: str, layout_file: str, gamma: float) -> World:
    """The World ``env`` names (uvfa.envs.world.make_world; ``layout_file`` read for file and lava_file, a path
    relative to the working directory: experiments/ for the cell stages); errors name ``<section>.env``,
    ``<section>.layout_file`` or ``<section>.gamma``."""
    check_layout_file(section, env, layout_file)
    try:
        return make_world(env, layout_file or None, gamma)
    except ConfigError as exc:  # make_world and load_layout name the root pipeline's env.* keys
        message = str(exc)
        for key, field in (("env.layout_file", "layout_file"), ("env.name", "env"), ("env.gamma", "gamma")):
            if message.startswith(f"{key}:"):
                raise ConfigError(f"{section}.{field}:{message[len(key) + 1 :]}") from None
        raise ConfigError(f"{section}.layout_file: {message}") from None  # a layout file's own error


class WorldConfig(Config):
    """The world fields every neural four-rooms section has (``env``, ``layout_file``): checked together."""

    def check_together(self) -> None:
        check_layout_file(self.section, self.env, self.layout_file)


def goal_candidates(world: World, lava_goals: bool) -> np.ndarray:
    """The goals that may be drawn (section 4: goals are states, G subset of S): every state, or, unless
    ``lava_goals``, every state but the lava cells (a gridworld has none); where goals are sets of states (a gym
    world), every goal."""
    if not world.goals_are_states:
        return np.arange(world.n_goals)
    return np.arange(world.n_states) if lava_goals else np.flatnonzero(~world.lava)


def split_candidates(candidates: np.ndarray, fraction: float, seed: int, param: str) -> tuple[np.ndarray, np.ndarray]:
    """Training goals a seeded random ``fraction`` of the candidate goals (uvfa.learn.horde.split_goals with
    default_rng(seed)), the rest test goals; (train, test) state indices, each sorted. With every state a
    candidate this is exactly split_goals' split of the states."""
    from uvfa.core.goals import split_goals

    train, test = split_goals(len(candidates), fraction, np.random.default_rng(seed), param=param)
    return candidates[train], candidates[test]


@dataclass(frozen=True)
class ExperimentWorld:
    """A section's world and its ground truth: ``q_star`` (G, S, A), Q*_g for every goal (G = S where goals are
    states); ``candidates`` the goals a split draws from."""

    world: World
    q_star: np.ndarray
    candidates: np.ndarray


def world_and_truth(section: str, cfg, grid_only: bool = False) -> ExperimentWorld:
    """The world of ``cfg`` (fields env, layout_file, gamma and, if it has one, lava_goals) and its Q*."""

    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    if grid_only and world.kind != "gridworld":
        raise ConfigError(f"{section}.env: needs a gridworld (its rooms), got a {world.kind}")
    q_star = world.q_star  # (G, S, A); G = S where goals are states
    candidates = goal_candidates(world, getattr(cfg, "lava_goals", False))
    return ExperimentWorld(world, q_star, candidates)


@dataclass(frozen=True)
class Fig4Config(WorldConfig):
    """``fig4_factors``: V* for a few goals, its rank-n reconstruction, and the n state factors (Fig. 4). It builds
    its own world and ground truth, as every cell does, so it reads no root pipeline artefact."""

    section: ClassVar[str] = "fig4_factors"

    rank: int = param(3, check_positive_int, what="an integer >= 1")
    """n of the truncated SVD of the S x G matrix V*(s, g) = max_a Q*_g(s, a)."""
    goals: int = param(5, check_positive_int, what="an integer >= 1")
    """number of goals shown, spread evenly over the goal indices."""
    env: str = param("four_rooms", check_env)
    """the world: a built-in name (four_rooms, one_room_7x7, ...) or ``file`` / ``lava_file`` (a gridworld /
    LavaWorld layout file, ``layout_file``); every state is a goal."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``file`` / ``lava_file``: a path relative to experiments/ (where the stage runs).
    Its stage depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1) (the root pipeline's 0.9)."""


def fig4_factors(cfg: Fig4Config) -> dict:
    """V*(s, g) = max_a Q*_g(s, a) of every goal g = state of ``cfg``'s world as an S x G matrix, its rank-n SVD,
    and ``goals`` goals spread over the map.

    Returns ``goals`` (K,), ``v_star`` (K, S), ``v_rank`` (K, S), ``factors`` (S, n) (phi_hat) and ``map`` (the
    world's flat map for figures, uvfa.envs.world.World.map_view).
    """
    ew = world_and_truth(cfg.section, cfg)
    most = min(ew.world.n_states, ew.world.n_goals)  # the S x G matrix's rank
    if cfg.rank > most:
        raise ConfigError(f"{cfg.section}.rank: must lie in [1, {most}], got {cfg.rank}")
    v = ew.q_star.max(axis=2).T  # (S, G)
    factors = svd_factorise(v, cfg.rank)
    recon = factors.reconstruct()
    k = min(cfg.goals, v.shape[1])
    goals = np.unique(np.linspace(0, v.shape[1] - 1, k).round().astype(int))
    return {
        "goals": goals,
        "v_star": v[:, goals].T,
        "v_rank": recon[:, goals].T,
        "factors": factors.phi_hat,
        "map": ew.world.map_view(),
    }


EXPERIMENTS = {"fig4_factors": Fig4Config}


@dataclass(frozen=True)
class Fig7Config(WorldConfig):
    """``fig7_interpolation``: two-stage training on a random half of the goals, test on the rest (Fig. 7,
    section 4.2); the sweep is the architecture, the forms and the curve points run inside each cell."""

    section: ClassVar[str] = "fig7_interpolation"

    archs: tuple = param(FIG7_ARCHS, check_each, check_choice, FIG7_ARCHS)
    """the sweep: ``two_stream`` (separate MLPs, section 4.2's literal setting) and ``partially_symmetric``
    (phi and psi share their first layer, section 3; needs the same features for states and goals:
    ``shared_features``); one DVC cell each."""
    env: str = param("four_rooms", check_env)
    """the world: a built-in name (four_rooms, one_room_7x7, ...) or ``file`` / ``lava_file`` (a gridworld /
    LavaWorld layout file, ``layout_file``)."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``file`` / ``lava_file``: a path relative to experiments/ (where the cells run).
    Its stage depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1) (not stated for the gridworlds; the root pipeline's 0.9)."""
    lava_goals: bool = param(False, check_flag)
    """whether lava states count as goals (the paper does not say; only a LavaWorld env has lava); false: lava
    cells are neither training nor test goals (they stay states, rows of the data)."""
    forms: tuple = param(("V", "Q"), check_forms)
    """the UVFA forms trained in each cell: ``V`` (V(s, g), acted on through the model's one-step lookahead)
    and ``Q`` (Q(s, a, g)); each its own rows (``form`` column)."""
    samples: tuple = param((100, 300, 1000, 3000, 10000, 30000), check_samples)
    """the curve points: regression samples seen (steps = ceil(samples / batch_size)); one training run per
    seed goes to the largest, with a row at each point."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of the goals drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the embedding dimension (section 4.2: 7)."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    state_features: str = param("onehot", check_choice, FEATURE_KINDS)
    """two_stream's state input of phi: ``onehot`` | ``coords`` | ``observation`` (pixels)."""
    goal_features: str = param("coords", check_choice, FEATURE_KINDS)
    """two_stream's goal input of psi: ``coords`` | ``onehot`` | ``observation`` (pixels)."""
    shared_features: str = param("observation", check_choice, FEATURE_KINDS)
    """partially_symmetric's input of both phi and psi (the shared first layer needs one kind):
    ``observation`` (pixel states and goals, section 4.2) | ``onehot`` | ``coords``."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


@dataclass(frozen=True)
class Fig8Config(WorldConfig):
    """``fig8_extrapolation``: training goals in three rooms, test goals in the fourth (Fig. 8, section 4.3)."""

    section: ClassVar[str] = "fig8_extrapolation"

    seeds: tuple = param(tuple(range(10)), check_int_list, 0)
    """the sweep: one DVC cell per seed."""
    env: str = param("four_rooms", check_grid_env)
    """the world, a gridworld (its rooms): ``four_rooms`` or ``file`` (a layout file, ``layout_file``)."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``file``: a path relative to experiments/ (where the cells run). Its stage
    depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1) (not stated for the gridworlds; the root pipeline's 0.9)."""
    test_room: int = param(3, check_at_least, 0)
    """room of the test goals (rooms numbered in row-major order of their first cell; four-rooms: 0 top-left,
    1 top-right, 2 bottom-left, 3 bottom-right); doorways are training goals."""
    arch: str = param("partially_symmetric", check_choice, FIG8_ARCHS)
    """``partially_symmetric`` (section 4.3: phi and psi share their first layer) | ``two_stream``."""
    forms: tuple = param(("V",), check_forms)
    """the UVFA forms: ``V`` (acted on through the model's one-step lookahead) and/or ``Q``; rows per form."""
    features: tuple = param(("observation", "onehot"), check_features_list)
    """the inputs tried, each the same for states and goals (section 4.3): ``onehot`` | ``observation`` (pixels)
    | ``coords``; rows per kind (``features`` column)."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the embedding dimension."""
    steps: int = param(2000, check_positive_int)
    """two-stage regression updates (stage 2)."""
    fine_tune_steps: int = param(1000, check_at_least, 0)
    """updates of the optional third stage, end-to-end fine-tuning on the training goals' values (section 3.1);
    rows for 0 (none) and, when > 0, for this many (``fine_tune`` column)."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate of the two-stage regression (supplement B)."""
    fine_tune_lr: float = param(0.0005, check_positive)
    """Adam learning rate of the fine-tuning (not stated; at the two-stage 0.005 a fresh Adam undoes much of the
    two-stage fit: training-goal policy quality 0.93 -> 0.66 with pixel features)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""
    figure_goals: int = param(3, check_positive_int, what="an integer >= 1")
    """number of test goals drawn in the figure."""


@dataclass(frozen=True)
class Fig3Config(WorldConfig):
    """``fig3_learning_curves``: e2e concat, e2e two-stream dot and two-stage dot on the same data (Fig. 3).

    Data: V* (form V) or Q* (form Q) of the training goals (a random half, per seed), every state; curves on
    training and test goals.
    """

    section: ClassVar[str] = "fig3_learning_curves"

    methods: tuple = param(FIG3_METHODS, check_each, check_fig3_method)
    """the sweep: ``e2e_concat``, ``e2e_dot``, ``two_stage_dot``; one DVC cell each."""
    env: str = param("four_rooms", check_env)
    """the world: a built-in name (four_rooms, two_rooms_7x7, ...) or ``file`` / ``lava_file`` (a gridworld /
    LavaWorld layout file, ``layout_file``)."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``file`` / ``lava_file``: a path relative to experiments/ (where the cells run).
    Its stage depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1) (not stated for the gridworlds; the root pipeline's 0.9)."""
    lava_goals: bool = param(False, check_flag)
    """whether lava states count as goals (the paper does not say; only a LavaWorld env has lava); false: lava
    cells are neither training nor test goals (they stay states, rows of the data)."""
    forms: tuple = param(("V", "Q"), check_forms)
    """the UVFA forms, each its own curves (``form`` column): ``V`` (acted on through the model's lookahead),
    ``Q``."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of the goals drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n of the two-stream models."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    steps: int = param(1000, check_positive_int)
    """training updates (minibatches)."""
    eval_every: int = param(100, check_positive_int)
    """updates per curve point."""
    state_features: str = param("onehot", check_choice, FEATURE_KINDS)
    """phi's state input: ``onehot`` | ``coords`` | ``observation``."""
    goal_features: str = param("coords", check_choice, FEATURE_KINDS)
    """psi's goal input: ``coords`` | ``onehot`` | ``observation``."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def floor_columns(q_star: np.ndarray, mdp: TabularMDP, train: np.ndarray, test: np.ndarray, form: str, tau: float):
    """The floors of a row (uvfa.core.metrics.split_floors): ``floor_<random|goal_blind|lookahead_zero>_<train|
    test>``, what a learner scores without the embedding (the goal-blind psi predicts the training goals' mean)."""
    return split_floors(q_star, mdp, {"train": train, "test": test}, train, form, tau)


def q_table(model, x_states: np.ndarray, x_goals: np.ndarray) -> np.ndarray:
    """The model's table of every (goal, state): (G, S) for a V-form model, (G, S, A) for a Q-form one."""
    import torch

    with torch.no_grad():
        return model.table(torch.from_numpy(x_states), torch.from_numpy(x_goals)).double().numpy()


def check_shared_inputs(arch: str, x_states: np.ndarray, x_goals: np.ndarray, param: str = "arch") -> None:
    """A partially symmetric model shares phi's first layer with psi: states and goals need the same features."""
    if arch in SHARING_ARCHS and x_states.shape[1] != x_goals.shape[1]:
        raise ConfigError(
            f"{param}: {arch} shares the first layer of phi and psi (section 3), so states and goals need the same "
            f"features; got {x_states.shape[1]} state and {x_goals.shape[1]} goal features"
        )


def two_stage_model(
    arch: str,
    x_states,
    x_goals,
    q_star,
    train,
    rank,
    hidden,
    seed,
    mdp,
    form: str = "Q",
    param: str = "arch",
    rank_param: str = "rank",
):
    """Stage 1 (the rank-n SVD of the training goals' columns, section 3.1) and an initialised model for stage 2.

    Form ``Q``: the (S * A) x G_T matrix of Q*, phi targets (S, A, n); form ``V``: the S x G_T matrix of
    V* = max_a Q* (section 4.1's M of (s, g) pairs), phi targets (S, n). ``param`` / ``rank_param`` name the
    arch and rank params in errors. Returns (model, targets, generator), the generator seeded with ``seed``.
    """
    import torch

    from uvfa.learn.training import factor_targets
    from uvfa.models.architectures import build_uvfa

    if form not in FORMS:
        raise ConfigError(f"form: must be one of {', '.join(FORMS)}, got {form!r}")
    check_shared_inputs(arch, x_states, x_goals, param)
    if form == "V":
        matrix = q_star[train].max(axis=2).T  # (S, G_T)
    else:
        matrix = q_matrix(q_star[train])  # (S * A, G_T)
    if rank > min(matrix.shape):
        raise ConfigError(
            f"{rank_param}: {rank} exceeds the {matrix.shape[0]} x {matrix.shape[1]} matrix of the training goals "
            "(set a smaller rank in experiments/params.yaml)"
        )
    targets = factor_targets(matrix, rank, n_actions=mdp.n_actions if form == "Q" else None)
    generator = torch.Generator().manual_seed(seed)
    model = build_uvfa(
        arch, form, "dot", x_states.shape[1], x_goals.shape[1], mdp.n_actions, rank, hidden, generator=generator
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


def inputs(world: World, arch: str, state_kind: str, goal_kind: str, shared_kind: str):
    """(x_states, x_goals, state kind, goal kind): a partially symmetric model gets ``shared_kind`` for both."""
    if arch in SHARING_ARCHS:
        state_kind = goal_kind = shared_kind
    return world.features(state_kind), world.goal_features(goal_kind), state_kind, goal_kind


def fig7_cell(cfg: Fig7Config, arch: str) -> list[dict]:
    """Interpolation (section 4.2): two-stage training on a random half of the goals, test on the other half.

    For each form and seed: stage 1 on the training goals' matrix, stage 2 up to the largest ``samples``, a row at
    each curve point (the same training run, so a point equals training for that many samples alone). Rows:
    arch, form, the inputs used, samples, steps, seed, mse/policy_quality on train and test goals, floors.
    """
    import torch

    from uvfa.learn.training import train_two_stage

    section = "fig7_interpolation"
    check_choice(f"{section}.archs", arch, FIG7_ARCHS)
    torch.set_num_threads(1)
    ew = world_and_truth(section, cfg)
    world, q_star, mdp = ew.world, ew.q_star, ew.world.mdp
    x_states, x_goals, state_kind, goal_kind = inputs(
        world, arch, cfg.state_features, cfg.goal_features, cfg.shared_features
    )
    steps_of = {int(s): -(-int(s) // cfg.batch_size) for s in cfg.samples}
    rows = []
    for form in cfg.forms:
        for seed in range(cfg.seeds):
            train, test = split_candidates(
                ew.candidates, cfg.train_goal_fraction, seed, param=f"{section}.train_goal_fraction"
            )
            model, targets, generator = two_stage_model(
                arch,
                x_states,
                x_goals,
                q_star,
                train,
                cfg.rank,
                cfg.hidden,
                seed,
                mdp,
                form=form,
                param=f"{section}.archs",
                rank_param=f"{section}.rank",
            )
            points = PointEvaluator(
                steps_of.values(),
                lambda m: split_scores(
                    q_table(m, x_states, x_goals), form, q_star, mdp, {"train": train, "test": test}, cfg.tau
                ),
            )
            train_two_stage(
                model,
                x_states,
                targets.phi,
                x_goals[train],
                targets.psi,
                max(points.points),
                generator=generator,
                lr=cfg.lr,
                batch_size=cfg.batch_size,
                eval_fn=points,
                eval_every=points.every,
            )
            floors = floor_columns(q_star, mdp, train, test, form, cfg.tau)
            for samples, steps in sorted(steps_of.items()):
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "arch": arch,
                        "form": form,
                        "state_input": state_kind,
                        "goal_input": goal_kind,
                        "samples": samples,
                        "steps": steps,
                        "seed": seed,
                        **points.results[steps],
                        **floors,
                    }
                )
    return rows


def fig8_cell(cfg: Fig8Config, seed: int) -> tuple[list[dict], dict]:
    """Extrapolation (section 4.3): train on the goals of every room but ``test_room``, test on that room.

    For each form and feature kind (states and goals alike): two-stage training (``steps``), a row, then, if
    ``fine_tune_steps`` > 0, end-to-end fine-tuning on the training goals' values and a second row. Returns the
    rows and, for the figure, the columns of a table of the learned action values of ``figure_goals`` test goals
    (for form V the model's lookahead) beside Q*: form, features, fine_tune, goal, state, row, col, action,
    value, q_star (the cell's first form and kind, before fine-tuning, come first).
    """
    import torch

    from uvfa.core.goals import split_by_room
    from uvfa.envs.gridworld import rooms
    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage

    section = "fig8_extrapolation"
    torch.set_num_threads(1)
    ew = world_and_truth(section, cfg, grid_only=True)
    world, q_star, mdp = ew.world, ew.q_star, ew.world.mdp
    layout = parse_layout(world.text, source=section)  # the rooms are the gridworld's
    train, test = split_by_room(rooms(layout), cfg.test_room, param=f"{section}.test_room")
    pick = test[np.unique(np.linspace(0, len(test) - 1, min(cfg.figure_goals, len(test))).round().astype(int))]
    rows, picture = [], []
    for form in cfg.forms:
        floors = floor_columns(q_star, mdp, train, test, form, cfg.tau)
        for kind in cfg.features:
            x = world.features(kind)
            model, targets, generator = two_stage_model(
                cfg.arch,
                x,
                x,
                q_star,
                train,
                cfg.rank,
                cfg.hidden,
                int(seed),
                mdp,
                form=form,
                param=f"{section}.arch",
                rank_param=f"{section}.rank",
            )
            common = dict(generator=generator, batch_size=cfg.batch_size)
            train_two_stage(
                model, x, targets.phi, x[train], targets.psi, cfg.steps, lr=cfg.lr, eval_every=cfg.steps, **common
            )
            budgets = (0, cfg.fine_tune_steps) if cfg.fine_tune_steps else (0,)
            for fine_tune in budgets:
                if fine_tune:  # the third stage goes on from the two-stage model (the row before is its start)
                    data = data_from_table(values_of_form(q_star[train], form), x, x[train])
                    train_e2e(model, data, fine_tune, lr=cfg.fine_tune_lr, eval_every=fine_tune, **common)
                table = q_table(model, x, x)
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "form": form,
                        "features": kind,
                        "fine_tune": int(fine_tune),
                        "seed": int(seed),
                        **split_scores(table, form, q_star, mdp, {"train": train, "test": test}, cfg.tau),
                        **floors,
                    }
                )
                picture.append(((form, kind, int(fine_tune)), q_of_form(table[pick], form, mdp, pick)))
    return rows, value_columns(int(seed), picture, pick, q_star, layout)


def value_columns(seed: int, picture: list, goals: np.ndarray, q_star: np.ndarray, layout) -> dict:
    """Fig. 8's table of action values: one block per (form, features, fine_tune) of ``picture``, in order."""
    k, s, a = len(goals), q_star.shape[1], q_star.shape[2]
    g_idx, s_idx, a_idx = np.meshgrid(goals, np.arange(s), np.arange(a), indexing="ij")
    cols: dict[str, list] = {name: [] for name in ("form", "features", "fine_tune", "value")}
    for (form, kind, fine_tune), q in picture:
        cols["form"] += [form] * q.size
        cols["features"] += [kind] * q.size
        cols["fine_tune"] += [fine_tune] * q.size
        cols["value"].append(q.ravel())
    n = len(picture)
    return {
        "seed": np.full(n * k * s * a, seed),
        "form": np.array(cols["form"]),
        "features": np.array(cols["features"]),
        "fine_tune": np.array(cols["fine_tune"], dtype=np.int64),
        "goal": np.tile(g_idx.ravel(), n),
        "state": np.tile(s_idx.ravel(), n),
        "row": np.tile(layout.cells[s_idx.ravel(), 0], n),
        "col": np.tile(layout.cells[s_idx.ravel(), 1], n),
        "action": np.tile(a_idx.ravel(), n),
        "value": np.concatenate(cols["value"]) if n else np.zeros(0),
        "q_star": np.tile(q_star[goals].ravel(), n),
    }


def fig3_cell(cfg: Fig3Config, method: str) -> tuple[list[dict], list[dict]]:
    """Learning curves of one method for every form and seed (Fig. 3): metric rows (deterministic, with the
    floors) and timing rows (form, seed, step, training seconds up to the point)."""
    import torch

    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    section = "fig3_learning_curves"
    check_fig3_method(f"{section}.methods", method)
    torch.set_num_threads(1)
    ew = world_and_truth(section, cfg)
    world, q_star, mdp = ew.world, ew.q_star, ew.world.mdp
    x_states, x_goals = world.features(cfg.state_features), world.goal_features(cfg.goal_features)
    names = ("mse_train", "mse_test", "policy_quality_train", "policy_quality_test")
    rows, timings = [], []
    for form in cfg.forms:
        for seed in range(cfg.seeds):
            train, test = split_candidates(
                ew.candidates, cfg.train_goal_fraction, seed, param=f"{section}.train_goal_fraction"
            )

            def eval_fn(model, train=train, test=test, form=form):
                splits = {"train": train, "test": test}
                return split_scores(q_table(model, x_states, x_goals), form, q_star, mdp, splits, cfg.tau)

            common = dict(lr=cfg.lr, batch_size=cfg.batch_size, eval_fn=eval_fn, eval_every=cfg.eval_every)
            if method == "two_stage_dot":
                model, targets, generator = two_stage_model(
                    "two_stream",
                    x_states,
                    x_goals,
                    q_star,
                    train,
                    cfg.rank,
                    cfg.hidden,
                    seed,
                    mdp,
                    form=form,
                    rank_param=f"{section}.rank",
                )
                curve = train_two_stage(
                    model, x_states, targets.phi, x_goals[train], targets.psi, cfg.steps, generator=generator, **common
                )
            else:
                generator = torch.Generator().manual_seed(seed)
                arch = "concat" if method == "e2e_concat" else "two_stream"
                model = build_uvfa(
                    arch,
                    form,
                    None if arch == "concat" else "dot",
                    x_states.shape[1],
                    x_goals.shape[1],
                    mdp.n_actions,
                    cfg.rank,
                    cfg.hidden,
                    generator=generator,
                )
                data = data_from_table(values_of_form(q_star[train], form), x_states, x_goals[train])
                curve = train_e2e(model, data, cfg.steps, generator=generator, **common)
            floors = floor_columns(q_star, mdp, train, test, form, cfg.tau)
            for i, step in enumerate(curve.step):
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "method": method,
                        "form": form,
                        "seed": seed,
                        "step": int(step),
                        "samples": int(step) * cfg.batch_size,
                        "loss": float(curve.loss[i]),
                        **{n: float(curve.metrics[n][i]) for n in names},
                        **floors,
                    }
                )
                timings.append(
                    {
                        "method": method,
                        "form": form,
                        "seed": seed,
                        "step": int(step),
                        "seconds": float(curve.seconds[i]),
                    }
                )
    return rows, timings


EXPERIMENTS.update(
    {"fig7_interpolation": Fig7Config, "fig8_extrapolation": Fig8Config, "fig3_learning_curves": Fig3Config}
)
