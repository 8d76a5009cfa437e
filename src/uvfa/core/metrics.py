"""Evaluation of a UVFA against ground truth: per-goal MSE and policy quality (section 4, supplement A)."""

from __future__ import annotations

import numpy as np

from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality


def per_goal_metrics(q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, tau: float) -> dict:
    """q_hat, q_star: (G, S, A) for ``goals`` (G,). Returns ``mse`` (G,) over all (s, a) and ``policy_quality`` (G,)."""
    return {
        "mse": ((q_hat - q_star) ** 2).mean(axis=(1, 2)),
        "policy_quality": policy_quality(q_hat, q_star, mdp, goals, tau),
    }


def summarise(mse: np.ndarray, quality: np.ndarray, split: np.ndarray) -> dict:
    """Mean MSE and mean policy quality over the goals of each split, e.g. {"train": {...}, "test": {...}}."""
    out = {}
    for name in sorted(set(split.tolist())):
        mask = split == name
        out[name] = {
            "goals": int(mask.sum()),
            "mse": float(mse[mask].mean()),
            "policy_quality": float(np.nanmean(quality[mask])),
        }
    return out
