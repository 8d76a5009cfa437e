"""The paper's four-rooms experiments (sections 3-4), one function per sweep cell.

Each cell function takes its typed config, the ground truth (Q*, and the MDP or, for the neural cells, the
:class:`uvfa.envs.world.World` whose ``features`` are the networks' inputs) and the sweep value, and returns one
row per seed: plain dicts of the params that made the row and the measured numbers (no timings, so the same
params and seed give the same row). The stage scripts
``stages/cell.py`` (through :mod:`uvfa.experiments.registry`) and ``stages/report.py`` do the file work.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.core.factorise import svd_factorise
from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality
from uvfa.core.validate import (
    Config,
    check_at_least,
    check_choice,
    check_each,
    check_int_list,
    check_open_unit,
    check_positive,
    check_positive_int,
    param,
)
from uvfa.envs.gridworld import Layout, parse_layout
from uvfa.envs.world import World
from uvfa.learn.supervised import q_matrix


@dataclass(frozen=True)
class Fig4Config(Config):
    """``fig4_factors``: V* for a few goals, its rank-n reconstruction, and the n state factors (Fig. 4)."""

    section: ClassVar[str] = "fig4_factors"

    rank: int = param(3, check_positive_int, what="an integer >= 1")
    """n of the truncated SVD of the S x G matrix V*(s, g) = max_a Q*_g(s, a)."""
    goals: int = param(5, check_positive_int, what="an integer >= 1")
    """number of goals shown, spread evenly over the goal indices."""


def row_params(cfg) -> dict:
    """The scalar params of a config, for every result row (the sweep lists are left out: each row
    carries its own sweep value)."""
    return {k: v for k, v in asdict(cfg).items() if not isinstance(v, tuple)}


def fig4_factors(cfg: Fig4Config, q_star: np.ndarray, layout: Layout) -> dict:
    """V*(s, g) = max_a Q*_g(s, a) as an S x G matrix, its rank-n SVD, and ``goals`` goals spread over the map.

    Returns ``goals`` (K,), ``v_star`` (K, S), ``v_rank`` (K, S) and ``factors`` (S, n) (phi_hat).
    """
    v = q_star.max(axis=2).T  # (S, G)
    factors = svd_factorise(v, cfg.rank)
    recon = factors.reconstruct()
    k = min(cfg.goals, v.shape[1])
    goals = np.unique(np.linspace(0, v.shape[1] - 1, k).round().astype(int))
    return {"goals": goals, "v_star": v[:, goals].T, "v_rank": recon[:, goals].T, "factors": factors.phi_hat}


EXPERIMENTS = {"fig4_factors": Fig4Config}


# ------------------------------------------------------------------------------------------
# Neural UVFAs on four-rooms: interpolation (Fig. 7), extrapolation (Fig. 8), learning curves (Fig. 3)
# ------------------------------------------------------------------------------------------

FEATURE_KINDS = ("coords", "onehot")
FIG3_METHODS = ("e2e_concat", "e2e_dot", "two_stage_dot")
FIG8_ARCHS = ("partially_symmetric", "two_stream")


def check_fig3_method(param: str, value: str) -> None:
    """One method of the Fig. 3 sweep (:data:`FIG3_METHODS`)."""
    if value not in FIG3_METHODS:
        raise ConfigError(f"{param}: each must be one of {', '.join(FIG3_METHODS)}, got {value!r}")


@dataclass(frozen=True)
class Fig7Config(Config):
    """``fig7_interpolation``: two-stream Q UVFA, two-stage training, goals a random half (Fig. 7)."""

    section: ClassVar[str] = "fig7_interpolation"

    samples: tuple = param(
        (100, 300, 1000, 3000, 10000, 30000, 100000),
        check_each,
        check_positive_int,
        what="a list of integers >= 1",
        convert=int,
    )
    """the sweep: regression samples seen (steps = ceil(samples / batch_size)); one DVC cell each."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the embedding dimension."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    state_features: str = param("onehot", check_choice, FEATURE_KINDS)
    """phi's state input: ``onehot`` | ``coords``."""
    goal_features: str = param("coords", check_choice, FEATURE_KINDS)
    """psi's goal input: ``coords`` | ``onehot``."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


@dataclass(frozen=True)
class Fig8Config(Config):
    """``fig8_extrapolation``: training goals in three rooms, test goals in the fourth (Fig. 8, section 4.3)."""

    section: ClassVar[str] = "fig8_extrapolation"

    seeds: tuple = param(tuple(range(10)), check_int_list, 0)
    """the sweep: one DVC cell per seed."""
    test_room: int = param(3, check_at_least, 0)
    """room of the test goals: 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right."""
    arch: str = param("partially_symmetric", check_choice, FIG8_ARCHS)
    """``partially_symmetric`` (the paper's) | ``two_stream``."""
    features: str = param("coords", check_choice, FEATURE_KINDS)
    """the shared input of states and goals: ``coords`` | ``onehot``."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the embedding dimension."""
    steps: int = param(10000, check_positive_int)
    """two-stage regression updates."""
    fine_tune_steps: int = param(0, check_at_least, 0)
    """updates of the optional third stage, end-to-end fine-tuning (0 = none)."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""
    figure_goals: int = param(3, check_positive_int, what="an integer >= 1")
    """number of test goals drawn in the figure."""


@dataclass(frozen=True)
class Fig3Config(Config):
    """``fig3_learning_curves``: e2e concat, e2e two-stream dot and two-stage dot on the same data (Fig. 3).

    Data: Q* of the training goals (a random half, per seed), all (s, a) entries; curves on training and test goals.
    """

    section: ClassVar[str] = "fig3_learning_curves"

    methods: tuple = param(FIG3_METHODS, check_each, check_fig3_method)
    """the sweep: ``e2e_concat``, ``e2e_dot``, ``two_stage_dot``; one DVC cell each."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n of the two-stream models."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    steps: int = param(4000, check_positive_int)
    """training updates (minibatches)."""
    eval_every: int = param(200, check_positive_int)
    """updates per curve point."""
    state_features: str = param("onehot", check_choice, FEATURE_KINDS)
    """phi's state input: ``onehot`` | ``coords``."""
    goal_features: str = param("coords", check_choice, FEATURE_KINDS)
    """psi's goal input: ``coords`` | ``onehot``."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def split_metrics(
    q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, train: np.ndarray, test: np.ndarray, tau: float
) -> dict:
    """MSE over all (s, a) and mean policy quality, on the training and on the test goals."""
    out = {}
    for name, goals in (("train", train), ("test", test)):
        out[f"mse_{name}"] = float(((q_hat[goals] - q_star[goals]) ** 2).mean())
        out[f"policy_quality_{name}"] = float(np.nanmean(policy_quality(q_hat[goals], q_star[goals], mdp, goals, tau)))
    return out


def q_table(model, x_states: np.ndarray, x_goals: np.ndarray) -> np.ndarray:
    import torch

    with torch.no_grad():
        return model.table(torch.from_numpy(x_states), torch.from_numpy(x_goals)).double().numpy()  # (G, S, A)


def two_stage_model(arch: str, x_states, x_goals, q_star, train, rank, hidden, seed, mdp):
    """Stage 1 (SVD of the training goals' columns) and an initialised model for stage 2."""
    import torch

    from uvfa.learn.training import factor_targets
    from uvfa.models.architectures import build_uvfa

    matrix = q_matrix(q_star[train])  # (S * A, G_T)
    if rank > min(matrix.shape):
        raise ConfigError(
            f"rank: {rank} exceeds the {matrix.shape[0]} x {matrix.shape[1]} matrix of the training goals "
            "(set a smaller rank in experiments/params.yaml)"
        )
    targets = factor_targets(matrix, rank, n_actions=mdp.n_actions)
    generator = torch.Generator().manual_seed(seed)
    model = build_uvfa(
        arch, "Q", "dot", x_states.shape[1], x_goals.shape[1], mdp.n_actions, rank, hidden, generator=generator
    )
    return model, targets, generator


def fig7_cell(cfg: Fig7Config, q_star: np.ndarray, world: World, samples: int) -> list[dict]:
    """Interpolation (section 4.2): two-stage training on a random half of the goals, ``samples`` regression samples."""
    import torch

    from uvfa.learn.horde import split_goals
    from uvfa.learn.training import train_two_stage

    torch.set_num_threads(1)
    mdp, x_states, x_goals = world.mdp, world.features(cfg.state_features), world.features(cfg.goal_features)
    steps = -(-int(samples) // cfg.batch_size)
    rows = []
    for seed in range(cfg.seeds):
        train, test = split_goals(
            world.n_states,
            cfg.train_goal_fraction,
            np.random.default_rng(seed),
            param="fig7_interpolation.train_goal_fraction",
        )
        model, targets, generator = two_stage_model(
            "two_stream", x_states, x_goals, q_star, train, cfg.rank, cfg.hidden, seed, mdp
        )
        train_two_stage(
            model,
            x_states,
            targets.phi,
            x_goals[train],
            targets.psi,
            steps,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_every=steps,
        )
        q_hat = q_table(model, x_states, x_goals)
        rows.append(
            {
                "experiment": "fig7_interpolation",
                **row_params(cfg),
                "samples": int(samples),
                "steps": steps,
                "seed": seed,
                **split_metrics(q_hat, q_star, mdp, train, test, cfg.tau),
            }
        )
    return rows


def fig8_cell(cfg: Fig8Config, q_star: np.ndarray, world: World, seed: int) -> tuple[list[dict], dict]:
    """Extrapolation (section 4.3): train on goals in three rooms (of the gridworld ``world``), test on the fourth.

    Returns the seed's row and, for the figure, ``goals`` (K,) test goals with ``q_hat`` (K, S, A).
    """
    import torch

    from uvfa.learn.supervised import split_by_room
    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage

    torch.set_num_threads(1)
    mdp, x = world.mdp, world.features(cfg.features)
    layout = parse_layout(world.text, source="fig8_extrapolation")  # the rooms are the gridworld's
    train, test = split_by_room(layout, cfg.test_room, param="fig8_extrapolation.test_room")
    model, targets, generator = two_stage_model(cfg.arch, x, x, q_star, train, cfg.rank, cfg.hidden, seed, mdp)
    train_two_stage(
        model,
        x,
        targets.phi,
        x[train],
        targets.psi,
        cfg.steps,
        generator=generator,
        lr=cfg.lr,
        batch_size=cfg.batch_size,
        eval_every=cfg.steps,
    )
    if cfg.fine_tune_steps:
        data = data_from_table(q_star[train], x, x[train])
        train_e2e(
            model,
            data,
            cfg.fine_tune_steps,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_every=cfg.fine_tune_steps,
        )
    q_hat = q_table(model, x, x)
    row = {
        "experiment": "fig8_extrapolation",
        **row_params(cfg),
        "seed": int(seed),
        **split_metrics(q_hat, q_star, mdp, train, test, cfg.tau),
    }
    pick = test[np.unique(np.linspace(0, len(test) - 1, min(cfg.figure_goals, len(test))).round().astype(int))]
    return [row], {"goals": pick, "q_hat": q_hat[pick]}


def fig3_cell(cfg: Fig3Config, q_star: np.ndarray, world: World, method: str) -> tuple[list[dict], list[dict]]:
    """Learning curves of one method for every seed (Fig. 3): metric rows (deterministic) and timing rows."""
    import torch

    from uvfa.learn.horde import split_goals
    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    check_fig3_method("fig3_learning_curves.methods", method)
    torch.set_num_threads(1)
    mdp, x_states, x_goals = world.mdp, world.features(cfg.state_features), world.features(cfg.goal_features)
    rows, timings = [], []
    for seed in range(cfg.seeds):
        train, test = split_goals(
            world.n_states,
            cfg.train_goal_fraction,
            np.random.default_rng(seed),
            param="fig3_learning_curves.train_goal_fraction",
        )

        def eval_fn(model):
            return split_metrics(q_table(model, x_states, x_goals), q_star, mdp, train, test, cfg.tau)

        common = dict(lr=cfg.lr, batch_size=cfg.batch_size, eval_fn=eval_fn, eval_every=cfg.eval_every)
        if method == "two_stage_dot":
            model, targets, generator = two_stage_model(
                "two_stream", x_states, x_goals, q_star, train, cfg.rank, cfg.hidden, seed, mdp
            )
            curve = train_two_stage(
                model, x_states, targets.phi, x_goals[train], targets.psi, cfg.steps, generator=generator, **common
            )
        else:
            generator = torch.Generator().manual_seed(seed)
            arch = "concat" if method == "e2e_concat" else "two_stream"
            model = build_uvfa(
                arch,
                "Q",
                None if arch == "concat" else "dot",
                x_states.shape[1],
                x_goals.shape[1],
                mdp.n_actions,
                cfg.rank,
                cfg.hidden,
                generator=generator,
            )
            data = data_from_table(q_star[train], x_states, x_goals[train])
            curve = train_e2e(model, data, cfg.steps, generator=generator, **common)
        names = ("mse_train", "mse_test", "policy_quality_train", "policy_quality_test")
        for i, step in enumerate(curve.step):
            rows.append(
                {
                    "experiment": "fig3_learning_curves",
                    **row_params(cfg),
                    "method": method,
                    "seed": seed,
                    "step": int(step),
                    "samples": int(step) * cfg.batch_size,
                    "loss": float(curve.loss[i]),
                    **{n: float(curve.metrics[n][i]) for n in names},
                }
            )
            timings.append({"method": method, "seed": seed, "step": int(step), "seconds": float(curve.seconds[i])})
    return rows, timings


EXPERIMENTS.update(
    {"fig7_interpolation": Fig7Config, "fig8_extrapolation": Fig8Config, "fig3_learning_curves": Fig3Config}
)
