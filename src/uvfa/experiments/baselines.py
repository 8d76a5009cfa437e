"""The field's goal-conditioned baselines beside the UVFA, scored the same way (``baselines``): exact policy quality
(supplement A) of each method's Q(s, a, g) against Q* on training and held-out goals, against the environment
steps it was given.

Methods (:data:`METHODS`), all on the same world, goal split and state / goal features (``state_features``,
``goal_features``):

- ``uvfa_horde``: Algorithm 1 on a log of the uniform random behaviour policy of the given length (lines 2-5):
  one tabular demon per training goal learned off-policy (lines 6-10, uvfa.learn.horde.train_horde), the data
  matrix M[t, g] = Q_g(s_t, a_t) over the log's distinct (s, a) rows (lines 11-16), its rank-n SVD (line 17) and
  the two-stage regression of phi(s, a) and psi(g) onto the factors (lines 18-24): the library path of the root
  pipeline's horde, matrix, factorise and regress stages. Q(s, a, g) = phi(s, a) . psi(g) (line 25).
- ``uvfa_bootstrap``: direct bootstrapping (section 5.3, Equation 1; uvfa.learn.bootstrap.train_bootstrap) of the
  literal Q-form two-stream UVFA on the same log, updated on training goals only: the Fig. 11 learner with its
  settings in experiments/params.yaml (``boot_*``).
- ``her_dqn``: Stable-Baselines3's ``DQN`` over (observation, achieved goal, desired goal) of the goal-env view
  (uvfa.envs.goal_env.GoalEnvView), collecting its own experience, with hindsight relabelling (HER, strategy
  ``future``, ``dqn_n_sampled_goal`` goals) whose relabelled transitions are terminal exactly where the
  pseudo-discount is 0 (uvfa.learn.her.PseudoDiscountHerReplayBuffer);
- ``her_dqn_stock``: the same with SB3's ``HerReplayBuffer`` as shipped (a relabelled success keeps its stored
  done, so its Q bootstraps past the goal);
- ``dqn_goal``: the same DQN and observations without relabelling.

Cells: one DVC cell per run ('world-method') and seed (the matrix of ``runs`` and ``seeds``).

Budgets: ``steps`` lists environment steps. The UVFA methods learn afresh at each budget from the first ``steps``
transitions of one seeded log per seed; each DQN method runs once per seed for max(steps) steps and is scored on
reaching each budget (a learning curve, so its exploration schedule is that of the longest run).

Goals: a seeded ``train_goal_fraction`` of the world's goals (uvfa.envs.world.World.goal_candidates: every goal
but lava) are training goals, the rest held out. The UVFAs' demons and bootstrap updates see training goals only;
the DQN's episodes command training goals only (the view's ``goals``), but HER relabels with achieved goals, which
may be held-out goals.

Scores (:class:`Scorer`): soft-max policy quality (tau) and greedy policy quality (argmax, ties split evenly, the
same normalisation: uvfa.core.policy.greedy_policy_quality) on each split; ``q_max`` (the method's largest Q over
the scored (s, a, g) with s a start of g) beside ``q_star_max``; the floors (uniform random, and a goal-blind Q:
the training goals' mean Q* for every goal) under both policies, and the greedy score of Q* itself
(``greedy_star_*``, above 1 wherever the soft-max of Q* is not greedy). Soft-max quality depends on Q's scale, so
where methods' q_max differ, compare them on greedy quality.

Seeds. For seed ``k``: goal split default_rng([k, 0]) (uvfa.core.goals.split_candidates); log default_rng([k,
11]); Horde draws default_rng([k, 2]); regression and bootstrap models and draws torch seed k; SB3 seed k.
``seconds`` is the wall time of learning one budget (the DQN's: of learning up to it), scoring left out: a
measurement of the machine, so a cell writes it apart from its rows (the ``timings`` extra output) and the report
joins it onto results.csv; every other column is a function of the params and seeds.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.goals import split_candidates
from uvfa.core.policy import evaluate_policy, greedy_policy, quality_of_values, softmax_policy
from uvfa.core.validate import (
    Config,
    Fields,
    check_choice,
    check_half_open_unit,
    check_int_list,
    check_nonempty,
    check_positive_int,
    param,
)
from uvfa.envs.world import NAMED_WORLDS, World, make_world
from uvfa.experiments.common import CellResult, ExperimentFields, Sweep, check_rank, q_table

__all__ = [
    "BASELINES",
    "DQN_METHODS",
    "METHODS",
    "SCORE_COLUMNS",
    "BaselinesConfig",
    "Scorer",
    "baselines_cell",
    "baselines_report",
    "parse_cell",
    "parse_run",
    "summary_table",
]

#: the methods, in the figure's order
METHODS = ("uvfa_horde", "uvfa_bootstrap", "her_dqn", "her_dqn_stock", "dqn_goal")
#: the SB3 methods and their replay's relabelling (uvfa.learn.her.RELABELLINGS)
DQN_METHODS = {"her_dqn": "pseudo_discount", "her_dqn_stock": "stock", "dqn_goal": "none"}
SPLITS = ("train", "held_out")
#: the scores of every row (:meth:`Scorer.scores`)
SCORE_COLUMNS = (
    *(f"{kind}_{split}" for kind in ("policy_quality", "greedy_quality") for split in SPLITS),
    "q_max",
    "q_star_max",
    *(
        f"{floor}_{split}"
        for floor in ("floor_random", "floor_goal_blind", "greedy_floor_goal_blind", "greedy_star")
        for split in SPLITS
    ),
)
FEATURES = ("onehot", "coords")
#: the columns of a cell's timings (its ``timings`` extra output): a row's keys and its ``seconds``
TIMING_KEYS = ("run", "env", "method", "seed", "steps", "seconds")


def parse_run(run: str, param: str = "baselines.runs") -> tuple[str, str]:
    """'world-method' -> (world, method): a world its name alone builds (uvfa.envs.world.NAMED_WORLDS) and one of
    :data:`METHODS`; a ConfigError naming ``param`` otherwise. '-' so that each run names a DVC matrix cell
    (baselines_cell@world-method)."""
    parts = run.split("-") if isinstance(run, str) else []
    if len(parts) != 2 or parts[0] not in NAMED_WORLDS or parts[1] not in METHODS:
        raise ConfigError(
            f"{param}: each run must be 'world-method' with world one of {', '.join(NAMED_WORLDS)} and method one of "
            f"{', '.join(METHODS)}, got {run!r}"
        )
    return parts[0], parts[1]


def check_run(param: str, run: str) -> None:
    parse_run(run, param=param)


def parse_cell(value: str) -> tuple[str, str, int]:
    """A cell's value, 'world-method-seed' (the DVC matrix of ``runs`` and ``seeds`` joins them so) -> (world,
    method, seed)."""
    run, _, seed = value.rpartition("-") if isinstance(value, str) else ("", "", "")
    try:
        world, method = parse_run(run)
    except ConfigError:
        seed = ""
    if not seed.isdigit():
        raise ConfigError(
            f"--value: a baselines cell is 'world-method-seed' (a run of baselines.runs and a seed), got {value!r}"
        )
    return world, method, int(seed)


def check_budgets(param: str, values) -> None:
    """Distinct, ascending step counts >= 1."""
    check_nonempty(param, values, "step count")
    check_int_list(param, values)
    if list(values) != sorted(set(values)):
        raise ConfigError(f"{param}: must be distinct and ascending, got {list(values)}")


def _default_runs() -> tuple[str, ...]:
    return tuple(f"{w}-{m}" for w in ("four_rooms", "two_rooms_10x10", "minigrid_fourrooms") for m in METHODS)


@dataclass(frozen=True)
class BaselinesConfig(Config):
    """``baselines``: the paper's two UVFA learners beside hindsight relabelling and goal-conditioned DQN
    (Stable-Baselines3), exact policy quality against environment steps (the module docstring)."""

    section: ClassVar[str] = "baselines"

    runs: tuple = param(_default_runs(), check_nonempty, "world-method run", check_run)
    """the sweep, "world-method", one DVC cell each: a world its name alone builds (``four_rooms``,
    ``two_rooms_10x10``, ``minigrid_fourrooms``, ...) and a method of :data:`METHODS`."""
    steps: tuple = param((1000, 3162, 10000, 31623, 100000), check_budgets)
    """the budget axis, environment steps, ascending: the UVFAs' log lengths, the points on each DQN run's curve."""
    seeds: tuple = ExperimentFields.seed_sweep(
        (0, 1, 2, 3, 4),
        doc="the second sweep, crossed with ``runs``: one DVC cell per run and seed (baselines_cell@world-method-seed).",
    )
    gamma: float = Fields.gamma()
    train_goal_fraction: float = param(0.75, check_half_open_unit)
    """fraction of the goals that are training goals (a seeded draw per seed), in (0, 1]; the rest are held out."""
    episode_length: int = Fields.episode_length()
    state_features: str = param("onehot", check_choice, FEATURES)
    """every method's state input (uvfa.envs.world.World.features): ``onehot`` | ``coords``."""
    goal_features: str = param("coords", check_choice, FEATURES)
    """every method's goal input (World.goal_features), which is what lets a method generalise to held-out goals:
    ``coords`` | ``onehot``."""
    tau: float = Fields.tau()
    # --- uvfa_horde: the root pipeline's defaults, except the demon updates
    horde_updates: int = param(10_000_000, check_positive_int)
    """demon updates (Algorithm 1, lines 6-10), each on a random transition of the log and a random training goal."""
    horde_lr: float = param(0.5, check_half_open_unit)
    """the demons' tabular Q-learning step size, in (0, 1]."""
    rank: int = Fields.rank(7, suffix=" (the root pipeline's factorise.rank)")
    regress_steps: int = param(10000, check_positive_int)
    """two-stage regression updates (lines 18-24; the root pipeline's regress.steps)."""
    regress_lr: float = Fields.lr()
    regress_batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    # --- uvfa_bootstrap: the Fig. 11 learner as experiments/params.yaml runs it
    boot_steps: int = param(10000, check_positive_int)
    """bootstrap updates (Equation 1; Fig. 11's steps)."""
    boot_batch_size: int = param(24, check_positive_int)
    """transitions per bootstrap update (Fig. 11's batch_size)."""
    boot_goal_batch: int = param(64, check_positive_int)
    """training goals per bootstrap update, shared by its transitions (Fig. 11's goal_batch)."""
    boot_lr: float = param(0.001, check_half_open_unit)
    """Adam's learning rate of the bootstrap updates (Fig. 11's lr)."""
    boot_rank: int = param(7, check_positive_int)
    """embedding size of the bootstrapped two-stream UVFA (Fig. 11's rank); h = gamma ** distance."""
    # --- the DQN methods (uvfa.learn.her.DqnConfig), chosen on four_rooms seed 0 (experiments/README.md)
    dqn_lr: float = param(0.001, check_half_open_unit)
    """Adam's learning rate."""
    dqn_buffer_size: int = param(100000, check_positive_int)
    """replay capacity, in transitions."""
    dqn_learning_starts: int = param(1000, check_positive_int)
    """environment steps before the first update."""
    dqn_batch_size: int = param(64, check_positive_int)
    """transitions per update (HER: real and relabelled)."""
    dqn_train_freq: int = param(4, check_positive_int)
    """environment steps between updates."""
    dqn_target_update_interval: int = param(1000, check_positive_int)
    """environment steps between target network copies."""
    dqn_exploration_fraction: float = param(0.2, check_half_open_unit)
    """fraction of max(steps) over which epsilon decays linearly from 1 to dqn_exploration_final_eps."""
    dqn_exploration_final_eps: float = param(0.05, check_half_open_unit)
    """the final epsilon of epsilon-greedy exploration."""
    dqn_hidden: int = param(256, check_positive_int)
    """width of the Q network's one hidden layer."""
    dqn_n_sampled_goal: int = param(4, check_positive_int)
    """HER's relabelled goals per real transition (strategy future)."""

    def dqn_config(self):
        """The DQN methods' hyperparameters as uvfa.learn.her.DqnConfig."""
        from uvfa.learn.her import DqnConfig

        return DqnConfig(
            learning_rate=self.dqn_lr,
            buffer_size=self.dqn_buffer_size,
            learning_starts=self.dqn_learning_starts,
            batch_size=self.dqn_batch_size,
            train_freq=self.dqn_train_freq,
            target_update_interval=self.dqn_target_update_interval,
            exploration_fraction=self.dqn_exploration_fraction,
            exploration_final_eps=self.dqn_exploration_final_eps,
            hidden=(self.dqn_hidden,),
            n_sampled_goal=self.dqn_n_sampled_goal,
        )


# --- the scorer --------------------------------------------------------------------------------------------------


class Scorer:
    """Exact scores of a learned Q (G, S, A) over ``goals = concat(train, held_out)`` against the world's Q*
    (supplement A), with the solves that do not depend on the learner (Q*'s soft-max policy, the uniform policy, the
    floors) done once. :meth:`scores` returns :data:`SCORE_COLUMNS`."""

    def __init__(self, world: World, train: np.ndarray, held_out: np.ndarray, tau: float):
        self.mdp, self.tau = world.mdp, tau
        self.splits = {"train": np.asarray(train, dtype=np.int64), "held_out": np.asarray(held_out, dtype=np.int64)}
        self.goals = np.concatenate(list(self.splits.values()))
        self.q_star = world.q_star[self.goals]  # (G, S, A)
        achieved = world.mdp.goal_of(np.arange(world.n_states))
        # the start pairs of supplement A: s non-terminal and not achieving g
        self.starts = (np.asarray(self.mdp.gamma_ext)[None, :] != 0) & (achieved[None, :] != self.goals[:, None])
        self.v_star = evaluate_policy(self.mdp, self.goals, softmax_policy(self.q_star, tau))
        self.v_rand = evaluate_policy(self.mdp, self.goals, np.full_like(self.q_star, 1.0 / self.mdp.n_actions))
        blind = np.broadcast_to(self.q_star[: len(train)].mean(axis=0), self.q_star.shape)  # the goal-blind Q
        fixed = {
            "floor_random": self._per_split(self.v_rand),
            "floor_goal_blind": self._per_split(self._values(blind, "softmax")),
            "greedy_floor_goal_blind": self._per_split(self._values(blind, "greedy")),
            "greedy_star": self._per_split(self._values(self.q_star, "greedy")),
        }
        self.fixed = {f"{name}_{split}": value for name, per in fixed.items() for split, value in per.items()}

    def _values(self, q: np.ndarray, policy: str) -> np.ndarray:
        pi = softmax_policy(q, self.tau) if policy == "softmax" else greedy_policy(q)
        return evaluate_policy(self.mdp, self.goals, pi)

    def _per_split(self, v: np.ndarray) -> dict:
        """Mean policy quality of values v (G, S) on each split (NaN-aware over goals)."""
        quality = quality_of_values(v, self.v_star, self.v_rand, self.goals, self.mdp.achieved)
        out, lo = {}, 0
        for split, goals in self.splits.items():
            part = quality[lo : lo + len(goals)]
            out[split] = float(np.nanmean(part)) if np.isfinite(part).any() else math.nan
            lo += len(goals)
        return out

    def scores(self, q_hat: np.ndarray) -> dict:
        """:data:`SCORE_COLUMNS` of ``q_hat`` (G, S, A), rows in ``self.goals`` order."""
        q_hat = np.asarray(q_hat, dtype=np.float64)
        if q_hat.shape != self.q_star.shape:
            raise ValueError(f"q_hat must be (G, S, A) = {self.q_star.shape}, got {q_hat.shape}")
        soft, greedy = self._per_split(self._values(q_hat, "softmax")), self._per_split(self._values(q_hat, "greedy"))
        starts = np.broadcast_to(self.starts[:, :, None], q_hat.shape)
        return {
            **{f"policy_quality_{s}": soft[s] for s in SPLITS},
            **{f"greedy_quality_{s}": greedy[s] for s in SPLITS},
            "q_max": float(q_hat[starts].max()),
            "q_star_max": float(self.q_star[starts].max()),
            **self.fixed,
        }


# --- the methods -------------------------------------------------------------------------------------------------


def _uvfa_horde(cfg: BaselinesConfig, world: World, history, train: np.ndarray, x_goals: np.ndarray, seed: int):
    """Algorithm 1 on ``history`` (lines 6-25): (G_T + G_H, S, A) Q over the scored goals (x_goals their features)."""
    import torch

    from uvfa.core.factorise import svd_factorise
    from uvfa.core.matrix import distinct_rows, value_matrix
    from uvfa.learn.horde import draw_updates, train_horde
    from uvfa.learn.training import train_two_stage
    from uvfa.models.architectures import build_uvfa
    from uvfa.models.networks import state_action_features

    n_s, n_a = world.n_states, world.n_actions
    t_draws, g_draws = draw_updates(len(history), len(train), cfg.horde_updates, np.random.default_rng([seed, 2]))
    q = train_horde(history, train, n_s, n_a, cfg.horde_lr, t_draws, g_draws, progress=False)  # lines 6-10
    first, _ = distinct_rows(history.state, history.action, n_a)
    s_t, a_t = history.state[first], history.action[first]
    matrix = value_matrix(q, s_t, a_t)  # lines 11-16: (K, G_T)
    check_rank("baselines.rank", cfg.rank, *matrix.shape)
    factors = svd_factorise(matrix, cfg.rank)  # line 17
    x_s = world.features(cfg.state_features)
    x_phi = state_action_features(x_s[s_t], a_t, n_a)
    generator = torch.Generator().manual_seed(seed)
    model = build_uvfa(
        "two_stream", "V", "dot", x_phi.shape[1], x_goals.shape[1], None, cfg.rank, cfg.hidden, generator=generator
    )  # phi over (s, a) rows, as the root regress stage builds it
    train_two_stage(
        model,
        x_phi,
        factors.phi_hat.astype(np.float32),
        x_goals[: len(train)],
        factors.psi_hat.astype(np.float32),
        cfg.regress_steps,
        generator=generator,
        lr=cfg.regress_lr,
        batch_size=cfg.regress_batch_size,
        eval_every=cfg.regress_steps,
        fused_adam=True,
        compiled=True,
    )  # lines 18-24
    x_sa_all = state_action_features(np.repeat(x_s, n_a, axis=0), np.tile(np.arange(n_a), n_s), n_a)
    return q_table(model, x_sa_all, x_goals).reshape(len(x_goals), n_s, n_a)  # line 25


def _uvfa_bootstrap(cfg: BaselinesConfig, world: World, history, train: np.ndarray, x_goals: np.ndarray, seed: int):
    """Equation 1 on ``history``, updated on the training goals: (G, S, A) Q over the scored goals."""
    import torch

    from uvfa.learn.bootstrap import BootstrapConfig, train_bootstrap
    from uvfa.models.architectures import build_uvfa

    x_s = world.features(cfg.state_features)
    model = build_uvfa(
        "two_stream",
        "Q",
        "distance",
        x_s.shape[1],
        x_goals.shape[1],
        world.n_actions,
        cfg.boot_rank,
        cfg.hidden,
        gamma=cfg.gamma,
        generator=torch.Generator().manual_seed(seed),
    )
    boot = BootstrapConfig(
        steps=cfg.boot_steps,
        batch_size=cfg.boot_batch_size,
        goal_batch=cfg.boot_goal_batch,
        lr=cfg.boot_lr,
        compiled=True,
    )
    train_bootstrap(
        model,
        history,
        x_s,
        x_goals[: len(train)],
        train,
        boot,
        generator=torch.Generator().manual_seed(seed),
        eval_every=cfg.boot_steps,
        progress=False,
    )
    return q_table(model, x_s, x_goals)


UVFA_METHODS = {"uvfa_horde": _uvfa_horde, "uvfa_bootstrap": _uvfa_bootstrap}


def _split(cfg: BaselinesConfig, world: World, seed: int) -> tuple[np.ndarray, np.ndarray]:
    candidates = world.goal_candidates(False)
    # split_candidates refuses a fraction that leaves no training or no held-out goal, naming the param
    return split_candidates(candidates, cfg.train_goal_fraction, [seed, 0], "baselines.train_goal_fraction")


def baselines_cell(cfg: BaselinesConfig, value: str) -> CellResult:
    """One run ('world-method') and seed, every budget: a row per budget with ``run``, ``env``, ``method``,
    ``seed``, ``steps`` and :data:`SCORE_COLUMNS`; the ``timings`` extra output holds each row's keys and
    ``seconds``. ``value``: 'world-method-seed' (:func:`parse_cell`)."""
    import torch

    from uvfa.data.experience import random_walk, with_goals

    world_name, method, seed = parse_cell(value)
    torch.set_num_threads(1)  # small MLPs, small minibatches: threads cost more than they give
    torch.set_flush_denormal(True)  # as the root regress stage: Adam's moments sink into slow subnormals otherwise
    world = make_world(world_name, None, cfg.gamma)
    x_goals_all = world.goal_features(cfg.goal_features)
    train, held = _split(cfg, world, seed)
    goals = np.concatenate([train, held])
    scorer = Scorer(world, train, held, cfg.tau)
    base = {"run": f"{world_name}-{method}", "env": world_name, "method": method, "seed": seed}
    rows = []
    if method in UVFA_METHODS:
        log = random_walk(world.mdp, world, cfg.steps[-1], cfg.episode_length, np.random.default_rng([seed, 11]))
        log = with_goals(log, world.mdp.achieved)
        for steps in cfg.steps:
            start = time.perf_counter()
            prefix = _prefix(log, int(steps))
            q_hat = UVFA_METHODS[method](cfg, world, prefix, train, x_goals_all[goals], seed)
            seconds = time.perf_counter() - start
            rows.append({**base, "steps": int(steps), **scorer.scores(q_hat), "seconds": seconds})
    else:
        rows.extend(_dqn_rows(cfg, world, method, train, goals, scorer, base, seed))
    timings = pd.DataFrame([{k: r.pop(k) if k == "seconds" else r[k] for k in TIMING_KEYS} for r in rows])
    return CellResult(rows, {"timings": timings})


def _prefix(history, n: int):
    """The first ``n`` transitions of a History."""
    from dataclasses import fields, replace

    cut = {
        f.name: getattr(history, f.name)[:n]
        for f in fields(history)
        if isinstance(getattr(history, f.name), np.ndarray)
    }
    return replace(history, **cut)


def _dqn_rows(cfg, world, method, train, goals, scorer, base, seed) -> list[dict]:
    """One SB3 run of ``method`` for max(steps), a row at each budget on the way."""
    from uvfa.envs.goal_env import GoalEnvView
    from uvfa.learn.her import dqn_q_table, train_goal_dqn

    view = GoalEnvView(world, cfg.state_features, cfg.goal_features, max_episode_steps=cfg.episode_length, goals=train)
    rows = []

    def on_checkpoint(model, steps, seconds):
        q_hat = dqn_q_table(model, view, goals)
        rows.append({**base, "steps": int(steps), **scorer.scores(q_hat), "seconds": seconds})

    train_goal_dqn(view, cfg.dqn_config(), DQN_METHODS[method], cfg.gamma, seed, cfg.steps, on_checkpoint)
    return rows


# --- the report --------------------------------------------------------------------------------------------------


#: the greedy training quality whose first budget the table gives (``steps_to_half``)
HALF = 0.5


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per world and method, one row: at the largest budget, the mean, min and max over seeds of each score (and of
    ``seconds``); and ``steps_to_half``, the smallest budget at which the mean over seeds of greedy quality on
    training goals reaches :data:`HALF` (NaN: none does)."""
    last = results[results["steps"] == results["steps"].max()]
    cols = [c for c in SCORE_COLUMNS if not c.startswith(("floor", "greedy_floor", "greedy_star"))] + ["seconds"]
    grouped = last.groupby(["env", "method"], sort=False)[cols]
    out = pd.concat({"mean": grouped.mean(), "min": grouped.min(), "max": grouped.max()}, axis=1)
    out.columns = [f"{col}_{stat}" for stat, col in out.columns]
    curve = results.groupby(["env", "method", "steps"], sort=False)["greedy_quality_train"].mean().reset_index()
    reached = curve[curve["greedy_quality_train"] >= HALF].groupby(["env", "method"], sort=False)["steps"].min()
    out["steps_to_half"] = reached.reindex(out.index).astype(float)
    return out.reset_index()


def baselines_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """The figure (greedy and soft-max quality against steps, a panel per world and split) and the table at the
    largest budget (``table.csv`` and ``table.md``) beside results.csv in ``out``."""
    from uvfa.data.io import write_csv
    from uvfa.plots import baselines as baseline_plots

    baseline_plots.quality_curves(out / "baselines.png", results, METHODS)
    table = summary_table(results)
    write_csv(out / "table.csv", table)
    (out / "table.md").write_text(baseline_plots.markdown_table(table, results), encoding="utf-8")


def with_timings(results: pd.DataFrame, cell_files) -> pd.DataFrame:
    """The collected rows with each row's ``seconds`` (from the cells' timings) joined on."""
    from uvfa.data.io import read_csvs

    keys = [k for k in TIMING_KEYS if k != "seconds"]
    timings = read_csvs(cell_files("_timings"))
    merged = results.merge(timings, on=keys, how="left", validate="one_to_one")
    if merged["seconds"].isna().any():
        raise InputError("baselines: a row has no timing in its cell's _timings.csv")
    return merged


#: the sweep of this protocol (uvfa.experiments.registry lists it)
BASELINES = Sweep(
    BaselinesConfig,
    "runs",
    str,
    baselines_cell,
    "run",
    "{}.csv",
    "baselines",
    ("env", "method", "seed", "steps"),
    baselines_report,
    ("timings",),
    with_timings,
    ("seeds",),
)
