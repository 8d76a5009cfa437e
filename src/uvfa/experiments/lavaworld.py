"""The paper's LavaWorld experiments (sections 3-5; Figs. 2, 3, 7, 9 and 13), one function per cell.

Each function builds its own :class:`uvfa.envs.world.World` from a built-in layout name (:func:`lava_world`),
its own ground truth Q* (:func:`uvfa.core.truth.value_iteration`, every state a goal) and, where the experiment
needs one, its own seeded history. Rows are plain dicts of the params that made them and the measured
numbers, with no timings, so equal configs give equal rows; wall-clock timings come back separately.

What the learner sees (section 4.2): phi takes the state's pixel observation, the current room only,
(H, W, 4) one-hot over (agent, lava, empty, door), flattened to H * W * 4 (``World.features("observation")``); psi
takes the goal's pixel observation, the goal drawn as a desired state grid, which is the observation of
the goal state. The room index is never an input: states of rooms that look alike get equal inputs.
Q forms: phi(s) has one head of n outputs per action (uvfa.models.architectures, Figs. 3 and 7), or, for the
Horde experiment (Algorithm 1, line 21, phi(s_t, a_t)), phi's input is the observation joined with a
one-hot of the action (uvfa.models.networks.state_action_features).

Sections (the params.yaml names; errors name ``<section>.<key>``): ``fig2_embeddings``,
``lava_fig3_learning_curves``, ``lava_fig7_interpolation``, ``fig9_horde``, ``fig13_completion``
(:data:`LAVA_EXPERIMENTS`). The four-rooms Figs. 3 and 7 keep ``fig3_learning_curves`` and
``fig7_interpolation`` (uvfa.experiments.four_rooms).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality
from uvfa.core.truth import value_iteration
from uvfa.core.validate import (
    Config,
    check_at_least,
    check_choice,
    check_each,
    check_fraction,
    check_half_open_unit,
    check_int_list,
    check_open_unit,
    check_positive,
    check_positive_int,
    check_seed,
    param,
)
from uvfa.envs.lavaworld import LAVA_LAYOUTS, builtin_lava_layout
from uvfa.envs.world import World, make_world
from uvfa.experiments.completion import COMPLETION_METHODS
from uvfa.experiments.four_rooms import (
    FIG3_METHODS,
    check_fig3_method,
    q_table,
    row_params,
    split_metrics,
    two_stage_model,
)

METRIC_NAMES = ("mse_train", "mse_test", "policy_quality_train", "policy_quality_test")


# ------------------------------------------------------------------------------------------
# The world the learner sees
# ------------------------------------------------------------------------------------------


def lava_world(name: str, gamma: float, param: str = "env") -> World:
    """The World of the built-in layout ``name`` (a key of uvfa.envs.lavaworld.LAVA_LAYOUTS); ``param`` names it
    in errors."""
    check_lava_env(param, name)
    return make_world(name, None, gamma)


def all_goals_q_star(world: World) -> np.ndarray:
    """(S, S, A): Q*_g(s, a) of every goal g = state (uvfa.core.truth.value_iteration)."""
    return value_iteration(world.mdp, np.arange(world.n_states))


def check_lava_env(param: str, name: str) -> None:
    """A built-in LavaWorld layout name (a key of uvfa.envs.lavaworld.LAVA_LAYOUTS)."""
    check_choice(param, name, tuple(LAVA_LAYOUTS))


def _split(section: str, cfg, n_states: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Training goals a random half (train_goal_fraction) of all states, seeded as the four-rooms cells are."""
    from uvfa.learn.horde import split_goals

    return split_goals(
        n_states, cfg.train_goal_fraction, np.random.default_rng(seed), param=f"{section}.train_goal_fraction"
    )


def _check_rank(param: str, rank: int, rows: int, cols: int) -> None:
    if rank > min(rows, cols):
        raise ConfigError(f"{param}: rank {rank} exceeds the {rows} x {cols} data matrix; lower it")


# ------------------------------------------------------------------------------------------
# Fig. 3: learning curves on the 2-room 7x7 LavaWorld (section 3.1)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LavaFig3Config(Config):
    """``lava_fig3_learning_curves``: e2e concat, e2e two-stream dot and two-stage dot (Fig. 3, section 3.1).

    The data are Q* of every (s, a) for the training goals; curves on training and test goals.
    """

    section: ClassVar[str] = "lava_fig3_learning_curves"

    env: str = param("two_rooms_7x7", check_lava_env)
    """built-in LavaWorld layout (the paper: two rooms of 7x7)."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    methods: tuple = param(FIG3_METHODS, check_each, check_fig3_method)
    """the sweep: ``e2e_concat``, ``e2e_dot``, ``two_stage_dot``; one DVC cell each."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of the states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n of the two-stream models."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell (the paper: 10, min and max shown)."""
    steps: int = param(10000, check_positive_int)
    """training updates (minibatches)."""
    eval_every: int = param(250, check_positive_int)
    """updates per curve point."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def lava_fig3_cell(cfg: LavaFig3Config, method: str) -> tuple[list[dict], list[dict]]:
    """Learning curves of one method for every seed on pixel observations (Fig. 3).

    Returns metric rows (deterministic; one per seed and curve point: step, samples, loss, MSE over all
    (s, a) and mean policy quality on training and test goals) and timing rows (method, seed, step,
    seconds of training up to the point, evaluation excluded; for two_stage_dot the SVD of stage 1 is
    timed apart in ``factorise_seconds``, as the paper omits it from its plots).
    """
    import torch

    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    section = "lava_fig3_learning_curves"
    check_fig3_method(f"{section}.methods", method)
    torch.set_num_threads(1)
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star, x = world.mdp, all_goals_q_star(world), world.features("observation")  # x: pixels, section 4.2
    rows, timings = [], []
    for seed in range(cfg.seeds):
        train, test = _split(section, cfg, world.n_states, seed)

        def eval_fn(model):
            return split_metrics(q_table(model, x, x), q_star, mdp, train, test, cfg.tau)

        common = dict(lr=cfg.lr, batch_size=cfg.batch_size, eval_fn=eval_fn, eval_every=cfg.eval_every)
        factor_seconds = 0.0
        if method == "two_stage_dot":
            _check_rank(f"{section}.rank", cfg.rank, mdp.n_states * mdp.n_actions, len(train))
            start = time.perf_counter()
            model, targets, generator = two_stage_model(
                "two_stream", x, x, q_star, train, cfg.rank, cfg.hidden, seed, mdp
            )
            factor_seconds = time.perf_counter() - start
            curve = train_two_stage(
                model, x, targets.phi, x[train], targets.psi, cfg.steps, generator=generator, **common
            )
        else:
            generator = torch.Generator().manual_seed(seed)
            arch = "concat" if method == "e2e_concat" else "two_stream"
            model = build_uvfa(
                arch,
                "Q",
                None if arch == "concat" else "dot",
                x.shape[1],
                x.shape[1],
                mdp.n_actions,
                cfg.rank,
                cfg.hidden,
                generator=generator,
            )
            curve = train_e2e(
                model, data_from_table(q_star[train], x, x[train]), cfg.steps, generator=generator, **common
            )
        for i, step in enumerate(curve.step):
            rows.append(
                {
                    "experiment": section,
                    **row_params(cfg),
                    "method": method,
                    "seed": seed,
                    "step": int(step),
                    "samples": int(step) * cfg.batch_size,
                    "loss": float(curve.loss[i]),
                    **{n: float(curve.metrics[n][i]) for n in METRIC_NAMES},
                }
            )
            timings.append(
                {
                    "method": method,
                    "seed": seed,
                    "step": int(step),
                    "seconds": float(curve.seconds[i]),
                    "factorise_seconds": factor_seconds,
                }
            )
    return rows, timings


# ------------------------------------------------------------------------------------------
# Fig. 7: interpolation to unseen goals on the 1-room 7x7 LavaWorld (section 4.2)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LavaFig7Config(Config):
    """``lava_fig7_interpolation``: two-stream Q UVFA, two-stage training, pixel goals (Fig. 7, section 4.2)."""

    section: ClassVar[str] = "lava_fig7_interpolation"

    env: str = param("one_room_7x7", check_lava_env)
    """built-in LavaWorld layout (the paper: one room of 7x7)."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    samples: tuple = param((100, 300, 1000, 3000, 10000, 30000, 100000), check_int_list)
    """the sweep: regression samples seen (steps = ceil(samples / batch_size)); one DVC cell each."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of all states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the embedding dimension (the paper: 7)."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def lava_fig7_cell(cfg: LavaFig7Config, samples: int) -> list[dict]:
    """Interpolation (section 4.2): stage 1 the rank-n SVD of the (s, a) x g matrix of Q* on all states and
    the training goals; stage 2 phi (state pixels -> A x n) and psi (goal pixels -> n) regressed for
    ceil(samples / batch_size) steps. One row per seed: MSE over all (s, a) and mean policy quality, on
    training and on test goals."""
    import torch

    from uvfa.learn.training import train_two_stage

    section = "lava_fig7_interpolation"
    torch.set_num_threads(1)
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star, x = world.mdp, all_goals_q_star(world), world.features("observation")  # x: pixels, section 4.2
    steps = -(-int(samples) // cfg.batch_size)
    rows = []
    for seed in range(cfg.seeds):
        train, test = _split(section, cfg, world.n_states, seed)
        _check_rank(f"{section}.rank", cfg.rank, mdp.n_states * mdp.n_actions, len(train))
        model, targets, generator = two_stage_model("two_stream", x, x, q_star, train, cfg.rank, cfg.hidden, seed, mdp)
        train_two_stage(
            model,
            x,
            targets.phi,
            x[train],
            targets.psi,
            steps,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_every=steps,
        )
        rows.append(
            {
                "experiment": section,
                **row_params(cfg),
                "samples": int(samples),
                "steps": steps,
                "seed": seed,
                **split_metrics(q_table(model, x, x), q_star, mdp, train, test, cfg.tau),
            }
        )
    return rows


# ------------------------------------------------------------------------------------------
# Fig. 9: Algorithm 1 end to end on the 3-room 7x7 LavaWorld (section 5.1)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig9Config(Config):
    """``fig9_horde``: a Horde of demons seeds the data matrix, a rank-n UVFA generalises (Fig. 9, Algorithm 1)."""

    section: ClassVar[str] = "fig9_horde"

    env: str = param("three_rooms_7x7", check_lava_env)
    """built-in LavaWorld layout (the paper: three rooms of 7x7)."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    b1: tuple = param((1000, 3000, 10000, 30000, 100000), check_int_list)
    """the sweep: transitions of the uniform random behaviour policy (Algorithm 1, lines 2-5); one DVC cell each."""
    episode_length: int = param(100, check_positive_int)
    """steps per episode of the behaviour policy (episodes also end on entering lava)."""
    n_demons: int = param(12, check_positive_int)
    """training goals G_T, one tabular demon each (the paper: 12); drawn per seed among the non-lava states, disjoint
    from the test goals, the same for every b1 cell of a seed."""
    test_goals: int = param(25, check_positive_int)
    """unseen test goals (the paper: 25), drawn per seed like the training goals."""
    b2: int = param(1000000, check_positive_int)
    """demon updates (Algorithm 1, lines 6-10), each on a random transition and a random training goal."""
    horde_lr: float = param(0.5, check_half_open_unit)
    """the demons' tabular Q-learning step size, in (0, 1]."""
    rank: int = param(6, check_positive_int, what="an integer >= 1")
    """n (the paper: 6), at most n_demons."""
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
    seeds: int = param(3, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""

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
        n_free = int((~builtin_lava_layout(self.env).lava).sum())
        if self.n_demons + self.test_goals > n_free:
            raise ConfigError(
                f"{s}.test_goals: n_demons + test_goals = {self.n_demons + self.test_goals} exceeds the "
                f"{n_free} non-lava states of {self.env}"
            )

    def checkpoints(self) -> np.ndarray:
        """(K,) int: the b3 checkpoints, log-spaced from b3_min to b3_max, multiples of b3_min, ascending, unique."""
        points = np.round(np.geomspace(self.b3_min, self.b3_max, self.b3_points) / self.b3_min) * self.b3_min
        return np.unique(points.astype(np.int64))


def fig9_goals(world: World, n_demons: int, n_test: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded, disjoint training goals (n_demons,) and test goals (n_test,) among the non-lava states, each sorted."""
    free = np.flatnonzero(~world.lava)
    if n_demons + n_test > len(free):
        raise ConfigError(
            f"fig9_horde.test_goals: n_demons + test_goals = {n_demons + n_test} exceeds the "
            f"{len(free)} non-lava states"
        )
    pick = np.random.default_rng([seed, 0]).permutation(free)
    return np.sort(pick[:n_demons]), np.sort(pick[n_demons : n_demons + n_test])


@dataclass(frozen=True)
class HordeResult:
    """Algorithm 1, lines 2-16: history (b1 transitions), demons q (G_T, S, A), matrix M (b1, G_T)."""

    history: object
    q: np.ndarray
    matrix: np.ndarray


def horde_stage(
    world: World, goals: np.ndarray, b1: int, b2: int, horde_lr: float, episode_length: int, seed: int
) -> HordeResult:
    """Lines 2-16 of Algorithm 1: a seeded random-walk history, one *tabular* demon per goal trained
    off-policy on b2 random (transition, goal) draws (uvfa.learn.horde.train_horde, over true states: the
    demons are the Horde, not the learner), and M[t, g] = Q_g(s_t, a_t) (uvfa.core.matrix.value_matrix)."""
    from uvfa.core.matrix import value_matrix
    from uvfa.data.experience import random_walk
    from uvfa.learn.horde import draw_updates, train_horde

    history = random_walk(world.mdp, world, int(b1), episode_length, np.random.default_rng([seed, 1]))
    t_draws, g_draws = draw_updates(len(history), len(goals), b2, np.random.default_rng([seed, 2]))
    q = train_horde(history, goals, world.mdp.n_states, world.mdp.n_actions, horde_lr, t_draws, g_draws, progress=False)
    return HordeResult(history, q, value_matrix(q, history.state, history.action))


def _goal_scores(
    q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, free: np.ndarray, tau: float
) -> tuple[float, float]:
    """MSE over the non-lava states' (s, a) and mean policy quality of q_hat (G, S, A) for ``goals`` (G,)."""
    mse = float(((q_hat[:, free] - q_star[goals][:, free]) ** 2).mean())
    return mse, float(np.nanmean(policy_quality(q_hat, q_star[goals], mdp, goals, tau)))


def fig9_cell(cfg: Fig9Config, b1: int) -> list[dict]:
    """Algorithm 1 end to end for experience size ``b1``, every seed, scored at every b3 checkpoint.

    Lines 2-16 by :func:`horde_stage` (tabular demons over states); line 17 the rank-n SVD of M (b1, G_T);
    lines 18-24 the two-stage regression (uvfa.learn.training.train_two_stage) of phi(s_t, a_t) (the pixel
    observation of s_t joined with a one-hot of a_t) onto phi_hat_t for random transitions t, and of
    psi(g) (the goal's pixels) onto psi_hat_g for random training goals; line 25 Q = phi . psi.
    One row per seed and checkpoint b3: mse_train / mse_test (over the (s, a) of non-lava states, against
    Q*, on the n_demons training and the test goals), policy_quality_train / _test, and diagnostics:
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
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star, x = world.mdp, all_goals_q_star(world), world.features("observation")  # x: pixels, section 4.2
    n_s, n_a = mdp.n_states, mdp.n_actions
    free = np.flatnonzero(~world.lava)
    x_sa_all = state_action_features(np.repeat(x, n_a, axis=0), np.tile(np.arange(n_a), n_s), n_a)  # (S * A, F + A)
    checkpoints = cfg.checkpoints()
    b3 = int(checkpoints[-1])
    every = math.gcd(*checkpoints.tolist())  # curve points fall on every checkpoint
    rows = []
    for seed in range(cfg.seeds):
        train, test = fig9_goals(world, cfg.n_demons, cfg.test_goals, seed)
        horde = horde_stage(world, train, int(b1), cfg.b2, cfg.horde_lr, cfg.episode_length, seed)
        h = horde.history
        _check_rank(f"{section}.rank", cfg.rank, *horde.matrix.shape)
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
            q_hat = q_table(model, x_sa_all, x[goals]).reshape(len(goals), n_s, n_a)
            mse_tr, pq_tr = _goal_scores(q_hat[: len(train)], q_star, mdp, train, free, cfg.tau)
            mse_te, pq_te = _goal_scores(q_hat[len(train) :], q_star, mdp, test, free, cfg.tau)
            return {
                "mse_train": mse_tr,
                "mse_test": mse_te,
                "policy_quality_train": pq_tr,
                "policy_quality_test": pq_te,
            }

        generator = torch.Generator().manual_seed(seed)
        model = build_uvfa(
            "two_stream", "V", "dot", x_sa_all.shape[1], x.shape[1], None, cfg.rank, cfg.hidden, generator=generator
        )  # line 18: phi on (observation, action) inputs, psi on goal pixels
        x_rows = state_action_features(x[h.state], h.action, n_a)
        curve = train_two_stage(
            model,
            x_rows,
            phi_hat,
            x[train],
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


# ------------------------------------------------------------------------------------------
# Fig. 2: t-SNE of the state and goal embeddings of the 1-room LavaWorld (sections 3, 4.1)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig2Config(Config):
    """``fig2_embeddings``: low-rank embeddings of V* and their t-SNE maps (Fig. 2, section 4.1)."""

    section: ClassVar[str] = "fig2_embeddings"

    env: str = param("one_room_7x7", check_lava_env)
    """built-in LavaWorld layout (the paper: one room)."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n of the truncated SVD of the S x G matrix V*(s, g) = max_a Q*_g(s, a) (every state a goal)."""
    perplexity: float = param(5.0, check_positive)
    """sklearn t-SNE perplexity (capped at (points - 1) / 3)."""
    tsne_iterations: int = param(2000, check_at_least, 250, why="sklearn's minimum")
    """sklearn t-SNE iterations (max_iter), >= 250."""
    tsne_seed: int = param(0, check_seed)
    """t-SNE seed (exact method, so the map is a fixed function of the seed)."""


def state_colours(world: World) -> np.ndarray:
    """(S, 4) RGBA: a colour per state from its position (row: red, column: blue, room: green); lava black.

    The same array colours a state and the goal that is that state, so the panels of Fig. 2 correspond."""
    rooms, r, c = (world.cells[:, i].astype(np.float64) for i in range(3))
    red = 0.1 + 0.8 * r / max(world.height - 1, 1)
    blue = 0.1 + 0.8 * c / max(world.width - 1, 1)
    green = 0.2 + 0.6 * rooms / max(world.n_rooms - 1, 1) if world.n_rooms > 1 else np.full_like(r, 0.55)
    rgba = np.stack([red, green, blue, np.ones_like(r)], axis=1)
    rgba[world.lava, :3] = 0.0
    return rgba


def _tsne(points: np.ndarray, cfg: Fig2Config) -> np.ndarray:
    from sklearn.manifold import TSNE

    perplexity = min(cfg.perplexity, (len(points) - 1) / 3.0)
    tsne = TSNE(
        n_components=2,
        perplexity=perplexity,
        method="exact",
        init="pca",
        random_state=cfg.tsne_seed,
        max_iter=cfg.tsne_iterations,
    )
    return tsne.fit_transform(points.astype(np.float64))


def fig2_embeddings(cfg: Fig2Config) -> dict:
    """Rank-n SVD of V* (S x G, G = S), V* ~ phi_hat psi_hat^T, and 2-D t-SNE maps of phi_hat and psi_hat.

    Returns: terrain (R, H, W), cells (S, 3), lava (S,) bool, v_star (S, S) [s, g], phi_hat (S, n),
    psi_hat (S, n), state_xy (S, 2) (NaN on lava: a lava state reaches no goal, so its row of V* and its
    phi_hat are 0 and t-SNE would pile them up on one point), goal_xy (S, 2) (lava goals included),
    colours (S, 4) (:func:`state_colours`, shared by both maps), edges (E, 2) the pairs of distinct
    non-lava states one move apart (s < s'; a move onto the door joins the entry cell), singular_values.
    """
    from uvfa.core.factorise import svd_factorise

    section = "fig2_embeddings"
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star = world.mdp, all_goals_q_star(world)
    v = q_star.max(axis=2).T  # (S, G): V*_g(s)
    _check_rank(f"{section}.rank", cfg.rank, *v.shape)
    factors = svd_factorise(v, cfg.rank)
    src = np.repeat(np.arange(mdp.n_states), mdp.n_actions)
    dst = mdp.next_state.reshape(-1)
    pairs = np.stack([np.minimum(src, dst), np.maximum(src, dst)], axis=1)
    lava = world.lava
    edges = np.unique(pairs[(src != dst) & ~lava[src] & ~lava[dst]], axis=0)
    state_xy = np.full((world.n_states, 2), np.nan)
    state_xy[~lava] = _tsne(factors.phi_hat[~lava], cfg)  # lava rows of V* are all 0: one point, left out
    return {
        "terrain": world.terrain,
        "cells": world.cells,
        "lava": lava,
        "v_star": v,
        "phi_hat": factors.phi_hat,
        "psi_hat": factors.psi_hat,
        "state_xy": state_xy,
        "goal_xy": _tsne(factors.psi_hat, cfg),
        "colours": state_colours(world),
        "edges": edges,
        "singular_values": factors.singular_values,
    }


# ------------------------------------------------------------------------------------------
# Fig. 13: matrix completion of Q* on the 2-room LavaWorld (section 4.1, appendix)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig13Config(Config):
    """``fig13_completion``: the (s, a) x g matrix of Q*, an observed subset, and its rank-n completion (Fig. 13)."""

    section: ClassVar[str] = "fig13_completion"

    env: str = param("two_rooms_7x7", check_lava_env)
    """built-in LavaWorld layout (two rooms of 7x7)."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the completion rank."""
    sparsity: float = param(0.5, check_fraction)
    """fraction of the entries hidden, in [0, 1)."""
    method: str = param("optspace", check_choice, COMPLETION_METHODS)
    """completion method: ``optspace`` | ``masked_sgd`` | ``svd_zero_fill``."""
    iterations: int = param(200, check_positive_int)
    """iteration budget of the method (OptSpace at 50, the four-rooms default, has not converged here: 200)."""
    seed: int = param(0, check_seed)
    """seed of the mask and the method."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def fig13_completion(cfg: Fig13Config) -> dict:
    """Hide ``sparsity`` of M[(s, a), g] = Q*_g(s, a) (row s * A + a) and complete it at rank n from the rest.

    Returns: matrix (S * A, G), mask (S * A, G) bool (True = observed), phi_hat (S * A, n), psi_hat (G, n),
    reconstruction = phi_hat @ psi_hat.T (the paper's phi_hat^T psi_hat), and the scalars mse_hidden,
    mse_observed and policy_quality (mean over goals of the completed Q's soft-max policy).
    """
    import torch

    from uvfa.core import completion
    from uvfa.learn.supervised import observation_mask, q_from_matrix, q_matrix

    section = "fig13_completion"
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star = world.mdp, all_goals_q_star(world)
    matrix = q_matrix(q_star)
    _check_rank(f"{section}.rank", cfg.rank, *matrix.shape)
    mask = observation_mask(matrix.shape, cfg.sparsity, np.random.default_rng(cfg.seed), param=f"{section}.sparsity")
    observed = np.where(mask, matrix, np.nan)  # nothing of the hidden values reaches the method
    if cfg.method == "optspace":
        factors = completion.optspace(
            observed, mask, cfg.rank, np.random.default_rng([cfg.seed, 1]), iterations=cfg.iterations
        )
    elif cfg.method == "svd_zero_fill":
        factors = completion.svd_zero_fill(observed, mask, cfg.rank)
    else:
        torch.set_num_threads(1)
        factors = completion.masked_sgd(
            observed, mask, cfg.rank, h="dot", steps=cfg.iterations, generator=torch.Generator().manual_seed(cfg.seed)
        )
    recon = factors.phi_hat @ factors.psi_hat.T
    err = (recon - matrix) ** 2
    goals = np.arange(matrix.shape[1])
    q_hat = q_from_matrix(recon, mdp.n_states, mdp.n_actions)
    return {
        "matrix": matrix,
        "mask": mask,
        "phi_hat": factors.phi_hat,
        "psi_hat": factors.psi_hat,
        "reconstruction": recon,
        "mse_hidden": float(err[~mask].mean()) if (~mask).any() else math.nan,
        "mse_observed": float(err[mask].mean()),
        "policy_quality": float(np.nanmean(policy_quality(q_hat, q_star, mdp, goals, cfg.tau))),
    }


#: section name -> config class, for uvfa.core.config.from_mapping.
LAVA_EXPERIMENTS = {
    "fig2_embeddings": Fig2Config,
    "lava_fig3_learning_curves": LavaFig3Config,
    "lava_fig7_interpolation": LavaFig7Config,
    "fig9_horde": Fig9Config,
    "fig13_completion": Fig13Config,
}
