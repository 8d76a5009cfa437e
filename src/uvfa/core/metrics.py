"""Evaluation of a UVFA against ground truth: per-goal MSE and policy quality (section 4, supplement A)."""

from __future__ import annotations

import numpy as np

from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality
from uvfa.core.truth import lookahead_q

#: The UVFA's forms (section 3): V(s, g), acted on through the model's lookahead, or Q(s, a, g).
FORMS = ("V", "Q")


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


def q_of_form(values: np.ndarray, form: str, mdp: TabularMDP, goals: np.ndarray) -> np.ndarray:
    """The action values a policy acts on: ``values`` (G, S, A) itself for form Q; for form V, ``values``
    (G, S) through the model's one-step lookahead (uvfa.core.truth.lookahead_q). Returns (G, S, A)."""
    if form == "Q":
        return np.asarray(values, dtype=np.float64)
    if form == "V":
        return lookahead_q(values, mdp, goals)
    raise ValueError(f"form must be one of {', '.join(FORMS)}, got {form!r}")


def floors(q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, train: np.ndarray, form: str, tau: float) -> dict:
    """Policy quality (G,) per goal of the references drawn beside every learned UVFA's.

    q_star: (G, S, A) Q* of ``goals`` (G,); train: (G,) bool, the goals a learner was given.
    ``random``: the uniform policy, 0 by the definition of policy quality (computed, not assumed).
    ``goal_blind``: a psi that knows nothing about the goal: every goal gets the mean of the training
    goals' values (V* in form V, Q* in form Q).
    ``lookahead_zero`` (form V only): the lookahead with V_hat = 0, i.e. only the one-step pseudo-reward.
    """
    q_star = np.asarray(q_star, dtype=np.float64)
    goals = np.asarray(goals, dtype=np.int64)
    train = np.asarray(train, dtype=bool)
    if q_star.ndim != 3 or q_star.shape[0] != goals.size or train.shape != goals.shape:
        raise ValueError(
            f"q_star must be (G, S, A) with G = len(goals) = len(train), got {q_star.shape}, {goals.shape}, {train.shape}"
        )
    if not train.any():
        raise ValueError("train marks no goal: the goal-blind floor is the mean over the training goals")
    if form not in FORMS:
        raise ValueError(f"form must be one of {', '.join(FORMS)}, got {form!r}")
    values = q_star if form == "Q" else q_star.max(axis=2)
    blind = np.broadcast_to(values[train].mean(axis=0), values.shape)
    out = {
        "random": policy_quality(np.zeros_like(q_star), q_star, mdp, goals, tau),
        "goal_blind": policy_quality(q_of_form(blind, form, mdp, goals), q_star, mdp, goals, tau),
    }
    if form == "V":
        out["lookahead_zero"] = policy_quality(
            q_of_form(np.zeros(values.shape), form, mdp, goals), q_star, mdp, goals, tau
        )
    return out


def split_floors(q_star: np.ndarray, mdp: TabularMDP, splits: dict, train: np.ndarray, form: str, tau: float) -> dict:
    """The floors' mean policy quality on each goal split, as result columns ``floor_<name>_<split>``.

    q_star: (S, S, A) Q* of every goal g = state; splits: split name -> goal indices (e.g. {"train": ..., "test":
    ...}, or {"all": every goal}); train: the goal indices whose mean the goal-blind psi predicts. In form Q the
    ``lookahead_zero`` columns are NaN (there is no lookahead), so every row has the same columns.
    """
    train = np.asarray(train, dtype=np.int64)
    out = {}
    for split, goals in splits.items():
        goals = np.asarray(goals, dtype=np.int64)
        # the goal-blind mean is over the training goals, whichever split is scored
        both = np.concatenate([goals, train])
        is_train = np.zeros(both.size, dtype=bool)
        is_train[goals.size :] = True
        scores = floors(q_star[both], mdp, both, is_train, form, tau)
        for name in ("random", "goal_blind", "lookahead_zero"):
            value = float(np.nanmean(scores[name][: goals.size])) if name in scores else float("nan")
            out[f"floor_{name}_{split}"] = value
    return out
