"""Tabular completion (section 4.1): Figs. 5 and 6, one function per sweep cell, and Fig. 13's single completion.

Section 4.1 represents "the data as a sparse matrix M of (s, g) pairs", completes it "such that
M ~ phi_hat^T psi_hat, reconstructing V(s, g; theta) := phi_hat_s^T psi_hat_g", and scores the completed values'
soft-max policy (supplement A). Both forms of section 3 are run in every cell (a ``form`` column):

- ``V``: M[s, g] = V*_g(s) = max_a Q*_g(s, a), an S x G matrix (the paper's words); the policy acts on the
  model's one-step lookahead Q_hat(s, a, g) = R_g(s, a, s') + gamma_g(s') V_hat(s', g), s' = T(s, a)
  (uvfa.core.metrics.q_of_form; supplement D's V(T_a(s), g) with a model).
- ``Q``: M[s * A + a, g] = Q*_g(s, a), an (S * A) x G matrix (Algorithm 1's M_{t, g} = Q_g(s_t, a_t)); the
  policy acts on Q_hat itself.

Hide ``sparsity`` of M's entries (drawn uniformly per seed), complete at rank n from the rest
(uvfa.core.completion.complete_factors), and score (uvfa.core.metrics.completion_scores); beside it the rank-n SVD of the full matrix (method ``svd_full``), the upper
bound, and the floors of uvfa.core.metrics.split_floors (split ``all``: the uniform policy, a goal-blind psi, the
lookahead with V_hat = 0), so a reader sees what the completion adds. Each cell runs every world of ``envs``
(an ``env`` column), built by uvfa.envs.world.make_world: a built-in name or a user's layout file.

Goals are the states (section 4: G subset of S, every goal a column of M); in a LavaWorld ``lava_goals`` false
(the default; the paper does not say) drops the lava cells from the goals, i.e. from M's columns and from the
policy-quality average. Lava cells stay states (rows of M, start states of the policy evaluation). A gym world's
goals are sets of states (``minigrid_empty_5x5``: 34 states, 9 goals, a goal the agent's cell): M's columns are its
G goals (Q* is (G, S, A)). No section reads input features: only Q*.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd

from uvfa.core.completion import COMPLETION_METHODS, complete_factors
from uvfa.core.errors import ConfigError
from uvfa.core.factorise import svd_factorise
from uvfa.core.matrix import data_matrix, draw_mask
from uvfa.core.mdp import TabularMDP
from uvfa.core.metrics import FORMS, completion_scores, split_floors
from uvfa.core.validate import (
    Config,
    Fields,
    SharedField,
    check_choice,
    check_each,
    check_fraction,
    check_int_list,
    check_number,
    check_positive,
    check_positive_int,
    check_seed,
    param,
)
from uvfa.data.io import write_csv, write_json
from uvfa.envs.world import NAMED_WORLDS
from uvfa.experiments.common import (
    FILE_ENVS,
    ExperimentFields,
    Single,
    Sweep,
    WorldConfig,
    check_rank,
    experiment_world,
    row_params,
    rows_only,
)
from uvfa.plots import four_rooms as four_rooms_plots
from uvfa.plots import lavaworld as lava_plots

__all__ = [
    "FIG5",
    "FIG6",
    "FIG13",
    "Fig5Config",
    "Fig6Config",
    "Fig13Config",
    "check_layout_files",
    "check_names",
    "completion_rows",
    "fig5_cell",
    "fig6_cell",
    "fig13_completion",
    "fig13_report",
    "fig5_report",
    "fig6_report",
]


def check_names(param: str, values, allowed: tuple[str, ...]) -> None:
    """A non-empty list of names, each one of ``allowed``, none repeated."""
    if not values:
        raise ConfigError(f"{param}: must list at least one of {', '.join(allowed)}")
    for value in values:
        check_choice(param, value, allowed)
    if len(set(values)) != len(values):
        raise ConfigError(f"{param}: has repeated values {list(values)!r}")


def check_layout_files(section: str, envs, layout_file: str) -> None:
    """``layout_file`` names a file when ``envs`` lists ``file`` or ``lava_file`` (at most one of them: the one file
    is read as that kind, and only then; the cell stage depends on the file it names whatever ``envs`` lists, since
    experiments/dvc.yaml interpolates it)."""
    listed = [e for e in envs if e in FILE_ENVS]
    if len(listed) > 1:
        raise ConfigError(f"{section}.envs: lists both {listed[0]} and {listed[1]}, but there is one layout_file")
    if listed and not layout_file:
        raise ConfigError(
            f"{section}.layout_file: required when envs lists {listed[0]} (a path relative to experiments/, where "
            "the cells run, e.g. ../layouts/example.txt)"
        )


#: the fields of the completion sections, Figs. 5 and 6 (their common base) and Fig. 13
_lava_goals = ExperimentFields.lava_goals.variant(
    suffix="; so they are neither columns of the matrix nor in the policy-quality average"
)
_method = SharedField(
    "als",
    check_choice,
    COMPLETION_METHODS,
    doc="""completion method (uvfa.core.completion.complete_factors): ``als`` (masked alternating least squares, the
    default: it converges best), ``optspace`` (the paper's, Keshavan et al. 2009; preconditioned), ``masked_sgd``
    (Adam on the observed entries) or ``svd_zero_fill`` (naive baseline).""",
)
_iterations = SharedField(
    50,
    check_positive_int,
    doc="""iteration budget of ``als`` (sweeps; it also stops when the objective stalls) and ``optspace`` (cleaning
    steps); not read by ``masked_sgd`` (``steps``) nor ``svd_zero_fill``. 50 ALS sweeps score within 0.005 of 500 in
    policy quality (four-rooms, rank 7 V and rank 20 Q, half hidden) at a tenth of the time.""",
)
_ridge = SharedField(
    0.05,
    check_positive,
    doc="""``als``'s ridge penalty on the embeddings (the paper's OptSpace has none). 0.05 measured best over ranks
    3-20 on both default worlds in form V (0.01: rank-7 V quality on the 7x7 LavaWorld 0.75 +- 0.12, 0.05: 0.84).""",
)
_steps = SharedField(
    2000, check_positive_int, doc="Adam steps of ``masked_sgd`` (full batch; its own budget, not ``iterations``)."
)
_sparsity = SharedField(
    0.5,
    check_fraction,
    doc="fraction of the matrix's entries hidden, in [0, 1) ((s, g) entries in form V, (s, a, g) in form Q).",
)


@dataclass(frozen=True)
class _CompletionConfig(Config):
    """The fields Figs. 5 and 6 share; each config adds its sweep and the one setting it holds fixed."""

    envs: tuple = param(("four_rooms", "one_room_7x7"), check_names, NAMED_WORLDS)
    """worlds run in every cell (an ``env`` column), each a uvfa.envs.world.make_world name: ``four_rooms``, a
    built-in LavaWorld (``one_room_7x7``, ``two_rooms_7x7``, ``three_rooms_7x7``, ``two_rooms_10x10``), or
    ``file`` / ``lava_file`` (a gridworld / LavaWorld layout file, ``layout_file``)."""
    layout_file: str = ExperimentFields.layout_file("``envs`` lists ``file`` or ``lava_file``")
    gamma: float = Fields.gamma()
    forms: tuple = param(FORMS, check_names, FORMS)
    """UVFA forms run in every cell (a ``form`` column): ``V`` completes the S x G matrix of V*(s, g) and acts
    through the world's model (one-step lookahead), ``Q`` the (S * A) x G matrix of Q*(s, a, g)."""
    lava_goals: bool = _lava_goals()
    seeds: int = ExperimentFields.seeds(suffix=" (the seed draws the hidden entries and the method's randomness)")
    method: str = _method()
    iterations: int = _iterations()
    ridge: float = _ridge()
    steps: int = _steps()
    tau: float = Fields.tau()

    def check_together(self) -> None:
        check_layout_files(self.section, self.envs, self.layout_file)


@dataclass(frozen=True)
class Fig5Config(_CompletionConfig):
    """``fig5_rank``: tabular completion of V* (and Q*) against the rank, half the entries hidden (Fig. 5)."""

    section: ClassVar[str] = "fig5_rank"

    ranks: tuple = param(tuple(range(1, 21)), check_int_list, 1)
    """the sweep: completion ranks n, one DVC cell each."""
    sparsity: float = _sparsity()


@dataclass(frozen=True)
class Fig6Config(_CompletionConfig):
    """``fig6_sparsity``: tabular completion against the fraction of hidden entries, at one rank (Fig. 6)."""

    section: ClassVar[str] = "fig6_sparsity"

    sparsities: tuple = param(
        (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8), check_each, check_number, 0.0, 1.0, low_open=False
    )
    """the sweep: fractions of the matrix's entries hidden, each in [0, 1); one DVC cell each."""
    rank: int = Fields.rank(suffix=", the completion rank (the paper's 7)")


def completion_rows(
    experiment: str,
    q_star: np.ndarray,
    mdp: TabularMDP,
    rank: int,
    sparsity: float,
    seeds: int,
    method: str,
    *,
    form: str = "V",
    goals: np.ndarray | None = None,
    iterations: int = 50,
    ridge: float = 0.05,
    steps: int = 2000,
    tau: float = 0.05,
    rank_param: str = "rank",
    sparsity_param: str = "sparsity",
    params: dict | None = None,
) -> list[dict]:
    """Tabular completion (section 4.1) of one world in one form: hide ``sparsity`` of the matrix's entries,
    complete at ``rank`` from the rest, and score; beside it the rank-n SVD of the full matrix, the upper bound.

    q_star: (S, S, A), Q* of every goal g = state; goals: the goal states (columns; default every state).
    Returns two rows per seed (``method`` and ``svd_full``), each with the floors of the goals (split ``all``,
    uvfa.core.metrics.split_floors; the goal-blind psi predicts the mean over every goal), ``observed_entries``
    and ``degrees_of_freedom`` = rank (R + C - rank) of the factorisation (above the observed entries the
    completion is underdetermined and only the method's regularisation picks one). A rank above min(R, C) is a
    ConfigError naming ``<experiment>.<rank_param>``.
    """
    if form not in FORMS:
        raise ConfigError(f"{experiment}.forms: must be one of {', '.join(FORMS)}, got {form!r}")
    goals = np.arange(q_star.shape[0]) if goals is None else np.asarray(goals, dtype=np.int64)
    matrix = data_matrix(q_star, goals, form)
    check_rank(f"{experiment}.{rank_param}", rank, *matrix.shape)
    floors = split_floors(q_star, mdp, {"all": goals}, goals, form, tau)
    bound = svd_factorise(matrix, rank).reconstruct()
    bound_quality = None
    rows = []
    for seed in range(seeds):
        mask = draw_mask(matrix.shape, sparsity, seed, param=f"{experiment}.{sparsity_param}")
        base = {
            "experiment": experiment,
            **(params or {}),
            "form": form,
            "rank": rank,
            "sparsity": sparsity,
            "seed": seed,
            "n_goals": int(goals.size),
            "observed_entries": int(mask.sum()),
            "degrees_of_freedom": int(rank * (sum(matrix.shape) - rank)),
        }
        recon = complete_factors(
            method, matrix, mask, rank, seed, iterations=iterations, ridge=ridge, steps=steps
        ).reconstruct()
        rows.append({**base, "method": method, **completion_scores(recon, matrix, mask, q_star, mdp, goals, form, tau)})
        if bound_quality is None:  # the bound's policy does not depend on the mask: scored once
            bound_quality = completion_scores(bound, matrix, mask, q_star, mdp, goals, form, tau)
        err = (bound - matrix) ** 2
        scores = {
            **bound_quality,
            "mse_hidden": float(err[~mask].mean()) if (~mask).any() else math.nan,
            "mse_observed": float(err[mask].mean()),
        }
        rows.append({**base, "method": "svd_full", **scores})
    for row in rows:
        row.update(floors)
    return rows


def _cell(experiment: str, cfg, rank: int, sparsity: float, rank_param: str, sparsity_param: str) -> list[dict]:
    """Every world of ``cfg.envs`` and form of ``cfg.forms``, in that order, at one rank and sparsity."""
    rows = []
    for env in cfg.envs:
        # the one layout_file is the file of the envs' file / lava_file entry (uvfa.envs.world.make_world)
        world = experiment_world(experiment, env, cfg.layout_file if env in FILE_ENVS else "", cfg.gamma)
        q_star = world.q_star  # supplement A: every goal (every state)
        goals = world.goal_candidates(cfg.lava_goals)  # without lava_goals, the non-lava states
        for form in cfg.forms:
            rows += completion_rows(
                experiment,
                q_star,
                world.mdp,
                rank,
                sparsity,
                cfg.seeds,
                cfg.method,
                form=form,
                goals=goals,
                iterations=cfg.iterations,
                ridge=cfg.ridge,
                steps=cfg.steps,
                tau=cfg.tau,
                rank_param=rank_param,
                sparsity_param=sparsity_param,
                params={**row_params(cfg), "env": env},
            )
    return rows


def fig5_cell(cfg: Fig5Config, rank: int) -> list[dict]:
    """Fig. 5's cell of one rank: every env, form and seed at ``cfg.sparsity`` (rows of :func:`completion_rows`)."""
    return _cell("fig5_rank", cfg, rank, cfg.sparsity, "ranks", "sparsity")


def fig6_cell(cfg: Fig6Config, sparsity: float) -> list[dict]:
    """Fig. 6's cell of one sparsity: every env, form and seed at ``cfg.rank`` (rows of :func:`completion_rows`)."""
    return _cell("fig6_sparsity", cfg, cfg.rank, sparsity, "rank", "sparsities")


@dataclass(frozen=True)
class Fig13Config(WorldConfig):
    """``fig13_completion``: the data matrix of V* (or Q*), an observed subset, and its rank-n completion (Fig. 13)."""

    section: ClassVar[str] = "fig13_completion"

    env: str = ExperimentFields.world("two_rooms_7x7")
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()
    form: str = param("V", check_choice, FORMS)
    """``V``: the S x G matrix of V*(s, g) (section 4.1's matrix of (s, g) pairs), acted on through the world's model
    (one-step lookahead); ``Q``: the (S * A) x G matrix of Q*(s, a, g). G: the goals (the states where goals are
    states, less lava unless ``lava_goals``; a gym world's goal indices)."""
    lava_goals: bool = _lava_goals()
    rank: int = Fields.rank(suffix=", the completion rank")
    sparsity: float = _sparsity()
    method: str = _method()
    iterations: int = _iterations()
    ridge: float = _ridge()
    steps: int = _steps()
    seed: int = param(0, check_seed)
    """seed of the mask and the method."""
    tau: float = Fields.tau()


def fig13_completion(cfg: Fig13Config) -> dict:
    """Hide ``sparsity`` of the matrix of ``cfg.form`` (uvfa.core.matrix.data_matrix of Q* (G_all, S, A): V form
    M[s, g] = V*_g(s); Q form M[s * A + a, g] = Q*_g(s, a)) and complete it at rank n from the rest (section 4.1).

    Returns: matrix (R, G), mask (R, G) bool (True = observed), phi_hat (R, n), psi_hat (G, n), reconstruction =
    phi_hat @ psi_hat.T (the paper's phi_hat^T psi_hat), goals (G,) the goal indices of the columns
    (World.goal_candidates: the goal states where goals are states, else a gym world's goal indices), form, n_actions,
    the scalars of uvfa.core.metrics.completion_scores (policy_quality, mse_hidden, mse_observed, mse_all,
    mse_q_all) and floors (the ``floor_<name>_all`` columns of uvfa.core.metrics.split_floors).
    """
    section = "fig13_completion"
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star = world.mdp, world.q_star
    goals = world.goal_candidates(cfg.lava_goals)
    matrix = data_matrix(q_star, goals, cfg.form)
    check_rank(f"{section}.rank", cfg.rank, *matrix.shape)
    mask = draw_mask(matrix.shape, cfg.sparsity, cfg.seed, param=f"{section}.sparsity")
    factors = complete_factors(
        cfg.method, matrix, mask, cfg.rank, cfg.seed, iterations=cfg.iterations, ridge=cfg.ridge, steps=cfg.steps
    )
    recon = factors.reconstruct()
    return {
        "matrix": matrix,
        "mask": mask,
        "phi_hat": factors.phi_hat,
        "psi_hat": factors.psi_hat,
        "reconstruction": recon,
        "goals": goals,
        "form": cfg.form,
        "n_actions": mdp.n_actions,
        **completion_scores(recon, matrix, mask, q_star, mdp, goals, cfg.form, cfg.tau),
        "floors": split_floors(q_star, mdp, {"all": goals}, goals, cfg.form, cfg.tau),
    }


def fig5_report(out: Path, results: pd.DataFrame, extras) -> None:
    """Fig. 5's figure in ``out`` from its collected rows: policy quality and MSE against the rank."""
    four_rooms_plots.completion_sweep(out / "fig5_rank.png", results, "rank")


def fig6_report(out: Path, results: pd.DataFrame, extras) -> None:
    """Fig. 6's figure in ``out`` from its collected rows: policy quality and MSE against the sparsity."""
    four_rooms_plots.completion_sweep(out / "fig6_sparsity.png", results, "sparsity")


def fig13_report(cfg: Fig13Config, out: Path) -> None:
    """Fig. 13's files in ``out``: results.csv (every entry of the matrix, observed or not, and its completion),
    summary.json (the scores and floors) and fig13_completion.png."""
    res = fig13_completion(cfg)
    n_rows, n_goals = res["matrix"].shape
    row = np.repeat(np.arange(n_rows), n_goals)
    per_state = res["n_actions"] if res["form"] == "Q" else 1  # Q rows are s * A + a
    write_csv(
        out / "results.csv",
        pd.DataFrame(
            {
                "form": res["form"],
                "row": row,
                "state": row // per_state,
                "action": row % per_state if res["form"] == "Q" else -1,  # -1: a V row has no action
                "goal": np.tile(res["goals"], n_rows),  # the goal's index (its state where goals are states)
                "value": res["matrix"].ravel(),
                "observed": res["mask"].ravel(),
                "reconstruction": res["reconstruction"].ravel(),
            }
        ),
    )
    write_json(
        out / "summary.json",
        {k: res[k] for k in ("mse_hidden", "mse_observed", "mse_all", "mse_q_all", "policy_quality")}
        | res["floors"]
        | {k: getattr(cfg, k) for k in ("env", "form", "lava_goals", "rank", "sparsity", "method", "iterations")}
        | {"ridge": cfg.ridge, "steps": cfg.steps, "goals": int(n_goals)},
    )
    lava_plots.fig13(out / "fig13_completion.png", res)


#: the sweeps and the single run of this protocol (uvfa.experiments.registry lists them)
FIG5 = Sweep(
    Fig5Config,
    "ranks",
    int,
    rows_only(fig5_cell),
    "rank",
    "rank_{}.csv",
    "fig5_rank",
    ("env", "form", "rank", "method", "seed"),
    fig5_report,
)
FIG6 = Sweep(
    Fig6Config,
    "sparsities",
    float,
    rows_only(fig6_cell),
    "sparsity",
    "sparsity_{}.csv",
    "fig6_sparsity",
    ("env", "form", "sparsity", "method", "seed"),
    fig6_report,
)
FIG13 = Single(Fig13Config, fig13_report)
