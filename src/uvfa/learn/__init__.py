"""Learners: the Horde of demons (Algorithm 1, lines 6-11), neural demons (section 5.1), the two-stage regression
(section 3.1, Algorithm 1, lines 20-26), end-to-end training, direct bootstrapping (section 5.3) and the
supervised masks of section 4. The three TD learners share one TD core, uvfa.learn.td.
"""

from __future__ import annotations

from uvfa.learn.bootstrap import BootstrapConfig, bootstrap_targets, held_out_pairs, train_bootstrap
from uvfa.learn.horde import CHUNK, draw_updates, split_goals, train_horde, train_horde_loop
from uvfa.learn.neural_horde import (
    AtariTorso,
    NeuralHordeConfig,
    SeparateHorde,
    SharedTorsoHorde,
    action_values,
    atari_torso,
    demon_values,
    goal_reward_discount,
    indexed_observer,
    init_horde_,
    mlp_torso,
    train_neural_horde,
)
from uvfa.learn.supervised import doorways, observation_mask, q_from_matrix, q_matrix, rooms, split_by_room
from uvfa.learn.td import (
    TD_LOSSES,
    DivergenceError,
    DivergenceGuard,
    TargetNetwork,
    params_finite,
    q_learning_target,
    td_loss,
)
from uvfa.learn.training import (
    FactorTargets,
    LearningCurve,
    Recorder,
    SupervisedData,
    adam,
    data_from_table,
    factor_targets,
    mse,
    train_e2e,
    train_two_stage,
)

__all__ = [
    "AtariTorso",
    "adam",
    "BootstrapConfig",
    "CHUNK",
    "DivergenceError",
    "DivergenceGuard",
    "FactorTargets",
    "LearningCurve",
    "NeuralHordeConfig",
    "Recorder",
    "SeparateHorde",
    "SharedTorsoHorde",
    "SupervisedData",
    "TD_LOSSES",
    "TargetNetwork",
    "action_values",
    "atari_torso",
    "bootstrap_targets",
    "data_from_table",
    "demon_values",
    "doorways",
    "draw_updates",
    "factor_targets",
    "goal_reward_discount",
    "held_out_pairs",
    "indexed_observer",
    "init_horde_",
    "mlp_torso",
    "mse",
    "observation_mask",
    "params_finite",
    "q_from_matrix",
    "q_learning_target",
    "q_matrix",
    "rooms",
    "split_by_room",
    "split_goals",
    "td_loss",
    "train_bootstrap",
    "train_e2e",
    "train_horde",
    "train_horde_loop",
    "train_neural_horde",
    "train_two_stage",
]
