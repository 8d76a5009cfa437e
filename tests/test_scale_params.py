"""The params that size the root pipeline to a large world (horde.test_goals, matrix.rows, env.observations).

Each test runs the root stages, in dvc.yaml's order and with its commands (each a fresh interpreter, in a temp
folder), on four-rooms with tiny budgets: once with the defaults and once with the large-world settings, and
compares the artefacts.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from stage_runner import run_stage

from uvfa.core.truth import value_iteration
from uvfa.data.experience import read_mcap

pytestmark = pytest.mark.slow  # end to end: every root stage, twice

ROOT = Path(__file__).resolve().parents[1]
N_STATES, N_TRAIN = 68, 34  # four-rooms, train_goal_fraction 0.5

TINY = {
    "generate": {"steps": 400},
    "horde": {"updates": 20000},
    "regress": {"steps": 30, "hidden": 16, "log_every": 10, "compiled": False},
    "bootstrap": {"steps": 20, "goal_batch": 8, "hidden": 16, "log_every": 10, "compiled": False},
}
LARGE = {"env": {"observations": False}, "horde": {"test_goals": 5}, "matrix": {"rows": "distinct"}}


def _pipeline(folder: Path, *overrides: dict) -> Path:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    for override in overrides:
        for section, values in override.items():
            params[section].update(values)
    folder.mkdir(parents=True)
    (folder / "params.yaml").write_text(yaml.safe_dump(params))
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("DVC_STAGE", None)
    for name, stage in yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"].items():
        words = shlex.split(stage["cmd"])
        assert words[:2] == ["python", f"stages/{name}.py"], words
        # a fresh interpreter per stage, not stage_runner's fork: a fork of this worker, after the torch and numba
        # work of other test files in it, once died of SIGSEGV in evaluate
        cmd = [sys.executable, str(ROOT / words[1]), *words[2:]]
        proc = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"{name}: {proc.stdout}\n{proc.stderr}"
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("scale")
    return _pipeline(base / "default", TINY), _pipeline(base / "large", TINY, LARGE)


def test_test_goals_sample_the_scored_goals_and_leave_the_demons_alone(runs):
    default, large = runs
    goals_d = pd.read_parquet(default / "data/horde/goals.parquet")
    goals_l = pd.read_parquet(large / "data/horde/goals.parquet")
    assert len(goals_d) == N_STATES and (goals_d["split"] == "test").sum() == N_STATES - N_TRAIN
    assert (goals_l["split"] == "test").sum() == 5
    train_d, train_l = (g.loc[g["split"] == "train", "goal"].to_numpy() for g in (goals_d, goals_l))
    np.testing.assert_array_equal(train_d, train_l)
    test_l = goals_l.loc[goals_l["split"] == "test", "goal"].to_numpy()
    assert set(test_l) <= set(goals_d.loc[goals_d["split"] == "test", "goal"])
    # the demons do not depend on test_goals: the same file, byte for byte (the log is another file, without pixels,
    # but the same transitions)
    hist_d, hist_l = (
        read_mcap(default / "data/experience/transitions.mcap"),
        read_mcap(large / "data/experience/transitions.mcap"),
    )
    np.testing.assert_array_equal(hist_d.state, hist_l.state)
    np.testing.assert_array_equal(hist_d.action, hist_l.action)
    pd.testing.assert_frame_equal(
        pd.read_parquet(default / "data/horde/demons.parquet"), pd.read_parquet(large / "data/horde/demons.parquet")
    )


def test_truth_solves_the_goal_table_only(runs):
    default, large = runs
    q_d = pd.read_parquet(default / "data/truth/q_star.parquet")
    q_l = pd.read_parquet(large / "data/truth/q_star.parquet")
    goals_l = pd.read_parquet(large / "data/horde/goals.parquet")["goal"].to_numpy()
    assert sorted(q_d["goal"].unique()) == list(range(N_STATES))
    np.testing.assert_array_equal(np.unique(q_l["goal"]), np.sort(goals_l))
    assert len(q_l) == len(goals_l) * N_STATES * 4
    merged = q_l.merge(q_d, on=["goal", "state", "action"], suffixes=("_l", "_d"))
    assert len(merged) == len(q_l)
    np.testing.assert_allclose(merged["value_l"], merged["value_d"], rtol=0, atol=1e-11)


def test_scores_are_over_the_scored_goals(runs):
    default, large = runs
    goals_l = pd.read_parquet(large / "data/horde/goals.parquet")
    per_goal = pd.read_csv(large / "reports/per_goal.csv")
    np.testing.assert_array_equal(per_goal["goal"], np.sort(goals_l["goal"]))
    assert len(pd.read_parquet(large / "data/eval/predictions.parquet")) == len(goals_l) * N_STATES * 4
    metrics = json.loads((large / "reports/metrics.json").read_text())
    assert set(metrics) >= {"train", "test"} and np.isfinite(metrics["test"]["policy_quality"])
    boot_d = json.loads((default / "reports/bootstrap.json").read_text())
    boot_l = json.loads((large / "reports/bootstrap.json").read_text())
    assert boot_d["scored_goals"] == N_STATES and boot_l["scored_goals"] == len(goals_l)
    assert boot_l["pairs"] == boot_d["pairs"] == N_STATES * N_STATES  # the learner still trains on every goal


def test_distinct_rows_hold_each_pair_once_with_its_count(runs):
    default, large = runs
    hist = read_mcap(large / "data/experience/transitions.mcap")
    m_d = pd.read_parquet(default / "data/matrix/values.parquet")
    m_l = pd.read_parquet(large / "data/matrix/values.parquet")
    assert (m_d["count"] == 1).all() and m_d["t"].nunique() == len(hist)
    rows = m_l.drop_duplicates("t")
    pairs = set(zip(hist.state.tolist(), hist.action.tolist()))
    assert len(rows) == len(pairs) and rows["count"].sum() == len(hist)
    assert set(zip(rows["state"], rows["action"])) == pairs
    # each row's t is the pair's first transition, and its values are that transition's row of the default matrix
    first = {}
    for t, key in enumerate(zip(hist.state.tolist(), hist.action.tolist())):
        first.setdefault(key, t)
    assert all(first[(s, a)] == t for s, a, t in zip(rows["state"], rows["action"], rows["t"]))
    same = m_d[m_d["t"].isin(rows["t"])].sort_values(["t", "goal"]).reset_index(drop=True)
    np.testing.assert_array_equal(same["value"], m_l.sort_values(["t", "goal"])["value"])
    state_emb = pd.read_parquet(large / "data/factors/state_embeddings.parquet")
    assert len(state_emb) == len(pairs)


def test_observations_off_leaves_an_empty_table_and_a_log_without_pixels(runs):
    default, large = runs
    obs_d = pd.read_parquet(default / "data/env/observations.parquet")
    obs_l = pd.read_parquet(large / "data/env/observations.parquet")
    assert len(obs_d) > 0 and len(obs_l) == 0 and list(obs_l.columns) == list(obs_d.columns)
    assert read_mcap(default / "data/experience/transitions.mcap").observation is not None
    assert read_mcap(large / "data/experience/transitions.mcap").observation is None


def test_neural_demons_ask_for_the_observations(runs, tmp_path):
    _, large = runs
    params = yaml.safe_load((large / "params.yaml").read_text())
    params["horde"]["demons"] = "neural"
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    args = [
        "--transitions",
        str(large / "data/experience/transitions.mcap"),
        "--states",
        str(large / "data/env/states.parquet"),
        "--dynamics",
        str(large / "data/env/dynamics.parquet"),
    ]
    args += ["--goals", "goals.parquet", "--demons", "demons.parquet"]
    proc = run_stage(ROOT / "stages/horde.py", args, cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"}, timeout=120)
    assert proc.returncode == 2 and "env.observations: true" in proc.stderr, proc.stderr
    assert not (tmp_path / "demons.parquet").exists()


def test_q_star_of_the_large_run_is_value_iteration(runs):
    """The truth stage's table against a direct call (the world rebuilt from the env tables)."""
    from uvfa.data.tables import read_table_q, read_world

    _, large = runs
    world = read_world(str(large / "data/env/states.parquet"), str(large / "data/env/dynamics.parquet"))
    goals = np.sort(pd.read_parquet(large / "data/horde/goals.parquet")["goal"].to_numpy())
    q = read_table_q(str(large / "data/truth/q_star.parquet"), goals, world.n_states, world.n_actions)
    np.testing.assert_array_equal(q, value_iteration(world.mdp, goals))
