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

from typing import Any

import numpy as np
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples

__all__ = ["PseudoDiscountHerReplayBuffer", "dqn_q_table"]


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


def dqn_q_table(model, view, goals: np.ndarray | None = None, chunk: int = 4096) -> np.ndarray:
    """(G, S, A) float64: a Stable-Baselines3 DQN's Q(s, a, g) (its ``policy.q_net``) on every (goal, state) pair of
    the goal-env view it learned on (uvfa.envs.goal_env.GoalEnvView.pair_observations), evaluated ``chunk`` rows at
    a time without gradient, for scoring against Q* as the UVFAs are scored."""
    import torch

    table = view.pair_observations(goals)
    n = len(table["observation"])
    out = []
    with torch.no_grad():
        for i in range(0, n, chunk):
            batch = {k: torch.as_tensor(v[i : i + chunk], device=model.device) for k, v in table.items()}
            out.append(model.policy.q_net(batch).cpu().double().numpy())
    return np.concatenate(out).reshape(n // view.n_states, view.n_states, -1)
