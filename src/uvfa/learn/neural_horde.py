"""A Horde of neural Q-learning demons learned off-policy from a transition history (section 5.1,
Algorithm 1 lines 6-10; supplement C: the DQN demons of Ms Pacman).

Demon g approximates Q_g(s, a) for its goal g. Every update draws B transitions of the history
uniformly with replacement (line 7) and updates *all* G demons on them at once: the Horde learns
in parallel from a shared stream (Sutton et al., 2011), so this replaces line 8's random goal with
every goal. On each drawn transition t, demon g's Q-learning target is

    y_g = r_g + gamma_g max_a' Q_g^target(s_{t+1}, a')

with r_g = R_g(s_t, a_t, s_{t+1}) and gamma_g = gamma_g(s_{t+1}) given as data, (T, G) arrays
(section 4's pseudo-reward and pseudo-discount; :func:`goal_reward_discount` builds them for a
tabular history). Q^target is the model itself, or a frozen copy refreshed every k updates. The
step is a semi-gradient one (no gradient through y) on the Huber or halved squared TD error,
averaged over the batch and the goals. The target, the loss, the target network and the
divergence guard are uvfa.learn.td's, shared with the tabular Horde and direct bootstrapping.

Two model layouts, both mapping observations (B, ...) to Q (B, G, A):

    SharedTorsoHorde  one torso, one linear layer of G * A outputs on top: about one demon's cost
                      on a CPU (PACMAN.md: 9.0 ms per update for 150 demons vs 9.4 ms for one).
    SeparateHorde     one full network per demon, the paper's setting, evaluated with
                      torch.func.vmap over stacked weights (for a GPU: 150 demons cost 1.7 s per
                      update on 2 CPU cores).

Observations never have to be in memory as floats: the trainer asks ``observe(idx)`` and
``observe_next(idx)`` for the batch of s_t and s_{t+1} of the (B,) transition indices idx.

Pure: every draw comes from the torch.Generator passed in (weights with ``generator=`` at
construction, minibatches in :func:`train_neural_horde`); equal seeds give bit-identical weights
on a CPU (on CUDA, only under the caller's torch.use_deterministic_algorithms).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from uvfa.core.errors import ConfigError
from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.core.validate import Config, check_choice, check_finite, check_int, check_seed, is_int, param
from uvfa.learn.td import DivergenceError, DivergenceGuard, TargetNetwork, q_learning_target, td_loss
from uvfa.learn.training import Draw, LearningCurve, Recorder, draw_minibatch

OPTIMISERS = ("adam", "rmsprop", "sgd")
#: The kinds of uvfa.learn.td.td_loss a NeuralHordeConfig may name.
LOSSES = ("huber", "mse")

__all__ = [
    "NeuralHordeConfig",
    "SharedTorsoHorde",
    "SeparateHorde",
    "AtariTorso",
    "mlp_torso",
    "atari_torso",
    "init_horde_",
    "indexed_observer",
    "goal_reward_discount",
    "td_loss",
    "train_neural_horde",
    "demon_values",
    "observation_demons",
    "action_values",
    "DivergenceError",
]


# ---------------------------------------------------------------------------------------------
# Config
# ---------------------------------------------------------------------------------------------


def check_target_update_every(param: str, value: int) -> None:
    """0 (no target network) or a refresh period k >= 1."""
    if not is_int(value) or value < 0:
        raise ConfigError(f"{param}: must be an integer >= 0 (0 = no target network), got {value!r}")


@dataclass(frozen=True)
class NeuralHordeConfig(Config):
    """Settings of :func:`train_neural_horde` (section 5.1; supplement C).

    updates: b2, minibatch updates (>= 1); batch_size: B transitions per update (DQN's 32);
    lr: learning rate (> 0); optimiser: 'adam' (supplement B), 'rmsprop' (DQN's; torch's
    defaults) or 'sgd' (plain, no momentum: for hand-checkable tests); loss: 'huber' (DQN's
    error clipping: 0.5 d^2 for |d| <= 1, |d| - 0.5 beyond) or 'mse' (0.5 d^2, so a step of plain
    SGD on a one-hot tabular demon is Q <- Q + lr d, the tabular update of uvfa.learn.horde);
    target_update_every: 0 = targets from the current model, k > 0 = from a frozen copy
    refreshed after every k-th update; grad_clip: 0 = none, else the max L2 norm of the gradient
    (over all demons together for a shared torso; each demon's own for separate networks); seed: seeds the minibatch generator when none is given.
    The paper states none of these for its demons; the defaults are DQN-like.
    Construction raises a ConfigError naming ``horde.<key>`` for the first value out of range.
    """

    section: ClassVar[str] = "horde"

    updates: int = param(10000, check_int)
    batch_size: int = param(32, check_int)
    lr: float = param(0.001, check_finite)
    optimiser: str = param("adam", check_choice, OPTIMISERS)
    loss: str = param("huber", check_choice, LOSSES)
    target_update_every: int = param(1000, check_target_update_every)
    grad_clip: float = param(0.0, check_finite, inclusive=True, why="0 = no clipping")
    seed: int = param(0, check_seed)


# ---------------------------------------------------------------------------------------------
# Models
# ---------------------------------------------------------------------------------------------


def init_horde_(module: nn.Module, generator: torch.Generator) -> nn.Module:
    """Re-initialise every Linear and Conv layer, in ``module.modules()`` order, as torch's default
    does (weight and bias U(-1/sqrt(fan_in), 1/sqrt(fan_in))), drawing from ``generator``."""
    with torch.no_grad():
        for layer in module.modules():
            if isinstance(layer, (nn.Linear, nn.Conv1d, nn.Conv2d, nn.Conv3d)):
                fan_in = layer.weight[0].numel()
                bound = 1.0 / math.sqrt(fan_in)
                layer.weight.uniform_(-bound, bound, generator=generator)
                if layer.bias is not None:
                    layer.bias.uniform_(-bound, bound, generator=generator)
    return module


def _check_sizes(n_features, n_goals, n_actions) -> None:
    for name, value in (("n_features", n_features), ("n_goals", n_goals), ("n_actions", n_actions)):
        if not is_int(value) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


def _check_generator(generator, what: str) -> None:
    if generator is not None and not isinstance(generator, torch.Generator):
        raise ValueError(f"{what} must be a torch.Generator or None, got {type(generator).__name__}")


class SharedTorsoHorde(nn.Module):
    """G demons sharing one torso: Q(x) = head(torso(x)) reshaped (B, G, A) (section 5.1).

    torso: maps (B, ...) observations to (B, n_features); head: one Linear(n_features, G * A),
    demon g's action values at columns g * A .. g * A + A - 1. With ``generator`` the torso and
    then the head are re-initialised from it (:func:`init_horde_`).
    """

    def __init__(
        self, torso: nn.Module, n_features: int, n_goals: int, n_actions: int, generator: torch.Generator | None = None
    ):
        super().__init__()
        _check_sizes(n_features, n_goals, n_actions)
        _check_generator(generator, "generator")
        self.n_goals, self.n_actions = int(n_goals), int(n_actions)
        self.torso = torso
        self.head = nn.Linear(n_features, n_goals * n_actions)
        if generator is not None:
            init_horde_(self, generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: (B, ...) observations. Returns Q: (B, G, A)."""
        return self.head(self.torso(x)).view(-1, self.n_goals, self.n_actions)


class SeparateHorde(nn.Module):
    """G independent demons, each make_torso() followed by Linear(n_features, A): the paper's
    Horde of separate networks (section 5.1, supplement C), batched with torch.func.vmap.

    The demons' weights are stacked along a leading G axis (torch.func.stack_module_state) and
    registered as parameters named after the demon's own, with '.' written '__'. With
    ``generator`` demon 0, then 1, ... is initialised from it (torso, then head), so for G = 1 the
    weights equal those of a SharedTorsoHorde built from the same seed.
    """

    def __init__(
        self,
        make_torso: Callable[[], nn.Module],
        n_features: int,
        n_goals: int,
        n_actions: int,
        generator: torch.Generator | None = None,
    ):
        super().__init__()
        _check_sizes(n_features, n_goals, n_actions)
        _check_generator(generator, "generator")
        if not callable(make_torso):
            raise ValueError("make_torso must be a callable returning a fresh torso nn.Module")
        self.n_goals, self.n_actions = int(n_goals), int(n_actions)
        demons = [nn.Sequential(make_torso(), nn.Linear(n_features, n_actions)) for _ in range(n_goals)]
        if len({id(p) for d in demons for p in d.parameters()}) != sum(1 for d in demons for _ in d.parameters()):
            raise ValueError("make_torso must build a new module on every call (demons may not share weights)")
        if generator is not None:
            for demon in demons:
                init_horde_(demon, generator)
        params, buffers = torch.func.stack_module_state(demons)
        self._param_names, self._buffer_names = list(params), list(buffers)
        for name, value in params.items():
            self.register_parameter(name.replace(".", "__"), nn.Parameter(value.detach().clone()))
        for name, value in buffers.items():
            self.register_buffer(name.replace(".", "__"), value.clone())
        # A weightless template to call functionally; kept outside the module tree so it is not a
        # submodule (no parameters, not in the state dict).
        object.__setattr__(self, "_template", copy.deepcopy(demons[0]).to("meta"))

    def clip_grad_norm_(self, max_norm: float) -> None:
        """Each demon's gradient (the leading G axis of every parameter) scaled to L2 norm <= max_norm, with
        torch.nn.utils.clip_grad_norm_'s coefficient max_norm / (norm + 1e-6) clamped to 1, demon by demon."""
        grads = [p.grad for p in self.parameters() if p.grad is not None]
        if not grads:
            return
        sq = sum(g.pow(2).flatten(1).sum(1) for g in grads)
        coef = (max_norm / (sq.sqrt() + 1e-6)).clamp(max=1.0)
        for g in grads:
            g.mul_(coef.view(-1, *([1] * (g.dim() - 1))))

    def select(self, block) -> SeparateHorde:
        """A new SeparateHorde of the demons ``block`` ((k,) indices), their weights copied."""
        block = torch.as_tensor(np.asarray(block, dtype=np.int64))
        if block.ndim != 1 or len(block) == 0 or block.min() < 0 or block.max() >= self.n_goals:
            raise ValueError(f"block must be a non-empty (k,) array of demon indices in [0, {self.n_goals})")
        part = copy.deepcopy(self)
        part.n_goals = len(block)
        with torch.no_grad():
            for name, p in self.named_parameters():
                setattr(part, name, nn.Parameter(p[block].clone()))
            for name, b in self.named_buffers():
                setattr(part, name, b[block].clone())
        return part

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: (B, ...) observations. Returns Q: (B, G, A)."""
        params = {n: getattr(self, n.replace(".", "__")) for n in self._param_names}
        buffers = {n: getattr(self, n.replace(".", "__")) for n in self._buffer_names}

        def one(p, b):
            return torch.func.functional_call(self._template, (p, b), (x,))

        return torch.func.vmap(one, in_dims=(0, 0))(params, buffers).transpose(0, 1)  # (G, B, A) -> (B, G, A)


class _Float(nn.Module):
    """uint8 pixels to float32 in [0, 1]; floating input passes unchanged (as float32)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.to(torch.float32).div_(255.0) if x.dtype == torch.uint8 else x.to(torch.float32)


def mlp_torso(n_in: int, hidden: int = 128) -> nn.Sequential:
    """Flatten -> Linear(n_in, hidden) -> ReLU -> Linear(hidden, hidden) -> ReLU, n_features = hidden.

    With a head on top this is supplement B's MLP (two hidden layers of 128 ReLU). Takes
    (B, ...) observations with n_in values each, e.g. LavaWorld's (B, 7, 7, 4) binary pixels;
    bool or integer input is cast to float as is (0/1 pixels stay 0/1).
    """
    if not is_int(n_in) or n_in < 1 or not is_int(hidden) or hidden < 1:
        raise ValueError(f"n_in and hidden must be integers >= 1, got {n_in!r} and {hidden!r}")
    return nn.Sequential(
        _Pixels(), nn.Flatten(), nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()
    )


class _Pixels(nn.Module):
    """Binary pixels (bool / uint8 0-1) to float32 without rescaling."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.to(torch.float32)


class AtariTorso(nn.Module):
    """The DQN torso of supplement C: conv 16 8x8 stride 4, ReLU; conv 32 4x4 stride 2, ReLU;
    fully connected 256, ReLU. Takes (B, 4, 84, 84), uint8 scaled to [0, 1] (float passes as is).
    Returns (B, 256)."""

    n_features = 256

    def __init__(self, frames: int = 4):
        super().__init__()
        self.frames = frames
        self.net = nn.Sequential(
            _Float(),
            nn.Conv2d(frames, 16, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(16, 32, 4, stride=2),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(32 * 9 * 9, 256),
            nn.ReLU(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 4 or tuple(x.shape[1:]) != (self.frames, 84, 84):
            raise ValueError(f"atari_torso takes (B, {self.frames}, 84, 84) frames, got shape {tuple(x.shape)}")
        return self.net(x)


def atari_torso(frames: int = 4) -> AtariTorso:
    """The DQN torso of supplement C / PACMAN.md; n_features = 256."""
    return AtariTorso(frames)


# ---------------------------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------------------------


def indexed_observer(table, index) -> Callable[[np.ndarray], torch.Tensor]:
    """observe(idx) = table[index[idx]]: the observation of transition idx from a table of
    per-state observations. table: (S, ...) array or tensor (e.g. lavaworld.observations, uint8);
    index: (T,) state of each transition (history.state for s_t, history.next_state for s_{t+1})."""
    table_t = torch.as_tensor(np.asarray(table) if not isinstance(table, torch.Tensor) else table)
    index_np = np.asarray(index)
    if index_np.ndim != 1 or not np.issubdtype(index_np.dtype, np.integer):
        raise ValueError(f"index must be a 1-D integer array, got dtype {index_np.dtype} shape {index_np.shape}")
    if len(index_np) and (index_np.min() < 0 or index_np.max() >= table_t.shape[0]):
        raise ValueError(f"index must lie in [0, {table_t.shape[0]}), got range [{index_np.min()}, {index_np.max()}]")
    index_t = torch.from_numpy(index_np.astype(np.int64))

    def observe(idx: np.ndarray) -> torch.Tensor:
        return table_t[index_t[torch.as_tensor(np.asarray(idx, dtype=np.int64))]]

    return observe


def goal_reward_discount(history, goals) -> tuple[np.ndarray, np.ndarray]:
    """Section 4's pseudo-reward and pseudo-discount of every transition for every goal state.

    history: a uvfa.data.experience.History of T transitions; goals: (G,) goal states. Returns
    reward (T, G) float32 = R_g(s_t, a_t, s_{t+1}) and discount (T, G) float32 = gamma_g(s_{t+1})
    (0 where s_{t+1} = g or gamma_ext(s_{t+1}) = 0), as uvfa.learn.horde uses them.
    """
    goals = np.asarray(goals)
    if goals.ndim != 1 or not np.issubdtype(goals.dtype, np.integer):
        raise ValueError(f"goals must be a 1-D integer array of states, got dtype {goals.dtype} shape {goals.shape}")
    nxt = np.asarray(history.next_achieved)[:, None]  # achieved(s_{t+1}): s_{t+1} where goals are states
    reward = pseudo_reward(nxt, goals[None, :], np.asarray(history.state_discount)[:, None])
    discount = pseudo_discount(nxt, goals[None, :], np.asarray(history.discount)[:, None])
    return reward.astype(np.float32), discount.astype(np.float32)


def _check_floats(name: str, value, shape: tuple[int, ...], unit: bool = False) -> np.ndarray:
    arr = value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else value
    if not isinstance(arr, np.ndarray):
        raise ValueError(f"{name} must be a numpy array, got {type(value).__name__}")
    if not np.issubdtype(arr.dtype, np.floating):
        raise ValueError(f"{name} must hold floats (float32), got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(f"{name} must be (T, G) = {shape}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has {int((~np.isfinite(arr)).sum())} NaN or infinite value(s)")
    if unit and arr.size and (arr.min() < 0 or arr.max() > 1):
        raise ValueError(f"{name} must lie in [0, 1] (a discount), got range [{arr.min()}, {arr.max()}]")
    return arr


def _model_dims(model) -> tuple[int, int]:
    if not isinstance(model, (SharedTorsoHorde, SeparateHorde)):
        raise ValueError(f"model must be a SharedTorsoHorde or SeparateHorde, got {type(model).__name__}")
    return model.n_goals, model.n_actions


def _observe_batch(fn, name: str, idx: np.ndarray, device: torch.device) -> torch.Tensor:
    x = fn(idx)
    if not isinstance(x, torch.Tensor):
        raise ValueError(f"{name} must return a torch.Tensor, got {type(x).__name__}")
    if x.ndim < 1 or x.shape[0] != len(idx):
        raise ValueError(f"{name} must return one observation per index: asked {len(idx)}, got shape {tuple(x.shape)}")
    if x.is_complex():
        raise ValueError(f"{name} must return real observations, got dtype {x.dtype}")
    return x.to(device, non_blocking=True)


# ---------------------------------------------------------------------------------------------
# Training
# ---------------------------------------------------------------------------------------------


def _optimiser(name: str, params, lr: float) -> torch.optim.Optimizer:
    # foreach: torch's default on CUDA only; on a CPU it halves Adam's step for the Atari torso.
    cls = {"adam": torch.optim.Adam, "rmsprop": torch.optim.RMSprop, "sgd": torch.optim.SGD}[name]
    return cls(params, lr=lr, foreach=True)


def train_neural_horde(
    model: SharedTorsoHorde | SeparateHorde,
    observe: Callable[[np.ndarray], torch.Tensor],
    observe_next: Callable[[np.ndarray], torch.Tensor],
    action,
    reward,
    discount,
    config: NeuralHordeConfig,
    generator: torch.Generator | None = None,
    eval_fn: Callable[[nn.Module], float | dict] | None = None,
    eval_every: int = 1000,
) -> LearningCurve:
    """Train every demon of ``model`` in place, off-policy, from T transitions (Algorithm 1,
    lines 6-10, all goals per drawn transition; see the module doc).

    observe(idx) / observe_next(idx): (B,) int64 transition indices -> (B, ...) tensor of the
    observations of s_t / s_{t+1} (moved to the model's device); action: (T,) int a_t in [0, A);
    reward: (T, G) float r_g; discount: (T, G) float gamma_g(s_{t+1}) in [0, 1].

    Update i: idx = torch.randint(T, (B,), generator=generator) (default generator seeded with
    config.seed); y (B, G) = reward[idx] + discount[idx] * max_a' Q^target(s_{t+1})[:, :, a']
    under no_grad; loss = mean over (B, G) of td_loss(Q(s_t)[b, g, a_t] - y); one optimiser step
    (after clipping the gradient norm to config.grad_clip if > 0); then, with
    target_update_every = k > 0 and i % k == 0, Q^target <- Q. A SeparateHorde's demons are separate networks:
    each minimises its own loss (the gradient is that of the sum over g of the mean over b) and clips its own
    gradient norm (:meth:`SeparateHorde.clip_grad_norm_`), so no demon's step depends on another's. The curve
    records the mean over (B, G) for both kinds.

    Returns a LearningCurve with a point every ``eval_every`` updates and at the last (``loss``:
    mean minibatch loss since the previous point; eval_fn(model) under no_grad, off the clock).
    Raises DivergenceError (uvfa.learn.td's; ``config`` is this config) at the first update whose
    loss, or whose resulting weights, are non-finite (NaN or inf); the model is then left
    diverged, so the caller should write no model.
    """
    n_goals, n_actions = _model_dims(model)
    if not isinstance(config, NeuralHordeConfig):
        raise ValueError(f"config must be a NeuralHordeConfig, got {type(config).__name__}")
    _check_generator(generator, "generator")
    if generator is not None and generator.device.type != "cpu":
        raise ValueError("generator must be a CPU torch.Generator (draws are moved to the device)")
    if not callable(observe) or not callable(observe_next):
        raise ValueError("observe and observe_next must be callables mapping (B,) indices to a (B, ...) tensor")
    if not is_int(eval_every) or eval_every < 1:
        raise ValueError(f"eval_every must be an integer >= 1, got {eval_every!r}")
    action_np = action.detach().cpu().numpy() if isinstance(action, torch.Tensor) else np.asarray(action)
    if action_np.ndim != 1 or not np.issubdtype(action_np.dtype, np.integer):
        raise ValueError(f"action must be a (T,) integer array, got dtype {action_np.dtype} shape {action_np.shape}")
    n_t = len(action_np)
    if n_t == 0:
        raise ValueError("the history is empty: action has no transitions")
    if action_np.min() < 0 or action_np.max() >= n_actions:
        raise ValueError(f"action must lie in [0, {n_actions}), got range [{action_np.min()}, {action_np.max()}]")
    reward = _check_floats("reward", reward, (n_t, n_goals))
    discount = _check_floats("discount", discount, (n_t, n_goals), unit=True)
    if generator is None:
        generator = torch.Generator().manual_seed(config.seed)

    device = next(model.parameters()).device
    action_t = torch.from_numpy(action_np.astype(np.int64)).to(device)
    b = config.batch_size
    target = TargetNetwork(model, config.target_update_every)
    opt = _optimiser(config.optimiser, model.parameters(), config.lr)
    params = list(model.parameters())
    per_demon = isinstance(model, SeparateHorde)

    record = Recorder(device, eval_fn, model)
    guard = DivergenceGuard("neural horde", config)
    window_loss, window = 0.0, 0
    # a progress bar on stderr only when it is a terminal (disable=None), so logs and tests see none
    for step in tqdm(range(1, config.updates + 1), desc="horde", unit="update", disable=None, mininterval=1.0):
        (idx_t,) = draw_minibatch(generator, Draw(n_t, b))  # line 7
        idx = idx_t.numpy()
        x = _observe_batch(observe, "observe", idx, device)
        x_next = _observe_batch(observe_next, "observe_next", idx, device)
        r = torch.from_numpy(np.asarray(reward[idx], dtype=np.float32)).to(device)
        d = torch.from_numpy(np.asarray(discount[idx], dtype=np.float32)).to(device)
        with torch.no_grad():
            q_next = target.net(x_next)  # (B, G, A)
            if step == 1 and tuple(q_next.shape) != (b, n_goals, n_actions):
                raise ValueError(
                    f"the model must map observe_next's batch to (B, G, A) = {(b, n_goals, n_actions)}, "
                    f"got {tuple(q_next.shape)}"
                )
            y = q_learning_target(q_next, r, d)  # (B, G), line 9
        q = model(x)  # (B, G, A)
        if step == 1 and tuple(q.shape) != (b, n_goals, n_actions):
            raise ValueError(
                f"the model must map observe's batch to (B, G, A) = {(b, n_goals, n_actions)}, got {tuple(q.shape)}"
            )
        a = action_t[idx_t.to(device)]
        q_sa = q.gather(2, a.view(b, 1, 1).expand(b, n_goals, 1)).squeeze(2)  # (B, G)
        td = td_loss(q_sa - y, config.loss)  # (B, G)
        loss = td.mean()
        loss_value = guard.loss(step, loss)
        opt.zero_grad(set_to_none=True)
        if per_demon:
            # separate networks each minimise their own loss and clip their own gradient, as the paper's separate
            # DQNs do: a demon's step does not depend on the other demons (so a Horde split by goal gets the same
            # per-demon weights: uvfa.cluster.horde)
            td.mean(0).sum().backward()
            if config.grad_clip > 0:
                model.clip_grad_norm_(config.grad_clip)
        else:
            loss.backward()
            if config.grad_clip > 0:
                nn.utils.clip_grad_norm_(params, config.grad_clip)
        opt.step()
        guard.params(step, params)
        target.refresh(step)
        window_loss += loss_value
        window += 1
        if step % eval_every == 0 or step == config.updates:
            record.record(step, window_loss / window)
            window_loss, window = 0.0, 0
    return record.curve()


# ---------------------------------------------------------------------------------------------
# Read-out
# ---------------------------------------------------------------------------------------------


@torch.no_grad()
def demon_values(
    model: SharedTorsoHorde | SeparateHorde, observe: Callable[[np.ndarray], torch.Tensor], indices, chunk: int = 1024
) -> np.ndarray:
    """Every demon's action values at the observations of ``indices`` (n,), ``chunk`` at a time,
    without gradient. Returns (n, G, A) float32 (Algorithm 1 lines 12-16 read these, and value maps)."""
    n_goals, n_actions = _model_dims(model)
    if not is_int(chunk) or chunk < 1:
        raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
    indices = np.asarray(indices)
    if indices.ndim != 1 or (len(indices) and not np.issubdtype(indices.dtype, np.integer)):
        raise ValueError(f"indices must be a 1-D integer array, got dtype {indices.dtype} shape {indices.shape}")
    indices = indices.astype(np.int64)
    device = next(model.parameters()).device
    out = np.empty((len(indices), n_goals, n_actions), dtype=np.float32)
    for lo in range(0, len(indices), chunk):
        idx = indices[lo : lo + chunk]
        q = model(_observe_batch(observe, "observe", idx, device))
        if tuple(q.shape) != (len(idx), n_goals, n_actions):
            raise ValueError(
                f"the model must return (B, G, A) = {(len(idx), n_goals, n_actions)}, got {tuple(q.shape)}"
            )
        out[lo : lo + len(idx)] = q.float().cpu().numpy()
    return out


def observation_demons(
    history,
    goals: np.ndarray,
    observations: np.ndarray,
    n_actions: int,
    config: NeuralHordeConfig,
    hidden: int,
    device="cpu",
) -> np.ndarray:
    """The root pipeline's neural Horde: one :class:`SharedTorsoHorde` (an :func:`mlp_torso` of width ``hidden``,
    an A-action head per demon) trained on the history's observations (:func:`train_neural_horde`, weights and
    minibatches from torch.Generator().manual_seed(config.seed)), then read out at every state.

    history: a uvfa.data.experience.History, with its logged observations (pixels) or, where the log holds none (a
    gym world's log holds state indices only), the observations of its states looked up in ``observations``; goals:
    (G,) goal indices; observations: (S, ...) every state's observation (the env's); n_actions: A. Returns Q
    (G, S, A) float64. The demons never see a state index: only R_g and gamma_g come from the log
    (:func:`goal_reward_discount`).
    """
    generator = torch.Generator().manual_seed(config.seed)
    n_in = int(np.prod(observations.shape[1:]))
    model = SharedTorsoHorde(mlp_torso(n_in, hidden), hidden, len(goals), n_actions, generator=generator).to(device)
    if history.observation is not None:
        t = np.arange(len(history))
        observe, observe_next = indexed_observer(history.observation, t), indexed_observer(history.next_observation, t)
    else:  # the env's observation of each logged state: the same inputs a pixel log would hold
        observe = indexed_observer(observations, history.state)
        observe_next = indexed_observer(observations, history.next_state)
    reward, discount = goal_reward_discount(history, goals)
    train_neural_horde(
        model,
        observe,
        observe_next,
        history.action,
        reward,
        discount,
        config,
        generator,
    )
    states = np.arange(len(observations))
    values = demon_values(model, indexed_observer(observations, states), states)
    return values.transpose(1, 0, 2).astype(np.float64)  # (S, G, A) -> (G, S, A)


def action_values(values: np.ndarray, action) -> np.ndarray:
    """The data matrix of Algorithm 1 line 14, M[t, g] = Q_g(s_t, a_t): values (n, G, A) from
    :func:`demon_values`, action (n,) a_t. Returns (n, G)."""
    values = np.asarray(values)
    action = np.asarray(action)
    if values.ndim != 3 or action.shape != (values.shape[0],) or not np.issubdtype(action.dtype, np.integer):
        raise ValueError(
            f"values must be (n, G, A) and action (n,) integers, got {values.shape} and {action.dtype} {action.shape}"
        )
    return np.take_along_axis(values, action[:, None, None].astype(np.int64), axis=2)[:, :, 0]
