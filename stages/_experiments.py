"""What the cell and report stages of experiments/dvc.yaml share, from :mod:`uvfa.experiments.registry`.

SECTIONS: section -> config dataclass (every section of the file: an unknown one is refused).
SWEEP_KEYS: section -> the lists that the section's matrix stage sweeps (one, or several crossed: Sweep.also). A
cell reads every other key of its section (the lists only decide which cells exist); the report reads only them.
"""

from __future__ import annotations

import itertools
from pathlib import Path

from uvfa.core.errors import InputError
from uvfa.experiments.registry import SECTIONS, SWEEPS

__all__ = ["SECTIONS", "SWEEP_KEYS", "cell_config", "sweep_values", "sweep_paths"]

SWEEP_KEYS: dict[str, tuple[str, ...]] = {name: sweep.keys for name, sweep in SWEEPS.items()}


def cell_config(params, name: str):
    """The config of a cell of sweep ``name``: every key of its section but the sweep lists."""
    return params.config(name, exclude=SWEEP_KEYS[name])


def sweep_values(params, experiment: str) -> list:
    """The cells' values listed now in the sweep of ``experiment`` (the report reads only its lists): the one
    list's values, or, for a sweep of several crossed lists, each combination's values joined by ``-`` in the
    matrix's order (as DVC names the cells)."""
    keys = SWEEP_KEYS[experiment]
    lists = [params.sweep(experiment, key) for key in keys]
    if len(keys) == 1:
        return lists[0]
    return ["-".join(str(v) for v in combo) for combo in itertools.product(*lists)]


def sweep_paths(values: list, experiment: str, pattern: str, cells_dir: Path, suffix: str = "") -> list[Path]:
    """The cell files of the sweep ``values``; a missing one is an InputError naming it."""
    paths = [cells_dir / pattern.format(v).replace(".csv", f"{suffix}.csv") for v in values]
    for path in paths:
        if not path.is_file():
            raise InputError(f"{path}: missing cell (run: make {experiment})")
    return paths
