"""A tabular Horde split by goal across Ray tasks, each reading the same MCAP log; the merged demons equal one
process's, entry for entry.

The sharding rule (:func:`uvfa.learn.horde.goal_shards`): the G training goals in contiguous blocks of near-equal
size, one Ray task each. A tabular demon's update touches only its own table Q_g (Algorithm 1, line 9), so a block
trained on its part of the draws (:func:`uvfa.learn.horde.shard_draws`: the draws of its goals, in the order drawn)
gets exactly the tables the whole Horde gets for those goals, and the blocks concatenated in order are the whole
Horde (np.array_equal: tests/test_cluster.py). Ms Pacman's pellet demons (:mod:`uvfa.learn.pacman`) shard the same
way: tabular ones by any blocks (:func:`train_tabular_demons_sharded`), separate DQN ones by blocks of 2 or more
(:func:`train_demons_sharded`). Each task reads the log from its path: the cluster shares the repository on one file
system (docs/cluster.md). Ray must be initialised (:func:`uvfa.cluster.connect`).
"""

from __future__ import annotations

import os
from typing import Callable

import numpy as np

__all__ = [
    "map_goal_blocks",
    "neural_horde_sharded",
    "train_demons_sharded",
    "train_horde_sharded",
    "train_tabular_demons_sharded",
]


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


def _tabular_shard(log: str, pellets: np.ndarray, cfg, seed: int):
    from uvfa.data.pacman_log import read_index
    from uvfa.learn.pacman import tabular_demon_sums

    return tabular_demon_sums(read_index(log), pellets, cfg, seed)


def train_tabular_demons_sharded(log, pellets: np.ndarray, cfg, seed: int, shards: int):
    """:func:`uvfa.learn.pacman.train_tabular_demons` split by pellet over ``shards`` Ray tasks (this module's rule),
    each reading the Ms Pacman MCAP log at ``log`` and training one block of pellets with the same seed, so the same
    draws. cfg: a :class:`uvfa.learn.pacman_config.HordeConfig`.

    Returns (Q (G, C, 4), curve) like it. Q equals the one-process tables entry for entry; the curve's squared TD
    errors are the shards' sums added, so they may differ from one process's in the last bits (summation order).
    Ray must be initialised (uvfa.cluster.connect).
    """
    from uvfa.core.errors import ConfigError
    from uvfa.learn.pacman import tabular_curve

    pellets = np.asarray(pellets, dtype=np.int64)
    if not 1 <= shards <= len(pellets):  # a tabular demon's table is its own: any block, down to one pellet, is exact
        raise ConfigError(f"horde.workers: at most {len(pellets)} shards for {len(pellets)} pellets, got {shards}")
    path = os.path.abspath(log)
    parts = map_goal_blocks(_tabular_shard, len(pellets), shards, lambda b, block: (path, pellets[block], cfg, seed))
    q = np.concatenate([p[0] for p in parts], axis=0)
    sq = np.sum([p[1] for p in parts], axis=0)
    made = np.sum([p[2] for p in parts], axis=0)
    return q, tabular_curve(sq, made, cfg.tabular_updates)


def _demons_shard(log: str, pellets: np.ndarray, block: np.ndarray, cfg, seed: int, threads: int):
    import torch

    from uvfa.data.replay import load_replay
    from uvfa.learn.pacman import train_demons

    torch.set_num_threads(threads)
    model, curve = train_demons(load_replay(log), pellets, cfg, seed, torch.device("cpu"), block=block)
    return model.state_dict(), curve


def train_demons_sharded(log, pellets: np.ndarray, cfg, seed: int, shards: int, threads: int = 1):
    """:func:`uvfa.learn.pacman.train_demons` with separate networks (``cfg.mode`` 'separate') split by pellet over
    ``shards`` Ray tasks (this module's blocks), each reading the Ms Pacman MCAP log at ``log`` (frames included) on
    the CPU. cfg: a :class:`uvfa.learn.pacman_config.HordeConfig`.

    A separate demon's step depends on no other demon (uvfa.learn.neural_horde.train_neural_horde), and each
    block starts from the whole Horde's initialisation and generator state, so the merged model has the
    one-process Horde's per-demon weights (tests/test_cluster.py; benchmarks/separate_horde_blocks.py measures
    the kernels' part of it). Returns the whole model (CPU) and the curve, its loss the shards' means weighted by
    their demons (equal to one process's up to rounding; ``seconds`` the slowest shard's). Every block holds at
    least 2 demons (shards <= G // 2): a block of one demon computes its output bias's gradient in another order.
    A shared torso is one network for all demons and is not split. Either is a ConfigError.
    """
    import torch

    from uvfa.core.errors import ConfigError
    from uvfa.learn.horde import goal_shards
    from uvfa.learn.pacman import make_horde
    from uvfa.learn.training import LearningCurve

    if cfg.mode != "separate":
        raise ConfigError(f"horde.workers: only separate demons (horde.mode: separate) are split, got {cfg.mode!r}")
    pellets = np.asarray(pellets, dtype=np.int64)
    if not 1 <= shards <= len(pellets) // 2:
        # a block of one demon sums its output bias's gradient in another order (vmap over a batch of one):
        # 3e-8 apart after one backward pass (benchmarks/separate_horde_blocks.py), so every block holds 2 or more
        raise ConfigError(
            f"horde.workers: separate demons split into blocks of 2 or more, so at most {len(pellets) // 2} shards "
            f"for {len(pellets)} pellets, got {shards}"
        )
    path = os.path.abspath(log)
    parts = map_goal_blocks(
        _demons_shard, len(pellets), shards, lambda b, block: (path, pellets, block, cfg, seed, threads)
    )
    model = make_horde("separate", len(pellets))
    model.load_state_dict({k: torch.cat([p[0][k] for p in parts]) for k in parts[0][0]})
    weights = np.array([len(b) for b in goal_shards(len(pellets), shards)], dtype=np.float64) / len(pellets)
    curves = [p[1] for p in parts]
    curve = LearningCurve(
        step=curves[0].step,
        seconds=np.max([c.seconds for c in curves], axis=0),
        loss=np.sum([w * c.loss for w, c in zip(weights, curves)], axis=0),
    )
    return model, curve
