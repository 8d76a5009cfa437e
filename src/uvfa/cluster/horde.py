"""A tabular Horde split by goal across Ray tasks, each reading the same MCAP log; the merged demons equal one
process's, entry for entry.

The sharding rule (:func:`uvfa.learn.horde.goal_shards`): the G training goals in contiguous blocks of near-equal
size, one Ray task each. A tabular demon's update touches only its own table Q_g (Algorithm 1, line 9), so a block
trained on its part of the draws (:func:`uvfa.learn.horde.shard_draws`: the draws of its goals, in the order drawn)
gets exactly the tables the whole Horde gets for those goals, and the blocks concatenated in order are the whole
Horde (np.array_equal: tests/test_cluster.py). Ms Pacman's pellet demons shard the same way
(:func:`uvfa.experiments.pacman.train_tabular_demons_sharded`). Each task reads the log from its path: the cluster
shares the repository on one file system (docs/cluster.md). Ray must be initialised (:func:`uvfa.cluster.connect`).
"""

from __future__ import annotations

import os
from typing import Callable

import numpy as np

__all__ = ["map_goal_blocks", "neural_horde_sharded", "train_horde_sharded"]


def map_goal_blocks(fn: Callable, n_goals: int, shards: int, args_of: Callable[[int, np.ndarray], tuple]) -> list:
    """fn(*args_of(b, block)) for each block b of :func:`uvfa.learn.horde.goal_shards` (n_goals, shards), each a Ray
    task of 1 CPU; returns the results in block order. fn must be a module-level function (Ray pickles it by
    reference) and its arguments small or paths: every task reads its data itself."""
    import ray

    from uvfa.learn.horde import goal_shards

    task = ray.remote(num_cpus=1)(fn)
    return ray.get([task.remote(*args_of(b, block)) for b, block in enumerate(goal_shards(n_goals, shards))])


def _horde_shard(transitions, goals, n_states, n_actions, lr, t_draws, g_draws):
    from uvfa.data.experience import read_mcap
    from uvfa.learn.horde import train_horde

    return train_horde(read_mcap(transitions), goals, n_states, n_actions, lr, t_draws, g_draws, progress=False)


def train_horde_sharded(
    transitions: str | os.PathLike,
    goals: np.ndarray,
    n_states: int,
    n_actions: int,
    lr: float,
    t_draws: np.ndarray,
    g_draws: np.ndarray,
    shards: int,
) -> np.ndarray:
    """:func:`uvfa.learn.horde.train_horde` on ``shards`` Ray tasks (1 CPU each), each reading the MCAP log at
    ``transitions`` (an absolute path every node sees) and training one block of goals. Returns Q (G, S, A),
    equal entry for entry to ``train_horde(read_mcap(transitions), goals, ...)`` on the same draws."""
    from uvfa.learn.horde import shard_draws

    goals = np.asarray(goals, dtype=np.int64)
    path = os.path.abspath(transitions)

    def args_of(b, block):
        return (path, goals[block], n_states, n_actions, lr, *shard_draws(t_draws, g_draws, block))

    return np.concatenate(map_goal_blocks(_horde_shard, len(goals), shards, args_of), axis=0)


def _neural_shard(transitions, goals, observations, n_actions, config, hidden, device):
    import torch

    from uvfa.data.experience import read_mcap
    from uvfa.learn.neural_horde import observation_demons

    torch.set_num_threads(1)  # as the horde stage: small MLPs, and results that do not depend on the thread count
    return observation_demons(read_mcap(transitions), goals, observations, n_actions, config, hidden, device)


def neural_horde_sharded(
    transitions: str | os.PathLike,
    goals: np.ndarray,
    observations: np.ndarray,
    n_actions: int,
    config,
    hidden: int,
    device: str,
    shards: int,
) -> np.ndarray:
    """The root pipeline's neural Horde (:func:`uvfa.learn.neural_horde.observation_demons`) by this module's
    sharding rule for a shared torso: block b of :func:`uvfa.learn.horde.goal_shards` is a shared-torso Horde of
    its own, with weights and minibatches seeded ``config.seed + b``, trained on a Ray task that reads the MCAP log
    at ``transitions``. Returns Q (G, S, A), the blocks' tables concatenated.

    A shared torso is one network for all its demons, so k blocks train k torsos: for k > 1 this is another model
    than the one-process Horde (for k = 1 it is that Horde, seed and all), and each block equals
    observation_demons(..., config with seed + b) run on its goals alone (tests/test_cluster.py)."""
    import dataclasses

    goals = np.asarray(goals, dtype=np.int64)
    path = os.path.abspath(transitions)

    def args_of(b, block):
        cfg_b = dataclasses.replace(config, seed=config.seed + b)
        return (path, goals[block], observations, n_actions, cfg_b, hidden, device)

    return np.concatenate(map_goal_blocks(_neural_shard, len(goals), shards, args_of), axis=0)
