"""The Ms Pacman learners (section 5.2, supplement C): the Horde of pellet demons, the value matrix it seeds, and
the regression of the UVFA's two streams onto the factorisation's embeddings.

- Horde (Algorithm 1, lines 6-10): one demon per pellet, trained off-policy from the behaviour policy's log with the
  pseudo-rewards and pseudo-discounts of supplement C (:func:`pellet_targets`): DQN demons on the frames of a
  :class:`uvfa.data.replay.Replay` (:func:`train_demons`, by :func:`uvfa.learn.neural_horde.train_neural_horde`; a
  shared conv torso with a 4-action head per demon on a CPU, our departure from the paper for cost, or separate
  networks, ``mode: separate``, the paper's, for a GPU: :func:`make_horde`), or Q tables over Pacman's legal cell
  (:func:`train_tabular_demons`, by :func:`uvfa.learn.horde.train_horde_given`). Split by pellet over Ray tasks:
  :func:`uvfa.cluster.horde.train_tabular_demons_sharded` and :func:`uvfa.cluster.horde.train_demons_sharded`.
- matrix (lines 11-16): M[t, g] = Q_g(s_t, a_t) of network demons (:func:`demon_matrix`; of tables,
  :func:`uvfa.core.matrix.value_matrix`).
- regress (lines 18-24): psi, an MLP of 4 hidden layers of 100 ReLU on the pellet's normalised (x, y)
  (:func:`fit_psi`, :class:`uvfa.models.pacman.PsiMLP`); phi tabular over (Pacman's maze cell, action)
  (:func:`tabular_phi`, the paper's state half is tabular) or a conv net over the frames (:func:`fit_conv_phi`,
  :func:`conv_phi`).

Every curve is a :class:`uvfa.learn.training.LearningCurve`. The configs are those of :mod:`uvfa.learn.pacman_config`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from uvfa.core.errors import ConfigError, InputError
from uvfa.data.replay import Replay
from uvfa.envs import ms_pacman as mp
from uvfa.learn.horde import train_horde_given
from uvfa.learn.neural_horde import (
    AtariTorso,
    SeparateHorde,
    SharedTorsoHorde,
    action_values,
    atari_torso,
    demon_values,
    init_horde_,
    train_neural_horde,
)
from uvfa.learn.pacman_config import MODES, HordeConfig, RegressConfig
from uvfa.learn.training import Draw, LearningCurve, Recorder, draw_minibatch
from uvfa.models.networks import init_
from uvfa.models.pacman import ConvPhi, PsiMLP
from uvfa.models.state import load_state

__all__ = [
    "fit_minibatches",
    "N_ACTIONS",
    "TABULAR_POINTS",
    "conv_phi",
    "conv_phi_table",
    "demon_matrix",
    "fit_conv_phi",
    "fit_psi",
    "load_horde",
    "load_tabular_horde",
    "make_horde",
    "pellet_eats",
    "pellet_targets",
    "tabular_curve",
    "tabular_demon_sums",
    "tabular_phi",
    "train_demons",
    "train_tabular_demons",
]

N_ACTIONS = len(mp.ACTIONS)

#: points on the learning curve of the tabular demons (one per 1% of the updates)
TABULAR_POINTS = 100


# ---------------------------------------------------------------------------------------------
# Pellets as goals
# ---------------------------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------------------------
# Tabular demons
# ---------------------------------------------------------------------------------------------


def train_tabular_demons(steps, pellets: np.ndarray, cfg: HordeConfig, seed: int) -> tuple[np.ndarray, LearningCurve]:
    """One tabular Q-learning demon per pellet over (Pacman's legal cell, action), off-policy from the log.

    Algorithm 1, lines 6-10, with :func:`uvfa.learn.horde.train_horde_given`: ``cfg.tabular_updates`` transitions
    drawn uniformly (np.random.default_rng(seed)), each updating every demon whose pellet is present in s_t, toward
    r_g + gamma_g(s_{t+1}) max_a' Q_g(c_{t+1}, a') with supplement C's pseudo-reward and pseudo-discount
    (:func:`pellet_targets`; gamma_ext = ``cfg.gamma``, a lost life terminal), step size ``cfg.tabular_lr``. The
    state is the cell alone (ghosts, fruit and the other pellets are not in it), so Q_g is the value of the cell
    averaged over what the log's ghosts did there. steps: a :class:`uvfa.data.pacman_log.Steps` (frames not
    needed). Returns Q (G, C, 4) float64 over the C legal cells, and its curve (mean squared TD error of the
    updates in each 1% of the draws; :func:`tabular_curve`).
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


def _tabular_chunk(updates: int) -> int:
    return max(1, -(-updates // TABULAR_POINTS))


def tabular_curve(sq: np.ndarray, made: np.ndarray, updates: int) -> LearningCurve:
    """The curve of :func:`train_tabular_demons` from its sums: mean squared TD error per 1% of ``updates`` draws.

    ``seconds`` is NaN at every point: the compiled loop runs the draws in one call and keeps no clock per point.
    """
    sq, made = np.asarray(sq, dtype=np.float64), np.asarray(made)
    ends = np.minimum(np.arange(1, len(sq) + 1) * _tabular_chunk(updates), updates)
    return LearningCurve(step=ends.astype(np.int64), seconds=np.full(len(sq), np.nan), loss=sq / np.maximum(made, 1))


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
# DQN demons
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
    of a separate Horde (:func:`uvfa.cluster.horde.train_demons_sharded`): the whole Horde is initialised, then only
    these demons are kept and trained, so their weights and the generator's state after the initialisation (hence
    the minibatches) are the whole Horde's.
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


def demon_matrix(
    model: nn.Module, observe: Callable[[np.ndarray], torch.Tensor], action: np.ndarray, chunk: int = 512
) -> np.ndarray:
    """M[t, g] = Q_g(s_t, a_t), (T, G) float32, of network demons for the T steps of ``action`` (T,) (Algorithm 1,
    lines 11-16): :func:`uvfa.learn.neural_horde.action_values` of their :func:`~uvfa.learn.neural_horde.demon_values`.

    observe(idx) gives s_t's observations; evaluated ``chunk`` steps at a time without gradient.
    """
    action = np.asarray(action, dtype=np.int64)
    if action.ndim != 1:
        raise ValueError(f"action must be (T,), got shape {action.shape}")
    return action_values(demon_values(model, observe, np.arange(len(action)), chunk=chunk), action)  # (T, G)


# ---------------------------------------------------------------------------------------------
# Regression: psi over pellet positions, phi over cells or frames
# ---------------------------------------------------------------------------------------------


def fit_minibatches(
    model: nn.Module,
    loss_of: Callable[[torch.Tensor], torch.Tensor],
    n: int,
    steps: int,
    batch_size: int,
    lr: float,
    log_every: int,
    generator: torch.Generator,
    device: torch.device,
) -> LearningCurve:
    """The regressions' one loop: ``steps`` Adam steps (``lr``) of ``loss_of(idx)`` on minibatches of ``batch_size``
    row indices into range(``n``), drawn uniformly with replacement from ``generator``
    (uvfa.learn.training.draw_minibatch); the curve's loss is the mean minibatch loss over each ``log_every`` steps
    (and the last)."""
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    recorder = Recorder(device, None, model)
    total, window = 0.0, 0
    for step in range(1, steps + 1):
        (idx,) = draw_minibatch(generator, Draw(n, batch_size))
        loss = loss_of(idx)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        total += float(loss.detach())
        window += 1
        if step % log_every == 0 or step == steps:
            recorder.record(step, total / window)
            total, window = 0.0, 0
    return recorder.curve()


def fit_psi(
    x: np.ndarray, target: np.ndarray, cfg: RegressConfig, generator: torch.Generator
) -> tuple[PsiMLP, LearningCurve]:
    """Regress psi onto psi_hat (Algorithm 1, lines 22-23): x (G, 2) pellet features, target (G, n).

    ``cfg.steps`` Adam steps (lr ``cfg.lr``) on minibatches of ``cfg.batch_size`` pellets drawn
    uniformly with replacement from ``generator``; the MSE loss. Weights initialised from ``generator``.
    The curve's loss is the mean minibatch MSE over each ``cfg.log_every`` steps.
    """
    x_t = torch.as_tensor(np.asarray(x, dtype=np.float32))
    y_t = torch.as_tensor(np.asarray(target, dtype=np.float32))
    if x_t.ndim != 2 or y_t.ndim != 2 or x_t.shape[0] != y_t.shape[0]:
        raise ValueError(
            f"x (G, F) and target (G, n) must have the same rows, got {tuple(x_t.shape)} and {tuple(y_t.shape)}"
        )
    model = init_(PsiMLP(y_t.shape[1], cfg.hidden, cfg.layers, x_t.shape[1]), generator)
    curve = fit_minibatches(
        model,
        lambda idx: torch.mean((model(x_t[idx]) - y_t[idx]) ** 2),
        x_t.shape[0],
        cfg.steps,
        cfg.batch_size,
        cfg.lr,
        cfg.log_every,
        generator,
        torch.device("cpu"),
    )
    return model, curve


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


def conv_phi(rank: int) -> ConvPhi:
    """The Ms Pacman conv phi: a :class:`uvfa.models.pacman.ConvPhi` over the DQN torso
    (:func:`uvfa.learn.neural_horde.atari_torso`, (B, 4, 84, 84) uint8 frames) with n = ``rank`` columns per action."""
    return ConvPhi(atari_torso(), AtariTorso.n_features, rank, N_ACTIONS)


def fit_conv_phi(
    observe: Callable[[np.ndarray], torch.Tensor],
    action: np.ndarray,
    target: np.ndarray,
    cfg: RegressConfig,
    generator: torch.Generator,
    device: torch.device,
) -> tuple[ConvPhi, LearningCurve]:
    """Regress a :func:`conv_phi` onto phi_hat (Algorithm 1, lines 20-21): observe(idx) -> s_t frames,
    action (T,), target (T, n); ``cfg.phi_steps`` Adam steps (``cfg.phi_lr``) on ``cfg.phi_batch_size``.
    Weights initialised from ``generator`` (:func:`uvfa.learn.neural_horde.init_horde_`)."""
    action_t = torch.as_tensor(np.asarray(action, dtype=np.int64))
    y_t = torch.as_tensor(np.asarray(target, dtype=np.float32))
    model = init_horde_(conv_phi(y_t.shape[1]), generator).to(device)

    def loss_of(idx: torch.Tensor) -> torch.Tensor:
        x = observe(idx.numpy()).to(device)
        return torch.mean((model(x, action_t[idx].to(device)) - y_t[idx].to(device)) ** 2)

    curve = fit_minibatches(
        model, loss_of, len(action_t), cfg.phi_steps, cfg.phi_batch_size, cfg.phi_lr, cfg.log_every, generator, device
    )
    return model, curve


@torch.no_grad()
def conv_phi_table(model: ConvPhi, observations: np.ndarray, device: torch.device, chunk: int = 256) -> np.ndarray:
    """(N, A, n) float64: phi(s, a) of a conv phi at N observations (N, 4, 84, 84) uint8 (e.g. restarts at every legal cell)."""
    out = [
        model.all_actions(torch.as_tensor(observations[i : i + chunk]).to(device)).cpu().double().numpy()
        for i in range(0, len(observations), chunk)
    ]
    return np.concatenate(out) if out else np.zeros((0, model.n_actions, model.rank))
