"""End to end in the experiments sub-project: widening a sweep list runs only the new cells (DVC matrix stages).

A file of its own so that it runs beside tests/test_pipeline.py (pytest -n auto --dist loadfile)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from dvc_repo import BIN, CHECK, copy_project, trim_experiments, unknown_section_fails_repro
from dvc_repo import dvc as _dvc
from dvc_repo import ran as _ran

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("dvc", path=str(BIN)) is None, reason="dvc is not installed in this environment"),
]


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    # only the fig5_rank sweep's stages, as committed: the same cells without 100 stages and a 22,000-line lock
    return trim_experiments(copy_project(tmp_path_factory.mktemp("repo")), (CHECK, "fig5_rank_cell", "fig5_rank"))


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


def test_an_unknown_section_fails_repro_and_reruns_nothing_else(repo):
    _set_experiment_params(
        repo, {"fig5_rank": {"ranks": [1], "seeds": 1, "iterations": 5, "envs": ["four_rooms"], "forms": ["V"]}}
    )
    unknown_section_fails_repro(
        repo / "experiments",
        "fig5_rnk",
        ("unknown section 'fig5_rnk' (did you mean 'fig5_rank'?)", "the sections are fig5_rank, "),
    )


def test_a_fresh_clone_has_every_committed_figure_up_to_date(tmp_path):
    """Every output of experiments/dvc.yaml is committed (cells, results, figures, and the fig12 pre-trained models
    under models/experiments/), so a fresh clone's `dvc status` there lists no stage and `make experiments` reruns
    nothing. It listed 9 stages before: the 8 fig12 cells whose models a clone did not have, and fig4_factors, which
    read the root pipeline's data (it builds its own world now)."""
    repo = copy_project(tmp_path / "clone")
    out = _dvc(repo / "experiments", "status")
    assert "Data and pipelines are up to date" in out, out


def test_the_baselines_matrix_of_runs_and_seeds_through_dvc(tmp_path_factory):
    """The baselines sweep crosses two lists (runs x seeds): each cell runs under dvc repro with its contract
    checked (params and files exactly those declared), and adding a seed runs only that seed's cells."""
    repo = trim_experiments(copy_project(tmp_path_factory.mktemp("baselines")), (CHECK, "baselines_cell", "baselines"))
    tiny = {
        "runs": ["one_room_7x7-uvfa_horde", "one_room_7x7-her_dqn"],
        "seeds": [0],
        "steps": [200, 300],
        "horde_updates": 20000,
        "regress_steps": 20,
        "dqn_learning_starts": 50,
        "dqn_target_update_interval": 50,
        "dqn_buffer_size": 1000,
    }
    _set_experiment_params(repo, {"baselines": tiny})
    first = _ran(_dvc(repo / "experiments", "repro", "baselines"))
    assert sorted(first) == [
        "baselines",
        "baselines_cell@one_room_7x7-her_dqn-0",
        "baselines_cell@one_room_7x7-uvfa_horde-0",
    ]
    out = repo / "reports/experiments/baselines"
    results = (out / "results.csv").read_text().splitlines()
    assert len(results) == 1 + 2 * 2  # header + runs x budgets
    assert results[0].split(",")[-1] == "seconds"
    assert (out / "table.md").read_text().startswith("At 300 environment steps: mean [min, max] over 1 seeds.")
    _set_experiment_params(repo, {"baselines": {"seeds": [0, 1]}})
    second = _ran(_dvc(repo / "experiments", "repro", "baselines"))
    assert sorted(second) == [
        "baselines",
        "baselines_cell@one_room_7x7-her_dqn-1",
        "baselines_cell@one_room_7x7-uvfa_horde-1",
    ]
    assert len((out / "results.csv").read_text().splitlines()) == 1 + 2 * 2 * 2
