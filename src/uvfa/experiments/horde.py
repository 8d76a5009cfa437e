"""Algorithm 1 end to end (section 5.1, Fig. 9): a Horde of tabular demons seeds the data matrix, a rank-n UVFA
generalises from it to unseen goals.

Lines 2-16 (:func:`horde_stage`): a seeded random-walk history, one tabular demon per training goal learned
off-policy, M[t, g] = Q_g(s_t, a_t); line 17 the rank-n SVD of M; lines 18-24 the two-stage regression of phi(s_t,
a_t) (the state's pixel observation joined with a one-hot of the action, section 4.2) and psi(g) (the goal's
pixels) onto the factors; line 25 Q = phi . psi. Scored against Q* (``World.q_star``) on the training goals and on
unseen test goals at every b3 checkpoint of one training run.

Any world its name alone builds (``env``), gym worlds included: where goals are sets of states (``minigrid_empty_5x5``:
a goal is the agent's cell whatever its heading) the demons and the goals drawn are goal indices, the history carries
each s_{t+1}'s achieved goal for the pseudo-reward (uvfa.data.experience.with_goals), phi reads the env's own
observation and psi the goal's ``goal_set_features`` (uvfa.experiments.common.goal_inputs: a goal has no one
observation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.core.goals import disjoint_goals
from uvfa.core.metrics import free_state_scores
from uvfa.core.validate import (
    Config,
    Fields,
    check_half_open_unit,
    check_int_list,
    check_positive_int,
    param,
)
from uvfa.envs.world import World, make_world
from uvfa.experiments.common import (
    WORLD_ORDER,
    ExperimentFields,
    Sweep,
    check_rank,
    goal_inputs,
    q_table,
    row_params,
    rows_only,
)
from uvfa.plots import lavaworld as lava_plots

__all__ = ["FIG9", "METRIC_NAMES", "Fig9Config", "HordeResult", "fig9_cell", "fig9_report", "horde_stage"]

METRIC_NAMES = ("mse_train", "mse_test", "nmse_train", "nmse_test", "policy_quality_train", "policy_quality_test")


@dataclass(frozen=True)
class Fig9Config(Config):
    """``fig9_horde``: a Horde of demons seeds the data matrix, a rank-n UVFA generalises (Fig. 9, Algorithm 1)."""

    section: ClassVar[str] = "fig9_horde"

    env: str = ExperimentFields.named_world("three_rooms_7x7")
    goal_set_features: str = ExperimentFields.goal_set_features()
    gamma: float = Fields.gamma()
    b1: tuple = param((1000, 3000, 10000, 30000, 100000), check_int_list)
    """the sweep: transitions of the uniform random behaviour policy (Algorithm 1, lines 2-5); one DVC cell each."""
    episode_length: int = Fields.episode_length()
    n_demons: int = param(12, check_positive_int)
    """training goals G_T, one tabular demon each (the paper: 12); drawn per seed among the candidate goals
    (World.goal_candidates: the non-lava states, or every goal where goals are sets of states), disjoint from the test
    goals, the same for every b1 cell of a seed."""
    test_goals: int = param(25, check_positive_int)
    """unseen test goals (the paper: 25), drawn per seed like the training goals."""
    b2: int = param(1000000, check_positive_int)
    """demon updates (Algorithm 1, lines 6-10), each on a random transition and a random training goal."""
    horde_lr: float = param(0.5, check_half_open_unit)
    """the demons' tabular Q-learning step size, in (0, 1]."""
    rank: int = Fields.rank(6, suffix=" (the paper: 6), at most n_demons")
    balance: bool = True
    """scale the SVD factors (line 17) so that phi_hat and psi_hat have the same RMS whatever b1: phi_hat * (T /
    G)^(1/4) and psi_hat / (T / G)^(1/4) for M (T, G) (the product is unchanged; without it phi_hat shrinks as 1 /
    sqrt(b1) and psi_hat grows)."""
    b3_min: int = param(100, check_positive_int)
    """smallest b3 checkpoint, in regression steps. The b3 checkpoints are b3_points step counts log-spaced from
    b3_min to b3_max and rounded to multiples of b3_min; they are not a sweep: one training run per seed is scored
    at every checkpoint."""
    b3_max: int = 10000
    """largest b3 checkpoint (the length of the training run), a multiple of b3_min."""
    b3_points: int = param(5, check_positive_int)
    """number of b3 checkpoints, log-spaced from b3_min to b3_max."""
    seeds: int = ExperimentFields.seeds(3)
    lr: float = Fields.lr()
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    tau: float = Fields.tau()

    def check_together(self) -> None:
        s = self.section
        if self.rank > self.n_demons:
            raise ConfigError(
                f"{s}.rank: rank {self.rank} exceeds the {self.n_demons} columns (n_demons) of the "
                "data matrix; lower it"
            )
        if self.b3_max < self.b3_min:
            raise ConfigError(f"{s}.b3_max: must be >= b3_min = {self.b3_min}, got {self.b3_max}")
        if self.b3_max % self.b3_min:
            raise ConfigError(f"{s}.b3_max: must be a multiple of b3_min = {self.b3_min}, got {self.b3_max}")
        world = make_world(self.env, None, self.gamma)
        n_free = len(world.goal_candidates())
        if self.n_demons + self.test_goals > n_free:
            what = "non-lava states" if world.goals_are_states else "goals"
            raise ConfigError(
                f"{s}.test_goals: n_demons + test_goals = {self.n_demons + self.test_goals} exceeds the "
                f"{n_free} {what} of {self.env}"
            )

    def checkpoints(self) -> np.ndarray:
        """(K,) int: the b3 checkpoints, log-spaced from b3_min to b3_max, multiples of b3_min, ascending, unique."""
        points = np.round(np.geomspace(self.b3_min, self.b3_max, self.b3_points) / self.b3_min) * self.b3_min
        return np.unique(points.astype(np.int64))


@dataclass(frozen=True)
class HordeResult:
    """Algorithm 1, lines 2-16: history (b1 transitions, with achieved goals), demons q (G_T, S, A), matrix M (b1,
    G_T)."""

    history: object
    q: np.ndarray
    matrix: np.ndarray


def horde_stage(
    world: World, goals: np.ndarray, b1: int, b2: int, horde_lr: float, episode_length: int, seed: int
) -> HordeResult:
    """Lines 2-16 of Algorithm 1: a seeded random-walk history (each s_{t+1}'s achieved goal added, for the
    pseudo-reward of section 4 where goals are sets of states), one *tabular* demon per goal of ``goals`` (G_T,;
    goal indices) trained off-policy on b2 random (transition, goal) draws (uvfa.learn.horde.train_horde, over true
    states: the demons are the Horde, not the learner), and M[t, g] = Q_g(s_t, a_t) (uvfa.core.matrix.value_matrix)."""
    from uvfa.core.matrix import value_matrix
    from uvfa.data.experience import random_walk, with_goals
    from uvfa.learn.horde import draw_updates, train_horde

    history = random_walk(world.mdp, world, int(b1), episode_length, np.random.default_rng([seed, 1]))
    history = with_goals(history, world.mdp.achieved)
    t_draws, g_draws = draw_updates(len(history), len(goals), b2, np.random.default_rng([seed, 2]))
    q = train_horde(history, goals, world.mdp.n_states, world.mdp.n_actions, horde_lr, t_draws, g_draws, progress=False)
    return HordeResult(history, q, value_matrix(q, history.state, history.action))


def fig9_cell(cfg: Fig9Config, b1: int) -> list[dict]:
    """Algorithm 1 end to end for experience size ``b1``, every seed, scored at every b3 checkpoint.

    Lines 2-16 by :func:`horde_stage` (tabular demons over states); line 17 the rank-n SVD of M (b1, G_T);
    lines 18-24 the two-stage regression (uvfa.learn.training.train_two_stage) of phi(s_t, a_t) (the pixel
    observation of s_t joined with a one-hot of a_t) onto phi_hat_t for random transitions t, and of
    psi(g) (the goal's pixels; where goals are sets of states its ``goal_set_features``) onto psi_hat_g for random
    training goals; line 25 Q = phi . psi. Goals (training and test) are drawn among World.goal_candidates.
    One row per seed and checkpoint b3: mse_train / mse_test (over the (s, a) of non-lava states, against
    Q*, on the n_demons training and the test goals), nmse_train / nmse_test (those MSEs over the variance of Q*
    on the same entries), policy_quality_train / _test, and diagnostics:
    demon_mse_train (the demons themselves against Q*), factor_mse_train (the rank-n reconstruction of M
    against Q*, over the history's transitions), coverage (fraction of the non-lava (s, a) pairs in the
    history), phi_loss / psi_loss (mean regression losses since the previous checkpoint).
    Memory: the regression inputs are (b1, H * W * 4 + A) float32.
    """
    import torch

    from uvfa.core.factorise import svd_factorise
    from uvfa.learn.training import train_two_stage
    from uvfa.models.architectures import build_uvfa
    from uvfa.models.networks import state_action_features

    section = "fig9_horde"
    if int(b1) != b1 or b1 < 1:
        raise ConfigError(f"{section}.b1: must be a list of integers >= 1, got {b1!r}")
    torch.set_num_threads(1)
    world = make_world(cfg.env, None, cfg.gamma)  # cfg.env passed check_named_env: its name alone builds it
    mdp, q_star, x = world.mdp, world.q_star, world.features("observation")  # x: pixels, section 4.2
    x_goals = goal_inputs(world, x, cfg.goal_set_features)  # (G, F_g): x itself where goals are states
    n_s, n_a = mdp.n_states, mdp.n_actions
    free = np.flatnonzero(~world.lava)  # the states scored (every state in a gym world)
    candidates = world.goal_candidates()  # the goals drawn: the free states, or every goal
    x_sa_all = state_action_features(np.repeat(x, n_a, axis=0), np.tile(np.arange(n_a), n_s), n_a)  # (S * A, F + A)
    checkpoints = cfg.checkpoints()
    b3 = int(checkpoints[-1])
    every = math.gcd(*checkpoints.tolist())  # curve points fall on every checkpoint
    rows = []
    for seed in range(cfg.seeds):
        train, test = disjoint_goals(
            candidates, cfg.n_demons, cfg.test_goals, np.random.default_rng([seed, 0]), param=f"{section}.test_goals"
        )
        horde = horde_stage(world, train, int(b1), cfg.b2, cfg.horde_lr, cfg.episode_length, seed)
        h = horde.history
        check_rank(f"{section}.rank", cfg.rank, *horde.matrix.shape)
        factors = svd_factorise(horde.matrix, cfg.rank)  # line 17
        scale = (horde.matrix.shape[0] / horde.matrix.shape[1]) ** 0.25 if cfg.balance else 1.0
        phi_hat, psi_hat = factors.phi_hat * scale, factors.psi_hat / scale
        visited = np.zeros((n_s, n_a), dtype=bool)
        visited[h.state, h.action] = True
        diagnostics = {
            "coverage": float(visited[free].mean()),
            "demon_mse_train": float(((horde.q[:, free] - q_star[train][:, free]) ** 2).mean()),
            # the rank-n reconstruction of M against Q*, over the history's transitions
            "factor_mse_train": float(((factors.reconstruct() - q_star[train][:, h.state, h.action].T) ** 2).mean()),
        }
        goals = np.concatenate([train, test])
        wanted = set(checkpoints.tolist())
        calls = [0]

        def eval_fn(model):
            calls[0] += 1  # call k comes after update k * every
            if calls[0] * every not in wanted:
                return dict.fromkeys(METRIC_NAMES, math.nan)
            q_hat = q_table(model, x_sa_all, x_goals[goals]).reshape(len(goals), n_s, n_a)
            scored = {
                "train": free_state_scores(q_hat[: len(train)], q_star, mdp, train, free, cfg.tau),
                "test": free_state_scores(q_hat[len(train) :], q_star, mdp, test, free, cfg.tau),
            }
            return {f"{m}_{split}": scored[split][m] for m in ("mse", "nmse", "policy_quality") for split in scored}

        generator = torch.Generator().manual_seed(seed)
        model = build_uvfa(
            "two_stream",
            "V",
            "dot",
            x_sa_all.shape[1],
            x_goals.shape[1],
            None,
            cfg.rank,
            cfg.hidden,
            generator=generator,
        )  # line 18: phi on (observation, action) inputs, psi on the goal's inputs
        x_rows = state_action_features(x[h.state], h.action, n_a)
        curve = train_two_stage(
            model,
            x_rows,
            phi_hat,
            x_goals[train],
            psi_hat,
            b3,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_fn=eval_fn,
            eval_every=every,
        )
        step_of = {int(st): i for i, st in enumerate(curve.step)}
        previous = 0
        for step in checkpoints:
            i = step_of[int(step)]
            rows.append(
                {
                    "experiment": section,
                    **row_params(cfg),
                    "b1": int(b1),
                    "b3": int(step),
                    "seed": seed,
                    **{n: float(curve.metrics[n][i]) for n in METRIC_NAMES},
                    **diagnostics,
                    "phi_loss": float(curve.metrics["phi_loss"][previous : i + 1].mean()),
                    "psi_loss": float(curve.metrics["psi_loss"][previous : i + 1].mean()),
                }
            )
            previous = i + 1
    return rows


def fig9_report(out: Path, results: pd.DataFrame, extras) -> None:
    """Fig. 9's figure in ``out`` from its collected rows: policy quality and MSE against b1 and b3."""
    lava_plots.fig9(out / "fig9_horde.png", results)


#: the sweep of this protocol (uvfa.experiments.registry lists it)
FIG9 = Sweep(Fig9Config, "b1", int, rows_only(fig9_cell), "b1", "b1_{}.csv", "fig9_horde", WORLD_ORDER, fig9_report)
