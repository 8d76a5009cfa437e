"""Figures of the experiments, drawn like the paper's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from uvfa.core.metrics import FORMS
from uvfa.plots.pipeline import MapLike, draw_map, plt, save_figure

LABELS = {
    "als": "masked ALS (observed entries)",
    "optspace": "OptSpace (observed entries)",
    "masked_sgd": "masked SGD (observed entries)",
    "svd_zero_fill": "SVD of zero-filled matrix",
    "svd_full": "SVD of the full matrix (upper bound)",
}


def completion_sweep(path: str | Path, results: pd.DataFrame, key: str) -> None:
    """Figs. 5 and 6: policy quality (top) and MSE on the hidden entries (bottom) against ``key`` (``rank`` or
    ``sparsity``), one column per (env, form) in the rows' order: mean over seeds with the min-max band per method
    (dashed: the full matrix's SVD, the bound), and the floors of the goals (``floor_<name>_all``, dashed grey)."""
    frame = results.copy()
    if "env" not in frame.columns:  # rows of before the envs and forms: four-rooms' Q* only
        frame["env"] = "four_rooms"
    if "form" not in frame.columns:
        frame["form"] = "Q"
    panels = list(dict.fromkeys(zip(frame["env"], frame["form"])))
    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 7.5), squeeze=False)
    for j, (env, form) in enumerate(panels):
        panel = frame[(frame["env"] == env) & (frame["form"] == form)]
        for method, part in panel.groupby("method", sort=True):
            stats = part.groupby(key)[["policy_quality", "mse_hidden"]].agg(["mean", "min", "max"])
            x = stats.index.to_numpy(dtype=float)
            for ax, col in zip(axes[:, j], ("policy_quality", "mse_hidden")):
                (line,) = ax.plot(
                    x,
                    stats[(col, "mean")],
                    marker="o",
                    markersize=3,
                    label=LABELS.get(method, method),
                    linestyle="--" if method == "svd_full" else "-",
                )
                ax.fill_between(x, stats[(col, "min")], stats[(col, "max")], color=line.get_color(), alpha=0.2)
        draw_floors(axes[0, j], panel, "all")
        if {"degrees_of_freedom", "observed_entries"} <= set(panel.columns):
            under = panel[panel["degrees_of_freedom"] > panel["observed_entries"]]
            if len(under):  # from here on the observed entries do not determine a rank-n factorisation
                for ax in axes[:, j]:
                    ax.axvline(
                        float(under[key].min()),
                        color="0.5",
                        linestyle=":",
                        linewidth=1.0,
                        label="n (R + C - n) > observed entries",
                    )
        axes[0, j].set_ylim(min(-0.05, float(panel["policy_quality"].min()) - 0.02), 1.05)
        what = "V*(s, g), S x G" if form == "V" else "Q*(s, a, g), (S A) x G"
        axes[0, j].set_title(f"{env}, form {form}: {what}", fontsize=9)
        axes[0, j].set_ylabel("policy quality (1: optimal, 0: uniform random)")
        axes[1, j].set_ylabel("MSE on hidden entries")
        if panel["mse_hidden"].notna().any():
            axes[1, j].set_yscale("log")
        for ax in axes[:, j]:
            ax.set_xlabel("rank n" if key == "rank" else "sparsity (fraction of entries hidden)")
            ax.grid(alpha=0.3)
        axes[0, j].legend(fontsize=6, loc="lower right" if key == "rank" else "lower left")
    fixed = (
        f"{frame['sparsity'].iloc[0]:.0%} of the entries hidden" if key == "rank" else f"rank {frame['rank'].iloc[0]}"
    )
    fig.suptitle(
        f"Tabular completion against {key} ({fixed}; mean over {frame['seed'].nunique()} seeds, band: min-max)"
    )
    fig.tight_layout()
    save_figure(fig, path)


def factor_maps(
    path: str | Path, layout: MapLike, goals: np.ndarray, v_star: np.ndarray, v_rank: np.ndarray, factors: np.ndarray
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


#: the floors of uvfa.core.metrics.split_floors, as the figures label them
FLOOR_LABELS = {
    "random": "uniform random",
    "goal_blind": "goal-blind psi (mean of the training goals)",
    "lookahead_zero": "lookahead with V = 0",
}


def draw_floors(ax, frame: pd.DataFrame, split: str, forms=None) -> None:
    """The floors of ``split`` (``floor_<name>_<split>`` columns, mean over rows) as labelled dashed lines, per
    form when the frame has a ``form`` column (the lookahead floor exists in form V only)."""
    groups = frame.groupby("form", sort=True) if "form" in frame.columns else [("", frame)]
    ax.axhline(0.0, linestyle="--", linewidth=0.8, color="black", label=f"floor: {FLOOR_LABELS['random']}")
    styles = {"goal_blind": ("--", "dimgray"), "lookahead_zero": ("-.", "darkgray")}
    for form, part in groups:
        if forms is not None and form not in forms:
            continue
        for name, (style, color) in styles.items():
            col = f"floor_{name}_{split}"
            if col not in part.columns or not part[col].notna().any():
                continue
            where = f" ({form})" if form else ""
            ax.axhline(
                float(part[col].mean()),
                linestyle=style,
                linewidth=1.0,
                color=color if form in ("", "V") else "tan",
                label=f"floor: {FLOOR_LABELS[name]}{where}",
            )


def interpolation(path: str | Path, results: pd.DataFrame) -> None:
    """Fig. 7: policy quality (top) and MSE (bottom) against training samples (log), training goals (left)
    and test goals (right); one line per architecture and form (mean over seeds, min-max band), the floors
    dashed. MSE is of V_hat against V* in form V, of Q_hat against Q* in form Q."""
    fig, axes = plt.subplots(2, 2, figsize=(14, 8), sharex=True)
    for (arch, form), frame in results.groupby(["arch", "form"], sort=True):
        inputs = f"{frame['state_input'].iloc[0]} / {frame['goal_input'].iloc[0]}" if "state_input" in frame else ""
        label = f"{arch}, {form} form ({inputs})"
        for j, split in enumerate(("train", "test")):
            band(axes[0, j], None, frame, "samples", f"policy_quality_{split}", label)
            band(axes[1, j], None, frame, "samples", f"mse_{split}", label, log_y=True)
    for j, split in enumerate(("train", "test")):
        draw_floors(axes[0, j], results, split)
        axes[0, j].set_title(f"{split} goals")
        axes[1, j].set_xlabel("training samples")
        for i in range(2):
            axes[i, j].set_xscale("log")
            axes[i, j].grid(alpha=0.3)
    axes[0, 0].set_ylabel("policy quality")
    axes[1, 0].set_ylabel("MSE (V form: of V; Q form: of Q)")
    axes[0, 1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle("Interpolation to unseen goals on four-rooms, two-stage training (mean; band: min-max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)


def learning_curves(path: str | Path, results: pd.DataFrame, timings: pd.DataFrame) -> None:
    """Fig. 3: test MSE (top) and test policy quality (bottom) against training steps, one column per form,
    and against training seconds (last column); solid: mean over seeds, dotted: min and max; floors dashed."""
    keys = ["method", "form", "seed", "step"] if "form" in results.columns else ["method", "seed", "step"]
    merged = results.merge(timings, on=keys, how="left")
    forms = [f for f in FORMS if f in set(merged["form"])] if "form" in merged.columns else [""]
    fig, axes = plt.subplots(2, len(forms) + 1, figsize=(5 * (len(forms) + 1), 7), squeeze=False)
    for j, form in enumerate(forms):
        part = merged[merged["form"] == form] if form else merged
        for method, frame in part.groupby("method", sort=True):
            seconds = frame.groupby("step")["seconds"].mean().to_numpy()
            for i, (col, log_y) in enumerate((("mse_test", True), ("policy_quality_test", False))):
                band(axes[i, j], None, frame, "step", col, method, log_y=log_y, dotted_minmax=True)
                band(axes[i, -1], seconds, frame, "step", col, f"{method} ({form})", log_y=log_y, dotted_minmax=True)
        draw_floors(axes[1, j], part, "test")
        axes[0, j].set_title(f"{form} form" if form else "")
        axes[1, j].set_xlabel("training steps")
        axes[0, j].legend(fontsize=7)
        axes[1, j].legend(fontsize=6, loc="best")
    axes[0, 0].set_ylabel("MSE on test goals (V form: of V; Q form: of Q)")
    axes[1, 0].set_ylabel("policy quality on test goals")
    axes[1, -1].set_xlabel("training seconds (mean over seeds)")
    axes[0, -1].legend(fontsize=6)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.suptitle("Four-rooms: e2e concat, e2e two-stream dot, two-stage dot (dotted: min and max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)


def extrapolation_quality(path: str | Path, results: pd.DataFrame) -> None:
    """Fig. 8's numbers: mean policy quality (+- std over seeds) on the training rooms' goals and on the held-out
    room's, per form, features and fine-tuning budget; the floors of the test room dashed."""
    settings = results.groupby(["form", "features", "fine_tune"], sort=True)
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * settings.ngroups + 3), 4.5))
    x = np.arange(settings.ngroups)
    names = []
    for k, split in enumerate(("train", "test")):
        stats = settings[f"policy_quality_{split}"].agg(["mean", "std"])
        ax.bar(
            x + (k - 0.5) * 0.38, stats["mean"], 0.38, yerr=stats["std"].fillna(0), capsize=3, label=f"{split} goals"
        )
        names = [f"{form} form\n{features}\nfine-tune {ft}" for form, features, ft in stats.index]
    draw_floors(ax, results, "test")
    ax.axhline(0.24, linestyle=":", color="crimson", linewidth=1.0, label="paper: 0.24 +- 0.08 (test room)")
    ax.set_xticks(x, names, fontsize=8)
    ax.set_ylabel("policy quality")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(
        "Extrapolation to the held-out room\n(mean +- std over seeds; dashed: the test room's floors)", fontsize=10
    )
    fig.tight_layout()
    save_figure(fig, path)
