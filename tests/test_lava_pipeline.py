"""The Algorithm 1 pipeline on every LavaWorld variant, selected by env params alone.

The stage scripts run in this process (runpy, as `python stages/<name>.py` would run them) in a
temp folder with tiny params, so the suite pays for importing torch once.
"""

from __future__ import annotations

import json
import runpy
import shlex
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from PIL import Image

from uvfa.data.experience import read_mcap
from uvfa.envs.lavaworld import LAVA_LAYOUTS
from uvfa.envs.world import make_world

pytestmark = pytest.mark.slow  # end to end: stage processes or whole pipelines

ROOT = Path(__file__).resolve().parents[1]
STAGES = ["env", "generate", "horde", "truth", "matrix", "factorise", "regress", "evaluate"]

TINY = {
    "generate": {"steps": 600, "episode_length": 40, "seed": 0},
    "horde": {
        "updates": 30000,
        "seed": 1,
        "neural_updates": 60,
        "neural_batch_size": 16,
        "neural_hidden": 32,
        "neural_target_update_every": 20,
    },
    "factorise": {"rank": 4},
    "regress": {
        "steps": 40,
        "log_every": 10,
        "hidden": 32,
        "state_features": "observation",
        "goal_features": "observation",
    },
    "evaluate": {"figure_goals": 2},
    "bootstrap": {
        "steps": 30,
        "batch_size": 8,
        "hidden": 16,
        "rank": 4,
        "log_every": 10,
        "state_features": "observation",
        "goal_features": "observation",
    },
}


#: Each stage's argv, as dvc.yaml's cmd gives it (the paths live there only).
COMMANDS = {
    name: shlex.split(entry["cmd"])[1:]
    for name, entry in yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"].items()
}


def run_stage(folder: Path, name: str, monkeypatch) -> None:
    monkeypatch.chdir(folder)
    argv = COMMANDS[name]
    monkeypatch.setattr(sys, "argv", [str(ROOT / argv[0]), *argv[1:]])
    monkeypatch.syspath_prepend(str(ROOT / "stages"))
    runpy.run_path(str(ROOT / argv[0]), run_name="__main__")


def pipeline(tmp_path: Path, monkeypatch, env: dict, **sections) -> Path:
    params = {k: dict(v) for k, v in TINY.items()}
    params["env"] = env
    for section, values in sections.items():
        params[section].update(values)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    for name in STAGES:
        run_stage(tmp_path, name, monkeypatch)
    return tmp_path


@pytest.mark.parametrize("name", list(LAVA_LAYOUTS))
def test_pipeline_runs_on_every_lavaworld(tmp_path, monkeypatch, name):
    folder = pipeline(tmp_path, monkeypatch, {"name": name, "gamma": 0.9})
    world = make_world(name, None, 0.9)
    states = pd.read_parquet(folder / "data/env/states.parquet")
    np.testing.assert_array_equal(states[["room", "row", "col"]].to_numpy(), world.cells)
    np.testing.assert_array_equal(states["lava"].to_numpy(), world.lava)
    obs = pd.read_parquet(folder / "data/env/observations.parquet")
    assert len(obs) == world.n_states * world.height * world.width * 4
    cube = obs["value"].to_numpy().reshape(world.observations.shape)
    np.testing.assert_array_equal(cube, world.observations)
    history = read_mcap(folder / "data/experience/transitions.mcap")
    np.testing.assert_array_equal(history.observation, world.observations[history.state])
    assert np.all(history.discount[world.lava[history.next_state]] == 0)  # entering lava ends it, gamma_ext = 0
    metrics = json.loads((folder / "reports/metrics.json").read_text())
    for split in ("train", "test"):
        assert np.isfinite(metrics[split]["mse"]) and np.isfinite(metrics[split]["policy_quality"])
    per_goal = pd.read_csv(folder / "reports/per_goal.csv")
    assert set(per_goal["room"]) == set(range(world.n_rooms))
    with Image.open(folder / "reports/figures/value_maps.png") as image:  # a real figure, not an empty file
        assert image.format == "PNG" and min(image.size) >= 200
        pixels = np.asarray(image.convert("RGB")).reshape(-1, 3)
    assert len(np.unique(pixels, axis=0)) > 16  # maps drawn in a colour scale, not a blank canvas


def test_neural_demons_see_only_observations(tmp_path, monkeypatch):
    """horde.demons: neural on a layout whose two rooms look alike: aliased states get equal demon values."""
    layouts = tmp_path / "layouts"
    layouts.mkdir()
    (layouts / "twins.txt").write_text("E..\n.L.\n..D\n\nE..\n.L.\n..D\n")
    folder = pipeline(
        tmp_path,
        monkeypatch,
        {"name": "lava_file", "layout_file": "layouts/twins.txt", "gamma": 0.9},
        horde={"demons": "neural", "train_goal_fraction": 0.5},
    )
    demons = pd.read_parquet(folder / "data/horde/demons.parquet")
    world = make_world("lava_file", str(layouts / "twins.txt"), 0.9)
    q = demons.pivot_table(index=["goal", "state"], columns="action", values="value")
    goal = int(demons["goal"].iloc[0])
    a = int(np.flatnonzero((world.cells[:, 0] == 0) & (world.cells[:, 1] == 0) & (world.cells[:, 2] == 1))[0])
    b = int(np.flatnonzero((world.cells[:, 0] == 1) & (world.cells[:, 1] == 0) & (world.cells[:, 2] == 1))[0])
    # a and b have identical observations, but they are different rows of one batched torch forward
    # pass (rows 1 and 9 of 16), and a GEMM kernel need not treat every row position (main tile vs
    # remainder tile, which depends on the CPU's vector width) with the same rounding, so bit
    # equality is not guaranteed on every CPU. rtol=1e-5, atol=1e-6 (~100 float32 ulps at |Q| ~ 0.25)
    # still fails a demon that sees the true state: the nearest non-aliased state differs by ~0.06.
    np.testing.assert_allclose(q.loc[(goal, a)].to_numpy(), q.loc[(goal, b)].to_numpy(), rtol=1e-5, atol=1e-6)
    assert np.isfinite(json.loads((folder / "reports/metrics.json").read_text())["test"]["mse"])


def test_lava_pipeline_is_deterministic(tmp_path, monkeypatch):
    env = {"name": "two_rooms_7x7", "gamma": 0.9}
    a = (
        pipeline(tmp_path / "a", monkeypatch, env, horde={"demons": "neural"})
        if (tmp_path / "a").mkdir() is None
        else None
    )
    b = (
        pipeline(tmp_path / "b", monkeypatch, env, horde={"demons": "neural"})
        if (tmp_path / "b").mkdir() is None
        else None
    )
    for rel in (
        "data/experience/transitions.mcap",
        "data/horde/demons.parquet",
        "data/matrix/values.parquet",
        "models/uvfa.pt",
        "reports/metrics.json",
        "reports/figures/value_maps.png",
    ):
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


def test_bootstrap_stage_on_lavaworld(tmp_path, monkeypatch):
    """Direct bootstrapping from the MCAP log on pixel observations; metrics on held-out and trained pairs."""
    folder = pipeline(tmp_path, monkeypatch, {"name": "two_rooms_7x7", "gamma": 0.9})
    run_stage(folder, "bootstrap", monkeypatch)
    metrics = json.loads((folder / "reports/bootstrap.json").read_text())
    world = make_world("two_rooms_7x7", None, 0.9)
    assert metrics["pairs"] == world.n_states**2
    assert metrics["held_out_pairs"] == round(0.25 * world.n_states**2)
    held = pd.read_parquet(folder / "data/bootstrap/held_out.parquet")
    assert len(held) == metrics["held_out_pairs"]
    for key in ("policy_quality_held_out", "policy_quality_trained", "mse_held_out", "mse_trained"):
        assert np.isfinite(metrics[key]), key
    state = torch.load(folder / "models/bootstrap.pt", weights_only=True)
    assert state and all(torch.isfinite(v).all() for v in state.values() if v.is_floating_point())


def test_bootstrap_divergence_writes_no_model(tmp_path, monkeypatch, capsys):
    folder = pipeline(tmp_path, monkeypatch, {"name": "one_room_7x7", "gamma": 0.9}, bootstrap={"lr": 1e30})
    with pytest.raises(SystemExit) as exit_info:
        run_stage(folder, "bootstrap", monkeypatch)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "diverged at update" in err[0] and "bootstrap.lr=1e+30" in err[0]
    assert not (folder / "models/bootstrap.pt").exists() and not (folder / "models/bootstrap.json").exists()
    report = json.loads((folder / "reports/bootstrap/divergence.json").read_text())
    assert report["step"] >= 1 and len(report["loss_history"]) == report["step"]
    assert report["bootstrap"]["lr"] == 1e30
