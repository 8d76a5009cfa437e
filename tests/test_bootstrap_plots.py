"""uvfa.plots.bootstrap: the panels and lines each figure draws, read off the matplotlib figure."""

from __future__ import annotations

import pytest

from uvfa.plots import bootstrap as P


@pytest.fixture
def captured(monkeypatch):
    figs = []
    monkeypatch.setattr(P, "save_figure", lambda fig, path: figs.append(fig))
    return figs


def _labels(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]


def test_figD_one_panel_per_env_one_line_per_model(captured):
    rows = [
        {"run": run, "seed": seed, "step": step, "samples": step, "policy_quality": 0.5, "mse": 0.1}
        for run in ("four_rooms_8x8-da_shared", "four_rooms_8x8-q", "lava_2x10/ds_shared")
        for seed in (0, 1)
        for step in (0, 10)
    ]
    P.figD_curves("unused.png", rows)
    (fig,) = captured
    axes = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in axes] == ["four_rooms_8x8", "lava_2x10"]
    assert _labels(axes[0]) == ["da_shared", "q"] and _labels(axes[1]) == ["ds_shared"]


def test_fig11_one_panel_per_model_with_the_random_floor(captured):
    cols = ("policy_quality", "policy_quality_held_out", "policy_quality_trained", "mse", "mse_held_out")
    rows = [
        {"model": model, "held_out_fraction": f, "seed": 0, **dict.fromkeys(cols, 0.3), "mse_trained": 0.1}
        for model in ("da_shared", "literal")
        for f in (0.0, 0.5)
    ]
    P.fig11("unused.png", rows)
    (fig,) = captured
    assert [ax.get_title() for ax in fig.axes] == ["model da_shared", "model literal"]
    assert "floor: uniform random (0)" in _labels(fig.axes[0])


def test_fig12_draws_the_floors_the_rows_carry(captured):
    base = {"seed": 0, "policy_quality_test": 0.5, "mse_test": 0.01, "policy_quality_train": 0.9, "mse_train": 0.001}
    rows = [
        {**base, "experiment": "fig12_transfer", "method": m, "samples": n, "floor_goal_blind_test": 0.24}
        for m in ("transfer", "scratch")
        for n in (0, 100)
    ]
    P.fig12("unused.png", rows)
    labels = _labels(captured[0].axes[0])
    assert labels[:2] == ["scratch", "transfer"] and "floor: goal-blind psi" in labels
    assert "floor: lookahead of V = 0" not in labels  # a column the rows do not have is not drawn
    assert "supervised" in captured[0]._suptitle.get_text()
