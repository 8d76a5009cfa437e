"""The baselines experiment (uvfa.experiments.baselines): greedy policy quality by hand, the scorer against the
project's policy quality, the view's commanded goals, the SB3 learner's checkpoints, tiny cells of every method,
the report, and every bad param."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from uvfa.core.errors import ConfigError
from uvfa.core.policy import evaluate_policy, greedy_policy, greedy_policy_quality, policy_quality
from uvfa.envs.goal_env import GoalEnvView
from uvfa.envs.world import make_world, world_from_text
from uvfa.experiments.baselines import (
    METHODS,
    SCORE_COLUMNS,
    TIMING_KEYS,
    BaselinesConfig,
    Scorer,
    baselines_cell,
    baselines_report,
    parse_cell,
    parse_run,
    summary_table,
    with_timings,
)

CORRIDOR = "   \n"  # 3 free cells in a row: state k at column k; actions 0 up, 1 right, 2 down, 3 left

#: a config small enough for a test: 2 budgets, 1 seed, few updates
TINY = dict(
    steps=(200, 400),
    horde_updates=20000,
    regress_steps=50,
    boot_steps=20,
    dqn_learning_starts=50,
    dqn_target_update_interval=50,
    dqn_buffer_size=1000,
)


def tiny(**changes) -> BaselinesConfig:
    return BaselinesConfig(**{**TINY, **changes})


# --- greedy policy quality -----------------------------------------------------------------------------------------


def test_greedy_policy_splits_ties_evenly_and_ignores_scale():
    q = np.array([[1.0, 1.0, 0.0, -2.0], [0.2, 0.3, 0.1, 0.0]])
    expected = np.array([[0.5, 0.5, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(greedy_policy(q), expected)
    np.testing.assert_array_equal(greedy_policy(10.0 * q), expected)
    np.testing.assert_array_equal(greedy_policy(q + 1e-13 * np.array([0, 1, 0, 0])), expected)  # within atol: a tie
    with pytest.raises(ValueError, match="atol"):
        greedy_policy(q, atol=-1.0)


def test_greedy_value_on_a_corridor_is_the_hand_computed_return():
    """Goal: the right-hand cell (state 2), gamma 0.9. Greedy on Q*: from state 1 one step right (return 1), from
    state 0 two steps (return 0.9)."""
    world = world_from_text("gridworld", CORRIDOR, 0.9)
    q_star = world.q_star[[2]]
    v = evaluate_policy(world.mdp, np.array([2]), greedy_policy(q_star))
    np.testing.assert_allclose(v[0, :2], [0.9, 1.0], rtol=1e-12)


def test_greedy_quality_of_q_star_is_above_one_and_equals_the_normalised_return():
    world = make_world("four_rooms", None, 0.9)
    goals = np.arange(0, world.n_states, 7)
    q = world.q_star[goals]
    greedy = greedy_policy_quality(q, q, world.mdp, goals, 0.05)
    assert np.all(greedy > 1.0)  # the soft-max of Q* at tau 0.05 is not greedy
    np.testing.assert_allclose(policy_quality(q, q, world.mdp, goals, 0.05), 1.0, rtol=1e-12)
    # the greedy policy of 10 Q* is the same policy: a scale-free score
    np.testing.assert_allclose(greedy_policy_quality(10 * q, q, world.mdp, goals, 0.05), greedy, rtol=1e-12)
    with pytest.raises(ValueError, match="same shape"):
        greedy_policy_quality(q[:1], q, world.mdp, goals, 0.05)


# --- the scorer ----------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def four_rooms_scorer():
    world = make_world("four_rooms", None, 0.9)
    rng = np.random.default_rng(5)
    goals = rng.permutation(world.n_states)
    return world, Scorer(world, np.sort(goals[:40]), np.sort(goals[40:]), 0.05)


def test_the_scorer_equals_the_projects_policy_quality_on_a_hand_made_q(four_rooms_scorer):
    world, scorer = four_rooms_scorer
    q_hat = scorer.q_star + np.random.default_rng(0).normal(0, 0.05, scorer.q_star.shape)
    got = scorer.scores(q_hat)
    assert tuple(got) == SCORE_COLUMNS
    for split, goals in scorer.splits.items():
        rows = np.flatnonzero(np.isin(scorer.goals, goals))
        soft = policy_quality(q_hat[rows], scorer.q_star[rows], world.mdp, goals, 0.05)
        greedy = greedy_policy_quality(q_hat[rows], scorer.q_star[rows], world.mdp, goals, 0.05)
        np.testing.assert_allclose(got[f"policy_quality_{split}"], np.nanmean(soft), rtol=1e-12)
        np.testing.assert_allclose(got[f"greedy_quality_{split}"], np.nanmean(greedy), rtol=1e-12)
    assert got["q_star_max"] == 1.0  # reward 1 on the step into the goal, from its neighbours
    starts = scorer.starts[:, :, None] & np.ones(q_hat.shape, dtype=bool)
    assert got["q_max"] == q_hat[starts].max()


def test_the_scorers_floors_and_ceiling(four_rooms_scorer):
    _, scorer = four_rooms_scorer
    perfect = scorer.scores(scorer.q_star)
    for split in ("train", "held_out"):
        np.testing.assert_allclose(perfect[f"policy_quality_{split}"], 1.0, rtol=1e-12)
        assert perfect[f"greedy_quality_{split}"] > 1.0
        np.testing.assert_allclose(perfect[f"greedy_quality_{split}"], perfect[f"greedy_star_{split}"], rtol=1e-12)
        assert abs(perfect[f"floor_random_{split}"]) < 1e-12  # the uniform policy scores 0 by definition
        assert perfect[f"floor_goal_blind_{split}"] < 0.5
    # a goal-blind Q (every goal the training goals' mean Q*) scores what the goal-blind floor says
    blind = np.broadcast_to(scorer.q_star[:40].mean(axis=0), scorer.q_star.shape)
    got = scorer.scores(blind)
    for split in ("train", "held_out"):
        np.testing.assert_allclose(got[f"policy_quality_{split}"], got[f"floor_goal_blind_{split}"], rtol=1e-12)
        np.testing.assert_allclose(got[f"greedy_quality_{split}"], got[f"greedy_floor_goal_blind_{split}"], rtol=1e-12)
    with pytest.raises(ValueError, match="q_hat must be"):
        scorer.scores(scorer.q_star[:3])


def test_the_scorers_floors_are_the_projects_floors(four_rooms_scorer):
    from uvfa.core.metrics import floors

    world, scorer = four_rooms_scorer
    train = np.zeros(len(scorer.goals), dtype=bool)
    train[: len(scorer.splits["train"])] = True
    ref = floors(scorer.q_star, world.mdp, scorer.goals, train, "Q", 0.05)
    for split, rows in (("train", train), ("held_out", ~train)):
        np.testing.assert_allclose(scorer.fixed[f"floor_goal_blind_{split}"], np.nanmean(ref["goal_blind"][rows]))
        np.testing.assert_allclose(scorer.fixed[f"floor_random_{split}"], np.nanmean(ref["random"][rows]), atol=1e-12)


# --- the view's commanded goals ------------------------------------------------------------------------------------


def test_the_view_commands_only_the_goals_it_is_given():
    world = make_world("four_rooms", None, 0.9)
    train = np.array([3, 10, 20])
    view = GoalEnvView(world, "onehot", "coords", goals=train)
    drawn = {view.reset(seed=s)[1]["goal"] for s in range(60)}
    assert drawn == set(train.tolist())
    assert {view.reset(seed=s, options={"state": 3})[1]["goal"] for s in range(30)} == {10, 20}
    assert view.reset(options={"goal": 50})[1]["goal"] == 50  # a held-out goal may still be fixed (scoring)
    everyone = GoalEnvView(world, "onehot", "coords")
    assert len({everyone.reset(seed=s)[1]["goal"] for s in range(200)}) > 3


@pytest.mark.parametrize("goals", [[], [0, 0], [99], [-1], [1.5], [True], [[1, 2]]])
def test_the_view_refuses_bad_goals(goals):
    world = make_world("four_rooms", None, 0.9)
    with pytest.raises(ValueError, match="goals"):
        GoalEnvView(world, goals=goals)


# --- the SB3 learner -----------------------------------------------------------------------------------------------


def test_train_goal_dqn_calls_back_at_every_checkpoint():
    from uvfa.learn.her import DqnConfig, train_goal_dqn

    world = world_from_text("gridworld", CORRIDOR, 0.9)
    view = GoalEnvView(world, "onehot", "coords", max_episode_steps=10)
    seen = []
    config = DqnConfig(learning_starts=20, target_update_interval=20, buffer_size=500, hidden=(8,))
    train_goal_dqn(view, config, "pseudo_discount", 0.9, 0, (60, 30), lambda m, s, t: seen.append((s, t)))
    assert [s for s, _ in seen] == [30, 60]
    assert 0 < seen[0][1] < seen[1][1]
    with pytest.raises(ValueError, match="relabelling"):
        train_goal_dqn(view, config, "bogus", 0.9, 0, (10,), lambda *a: None)
    with pytest.raises(ValueError, match="checkpoints"):
        train_goal_dqn(view, config, "none", 0.9, 0, (), lambda *a: None)


# --- the cells -----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_a_tiny_cell_of_every_method(method):
    cfg = tiny()
    result = baselines_cell(cfg, f"one_room_7x7-{method}-0")
    frame = pd.DataFrame(result.rows)
    assert list(frame["steps"]) == [200, 400]
    assert set(SCORE_COLUMNS) <= set(frame.columns) and "seconds" not in frame.columns
    assert (frame["run"] == f"one_room_7x7-{method}").all() and (frame["method"] == method).all()
    assert np.isfinite(frame[list(SCORE_COLUMNS)].to_numpy()).all()
    timings = result.extras["timings"]
    assert tuple(timings.columns) == TIMING_KEYS and (timings["seconds"] > 0).all()


@pytest.mark.parametrize("method", ["uvfa_horde", "her_dqn"])
def test_a_cell_is_deterministic(method):
    cfg = tiny(steps=(300,))
    first, second = (baselines_cell(cfg, f"one_room_7x7-{method}-0").rows for _ in range(2))
    assert first == second


def test_the_report_writes_results_figure_and_table(tmp_path):
    rows = []
    for method in ("uvfa_horde", "her_dqn"):
        for seed in range(2):
            for steps in (100, 1000):
                row = {"run": f"four_rooms-{method}", "env": "four_rooms", "method": method, "seed": seed}
                row.update({"steps": steps, **{c: 0.1 * seed + steps / 1000 for c in SCORE_COLUMNS}})
                rows.append(row)
    results = pd.DataFrame(rows)
    cells = tmp_path / "cells"
    cells.mkdir()
    timings = results[[k for k in TIMING_KEYS if k != "seconds"]].assign(seconds=2.5)
    timings.to_csv(cells / "x_timings.csv", index=False)
    merged = with_timings(results, lambda suffix: [cells / f"x{suffix}.csv"])
    assert (merged["seconds"] == 2.5).all() and len(merged) == len(results)
    baselines_report(tmp_path, merged, None)
    assert (tmp_path / "baselines.png").stat().st_size > 10_000
    table = summary_table(merged)
    assert list(table["method"]) == ["uvfa_horde", "her_dqn"]
    np.testing.assert_allclose(table["greedy_quality_train_min"], 1.0)
    np.testing.assert_allclose(table["greedy_quality_train_max"], 1.1)
    text = (tmp_path / "table.md").read_text()
    assert "At 1000 environment steps: mean [min, max] over 2 seeds." in text
    assert "| four_rooms | her_dqn | 1.050 [1.000, 1.100] |" in text
    # means over seeds 0.15 at 100 steps and 1.05 at 1000: 0.5 is first reached at 1000
    assert list(table["steps_to_half"]) == [1000.0, 1000.0]
    low = merged.assign(greedy_quality_train=0.1)
    assert summary_table(low)["steps_to_half"].isna().all()
    assert text.rstrip().endswith("| 2.5 | 1000 |")


def test_a_missing_timing_is_refused(tmp_path):
    results = pd.DataFrame([{"run": "a-b", "env": "a", "method": "b", "seed": 0, "steps": 10}])
    pd.DataFrame(columns=list(TIMING_KEYS)).to_csv(tmp_path / "x_timings.csv", index=False)
    with pytest.raises(Exception, match="no timing"):
        with_timings(results, lambda suffix: [tmp_path / f"x{suffix}.csv"])


# --- bad params ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "run", ["four_rooms", "four_rooms-her", "nowhere-her_dqn", "four_rooms-her_dqn-0", "gym-her_dqn", 3]
)
def test_a_bad_run_is_refused(run):
    with pytest.raises(ConfigError, match=r"^baselines.runs: each run must be 'world-method'"):
        parse_run(run)


def test_parse_run_and_cell():
    assert parse_run("minigrid_fourrooms-dqn_goal") == ("minigrid_fourrooms", "dqn_goal")
    assert parse_cell("minigrid_fourrooms-dqn_goal-12") == ("minigrid_fourrooms", "dqn_goal", 12)


@pytest.mark.parametrize("value", ["four_rooms-her_dqn", "four_rooms-her_dqn-x", "four_rooms-her_dqn--1", 7])
def test_a_bad_cell_value_is_refused(value):
    with pytest.raises(ConfigError, match=r"^--value: a baselines cell is 'world-method-seed'"):
        parse_cell(value)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"steps": (1000, 100)}, "baselines.steps: must be distinct and ascending"),
        ({"steps": (100, 100)}, "baselines.steps: must be distinct and ascending"),
        ({"steps": ()}, "baselines.steps: must list at least one"),
        ({"steps": (0, 10)}, "baselines.steps: must be a list of integers >= 1"),
        ({"train_goal_fraction": 0.0}, "baselines.train_goal_fraction"),
        ({"state_features": "pixels"}, "baselines.state_features: must be one of onehot, coords"),
        ({"runs": ()}, "baselines.runs: must list at least one"),
        ({"seeds": (0, -1)}, "baselines.seeds: must be a list of integers >= 0"),
        ({"dqn_exploration_fraction": 1.5}, "baselines.dqn_exploration_fraction"),
        ({"horde_updates": 0}, "baselines.horde_updates"),
    ],
)
def test_bad_params_are_refused(changes, match):
    with pytest.raises(ConfigError, match=match):
        tiny(**changes)


def test_a_split_with_no_held_out_goal_is_refused():
    with pytest.raises(
        ConfigError,
        match="baselines.train_goal_fraction: 1.0 of 27 states gives 27 training goals; it must leave at least one",
    ):
        baselines_cell(tiny(train_goal_fraction=1.0), "one_room_7x7-uvfa_horde-0")


def test_a_rank_above_the_data_is_refused():
    with pytest.raises(ConfigError, match="baselines.rank: rank 500 exceeds"):
        baselines_cell(tiny(rank=500), "one_room_7x7-uvfa_horde-0")


def test_the_dqn_config_carries_every_dqn_field():
    cfg = tiny(dqn_hidden=32, dqn_lr=0.01)
    dqn = cfg.dqn_config()
    assert dqn.hidden == (32,) and dqn.learning_rate == 0.01 and dqn.learning_starts == 50
    dqn_fields = {f.name for f in dataclasses.fields(cfg) if f.name.startswith("dqn_")}
    # every hyperparameter but the kernel choices (the same update rule, the same network), which the cells leave on
    kernels = {"fused_adam", "lookup_first_layer"}
    assert len(dqn_fields) == len([f for f in dataclasses.fields(dqn) if f.name not in kernels])
    assert dqn.fused_adam and dqn.lookup_first_layer
