"""Ms Pacman pipeline (pacman/dvc.yaml): library functions on hand-made arrays, and a tiny end to end
`cd pacman && dvc repro` (a few hundred frames, two training demons) in a temp copy of the repo."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from dvc_repo import BIN, CHECK, ROOT, copy_project, dvc, ran, ran_after_params_edit, unknown_section_fails_repro

from uvfa.core.errors import ConfigError
from uvfa.data.replay import load_replay
from uvfa.envs import ms_pacman as mp
from uvfa.experiments.pacman import (
    random_policy,
    reach_runs,
    softmax_sample,
    split_pellets,
    uvfa_maps,
    uvfa_q,
)
from uvfa.learn.neural_horde import SharedTorsoHorde, mlp_torso
from uvfa.learn.pacman import demon_matrix, pellet_targets, tabular_phi
from uvfa.learn.pacman_config import HordeConfig, PelletsConfig, config_from

STAGES = [CHECK, "generate", "horde", "reference", "matrix", "factorise", "regress", "evaluate"]

TINY = {
    "generate": {"steps": 300, "episode_length": 60, "seed": 0},
    "pellets": {"train": 2, "test": 1, "seed": 3},
    "compute": {"device": "cpu", "threads": 1},
    "horde": {"updates": 8, "batch_size": 4, "target_update_every": 4, "log_every": 4, "tabular_updates": 2000},
    "factorise": {"rank": 2},
    "regress": {"steps": 40, "log_every": 10},
    "evaluate": {"starts": 2, "max_steps": 10},
}


# ---------------------------------------------------------------------------------------------
# Library, on hand-made arrays
# ---------------------------------------------------------------------------------------------


def test_demon_matrix_matches_a_loop():
    gen = torch.Generator().manual_seed(0)
    model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 4, generator=gen)
    obs = torch.rand(11, 6, generator=gen)
    action = np.array([0, 1, 2, 3, 3, 2, 1, 0, 0, 1, 2])
    m = demon_matrix(model, lambda idx: obs[torch.as_tensor(idx)], action, chunk=4)
    assert m.shape == (11, 3)
    with torch.no_grad():
        loop = np.array([[float(model(obs[t : t + 1])[0, g, action[t]]) for g in range(3)] for t in range(11)])
    np.testing.assert_allclose(m, loop, rtol=1e-6, atol=1e-7)


def test_pellet_targets_per_goal():
    before = np.ones((4, mp.N_PELLETS), dtype=bool)
    after = before.copy()
    after[0, 5] = False  # pellet 5 eaten on step 0
    before[1, 5] = after[1, 5] = False  # ... and gone after
    after[2, 7] = False  # pellet 7 eaten on step 2, a life lost on the same step
    steps = SimpleNamespace(
        pellets_before=before, pellets_after=after, terminated=np.array([False, False, True, False])
    )
    r, d = pellet_targets(steps, np.array([5, 7, 9]), 0.95)
    assert r.dtype == d.dtype == np.float32
    np.testing.assert_array_equal(r, [[1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 0]])
    np.testing.assert_allclose(d, [[0, 0.95, 0.95], [0, 0.95, 0.95], [0, 0, 0], [0.95, 0.95, 0.95]])


def test_split_pellets_is_seeded_disjoint_and_sorted():
    train, test = split_pellets(29, 5, np.random.default_rng(3))
    again = split_pellets(29, 5, np.random.default_rng(3))
    assert len(train) == 29 and len(test) == 5 and not set(train) & set(test)
    assert np.array_equal(train, np.sort(train)) and np.array_equal(test, again[1]) and np.array_equal(train, again[0])


def test_every_pellet_is_eaten_from_a_legal_cell():
    rc = mp.pellet_cell(np.arange(mp.N_PELLETS))
    legal = {tuple(c) for c in mp.legal_cells().tolist()}
    assert all((int(mp.GRID_X[c]), int(mp.GRID_Y[r])) in legal for c, r in rc)


def test_tabular_phi_is_the_mean_per_cell_action():
    cell = np.array([0, 0, 0, 2, 2])
    action = np.array([1, 1, 3, 0, 0])
    phi_hat = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0], [9.0, 10.0]])
    table, counts = tabular_phi(cell, action, phi_hat, n_cells=4, n_actions=4)
    assert table.shape == (4, 4, 2) and counts[0, 1] == 2 and counts.sum() == 5
    np.testing.assert_allclose(table[0, 1], [2.0, 3.0])
    np.testing.assert_allclose(table[0, 3], [5.0, 6.0])
    np.testing.assert_allclose(table[0, 0], np.mean(phi_hat[:3], axis=0))  # unvisited action: the cell's mean
    np.testing.assert_allclose(table[1, 2], phi_hat.mean(axis=0))  # unvisited cell: the overall mean
    np.testing.assert_allclose(table[2, 0], [8.0, 9.0])


def test_uvfa_maps_match_a_loop():
    rng = np.random.default_rng(0)
    table, psi = rng.normal(size=(5, 4, 3)), rng.normal(size=(2, 3))
    q = uvfa_q(table, psi)
    for g in range(2):
        for c in range(5):
            for a in range(4):
                assert q[g, c, a] == pytest.approx(table[c, a] @ psi[g])
    np.testing.assert_allclose(uvfa_maps(table, psi), q.max(axis=2))


def test_softmax_sample_follows_the_values():
    rng = np.random.default_rng(0)
    assert {softmax_sample(np.array([0.0, 1.0, 0.2, 0.1]), 1e-3, rng) for _ in range(50)} == {1}
    draws = np.array([softmax_sample(np.zeros(4), 0.01, rng) for _ in range(4000)])
    assert np.allclose(np.bincount(draws, minlength=4) / 4000, 0.25, atol=0.03)


class ScriptedEnv:
    """Start cell (x, _): the pellet clears on step x (x > 0), a life is lost on step -x (x < 0), else nothing."""

    def __init__(self, pellet: int):
        self.pellet = pellet

    def _info(self):
        bits = np.ones(mp.N_PELLETS, dtype=bool)
        x = self.x
        if x > 0 and self.t >= x:
            bits[self.pellet] = False
        return {"pellets": bits, "cell": 0}

    def reset(self, options):
        self.x, self.t = options["cell"][0], 0
        return np.zeros((4, 84, 84), np.uint8), self._info()

    def step(self, action):
        self.t += 1
        terminated = self.x < 0 and self.t >= -self.x
        return np.zeros((4, 84, 84), np.uint8), 0.0, terminated, False, self._info()


def test_reach_runs_count_pellets_eaten_in_time():
    starts = np.array([[3, 0], [10, 0], [11, 0], [-2, 0], [0, 0]])
    runs = reach_runs(ScriptedEnv(7), random_policy(), 7, starts, 10, np.random.default_rng(0))
    np.testing.assert_array_equal(runs.reached, [True, True, False, False, False])
    np.testing.assert_array_equal(runs.lost, [False, False, False, True, False])
    np.testing.assert_array_equal(runs.steps, [3, 10, 10, 2, 10])
    assert runs.rate == pytest.approx(0.4)


def test_goal_blind_psi_is_the_training_mean_and_its_q_the_mean_of_the_uvfa_values():
    from uvfa.experiments.pacman import goal_blind_psi, uvfa_q

    psi = np.array([[1.0, 0.0], [0.0, 2.0], [2.0, 1.0]])
    np.testing.assert_allclose(goal_blind_psi(psi), [1.0, 1.0])
    table = np.arange(12, dtype=np.float64).reshape(3, 2, 2)  # (C, A, n)
    np.testing.assert_allclose(uvfa_q(table, goal_blind_psi(psi)[None])[0], uvfa_q(table, psi).mean(axis=0))
    for bad in (np.zeros(2), np.zeros((0, 2))):
        with pytest.raises(ValueError, match="psi_train must be"):
            goal_blind_psi(bad)


def test_span_q_by_hand():
    """Two training tables (C = 2 cells, A = 1): a target in their span comes back as it is (2 t0 - t1); one outside
    it loses the part orthogonal to both: with t0 = e0 and t1 = e1 of a 3-entry table the fit keeps entries 0 and 1."""
    from uvfa.experiments.pacman import span_q

    t0, t1 = np.array([[1.0], [0.0]]), np.array([[1.0], [1.0]])
    np.testing.assert_allclose(span_q(np.stack([t0, t1]), (2 * t0 - t1)[None]), (2 * t0 - t1)[None], atol=1e-12)
    basis = np.stack([np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])])  # (G 2, C 1, A 3)
    np.testing.assert_allclose(span_q(basis, np.array([[[0.3, -0.2, 5.0]]])), [[[0.3, -0.2, 0.0]]], atol=1e-12)
    with pytest.raises(ValueError, match="must share"):
        span_q(basis, np.zeros((1, 2, 3)))


def test_demon_q_cells_and_maps_are_the_demons_values():
    """(G, N, A) Q of every demon at N observations, and its max over actions as the value maps, for network demons
    (observations of any shape the torso takes; uint8 as the frame store holds them)."""
    from uvfa.experiments.pacman import demon_maps, demon_q_cells

    model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 4, generator=torch.Generator().manual_seed(0))
    obs = np.random.default_rng(0).integers(0, 255, size=(5, 2, 3), dtype=np.uint8)
    q = demon_q_cells(model, obs, torch.device("cpu"), chunk=2)
    with torch.no_grad():
        direct = model(torch.as_tensor(obs)).double().numpy()  # (N, G, A)
    assert q.shape == (3, 5, 4) and q.dtype == np.float64
    np.testing.assert_allclose(q, direct.transpose(1, 0, 2), rtol=1e-5)  # chunks of 2 rows round differently
    maps = demon_maps(model, obs, torch.device("cpu"))
    np.testing.assert_array_equal(maps, demon_q_cells(model, obs, torch.device("cpu")).max(axis=2))


def test_wilson_interval_and_map_correlation_hand_computed():
    from uvfa.experiments.pacman import map_correlation, wilson_interval

    low, high = wilson_interval(5, 10)  # p = 0.5, n = 10: 0.5 -+ 1.96 * sqrt(0.25/10 + 1.96^2/400) / (1 + 1.96^2/10)
    assert abs(low - 0.2366) < 1e-4 and abs(high - 0.7634) < 1e-4
    low, high = wilson_interval(0, 100)
    assert abs(low) < 1e-12 and abs(high - 0.0370) < 1e-4
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    a = np.array([[1.0, 2.0, 3.0], [1.0, 1.0, 1.0]])
    b = np.array([[2.0, 4.0, 6.0], [0.0, 1.0, 2.0]])
    corr = map_correlation(a, b)
    assert corr[0] == pytest.approx(1.0) and np.isnan(corr[1])
    assert map_correlation(a[:1], -b[:1])[0] == pytest.approx(-1.0)


def test_tabular_demons_learn_a_corridor_from_a_logged_history():
    """train_tabular_demons on a hand-made log: cells 0 -> 1 -> 2 along action 1, pellet eaten on entering cell 2.
    Q of the eating step converges to 1 and of the step before to gamma; a step logged after the pellet is gone
    (pellets_before False) is left out, so it does not pull Q toward 0; pellet_eats counts the eating steps."""
    from uvfa.learn.pacman import pellet_eats, train_tabular_demons

    n_pel = mp.N_PELLETS
    before = np.ones((3, n_pel), dtype=bool)
    after = np.ones((3, n_pel), dtype=bool)
    after[1, 7] = False  # step 1 (cell 1 -> 2) eats pellet 7
    before[2, 7] = after[2, 7] = False  # step 2: pellet 7 already gone
    steps = SimpleNamespace(
        cell=np.array([0, 1, 1]), next_cell=np.array([1, 2, 2]), action=np.array([1, 1, 1]),
        pellets_before=before, pellets_after=after, terminated=np.zeros(3, dtype=bool),
    )  # fmt: skip
    cfg = HordeConfig(demons="tabular", tabular_updates=3000, tabular_lr=0.2)
    q, curve = train_tabular_demons(steps, np.array([7]), cfg, seed=0)
    assert q.shape == (1, len(mp.legal_cells()), 4)
    assert abs(q[0, 1, 1] - 1.0) < 1e-9 and abs(q[0, 0, 1] - 0.95) < 1e-6
    assert len(curve.step) == 100 and curve.step[-1] == 3000 and curve.loss[-1] < 1e-12
    assert np.isnan(curve.seconds).all()  # the compiled loop keeps no clock per point
    assert pellet_eats(steps, np.array([7, 8])).tolist() == [1, 0]


def test_psi_fit_curve_is_a_learning_curve_of_window_means():
    """fit_psi's curve is the one curve type (uvfa.learn.training.LearningCurve): a point every log_every steps and
    at the last, the mean minibatch MSE of its window, and the training seconds so far."""
    from uvfa.learn.pacman import fit_psi
    from uvfa.learn.pacman_config import RegressConfig
    from uvfa.learn.training import LearningCurve

    cfg = RegressConfig(hidden=8, layers=2, steps=25, batch_size=4, log_every=10)
    x, y = np.random.default_rng(0).random((6, 2)), np.random.default_rng(1).normal(size=(6, 3))
    model, curve = fit_psi(x, y, cfg, torch.Generator().manual_seed(0))
    again, curve_again = fit_psi(x, y, cfg, torch.Generator().manual_seed(0))
    assert isinstance(curve, LearningCurve) and curve.step.tolist() == [10, 20, 25] and curve.step.dtype == np.int64
    np.testing.assert_array_equal(curve.loss, curve_again.loss)  # seeded: the same draws, the same losses
    assert np.all(np.diff(curve.seconds) >= 0) and curve.metrics == {}
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), again.state_dict().values()))


@pytest.mark.parametrize(
    "section, values, param",
    [
        ("horde", {"updates": 0}, "horde.updates"),
        ("horde", {"loss": "l1"}, "horde.loss"),
        ("horde", {"mode": "tiny"}, "horde.mode"),
        ("horde", {"gamma": 1.0}, "horde.gamma"),
        ("horde", {"target_update_every": -1}, "horde.target_update_every"),
        ("horde", {"bogus": 1}, "horde.bogus"),
        ("pellets", {"train": 149, "test": 5}, "pellets.test"),
        ("pellets", {"train": 0}, "pellets.train"),
        ("generate", {"steps": "many"}, "generate.steps"),
        ("compute", {"device": "tpu"}, "compute.device"),
        ("factorise", {"rank": 0}, "factorise.rank"),
        ("regress", {"phi": "onehot"}, "regress.phi"),
        ("regress", {"lr": -1.0}, "regress.lr"),
        ("evaluate", {"tau": 0}, "evaluate.tau"),
        ("evaluate", {"starts": 1.5}, "evaluate.starts"),
    ],
)
def test_bad_params_name_the_param(section, values, param):
    with pytest.raises(ConfigError, match=re.escape(param)):
        config_from({section: values}, section)


def test_configs_validate_when_built_directly_and_sections_are_checked():
    with pytest.raises(ConfigError, match="horde.lr"):
        HordeConfig(lr=0.0)
    with pytest.raises(ConfigError, match="pellets.seed"):
        PelletsConfig(seed=-1)
    with pytest.raises(ConfigError, match="hordes"):
        config_from({"hordes": {}}, "horde")
    assert config_from({}, "factorise").rank == 10


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_a_bad_param_is_one_line_and_exit_2(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"horde": {"updates": -3}}))
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "stages/pacman_horde.py"),
            "--params",
            str(params),
            "--log",
            str(tmp_path / "missing.mcap"),
            "--goals",
            str(tmp_path / "g.parquet"),
            *[x for o in ("model", "model-config", "loss", "loss-figure") for x in (f"--{o}", str(tmp_path / o))],
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("error: horde.updates:")


@pytest.mark.slow  # starts a process
@pytest.mark.parametrize(
    "horde, message",
    [
        ({"demons": "neural", "mode": "shared", "workers": 2}, "neural demons need horde.mode: separate"),
        ({"demons": "neural", "mode": "separate", "workers": 15}, "15 shards need at least 2 pellet(s) each (29"),
        ({"demons": "tabular", "workers": 30}, "30 shards need at least 1 pellet(s) each (29 pellets)"),
    ],
)
def test_a_horde_split_it_cannot_make_is_one_line_and_exit_2(tmp_path, horde, message):
    """horde.workers refusals of the pacman_horde stage, before any log is read (the log path does not exist)."""
    params = yaml.safe_load((ROOT / "pacman/params.yaml").read_text())
    params["horde"].update(horde)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    outs = [x for o in ("model", "model-config", "loss", "loss-figure") for x in (f"--{o}", str(tmp_path / o))]
    proc = subprocess.run(
        [sys.executable, str(ROOT / "stages/pacman_horde.py"), "--params", str(tmp_path / "params.yaml")]
        + ["--log", str(tmp_path / "missing.mcap"), "--goals", str(tmp_path / "g.parquet"), *outs],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("error: horde.workers:") and message in proc.stderr


# ---------------------------------------------------------------------------------------------
# End to end
# ---------------------------------------------------------------------------------------------

needs_dvc = pytest.mark.skipif(
    shutil.which("dvc", path=str(BIN)) is None, reason="dvc is not installed in this environment"
)


def _outputs(repo: Path, stages: list[str]) -> dict[str, str]:
    spec = yaml.safe_load((repo / "pacman/dvc.yaml").read_text())["stages"]
    paths = [
        item if isinstance(item, str) else next(iter(item))
        for name in stages
        for key in ("outs", "metrics")
        for item in spec[name].get(key, [])
    ]
    return {p: hashlib.sha256((repo / "pacman" / p).read_bytes()).hexdigest() for p in paths}


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    dst = copy_project(tmp_path_factory.mktemp("pacman_repo"), skip=("reports/", "tests/"))
    (dst / "pacman/dvc.lock").unlink(missing_ok=True)
    params = yaml.safe_load((dst / "pacman/params.yaml").read_text())  # DVC needs every listed key present
    for section, values in TINY.items():
        params[section].update(values)
    (dst / "pacman/params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    return dst


@pytest.mark.slow
@needs_dvc
def test_tiny_repro_runs_every_stage_then_nothing(repo):
    first = ran(dvc(repo / "pacman", "repro"))
    assert sorted(first) == sorted(STAGES)
    assert ran(dvc(repo / "pacman", "repro")) == []
    metrics = json.loads((repo / "reports/pacman/metrics.json").read_text())
    policies = {"uvfa", "random", "demon", "nearest", "span", "blind"}
    assert set(metrics["reach_rate"]) == set(metrics["reach_rate_frozen"]) == policies
    assert set(metrics["reach_ratio"]["active"]) == {
        "uvfa_over_random",
        "uvfa_over_demon",
        "span_over_demon",
        "uvfa_over_blind",
    }
    assert metrics["test_blind_map_mse"] >= 0.0
    # the tiny test demon's map is flat (nan correlation), and so is every correlation with it, the goal-blind one too
    assert np.isnan(metrics["test_blind_map_corr"]) == np.isnan(metrics["test_map_corr"])
    assert all(0.0 <= v <= 1.0 for v in metrics["reach_rate"].values())
    ci = metrics["reach_ci95"]["frozen"]["uvfa"]
    assert ci["runs"] == 2 and 0.0 <= ci["low"] <= ci["rate"] <= ci["high"] <= 1.0
    assert np.isfinite(metrics["test_map_mse"]) and metrics["train_pellets"] == 2
    factorise = json.loads((repo / "reports/pacman/factorise.json").read_text())
    assert (factorise["rows"], factorise["pellets"], factorise["rank"]) == (300, 2, 2)
    import pandas as pd

    m = pd.read_parquet(repo / "pacman/data/matrix/values.parquet")
    assert len(m) == 300 * 2 and list(m.columns) == ["t", "episode", "cell", "action", "pellet", "value"]
    maps = pd.read_parquet(repo / "pacman/data/eval/value_maps.parquet")
    assert len(maps) == 3 * len(mp.legal_cells())
    reach = pd.read_csv(repo / "reports/pacman/reach.csv")
    assert len(reach) == 1 * 6 * 2 * 2  # test pellets x policies x ghost settings x starts
    assert set(reach["policy"]) == policies
    assert set(reach["ghosts"]) == {"active", "frozen"}
    horde = json.loads((repo / "pacman/models/horde.json").read_text())
    assert horde["demons"] == "tabular" and len(horde["eats"]) == 2
    assert (repo / "reports/pacman/figures/value_maps.png").read_bytes()[:4] == b"\x89PNG"
    pooled = pd.read_csv(repo / "reports/pacman/reach_rates.csv")
    assert list(pooled.columns) == ["ghosts", "policy", "rate", "low", "high", "runs"] and len(pooled) == 2 * 6
    for row in pooled.itertuples():  # the same numbers as metrics.json's intervals
        assert metrics["reach_ci95"][row.ghosts][row.policy] == pytest.approx(
            {"rate": row.rate, "low": row.low, "high": row.high, "runs": row.runs}
        )
    assert (repo / "reports/pacman/figures/reach_rates.png").read_bytes()[:4] == b"\x89PNG"
    assert b"Software" not in (repo / "reports/pacman/figures/state_factors.png").read_bytes()


@pytest.mark.slow
@needs_dvc
def test_replay_streams_the_log_into_uint8_frames(repo):
    from uvfa.data.pacman_log import iter_chunks

    replay = load_replay(repo / "pacman/data/experience.mcap", chunk_size=64)
    assert len(replay) == 300 and replay.frames.dtype == np.uint8
    assert replay.nbytes == len(replay.frames) * (84 * 84 + 8)
    idx = np.array([0, 63, 64, 150, 299])
    chunks = list(iter_chunks(repo / "pacman/data/experience.mcap", chunk_size=100))
    want = np.concatenate([c.observations() for c in chunks])[idx]
    want_next = np.concatenate([c.next_observations() for c in chunks])[idx]
    assert np.array_equal(replay.observe(idx).numpy(), want)
    assert np.array_equal(replay.observe_next(idx).numpy(), want_next)


@pytest.mark.slow
@needs_dvc
def test_forced_rerun_is_byte_identical(repo):
    stages = ["generate", "horde"]
    before = _outputs(repo, stages)
    for name in stages:
        assert ran(dvc(repo / "pacman", "repro", "--force", "--single-item", name)) == [name]
    assert _outputs(repo, stages) == before


@pytest.mark.slow
@needs_dvc
def test_changing_tau_reruns_only_evaluate(repo):
    params = yaml.safe_load((repo / "pacman/params.yaml").read_text())
    params["evaluate"]["tau"] = 0.5
    (repo / "pacman/params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    assert ran_after_params_edit(dvc(repo / "pacman", "repro")) == ["evaluate"]


@pytest.mark.slow
@needs_dvc
def test_an_unknown_section_fails_repro_and_reruns_nothing_else(repo):
    unknown_section_fails_repro(
        repo / "pacman",
        "pelets",
        (
            "unknown section 'pelets' (did you mean 'pellets'?)",
            "the sections are generate, pellets, compute, horde, factorise, regress, evaluate",
        ),
    )


@pytest.mark.slow  # spawns two worker processes
def test_reach_jobs_do_not_depend_on_the_number_of_workers():
    from uvfa.experiments.pacman import ReachJob, run_reach_jobs

    cells = mp.legal_cells()
    rng = np.random.default_rng(0)
    q = rng.random((len(cells), 4))
    starts = cells[[10, 50, 120]]
    jobs = [
        ReachJob(60, starts, q, 0.05, 15, (1, 2), "active"),
        ReachJob(60, starts, None, 0.05, 15, (1, 3), "frozen"),
        ReachJob(61, starts, q, 0.05, 15, (1, 4), "frozen"),
    ]
    here, there = run_reach_jobs(jobs, 1), run_reach_jobs(jobs, 2)
    for a, b in zip(here, there):
        assert (
            np.array_equal(a.reached, b.reached) and np.array_equal(a.steps, b.steps) and np.array_equal(a.lost, b.lost)
        )
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        run_reach_jobs(jobs, 0)


@pytest.mark.slow
@needs_dvc
def test_neural_demons_still_run_through_the_horde_and_matrix_stages(repo, tmp_path):
    """horde.demons: neural (the paper's kind, no longer the default) on the tiny repo's log: the horde stage trains
    DQN demons and the matrix stage reads them back through the frames, beside the tabular default."""
    params = yaml.safe_load((repo / "pacman/params.yaml").read_text())
    params["horde"]["demons"] = "neural"
    neural = tmp_path / "params.yaml"
    neural.write_text(yaml.safe_dump(params, sort_keys=False))
    out = {name: tmp_path / name for name in ("horde.pt", "horde.json", "loss.csv", "loss.png", "m.parquet")}

    def stage(script: str, *args: str) -> None:
        proc = subprocess.run(
            [sys.executable, str(repo / "stages" / script), "--params", str(neural), *args],
            capture_output=True,
            text=True,
            cwd=repo / "pacman",
            env={**__import__("os").environ, "PYTHONPATH": str(repo / "src")},
        )
        assert proc.returncode == 0, proc.stderr[-2000:]

    log, goals = "data/experience.mcap", str(tmp_path / "goals.parquet")
    stage("pacman_horde.py", "--split", "train", "--log", log, "--goals", goals, "--model", str(out["horde.pt"]),
          "--model-config", str(out["horde.json"]), "--loss", str(out["loss.csv"]), "--loss-figure", str(out["loss.png"]))  # fmt: skip
    spec = json.loads(out["horde.json"].read_text())
    assert spec["demons"] == "neural" and spec["frames"] > 0 and len(spec["eats"]) == 2
    stage("pacman_matrix.py", "--log", log, "--model", str(out["horde.pt"]), "--model-config", str(out["horde.json"]),
          "--out", str(out["m.parquet"]))  # fmt: skip
    import pandas as pd

    m = pd.read_parquet(out["m.parquet"])
    assert len(m) == 300 * 2 and np.isfinite(m["value"]).all()


@pytest.mark.slow
@needs_dvc
def test_the_paper_presets_kinds_run_every_stage_to_the_reach_rates(repo, tmp_path):
    """The paper preset's kinds on the tiny log: separate DQN demons (``horde.demons: neural``, ``mode: separate``)
    for both Hordes, then matrix, factorise, regress (the tabular state half) and evaluate, whose demon and nearest
    policies (and the UVFA's) then play from the networks; then regress and evaluate again with the conv state half
    (the stages above regress do not read ``regress.phi``). Each stage is its dvc.yaml ``cmd`` run in a copy of the
    tiny project whose log is already there; the copy's own params are the preset's."""
    proj = tmp_path / "proj"
    shutil.copytree(repo / "pacman", proj / "pacman", ignore=shutil.ignore_patterns(".dvc", "dvc.lock"))
    for name in ("stages", "src"):
        (proj / name).symlink_to(repo / name)
    params = yaml.safe_load((proj / "pacman/params.yaml").read_text())
    params["horde"].update(demons="neural", mode="separate")
    spec = yaml.safe_load((proj / "pacman/dvc.yaml").read_text())["stages"]
    env = {**__import__("os").environ, "PYTHONPATH": str(repo / "src")}
    for phi, stages in (("tabular", STAGES[1:]), ("conv", ["regress", "evaluate"])):  # the log is in the copy
        params["regress"].update(phi=phi, phi_steps=8, phi_batch_size=4)
        (proj / "pacman/params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
        for name in stages:
            proc = subprocess.run(
                spec[name]["cmd"], shell=True, cwd=proj / "pacman", env=env, capture_output=True, text=True
            )
            assert proc.returncode == 0, f"{phi}, {name}: {proc.stderr[-2000:]}"
        for split in ("horde", "reference"):
            got = json.loads((proj / f"pacman/models/{split}.json").read_text())
            assert (got["demons"], got["mode"]) == ("neural", "separate")
        assert json.loads((proj / "pacman/models/uvfa.json").read_text())["phi"] == phi
        metrics = json.loads((proj / "reports/pacman/metrics.json").read_text())
        assert metrics["demons"] == "neural"
        for ghosts in ("active", "frozen"):
            for policy, ci in metrics["reach_ci95"][ghosts].items():
                assert ci["runs"] == 2 and 0.0 <= ci["low"] <= ci["rate"] <= ci["high"] <= 1.0, (phi, ghosts, policy)
        reach = pd.read_csv(proj / "reports/pacman/reach.csv")
        assert len(reach) == 1 * 6 * 2 * 2 and reach["steps"].between(1, 10).all()
        maps = np.isfinite(pd.read_parquet(proj / "pacman/data/eval/value_maps.parquet")[["horde", "uvfa"]].to_numpy())
        assert maps.all() and len(maps) == 3 * len(mp.legal_cells())


@pytest.mark.slow
@needs_dvc
def test_the_psi_probe_reproduces_the_stages_uvfa_and_span_rows(repo):
    """scripts/pacman_psi_probe.py plays uvfa and span on the evaluate stage's starts and run seeds, so on the tiny
    project its rates are those of reach_rates.csv; psi_ls gets a line per ghost setting too."""
    dvc(repo / "pacman", "repro")  # up to date with whatever params the earlier tests of this module left
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts/pacman_psi_probe.py"),
            "--project",
            str(repo / "pacman"),
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    got = {
        (m["policy"], m["ghosts"]): float(m["rate"])
        for m in re.finditer(r"^(?P<policy>\w+), ghosts (?P<ghosts>\w+): reach (?P<rate>[\d.]+) ", out, re.M)
    }
    assert set(got) == {(p, g) for p in ("uvfa", "psi_ls", "span") for g in ("active", "frozen")}
    pooled = pd.read_csv(repo / "reports/pacman/reach_rates.csv").set_index(["policy", "ghosts"])["rate"]
    for key in [(p, g) for p in ("uvfa", "span") for g in ("active", "frozen")]:
        assert got[key] == pytest.approx(pooled[key], abs=5e-4), key  # printed to 3 decimals


def test_reach_rates_figure_checks_its_arrays(tmp_path):
    from uvfa.plots.pacman import reach_rates

    rate = np.array([[0.5, 0.1, 0.8], [0.7, 0.2, 0.9]])
    path = tmp_path / "reach.png"
    reach_rates(path, ["active", "frozen"], ["uvfa", "random", "demon"], rate, rate - 0.05, rate + 0.05, 200, "t")
    assert path.read_bytes()[:4] == b"\x89PNG" and b"Software" not in path.read_bytes()
    with pytest.raises(ValueError, match="must be \\(ghosts, policies\\) = \\(2, 3\\)"):
        reach_rates(path, ["active", "frozen"], ["uvfa", "random", "demon"], rate[:1], rate, rate, 200, "t")
    with pytest.raises(ValueError, match="unknown policies \\['greedy'\\]"):
        reach_rates(path, ["active", "frozen"], ["uvfa", "random", "greedy"], rate, rate, rate, 200, "t")
