"""Learners: the Horde of demons (Algorithm 1, lines 6-11), neural demons (section 5.1), the two-stage regression
(section 3.1, Algorithm 1, lines 20-26), end-to-end training and direct bootstrapping (section 5.3). The three TD
learners share one TD core, uvfa.learn.td.
"""

from __future__ import annotations

# Loaded on first use (PEP 562), not at import: the tabular Horde (uvfa.learn.horde) needs numpy and numba only,
# and a stage that uses just it should not pay torch's import (~4 s on a 2-core machine) through this package.
from typing import TYPE_CHECKING

from uvfa.core.lazy import exports

if TYPE_CHECKING:  # what the names are, for type checkers and readers; at run time __getattr__ loads them
    from uvfa.learn.bootstrap import BootstrapConfig, bootstrap_targets, held_out_pairs, train_bootstrap
    from uvfa.learn.horde import (
        CHUNK,
        draw_updates,
        goal_shards,
        shard_draws,
        train_horde,
        train_horde_given,
        train_horde_loop,
    )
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
        observation_demons,
        train_neural_horde,
    )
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

#: public name -> the module of uvfa.learn that defines it
_EXPORTS: dict[str, str] = {
    "action_values": "neural_horde",
    "adam": "training",
    "atari_torso": "neural_horde",
    "AtariTorso": "neural_horde",
    "bootstrap_targets": "bootstrap",
    "BootstrapConfig": "bootstrap",
    "CHUNK": "horde",
    "data_from_table": "training",
    "demon_values": "neural_horde",
    "DivergenceError": "td",
    "DivergenceGuard": "td",
    "draw_updates": "horde",
    "factor_targets": "training",
    "FactorTargets": "training",
    "goal_reward_discount": "neural_horde",
    "goal_shards": "horde",
    "held_out_pairs": "bootstrap",
    "indexed_observer": "neural_horde",
    "init_horde_": "neural_horde",
    "LearningCurve": "training",
    "mlp_torso": "neural_horde",
    "mse": "training",
    "NeuralHordeConfig": "neural_horde",
    "observation_demons": "neural_horde",
    "params_finite": "td",
    "q_learning_target": "td",
    "Recorder": "training",
    "SeparateHorde": "neural_horde",
    "SharedTorsoHorde": "neural_horde",
    "shard_draws": "horde",
    "SupervisedData": "training",
    "TargetNetwork": "td",
    "td_loss": "td",
    "TD_LOSSES": "td",
    "train_bootstrap": "bootstrap",
    "train_e2e": "training",
    "train_horde": "horde",
    "train_horde_given": "horde",
    "train_horde_loop": "horde",
    "train_neural_horde": "neural_horde",
    "train_two_stage": "training",
}


__getattr__, __dir__ = exports(__name__, _EXPORTS)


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
    "draw_updates",
    "factor_targets",
    "goal_reward_discount",
    "goal_shards",
    "held_out_pairs",
    "indexed_observer",
    "init_horde_",
    "mlp_torso",
    "observation_demons",
    "mse",
    "params_finite",
    "q_learning_target",
    "shard_draws",
    "td_loss",
    "train_bootstrap",
    "train_e2e",
    "train_horde",
    "train_horde_given",
    "train_horde_loop",
    "train_neural_horde",
    "train_two_stage",
]
