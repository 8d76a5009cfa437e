"""Tables shared by the Ms Pacman stages (pacman/dvc.yaml)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from uvfa.core.errors import InputError
from uvfa.data.io import read_parquet
from uvfa.envs import ms_pacman as mp


def read_goals(path: str) -> pd.DataFrame:
    """The goals table, checked: 150 pellets in order, split train | test | unused."""
    goals = read_parquet(path, ["pellet", "split", "x", "y", "fx", "fy"])
    if not np.array_equal(goals["pellet"].to_numpy(), np.arange(mp.N_PELLETS)):
        raise InputError(f"{path}: must list the {mp.N_PELLETS} pellets in order")
    if not set(goals["split"]) <= {"train", "test", "unused"} or not {"train", "test"} <= set(goals["split"]):
        raise InputError(f"{path}: split must be train, test or unused, with at least one train and one test pellet")
    return goals
