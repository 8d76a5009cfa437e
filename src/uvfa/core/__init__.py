"""The paper's definitions on arrays: pseudo-reward and pseudo-discount (section 2), the tabular MDP, ground truth
by value iteration, soft-max policy quality (supplement A), the state-by-goal matrix, its factorisation and completion
(section 3.1), per-goal metrics, and the one config mechanism with its validators. Imports nothing above it.
"""

from __future__ import annotations

from uvfa.core.completion import (
    METHODS,
    DistanceFactors,
    als,
    complete,
    heldout_rmse,
    masked_sgd,
    optimal_s,
    optspace,
    svd_zero_fill,
)
from uvfa.core.config import (
    DEVICES,
    FEATURES,
    BootstrapStageConfig,
    C,
    EnvConfig,
    EvaluateConfig,
    FactoriseConfig,
    GenerateConfig,
    HordeConfig,
    RegressConfig,
    from_mapping,
)
from uvfa.core.errors import ConfigError, InputError, OutputError, UvfaError
from uvfa.core.factorise import Factors, reconstruction_error, svd_factorise
from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.core.matrix import from_long, to_long, value_matrix
from uvfa.core.mdp import TabularMDP
from uvfa.core.metrics import FORMS, floors, per_goal_metrics, q_of_form, split_floors, summarise
from uvfa.core.policy import evaluate_policy, mean_return, policy_quality, softmax_policy
from uvfa.core.truth import goal_tables, lookahead_q, value_iteration
from uvfa.core.validate import (
    MAX_SEED,
    Config,
    check_choice,
    check_each,
    check_fields,
    check_fraction,
    check_half_open_unit,
    check_int,
    check_number,
    check_open_unit,
    check_positive,
    check_positive_int,
    check_seed,
    is_int,
    param,
)

__all__ = [
    "BootstrapStageConfig",
    "C",
    "Config",
    "ConfigError",
    "DEVICES",
    "DistanceFactors",
    "EnvConfig",
    "EvaluateConfig",
    "FEATURES",
    "FORMS",
    "FactoriseConfig",
    "Factors",
    "GenerateConfig",
    "HordeConfig",
    "InputError",
    "MAX_SEED",
    "METHODS",
    "OutputError",
    "RegressConfig",
    "TabularMDP",
    "UvfaError",
    "als",
    "check_choice",
    "check_each",
    "check_fields",
    "check_fraction",
    "check_half_open_unit",
    "check_int",
    "check_number",
    "check_open_unit",
    "check_positive",
    "check_positive_int",
    "check_seed",
    "complete",
    "evaluate_policy",
    "floors",
    "from_long",
    "from_mapping",
    "goal_tables",
    "heldout_rmse",
    "is_int",
    "lookahead_q",
    "masked_sgd",
    "mean_return",
    "optimal_s",
    "optspace",
    "param",
    "per_goal_metrics",
    "policy_quality",
    "pseudo_discount",
    "pseudo_reward",
    "q_of_form",
    "reconstruction_error",
    "softmax_policy",
    "split_floors",
    "summarise",
    "svd_factorise",
    "svd_zero_fill",
    "to_long",
    "value_iteration",
    "value_matrix",
]
