"""Figures of the experiments, drawn like the paper's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from uvfa.envs.gridworld import Layout
from uvfa.plots.pipeline import draw_map, plt, save_figure

LABELS = {
    "optspace": "OptSpace (observed entries)",
    "masked_sgd": "masked SGD (observed entries)",
    "svd_zero_fill": "SVD of zero-filled matrix",
    "svd_full": "SVD of the full matrix (upper bound)",
}


def completion_sweep(path: str | Path, results: pd.DataFrame, key: str) -> None:
    """Policy quality (left) and MSE on hidden entries (right) against ``key``: mean over seeds, min-max band."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for method, frame in results.groupby("method", sort=True):
        stats = frame.groupby(key)[["policy_quality", "mse_hidden"]].agg(["mean", "min", "max"])
        x = stats.index.to_numpy(dtype=float)
        for ax, col in zip(axes, ("policy_quality", "mse_hidden")):
            (line,) = ax.plot(
                x,
                stats[(col, "mean")],
                marker="o",
                markersize=3,
                label=LABELS.get(method, method),
                linestyle="--" if method == "svd_full" else "-",
            )
            ax.fill_between(x, stats[(col, "min")], stats[(col, "max")], color=line.get_color(), alpha=0.2)
    axes[0].set_ylabel("policy quality")
    axes[1].set_ylabel("MSE on hidden entries")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.set_xlabel(key)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Tabular completion on four-rooms against {key} (mean; band: min-max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)


def factor_maps(
    path: str | Path, layout: Layout, goals: np.ndarray, v_star: np.ndarray, v_rank: np.ndarray, factors: np.ndarray
) -> None:
    """Fig. 4: V* for each goal (top), its rank-n reconstruction (middle), the n state factors (bottom)."""
    k, n = len(goals), factors.shape[1]
    cols = max(k, n)
    fig, axes = plt.subplots(3, cols, figsize=(2.4 * cols, 7.5), squeeze=False)
    vmax = float(max(v_star.max(), v_rank.max()))
    for j in range(cols):
        for i in range(3):
            axes[i, j].axis("off")
    for j, g in enumerate(goals):
        for i, (v, name) in enumerate(((v_star[j], "V*"), (v_rank[j], f"rank {n}"))):
            ax = axes[i, j]
            ax.axis("on")
            draw_map(ax, layout, v, 0.0, vmax)
            ax.plot(layout.cells[g, 1], layout.cells[g, 0], "o", color="red", markersize=5)
            ax.set_title(f"{name}, goal {int(g)}", fontsize=9)
    for d in range(n):
        ax = axes[2, d]
        ax.axis("on")
        lim = float(np.abs(factors[:, d]).max())
        draw_map(ax, layout, factors[:, d], -lim, lim, cmap="coolwarm")
        ax.set_title(f"state factor {d}", fontsize=9)
    fig.suptitle("Four-rooms: V*_g (top), its rank-%d reconstruction (middle), the %d state factors (bottom)" % (n, n))
    fig.tight_layout()
    save_figure(fig, path)


def band(ax, x, frame: pd.DataFrame, key: str, col: str, label: str, log_y: bool = False, dotted_minmax: bool = False):
    stats = frame.groupby(key)[col].agg(["mean", "min", "max"])
    xs = stats.index.to_numpy(dtype=float) if x is None else x
    (line,) = ax.plot(xs, stats["mean"], marker="o", markersize=3, label=label)
    if dotted_minmax:
        ax.plot(xs, stats["min"], linestyle=":", color=line.get_color())
        ax.plot(xs, stats["max"], linestyle=":", color=line.get_color())
    else:
        ax.fill_between(xs, stats["min"], stats["max"], color=line.get_color(), alpha=0.2)
    if log_y:
        ax.set_yscale("log")


def interpolation(path: str | Path, results: pd.DataFrame) -> None:
    """Fig. 7: policy quality (top) and MSE (bottom) against training samples (log), training goals (left)
    and test goals (right); mean over seeds with the min-max band."""
    fig, axes = plt.subplots(2, 2, figsize=(9, 7), sharex=True)
    for j, split in enumerate(("train", "test")):
        band(axes[0, j], None, results, "samples", f"policy_quality_{split}", "two-stream, two-stage")
        band(axes[1, j], None, results, "samples", f"mse_{split}", "two-stream, two-stage", log_y=True)
        axes[0, j].set_title(f"{split} goals")
        axes[1, j].set_xlabel("training samples")
        for i in range(2):
            axes[i, j].set_xscale("log")
            axes[i, j].grid(alpha=0.3)
    axes[0, 0].set_ylabel("policy quality")
    axes[1, 0].set_ylabel("MSE")
    fig.suptitle("Interpolation to unseen goals on four-rooms (mean; band: min-max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)


def learning_curves(path: str | Path, results: pd.DataFrame, timings: pd.DataFrame) -> None:
    """Fig. 3: test MSE and test policy quality against steps (left) and training seconds (right);
    solid: mean over seeds, dotted: min and max."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    merged = results.merge(timings, on=["method", "seed", "step"], how="left")
    for method, frame in merged.groupby("method", sort=True):
        seconds = frame.groupby("step")["seconds"].mean().to_numpy()
        for i, (col, log_y) in enumerate((("mse_test", True), ("policy_quality_test", False))):
            band(axes[i, 0], None, frame, "step", col, method, log_y=log_y, dotted_minmax=True)
            band(axes[i, 1], seconds, frame, "step", col, method, log_y=log_y, dotted_minmax=True)
    axes[0, 0].set_ylabel("MSE on test goals")
    axes[1, 0].set_ylabel("policy quality on test goals")
    axes[1, 0].set_xlabel("training steps")
    axes[1, 1].set_xlabel("training seconds (mean over seeds)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Four-rooms: e2e concat, e2e two-stream dot, two-stage dot (dotted: min and max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)
