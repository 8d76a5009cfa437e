"""Low-rank factors of the ground truth and their maps (section 4.1; Figs. 2 and 4): single runs, no sweep.

Fig. 4 shows V* for a few goals beside its rank-n reconstruction and the n state factors; Fig. 2 maps the state
and goal embeddings of the rank-n SVD of V* with t-SNE. Each builds its own world (a registered one by name) and its
ground truth (``World.q_star``, supplement A), as every cell does, so it reads no root pipeline artefact.

Both take a gym world whose goals are sets of states (``minigrid_empty_5x5``: 34 states, 9 goals, a goal the agent's
cell): V* is then S x G, a goal is drawn at its cell (World.goal_cell) and coloured as the states that achieve it.
Neither reads input features: only Q*.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.core.factorise import svd_factorise
from uvfa.core.validate import (
    Config,
    Fields,
    check_at_least,
    check_positive,
    check_positive_int,
    check_seed,
    param,
)
from uvfa.data.io import write_csv
from uvfa.envs.lavaworld import LAVA
from uvfa.envs.world import World, make_world
from uvfa.experiments.common import (
    ExperimentFields,
    Single,
    WorldConfig,
    check_rank,
    experiment_world,
)
from uvfa.plots import four_rooms as four_rooms_plots
from uvfa.plots import lavaworld as lava_plots

__all__ = [
    "FIG2",
    "FIG4",
    "Fig2Config",
    "Fig4Config",
    "fig2_embeddings",
    "fig2_report",
    "fig4_factors",
    "fig4_report",
    "goal_colours",
    "goal_lava",
    "state_colours",
]


#: the rank of both sections: that of the SVD of V*
_svd_rank = Fields.rank.variant(
    suffix=": the rank of the truncated SVD of the S x G matrix V*(s, g) = max_a Q*_g(s, a)"
)


@dataclass(frozen=True)
class Fig4Config(WorldConfig):
    """``fig4_factors``: V* for a few goals, its rank-n reconstruction, and the n state factors (Fig. 4). It builds
    its own world and ground truth, as every cell does, so it reads no root pipeline artefact."""

    section: ClassVar[str] = "fig4_factors"

    rank: int = _svd_rank(3)
    goals: int = param(5, check_positive_int, what="an integer >= 1")
    """number of goals shown, spread evenly over the goal indices."""
    env: str = ExperimentFields.world(suffix="; every state is a goal")
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()


def fig4_factors(cfg: Fig4Config) -> dict:
    """V*(s, g) = max_a Q*_g(s, a) of every goal g = state of ``cfg``'s world as an S x G matrix, its rank-n SVD,
    and ``goals`` goals spread over the map.

    Returns ``goals`` (K,), ``v_star`` (K, S), ``v_rank`` (K, S), ``factors`` (S, n) (phi_hat) and ``map`` (the
    world's flat map for figures, uvfa.envs.world.World.map_view).
    """
    world = experiment_world(cfg.section, cfg.env, cfg.layout_file, cfg.gamma)
    most = min(world.n_states, world.n_goals)  # the S x G matrix's rank
    if cfg.rank > most:
        raise ConfigError(f"{cfg.section}.rank: must lie in [1, {most}], got {cfg.rank}")
    v = world.q_star.max(axis=2).T  # (S, G)
    factors = svd_factorise(v, cfg.rank)
    recon = factors.reconstruct()
    k = min(cfg.goals, v.shape[1])
    goals = np.unique(np.linspace(0, v.shape[1] - 1, k).round().astype(int))
    return {
        "goals": goals,
        "v_star": v[:, goals].T,
        "v_rank": recon[:, goals].T,
        "factors": factors.phi_hat,
        "map": world.map_view(),
    }


@dataclass(frozen=True)
class Fig2Config(Config):
    """``fig2_embeddings``: low-rank embeddings of V* and their t-SNE maps (Fig. 2, section 4.1)."""

    section: ClassVar[str] = "fig2_embeddings"

    env: str = ExperimentFields.named_world("one_room_7x7")
    gamma: float = Fields.gamma()
    rank: int = _svd_rank(suffix=" (G = S where every state is a goal)")
    perplexity: float = param(5.0, check_positive)
    """sklearn t-SNE perplexity (capped at (points - 1) / 3)."""
    tsne_iterations: int = param(2000, check_at_least, 250, why="sklearn's minimum")
    """sklearn t-SNE iterations (max_iter), >= 250."""
    tsne_seed: int = param(0, check_seed)
    """t-SNE seed (exact method, so the map is a fixed function of the seed)."""


def _cell_colours(world: World, cells: np.ndarray, lava: np.ndarray) -> np.ndarray:
    """(K, 4) RGBA of (room, row, col) ``cells`` (K, 3): row red, column blue, room green; ``lava`` (K,) black."""
    rooms, r, c = (cells[:, i].astype(np.float64) for i in range(3))
    red = 0.1 + 0.8 * r / max(world.height - 1, 1)
    blue = 0.1 + 0.8 * c / max(world.width - 1, 1)
    green = 0.2 + 0.6 * rooms / max(world.n_rooms - 1, 1) if world.n_rooms > 1 else np.full_like(r, 0.55)
    rgba = np.stack([red, green, blue, np.ones_like(r)], axis=1)
    rgba[lava, :3] = 0.0
    return rgba


def goal_lava(world: World) -> np.ndarray:
    """(G,) bool: goals at a lava cell (World.goal_cell; the lava states where goals are states, none in a gym
    world)."""
    cells = world.goal_cell(np.arange(world.n_goals))
    return world.terrain[cells[:, 0], cells[:, 1], cells[:, 2]] == LAVA


def state_colours(world: World) -> np.ndarray:
    """(S, 4) RGBA: a colour per state from its position (row: red, column: blue, room: green); lava black.

    The states of one cell (a gym world's headings) share its colour."""
    return _cell_colours(world, world.cells, world.lava)


def goal_colours(world: World) -> np.ndarray:
    """(G, 4) RGBA: a goal's colour is its cell's (World.goal_cell), so a state and the goal it achieves share one and
    the panels of Fig. 2 correspond (where goals are states, :func:`state_colours` itself)."""
    return _cell_colours(world, world.goal_cell(np.arange(world.n_goals)), goal_lava(world))


def _tsne(points: np.ndarray, cfg: Fig2Config) -> np.ndarray:
    from sklearn.manifold import TSNE

    perplexity = min(cfg.perplexity, (len(points) - 1) / 3.0)
    tsne = TSNE(
        n_components=2,
        perplexity=perplexity,
        method="exact",
        init="pca",
        random_state=cfg.tsne_seed,
        max_iter=cfg.tsne_iterations,
    )
    return tsne.fit_transform(points.astype(np.float64))


def _move_edges(src: np.ndarray, dst: np.ndarray, lava: np.ndarray) -> np.ndarray:
    """(E, 2) the distinct pairs (a < b) of ``src`` != ``dst`` (each (S * A,)), neither in ``lava``."""
    pairs = np.stack([np.minimum(src, dst), np.maximum(src, dst)], axis=1)
    return np.unique(pairs[(src != dst) & ~lava[src] & ~lava[dst]], axis=0)


def fig2_embeddings(cfg: Fig2Config) -> dict:
    """Rank-n SVD of V* (S x G; G = S where goals are states), V* ~ phi_hat psi_hat^T, and 2-D t-SNE maps of phi_hat
    and psi_hat (section 4.1, Fig. 2).

    Returns: terrain (R, H, W), cells (S, 3), lava (S,) bool, v_star (S, G) [s, g], phi_hat (S, n),
    psi_hat (G, n), left_out (S,) bool the terminal states (gamma_ext = 0: lava, a gym world's goal square), which
    reach no goal, so their rows of V* and phi_hat are 0 and t-SNE would pile them up on one point, state_xy (S, 2)
    (NaN where left out), goal_xy (G, 2) (lava goals included), colours (S, 4) (:func:`state_colours`), edges (E, 2)
    the pairs of distinct states one move apart, neither left out (s < s'; a move onto the door joins the entry
    cell), singular_values (n,); of the goals: achieved (S,) each state's goal (TabularMDP.goal_of), goal_cells
    (G, 3) (World.goal_cell), goal_lava (G,) bool, goal_colours (G, 4) (:func:`goal_colours`: a state's colour is
    that of the goal it achieves) and goal_edges (E', 2) the pairs of distinct non-lava goals one move apart (where
    goals are states: cells, lava, colours and edges again, and left_out is lava).
    """
    section = "fig2_embeddings"
    world = make_world(cfg.env, None, cfg.gamma)  # cfg.env passed check_named_env: its name alone builds it
    mdp, q_star = world.mdp, world.q_star
    v = q_star.max(axis=2).T  # (S, G): V*_g(s)
    check_rank(f"{section}.rank", cfg.rank, *v.shape)
    factors = svd_factorise(v, cfg.rank)
    src = np.repeat(np.arange(mdp.n_states), mdp.n_actions)
    dst = mdp.next_state.reshape(-1)
    lava, lava_goals = world.lava, goal_lava(world)
    left_out = lava | (mdp.gamma_ext == 0)  # a LavaWorld's terminals are its lava states
    edges = _move_edges(src, dst, left_out)
    state_xy = np.full((world.n_states, 2), np.nan)
    state_xy[~left_out] = _tsne(factors.phi_hat[~left_out], cfg)  # their rows of V* are all 0: one point
    return {
        "terrain": world.terrain,
        "cells": world.cells,
        "lava": lava,
        "left_out": left_out,
        "v_star": v,
        "phi_hat": factors.phi_hat,
        "psi_hat": factors.psi_hat,
        "state_xy": state_xy,
        "goal_xy": _tsne(factors.psi_hat, cfg),
        "colours": state_colours(world),
        "edges": edges,
        "singular_values": factors.singular_values,
        "achieved": mdp.goal_of(np.arange(mdp.n_states)),
        "goal_cells": world.goal_cell(np.arange(world.n_goals)),
        "goal_lava": lava_goals,
        "goal_colours": goal_colours(world),
        "goal_edges": _move_edges(mdp.goal_of(src), mdp.goal_of(dst), lava_goals),
    }


def fig4_report(cfg: Fig4Config, out: Path) -> None:
    """Fig. 4's files in ``out``: results.csv (V* and its rank-n reconstruction per goal and state), factors.csv
    (the n state factors) and fig4_factors.png."""
    res = fig4_factors(cfg)
    layout = res["map"]
    k, s = res["v_star"].shape
    cells = layout.cells[layout.point_of_state]  # each state's cell on the map (a gym world: several a cell)
    rows = pd.DataFrame(
        {
            "goal": np.repeat(res["goals"], s),
            "state": np.tile(np.arange(s), k),
            "row": np.tile(cells[:, 0], k),
            "col": np.tile(cells[:, 1], k),
            "v_star": res["v_star"].ravel(),
            "v_rank": res["v_rank"].ravel(),
            "rank": cfg.rank,
        }
    )
    write_csv(out / "results.csv", rows)
    factor_table = pd.DataFrame(
        {
            "state": np.arange(s),
            "row": cells[:, 0],
            "col": cells[:, 1],
            **{f"e{d}": res["factors"][:, d] for d in range(cfg.rank)},
        }
    )
    write_csv(out / "factors.csv", factor_table)
    goals, v_star, v_rank, phi = res["goals"], res["v_star"], res["v_rank"], res["factors"]
    if not layout.moves:  # several states a cell: each cell's mean over its states, the goal at its cell
        goals, v_star, v_rank = layout.point_of_goal[goals], layout.project(v_star), layout.project(v_rank)
        phi = layout.project(phi.T).T
    four_rooms_plots.factor_maps(out / "fig4_factors.png", layout, goals, v_star, v_rank, phi)


def fig2_report(cfg: Fig2Config, out: Path) -> None:
    """Fig. 2's files in ``out``: results.csv (one row per state: its t-SNE point and phi_hat, and those of the goal
    it achieves, goal_x, goal_y, psi*; where goals are sets of states a ``goal`` column names that goal, each goal on
    the rows of its states) and fig2_embeddings.png."""
    res = fig2_embeddings(cfg)
    cells = np.asarray(res["cells"])
    s = len(cells)
    goal = np.asarray(res["achieved"])  # (S,): the goal of each state's row (the state itself where goals are states)
    own = {} if np.array_equal(goal, np.arange(s)) else {"goal": goal}
    write_csv(
        out / "results.csv",
        pd.DataFrame(
            {
                "state": np.arange(s),
                "room": cells[:, 0],
                "row": cells[:, 1],
                "col": cells[:, 2],
                "lava": res["lava"],
                **own,
                "state_x": res["state_xy"][:, 0],
                "state_y": res["state_xy"][:, 1],
                "goal_x": res["goal_xy"][goal, 0],
                "goal_y": res["goal_xy"][goal, 1],
                **{f"phi{d}": res["phi_hat"][:, d] for d in range(res["phi_hat"].shape[1])},
                **{f"psi{d}": res["psi_hat"][goal, d] for d in range(res["psi_hat"].shape[1])},
            }
        ),
    )
    lava_plots.fig2(out / "fig2_embeddings.png", res)


#: the single runs of this protocol (uvfa.experiments.registry lists them)
FIG4 = Single(Fig4Config, fig4_report)
FIG2 = Single(Fig2Config, fig2_report)
