"""Figures of the LavaWorld experiments (uvfa.experiments.factors, curves, interpolation, horde, completion), drawn like the paper's Figs. 2, 3, 7, 9 and 13.

Each function takes the rows (a list of dicts or a DataFrame) or the dict an experiment returns, and a PNG
path; PNGs carry no timestamp or Software metadata (uvfa.plots.pipeline.save_figure), so equal inputs give equal bytes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from uvfa.envs.lavaworld import DOOR, LAVA, WALL
from uvfa.plots.four_rooms import band
from uvfa.plots.pipeline import plt, save_figure


def _frame(rows) -> pd.DataFrame:
    return rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))


# ------------------------------------------------------------------------------------------ Fig. 2


def _draw_layout(ax, terrain: np.ndarray, cells: np.ndarray, colours: np.ndarray) -> None:
    """The rooms side by side: walls dark grey, the door white with a 'D', each state in its colour, lava hatched."""
    n_rooms, height, width = terrain.shape
    img = np.ones((height, n_rooms * (width + 1) - 1, 3))
    for k in range(n_rooms):
        block = img[:, k * (width + 1) : k * (width + 1) + width]
        block[terrain[k] == WALL] = 0.25
    for s, (k, r, c) in enumerate(cells):
        img[r, k * (width + 1) + c] = colours[s, :3]
    ax.imshow(img, interpolation="nearest")
    for k in range(n_rooms):
        for r, c in np.argwhere(terrain[k] == DOOR):
            ax.text(k * (width + 1) + c, r, "D", ha="center", va="center", fontsize=9, weight="bold")
        for r, c in np.argwhere(terrain[k] == LAVA):
            ax.text(k * (width + 1) + c, r, "L", ha="center", va="center", fontsize=8, color="orange")
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_tsne(ax, xy: np.ndarray, colours: np.ndarray, lava: np.ndarray, edges: np.ndarray) -> None:
    for s, t in edges:
        ax.plot(xy[[s, t], 0], xy[[s, t], 1], color="0.75", linewidth=0.6, zorder=1)
    shown = np.isfinite(xy).all(axis=1)
    free, hot = shown & ~lava, shown & lava
    ax.scatter(xy[free, 0], xy[free, 1], c=colours[free], s=40, edgecolors="k", linewidths=0.4, zorder=2)
    if hot.any():
        ax.scatter(xy[hot, 0], xy[hot, 1], c=colours[hot], s=40, marker="X", zorder=2, label="lava")
    ax.set_xticks([])
    ax.set_yticks([])


def fig2(path: str | Path, result: dict) -> None:
    """Fig. 2: the layout (left), t-SNE of the state embeddings (centre) and of the goal embeddings (right).

    ``result`` is uvfa.experiments.factors.fig2_embeddings's dict. A state and the goal it achieves (the goal
    that is that state, where goals are states) share a colour; grey lines join states (goals) one move apart, so
    cycles and dead ends show in the maps. The goal map reads ``goal_colours``, ``goal_lava`` and ``goal_edges``
    where given (G goals), else the states' own.
    """
    colours, lava, edges = result["colours"], np.asarray(result["lava"], dtype=bool), result["edges"]
    goal_colours = result.get("goal_colours", colours)
    goal_lava = np.asarray(result.get("goal_lava", lava), dtype=bool)
    goal_edges = result.get("goal_edges", edges)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    _draw_layout(axes[0], result["terrain"], result["cells"], colours)
    axes[0].set_title("room layout (colour: state)")
    _draw_tsne(axes[1], result["state_xy"], colours, lava, edges)
    left_out = np.asarray(result.get("left_out", lava), dtype=bool)
    which = "lava" if np.array_equal(left_out, lava) else "terminal states"
    axes[1].set_title(f"state embeddings phi_hat(s), t-SNE ({which} left out)")
    _draw_tsne(axes[2], result["goal_xy"], goal_colours, goal_lava, goal_edges)
    axes[2].set_title("goal embeddings psi_hat(g), t-SNE")
    if goal_lava.any():
        axes[2].legend(fontsize=8, loc="best")
    n = result["phi_hat"].shape[1]
    fig.suptitle(f"LavaWorld: rank-{n} embeddings of V* and their t-SNE maps (colours correspond; lines: one move)")
    fig.tight_layout()
    save_figure(fig, path)


# ------------------------------------------------------------------------------------------ Fig. 3

#: the floor columns of uvfa.core.metrics.split_floors, as the figures label them (dashed lines)
FLOORS = (
    ("random", "uniform random policy (0)"),
    ("goal_blind", "goal-blind psi (mean training-goal values)"),
    ("lookahead_zero", "lookahead with V_hat = 0"),
)
FLOOR_STYLES = {"random": (0, (2, 2)), "goal_blind": (0, (6, 3)), "lookahead_zero": (0, (1, 1))}


def _with_defaults(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows of before the forms and archs (Q form, two-stream MLPs) read as such."""
    frame = frame.copy()
    if "form" not in frame:
        frame["form"] = "Q"
    if "arch" not in frame:
        frame["arch"] = "two_stream"
    return frame


def _draw_floors(ax, frame: pd.DataFrame, split: str, suffix: str = "") -> None:
    """The floors of ``split`` (mean over the rows) as labelled grey dashed horizontal lines."""
    for name, label in FLOORS:
        col = f"floor_{name}_{split}"
        if col in frame and frame[col].notna().any():
            ax.axhline(
                float(frame[col].mean()),
                color="0.35",
                linestyle=FLOOR_STYLES[name],
                linewidth=1.1,
                label=f"floor: {label}{suffix}",
            )


def fig3(path: str | Path, rows, timings) -> None:
    """Fig. 3: MSE and policy quality on the test goals against training steps and training seconds (mean over
    seeds), one pair of columns per form (V: values acted on through the model's lookahead; Q); solid: mean over
    seeds, dotted: min and max; grey dashed: the floors of the test goals (uvfa.core.metrics.split_floors)."""
    results, timings = _with_defaults(_frame(rows)), _with_defaults(_frame(timings))
    keys = ["method", "form", "seed", "step"]
    merged = results.merge(timings[[*keys, "seconds"]], on=keys, how="left")
    forms = [f for f in ("V", "Q") if f in set(merged["form"])]
    fig, axes = plt.subplots(2, 2 * len(forms), figsize=(5.2 * 2 * len(forms), 7.5), squeeze=False)
    for k, form in enumerate(forms):
        by_form = merged[merged["form"] == form]
        for method, frame in by_form.groupby("method", sort=True):
            seconds = frame.groupby("step")["seconds"].mean().to_numpy()
            for i, (col, log_y) in enumerate((("mse_test", True), ("policy_quality_test", False))):
                band(axes[i, 2 * k], None, frame, "step", col, method, log_y=log_y, dotted_minmax=True)
                band(axes[i, 2 * k + 1], seconds, frame, "step", col, method, log_y=log_y, dotted_minmax=True)
        for j in (2 * k, 2 * k + 1):
            _draw_floors(axes[1, j], by_form, "test")
        what = "V(s, g), lookahead policy" if form == "V" else "Q(s, a, g)"
        axes[0, 2 * k].set_title(f"form {form}: {what}", fontsize=10)
        axes[0, 2 * k].set_ylabel(f"MSE of {form} on test goals")
        axes[1, 2 * k].set_ylabel("policy quality on test goals")
        axes[1, 2 * k].set_xlabel("training steps")
        axes[1, 2 * k + 1].set_xlabel("training seconds (mean over seeds; factorisation omitted)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].legend(fontsize=7, loc="best")
    env = results["env"].iloc[0] if "env" in results else "LavaWorld"
    fig.suptitle(f"LavaWorld {env}: e2e concat, e2e dot, two-stage dot (dotted: min and max over seeds)")
    fig.tight_layout()
    save_figure(fig, path)


# ------------------------------------------------------------------------------------------ Fig. 7

ARCH_LABELS = {
    "two_stream": "two-stream (separate MLPs)",
    "partially_symmetric": "partially symmetric (shared layer 1)",
}


def fig7(path: str | Path, rows) -> None:
    """Fig. 7: policy quality (top) and MSE (bottom) against training samples (log), training and test goals,
    one pair of columns per form (V: acted on through the model's lookahead; Q), one curve per architecture
    (two-stage training); mean over seeds with the min-max band; grey dashed: the floors of the split
    (uvfa.core.metrics.split_floors, mean over seeds)."""
    results = _with_defaults(_frame(rows))
    forms = [f for f in ("V", "Q") if f in set(results["form"])]
    fig, axes = plt.subplots(2, 2 * len(forms), figsize=(4.8 * 2 * len(forms), 7.5), sharex=True, squeeze=False)
    for k, form in enumerate(forms):
        by_form = results[results["form"] == form]
        for j, split in enumerate(("train", "test")):
            col = 2 * k + j
            for arch, frame in by_form.groupby("arch", sort=True):
                label = ARCH_LABELS.get(arch, arch)
                band(axes[0, col], None, frame, "samples", f"policy_quality_{split}", label)
                band(axes[1, col], None, frame, "samples", f"mse_{split}", label, log_y=True)
            _draw_floors(axes[0, col], by_form, split)
            axes[0, col].set_title(f"form {form}, {split} goals", fontsize=10)
            axes[1, col].set_xlabel("training samples")
            axes[1, col].set_ylabel(f"MSE of {form}" if j == 0 else "")
            for i in range(2):
                axes[i, col].set_xscale("log")
                axes[i, col].grid(alpha=0.3)
        axes[0, 2 * k].set_ylabel("policy quality")
    axes[0, 0].legend(fontsize=7, loc="best")
    env = results["env"].iloc[0] if "env" in results else "LavaWorld"
    lava = ""
    if "lava_goals" in results:
        lava = "; lava cells are goals" if bool(results["lava_goals"].iloc[0]) else "; lava cells are not goals"
    features = f", {results['features'].iloc[0]} inputs" if "features" in results else ""
    fig.suptitle(
        f"LavaWorld {env}: interpolation to unseen goals, two-stage training{features}\n"
        f"(mean; band: min-max over seeds{lava})"
    )
    fig.tight_layout()
    save_figure(fig, path)


# ------------------------------------------------------------------------------------------ Fig. 9


#: Fig. 9's measures: column prefix -> (panel title, colour-bar label).
FIG9_MEASURES = {
    "mse": ("MSE", "MSE against Q* (warmer is better)"),
    "nmse": ("MSE / Var(Q*)", "MSE / Var(Q*) on the same entries (warmer is better)"),
}


def fig9(path: str | Path, rows) -> None:
    """Fig. 9: heatmaps of the mean over seeds, (log) experience b1 on the vertical axis and (log) regression
    updates b3 on the horizontal; training goals (left), test goals (right). Top row the MSE against Q*, bottom
    row (where the rows have it) the MSE over the variance of Q* on the same entries, the scale on which the
    paper's 0.6 / 0.4 can be read. Warmer is better (lower); the two panels of a row share one colour scale."""
    results = _frame(rows)
    measures = [m for m in FIG9_MEASURES if f"{m}_train" in results]
    fig, axes = plt.subplots(len(measures), 2, figsize=(11, 4.6 * len(measures)), squeeze=False)
    for row, measure in enumerate(measures):
        title, label = FIG9_MEASURES[measure]
        grids = {
            split: results.pivot_table(index="b1", columns="b3", values=f"{measure}_{split}", aggfunc="mean")
            for split in ("train", "test")
        }
        vmin = min(float(np.nanmin(g.to_numpy())) for g in grids.values())
        vmax = max(float(np.nanmax(g.to_numpy())) for g in grids.values())
        for ax, (split, grid) in zip(axes[row], grids.items()):
            values = grid.to_numpy()
            im = ax.imshow(values, origin="lower", cmap="RdYlBu", vmin=vmin, vmax=vmax, aspect="auto")
            ax.set_xticks(range(values.shape[1]), [f"{int(v):g}" for v in grid.columns])
            ax.set_yticks(range(values.shape[0]), [f"{int(v):g}" for v in grid.index])
            for (i, j), v in np.ndenumerate(values):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7)
            ax.set_xlabel("learning updates b3 (log-spaced)")
            ax.set_title(f"{title} on {split} goals")
        axes[row, 0].set_ylabel("experience b1 (transitions, log-spaced)")
        fig.colorbar(im, ax=axes[row].tolist(), label=label, fraction=0.04, pad=0.02)
    env = results["env"].iloc[0] if "env" in results else "LavaWorld"
    fig.suptitle(f"LavaWorld {env}: UVFA from a Horde (Algorithm 1), mean over seeds")
    save_figure(fig, path)


# ------------------------------------------------------------------------------------------ Fig. 13


def fig13(path: str | Path, result: dict) -> None:
    """Fig. 13: ground-truth M (rows s in form V, (s, a) in form Q; columns g), the observed subset (hidden entries
    grey), phi_hat, psi_hat (transposed, n x G) and the reconstruction phi_hat psi_hat^T, side by side; the title
    gives the completion's policy quality beside its floors (uvfa.core.metrics.split_floors)."""
    matrix, mask = result["matrix"], np.asarray(result["mask"], dtype=bool)
    phi, psi, recon = result["phi_hat"], result["psi_hat"], result["reconstruction"]
    n = phi.shape[1]
    form = result.get("form", "Q")
    rows, truth = ("s", "V*") if form == "V" else ("(s, a)", "Q*")
    vmax = float(max(matrix.max(), recon.max(), 1e-12))
    fig, axes = plt.subplots(1, 5, figsize=(16, 6), gridspec_kw={"width_ratios": [4, 4, 1.2, 4, 4]})
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.8")
    axes[0].imshow(matrix, cmap=cmap, vmin=0.0, vmax=vmax, aspect="auto", interpolation="nearest")
    axes[0].set_title(f"ground truth {truth}\nrows {rows}, columns g", fontsize=10)
    axes[1].imshow(
        np.ma.masked_array(matrix, ~mask), cmap=cmap, vmin=0.0, vmax=vmax, aspect="auto", interpolation="nearest"
    )
    axes[1].set_title(f"observed subset\n({mask.mean():.0%}; grey: hidden)", fontsize=10)
    for ax, values, title in ((axes[2], phi, f"phi_hat\n{rows} x {n}"), (axes[3], psi.T, f"psi_hat^T\n{n} x g")):
        lim = float(max(np.abs(values).max(), 1e-12))
        ax.imshow(values, cmap="coolwarm", vmin=-lim, vmax=lim, aspect="auto", interpolation="nearest")
        ax.set_title(title, fontsize=10)
    im = axes[4].imshow(recon, cmap=cmap, vmin=0.0, vmax=vmax, aspect="auto", interpolation="nearest")
    axes[4].set_title("reconstruction\nphi_hat psi_hat^T", fontsize=10)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0].set_xlabel("goal g")
    axes[0].set_ylabel(f"row {rows}")
    fig.subplots_adjust(left=0.03, right=0.92, top=0.82, bottom=0.04, wspace=0.15)
    fig.colorbar(
        im, cax=fig.add_axes([0.935, 0.15, 0.012, 0.6]), label=f"{truth[0]} (phi_hat, psi_hat: own symmetric scales)"
    )
    extra = f"; MSE on hidden entries {result['mse_hidden']:.2g}" if "mse_hidden" in result else ""
    if "policy_quality" in result:
        floors = result.get("floors", {})
        named = [(k, floors.get(f"floor_{k}_all", np.nan)) for k in ("goal_blind", "lookahead_zero")]
        beside = ", ".join(f"{k.replace('_', '-')} {v:.2f}" for k, v in named if np.isfinite(v))
        extra += f"\npolicy quality {result['policy_quality']:.2f} (floors: uniform random 0{', ' + beside if beside else ''})"
    fig.suptitle(f"LavaWorld: completion of {truth} from an observed subset at rank {n}{extra}")
    save_figure(fig, path)
