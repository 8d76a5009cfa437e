"""The configs of the Ms Pacman pipeline (section 5.2, supplement C): one frozen dataclass per section of
``pacman/params.yaml``, and :data:`SECTIONS`, the schema every ``pacman/dvc.yaml`` stage reads that file with.

A bad value raises a ConfigError naming ``section.key`` (:func:`config_from`). They live in the learn layer because
the ``horde`` section's training settings are those of :class:`uvfa.learn.neural_horde.NeuralHordeConfig`, which
checks them; docs/params.md is generated from their attribute docstrings and, for the fields other configs have too, the
shared ones' docs (uvfa.core.validate; scripts/params_doc.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError
from uvfa.core.validate import (
    DEVICES,
    Config,
    Fields,
    check_choice,
    check_fraction,
    check_int,
    check_positive,
    check_seed,
    param,
)
from uvfa.envs import ms_pacman as mp
from uvfa.learn.neural_horde import NeuralHordeConfig

__all__ = [
    "DEMON_KINDS",
    "DEVICES",
    "MODES",
    "PHI_KINDS",
    "SECTIONS",
    "ComputeConfig",
    "EvaluateConfig",
    "FactoriseConfig",
    "GenerateConfig",
    "HordeConfig",
    "PelletsConfig",
    "RegressConfig",
    "as_dict",
    "config_from",
]

MODES = ("shared", "separate")
DEMON_KINDS = ("tabular", "neural")
PHI_KINDS = ("tabular", "conv")


@dataclass(frozen=True)
class GenerateConfig(Config):
    """``generate``: the random behaviour policy's log (Algorithm 1, lines 2-5)."""

    section: ClassVar[str] = "generate"

    steps: int = param(25000, check_int)
    """b1: agent steps logged (4 emulator frames each)."""
    episode_length: int = param(100, check_int)
    """steps before a restart at a random legal cell (a lost life restarts too; supplement C's random restarts)."""
    seed: int = param(0, check_seed)
    """seed of the actions and the restart cells."""
    persistence: float = param(0.0, check_fraction)
    """probability of keeping the previous action after an episode's first step (0: the uniform random policy; the
    paper does not state its behaviour policy): fewer reversals, more corridor per step."""


@dataclass(frozen=True)
class PelletsConfig(Config):
    """``pellets``: which of the 150 pellets get a demon (train) and which are held out (test)."""

    section: ClassVar[str] = "pellets"

    train: int = param(29, check_int, 1, mp.N_PELLETS - 1)
    """training pellets, drawn uniformly, each with a demon in the training Horde (section 5.2: 29); 1..149."""
    test: int = param(5, check_int, 1, mp.N_PELLETS - 1)
    """test pellets, drawn from the rest (section 5.2: 5), each also given a demon in a separate reference Horde (the
    "larger Horde" of Fig. 10) that the UVFA never sees; train + test <= 150."""
    seed: int = param(3, check_seed)
    """seed of the draw."""

    def check_together(self) -> None:
        if self.train + self.test > mp.N_PELLETS:
            raise ConfigError(
                f"pellets.test: train + test must be at most {mp.N_PELLETS}, got {self.train} + {self.test}"
            )


@dataclass(frozen=True)
class ComputeConfig(Config):
    """``compute``: where the conv work runs."""

    section: ClassVar[str] = "compute"

    device: str = Fields.device(suffix=", for all conv work")
    threads: int = param(2, check_int)
    """torch CPU threads for the conv work (pacman/README.md, "Threads")."""


@dataclass(frozen=True)
class HordeConfig(Config):
    """``horde``: the DQN demons (supplement C), both the training Horde and the reference Horde.

    The training settings are those of :class:`uvfa.learn.neural_horde.NeuralHordeConfig`; the paper states none of them
    for its demons, the defaults are DQN-like.
    """

    section: ClassVar[str] = "horde"

    demons: str = param("neural", check_choice, DEMON_KINDS)
    """``neural`` (DQN demons on the frames, supplement C; the keys below up to ``log_every``) | ``tabular`` (a
    Q table per pellet over Pacman's legal cell and action, read from RAM in the log: ``tabular_updates``,
    ``tabular_lr``; for a CPU: it sees no ghosts and no pixels, pacman/README.md "Presets")."""
    tabular_updates: int = param(3_000_000, check_int)
    """tabular demons: transitions drawn uniformly from the log (line 7), each updating every demon whose pellet
    is present in s_t."""
    tabular_lr: float = param(0.1, check_positive)
    """tabular demons: step size of the Q-learning update (line 10)."""
    workers: int = param(1, check_int)
    """Ray tasks the Horde is split into by pellet (uvfa.cluster.horde); 1 = one process, no Ray. Tabular demons:
    the same tables as 1, entry for entry; neural demons with ``mode: separate``: the same per-demon weights, in
    blocks of 2 demons or more (docs/cluster.md). A local Ray with that many CPUs, or the cluster at RAY_ADDRESS."""
    mode: str = param("shared", check_choice, MODES)
    """``shared`` (one conv torso, conv 16 8x8 s4, conv 32 4x4 s2, fc 256, with a 4-action head per demon; for a CPU)
    | ``separate`` (one such DQN per demon, the paper's; for a GPU)."""
    updates: int = 6000
    """b2: minibatch updates, every demon on each."""
    batch_size: int = Fields.transition_batch_size(32, None, suffix=" (DQN's 32)")
    lr: float = 0.0005
    """learning rate of the optimiser."""
    optimiser: str = "adam"
    """``adam`` (supplement B) | ``rmsprop`` (DQN's; torch's defaults) | ``sgd`` (plain, no momentum)."""
    loss: str = "huber"
    """TD loss: ``huber`` (DQN's error clipping) | ``mse``."""
    target_update_every: int = Fields.target_update_every(250, None)
    grad_clip: float = 10.0
    """max global L2 norm of the gradient (over all demons together); 0 = none."""
    gamma: float = Fields.gamma(0.95)
    seed: int = 1
    """seed of the weights and the minibatches (the reference Horde uses seed + 1)."""
    log_every: int = Fields.log_every(250, check_int)

    def check_together(self) -> None:
        self.neural(self.seed)  # NeuralHordeConfig checks the training settings, naming horde.<key> itself

    def neural(self, seed: int) -> NeuralHordeConfig:
        """The :class:`NeuralHordeConfig` of these settings with ``seed``: its every field, by name
        (uvfa.core.validate.Config.from_config)."""
        return NeuralHordeConfig.from_config(self, seed=seed)


@dataclass(frozen=True)
class FactoriseConfig(Config):
    """``factorise``: the truncated SVD of the value matrix M (Algorithm 1, line 17)."""

    section: ClassVar[str] = "factorise"

    rank: int = Fields.rank(10, check_int, suffix=" (supplement C: 10)")


@dataclass(frozen=True)
class RegressConfig(Config):
    """``regress``: psi(g) and phi(s, a) regressed onto the SVD's embeddings (lines 18-24).

    psi is an MLP on the pellet's (x, y) in [0, 1]; its defaults are supplement C's (4 x 100 ReLU, 10,000 minibatches of
    20, Adam 0.001).
    """

    section: ClassVar[str] = "regress"

    phi: str = param("tabular", check_choice, PHI_KINDS)
    """``tabular`` (exact least squares per (cell, action): the mean of phi_hat over the transitions there) |
    ``conv`` (the DQN torso over the 4 stacked frames and a linear layer to n per action)."""
    hidden: int = param(100, check_int)
    """width of psi's hidden ReLU layers (supplement C: 100)."""
    layers: int = param(4, check_int)
    """number of psi's hidden layers (supplement C: 4)."""
    steps: int = param(10000, check_int)
    """psi's minibatch updates (supplement C: 10,000)."""
    batch_size: int = param(20, check_int)
    """pellets per psi minibatch (supplement C: 20)."""
    lr: float = param(0.001, check_positive)
    """psi's Adam learning rate (supplement C: 0.001)."""
    phi_steps: int = param(5000, check_int)
    """minibatch updates of conv phi (conv only)."""
    phi_batch_size: int = param(32, check_int)
    """transitions per conv-phi minibatch (conv only)."""
    phi_lr: float = param(0.0005, check_positive)
    """Adam learning rate of conv phi (conv only)."""
    seed: int = param(2, check_seed)
    """seed of initialisation and minibatches."""
    log_every: int = Fields.log_every(100, check_int, suffix=" (psi's and conv phi's)")


@dataclass(frozen=True)
class EvaluateConfig(Config):
    """``evaluate``: value maps and reach rates of the test pellets."""

    section: ClassVar[str] = "evaluate"

    starts: int = param(20, check_int)
    """random legal start cells per test pellet (ghosts active)."""
    max_steps: int = param(200, check_int)
    """steps a run may take to eat the pellet."""
    tau: float = param(0.01, check_positive)
    """soft-max temperature of the UVFA's and the demons' policies."""
    seed: int = param(4, check_seed)
    """seed of the start cells and the policies' draws."""
    workers: int = param(2, check_int)
    """processes that play the reach runs of tabular and random policies (results do not depend on it: every run
    set has its own seed); 1 plays them in the stage's process. Runs of network policies always play there."""


SECTIONS: dict[str, type] = {
    "generate": GenerateConfig,
    "pellets": PelletsConfig,
    "compute": ComputeConfig,
    "horde": HordeConfig,
    "factorise": FactoriseConfig,
    "regress": RegressConfig,
    "evaluate": EvaluateConfig,
}


def config_from(params: Mapping[str, Any], section: str):
    """The validated config of ``section`` from a params mapping (missing keys take the defaults)."""
    if not isinstance(params, Mapping):
        raise ConfigError(f"params: must be a mapping of sections, got {type(params).__name__}")
    unknown = sorted(set(params) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown section; the Ms Pacman sections are {', '.join(SECTIONS)}")
    return from_mapping(SECTIONS[section], section, params.get(section))


def as_dict(cfg) -> dict:
    """A config's fields as a plain dict (what the stages record in provenance and model JSON)."""
    return dataclasses.asdict(cfg)
