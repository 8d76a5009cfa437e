"""End to end: `dvc repro` in a temp copy of the repo with tiny params, and DVC's rerun rules."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest
import yaml
from dvc_repo import BIN, CHECK, copy_project, ran_after_params_edit, unknown_section_fails_repro
from dvc_repo import dvc as _dvc
from dvc_repo import ran as _ran

STAGES = [CHECK, "env", "generate", "horde", "truth", "matrix", "factorise", "regress", "evaluate", "bootstrap"]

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
    dst = copy_project(tmp_path_factory.mktemp("repo"))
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
    assert ran_after_params_edit(_dvc(repo, "repro")) == ["evaluate"]


def test_changing_rank_reruns_factorise_regress_evaluate(repo):
    _set_params(repo, {"factorise": {"rank": 3}})
    assert ran_after_params_edit(_dvc(repo, "repro")) == ["factorise", "regress", "evaluate"]
    metrics = yaml.safe_load((repo / "reports/factorise.json").read_text())
    assert metrics["rank"] == 3


def test_changing_test_goals_reruns_the_scored_stages_not_the_matrix(repo):
    """horde.test_goals changes the goal table, not the demons (their file is byte for byte the same), so DVC
    skips matrix, factorise and regress."""
    _set_params(repo, {"horde": {"test_goals": 5}})
    assert sorted(ran_after_params_edit(_dvc(repo, "repro"))) == ["bootstrap", "evaluate", "horde", "truth"]
    assert yaml.safe_load((repo / "reports/bootstrap.json").read_text())["scored_goals"] == 34 + 5
    _set_params(repo, {"horde": {"test_goals": 0}})  # back (DVC's run cache may restore rather than rerun)
    _dvc(repo, "repro")
    assert yaml.safe_load((repo / "reports/bootstrap.json").read_text())["scored_goals"] == 68


def test_changing_goal_features_reruns_regress_evaluate(repo):
    _set_params(repo, {"regress": {"goal_features": "onehot"}})
    assert ran_after_params_edit(_dvc(repo, "repro")) == ["regress", "evaluate"]


def test_changing_a_bootstrap_param_reruns_only_bootstrap(repo):
    _set_params(repo, {"bootstrap": {"held_out_fraction": 0.5}})
    assert ran_after_params_edit(_dvc(repo, "repro")) == ["bootstrap"]
    metrics = yaml.safe_load((repo / "reports/bootstrap.json").read_text())
    assert metrics["held_out_pairs"] == metrics["pairs"] // 2


def test_an_unknown_section_fails_repro_and_reruns_nothing_else(repo):
    """A section no stage lists (a misspelt one) fails the next dvc repro in the params check, naming it and the
    allowed sections; no other stage reruns."""
    unknown_section_fails_repro(
        repo,
        "genrate",
        (
            "unknown section 'genrate' (did you mean 'generate'?)",
            "the sections are env, generate, horde, matrix, factorise, regress, evaluate, bootstrap",
        ),
    )


def test_a_new_layout_file_leaves_every_stage_up_to_date(repo):
    """The stages depend on the layout file env.layout_file names, not on the layouts/ folder."""
    _dvc(repo, "repro")
    (repo / "layouts/new.txt").write_text("www\nw w\nwww\n")
    assert _ran(_dvc(repo, "repro")) == []


def test_a_fresh_checkout_writing_its_bytecode_keeps_the_contract(tmp_path):
    """The first run of a stage in a fresh checkout imports the package from source and Python writes its bytecode
    (through temp files named <module>.<tag>.pyc.<id>): caching an import, not an undeclared output."""
    import os
    import subprocess

    repo = copy_project(tmp_path / "fresh")
    assert not list((repo / "src").rglob("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    env.update(PATH=f"{BIN}{os.pathsep}{env.get('PATH', '')}", DVC_NO_ANALYTICS="1", PYTHONPATH=str(repo / "src"))
    proc = subprocess.run([str(BIN / "dvc"), "repro", "env"], cwd=repo, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert list((repo / "src/uvfa/__pycache__").glob("*.pyc"))  # the bytecode was written, by the stage
