"""Ms Pacman figures: value maps as in Fig. 10, rank-n state factors over the maze as in supplement C's Fig. 14, and
the reach rates of the evaluation's policies with their floors (random, a goal-blind psi) and the UVFA's ceiling
(span).

Maps are drawn on the paper's 37 x 14 grid of Pacman positions (:data:`uvfa.envs.ms_pacman.GRID_X`,
``GRID_Y``): legal cells coloured by value, the rest (walls) dark. Pellets are marked at the
grid position Pacman eats them from (:func:`uvfa.envs.ms_pacman.pellet_cell`). PNGs carry no
Software metadata (uvfa.plots.pipeline.save_figure), so equal inputs give equal bytes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uvfa.envs import ms_pacman as mp  # noqa: E402
from uvfa.plots.pipeline import save_figure  # noqa: E402

GRID_W, GRID_H = len(mp.GRID_X), len(mp.GRID_Y)
ASPECT = 3.0  # a grid cell is 4 px wide and 12 px tall on screen


def grid_of(cells: np.ndarray, values: np.ndarray) -> np.ma.MaskedArray:
    """(14, 37) masked grid: ``values`` (C,) at the legal ``cells`` (C, 2) RAM (x, y), masked elsewhere."""
    grid = np.full((GRID_H, GRID_W), np.nan)
    cells = np.asarray(cells)
    grid[(cells[:, 1] - mp.GRID_Y[0]) // 12, (cells[:, 0] - mp.GRID_X[0]) // 4] = values
    return np.ma.masked_invalid(grid)


def _draw(ax, cells, values, vmin, vmax, cmap="viridis"):
    ax.set_facecolor("#20203a")
    im = ax.imshow(grid_of(cells, values), cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest", aspect=ASPECT)
    ax.set_xticks([])
    ax.set_yticks([])
    return im


def _pellets(ax, pellets, **kw):
    if len(pellets):
        rc = mp.pellet_cell(pellets)
        ax.scatter(rc[:, 0], rc[:, 1], **kw)


def value_maps(
    path: str | Path,
    cells: np.ndarray,
    train: np.ndarray,
    test: np.ndarray,
    horde_maps: np.ndarray,
    uvfa_maps: np.ndarray,
    mse: np.ndarray,
    title: str,
) -> None:
    """Fig. 10: training pellets, test pellets, then per test pellet the Horde's map (top) and the UVFA's (bottom).

    cells: (C, 2) legal cells; train (G_T,), test (K,) pellet indices; horde_maps, uvfa_maps:
    (K, C) max_a Q over the cells (each pellet's pair on its own colour scale); mse: (K,) their MSE.
    """
    k = len(test)
    # constrained layout keeps titles, maps and each column's colour bar apart
    fig, axes = plt.subplots(2, k + 1, figsize=(3.4 * (k + 1), 4.6), squeeze=False, layout="constrained")
    blank = np.zeros(len(cells))
    for row, (name, chosen, colour) in enumerate(
        (("training pellets", train, "deepskyblue"), ("test pellets", test, "red"))
    ):
        ax = axes[row, 0]
        _draw(ax, cells, blank, 0, 1, cmap="Greys")
        _pellets(ax, np.arange(mp.N_PELLETS), s=3, c="grey")
        _pellets(ax, chosen, s=18, c=colour, edgecolors="black", linewidths=0.4)
        ax.set_title(f"{name} ({len(chosen)})", fontsize=9)
    for j, g in enumerate(test):
        # one colour scale per pellet (its Horde and UVFA maps share it): values differ a lot between pellets
        vmin = float(min(horde_maps[j].min(), uvfa_maps[j].min()))
        vmax = float(max(horde_maps[j].max(), uvfa_maps[j].max(), vmin + 1e-9))
        for row, (maps, name) in enumerate(((horde_maps, "Horde"), (uvfa_maps, "UVFA"))):
            ax = axes[row, j + 1]
            im = _draw(ax, cells, maps[j], vmin, vmax)
            _pellets(ax, [g], s=30, c="red", marker="*", edgecolors="white", linewidths=0.5)
            label = f"{name}, pellet {int(g)}" + (f" (MSE {mse[j]:.2g})" if row == 1 else "")
            ax.set_title(label, fontsize=9)
        fig.colorbar(im, ax=axes[:, j + 1].tolist(), shrink=0.8, label="max_a Q(c, a, g)")
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path)


def state_factors(path: str | Path, cells: np.ndarray, factors: np.ndarray, title: str) -> None:
    """Fig. 14: each of the n state factors (C, n), phi(c) averaged over actions, as a map over the maze."""
    n = factors.shape[1]
    cols = min(n, 5)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 1.9 * rows + 0.6), squeeze=False)
    for d in range(rows * cols):
        ax = axes[d // cols, d % cols]
        if d >= n:
            ax.axis("off")
            continue
        lim = float(max(np.abs(factors[:, d]).max(), 1e-12))
        _draw(ax, cells, factors[:, d], -lim, lim, cmap="coolwarm")
        ax.set_title(f"factor {d + 1}", fontsize=9)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path)


#: how reach_rates names the evaluation's policies (stages/pacman_evaluate.py's POLICIES)
REACH_LABELS = {
    "uvfa": "UVFA soft-max",
    "demon": "own demon",
    "span": "span: best fit\nfrom the Horde",
    "nearest": "nearest training\npellet's demon",
    "random": "uniform random",
    "blind": "goal-blind psi\n(training mean)",
}
#: The floors drawn across each panel: policy -> (legend label, line style).
REACH_FLOORS = {"random": ("random (floor)", "--"), "blind": ("goal-blind psi (floor)", "-.")}


def reach_rates(
    path: str | Path,
    ghosts: list[str],
    policies: list[str],
    rate: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    max_steps: int,
    title: str,
) -> None:
    """Reach rate of each policy within ``max_steps``, one panel per ghost setting, with 95% intervals.

    ghosts: (M,) ghost settings (active, frozen); policies: (P,) keys of :data:`REACH_LABELS`; rate, low, high:
    (M, P) the pooled rate and its interval. The uniform random policy and the goal-blind psi (``blind``: the UVFA
    with the training pellets' mean embedding for every pellet) are the floors, also drawn as lines across each
    panel (:data:`REACH_FLOORS`); ``span`` (the own demon's Q fitted from the training Horde's) is the most a UVFA
    built on that Horde can reach in squared error.
    """
    rate, low, high = (np.asarray(a, dtype=np.float64) for a in (rate, low, high))
    shape = (len(ghosts), len(policies))
    if rate.shape != shape or low.shape != shape or high.shape != shape:
        raise ValueError(
            f"rate, low and high must be (ghosts, policies) = {shape}, got {rate.shape}, {low.shape}, {high.shape}"
        )
    unknown = [p for p in policies if p not in REACH_LABELS]
    if unknown:
        raise ValueError(f"unknown policies {unknown}; expected some of {list(REACH_LABELS)}")
    colours = {
        "uvfa": "tab:blue",
        "demon": "tab:green",
        "span": "tab:purple",
        "nearest": "tab:orange",
        "blind": "darkgrey",
    }
    fig, axes = plt.subplots(1, len(ghosts), figsize=(6.4 * len(ghosts), 4.0), squeeze=False, sharey=True)
    x = np.arange(len(policies))
    for m, (ax, g) in enumerate(zip(axes[0], ghosts)):
        err = np.stack([rate[m] - low[m], high[m] - rate[m]])
        ax.bar(x, rate[m], color=[colours.get(p, "grey") for p in policies], yerr=err, capsize=3)
        floors = [(p, *REACH_FLOORS[p]) for p in policies if p in REACH_FLOORS]
        for p, label, style in floors:
            ax.axhline(rate[m, list(policies).index(p)], color="grey", linestyle=style, linewidth=1, label=label)
        if floors:
            ax.legend(loc="upper right", fontsize=8)
        for xi, r, h in zip(x, rate[m], high[m]):
            ax.text(xi, h + 0.02, f"{r:.3f}", ha="center", va="bottom", fontsize=8)
        ax.set_xticks(x, [REACH_LABELS[p] for p in policies], fontsize=8)
        ax.set_ylim(0, 1.1)
        ax.set_title(f"ghosts {g}", fontsize=10)
        ax.set_xlabel("policy on the test pellets (bars: 95% Wilson interval)", fontsize=9)
    axes[0, 0].set_ylabel(f"reach rate within {max_steps} steps")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)
