"""Ms Pacman: the protocol of the pellet experiment (section 5.2, supplement C, Fig. 10 and Fig. 14 of the paper):
which pellets are goals, and how the UVFA learned from a Horde of pellet demons is judged, by value maps and reach
rates.

The ``pacman/dvc.yaml`` pipeline, its stages reading ``pacman/params.yaml`` (the configs:
:mod:`uvfa.learn.pacman_config`), is built from pure functions of arrays, configs and seeded generators:

- the log: :func:`uvfa.data.pacman_log.generate` (Algorithm 1, lines 2-5), read back as a frame store by
  :func:`uvfa.data.replay.load_replay`;
- the goals: :func:`split_pellets` draws the training and test pellets (:func:`uvfa.envs.ms_pacman.pellet_cell`
  places each on the grid of Pacman positions it is eaten from);
- Horde, matrix and regression (lines 6-24): :mod:`uvfa.learn.pacman` (the networks: :mod:`uvfa.models.pacman`;
  the Horde split over Ray: :mod:`uvfa.cluster.horde`);
- evaluate (this module): value maps V(c, g) = max_a Q(c, a, g) over the legal cells c (:func:`uvfa_maps`,
  :func:`demon_maps`), their agreement (:func:`map_mse`, :func:`map_correlation`), the UVFA's ceiling and floor
  on a Horde (:func:`span_q`, :func:`goal_blind_psi`), and reach rates of soft-max policies (:func:`reach_runs`,
  :class:`ReachJob`), with Wilson intervals (:func:`wilson_interval`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd
import torch
from torch import nn
from tqdm import tqdm

from uvfa.core.errors import InputError
from uvfa.data.io import read_json, read_parquet
from uvfa.envs import ms_pacman as mp
from uvfa.learn.neural_horde import demon_values
from uvfa.learn.pacman import conv_phi, load_horde, load_tabular_horde
from uvfa.models.pacman import PsiMLP
from uvfa.models.state import load_state

__all__ = [
    "FIGURE_PELLETS",
    "GHOSTS",
    "POLICIES",
    "horde_spec",
    "load_demons",
    "load_uvfa",
    "pellet_starts",
    "reach_intervals",
    "reach_table",
    "read_goals",
    "run_seed",
    "Policy",
    "ReachJob",
    "ReachRuns",
    "demon_maps",
    "demon_q_cells",
    "draw_starts",
    "goal_blind_psi",
    "map_correlation",
    "map_mse",
    "nearest",
    "network_policy",
    "random_policy",
    "reach_env",
    "reach_runs",
    "run_reach_job",
    "run_reach_jobs",
    "softmax_sample",
    "span_q",
    "split_pellets",
    "table_policy",
    "uvfa_maps",
    "uvfa_q",
    "wilson_interval",
]

N_ACTIONS = len(mp.ACTIONS)


# ---------------------------------------------------------------------------------------------
# Pellets
# ---------------------------------------------------------------------------------------------


def split_pellets(n_train: int, n_test: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Training and test pellets, each sorted: a uniform draw of n_train of the 150, then n_test of the rest (section 5.2)."""
    perm = rng.permutation(mp.N_PELLETS)
    return np.sort(perm[:n_train]), np.sort(perm[n_train : n_train + n_test])


# ---------------------------------------------------------------------------------------------
# Value maps
# ---------------------------------------------------------------------------------------------


def uvfa_q(phi_table: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Q(c, a, g) = phi(c, a) . psi(g): phi_table (C, A, n), psi (G, n) -> (G, C, A) (section 3, h = dot)."""
    return np.einsum("can,gn->gca", phi_table, psi)


def uvfa_maps(phi_table: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Value maps V(c, g) = max_a Q(c, a, g) of the UVFA: (G, C) (Fig. 10)."""
    return uvfa_q(phi_table, psi).max(axis=2)


def demon_q_cells(model: nn.Module, observations: np.ndarray, device: torch.device, chunk: int = 256) -> np.ndarray:
    """Every demon's action values Q_g(o_c, a) at N observations (N, 4, 84, 84) uint8: (G, N, A) float64."""
    table = torch.as_tensor(observations)
    q = demon_values(model, lambda idx: table[torch.as_tensor(idx)], np.arange(len(observations)), chunk=chunk)
    return q.transpose(1, 0, 2).astype(np.float64)


def demon_maps(model: nn.Module, observations: np.ndarray, device: torch.device, chunk: int = 256) -> np.ndarray:
    """Value maps max_a Q_g(o_c, a) of every demon at N observations (N, 4, 84, 84) uint8: (G, N) float64."""
    return demon_q_cells(model, observations, device, chunk).max(axis=2)


def span_q(q_train: np.ndarray, q_target: np.ndarray) -> np.ndarray:
    """Each target table q_target[k] (C, A) replaced by its least-squares fit sum_i w_ki q_train[i] from the training
    demons' tables q_train (G, C, A): (K, C, A).

    The state half of the UVFA is the factorisation of the training demons' values (section 4.1, phi_hat = U_n
    sqrt(S_n)), so for any psi(g) the UVFA's Q(c, a, g) = phi(c, a) . psi(g) lies in the span of the G training
    demons' Q tables, at every rank n <= G. This is the best such Q for g in squared error over the (cell, action)
    entries: what the UVFA could reach with a perfect psi, its ceiling on this Horde.
    """
    q_train, q_target = np.asarray(q_train, dtype=np.float64), np.asarray(q_target, dtype=np.float64)
    if q_train.ndim != 3 or q_target.ndim != 3 or q_train.shape[1:] != q_target.shape[1:]:
        raise ValueError(
            f"q_train (G, C, A) and q_target (K, C, A) must share (C, A), got {q_train.shape} and {q_target.shape}"
        )
    basis = q_train.reshape(len(q_train), -1).T  # (C * A, G)
    w = np.linalg.lstsq(basis, q_target.reshape(len(q_target), -1).T, rcond=None)[0]  # (G, K)
    return (basis @ w).T.reshape(q_target.shape)


def goal_blind_psi(psi_train: np.ndarray) -> np.ndarray:
    """A psi that knows nothing of the goal: every pellet gets the training pellets' mean embedding, (G, n) -> (n,).

    The floor of what the embedding adds, as :func:`uvfa.core.metrics.split_floors`'s goal-blind psi (which gives
    every goal the training goals' mean values): phi(c, a) . mean_g psi(g) is the mean over the training pellets of
    the UVFA's Q(c, a, g) (section 3, h = dot is linear in psi), one Q table for every goal.
    """
    psi_train = np.asarray(psi_train, dtype=np.float64)
    if psi_train.ndim != 2 or psi_train.shape[0] < 1:
        raise ValueError(f"psi_train must be (G, n) with G >= 1 training pellets, got {psi_train.shape}")
    return psi_train.mean(axis=0)


def map_mse(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean over cells of the squared difference of two (G, C) value maps: (G,)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"maps must be equal (G, C) arrays, got {a.shape} and {b.shape}")
    return ((a - b) ** 2).mean(axis=1)


def map_correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson correlation over cells of two (G, C) value maps, per goal: (G,) (nan where a map is constant)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"maps must be equal (G, C) arrays, got {a.shape} and {b.shape}")
    da, db = a - a.mean(axis=1, keepdims=True), b - b.mean(axis=1, keepdims=True)
    den = np.sqrt((da * da).sum(axis=1) * (db * db).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (da * db).sum(axis=1) / den, np.nan)


def wilson_interval(successes, n, z: float = 1.959963984540054) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial proportion, 95% by default: (low, high), each shaped like successes."""
    k, n = np.asarray(successes, dtype=np.float64), np.asarray(n, dtype=np.float64)
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n):
        raise ValueError("need n >= 1 and 0 <= successes <= n")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def nearest(features: np.ndarray, among: np.ndarray) -> np.ndarray:
    """(G,) index into ``among`` (K, F) of the row nearest (Euclidean) each row of ``features`` (G, F)."""
    d = ((np.asarray(features)[:, None, :] - np.asarray(among)[None, :, :]) ** 2).sum(axis=2)
    return d.argmin(axis=1)


# ---------------------------------------------------------------------------------------------
# Reach rate
# ---------------------------------------------------------------------------------------------

#: policy(obs (4, 84, 84) uint8, info dict, rng) -> action in 0..3
Policy = Callable[[np.ndarray, dict, np.random.Generator], int]


def softmax_sample(q: np.ndarray, tau: float, rng: np.random.Generator) -> int:
    """An action drawn from pi(a) proportional to exp(Q(a) / tau), q: (A,) (supplement A's soft-max policy)."""
    z = (np.asarray(q, dtype=np.float64) - np.max(q)) / tau
    p = np.exp(z)
    c = np.cumsum(p / p.sum())
    return int(min(np.searchsorted(c, rng.random(), side="right"), len(c) - 1))


def random_policy() -> Policy:
    """The uniform random policy over the 4 actions."""
    return lambda obs, info, rng: int(rng.integers(N_ACTIONS))


def table_policy(q_cells: np.ndarray, tau: float) -> Policy:
    """Soft-max of a tabular Q over cells, q_cells (C, A) (the UVFA with tabular phi), at Pacman's ``info['cell']``."""
    q_cells = np.asarray(q_cells, dtype=np.float64)
    return lambda obs, info, rng: softmax_sample(q_cells[int(info["cell"])], tau, rng)


def network_policy(q_fn: Callable[[torch.Tensor], torch.Tensor], tau: float, device: torch.device) -> Policy:
    """Soft-max of q_fn((1, 4, 84, 84) uint8) -> (1, A) at the observation (a demon, or a conv-phi UVFA)."""

    def policy(obs, info, rng):
        with torch.no_grad():
            q = q_fn(torch.as_tensor(obs[None]).to(device))[0].double().cpu().numpy()
        return softmax_sample(q, tau, rng)

    return policy


@dataclass(frozen=True)
class ReachRuns:
    """reached (n,) bool: the pellet was eaten within max_steps; steps (n,) int: steps taken (to the
    pellet when reached); lost (n,) bool: a life was lost first."""

    reached: np.ndarray
    steps: np.ndarray
    lost: np.ndarray

    @property
    def rate(self) -> float:
        return float(self.reached.mean()) if len(self.reached) else float("nan")


def draw_starts(
    env, pellet: int, n: int, rng: np.random.Generator, cells: np.ndarray, max_tries: int = 10000
) -> np.ndarray:
    """(n, 2) start cells (x, y) drawn uniformly from ``cells`` (N, 2) whose restart leaves ``pellet``
    in place (a restart on the pellet would eat it in the restart's NOOP step)."""
    out = []
    for _ in range(max_tries):
        if len(out) == n:
            break
        x, y = (int(v) for v in cells[rng.integers(len(cells))])
        _, info = env.reset(options={"cell": (x, y)})
        if info["pellets"][pellet]:
            out.append((x, y))
    if len(out) < n:
        raise ValueError(f"found only {len(out)} of {n} start cells that leave pellet {pellet} in place")
    return np.array(out, dtype=np.int64).reshape(n, 2)


def reach_runs(
    env, policy: Policy, pellet: int, starts: np.ndarray, max_steps: int, rng: np.random.Generator
) -> ReachRuns:
    """Run ``policy`` from each start (n, 2) until ``pellet`` is eaten, a life is lost, or max_steps pass.

    env: a :class:`uvfa.envs.ms_pacman.MsPacmanEnv` (ghosts active as in the game) or anything with its
    reset(options={'cell'}) / step interface and ``info['pellets']`` (150,) bool. The pellet counts
    as reached on the step its bit clears (supplement C's pseudo-reward), also when a life is lost
    on that step.
    """
    n = len(starts)
    reached = np.zeros(n, dtype=bool)
    lost = np.zeros(n, dtype=bool)
    taken = np.zeros(n, dtype=np.int64)
    for i, (x, y) in enumerate(tqdm(np.asarray(starts), desc="reach", unit="start", disable=None, leave=False)):
        obs, info = env.reset(options={"cell": (int(x), int(y))})
        if not info["pellets"][pellet]:
            raise ValueError(f"start {(int(x), int(y))} eats pellet {pellet} in its restart; use draw_starts")
        for step in range(1, max_steps + 1):
            obs, _, terminated, _, info = env.step(policy(obs, info, rng))
            taken[i] = step
            if not info["pellets"][pellet]:
                reached[i] = True
                break
            if terminated:
                lost[i] = True
                break
    return ReachRuns(reached, taken, lost)


@dataclass(frozen=True)
class ReachJob:
    """One set of reach runs whose policy is data, so that it can play in another process.

    pellet: the goal; starts (n, 2): start cells (x, y); q_cells (C, A): the soft-max policy's Q over the legal
    cells (:func:`table_policy`, temperature ``tau``), or None for the uniform random policy; max_steps; seed: the
    seed sequence of the runs' draws (np.random.default_rng(seed)); ghosts: ``active`` | ``frozen``
    (:class:`uvfa.envs.ms_pacman.MsPacmanEnv`).
    """

    pellet: int
    starts: np.ndarray
    q_cells: np.ndarray | None
    tau: float
    max_steps: int
    seed: tuple[int, ...]
    ghosts: str


@functools.cache
def reach_env(max_steps: int, ghosts: str) -> mp.MsPacmanEnv:
    """The :class:`uvfa.envs.ms_pacman.MsPacmanEnv` of reach runs (episode_length = max_steps), one per process and
    setting (each costs an ALE start-up). Every reset restores the frame-260 state, so sharing it changes no run."""
    return mp.MsPacmanEnv(episode_length=max_steps, ghosts=ghosts)


def run_reach_job(job: ReachJob) -> ReachRuns:
    """:func:`reach_runs` of ``job`` in an env of this process (made once per (max_steps, ghosts))."""
    policy = random_policy() if job.q_cells is None else table_policy(job.q_cells, job.tau)
    env = reach_env(job.max_steps, job.ghosts)
    return reach_runs(env, policy, job.pellet, job.starts, job.max_steps, np.random.default_rng(list(job.seed)))


def run_reach_jobs(jobs: list[ReachJob], workers: int) -> list[ReachRuns]:
    """Every job's runs, in job order, on ``workers`` processes (spawned: each imports the library afresh and
    makes its own emulators); 1 plays them here. The result does not depend on ``workers``."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if workers == 1 or len(jobs) <= 1:
        return [run_reach_job(job) for job in jobs]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(run_reach_job, jobs))


# --- the evaluate stage's inputs and tables (pacman_evaluate, scripts/pacman_psi_probe.py) -------------------


def read_goals(path: str) -> pd.DataFrame:
    """The goals table, checked: 150 pellets in order, split train | test | unused."""
    goals = read_parquet(path, ["pellet", "split", "x", "y", "fx", "fy"])
    if not np.array_equal(goals["pellet"].to_numpy(), np.arange(mp.N_PELLETS)):
        raise InputError(f"{path}: must list the {mp.N_PELLETS} pellets in order")
    if not set(goals["split"]) <= {"train", "test", "unused"} or not {"train", "test"} <= set(goals["split"]):
        raise InputError(f"{path}: split must be train, test or unused, with at least one train and one test pellet")
    return goals


# "blind" last, so the other policies keep the run seeds (run_seed: by policy index) of before
POLICIES = ("uvfa", "random", "demon", "nearest", "span", "blind")
GHOSTS = mp.GHOSTS  # active (the game), frozen (parked off the maze: navigation without survival)
FIGURE_PELLETS = 5  # test pellets drawn in value_maps.png (Fig. 10 shows five); the metrics cover all of them


def horde_spec(path: str) -> tuple[np.ndarray, str, str]:
    """pellets, mode and demon kind (tabular | neural) of a horde stage's JSON."""
    spec = read_json(path)
    try:
        return np.array(spec["pellets"], dtype=np.int64), str(spec["mode"]), str(spec.get("demons", "neural"))
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{path}: lacks pellets or mode (rerun its horde stage)") from None


def load_demons(path: str, mode: str, kind: str, n: int, device):
    """(Q tables (G, C, A) or None, network or None) of a saved Horde."""
    if kind == "tabular":
        return load_tabular_horde(path, n), None
    return None, load_horde(path, mode, n, device)


def pellet_starts(env, pellet: int, cfg, cells: np.ndarray) -> np.ndarray:
    """(evaluate.starts, 2) the start cells of a test pellet, the same for every policy (seeded by evaluate.seed)."""
    return draw_starts(env, pellet, cfg.starts, np.random.default_rng([cfg.seed, pellet]), cells)


def run_seed(cfg, pellet: int, policy: int, ghosts: int) -> tuple[int, ...]:
    """The seed sequence of one (pellet, policy index, ghost setting index)'s runs: each run set draws its own."""
    return (cfg.seed, pellet, policy + 1, ghosts)


def reach_table(reach: pd.DataFrame) -> pd.DataFrame:
    """ghosts, policy, rate, low, high, runs: each policy's runs pooled over the test pellets, 95% Wilson interval."""
    rows = []
    for (ghosts, policy), runs in reach.groupby(["ghosts", "policy"], sort=False):
        k, n = int(runs["reached"].sum()), len(runs)
        low, high = wilson_interval(k, n)
        rows.append(
            {"ghosts": ghosts, "policy": policy, "rate": k / n, "low": float(low), "high": float(high), "runs": n}
        )
    return pd.DataFrame(rows, columns=["ghosts", "policy", "rate", "low", "high", "runs"])


def reach_intervals(table: pd.DataFrame) -> dict:
    """{ghosts: {policy: {rate, low, high, runs}}} of :func:`reach_table`'s rows."""
    out: dict = {}
    for row in table.itertuples(index=False):
        out.setdefault(row.ghosts, {})[row.policy] = {
            "rate": row.rate,
            "low": row.low,
            "high": row.high,
            "runs": int(row.runs),
        }
    return out


def load_uvfa(path: str, config_path: str, device):
    """(psi, phi) of the regress stage: phi a (C, A, n) table or a conv phi (uvfa.learn.pacman.conv_phi)."""
    spec = read_json(config_path)
    try:
        rank, kind, hidden, layers = int(spec["rank"]), spec["phi"], int(spec["hidden"]), int(spec["layers"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{config_path}: lacks rank, phi, hidden or layers (rerun pacman_regress)") from None
    state = load_state(path)
    psi = PsiMLP(rank, hidden, layers)
    try:
        psi.load_state_dict({k[4:]: v for k, v in state.items() if k.startswith("psi.")})
        if kind == "tabular":
            phi = state["phi_table"].double().numpy()
            if phi.shape != (len(mp.legal_cells()), 4, rank):
                raise RuntimeError(f"phi_table has shape {tuple(phi.shape)}")
        else:
            phi = conv_phi(rank)
            phi.load_state_dict({k[4:]: v for k, v in state.items() if k.startswith("phi.")})
            phi = phi.to(device).eval()
    except (RuntimeError, KeyError) as exc:
        raise InputError(f"{path}: does not match {config_path} ({str(exc).splitlines()[0]})") from None
    return psi.eval(), phi, kind
