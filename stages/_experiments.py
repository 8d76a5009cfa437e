"""What the cell and report stages of experiments/dvc.yaml share, from :mod:`uvfa.experiments.registry`.

SECTIONS: section -> config dataclass (every section of the file: an unknown one is refused).
SWEEP_KEY: section -> the list that the section's matrix stage sweeps. A cell reads every other key of
its section (the list only decides which cells exist); the report reads only the list.
"""

from __future__ import annotations

from pathlib import Path

from uvfa.core.errors import InputError
from uvfa.experiments.registry import SECTIONS, SWEEPS

__all__ = ["SECTIONS", "SWEEP_KEY", "cell_config", "sweep_values", "sweep_paths"]

SWEEP_KEY: dict[str, str] = {name: sweep.key for name, sweep in SWEEPS.items()}


def cell_config(params, name: str):
    """The config of a cell of sweep ``name``: every key of its section but the sweep list."""
    return params.config(name, exclude=(SWEEP_KEY[name],))


def sweep_values(params, experiment: str) -> list:
    """The values listed now in the sweep of ``experiment`` (the report reads only this key)."""
    return params.sweep(experiment, SWEEP_KEY[experiment])


def sweep_paths(values: list, experiment: str, pattern: str, cells_dir: Path, suffix: str = "") -> list[Path]:
    """The cell files of the sweep ``values``; a missing one is an InputError naming it."""
    paths = [cells_dir / pattern.format(v).replace(".csv", f"{suffix}.csv") for v in values]
    for path in paths:
        if not path.is_file():
            raise InputError(f"{path}: missing cell (run: make {experiment})")
    return paths
