"""End to end: `dvc repro` in a temp copy of the repo with tiny params, and DVC's rerun rules."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
STAGES = ["truth", "generate", "horde", "matrix", "factorise", "regress", "evaluate", "bootstrap"]

TINY = {
    "generate": {"steps": 400, "episode_length": 50},
    "horde": {"updates": 20000},
    "factorise": {"rank": 5},
    "regress": {"steps": 60, "log_every": 10},
    "bootstrap": {"steps": 40, "log_every": 10, "hidden": 16},
}

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("dvc", path=str(BIN)) is None, reason="dvc is not installed in this environment"),
]


def _project_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout.decode()
    return [p for p in out.split("\0") if p and (ROOT / p).is_file()]


def _dvc(repo: Path, *args: str) -> str:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "DVC_NO_ANALYTICS": "1"}
    proc = subprocess.run([str(BIN / "dvc"), *args], cwd=repo, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, f"dvc {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout + proc.stderr


def _ran(output: str) -> list[str]:
    return re.findall(r"Running stage '(?:[^':]*:)?([^']+)'", output)


def _set_params(repo: Path, changes: dict) -> None:
    path = repo / "params.yaml"
    params = yaml.safe_load(path.read_text())
    for section, values in changes.items():
        params[section].update(values)
    path.write_text(yaml.safe_dump(params, sort_keys=False))


def _outputs(repo: Path) -> dict[str, str]:
    """sha256 of every out and metric that dvc.yaml declares."""
    spec = yaml.safe_load((repo / "dvc.yaml").read_text())
    paths = []
    for stage in spec["stages"].values():
        for key in ("outs", "metrics"):
            for item in stage.get(key, []):
                paths.append(item if isinstance(item, str) else next(iter(item)))
    return {p: hashlib.sha256((repo / p).read_bytes()).hexdigest() for p in paths}


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    dst = tmp_path_factory.mktemp("repo")
    for rel in _project_files():
        target = dst / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, target)
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    _set_params(dst, TINY)
    return dst


def test_repro_runs_every_stage_then_nothing(repo):
    first = _ran(_dvc(repo, "repro"))
    assert sorted(first) == sorted(STAGES)
    second = _dvc(repo, "repro")
    assert _ran(second) == []
    assert "up to date" in second
    status = _dvc(repo, "status", "dvc.yaml")
    assert "up to date" in status


def test_forced_rerun_is_byte_identical(repo):
    before = _outputs(repo)
    assert len(before) >= 15
    assert sorted(_ran(_dvc(repo, "repro", "--force"))) == sorted(STAGES)
    assert _outputs(repo) == before


def test_changing_tau_reruns_only_evaluate(repo):
    _set_params(repo, {"evaluate": {"tau": 0.1}})
    assert _ran(_dvc(repo, "repro")) == ["evaluate"]


def test_changing_rank_reruns_factorise_regress_evaluate(repo):
    _set_params(repo, {"factorise": {"rank": 3}})
    assert _ran(_dvc(repo, "repro")) == ["factorise", "regress", "evaluate"]
    metrics = yaml.safe_load((repo / "reports/factorise.json").read_text())
    assert metrics["rank"] == 3


def test_changing_goal_features_reruns_regress_evaluate(repo):
    _set_params(repo, {"regress": {"goal_features": "onehot"}})
    assert _ran(_dvc(repo, "repro")) == ["regress", "evaluate"]


def test_changing_a_bootstrap_param_reruns_only_bootstrap(repo):
    _set_params(repo, {"bootstrap": {"held_out_fraction": 0.5}})
    assert _ran(_dvc(repo, "repro")) == ["bootstrap"]
    metrics = yaml.safe_load((repo / "reports/bootstrap.json").read_text())
    assert metrics["held_out_pairs"] == metrics["pairs"] // 2


def _set_experiment_params(repo: Path, changes: dict) -> None:
    path = repo / "experiments" / "params.yaml"
    params = yaml.safe_load(path.read_text())
    for section, values in changes.items():
        params[section].update(values)
    path.write_text(yaml.safe_dump(params, sort_keys=False))


def test_widening_a_sweep_runs_only_the_new_cells(repo):
    _set_experiment_params(
        repo, {"fig5_rank": {"ranks": [1], "seeds": 2, "iterations": 5, "envs": ["four_rooms"], "forms": ["V"]}}
    )
    _dvc(repo, "repro", "truth")  # experiments/ is a DVC project of its own: the root's truth tables first
    first = _ran(_dvc(repo / "experiments", "repro", "fig5_rank"))
    assert sorted(first) == ["fig5_rank", "fig5_rank_cell@1"]
    results = (repo / "reports/experiments/fig5_rank/results.csv").read_text().splitlines()
    assert len(results) == 1 + 1 * 2 * 2  # header + (ranks x seeds x {als, svd_full}), one env, one form
    _set_experiment_params(repo, {"fig5_rank": {"ranks": [1, 2]}})
    second = _ran(_dvc(repo / "experiments", "repro", "fig5_rank"))
    assert sorted(second) == ["fig5_rank", "fig5_rank_cell@2"]
    widened = (repo / "reports/experiments/fig5_rank/results.csv").read_text().splitlines()
    assert len(widened) == 1 + 2 * 2 * 2
    assert set(results) <= set(widened)  # the old cells' rows are kept as they were
