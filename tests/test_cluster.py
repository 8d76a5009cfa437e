"""Past one machine (uvfa.cluster): experiment cells and a sharded tabular Horde on a real 2-node Ray cluster.

The cluster is started on loopback inside the tests (ray.cluster_utils.Cluster: a head and a second node, 1 CPU
each, as separate raylet processes), so two cells run on two nodes at once. Checked against a sequential
``dvc repro`` of the same cells in another copy of the project: byte-identical outputs and dvc.lock, a clean
``dvc status`` and a following ``dvc repro`` that runs nothing; a failing cell (reported, no output, no lock entry,
its report skipped, the other cell kept); a worker killed mid-cell (retried, or with no retries left reported, and
nothing half-written recorded); the sharded Horde against one process (np.array_equal).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import yaml
from dvc_repo import BIN, copy_project, trim_experiments
from dvc_repo import dvc as _dvc
from dvc_repo import ran as _ran

ray = pytest.importorskip("ray")

from uvfa.cluster import run_stages, train_horde_sharded  # noqa: E402
from uvfa.data.experience import random_walk, read_mcap, write_mcap  # noqa: E402
from uvfa.learn.horde import train_horde  # noqa: E402

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("dvc", path=str(BIN)) is None, reason="dvc is not installed in this environment"),
]

SWEEP = {"seeds": 1, "iterations": 5, "steps": 200, "envs": ["four_rooms"], "forms": ["V"]}
OUTS = "reports/experiments/fig5_rank"


@pytest.fixture(scope="module")
def cluster():
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    c.add_node(num_cpus=1)
    ray.init(address=c.address, include_dashboard=False, logging_level="warning", log_to_driver=False)
    c.wait_for_nodes()
    yield c
    ray.shutdown()
    c.shutdown()


def _project(dst: Path, ranks: list[int]) -> Path:
    """A copy of the project whose experiments/dvc.yaml holds only the fig5_rank sweep (its stages exactly as
    committed, no lock yet), with a small sweep of ``ranks``."""
    trim_experiments(copy_project(dst), ("fig5_rank_cell", "fig5_rank"))
    exp = dst / "experiments"
    params = yaml.safe_load((exp / "params.yaml").read_text())
    params["fig5_rank"].update(SWEEP, ranks=ranks)
    (exp / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    return dst


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def sequential(tmp_path_factory) -> Path:
    """The reference: `dvc repro fig5_rank` of ranks 1 and 2, one stage after another."""
    repo = _project(tmp_path_factory.mktemp("sequential"), [1, 2])
    assert sorted(_ran(_dvc(repo / "experiments", "repro", "fig5_rank"))) == [
        "fig5_rank",
        "fig5_rank_cell@1",
        "fig5_rank_cell@2",
    ]
    return repo


def test_two_cells_on_two_nodes_equal_a_sequential_dvc_repro(cluster, sequential, tmp_path):
    repo = _project(tmp_path / "repo", [1, 2])
    report = run_stages(repo / "experiments", ["fig5_rank"], log=lambda _: None)
    assert [(r.stage, r.status) for r in report.results] == [
        ("fig5_rank_cell@1", "ran"),
        ("fig5_rank_cell@2", "ran"),
        ("fig5_rank", "ran"),
    ]
    cells = report.results[:2]
    assert cells[0].node.split()[2] != cells[1].node.split()[2], "the two cells should run on the two nodes at once"
    assert _files(repo / OUTS) == _files(sequential / OUTS) and len(_files(repo / OUTS)) >= 3
    assert (repo / "experiments/dvc.lock").read_bytes() == (sequential / "experiments/dvc.lock").read_bytes()
    assert "up to date" in _dvc(repo / "experiments", "status")
    assert _ran(_dvc(repo / "experiments", "repro", "fig5_rank")) == []
    again = run_stages(repo / "experiments", ["fig5_rank"], log=lambda _: None)
    assert again.by_status("unchanged") == ["fig5_rank_cell@1", "fig5_rank_cell@2", "fig5_rank"]


def test_a_failing_cell_is_reported_and_leaves_no_output_and_no_lock_entry(cluster, tmp_path):
    repo = _project(tmp_path / "repo", [1, 1000])  # rank 1000 exceeds the 68 x 68 data matrix: the cell exits 2
    lines: list[str] = []
    report = run_stages(repo / "experiments", ["fig5_rank"], log=lines.append)
    status = {r.stage: r.status for r in report.results}
    assert status == {"fig5_rank_cell@1": "ran", "fig5_rank_cell@1000": "failed", "fig5_rank": "skipped"}
    (failed,) = report.failed
    assert "rank 1000 exceeds the 68 x 68 data matrix" in failed.error
    assert any("fig5_rank_cell@1000: FAILED (exit 2)" in line for line in lines)
    assert not (repo / OUTS / "cells/rank_1000.csv").exists()
    assert (repo / OUTS / "cells/rank_1.csv").is_file()  # the other cell's result is kept ...
    lock = yaml.safe_load((repo / "experiments/dvc.lock").read_text())["stages"]
    assert set(lock) == {"fig5_rank_cell@1"}  # ... and recorded; the failed cell and the skipped report are not
    assert _ran(_dvc(repo / "experiments", "repro", "fig5_rank_cell@1")) == []


def test_an_excluded_stage_is_left_out_and_an_unknown_one_refused(cluster, tmp_path):
    repo = _project(tmp_path / "repo", [1])
    report = run_stages(repo / "experiments", [], exclude=["fig5_rank"], log=lambda _: None)
    assert [(r.stage, r.status) for r in report.results] == [("fig5_rank_cell@1", "ran")]
    assert set(yaml.safe_load((repo / "experiments/dvc.lock").read_text())["stages"]) == {"fig5_rank_cell@1"}
    cells = run_stages(repo / "experiments", [], exclude=["fig5_rank_cell"], log=lambda _: None)
    # the report needs its cells: they are its upstream, so they are planned (and unchanged now)
    assert [(r.stage, r.status) for r in cells.results] == [("fig5_rank_cell@1", "unchanged"), ("fig5_rank", "ran")]
    with pytest.raises(ValueError, match="no stage named fig5_rnk"):
        run_stages(repo / "experiments", [], exclude=["fig5_rnk"], log=lambda _: None)


HOOKS = Path(__file__).resolve().parent / "hooks"  # sitecustomize.py: holds the first cell until it is killed


def _ray_worker_above(proc: psutil.Process) -> psutil.Process | None:
    """The Ray worker process that runs ``proc`` (past a shell that did not exec the command)."""
    worker = proc.parent()
    while worker is not None and not any(k in " ".join(worker.cmdline()) for k in ("ray::", "default_worker")):
        worker = worker.parent()
    return worker


def _ended(pid: int, timeout: float) -> bool:
    """Whether process ``pid`` ends (or is a zombie: its parent is gone) within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.02)
    return False


class _WorkerKiller(threading.Thread):
    """Waits for the cell that tests/hooks/sitecustomize.py holds (its pid in ``<hold>/held``), then SIGKILLs the
    Ray worker above it. No sleep decides anything: the held cell waits until it is killed, so the kill always
    lands mid-cell, after the cell has started writing its out."""

    def __init__(self, hold: Path):
        super().__init__(daemon=True)
        self.hold, self.killed, self.cell_pid, self.error, self.stop = hold, None, None, None, threading.Event()

    def run(self) -> None:
        held = self.hold / "held"
        while not held.exists():  # the event: the cell wrote its pid
            if self.stop.wait(0.02):
                return
        self.cell_pid = int(held.read_text())
        cell = psutil.Process(self.cell_pid)  # held: it cannot end or fork under us
        worker = _ray_worker_above(cell)
        if worker is None:
            self.error = f"no Ray worker above the cell: {cell.cmdline()}"
            cell.kill()  # so that run_stages returns and the test reports the error
            return
        self.killed = worker.pid
        worker.send_signal(signal.SIGKILL)


@pytest.mark.parametrize("retries", [1, 0])
def test_a_worker_killed_mid_cell_is_retried_or_reported(cluster, sequential, tmp_path, retries, monkeypatch):
    repo = _project(tmp_path / "repo", [1, 2])
    hold = tmp_path / "hold"
    hold.mkdir()
    # the cell commands get the driver's environment (uvfa.cluster.cells._stage_env): the hook holds the first one
    monkeypatch.setenv("UVFA_TEST_HOLD_DIR", str(hold))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(HOOKS), os.environ.get("PYTHONPATH")])))
    killer = _WorkerKiller(hold)
    killer.start()
    try:
        report = run_stages(repo / "experiments", ["fig5_rank_cell@1"], retries=retries, log=lambda _: None)
    finally:
        killer.stop.set()
        killer.join()
    assert killer.error is None, killer.error
    assert killer.killed is not None, "the cell never reached the hook's hold"
    # the cell dies with its worker (PR_SET_PDEATHSIG): wait for that event (a cell left running would be held
    # until the hook's own limit, far past this timeout)
    assert _ended(killer.cell_pid, timeout=60), "the held cell outlived its worker"
    (result,) = report.results
    cell_csv = "cells/rank_1.csv"
    if retries:
        assert result.status == "ran" and int(result.node.split()[-1]) != killer.killed, result.error
        # the retry deleted the half-written out and wrote the sequential run's bytes
        assert (repo / OUTS / cell_csv).read_bytes() == (sequential / OUTS / cell_csv).read_bytes()
        assert "fig5_rank_cell@1" in yaml.safe_load((repo / "experiments/dvc.lock").read_text())["stages"]
    else:
        assert result.status == "failed" and ("Worker" in result.error or "died" in result.error), result.error
        assert not (repo / OUTS / cell_csv).exists()  # the half-written out was removed
        assert not (repo / "experiments/dvc.lock").exists()


def test_a_sharded_tabular_horde_on_two_nodes_equals_one_process(cluster, tmp_path, four_rooms, four_rooms_mdp):
    rng = np.random.default_rng(3)
    history = random_walk(four_rooms_mdp, four_rooms, 2000, 50, rng)
    path = tmp_path / "transitions.mcap"
    write_mcap(path, history, {"note": "test"})
    goals = np.array([0, 2, 3, 5, 17, 30, 41, 67])
    t_draws, g_draws = rng.integers(len(history), size=50000), rng.integers(len(goals), size=50000)
    whole = train_horde(history, goals, 68, 4, 0.5, t_draws, g_draws, progress=False)
    assert np.abs(whole).max() > 0.1
    for shards in (2, 3, 8):
        assert np.array_equal(train_horde_sharded(path, goals, 68, 4, 0.5, t_draws, g_draws, shards), whole)


def test_the_horde_stage_with_two_workers_writes_the_same_demons(cluster, tmp_path):
    """stages/horde.py with horde.workers 2 (joining the test's cluster through RAY_ADDRESS) against 1, on the
    env and generate stages' outputs of four-rooms: the same tabular demons' bytes; neural demons by the sharding
    rule, each block equal to its own Horde trained in this process. Fresh interpreters, not tests/stage_runner.py's forks: a fork
    of a process connected to Ray inherits its gRPC threads half-alive and hangs."""
    root = Path(__file__).resolve().parents[1]
    params = yaml.safe_load((root / "params.yaml").read_text())
    params["generate"].update(steps=2000)
    params["horde"].update(updates=50000)
    env = {k: v for k, v in os.environ.items() if k != "DVC_STAGE"}
    env["RAY_ADDRESS"] = cluster.address

    def stage(name: str, folder: Path, **paths: str) -> None:
        args = ["--params", str(folder / "params.yaml")]
        for key, value in paths.items():
            args += [f"--{key.replace('_', '-')}", str(tmp_path / value)]
        script = str(root / f"stages/{name}.py")
        proc = subprocess.run([sys.executable, script, *args], cwd=root, env=env, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    stage("env", tmp_path, states="states.parquet", dynamics="d.parquet", observations="o.parquet")
    stage("generate", tmp_path, out="transitions.mcap")
    written = {}
    for workers in (1, 2):
        folder = tmp_path / f"w{workers}"
        folder.mkdir()
        params["horde"].update(workers=workers)
        (folder / "params.yaml").write_text(yaml.safe_dump(params))
        stage(
            "horde",
            folder,
            transitions="transitions.mcap",
            states="states.parquet",
            dynamics="d.parquet",
            goals=f"w{workers}/goals.parquet",
            demons=f"w{workers}/demons.parquet",
        )
        written[workers] = (folder / "demons.parquet").read_bytes()
    assert written[1] == written[2]

    # neural demons by the shared-torso rule: block b is a Horde of its own seeded horde.seed + b
    import pandas as pd
    import torch

    from uvfa.data.tables import read_world
    from uvfa.learn.horde import goal_shards
    from uvfa.learn.neural_horde import NeuralHordeConfig, observation_demons

    folder = tmp_path / "neural"
    folder.mkdir()
    params["horde"].update(workers=2, demons="neural", neural_updates=50)
    (folder / "params.yaml").write_text(yaml.safe_dump(params))
    stage(
        "horde",
        folder,
        transitions="transitions.mcap",
        states="states.parquet",
        dynamics="d.parquet",
        goals="n.parquet",
        demons="nd.parquet",
    )
    sharded = pd.read_parquet(tmp_path / "nd.parquet")
    h = params["horde"]
    cfg = NeuralHordeConfig(
        updates=50,
        batch_size=h["neural_batch_size"],
        lr=h["neural_lr"],
        loss=h["neural_loss"],
        target_update_every=h["neural_target_update_every"],
        seed=h["seed"],
    )
    world = read_world(str(tmp_path / "states.parquet"))
    history = read_mcap(tmp_path / "transitions.mcap")
    goals = np.sort(sharded["goal"].unique())
    torch.set_num_threads(1)
    blocks = [
        observation_demons(history, goals[b], world.observations, 4, dataclasses.replace(cfg, seed=cfg.seed + i), 128)
        for i, b in enumerate(goal_shards(len(goals), 2))
    ]
    assert np.array_equal(np.concatenate(blocks).ravel(), sharded["value"].to_numpy())


def test_sharded_pellet_demons_on_two_nodes_equal_one_process(cluster, tmp_path):
    """Ms Pacman's tabular demons (uvfa.learn.pacman) in 2 and 3 shards, and its separate DQN demons in 2,
    each shard reading a tiny MCAP log."""
    from uvfa.cluster.horde import train_tabular_demons_sharded
    from uvfa.data import pacman_log
    from uvfa.envs import ms_pacman as mp
    from uvfa.learn.pacman import train_tabular_demons
    from uvfa.learn.pacman_config import HordeConfig

    env = mp.MsPacmanEnv(episode_length=50)
    try:
        path = tmp_path / "pacman.mcap"
        pacman_log.generate(env, 400, np.random.default_rng(8), path, {"seed": 8, "stage": "test"})
    finally:
        env.close()
    steps = pacman_log.read_index(path)
    eaten = np.flatnonzero((steps.pellets_before & ~steps.pellets_after).any(axis=0))
    assert len(eaten) >= 4
    pellets = eaten[:6]
    cfg = HordeConfig(demons="tabular", tabular_updates=20000)
    q, curve = train_tabular_demons(steps, pellets, cfg, 3)
    assert np.abs(q).max() > 0
    for shards in (2, 3):
        q_k, curve_k = train_tabular_demons_sharded(path, pellets, cfg, 3, shards)
        assert np.array_equal(q_k, q)
        assert np.array_equal(curve_k.step, curve.step)
        np.testing.assert_allclose(curve_k.loss, curve.loss, rtol=1e-12)  # the shards' sums, added: rounding only

    # separate DQN demons (the paper's): 2 shards give the one-process Horde's per-demon weights, bit for bit
    import torch

    from uvfa.cluster.horde import train_demons_sharded
    from uvfa.data.replay import load_replay
    from uvfa.learn.pacman import train_demons

    neural = HordeConfig(demons="neural", mode="separate", updates=3, batch_size=8, log_every=1)
    torch.set_num_threads(1)
    assert len(pellets) >= 4
    whole, whole_curve = train_demons(load_replay(path), pellets[:4], neural, 5, torch.device("cpu"))
    split, split_curve = train_demons_sharded(path, pellets[:4], neural, 5, 2, threads=1)
    expected = whole.state_dict()
    assert all(torch.equal(split.state_dict()[k], expected[k]) for k in expected)
    np.testing.assert_allclose(split_curve.loss, whole_curve.loss, rtol=1e-6)
    with pytest.raises(Exception, match="horde.mode: separate"):
        train_demons_sharded(path, pellets[:4], dataclasses.replace(neural, mode="shared"), 5, 2)
    with pytest.raises(Exception, match="blocks of 2 or more, so at most 1 shards for 3 pellets"):
        train_demons_sharded(path, pellets[:3], neural, 5, 2)
