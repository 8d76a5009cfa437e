"""Figures of the direct-bootstrapping experiments (Figs. 11, 12 and supplement D), from result rows.

PNGs are written without timestamp or Software metadata (uvfa.plots.pipeline.save_figure), so equal rows give
equal bytes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uvfa.experiments.bootstrap import fig11_series, fig12_series, figD_series
from uvfa.plots.pipeline import plt, save_figure


def _line(ax, x, stats: dict, label: str, **kw):
    (line,) = ax.plot(x, stats["mean"], marker="o", markersize=3, label=label, **kw)
    ax.fill_between(x, stats["min"], stats["max"], color=line.get_color(), alpha=0.2)
    return line


def fig11(path: str | Path, rows: list[dict]) -> None:
    """Fig. 11: policy quality after training against the held-out fraction of (s, g) pairs: all pairs,
    held-out and trained pairs; mean over seeds, band min-max."""
    s = fig11_series(rows)
    x = s["held_out_fraction"]
    fig, ax = plt.subplots(figsize=(6, 4))
    _line(ax, x, s["policy_quality"], "all pairs (policy quality)")
    _line(ax, x, s["policy_quality_held_out"], "held-out pairs", linestyle="--")
    _line(ax, x, s["policy_quality_trained"], "trained pairs", linestyle=":")
    ax.set_xlabel("fraction of (s, g) pairs held out")
    ax.set_ylabel("policy quality")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Direct bootstrapping, 2-room 10x10 LavaWorld (mean; band min-max over seeds)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def fig12(path: str | Path, rows: list[dict]) -> None:
    """Fig. 12: policy quality (left) and MSE (right) on the test goals against added samples (log x),
    transfer vs scratch; samples 0 drawn at the left edge (x = 1)."""
    s = fig12_series(rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for method in sorted(s):
        x = np.maximum(s[method]["samples"], 1.0)
        _line(axes[0], x, s[method]["policy_quality_test"], method)
        _line(axes[1], x, s[method]["mse_test"], method)
    axes[0].set_ylabel("policy quality (test goals)")
    axes[1].set_ylabel("MSE (test goals)")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("added samples on the test goals (0 drawn at 1)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Transfer to new goals, 3-room 7x7 LavaWorld, n = 15 (mean; band min-max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)


def figD_curves(path: str | Path, rows: list[dict]) -> None:
    """Supplement D: policy quality against updates, one panel per environment, one line per model."""
    s = figD_series(rows)
    envs = sorted({run.split("/")[0] for run in s})
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 4), squeeze=False)
    for ax, env in zip(axes[0], envs):
        for run in sorted(r for r in s if r.startswith(env + "/")):
            _line(ax, s[run]["step"], s[run]["policy_quality"], run.split("/")[1])
        ax.set_title(env, fontsize=9)
        ax.set_xlabel("updates")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0, 0].set_ylabel("policy quality")
    fig.suptitle("Reachability embeddings, h = gamma ** D (mean; band min-max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)


def figD_projection(path: str | Path, cells: np.ndarray, projection: np.ndarray, title: str = "") -> None:
    """2-D PCA projection (S, 2) of the learned state embeddings, coloured by row (left) and column
    (right) of each cell (S, 2); neighbouring cells joined, so a recovered plane shows as a grid."""
    cells = np.asarray(cells)[:, -2:]
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
    index = {tuple(c): i for i, c in enumerate(cells.tolist())}
    for ax, k, name in ((axes[0], 0, "row"), (axes[1], 1, "column")):
        for i, (r, c) in enumerate(cells.tolist()):
            for dr, dc in ((0, 1), (1, 0)):
                j = index.get((r + dr, c + dc))
                if j is not None:
                    ax.plot(projection[[i, j], 0], projection[[i, j], 1], color="0.8", linewidth=0.6, zorder=1)
        sc = ax.scatter(projection[:, 0], projection[:, 1], c=cells[:, k], cmap="viridis", s=18, zorder=2)
        fig.colorbar(sc, ax=ax, label=name)
        ax.set_xlabel("PC 1")
        ax.set_ylabel("PC 2")
        ax.set_title(f"coloured by {name}", fontsize=9)
    fig.suptitle(title or "Learned state embeddings phi(s), 2-D PCA")
    fig.tight_layout()
    save_figure(fig, path)
