"""Ms Pacman: a Horde of pellet demons, a UVFA over pellet positions, value maps and reach rates
(section 5.2, supplement C, Fig. 10 and Fig. 14 of the paper).

The pieces of the ``pacman/dvc.yaml`` pipeline, as pure functions of arrays, configs and seeded
generators (the stages read the params):

- configs: one frozen dataclass per section of ``pacman/params.yaml``; a bad value raises a
  ConfigError naming ``section.key`` (:func:`config_from`).
- replay: :func:`load_replay` streams the behaviour policy's MCAP log (:mod:`uvfa.data.pacman_log`)
  into a random-access uint8 frame store, (F, 84, 84) uint8 = 7,056 bytes a frame; stacks of 4
  are cut from it per minibatch (:meth:`Replay.observe`), so the history is never in memory as
  float frames (only a minibatch is).
- Horde (Algorithm 1, lines 6-10): DQN demons, one per pellet, trained off-policy from the
  replay with the pseudo-rewards and pseudo-discounts of supplement C (:func:`pellet_targets`),
  by :func:`uvfa.learn.neural_horde.train_neural_horde`; a shared conv torso with a 4-action head per
  demon on a CPU (our departure from the paper, for cost) or separate networks (``mode:
  separate``, the paper's, for a GPU).
- matrix (lines 11-16): M[t, g] = Q_g(s_t, a_t) (:func:`value_matrix`).
- regress (lines 18-24): psi, an MLP of 4 hidden layers of 100 ReLU on the pellet's normalised
  (x, y) (supplement C); phi tabular over (Pacman's maze cell, action) (:func:`tabular_phi`, the
  paper's state half is tabular) or a conv net over the frames (:class:`ConvPhi`).
- evaluate: value maps V(c, g) = max_a Q(c, a, g) over the legal cells c (:func:`uvfa_maps`,
  :func:`demon_maps`) and reach rates of soft-max policies (:func:`reach_runs`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError, InputError
from uvfa.core.validate import (
    Config,
    check_choice,
    check_fraction,
    check_int,
    check_open_unit,
    check_positive,
    check_seed,
    param,
)
from uvfa.data import pacman_log
from uvfa.data.io import check_input_file
from uvfa.envs import ms_pacman as mp
from uvfa.learn.horde import train_horde_given
from uvfa.learn.neural_horde import (
    NeuralHordeConfig,
    SeparateHorde,
    SharedTorsoHorde,
    atari_torso,
    demon_values,
    train_neural_horde,
)
from uvfa.learn.training import LearningCurve
from uvfa.models.networks import init_
from uvfa.models.state import load_state

N_ACTIONS = len(mp.ACTIONS)
DEVICES = ("cpu", "cuda")
MODES = ("shared", "separate")
DEMON_KINDS = ("tabular", "neural")
PHI_KINDS = ("tabular", "conv")


# ---------------------------------------------------------------------------------------------
# Configs
# ---------------------------------------------------------------------------------------------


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

    device: str = param("cpu", check_choice, DEVICES)
    """``cpu`` | ``cuda``, for all conv work."""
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
    batch_size: int = 32
    """B: transitions per update (DQN's 32)."""
    lr: float = 0.0005
    """learning rate of the optimiser."""
    optimiser: str = "adam"
    """``adam`` (supplement B) | ``rmsprop`` (DQN's; torch's defaults) | ``sgd`` (plain, no momentum)."""
    loss: str = "huber"
    """TD loss: ``huber`` (DQN's error clipping) | ``mse``."""
    target_update_every: int = 250
    """0 = no target network; k = targets from a frozen copy refreshed every k updates."""
    grad_clip: float = 10.0
    """max global L2 norm of the gradient (over all demons together); 0 = none."""
    gamma: float = param(0.95, check_open_unit)
    """gamma_ext of the pseudo-discount (supplement C: 0.95)."""
    seed: int = 1
    """seed of the weights and the minibatches (the reference Horde uses seed + 1)."""
    log_every: int = param(250, check_int)
    """updates per point of the loss curve."""

    def check_together(self) -> None:
        self.neural(self.seed)  # NeuralHordeConfig checks the training settings, naming horde.<key> itself

    def neural(self, seed: int) -> NeuralHordeConfig:
        """The :class:`NeuralHordeConfig` of these settings with ``seed``."""
        return NeuralHordeConfig(
            updates=self.updates,
            batch_size=self.batch_size,
            lr=self.lr,
            optimiser=self.optimiser,
            loss=self.loss,
            target_update_every=self.target_update_every,
            grad_clip=self.grad_clip,
            seed=seed,
        )


@dataclass(frozen=True)
class FactoriseConfig(Config):
    """``factorise``: the truncated SVD of the value matrix M (Algorithm 1, line 17)."""

    section: ClassVar[str] = "factorise"

    rank: int = param(10, check_int)
    """n, the embedding dimension (supplement C: 10)."""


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
    log_every: int = param(100, check_int)
    """steps per point of the loss curves."""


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
    return dataclasses.asdict(cfg)


# ---------------------------------------------------------------------------------------------
# Pellets
# ---------------------------------------------------------------------------------------------


def split_pellets(n_train: int, n_test: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Training and test pellets, each sorted: a uniform draw of n_train of the 150, then n_test of the rest (section 5.2)."""
    perm = rng.permutation(mp.N_PELLETS)
    return np.sort(perm[:n_train]), np.sort(perm[n_train : n_train + n_test])


def pellet_cell(pellets: np.ndarray) -> np.ndarray:
    """(G, 2) int (col, row) of each pellet on the 37 x 14 grid of :data:`uvfa.envs.ms_pacman.GRID_X` / ``GRID_Y``.

    A pellet blob at screen (px, py) lies under Pacman's sprite centre (RAM x - 8, y + 5.5):
    col = (px + 10 - 14) / 4, row = the pellet row (py = 7 + 12 row).
    """
    xy = mp.PELLETS[np.asarray(pellets, dtype=np.int64)]
    return np.stack([(xy[:, 0] - 4) // 4, (xy[:, 1] - 7) // 12], axis=1)


def pellet_targets(steps, pellets: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-rewards r (T, G) and pseudo-discounts gamma_g(s_{t+1}) (T, G), float32, of ``pellets`` (G,)
    for the logged steps (supplement C, :func:`uvfa.envs.ms_pacman.pseudo_rewards`; a lost life is terminal)."""
    pellets = np.asarray(pellets, dtype=np.int64)
    r, d = mp.pseudo_rewards(steps.pellets_before[:, pellets], steps.pellets_after[:, pellets], gamma, steps.terminated)
    return r.astype(np.float32), d.astype(np.float32)


def pellet_eats(steps, pellets: np.ndarray) -> np.ndarray:
    """(G,) int64: the logged steps on which each of ``pellets`` is eaten: those whose pseudo-reward is 1
    (:func:`uvfa.envs.ms_pacman.pseudo_rewards`, the bit going from set to clear)."""
    pellets = np.asarray(pellets, dtype=np.int64)
    reward, _ = mp.pseudo_rewards(steps.pellets_before[:, pellets], steps.pellets_after[:, pellets])
    return reward.sum(axis=0).astype(np.int64)


#: points on the learning curve of the tabular demons (one per 1% of the updates)
TABULAR_POINTS = 100


def train_tabular_demons(steps, pellets: np.ndarray, cfg: HordeConfig, seed: int) -> tuple[np.ndarray, Curve]:
    """One tabular Q-learning demon per pellet over (Pacman's legal cell, action), off-policy from the log.

    Algorithm 1, lines 6-10, with :func:`uvfa.learn.horde.train_horde_given`: ``cfg.tabular_updates`` transitions
    drawn uniformly (np.random.default_rng(seed)), each updating every demon whose pellet is present in s_t, toward
    r_g + gamma_g(s_{t+1}) max_a' Q_g(c_{t+1}, a') with supplement C's pseudo-reward and pseudo-discount
    (:func:`pellet_targets`; gamma_ext = ``cfg.gamma``, a lost life terminal), step size ``cfg.tabular_lr``. The
    state is the cell alone (ghosts, fruit and the other pellets are not in it), so Q_g is the value of the cell
    averaged over what the log's ghosts did there. steps: a :class:`uvfa.data.pacman_log.Steps` (frames not
    needed). Returns Q (G, C, 4) float64 over the C legal cells, and its curve (mean squared TD error of the
    updates in each 1% of the draws).
    """
    q, sq, made = tabular_demon_sums(steps, pellets, cfg, seed)
    return q, tabular_curve(sq, made, cfg.tabular_updates)


def tabular_demon_sums(steps, pellets: np.ndarray, cfg: HordeConfig, seed: int):
    """:func:`train_tabular_demons` before its curve: Q (G, C, 4), and per 1% of the draws the sum of squared TD
    errors (K,) and the number of demon updates made (K,). The demons of a subset of ``pellets`` (same seed, so
    the same draws) get the same tables; the sums of a split into subsets add up to the whole's (up to rounding):
    the sharded Horde (uvfa.cluster.horde) merges them so."""
    pellets = np.asarray(pellets, dtype=np.int64)
    reward, discount = pellet_targets(steps, pellets, cfg.gamma)
    valid = steps.pellets_before[:, pellets]
    t_draws = np.random.default_rng(int(seed)).integers(len(steps.cell), size=cfg.tabular_updates)
    q, sq, made = train_horde_given(
        steps.cell, steps.action, steps.next_cell, reward, discount, valid, len(mp.legal_cells()), N_ACTIONS,
        cfg.tabular_lr, t_draws, chunk=_tabular_chunk(cfg.tabular_updates),
    )  # fmt: skip
    return q, sq, made


def _tabular_shard(log: str, pellets: np.ndarray, cfg: HordeConfig, seed: int):
    return tabular_demon_sums(pacman_log.read_index(log), pellets, cfg, seed)


def train_tabular_demons_sharded(log, pellets: np.ndarray, cfg: HordeConfig, seed: int, shards: int):
    """:func:`train_tabular_demons` split by pellet over ``shards`` Ray tasks (uvfa.cluster.horde's rule), each
    reading the MCAP log at ``log`` and training one block of pellets with the same seed, so the same draws.

    Returns (Q (G, C, 4), curve) like it. Q equals the one-process tables entry for entry; the curve's squared TD
    errors are the shards' sums added, so they may differ from one process's in the last bits (summation order).
    Ray must be initialised (uvfa.cluster.connect).
    """
    from uvfa.cluster.horde import map_goal_blocks

    pellets = np.asarray(pellets, dtype=np.int64)
    if not 1 <= shards <= len(pellets):  # a tabular demon's table is its own: any block, down to one pellet, is exact
        raise ConfigError(f"horde.workers: at most {len(pellets)} shards for {len(pellets)} pellets, got {shards}")
    path = os.path.abspath(log)
    parts = map_goal_blocks(_tabular_shard, len(pellets), shards, lambda b, block: (path, pellets[block], cfg, seed))
    q = np.concatenate([p[0] for p in parts], axis=0)
    sq = np.sum([p[1] for p in parts], axis=0)
    made = np.sum([p[2] for p in parts], axis=0)
    return q, tabular_curve(sq, made, cfg.tabular_updates)


def _tabular_chunk(updates: int) -> int:
    return max(1, -(-updates // TABULAR_POINTS))


def tabular_curve(sq: np.ndarray, made: np.ndarray, updates: int) -> Curve:
    """The curve of :func:`train_tabular_demons` from its sums: mean squared TD error per 1% of ``updates`` draws."""
    sq, made = np.asarray(sq, dtype=np.float64), np.asarray(made)
    ends = np.minimum(np.arange(1, len(sq) + 1) * _tabular_chunk(updates), updates)
    return Curve(step=ends.astype(np.int64), loss=sq / np.maximum(made, 1))


def load_tabular_horde(path: str | Path, n_goals: int) -> np.ndarray:
    """The (G, C, 4) float64 Q tables saved by the horde stage with ``horde.demons: tabular`` (state dict {'q'})."""
    state = load_state(path)
    shape = (n_goals, len(mp.legal_cells()), N_ACTIONS)
    q = state.get("q")
    if q is None or tuple(q.shape) != shape:
        got = "no 'q'" if q is None else f"'q' of shape {tuple(q.shape)}"
        raise InputError(f"{path}: expected tabular demons, a 'q' table of shape {shape}, found {got}")
    return q.double().numpy()


# ---------------------------------------------------------------------------------------------
# Replay from the MCAP stream
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Replay:
    """The logged history with its frames as a random-access uint8 store.

    steps: :class:`uvfa.data.pacman_log.Steps` of T steps (no frames); frames: (F, 84, 84) uint8,
    every logged frame once; frame_first: (F,) int64, the first frame of each frame's episode.
    """

    steps: pacman_log.Steps
    frames: np.ndarray
    frame_first: np.ndarray

    def __len__(self) -> int:
        return len(self.steps)

    @property
    def nbytes(self) -> int:
        """Bytes of the frame store (frames and frame_first)."""
        return int(self.frames.nbytes + self.frame_first.nbytes)

    def _stack(self, newest: np.ndarray, idx) -> torch.Tensor:
        idx = np.asarray(idx, dtype=np.int64)
        return torch.from_numpy(pacman_log.stack_observations(self.frames, self.frame_first, newest[idx]))

    def observe(self, idx) -> torch.Tensor:
        """(B, 4, 84, 84) uint8: s_t's stacked observation for the (B,) step indices idx."""
        return self._stack(self.steps.frame, idx)

    def observe_next(self, idx) -> torch.Tensor:
        """(B, 4, 84, 84) uint8: s_{t+1}'s stacked observation for the (B,) step indices idx."""
        return self._stack(self.steps.next_frame, idx)


def load_replay(path: str | Path, chunk_size: int = 4096) -> Replay:
    """Stream a :func:`uvfa.data.pacman_log.generate` log into a :class:`Replay`, chunk by chunk.

    Frames are written into a store preallocated from the file's summary counts, so memory is
    the store (7,056 bytes a frame) plus one chunk; never float frames. InputError naming the
    file when it is missing, corrupt or not such a log.
    """
    path = Path(path)
    check_input_file(path)
    try:
        n_frames = pacman_log.expected_counts(path)[pacman_log.FRAME_TOPIC]
    except InputError:
        raise
    except Exception as exc:
        raise InputError(
            f"{path}: not a readable MCAP file, truncated or corrupt ({type(exc).__name__}: {exc})"
        ) from None
    frames = np.zeros((n_frames, mp.OBS_SIZE, mp.OBS_SIZE), dtype=np.uint8)
    frame_first = np.zeros(n_frames, dtype=np.int64)
    names = [f.name for f in fields(pacman_log.Steps)]
    parts: dict[str, list[np.ndarray]] = {name: [] for name in names}
    for chunk in pacman_log.iter_chunks(path, chunk_size):
        lo, hi = chunk.frame_start, chunk.frame_start + len(chunk.frames)
        if hi > n_frames:
            raise InputError(f"{path}: holds more frames than its summary counts ({n_frames})")
        frames[lo:hi] = chunk.frames
        frame_first[lo:hi] = chunk.frame_first
        for name in names:
            parts[name].append(getattr(chunk, name))
    steps = pacman_log.Steps(**{name: np.concatenate(parts[name]) for name in names})
    return Replay(steps, frames, frame_first)


# ---------------------------------------------------------------------------------------------
# Horde
# ---------------------------------------------------------------------------------------------


def make_horde(mode: str, n_goals: int, generator: torch.Generator | None = None) -> nn.Module:
    """Q-networks of ``n_goals`` demons on (B, 4, 84, 84) uint8 frames -> (B, G, 4) (supplement C's DQN).

    ``shared``: one :func:`uvfa.learn.neural_horde.atari_torso` with a 4-action head per demon;
    ``separate``: one torso and head per demon (:class:`uvfa.learn.neural_horde.SeparateHorde`).
    """
    if mode == "shared":
        return SharedTorsoHorde(atari_torso(), 256, n_goals, N_ACTIONS, generator=generator)
    if mode == "separate":
        return SeparateHorde(atari_torso, 256, n_goals, N_ACTIONS, generator=generator)
    raise ConfigError(f"horde.mode: must be one of {', '.join(MODES)}, got {mode!r}")


def train_demons(
    replay: Replay, pellets: np.ndarray, cfg: HordeConfig, seed: int, device: torch.device, block=None
) -> tuple[nn.Module, LearningCurve]:
    """One DQN demon per pellet in ``pellets`` (G,), trained off-policy on the replay (Algorithm 1, lines 6-10).

    Weights and minibatches come from torch.Generator().manual_seed(seed). Returns the model
    (on ``device``) and its learning curve (a point every ``cfg.log_every`` updates). block: (k,) demon indices
    of a separate Horde (:func:`train_demons_sharded`): the whole Horde is initialised, then only these demons
    are kept and trained, so their weights and the generator's state after the initialisation (hence the
    minibatches) are the whole Horde's.
    """
    generator = torch.Generator().manual_seed(int(seed))
    model = make_horde(cfg.mode, len(pellets), generator)
    if block is not None:
        model, pellets = model.select(block), np.asarray(pellets)[block]
    model = model.to(device)
    reward, discount = pellet_targets(replay.steps, pellets, cfg.gamma)
    curve = train_neural_horde(
        model,
        replay.observe,
        replay.observe_next,
        replay.steps.action,
        reward,
        discount,
        cfg.neural(int(seed)),
        generator,
        eval_every=cfg.log_every,
    )
    return model, curve


def _demons_shard(log: str, pellets: np.ndarray, block: np.ndarray, cfg: HordeConfig, seed: int, threads: int):
    torch.set_num_threads(threads)
    model, curve = train_demons(load_replay(log), pellets, cfg, seed, torch.device("cpu"), block=block)
    return model.state_dict(), curve


def train_demons_sharded(
    log, pellets: np.ndarray, cfg: HordeConfig, seed: int, shards: int, threads: int = 1
) -> tuple[nn.Module, LearningCurve]:
    """:func:`train_demons` with separate networks (``cfg.mode`` 'separate') split by pellet over ``shards`` Ray
    tasks (uvfa.cluster.horde's blocks), each reading the MCAP log at ``log`` (frames included) on the CPU.

    A separate demon's step depends on no other demon (uvfa.learn.neural_horde.train_neural_horde), and each
    block starts from the whole Horde's initialisation and generator state, so the merged model has the
    one-process Horde's per-demon weights (tests/test_cluster.py; benchmarks/separate_horde_blocks.py measures
    the kernels' part of it). Returns the whole model (CPU) and the curve, its loss the shards' means weighted by
    their demons (equal to one process's up to rounding; ``seconds`` the slowest shard's). Every block holds at
    least 2 demons (shards <= G // 2): a block of one demon computes its output bias's gradient in another order.
    A shared torso is one network for all demons and is not split. Either is a ConfigError.
    """
    from uvfa.cluster.horde import map_goal_blocks
    from uvfa.learn.horde import goal_shards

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


def value_matrix(
    model: nn.Module, observe: Callable[[np.ndarray], torch.Tensor], action: np.ndarray, chunk: int = 512
) -> np.ndarray:
    """M[t, g] = Q_g(s_t, a_t), (T, G) float32, for the T steps of ``action`` (T,) (Algorithm 1, lines 11-16).

    observe(idx) gives s_t's observations; evaluated ``chunk`` steps at a time without gradient.
    """
    action = np.asarray(action, dtype=np.int64)
    if action.ndim != 1:
        raise ValueError(f"action must be (T,), got shape {action.shape}")
    q = demon_values(model, observe, np.arange(len(action)), chunk=chunk)  # (T, G, A)
    return np.take_along_axis(q, action[:, None, None], axis=2)[:, :, 0]


# ---------------------------------------------------------------------------------------------
# Regression: psi over pellet positions, phi over cells
# ---------------------------------------------------------------------------------------------


class PsiMLP(nn.Sequential):
    """psi(g): (B, 2) normalised pellet (x, y) -> (B, n); ``layers`` hidden layers of ``hidden`` ReLU (supplement C: 4 x 100)."""

    def __init__(self, rank: int, hidden: int = 100, layers: int = 4, n_in: int = 2):
        mods: list[nn.Module] = []
        width = n_in
        for _ in range(layers):
            mods += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        super().__init__(*mods, nn.Linear(width, rank))


class ConvPhi(nn.Module):
    """phi(s, a): the DQN torso over (B, 4, 84, 84) uint8 frames, then Linear(256, n * A); the
    action's n columns are phi(s, a). forward(x, a) -> (B, n); all_actions(x) -> (B, A, n)."""

    def __init__(self, rank: int, n_actions: int = N_ACTIONS):
        super().__init__()
        self.rank, self.n_actions = int(rank), int(n_actions)
        self.torso = atari_torso()
        self.head = nn.Linear(256, self.rank * self.n_actions)

    def all_actions(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.torso(x)).view(-1, self.n_actions, self.rank)

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        out = self.all_actions(x)
        return out.gather(1, a.view(-1, 1, 1).expand(-1, 1, self.rank)).squeeze(1)


@dataclass(frozen=True)
class Curve:
    """step (P,) and loss (P,): mean minibatch MSE over each window of steps."""

    step: np.ndarray
    loss: np.ndarray


def fit_psi(x: np.ndarray, target: np.ndarray, cfg: RegressConfig, generator: torch.Generator) -> tuple[PsiMLP, Curve]:
    """Regress psi onto psi_hat (Algorithm 1, lines 22-23): x (G, 2) pellet features, target (G, n).

    ``cfg.steps`` Adam steps (lr ``cfg.lr``) on minibatches of ``cfg.batch_size`` pellets drawn
    uniformly with replacement from ``generator``; the MSE loss. Weights initialised from ``generator``.
    """
    x_t = torch.as_tensor(np.asarray(x, dtype=np.float32))
    y_t = torch.as_tensor(np.asarray(target, dtype=np.float32))
    if x_t.ndim != 2 or y_t.ndim != 2 or x_t.shape[0] != y_t.shape[0]:
        raise ValueError(
            f"x (G, F) and target (G, n) must have the same rows, got {tuple(x_t.shape)} and {tuple(y_t.shape)}"
        )
    model = init_(PsiMLP(y_t.shape[1], cfg.hidden, cfg.layers, x_t.shape[1]), generator)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    steps, losses, total, window = [], [], 0.0, 0
    for step in range(1, cfg.steps + 1):
        idx = torch.randint(x_t.shape[0], (cfg.batch_size,), generator=generator)
        loss = torch.mean((model(x_t[idx]) - y_t[idx]) ** 2)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        total += float(loss.detach())
        window += 1
        if step % cfg.log_every == 0 or step == cfg.steps:
            steps.append(step)
            losses.append(total / window)
            total, window = 0.0, 0
    return model, Curve(np.array(steps), np.array(losses))


def tabular_phi(
    cell: np.ndarray, action: np.ndarray, phi_hat: np.ndarray, n_cells: int, n_actions: int = N_ACTIONS
) -> tuple[np.ndarray, np.ndarray]:
    """Tabular phi over (cell, action): the least-squares fit of phi_hat, i.e. its mean per pair.

    cell, action: (T,) of each transition's s_t (Pacman's legal cell) and a_t; phi_hat: (T, n).
    Returns table (n_cells, A, n) float64 and counts (n_cells, A) int64. A pair never visited
    takes its cell's mean over actions, and a cell never visited the mean over all transitions.
    """
    cell = np.asarray(cell, dtype=np.int64)
    action = np.asarray(action, dtype=np.int64)
    phi_hat = np.asarray(phi_hat, dtype=np.float64)
    if cell.shape != action.shape or phi_hat.ndim != 2 or phi_hat.shape[0] != cell.shape[0] or cell.ndim != 1:
        raise ValueError(
            f"cell, action (T,) and phi_hat (T, n) must agree, got {cell.shape}, {action.shape}, {phi_hat.shape}"
        )
    if len(cell) == 0:
        raise ValueError("no transitions to fit phi to")
    if cell.min() < 0 or cell.max() >= n_cells or action.min() < 0 or action.max() >= n_actions:
        raise ValueError(f"cells must lie in [0, {n_cells}) and actions in [0, {n_actions})")
    key = cell * n_actions + action
    n = phi_hat.shape[1]
    sums = np.zeros((n_cells * n_actions, n))
    np.add.at(sums, key, phi_hat)
    counts = np.bincount(key, minlength=n_cells * n_actions)
    sums = sums.reshape(n_cells, n_actions, n)
    counts = counts.reshape(n_cells, n_actions)
    cell_counts = counts.sum(axis=1)
    fallback = np.where(
        cell_counts[:, None] > 0, sums.sum(axis=1) / np.maximum(cell_counts, 1)[:, None], phi_hat.mean(axis=0)[None, :]
    )  # (C, n)
    table = np.where(counts[..., None] > 0, sums / np.maximum(counts, 1)[..., None], fallback[:, None, :])
    return table, counts.astype(np.int64)


def fit_conv_phi(
    observe: Callable[[np.ndarray], torch.Tensor],
    action: np.ndarray,
    target: np.ndarray,
    cfg: RegressConfig,
    generator: torch.Generator,
    device: torch.device,
) -> tuple[ConvPhi, Curve]:
    """Regress a :class:`ConvPhi` onto phi_hat (Algorithm 1, lines 20-21): observe(idx) -> s_t frames,
    action (T,), target (T, n); ``cfg.phi_steps`` Adam steps (``cfg.phi_lr``) on ``cfg.phi_batch_size``."""
    action_t = torch.as_tensor(np.asarray(action, dtype=np.int64))
    y_t = torch.as_tensor(np.asarray(target, dtype=np.float32))
    from uvfa.learn.neural_horde import init_horde_

    model = init_horde_(ConvPhi(y_t.shape[1]), generator).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.phi_lr)
    steps, losses, total, window = [], [], 0.0, 0
    for step in range(1, cfg.phi_steps + 1):
        idx = torch.randint(len(action_t), (cfg.phi_batch_size,), generator=generator)
        x = observe(idx.numpy()).to(device)
        loss = torch.mean((model(x, action_t[idx].to(device)) - y_t[idx].to(device)) ** 2)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        total += float(loss.detach())
        window += 1
        if step % cfg.log_every == 0 or step == cfg.phi_steps:
            steps.append(step)
            losses.append(total / window)
            total, window = 0.0, 0
    return model, Curve(np.array(steps), np.array(losses))


@torch.no_grad()
def conv_phi_table(model: ConvPhi, observations: np.ndarray, device: torch.device, chunk: int = 256) -> np.ndarray:
    """(N, A, n) float64: phi(s, a) of a conv phi at N observations (N, 4, 84, 84) uint8 (e.g. restarts at every legal cell)."""
    out = [
        model.all_actions(torch.as_tensor(observations[i : i + chunk]).to(device)).cpu().double().numpy()
        for i in range(0, len(observations), chunk)
    ]
    return np.concatenate(out) if out else np.zeros((0, model.n_actions, model.rank))


# ---------------------------------------------------------------------------------------------
# Value maps
# ---------------------------------------------------------------------------------------------


def uvfa_q(phi_table: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Q(c, a, g) = phi(c, a) . psi(g): phi_table (C, A, n), psi (G, n) -> (G, C, A) (section 3, h = dot)."""
    return np.einsum("can,gn->gca", phi_table, psi)


def uvfa_maps(phi_table: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Value maps V(c, g) = max_a Q(c, a, g) of the UVFA: (G, C) (Fig. 10)."""
    return uvfa_q(phi_table, psi).max(axis=2)


def demon_q_cells(model: nn.Module, observations: np.ndarray, device: torch.device, chunk: int = 256) -> np.ndarray:
    """Every demon's action values Q_g(o_c, a) at N observations (N, 4, 84, 84) uint8: (G, N, A) float64."""
    table = torch.as_tensor(observations)
    q = demon_values(model, lambda idx: table[torch.as_tensor(idx)], np.arange(len(observations)), chunk=chunk)
    return q.transpose(1, 0, 2).astype(np.float64)


def demon_maps(model: nn.Module, observations: np.ndarray, device: torch.device, chunk: int = 256) -> np.ndarray:
    """Value maps max_a Q_g(o_c, a) of every demon at N observations (N, 4, 84, 84) uint8: (G, N) float64."""
    return demon_q_cells(model, observations, device, chunk).max(axis=2)


def span_q(q_train: np.ndarray, q_target: np.ndarray) -> np.ndarray:
    """Each target table q_target[k] (C, A) replaced by its least-squares fit sum_i w_ki q_train[i] from the training
    demons' tables q_train (G, C, A): (K, C, A).

    The state half of the UVFA is the factorisation of the training demons' values (section 4.1, phi_hat = U_n
    sqrt(S_n)), so for any psi(g) the UVFA's Q(c, a, g) = phi(c, a) . psi(g) lies in the span of the G training
    demons' Q tables, at every rank n <= G. This is the best such Q for g in squared error over the (cell, action)
    entries: what the UVFA could reach with a perfect psi, its ceiling on this Horde.
    """
    q_train, q_target = np.asarray(q_train, dtype=np.float64), np.asarray(q_target, dtype=np.float64)
    if q_train.ndim != 3 or q_target.ndim != 3 or q_train.shape[1:] != q_target.shape[1:]:
        raise ValueError(
            f"q_train (G, C, A) and q_target (K, C, A) must share (C, A), got {q_train.shape} and {q_target.shape}"
        )
    basis = q_train.reshape(len(q_train), -1).T  # (C * A, G)
    w = np.linalg.lstsq(basis, q_target.reshape(len(q_target), -1).T, rcond=None)[0]  # (G, K)
    return (basis @ w).T.reshape(q_target.shape)


def goal_blind_psi(psi_train: np.ndarray) -> np.ndarray:
    """A psi that knows nothing of the goal: every pellet gets the training pellets' mean embedding, (G, n) -> (n,).

    The floor of what the embedding adds, as :func:`uvfa.core.metrics.split_floors`'s goal-blind psi (which gives
    every goal the training goals' mean values): phi(c, a) . mean_g psi(g) is the mean over the training pellets of
    the UVFA's Q(c, a, g) (section 3, h = dot is linear in psi), one Q table for every goal.
    """
    psi_train = np.asarray(psi_train, dtype=np.float64)
    if psi_train.ndim != 2 or psi_train.shape[0] < 1:
        raise ValueError(f"psi_train must be (G, n) with G >= 1 training pellets, got {psi_train.shape}")
    return psi_train.mean(axis=0)


def map_mse(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean over cells of the squared difference of two (G, C) value maps: (G,)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"maps must be equal (G, C) arrays, got {a.shape} and {b.shape}")
    return ((a - b) ** 2).mean(axis=1)


def map_correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson correlation over cells of two (G, C) value maps, per goal: (G,) (nan where a map is constant)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"maps must be equal (G, C) arrays, got {a.shape} and {b.shape}")
    da, db = a - a.mean(axis=1, keepdims=True), b - b.mean(axis=1, keepdims=True)
    den = np.sqrt((da * da).sum(axis=1) * (db * db).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (da * db).sum(axis=1) / den, np.nan)


def wilson_interval(successes, n, z: float = 1.959963984540054) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial proportion, 95% by default: (low, high), each shaped like successes."""
    k, n = np.asarray(successes, dtype=np.float64), np.asarray(n, dtype=np.float64)
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n):
        raise ValueError("need n >= 1 and 0 <= successes <= n")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def nearest(features: np.ndarray, among: np.ndarray) -> np.ndarray:
    """(G,) index into ``among`` (K, F) of the row nearest (Euclidean) each row of ``features`` (G, F)."""
    d = ((np.asarray(features)[:, None, :] - np.asarray(among)[None, :, :]) ** 2).sum(axis=2)
    return d.argmin(axis=1)


# ---------------------------------------------------------------------------------------------
# Reach rate
# ---------------------------------------------------------------------------------------------

#: policy(obs (4, 84, 84) uint8, info dict, rng) -> action in 0..3
Policy = Callable[[np.ndarray, dict, np.random.Generator], int]


def softmax_sample(q: np.ndarray, tau: float, rng: np.random.Generator) -> int:
    """An action drawn from pi(a) proportional to exp(Q(a) / tau), q: (A,) (supplement A's soft-max policy)."""
    z = (np.asarray(q, dtype=np.float64) - np.max(q)) / tau
    p = np.exp(z)
    c = np.cumsum(p / p.sum())
    return int(min(np.searchsorted(c, rng.random(), side="right"), len(c) - 1))


def random_policy() -> Policy:
    """The uniform random policy over the 4 actions."""
    return lambda obs, info, rng: int(rng.integers(N_ACTIONS))


def table_policy(q_cells: np.ndarray, tau: float) -> Policy:
    """Soft-max of a tabular Q over cells, q_cells (C, A) (the UVFA with tabular phi), at Pacman's ``info['cell']``."""
    q_cells = np.asarray(q_cells, dtype=np.float64)
    return lambda obs, info, rng: softmax_sample(q_cells[int(info["cell"])], tau, rng)


def network_policy(q_fn: Callable[[torch.Tensor], torch.Tensor], tau: float, device: torch.device) -> Policy:
    """Soft-max of q_fn((1, 4, 84, 84) uint8) -> (1, A) at the observation (a demon, or a conv-phi UVFA)."""

    def policy(obs, info, rng):
        with torch.no_grad():
            q = q_fn(torch.as_tensor(obs[None]).to(device))[0].double().cpu().numpy()
        return softmax_sample(q, tau, rng)

    return policy


@dataclass(frozen=True)
class ReachRuns:
    """reached (n,) bool: the pellet was eaten within max_steps; steps (n,) int: steps taken (to the
    pellet when reached); lost (n,) bool: a life was lost first."""

    reached: np.ndarray
    steps: np.ndarray
    lost: np.ndarray

    @property
    def rate(self) -> float:
        return float(self.reached.mean()) if len(self.reached) else float("nan")


def draw_starts(
    env, pellet: int, n: int, rng: np.random.Generator, cells: np.ndarray, max_tries: int = 10000
) -> np.ndarray:
    """(n, 2) start cells (x, y) drawn uniformly from ``cells`` (N, 2) whose restart leaves ``pellet``
    in place (a restart on the pellet would eat it in the restart's NOOP step)."""
    out = []
    for _ in range(max_tries):
        if len(out) == n:
            break
        x, y = (int(v) for v in cells[rng.integers(len(cells))])
        _, info = env.reset(options={"cell": (x, y)})
        if info["pellets"][pellet]:
            out.append((x, y))
    if len(out) < n:
        raise ValueError(f"found only {len(out)} of {n} start cells that leave pellet {pellet} in place")
    return np.array(out, dtype=np.int64).reshape(n, 2)


def reach_runs(
    env, policy: Policy, pellet: int, starts: np.ndarray, max_steps: int, rng: np.random.Generator
) -> ReachRuns:
    """Run ``policy`` from each start (n, 2) until ``pellet`` is eaten, a life is lost, or max_steps pass.

    env: a :class:`uvfa.envs.ms_pacman.MsPacmanEnv` (ghosts active as in the game) or anything with its
    reset(options={'cell'}) / step interface and ``info['pellets']`` (150,) bool. The pellet counts
    as reached on the step its bit clears (supplement C's pseudo-reward), also when a life is lost
    on that step.
    """
    n = len(starts)
    reached = np.zeros(n, dtype=bool)
    lost = np.zeros(n, dtype=bool)
    taken = np.zeros(n, dtype=np.int64)
    for i, (x, y) in enumerate(tqdm(np.asarray(starts), desc="reach", unit="start", disable=None, leave=False)):
        obs, info = env.reset(options={"cell": (int(x), int(y))})
        if not info["pellets"][pellet]:
            raise ValueError(f"start {(int(x), int(y))} eats pellet {pellet} in its restart; use draw_starts")
        for step in range(1, max_steps + 1):
            obs, _, terminated, _, info = env.step(policy(obs, info, rng))
            taken[i] = step
            if not info["pellets"][pellet]:
                reached[i] = True
                break
            if terminated:
                lost[i] = True
                break
    return ReachRuns(reached, taken, lost)


@dataclass(frozen=True)
class ReachJob:
    """One set of reach runs whose policy is data, so that it can play in another process.

    pellet: the goal; starts (n, 2): start cells (x, y); q_cells (C, A): the soft-max policy's Q over the legal
    cells (:func:`table_policy`, temperature ``tau``), or None for the uniform random policy; max_steps; seed: the
    seed sequence of the runs' draws (np.random.default_rng(seed)); ghosts: ``active`` | ``frozen``
    (:class:`uvfa.envs.ms_pacman.MsPacmanEnv`).
    """

    pellet: int
    starts: np.ndarray
    q_cells: np.ndarray | None
    tau: float
    max_steps: int
    seed: tuple[int, ...]
    ghosts: str


@functools.cache
def reach_env(max_steps: int, ghosts: str) -> mp.MsPacmanEnv:
    """The :class:`uvfa.envs.ms_pacman.MsPacmanEnv` of reach runs (episode_length = max_steps), one per process and
    setting (each costs an ALE start-up). Every reset restores the frame-260 state, so sharing it changes no run."""
    return mp.MsPacmanEnv(episode_length=max_steps, ghosts=ghosts)


def run_reach_job(job: ReachJob) -> ReachRuns:
    """:func:`reach_runs` of ``job`` in an env of this process (made once per (max_steps, ghosts))."""
    policy = random_policy() if job.q_cells is None else table_policy(job.q_cells, job.tau)
    env = reach_env(job.max_steps, job.ghosts)
    return reach_runs(env, policy, job.pellet, job.starts, job.max_steps, np.random.default_rng(list(job.seed)))


def run_reach_jobs(jobs: list[ReachJob], workers: int) -> list[ReachRuns]:
    """Every job's runs, in job order, on ``workers`` processes (spawned: each imports the library afresh and
    makes its own emulators); 1 plays them here. The result does not depend on ``workers``."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if workers == 1 or len(jobs) <= 1:
        return [run_reach_job(job) for job in jobs]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(run_reach_job, jobs))


# ---------------------------------------------------------------------------------------------
# Saved models
# ---------------------------------------------------------------------------------------------


def load_horde(path: str | Path, mode: str, n_goals: int, device: torch.device) -> nn.Module:
    """The Horde saved at ``path`` by the horde stage: :func:`make_horde` (mode, n_goals) with its weights."""
    model = make_horde(mode, n_goals)
    try:
        model.load_state_dict(load_state(path))
    except RuntimeError as exc:
        raise InputError(
            f"{path}: does not hold a {mode} Horde of {n_goals} demons ({str(exc).splitlines()[0]})"
        ) from None
    return model.to(device).eval()
