"""Evaluation of a UVFA against ground truth: per-goal MSE and policy quality (section 4, supplement A), the floors
beside them, and the scorers of the experiments (pairs held out, completed matrices, non-lava states)."""

from __future__ import annotations

import math

import numpy as np

from uvfa.core.matrix import q_from_matrix
from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality, policy_values, quality_of_values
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


def values_of_form(q_star: np.ndarray, form: str) -> np.ndarray:
    """The values a UVFA of ``form`` regresses (section 3): V*_g(s) = max_a Q*_g(s, a) (..., S) for V, Q* itself
    (..., S, A) for Q. q_star: (..., S, A)."""
    q_star = np.asarray(q_star)
    if form == "V":
        return q_star.max(axis=-1)
    if form == "Q":
        return q_star
    raise ValueError(f"form must be one of {', '.join(FORMS)}, got {form!r}")


def split_scores(
    values: np.ndarray,
    form: str,
    q_star: np.ndarray,
    mdp: TabularMDP,
    splits: dict,
    tau: float,
    *,
    acted_mse: bool = False,
) -> dict:
    """MSE and mean policy quality of a learned table on each goal split, as result columns (section 4).

    values: the table of every goal g = state in its own form, (S, S) V_hat for V or (S, S, A) Q_hat for Q;
    q_star: (S, S, A); splits: split name -> goal indices (e.g. {"train": ..., "test": ...}). Per split, in order:
    ``mse_<split>`` of ``values`` against :func:`values_of_form` (over all s for V, all (s, a) for Q); with
    ``acted_mse`` also ``mse_q_<split>``, the MSE of the action values the policy acts on (:func:`q_of_form`: for
    V the model's one-step lookahead) against Q*, so that both forms compare on one scale; ``policy_quality_<split>``
    the mean over the split's goals of the soft-max policy's quality (supplement A).
    """
    target = values_of_form(q_star, form)
    values = np.asarray(values)
    if values.shape != target.shape:
        raise ValueError(f"values must be {target.shape} for form {form}, got {values.shape}")
    out = {}
    for name, goals in splits.items():
        goals = np.asarray(goals, dtype=np.int64)
        acted = q_of_form(values[goals], form, mdp, goals)
        out[f"mse_{name}"] = float(((values[goals] - target[goals]) ** 2).mean())
        if acted_mse:
            out[f"mse_q_{name}"] = float(((acted - q_star[goals]) ** 2).mean())
        out[f"policy_quality_{name}"] = float(np.nanmean(policy_quality(acted, q_star[goals], mdp, goals, tau)))
    return out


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
    values = values_of_form(q_star, form)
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


def q_from_afterstate(v: np.ndarray, mdp: TabularMDP) -> np.ndarray:
    """Q(s, a, g) = [gamma_ext(s) != 0] V(T_a(s), g) from the arrival value V (G, S): (G, S, A).

    Exact for the optimum: Q*_g(s, a) = R_g + gamma_g(s') V*_g(s') = W*_g(T_a(s)) with W* the value
    of arriving (1 at the goal), 0 from an externally terminal s (supplement D, V with a model).
    """
    return v[:, mdp.next_state] * (mdp.gamma_ext != 0)[None, :, None]


def pair_policy_quality(
    q_hat: np.ndarray,
    q_star: np.ndarray,
    mdp: TabularMDP,
    goals: np.ndarray,
    tau: float,
    pairs: np.ndarray,
    values: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> float:
    """Policy quality restricted to start pairs: (sum J_hat - J_rand) / (sum J_star - J_rand) over the
    (g, s) entries where ``pairs`` (G, S) is True and s does not achieve goals[g] (supplement A's normalisation,
    taken over the pairs jointly so that pairs whose optimum equals random weigh nothing). NaN if empty.
    ``values``: the (v_hat, v_star, v_rand) of uvfa.core.policy.policy_values for these arguments, when the
    caller has them (the solves are the cost).
    """
    goals = np.asarray(goals, dtype=np.int64)
    pairs = np.asarray(pairs, dtype=bool).copy()
    if mdp.achieved is None:
        pairs[np.arange(len(goals)), goals] = False
    else:
        pairs &= np.asarray(mdp.achieved)[None, :] != goals[:, None]
    if not pairs.any():
        return math.nan
    v_hat, v_star, v_rand = values if values is not None else policy_values(q_hat, q_star, mdp, goals, tau)
    denom = float((v_star - v_rand)[pairs].sum())
    return float((v_hat - v_rand)[pairs].sum() / denom) if denom != 0 else math.nan


def held_out_scores(
    q_hat: np.ndarray,
    q_star: np.ndarray,
    mdp: TabularMDP,
    goals: np.ndarray,
    tau: float,
    held_out: np.ndarray | None = None,
) -> dict:
    """policy_quality (mean over goals, supplement A) and mse (over all (g, s, a)); with ``held_out``
    (S, G) also both on the held-out pairs and on the rest (trained). The three policy solves are made once."""
    values = policy_values(q_hat, q_star, mdp, goals, tau)
    out = {
        "policy_quality": float(np.nanmean(quality_of_values(*values, goals, mdp.achieved))),
        "mse": float(((q_hat - q_star) ** 2).mean()),
    }
    if held_out is not None:
        held = np.asarray(held_out, dtype=bool).T  # (G, S)
        err = ((q_hat - q_star) ** 2).mean(axis=2)
        for name, mask in (("held_out", held), ("trained", ~held)):
            out[f"policy_quality_{name}"] = pair_policy_quality(q_hat, q_star, mdp, goals, tau, mask, values)
            out[f"mse_{name}"] = float(err[mask].mean()) if mask.any() else math.nan
    return out


def acted_values(matrix: np.ndarray, form: str, mdp: TabularMDP, goals: np.ndarray) -> np.ndarray:
    """(G, S, A): the action values the soft-max policy acts on for a (completed) matrix of ``form``."""
    values = matrix.T if form == "V" else q_from_matrix(matrix, mdp.n_states, mdp.n_actions)
    return q_of_form(values, form, mdp, goals)


def completion_scores(
    recon: np.ndarray, matrix: np.ndarray, mask: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals, form, tau
) -> dict:
    """The columns of one completion: ``policy_quality`` (mean over ``goals`` of the soft-max policy's quality,
    supplement A), ``mse_hidden`` / ``mse_observed`` / ``mse_all`` (the matrix's own entries: V in form V, Q in form
    Q; NaN hidden when nothing is hidden) and ``mse_q_all`` (the MSE of the action values the policy acts on against
    Q*, so both forms compare on one scale). q_star: (S, S, A), every goal."""
    q_hat = acted_values(recon, form, mdp, goals)
    err = (recon - matrix) ** 2
    hidden = ~mask
    return {
        "policy_quality": float(np.nanmean(policy_quality(q_hat, q_star[goals], mdp, goals, tau))),
        "mse_hidden": float(err[hidden].mean()) if hidden.any() else math.nan,
        "mse_observed": float(err[mask].mean()),
        "mse_all": float(err.mean()),
        "mse_q_all": float(((q_hat - q_star[goals]) ** 2).mean()),
    }


def free_state_scores(
    q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, free: np.ndarray, tau: float
) -> dict:
    """Scores of q_hat (G, S, A) for ``goals`` (G,): ``mse`` over the non-lava states' (s, a) against Q*;
    ``nmse`` that MSE over the variance of Q* on the same entries (1 = no better than their mean, so the paper's
    Fig. 9 scale of 0.4-0.6 reads as a fraction of the variance; an absolute MSE of values in [0, 1] cannot be
    that large); ``policy_quality`` the mean over the goals."""
    truth = q_star[goals][:, free]
    mse = float(((q_hat[:, free] - truth) ** 2).mean())
    var = float(truth.var())
    return {
        "mse": mse,
        "nmse": mse / var if var > 0 else math.nan,
        "policy_quality": float(np.nanmean(policy_quality(q_hat, q_star[goals], mdp, goals, tau))),
    }
