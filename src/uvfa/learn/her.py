"""Hindsight relabelling (HER, Andrychowicz et al. 2017) whose relabelled transitions end where the paper's
pseudo-discount says: :class:`PseudoDiscountHerReplayBuffer`.

Stable-Baselines3's ``HerReplayBuffer`` relabels a stored transition (s, a, s') with a new desired goal g' and
recomputes its reward with the env's ``compute_reward(achieved(s'), g')``, but keeps the transition's stored
``done`` (``_get_virtual_samples`` reuses ``self.dones``). A relabelled success in mid-episode then bootstraps past
its goal, so its Q target is not the pseudo-return: with the paper's pseudo-reward (sections 2 and 4,
R_g(s, a, s') = 1 iff achieved(s') = g) the episode ends on reaching g, gamma_g(s') = 0, and Q*_g is at most 1.

Here a relabelled transition is terminal exactly where gamma_{g'}(s') = 0: achieved(s') = g' (the relabelled goal
reached) or s' externally terminal (gamma_ext(s') = 0: lava, Minigrid's goal square). The buffer asks the env
itself, through the goal-env API's ``compute_terminated(achieved_goal, desired_goal, info)``
(uvfa.envs.goal_env.GoalEnvView.compute_terminated), with each stored step's ``info["terminal"]`` (the external
termination of s', which the view reports and this buffer keeps beside each transition). Real (not relabelled)
transitions keep their stored ``done``: with the episode's own goal it is already gamma_g(s') = 0.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from stable_baselines3 import DQN, HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import DictReplayBufferSamples

__all__ = [
    "RELABELLINGS",
    "DqnConfig",
    "LookupFirstLayer",
    "PseudoDiscountHerReplayBuffer",
    "dqn_policy_kwargs",
    "dqn_q_table",
    "onehot_keys",
    "train_goal_dqn",
]

#: how a goal-conditioned DQN's replay relabels: ``pseudo_discount`` (HER, relabelled transitions terminal where
#: gamma_g'(s') = 0: :class:`PseudoDiscountHerReplayBuffer`), ``stock`` (SB3's ``HerReplayBuffer`` as shipped, the
#: stored done kept), ``none`` (no relabelling: SB3's dict replay buffer)
RELABELLINGS = ("pseudo_discount", "stock", "none")


class PseudoDiscountHerReplayBuffer(HerReplayBuffer):
    """SB3's ``HerReplayBuffer`` (same arguments: ``n_sampled_goal``, ``goal_selection_strategy``, ...) with each
    relabelled transition's ``done`` set to the env's ``compute_terminated(achieved(s'), g', {"terminal": ...})``
    (the module docstring). The env (the VecEnv SB3 passes) must implement ``compute_terminated`` and report
    ``info["terminal"]`` on every step, as uvfa.envs.goal_env.GoalEnvView does; observations must not be
    normalised (goals are compared as they are)."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        #: (buffer_size, n_envs) bool: s' of each stored transition is externally terminal (its info["terminal"])
        self.terminals = np.zeros((self.buffer_size, self.n_envs), dtype=bool)

    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        missing = [i for i, info in enumerate(infos) if "terminal" not in info]
        if missing:
            raise ValueError(
                f"PseudoDiscountHerReplayBuffer: the step's info of env {missing[0]} lacks 'terminal' (the external "
                "termination of s'); use an env that reports it, such as uvfa.envs.goal_env.GoalEnvView"
            )
        self.terminals[self.pos] = [bool(info["terminal"]) for info in infos]  # the slot super().add fills
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_virtual_samples(
        self, batch_indices: np.ndarray, env_indices: np.ndarray, env=None
    ) -> DictReplayBufferSamples:
        if env is not None:
            raise ValueError(
                "PseudoDiscountHerReplayBuffer: normalised observations cannot be compared as goals; use no VecNormalize"
            )
        samples = super()._get_virtual_samples(batch_indices, env_indices, env)
        achieved = samples.next_observations["achieved_goal"].cpu().numpy()
        desired = samples.observations["desired_goal"].cpu().numpy()  # the relabelled goal g'
        info = {"terminal": self.terminals[batch_indices, env_indices]}
        done = self.env.env_method("compute_terminated", achieved, desired, info, indices=[0])[0]
        return samples._replace(dones=self.to_torch(np.asarray(done, dtype=np.float32).reshape(-1, 1)))


class LookupFirstLayer(BaseFeaturesExtractor):
    """The first layer of SB3's ``MultiInputPolicy`` MLP and its activation, act(W [x_1; ...; x_K] + b) over the
    observation's keys concatenated in the Dict space's order (as SB3's ``CombinedExtractor`` then ``Linear``), with
    the columns of each key in ``onehot_keys`` read by lookup: a one-hot x_k with its 1 at i gives W_k x_k = W_k[:, i]
    exactly, so the product over its columns is a gather and, backwards, an index-add, not a (B x F) @ (F x H)
    matrix product. The same function and the same gradients, to float32 rounding (the sum over keys is associated
    otherwise). The Q network is then this module, then ``net_arch[1:]`` and the output layer (SB3's
    ``create_mlp``); its weights are drawn in the same order as the straightforward network's, so the two start
    from the same bits. A one-hot key whose batch has a row that is not one-hot (a single 1, zeros elsewhere) is
    refused. ``hidden``: the layer's width (``net_arch[0]``)."""

    def __init__(self, observation_space, hidden: int, onehot_keys: Sequence[str] = (), activation_fn=None):
        import torch
        from torch import nn

        super().__init__(observation_space, features_dim=int(hidden))
        widths = {key: get_flattened_obs_dim(space) for key, space in observation_space.spaces.items()}
        unknown = sorted(set(onehot_keys) - set(widths))
        if unknown:
            raise ValueError(f"LookupFirstLayer: onehot_keys {unknown} are not keys of the observation {list(widths)}")
        #: the observation's keys in the concatenation's order, and each key's first column
        self.keys = tuple(widths)
        self.starts = dict(zip(self.keys, np.cumsum([0, *widths.values()])[:-1].tolist()))
        self.onehot = tuple(k for k in self.keys if k in set(onehot_keys))
        self.dense = tuple(k for k in self.keys if k not in set(onehot_keys))
        dense_cols = [c for key in self.dense for c in range(self.starts[key], self.starts[key] + widths[key])]
        self.register_buffer("dense_cols", torch.tensor(dense_cols, dtype=torch.int64), persistent=False)
        self.linear = nn.Linear(sum(widths.values()), int(hidden))
        self.activation = (nn.ReLU if activation_fn is None else activation_fn)()

    def forward(self, observations):
        import torch

        weight = self.linear.weight  # (H, F)
        if self.dense:
            x = torch.cat([observations[key].flatten(1) for key in self.dense], dim=1)
            pre = torch.nn.functional.linear(x, weight.index_select(1, self.dense_cols), self.linear.bias)
        else:
            pre = self.linear.bias
        for key in self.onehot:
            x = observations[key].flatten(1)
            rows, index = x.nonzero(as_tuple=True)  # row-major: one (row, column) per nonzero entry
            # one-hot: exactly one nonzero entry in every row, and it is 1
            if len(rows) != len(x) or not bool(((rows == torch.arange(len(x))) & (x[rows, index] == 1)).all()):
                raise ValueError(f"LookupFirstLayer: observation key {key!r} has a row that is not one-hot")
            pre = pre + weight.index_select(1, index + self.starts[key]).T
        return self.activation(pre)


def onehot_keys(view) -> tuple[str, ...]:
    """The observation keys of a goal-env view (uvfa.envs.goal_env.GoalEnvView) whose every value is one-hot (a
    single 1, zeros elsewhere): ``observation`` with one-hot state features, the two goal keys with one-hot goal
    features."""

    def onehot(table: np.ndarray) -> bool:
        return bool(table.size) and bool(np.isin(table, (0, 1)).all()) and bool((table.sum(axis=1) == 1).all())

    keys = [key for key, table in view.state_observations().items() if onehot(table)]
    if onehot(np.asarray(view.goal_features(np.arange(view.n_goals)))):
        keys.append("desired_goal")
    return tuple(sorted(keys))


def _split_first_layer(q_net):
    """(first Linear, the observation keys in its columns' order, the rest of the network as a callable on the first
    layer's pre-activation) of SB3's MultiInputPolicy MLP, stock (Flatten extractors, then Linear, ...) or with
    :class:`LookupFirstLayer`; a ValueError otherwise."""
    from torch import nn

    extractor, layers = q_net.features_extractor, q_net.q_net
    if isinstance(extractor, LookupFirstLayer):
        rest = nn.Sequential(extractor.activation, *layers)
        return extractor.linear, extractor.keys, rest
    extractors = getattr(extractor, "extractors", {})
    if (
        not extractors
        or not all(isinstance(e, nn.Flatten) for e in extractors.values())
        or not len(layers)
        or not isinstance(layers[0], nn.Linear)
    ):
        raise ValueError("dqn_q_table: the Q network must be SB3's MultiInputPolicy MLP over flat observation keys")
    return layers[0], tuple(extractors), layers[1:]


def dqn_q_table(model, view, goals: np.ndarray | None = None, chunk: int = 1 << 20) -> np.ndarray:
    """(G, S, A) float64: a Stable-Baselines3 DQN's Q(s, a, g) (its ``policy.q_net``) on every (goal, state) pair of
    the goal-env view it learned on (uvfa.envs.goal_env.GoalEnvView), without gradient, for scoring against Q* as
    the UVFAs are scored. ``goals`` (G,): default every goal.

    The Q network is SB3's ``MultiInputPolicy`` MLP: the flattened keys of the observation concatenated, then
    Linear, activation, ..., Linear. Its first layer is linear in the concatenation, W [o; a; d] + b =
    W_o o + W_a a + W_d d + b, where the observation o and the achieved goal a depend on the state alone and the
    desired goal d on the goal alone (GoalEnvView.state_observations, goal_features). So the first layer is applied
    to the S states and the G goals once each and summed for each pair, and the rest of the network runs on the
    G * S sums, a block of goals at a time (about ``chunk`` pair x hidden-unit values a block). The same function as
    ``q_net`` on each pair's observation (GoalEnvView.pair_observations), to float32 rounding (the sum is
    associated otherwise), without building the pairs' inputs: on Minigrid's FourRooms with one-hot states these
    are 270,400 x 1,044, and reading Q through them was most of a baselines cell's scoring
    (benchmarks/baselines.py times both reads)."""
    import torch

    goals = np.arange(view.n_goals) if goals is None else np.asarray(goals, dtype=np.int64)
    first, keys, rest = _split_first_layer(model.policy.q_net)
    per_state = view.state_observations()
    parts = {**per_state, "desired_goal": view.goal_features(goals)}
    if set(parts) != set(keys):
        raise ValueError(f"dqn_q_table: the network reads keys {sorted(keys)}, the view gives {sorted(parts)}")
    with torch.no_grad():
        state_pre = torch.zeros(view.n_states, first.out_features, dtype=first.weight.dtype)
        goal_pre = torch.zeros(len(goals), first.out_features, dtype=first.weight.dtype)
        col = 0
        for key in keys:  # SB3 concatenates the keys in this order
            x = torch.as_tensor(parts[key], dtype=first.weight.dtype)
            w = first.weight[:, col : col + x.shape[1]]
            col += x.shape[1]
            if key == "desired_goal":
                goal_pre += x @ w.T
            else:
                state_pre += x @ w.T
        if col != first.in_features:
            raise ValueError(f"dqn_q_table: the first layer reads {first.in_features} features, the view gives {col}")
        state_pre += first.bias
        per_block = max(1, chunk // (view.n_states * first.out_features))
        out = []
        for lo in range(0, len(goals), per_block):
            pre = goal_pre[lo : lo + per_block, None, :] + state_pre[None, :, :]  # (block, S, H)
            out.append(rest(pre.reshape(-1, first.out_features)).double().numpy())
    return np.concatenate(out).reshape(len(goals), view.n_states, -1)


@dataclass(frozen=True)
class DqnConfig:
    """The hyperparameters of a goal-conditioned Stable-Baselines3 ``DQN`` (:func:`train_goal_dqn`), named as
    ``DQN`` names them; ``hidden`` is the Q network's hidden layer widths (``policy_kwargs["net_arch"]``),
    ``n_sampled_goal`` HER's relabelled goals per real transition (strategy ``future``)."""

    learning_rate: float = 1e-3
    buffer_size: int = 100_000
    learning_starts: int = 1000
    batch_size: int = 64
    train_freq: int = 4
    target_update_interval: int = 1000
    exploration_fraction: float = 0.2
    exploration_final_eps: float = 0.05
    hidden: tuple[int, ...] = (128,)
    n_sampled_goal: int = 4
    #: Adam as one fused kernel per parameter (``torch.optim.Adam(fused=True)``) rather than SB3's default
    #: per-operation loop: the same update rule, rounded otherwise, and a few per cent faster
    #: (benchmarks/baselines.py measures both, side by side)
    fused_adam: bool = True
    #: the first layer reads the view's one-hot keys (:func:`onehot_keys`) by column lookup,
    #: :class:`LookupFirstLayer`, rather than as a product with the whole one-hot vector: the same network, weights
    #: drawn alike, rounded otherwise; no effect with no hidden layer or no one-hot key (benchmarks/baselines.py
    #: measures both, side by side)
    lookup_first_layer: bool = True


class _Checkpoints(BaseCallback):
    """Calls ``on_checkpoint(model, step, seconds)`` when the step count reaches each checkpoint; ``seconds`` is the
    wall time of learning so far, the time spent in ``on_checkpoint`` itself left out."""

    def __init__(self, checkpoints: Sequence[int], on_checkpoint: Callable[[Any, int, float], None]):
        super().__init__()
        self.pending = sorted(int(c) for c in checkpoints)
        self.on_checkpoint = on_checkpoint
        self.start = time.perf_counter()
        self.scoring = 0.0

    def _on_step(self) -> bool:
        while self.pending and self.num_timesteps >= self.pending[0]:
            step = self.pending.pop(0)
            t0 = time.perf_counter()
            self.on_checkpoint(self.model, step, t0 - self.start - self.scoring)
            self.scoring += time.perf_counter() - t0
        return True


def dqn_policy_kwargs(view, config: DqnConfig) -> dict:
    """SB3's ``policy_kwargs`` of the Q network ``config`` describes on ``view``'s observations: with
    ``config.lookup_first_layer``, a hidden layer and a one-hot key (:func:`onehot_keys`), the first hidden layer is
    :class:`LookupFirstLayer`, else SB3's stock MLP."""
    kwargs = {"net_arch": list(config.hidden), "optimizer_kwargs": {"fused": config.fused_adam}}
    keys = onehot_keys(view) if config.lookup_first_layer and config.hidden else ()
    if keys:  # the first hidden layer moves into the extractor; create_mlp builds the rest
        kwargs["net_arch"] = list(config.hidden[1:])
        kwargs["features_extractor_class"] = LookupFirstLayer
        kwargs["features_extractor_kwargs"] = {"hidden": config.hidden[0], "onehot_keys": keys}
    return kwargs


def train_goal_dqn(
    view,
    config: DqnConfig,
    relabelling: str,
    gamma: float,
    seed: int,
    checkpoints: Sequence[int],
    on_checkpoint: Callable[[Any, int, float], None],
) -> DQN:
    """A Stable-Baselines3 ``DQN`` (``MultiInputPolicy``, on the CPU) over (observation, achieved, desired goal)
    of a goal-env view (uvfa.envs.goal_env.GoalEnvView), collecting its own experience for max(checkpoints)
    environment steps and handed to ``on_checkpoint(model, step, seconds)`` on reaching each checkpoint (one run
    scored along its learning curve). ``relabelling``: one of :data:`RELABELLINGS`; HER samples ``future`` goals.
    ``seed`` seeds SB3 (its torch, numpy and env draws); ``gamma`` is the discount of the DQN's targets (the
    world's gamma, so that Q estimates the pseudo-return)."""
    if relabelling not in RELABELLINGS:
        raise ValueError(f"relabelling must be one of {', '.join(RELABELLINGS)}, got {relabelling!r}")
    checkpoints = sorted(int(c) for c in checkpoints)
    if not checkpoints or checkpoints[0] < 1:
        raise ValueError(f"checkpoints must list step counts >= 1, got {checkpoints}")
    her = {
        "pseudo_discount": PseudoDiscountHerReplayBuffer,
        "stock": HerReplayBuffer,
        "none": None,
    }[relabelling]
    buffer = (
        {}
        if her is None
        else {
            "replay_buffer_class": her,
            "replay_buffer_kwargs": {"n_sampled_goal": config.n_sampled_goal, "goal_selection_strategy": "future"},
        }
    )
    model = DQN(
        "MultiInputPolicy",
        view,
        learning_rate=config.learning_rate,
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        gamma=gamma,
        train_freq=config.train_freq,
        gradient_steps=1,  # one update every train_freq steps (SB3's default)
        target_update_interval=config.target_update_interval,
        exploration_fraction=config.exploration_fraction,
        exploration_final_eps=config.exploration_final_eps,
        policy_kwargs=dqn_policy_kwargs(view, config),
        seed=seed,
        device="cpu",
        verbose=0,
        **buffer,
    )
    model.learn(checkpoints[-1], callback=_Checkpoints(checkpoints, on_checkpoint), progress_bar=False)
    return model
