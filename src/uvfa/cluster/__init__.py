"""Past one machine: the stale cells of a DVC project as Ray tasks (:mod:`uvfa.cluster.cells`) and a Horde split by
goal across Ray tasks (:mod:`uvfa.cluster.horde`: the root pipeline's, and Ms Pacman's pellet demons).

Ray is imported on first use, not here, so that importing this package costs nothing. The cluster must share the
repository (and its .venv) on one file system at the same path on every node: docs/cluster.md.
"""

from __future__ import annotations

from uvfa.cluster.cells import RunReport, StageResult, connect, run_command, run_stages
from uvfa.cluster.horde import (
    map_goal_blocks,
    neural_horde_sharded,
    train_demons_sharded,
    train_horde_sharded,
    train_tabular_demons_sharded,
)

__all__ = [
    "RunReport",
    "StageResult",
    "connect",
    "map_goal_blocks",
    "neural_horde_sharded",
    "run_command",
    "run_stages",
    "train_demons_sharded",
    "train_horde_sharded",
    "train_tabular_demons_sharded",
]
