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
from stable_baselines3.common.type_aliases import DictReplayBufferSamples

__all__ = ["RELABELLINGS", "DqnConfig", "PseudoDiscountHerReplayBuffer", "dqn_q_table", "train_goal_dqn"]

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
    from torch import nn

    goals = np.arange(view.n_goals) if goals is None else np.asarray(goals, dtype=np.int64)
    q_net = model.policy.q_net
    extractors = q_net.features_extractor.extractors
    layers = q_net.q_net
    if not all(isinstance(e, nn.Flatten) for e in extractors.values()) or not isinstance(layers[0], nn.Linear):
        raise ValueError("dqn_q_table: the Q network must be SB3's MultiInputPolicy MLP over flat observation keys")
    per_state = view.state_observations()
    parts = {**per_state, "desired_goal": view.goal_features(goals)}
    if set(parts) != set(extractors):
        raise ValueError(f"dqn_q_table: the network reads keys {sorted(extractors)}, the view gives {sorted(parts)}")
    first = layers[0]
    with torch.no_grad():
        state_pre = torch.zeros(view.n_states, first.out_features, dtype=first.weight.dtype)
        goal_pre = torch.zeros(len(goals), first.out_features, dtype=first.weight.dtype)
        col = 0
        for key in extractors:  # SB3 concatenates the keys in this order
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
            out.append(layers[1:](pre.reshape(-1, first.out_features)).double().numpy())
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
        policy_kwargs={"net_arch": list(config.hidden), "optimizer_kwargs": {"fused": config.fused_adam}},
        seed=seed,
        device="cpu",
        verbose=0,
        **buffer,
    )
    model.learn(checkpoints[-1], callback=_Checkpoints(checkpoints, on_checkpoint), progress_bar=False)
    return model
