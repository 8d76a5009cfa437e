"""Extrapolation to an unseen room (Fig. 8, section 4.3): training goals in every room of a world but one, test
goals in that one.

Any registered world with rooms (uvfa.envs.world.World.goal_rooms): a gridworld's or a gym world's wall map split at
its doorways (four-rooms: the paper's), a LavaWorld's own rooms. Where goals are sets of states (a gym world: a goal
is the agent's cell), psi reads ``goal_set_features`` of the goal's cell, since such a goal has no one observation;
``partially_symmetric`` then cannot share phi's first layer and is refused.

One cell per seed (:func:`fig8_cell`): for each form and input kind, two-stage training (stage 1 the rank-n SVD of the
training goals' data matrix, uvfa.experiments.common.two_stage_start; stage 2 phi and psi regressed onto its
factors), then, if asked, section 3.1's end-to-end fine-tuning; a row before and after it, and the figure's table of
learned action values beside Q* (:func:`value_columns`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pandas as pd

from uvfa.core.metrics import q_of_form, split_floors, split_scores, values_of_form
from uvfa.core.validate import (
    Fields,
    check_at_least,
    check_choice,
    check_positive,
    check_positive_int,
    param,
)
from uvfa.data.io import read_csvs, write_json
from uvfa.experiments.common import (
    CellResult,
    ExperimentFields,
    Sweep,
    WorldConfig,
    check_features_list,
    check_forms,
    check_goal_set_arch,
    experiment_world,
    goal_inputs,
    q_table,
    row_params,
    two_stage_start,
)
from uvfa.plots import four_rooms as four_rooms_plots
from uvfa.plots.pipeline import value_maps

__all__ = ["FIG8", "fig8_report", "FIG8_ARCHS", "Fig8Config", "fig8_cell", "value_columns"]

#: Fig. 8's architectures (uvfa.experiments.common.TWO_STREAM_ARCHS), section 4.3's partially symmetric one first
FIG8_ARCHS = ("partially_symmetric", "two_stream")


@dataclass(frozen=True)
class Fig8Config(WorldConfig):
    """``fig8_extrapolation``: training goals in three rooms, test goals in the fourth (Fig. 8, section 4.3)."""

    section: ClassVar[str] = "fig8_extrapolation"

    seeds: tuple = ExperimentFields.seed_sweep(tuple(range(10)))
    env: str = ExperimentFields.world(
        suffix="; its rooms split the goals (uvfa.envs.world.World.goal_rooms): the paper's is ``four_rooms``"
    )
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()
    lava_goals: bool = ExperimentFields.lava_goals()
    test_room: int = param(3, check_at_least, 0)
    """room of the test goals (a gridworld's or gym world's rooms numbered in row-major order of their first cell;
    four-rooms: 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right; a LavaWorld's in its layout's order);
    doorways are training goals."""
    arch: str = param("partially_symmetric", check_choice, FIG8_ARCHS)
    """``partially_symmetric`` (section 4.3: phi and psi share their first layer) | ``two_stream``."""
    forms: tuple = param(("V",), check_forms)
    """the UVFA forms: ``V`` (acted on through the model's one-step lookahead) and/or ``Q``; rows per form."""
    features: tuple = param(("observation", "onehot"), check_features_list)
    """the inputs tried, each the same for states and goals (section 4.3): ``onehot`` | ``observation`` (pixels)
    | ``coords``; rows per kind (``features`` column)."""
    goal_set_features: str = ExperimentFields.goal_set_features()
    rank: int = Fields.rank()
    steps: int = param(2000, check_positive_int)
    """two-stage regression updates (stage 2)."""
    fine_tune_steps: int = ExperimentFields.fine_tune_steps(
        1000, suffix="; rows for 0 (none) and, when > 0, for this many (``fine_tune`` column)"
    )
    lr: float = Fields.lr(suffix=" of the two-stage regression")
    fine_tune_lr: float = param(0.0005, check_positive)
    """Adam learning rate of the fine-tuning (not stated; at the two-stage 0.005 a fresh Adam undoes much of the
    two-stage fit: training-goal policy quality 0.93 -> 0.66 with pixel features)."""
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    tau: float = Fields.tau()
    figure_goals: int = Fields.figure_goals()

    def check_together(self) -> None:
        super().check_together()
        check_goal_set_arch(f"{self.section}.arch", self.arch, self.env)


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
    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage

    section = cfg.section
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    q_star, mdp = world.q_star, world.mdp
    candidates = world.goal_candidates(cfg.lava_goals)  # a gridworld's and a gym world's: every goal
    train, test = split_by_room(world.goal_rooms()[candidates], cfg.test_room, param=f"{section}.test_room")
    train, test = candidates[train], candidates[test]
    splits = {"train": train, "test": test}
    pick = test[np.unique(np.linspace(0, len(test) - 1, min(cfg.figure_goals, len(test))).round().astype(int))]
    rows, picture = [], []
    for form in cfg.forms:
        floors = split_floors(q_star, mdp, splits, train, form, cfg.tau)
        for kind in cfg.features:
            x = world.features(kind)
            x_goals = goal_inputs(world, x, cfg.goal_set_features)  # x itself where goals are states
            model, targets, generator = two_stage_start(
                cfg.arch,
                form,
                x,
                x_goals,
                q_star,
                train,
                cfg.rank,
                cfg.hidden,
                int(seed),
                mdp.n_actions,
                arch_param=f"{section}.arch",
                rank_param=f"{section}.rank",
            )
            common = dict(generator=generator, batch_size=cfg.batch_size)
            train_two_stage(
                model, x, targets.phi, x_goals[train], targets.psi, cfg.steps, lr=cfg.lr, eval_every=cfg.steps, **common
            )
            budgets = (0, cfg.fine_tune_steps) if cfg.fine_tune_steps else (0,)
            for fine_tune in budgets:
                if fine_tune:  # the third stage goes on from the two-stage model (the row before is its start)
                    data = data_from_table(values_of_form(q_star[train], form), x, x_goals[train])
                    train_e2e(model, data, fine_tune, lr=cfg.fine_tune_lr, eval_every=fine_tune, **common)
                table = q_table(model, x, x_goals)
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "form": form,
                        "features": kind,
                        "fine_tune": int(fine_tune),
                        "seed": int(seed),
                        **split_scores(table, form, q_star, mdp, splits, cfg.tau),
                        **floors,
                    }
                )
                picture.append(((form, kind, int(fine_tune)), q_of_form(table[pick], form, mdp, pick)))
    return rows, value_columns(int(seed), picture, pick, q_star, world.cells[:, 1:])


def value_columns(seed: int, picture: list, goals: np.ndarray, q_star: np.ndarray, cells: np.ndarray) -> dict:
    """Fig. 8's table of action values: one block per (form, features, fine_tune) of ``picture``, in order; ``cells``
    (S, 2) the (row, col) of each state (a gym world's: the agent's cell)."""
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
        "row": np.tile(cells[s_idx.ravel(), 0], n),
        "col": np.tile(cells[s_idx.ravel(), 1], n),
        "action": np.tile(a_idx.ravel(), n),
        "value": np.concatenate(cols["value"]) if n else np.zeros(0),
        "q_star": np.tile(q_star[goals].ravel(), n),
    }


def fig8_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """summary.json (per form, features and fine-tuning budget; the top-level keys for the setting drawn), the
    value maps of the first seed's first setting (its cell's values table carries the map and Q*) and the
    policy-quality bars with the floors."""
    first = int(results["seed"].min())
    values = read_csvs([out / "cells" / f"seed_{first}_values.csv"])
    drawn = values.iloc[0][["form", "features", "fine_tune"]].to_dict()
    settings = []
    for (form, features, fine_tune), frame in results.groupby(["form", "features", "fine_tune"], sort=True):
        test = frame["policy_quality_test"].to_numpy()
        entry = {"form": form, "features": features, "fine_tune": int(fine_tune), "seeds": int(len(test))}
        entry["policy_quality_test_mean"] = float(test.mean())
        entry["policy_quality_test_std"] = float(test.std(ddof=1)) if len(test) > 1 else 0.0
        for col in ("policy_quality_train", "mse_test", "mse_train"):
            entry[f"{col}_mean"] = float(frame[col].mean())
        for col in [c for c in frame.columns if c.startswith("floor_") and c.endswith("_test")]:
            entry[f"{col}_mean"] = float(frame[col].mean()) if frame[col].notna().any() else None
        settings.append(entry)
    key = (drawn["form"], drawn["features"], int(drawn["fine_tune"]))
    head = next(e for e in settings if (e["form"], e["features"], e["fine_tune"]) == key)
    summary = {**head, "settings": settings, "paper": "policy quality 24% +- 8% on the test room"}
    write_json(out / "summary.json", summary)
    pick = values[(values["form"] == drawn["form"]) & (values["features"] == drawn["features"])]
    pick = pick[pick["fine_tune"] == drawn["fine_tune"]]
    goals = np.unique(pick["goal"].to_numpy())
    states = pick.drop_duplicates("state").sort_values("state")
    cells = states[["row", "col"]].to_numpy()
    walls = np.ones((cells[:, 0].max() + 2, cells[:, 1].max() + 2), dtype=bool)  # off the state cells
    walls[cells[:, 0], cells[:, 1]] = False
    grid = SimpleNamespace(walls=walls, cells=cells, n_states=len(cells))
    n_actions = int(pick["action"].max()) + 1
    shape = (len(goals), len(cells), n_actions)
    gi = np.searchsorted(goals, pick["goal"].to_numpy())
    q_hat, q_star = np.zeros(shape), np.zeros(shape)
    where = (gi, pick["state"].to_numpy(), pick["action"].to_numpy())
    q_hat[where], q_star[where] = pick["value"].to_numpy(), pick["q_star"].to_numpy()
    acted = " (one-step lookahead of V)" if drawn["form"] == "V" else ""
    value_maps(
        out / "fig8_extrapolation.png",
        grid,
        goals,
        q_hat,
        q_star,
        f"Test goals in the held-out room: UVFA (top) vs ground truth (bottom)\nseed {first}, {drawn['form']} form{acted},\n"
        f"{drawn['features']} features, fine-tune {int(drawn['fine_tune'])}; "
        f"test policy quality {head['policy_quality_test_mean']:.2f} +- {head['policy_quality_test_std']:.2f} "
        f"over {head['seeds']} seeds",
    )
    four_rooms_plots.extrapolation_quality(out / "fig8_policy_quality.png", results)


def fig8_cell_result(cfg: Fig8Config, seed: int) -> CellResult:
    """:func:`fig8_cell` as a cell: its rows, and the figure's table of action values as the ``values`` output."""
    rows, values = fig8_cell(cfg, seed)
    return CellResult(rows, {"values": pd.DataFrame(values)})


#: the sweep of this protocol (uvfa.experiments.registry lists it)
FIG8 = Sweep(
    Fig8Config,
    "seeds",
    int,
    fig8_cell_result,
    "seed",
    "seed_{}.csv",
    "fig8_extrapolation",
    ("form", "features", "fine_tune", "seed"),
    fig8_report,
    ("values",),
)
