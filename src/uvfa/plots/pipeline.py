"""Figures: value maps with greedy arrows (as in Fig. 8), embeddings on the map, loss curves.

Maps take anything with ``walls`` (H, W) bool, ``cells`` (S, 2) and ``n_states`` (:class:`MapLike`): a world's
map view (uvfa.envs.world.World.map_view: LavaWorld's rooms side by side, lava outlined; a Minigrid world's cells) or
a gridworld layout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uvfa.data.io import atomic_path  # noqa: E402
from uvfa.envs.gridworld import ACTION_DELTAS  # noqa: E402


class MapLike(Protocol):
    """What a map figure reads: ``walls`` (H, W) bool (True off the map), ``cells`` (P, 2) (row, col) of each map
    point and ``n_states`` (P); optionally ``lava`` (P,) bool, outlined."""

    walls: np.ndarray
    cells: np.ndarray
    n_states: int


def save_figure(fig, path: str | Path) -> None:
    # No Software/version metadata, so the PNG bytes depend only on the picture.
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)


def _on_map(layout: MapLike, values: np.ndarray) -> np.ma.MaskedArray:
    grid = np.full(layout.walls.shape, np.nan)
    grid[layout.cells[:, 0], layout.cells[:, 1]] = values
    return np.ma.masked_invalid(grid)


def draw_map(ax, layout: MapLike, values: np.ndarray, vmin=None, vmax=None, cmap="viridis"):
    ax.imshow(layout.walls, cmap="Greys", vmin=0, vmax=1.5, interpolation="nearest")
    im = ax.imshow(_on_map(layout, values), cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
    lava = getattr(layout, "lava", None)  # LavaWorld map views (uvfa.envs.world.World.map_view) mark lava
    if lava is not None and lava.any():
        ax.scatter(
            layout.cells[lava, 1],
            layout.cells[lava, 0],
            marker="s",
            s=40,
            facecolors="none",
            edgecolors="orangered",
            linewidths=1.2,
        )
    ax.set_xticks([])
    ax.set_yticks([])
    return im


def value_maps(
    path: str | Path,
    layout: MapLike,
    goals: np.ndarray,
    q_hat: np.ndarray,
    q_star: np.ndarray,
    title: str,
    arrows: bool = True,
    label: str = "max_a Q(s, a, g)",
) -> None:
    """For each goal: max_a Q on the map with greedy-action arrows; UVFA above, ground truth below.

    goals: (K,) states (map points); q_hat, q_star: (K, S, A). arrows: draw the greedy action of the four moves
    (up, right, down, left); false for worlds whose actions are not moves on the map (Minigrid's turns).
    """
    k = len(goals)
    fig, axes = plt.subplots(2, k, figsize=(3.2 * k, 6.4), squeeze=False)
    vmax = float(max(q_hat.max(), q_star.max()))
    vmin = float(min(q_hat.min(), q_star.min(), 0.0))
    for j, g in enumerate(goals):
        for i, (q, name) in enumerate(((q_hat[j], "UVFA"), (q_star[j], "ground truth"))):
            ax = axes[i, j]
            im = draw_map(ax, layout, q.max(axis=1), vmin, vmax)
            greedy = q.argmax(axis=1)
            dy, dx = ACTION_DELTAS[greedy, 0], ACTION_DELTAS[greedy, 1]
            others = (np.arange(layout.n_states) != g) & arrows
            ax.quiver(
                layout.cells[others, 1],
                layout.cells[others, 0],
                dx[others],
                -dy[others],
                color="white",
                scale=1.0,
                scale_units="xy",
                width=0.008,
                headwidth=4,
                pivot="middle",
            )
            ax.plot(layout.cells[g, 1], layout.cells[g, 0], "o", color="red", markersize=7)
            ax.set_title(f"{name}, goal {int(g)}", fontsize=9)
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.7, label=label)
    fig.suptitle(title)
    save_figure(fig, path)


def embedding_maps(
    path: str | Path, layout: MapLike, phi_states: np.ndarray, psi_goals: np.ndarray, goals: np.ndarray
) -> None:
    """Each embedding dimension on the map: phi(s, .) averaged over actions (top), psi(g) (bottom).

    phi_states: (S, n); psi_goals: (G, n) for ``goals`` (G,) states.
    """
    n = phi_states.shape[1]
    fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 4.8), squeeze=False)
    for d in range(n):
        lim = float(max(np.abs(phi_states[:, d]).max(), 1e-12))
        draw_map(axes[0, d], layout, phi_states[:, d], -lim, lim, cmap="coolwarm")
        axes[0, d].set_title(f"phi e{d}", fontsize=9)
        psi_full = np.full(layout.n_states, np.nan)
        psi_full[goals] = psi_goals[:, d]
        lim = float(max(np.nanmax(np.abs(psi_full)), 1e-12))
        draw_map(axes[1, d], layout, psi_full, -lim, lim, cmap="coolwarm")
        axes[1, d].set_title(f"psi e{d}", fontsize=9)
    fig.suptitle("State embeddings phi(s) (mean over actions) and goal embeddings psi(g)")
    save_figure(fig, path)


def loss_curve(path: str | Path, step: np.ndarray, curves: dict[str, np.ndarray], ylabel: str) -> None:
    """Lines of ``curves`` against ``step`` on a log y-axis."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, values in curves.items():
        ax.plot(step, values, label=name)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel(ylabel)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)
