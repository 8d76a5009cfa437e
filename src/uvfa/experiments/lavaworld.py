"""The paper's LavaWorld experiments (sections 3-5; Figs. 2, 3, 7, 9 and 13), one function per cell.

Each function builds its own world from a built-in layout name (:func:`uvfa.envs.lavaworld.builtin_lava_layout`),
its own ground truth Q* (:func:`uvfa.core.truth.value_iteration`, every state a goal) and, where the experiment
needs one, its own seeded history. Rows are plain dicts of the params that made them and the measured
numbers, with no timings, so equal configs give equal rows; wall-clock timings come back separately.

What the learner sees (section 4.2): phi takes the state's pixel observation, the current room only,
(H, W, 4) one-hot over (agent, lava, empty, door), flattened to H * W * 4 (:func:`pixel_inputs`); psi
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

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality
from uvfa.core.truth import value_iteration
from uvfa.core.validate import check_half_open_unit, check_open_unit, check_positive, check_positive_int, check_seed
from uvfa.envs.lavaworld import LAVA_LAYOUTS, LavaLayout, builtin_lava_layout, lava_mdp, observations
from uvfa.experiments.four_rooms import (
    FIG3_METHODS,
    check_method,
    check_sparsity,
    q_table,
    row_params,
    split_metrics,
    two_stage_model,
)

METRIC_NAMES = ("mse_train", "mse_test", "policy_quality_train", "policy_quality_test")


# ------------------------------------------------------------------------------------------
# The world the learner sees
# ------------------------------------------------------------------------------------------


def pixel_inputs(layout: LavaLayout) -> np.ndarray:
    """(S, H * W * 4) float32: each state's pixel observation (section 4.2), flattened.

    Row s is the input of phi for state s and of psi for goal s (a goal is a desired state grid).
    No room index: states in rooms that look alike have equal rows.
    """
    obs = observations(layout)
    return obs.reshape(obs.shape[0], -1).astype(np.float32)


@dataclass(frozen=True)
class LavaWorld:
    """A built-in LavaWorld with its ground truth.

    layout: the LavaLayout; mdp: its TabularMDP; q_star: (S, S, A) Q*_g(s, a) for every goal g = state;
    x: (S, H * W * 4) pixel inputs (:func:`pixel_inputs`).
    """

    layout: LavaLayout
    mdp: TabularMDP
    q_star: np.ndarray
    x: np.ndarray


def lava_world(name: str, gamma: float, param: str = "env") -> LavaWorld:
    """Build the layout ``name`` (a key of uvfa.envs.lavaworld.LAVA_LAYOUTS), its MDP and Q* for every goal."""
    _env(param, name)
    layout = builtin_lava_layout(name)
    mdp = lava_mdp(layout, gamma)
    return LavaWorld(layout, mdp, value_iteration(mdp, np.arange(layout.n_states)), pixel_inputs(layout))


def _env(param: str, name: str) -> None:
    if name not in LAVA_LAYOUTS:
        raise ConfigError(f"{param}: must be one of {', '.join(LAVA_LAYOUTS)}, got {name!r}")


def _int_list(param: str, values) -> None:
    for v in values:
        if int(v) != v or v < 1:
            raise ConfigError(f"{param}: must be a list of integers >= 1, got {list(values)}")


def _validate_common(section: str, cfg) -> None:
    """env, gamma and the network settings every neural config has."""
    _env(f"{section}.env", cfg.env)
    check_open_unit(f"{section}.gamma", cfg.gamma)
    check_positive_int(f"{section}.rank", cfg.rank, what="an integer >= 1")
    check_positive_int(f"{section}.seeds", cfg.seeds)
    check_positive(f"{section}.lr", cfg.lr)
    check_positive_int(f"{section}.batch_size", cfg.batch_size)
    check_positive_int(f"{section}.hidden", cfg.hidden)
    check_positive(f"{section}.tau", cfg.tau)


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
class LavaFig3Config:
    """``lava_fig3_learning_curves``: e2e concat, e2e two-stream dot and two-stage dot (Fig. 3, section 3.1).

    The data are Q* of every (s, a) for the training goals; curves on training and test goals.
    """

    env: str = "two_rooms_7x7"
    """built-in LavaWorld layout (the paper: two rooms of 7x7)."""
    gamma: float = 0.9
    """external discount gamma_ext, in (0, 1)."""
    methods: tuple = FIG3_METHODS
    """the sweep: ``e2e_concat``, ``e2e_dot``, ``two_stage_dot``; one DVC cell each."""
    train_goal_fraction: float = 0.5
    """fraction of the states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = 7
    """n of the two-stream models."""
    seeds: int = 10
    """seeds 0..seeds-1 in every cell (the paper: 10, min and max shown)."""
    steps: int = 10000
    """training updates (minibatches)."""
    eval_every: int = 250
    """updates per curve point."""
    lr: float = 0.005
    """Adam learning rate (supplement B)."""
    batch_size: int = 20
    """minibatch size (supplement B)."""
    hidden: int = 128
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = 0.05
    """policy-quality temperature."""

    def validate(self) -> None:
        s = "lava_fig3_learning_curves"
        for m in self.methods:
            if m not in FIG3_METHODS:
                raise ConfigError(f"{s}.methods: each must be one of {', '.join(FIG3_METHODS)}, got {m!r}")
        check_open_unit(f"{s}.train_goal_fraction", self.train_goal_fraction)
        _validate_common(s, self)
        check_positive_int(f"{s}.steps", self.steps)
        check_positive_int(f"{s}.eval_every", self.eval_every)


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
    if method not in FIG3_METHODS:
        raise ConfigError(f"{section}.methods: each must be one of {', '.join(FIG3_METHODS)}, got {method!r}")
    torch.set_num_threads(1)
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star, x = world.mdp, world.q_star, world.x
    rows, timings = [], []
    for seed in range(cfg.seeds):
        train, test = _split(section, cfg, world.layout.n_states, seed)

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
class LavaFig7Config:
    """``lava_fig7_interpolation``: two-stream Q UVFA, two-stage training, pixel goals (Fig. 7, section 4.2)."""

    env: str = "one_room_7x7"
    """built-in LavaWorld layout (the paper: one room of 7x7)."""
    gamma: float = 0.9
    """external discount gamma_ext, in (0, 1)."""
    samples: tuple = (100, 300, 1000, 3000, 10000, 30000, 100000)
    """the sweep: regression samples seen (steps = ceil(samples / batch_size)); one DVC cell each."""
    train_goal_fraction: float = 0.5
    """fraction of all states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = 7
    """n, the embedding dimension (the paper: 7)."""
    seeds: int = 10
    """seeds 0..seeds-1 in every cell."""
    lr: float = 0.005
    """Adam learning rate (supplement B)."""
    batch_size: int = 20
    """minibatch size (supplement B)."""
    hidden: int = 128
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = 0.05
    """policy-quality temperature."""

    def validate(self) -> None:
        s = "lava_fig7_interpolation"
        _int_list(f"{s}.samples", self.samples)
        check_open_unit(f"{s}.train_goal_fraction", self.train_goal_fraction)
        _validate_common(s, self)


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
    mdp, q_star, x = world.mdp, world.q_star, world.x
    steps = -(-int(samples) // cfg.batch_size)
    rows = []
    for seed in range(cfg.seeds):
        train, test = _split(section, cfg, world.layout.n_states, seed)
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
class Fig9Config:
    """``fig9_horde``: a Horde of demons seeds the data matrix, a rank-n UVFA generalises (Fig. 9, Algorithm 1)."""

    env: str = "three_rooms_7x7"
    """built-in LavaWorld layout (the paper: three rooms of 7x7)."""
    gamma: float = 0.9
    """external discount gamma_ext, in (0, 1)."""
    b1: tuple = (1000, 3000, 10000, 30000, 100000)
    """the sweep: transitions of the uniform random behaviour policy (Algorithm 1, lines 2-5); one DVC cell each."""
    episode_length: int = 100
    """steps per episode of the behaviour policy (episodes also end on entering lava)."""
    n_demons: int = 12
    """training goals G_T, one tabular demon each (the paper: 12); drawn per seed among the non-lava states, disjoint
    from the test goals, the same for every b1 cell of a seed."""
    test_goals: int = 25
    """unseen test goals (the paper: 25), drawn per seed like the training goals."""
    b2: int = 1000000
    """demon updates (Algorithm 1, lines 6-10), each on a random transition and a random training goal."""
    horde_lr: float = 0.5
    """the demons' tabular Q-learning step size, in (0, 1]."""
    rank: int = 6
    """n (the paper: 6), at most n_demons."""
    balance: bool = True
    """scale the SVD factors (line 17) so that phi_hat and psi_hat have the same RMS whatever b1: phi_hat * (T /
    G)^(1/4) and psi_hat / (T / G)^(1/4) for M (T, G) (the product is unchanged; without it phi_hat shrinks as 1 /
    sqrt(b1) and psi_hat grows)."""
    b3_min: int = 100
    """smallest b3 checkpoint, in regression steps. The b3 checkpoints are b3_points step counts log-spaced from
    b3_min to b3_max and rounded to multiples of b3_min; they are not a sweep: one training run per seed is scored
    at every checkpoint."""
    b3_max: int = 10000
    """largest b3 checkpoint (the length of the training run), a multiple of b3_min."""
    b3_points: int = 5
    """number of b3 checkpoints, log-spaced from b3_min to b3_max."""
    seeds: int = 3
    """seeds 0..seeds-1 in every cell."""
    lr: float = 0.005
    """Adam learning rate (supplement B)."""
    batch_size: int = 20
    """minibatch size (supplement B)."""
    hidden: int = 128
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = 0.05
    """policy-quality temperature."""

    def validate(self) -> None:
        s = "fig9_horde"
        _int_list(f"{s}.b1", self.b1)
        check_positive_int(f"{s}.episode_length", self.episode_length)
        check_positive_int(f"{s}.n_demons", self.n_demons)
        check_positive_int(f"{s}.test_goals", self.test_goals)
        check_positive_int(f"{s}.b2", self.b2)
        check_half_open_unit(f"{s}.horde_lr", self.horde_lr)
        _validate_common(s, self)
        if self.rank > self.n_demons:
            raise ConfigError(
                f"{s}.rank: rank {self.rank} exceeds the {self.n_demons} columns (n_demons) of the "
                "data matrix; lower it"
            )
        check_positive_int(f"{s}.b3_min", self.b3_min)
        if self.b3_max < self.b3_min:
            raise ConfigError(f"{s}.b3_max: must be >= b3_min = {self.b3_min}, got {self.b3_max}")
        if self.b3_max % self.b3_min:
            raise ConfigError(f"{s}.b3_max: must be a multiple of b3_min = {self.b3_min}, got {self.b3_max}")
        check_positive_int(f"{s}.b3_points", self.b3_points)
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


def fig9_goals(layout: LavaLayout, n_demons: int, n_test: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded, disjoint training goals (n_demons,) and test goals (n_test,) among the non-lava states, each sorted."""
    free = np.flatnonzero(~layout.lava)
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
    world: LavaWorld, goals: np.ndarray, b1: int, b2: int, horde_lr: float, episode_length: int, seed: int
) -> HordeResult:
    """Lines 2-16 of Algorithm 1: a seeded random-walk history, one *tabular* demon per goal trained
    off-policy on b2 random (transition, goal) draws (uvfa.learn.horde.train_horde, over true states: the
    demons are the Horde, not the learner), and M[t, g] = Q_g(s_t, a_t) (uvfa.core.matrix.value_matrix)."""
    from uvfa.core.matrix import value_matrix
    from uvfa.data.experience import random_walk
    from uvfa.learn.horde import draw_updates, train_horde

    history = random_walk(world.mdp, world.layout, int(b1), episode_length, np.random.default_rng([seed, 1]))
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
    layout, mdp, q_star, x = world.layout, world.mdp, world.q_star, world.x
    n_s, n_a = mdp.n_states, mdp.n_actions
    free = np.flatnonzero(~layout.lava)
    x_sa_all = state_action_features(np.repeat(x, n_a, axis=0), np.tile(np.arange(n_a), n_s), n_a)  # (S * A, F + A)
    checkpoints = cfg.checkpoints()
    b3 = int(checkpoints[-1])
    every = math.gcd(*checkpoints.tolist())  # curve points fall on every checkpoint
    rows = []
    for seed in range(cfg.seeds):
        train, test = fig9_goals(layout, cfg.n_demons, cfg.test_goals, seed)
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
class Fig2Config:
    """``fig2_embeddings``: low-rank embeddings of V* and their t-SNE maps (Fig. 2, section 4.1)."""

    env: str = "one_room_7x7"
    """built-in LavaWorld layout (the paper: one room)."""
    gamma: float = 0.9
    """external discount gamma_ext, in (0, 1)."""
    rank: int = 7
    """n of the truncated SVD of the S x G matrix V*(s, g) = max_a Q*_g(s, a) (every state a goal)."""
    perplexity: float = 5.0
    """sklearn t-SNE perplexity (capped at (points - 1) / 3)."""
    tsne_iterations: int = 2000
    """sklearn t-SNE iterations (max_iter), >= 250."""
    tsne_seed: int = 0
    """t-SNE seed (exact method, so the map is a fixed function of the seed)."""

    def validate(self) -> None:
        s = "fig2_embeddings"
        _env(f"{s}.env", self.env)
        check_open_unit(f"{s}.gamma", self.gamma)
        check_positive_int(f"{s}.rank", self.rank, what="an integer >= 1")
        check_positive(f"{s}.perplexity", self.perplexity)
        if self.tsne_iterations < 250:
            raise ConfigError(f"{s}.tsne_iterations: must be >= 250 (sklearn's minimum), got {self.tsne_iterations}")
        check_seed(f"{s}.tsne_seed", self.tsne_seed)


def state_colours(layout: LavaLayout) -> np.ndarray:
    """(S, 4) RGBA: a colour per state from its position (row: red, column: blue, room: green); lava black.

    The same array colours a state and the goal that is that state, so the panels of Fig. 2 correspond."""
    rooms, r, c = (layout.cells[:, i].astype(np.float64) for i in range(3))
    red = 0.1 + 0.8 * r / max(layout.height - 1, 1)
    blue = 0.1 + 0.8 * c / max(layout.width - 1, 1)
    green = 0.2 + 0.6 * rooms / max(layout.n_rooms - 1, 1) if layout.n_rooms > 1 else np.full_like(r, 0.55)
    rgba = np.stack([red, green, blue, np.ones_like(r)], axis=1)
    rgba[layout.lava, :3] = 0.0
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
    layout, mdp = world.layout, world.mdp
    v = world.q_star.max(axis=2).T  # (S, G): V*_g(s)
    _check_rank(f"{section}.rank", cfg.rank, *v.shape)
    factors = svd_factorise(v, cfg.rank)
    src = np.repeat(np.arange(mdp.n_states), mdp.n_actions)
    dst = mdp.next_state.reshape(-1)
    pairs = np.stack([np.minimum(src, dst), np.maximum(src, dst)], axis=1)
    lava = layout.lava
    edges = np.unique(pairs[(src != dst) & ~lava[src] & ~lava[dst]], axis=0)
    state_xy = np.full((layout.n_states, 2), np.nan)
    state_xy[~lava] = _tsne(factors.phi_hat[~lava], cfg)  # lava rows of V* are all 0: one point, left out
    return {
        "terrain": layout.terrain,
        "cells": layout.cells,
        "lava": lava,
        "v_star": v,
        "phi_hat": factors.phi_hat,
        "psi_hat": factors.psi_hat,
        "state_xy": state_xy,
        "goal_xy": _tsne(factors.psi_hat, cfg),
        "colours": state_colours(layout),
        "edges": edges,
        "singular_values": factors.singular_values,
    }


# ------------------------------------------------------------------------------------------
# Fig. 13: matrix completion of Q* on the 2-room LavaWorld (section 4.1, appendix)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig13Config:
    """``fig13_completion``: the (s, a) x g matrix of Q*, an observed subset, and its rank-n completion (Fig. 13)."""

    env: str = "two_rooms_7x7"
    """built-in LavaWorld layout (two rooms of 7x7)."""
    gamma: float = 0.9
    """external discount gamma_ext, in (0, 1)."""
    rank: int = 7
    """n, the completion rank."""
    sparsity: float = 0.5
    """fraction of the entries hidden, in [0, 1)."""
    method: str = "optspace"
    """completion method: ``optspace`` | ``masked_sgd`` | ``svd_zero_fill``."""
    iterations: int = 200
    """iteration budget of the method (OptSpace at 50, the four-rooms default, has not converged here: 200)."""
    seed: int = 0
    """seed of the mask and the method."""
    tau: float = 0.05
    """policy-quality temperature."""

    def validate(self) -> None:
        s = "fig13_completion"
        _env(f"{s}.env", self.env)
        check_open_unit(f"{s}.gamma", self.gamma)
        check_positive_int(f"{s}.rank", self.rank, what="an integer >= 1")
        check_sparsity(f"{s}.sparsity", self.sparsity)
        check_method(f"{s}.method", self.method)
        check_positive_int(f"{s}.iterations", self.iterations)
        check_seed(f"{s}.seed", self.seed)
        check_positive(f"{s}.tau", self.tau)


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
    mdp = world.mdp
    matrix = q_matrix(world.q_star)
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
        "policy_quality": float(np.nanmean(policy_quality(q_hat, world.q_star, mdp, goals, cfg.tau))),
    }


#: section name -> config class, for uvfa.core.config.from_mapping.
LAVA_EXPERIMENTS = {
    "fig2_embeddings": Fig2Config,
    "lava_fig3_learning_curves": LavaFig3Config,
    "lava_fig7_interpolation": LavaFig7Config,
    "fig9_horde": Fig9Config,
    "fig13_completion": Fig13Config,
}
