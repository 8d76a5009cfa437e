"""stages/cell.py and report.py: bad input is one `error:` line and exit status 2."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from stage_runner import run_stage

pytestmark = pytest.mark.slow  # end to end: stage processes or whole pipelines

ROOT = Path(__file__).resolve().parents[1]


def _run(tmp_path: Path, script: str, *args: str, params: dict | None = None):
    path = tmp_path / "params.yaml"
    path.write_text(
        yaml.safe_dump(params if params is not None else yaml.safe_load((ROOT / "experiments/params.yaml").read_text()))
    )
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return run_stage(ROOT / "stages" / script, [*args, "--params", str(path)], cwd=tmp_path, env=env, timeout=120)


@pytest.mark.parametrize(
    "script, args, expect",
    [
        ("cell.py", ["fig99", "--value", "1", "--out", "x.csv"], "unknown sweep 'fig99'"),
        ("cell.py", ["fig9_horde", "--value", "many", "--out", "x.csv"], "--value: must be a int"),
        (
            "cell.py",
            ["lava_fig3_learning_curves", "--value", "e2e_dot", "--out", "x.csv"],
            "--timings-out: required",
        ),
        ("cell.py", ["fig12_bootstrap", "--value", "0", "--out", "x.csv"], "--model-out: required"),
        (
            "cell.py",
            ["figD_embeddings", "--value", "moon-q", "--out", "x.csv", "--extras-out", "y.csv"],
            "figD_embeddings",
        ),
        ("report.py", ["fig11_bootstrap", "--root", "reports/experiments"], "missing cell"),
        ("report.py", ["fig77", "--root", "reports/experiments"], "unknown experiment 'fig77'"),
    ],
)
def test_bad_input_is_one_error_line(tmp_path, script, args, expect):
    proc = _run(tmp_path, script, *args)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and expect in lines[0], proc.stderr
    assert not (tmp_path / "x.csv").exists()


def test_bad_param_names_the_param(tmp_path):
    params = yaml.safe_load((ROOT / "experiments/params.yaml").read_text())
    params["fig11_bootstrap"]["seeds"] = 0
    proc = _run(tmp_path, "cell.py", "fig11_bootstrap", "--value", "0.5", "--out", "x.csv", params=params)
    assert proc.returncode == 2 and "fig11_bootstrap.seeds" in proc.stderr, proc.stderr
    params["fig11_bootstrap"]["seeds"] = 1
    params["fig11_bootstrap"]["wobble"] = 3
    proc = _run(tmp_path, "cell.py", "fig11_bootstrap", "--value", "0.5", "--out", "x.csv", params=params)
    assert proc.returncode == 2 and "fig11_bootstrap.wobble: unknown key" in proc.stderr, proc.stderr


def test_a_tiny_cell_writes_its_rows(tmp_path):
    params = yaml.safe_load((ROOT / "experiments/params.yaml").read_text())
    params["fig12_bootstrap"].update(pretrain_steps=5, max_samples=200, history_steps=500, hidden=16)
    proc = _run(
        tmp_path,
        "cell.py",
        "fig12_bootstrap",
        "--value",
        "1",
        "--out",
        "cells/seed_1.csv",
        "--model-out",
        "models/pre.pt",
        params=params,
    )
    assert proc.returncode == 0, proc.stderr
    import pandas as pd
    import torch

    rows = pd.read_csv(tmp_path / "cells/seed_1.csv")
    assert set(rows["method"]) == {"transfer", "scratch"}
    state = torch.load(tmp_path / "models/pre.pt", weights_only=True)
    assert state and all(torch.isfinite(v).all() for v in state.values())
