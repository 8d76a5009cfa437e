"""Figures and tables of the baselines experiment (uvfa.experiments.baselines), from its result rows: greedy and
soft-max policy quality against environment steps, a panel per world and goal split, methods as lines with their
seed range as a band, the floors dashed; and the table at the largest budget as Markdown.

PNGs are written without timestamp or Software metadata (uvfa.plots.pipeline.save_figure), so equal rows give
equal bytes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from uvfa.plots.pipeline import plt, save_figure

__all__ = ["markdown_table", "quality_curves"]

SPLIT_NAMES = {"train": "training goals", "held_out": "held-out goals"}
KINDS = {"greedy_quality": "greedy policy quality", "policy_quality": "soft-max policy quality (tau 0.05)"}
#: the dashed references of each kind: (column prefix, label)
FLOORS = {
    "greedy_quality": (
        ("floor_random", "random"),
        ("greedy_floor_goal_blind", "goal-blind"),
        ("greedy_star", "greedy Q*"),
    ),
    "policy_quality": (("floor_random", "random"), ("floor_goal_blind", "goal-blind")),
}


def _stats(frame: pd.DataFrame, col: str) -> pd.DataFrame:
    """Mean, min and max of ``col`` over seeds at each step count."""
    return frame.groupby("steps")[col].agg(["mean", "min", "max"]).sort_index()


def quality_curves(path: str | Path, results: pd.DataFrame, methods: tuple[str, ...]) -> None:
    """A grid of panels: rows (world, kind) with kind greedy and soft-max quality, columns the goal splits; x the
    environment steps (log), y the quality; each method a line (mean over seeds) with a band (min to max), the
    floors (mean over the world's seeds) dashed in grey."""
    worlds = list(dict.fromkeys(results["env"]))
    present = [m for m in methods if m in set(results["method"])]
    colours = {m: plt.cm.tab10(i) for i, m in enumerate(methods)}
    rows = [(w, k) for w in worlds for k in KINDS]
    fig, axes = plt.subplots(len(rows), 2, figsize=(10, 2.9 * len(rows)), squeeze=False, sharex=True)
    for r, (world, kind) in enumerate(rows):
        wf = results[results["env"] == world]
        for c, split in enumerate(SPLIT_NAMES):
            ax = axes[r, c]
            for method in present:
                st = _stats(wf[wf["method"] == method], f"{kind}_{split}")
                if st.empty:
                    continue
                ax.plot(st.index, st["mean"], marker="o", ms=3, color=colours[method], label=method)
                ax.fill_between(st.index, st["min"], st["max"], color=colours[method], alpha=0.2, lw=0)
            for (prefix, label), style in zip(FLOORS[kind], ("--", ":", "-.")):
                value = float(np.nanmean(wf[f"{prefix}_{split}"]))
                ax.axhline(value, color="grey", ls=style, lw=1, label=f"{label} ({value:.2f})")
            ax.set_xscale("log")
            ax.set_title(f"{world}: {SPLIT_NAMES[split]}", fontsize=9)
            ax.set_ylabel(KINDS[kind], fontsize=8)
            if r == len(rows) - 1:
                ax.set_xlabel("environment steps")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, loc="upper left")
    fig.suptitle(
        "Baselines: exact policy quality against environment steps (line: mean over seeds, band: min to max)\n"
        "HER commands training goals only; its relabelled goals may be held-out goals",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    save_figure(fig, path)


def _steps(value: float) -> str:
    return "not reached" if np.isnan(value) else f"{int(value)}"


def markdown_table(table: pd.DataFrame, results: pd.DataFrame) -> str:
    """The table at the largest budget (uvfa.experiments.baselines.summary_table) as Markdown: per world and
    method, mean [min, max] over seeds of greedy and soft-max quality on each split, q_max beside q_star_max, and
    the seconds of learning, and the first budget at which the mean greedy training quality reaches 0.5."""
    steps = int(results["steps"].max())
    seeds = int(results["seed"].nunique())

    def cell(row, col: str, digits: int = 3) -> str:
        return f"{row[col + '_mean']:.{digits}f} [{row[col + '_min']:.{digits}f}, {row[col + '_max']:.{digits}f}]"

    head = (
        f"At {steps} environment steps: mean [min, max] over {seeds} seeds.\n\n"
        "| world | method | greedy, train | greedy, held out | soft-max, train | soft-max, held out | q_max | "
        "Q* max | seconds | steps to greedy 0.5, train |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    )
    lines = [
        f"| {row['env']} | {row['method']} | {cell(row, 'greedy_quality_train')} | "
        f"{cell(row, 'greedy_quality_held_out')} | {cell(row, 'policy_quality_train')} | "
        f"{cell(row, 'policy_quality_held_out')} | {cell(row, 'q_max', 2)} | {row['q_star_max_mean']:.2f} | "
        f"{row['seconds_mean']:.1f} | {_steps(row['steps_to_half'])} |"
        for _, row in table.iterrows()
    ]
    return head + "\n".join(lines) + "\n"
