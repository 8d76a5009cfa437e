"""Figures of the direct-bootstrapping experiments (Figs. 11, 12 and supplement D), from result rows, and the
series they draw (mean, min and max over seeds: :func:`fig11_series`, :func:`fig12_series`, :func:`figD_series`).

PNGs are written without timestamp or Software metadata (uvfa.plots.pipeline.save_figure), so equal rows give
equal bytes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uvfa.plots.pipeline import plt, save_figure

# --- the series: rows aggregated over seeds ----------------------------------------------------------------------


def _series(rows: list[dict], key: str, columns: tuple[str, ...], group: str | None = None) -> dict:
    """{group value: {key: (P,), col: {'mean', 'min', 'max'} (P,)}} over seeds, NaN-aware."""
    out: dict = {}
    groups = sorted({r[group] for r in rows}) if group else [None]
    for gv in groups:
        sub = [r for r in rows if group is None or r[group] == gv]
        xs = sorted({r[key] for r in sub})
        entry: dict = {key: np.array(xs, dtype=float)}
        for col in columns:
            vals = [np.array([r[col] for r in sub if r[key] == x], dtype=float) for x in xs]
            with np.errstate(all="ignore"):
                entry[col] = {
                    stat: np.array([getattr(np, "nan" + stat)(v) if np.isfinite(v).any() else np.nan for v in vals])
                    for stat in ("mean", "min", "max")
                }
        out[gv] = entry
    return out


def fig11_series(rows: list[dict]) -> dict:
    """Fig. 11's series per model: {model: {'held_out_fraction': (P,), col: {mean, min, max}}} for policy quality
    and MSE (all, held-out, trained pairs), over seeds (rows without a ``model`` column count as ``literal``)."""
    cols = ("policy_quality", "policy_quality_held_out", "policy_quality_trained", "mse", "mse_held_out", "mse_trained")
    return _series([{"model": "literal", **r} for r in rows], "held_out_fraction", cols, "model")


def fig12_series(rows: list[dict]) -> dict:
    """Fig. 12's series per method ('transfer', 'scratch'): samples and {mean, min, max} of the test
    (and train) goals' policy quality and MSE over seeds."""
    return _series(rows, "samples", ("policy_quality_test", "mse_test", "policy_quality_train", "mse_train"), "method")


def figD_series(rows: list[dict]) -> dict:
    """Supplement D's learning curves per run ('env/model'): step, samples and {mean, min, max} of
    policy quality and MSE over seeds."""
    out = _series(rows, "step", ("policy_quality", "mse", "samples"), "run")
    return out


def run_parts(run: str) -> tuple[str, str]:
    """A figD run's (env, model) from its name, 'env-model' or 'env/model' (the cells have checked it:
    uvfa.experiments.reachability.parse_run)."""
    env, model = run.replace("/", "-", 1).split("-")
    return env, model


# --- the figures -------------------------------------------------------------------------------------------------


def _line(ax, x, stats: dict, label: str, **kw):
    (line,) = ax.plot(x, stats["mean"], marker="o", markersize=3, label=label, **kw)
    ax.fill_between(x, stats["min"], stats["max"], color=line.get_color(), alpha=0.2)
    return line


def fig11(path: str | Path, rows: list[dict]) -> None:
    """Fig. 11: policy quality after training against the held-out fraction of (s, g) pairs, one panel per model:
    all pairs, held-out and trained pairs; mean over seeds, band min-max; the uniform policy's 0 drawn."""
    series = fig11_series(rows)
    fig, axes = plt.subplots(1, len(series), figsize=(6 * len(series), 4), squeeze=False, sharey=True)
    for ax, (model, s) in zip(axes[0], series.items()):
        x = s["held_out_fraction"]
        _line(ax, x, s["policy_quality"], "all pairs (policy quality)")
        _line(ax, x, s["policy_quality_held_out"], "held-out pairs", linestyle="--")
        _line(ax, x, s["policy_quality_trained"], "trained pairs", linestyle=":")
        ax.axhline(0.0, color="0.6", linewidth=0.8, label="floor: uniform random (0)")
        ax.set_xlabel("fraction of (s, g) pairs held out")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"model {model}", fontsize=9)
    axes[0, 0].set_ylabel("policy quality")
    fig.suptitle("Direct bootstrapping, 2-room 10x10 LavaWorld (mean; band min-max over seeds)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


#: Fig. 12's floors, where the rows carry them (fig12_transfer): column -> legend label
FIG12_FLOORS = {
    "floor_goal_blind_test": "floor: goal-blind psi",
    "floor_lookahead_zero_test": "floor: lookahead of V = 0",
}


def fig12(path: str | Path, rows: list[dict]) -> None:
    """Fig. 12: policy quality (left) and MSE (right) on the test goals against added samples (log x),
    transfer vs scratch; samples 0 drawn at the left edge (x = 1). Where the rows carry floors (the supervised
    ``fig12_transfer``), the left panel draws them as horizontal lines beside the uniform policy's 0."""
    s = fig12_series(rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for method in sorted(s):
        x = np.maximum(s[method]["samples"], 1.0)
        _line(axes[0], x, s[method]["policy_quality_test"], method)
        _line(axes[1], x, s[method]["mse_test"], method)
    for column, label in FIG12_FLOORS.items():
        values = np.array([r.get(column, np.nan) for r in rows], dtype=float)
        if np.isfinite(values).any():
            axes[0].axhline(
                float(np.nanmean(values)),
                color="0.4",
                linestyle="--" if "blind" in column else ":",
                linewidth=1,
                label=label,
            )
    axes[0].axhline(0.0, color="0.6", linewidth=0.8, label="floor: uniform random (0)")
    axes[0].set_ylabel("policy quality (test goals)")
    axes[1].set_ylabel("MSE (test goals)")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("added samples on the test goals (0 drawn at 1)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    experiment = rows[0].get("experiment", "fig12_transfer") if rows else "fig12_transfer"
    how = "direct bootstrapping" if experiment == "fig12_bootstrap" else "supervised, two-stage pre-training"
    env = rows[0].get("env", rows[0].get("layout", "three_rooms_7x7")) if rows else ""
    rank = rows[0].get("rank", "") if rows else ""
    fig.suptitle(
        f"Transfer to new goals ({how}), LavaWorld {env}, n = {rank} (mean; band min-max over seeds)", fontsize=9
    )
    fig.tight_layout()
    save_figure(fig, path)


def figD_curves(path: str | Path, rows: list[dict]) -> None:
    """Supplement D: policy quality against updates, one panel per environment, one line per model."""
    s = figD_series(rows)
    parsed = {run: run_parts(run) for run in s}  # 'env-model' or 'env/model' -> (env, model)
    envs = sorted({env for env, _ in parsed.values()})
    models = sorted({model for _, model in parsed.values()})
    colour = {m: f"C{i}" for i, m in enumerate(models)}  # one colour per model in every panel
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 4), squeeze=False)
    for ax, env in zip(axes[0], envs):
        for run in sorted(r for r, (e, _) in parsed.items() if e == env):
            _line(ax, s[run]["step"], s[run]["policy_quality"], parsed[run][1], color=colour[parsed[run][1]])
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
