"""uvfa.experiments.transfer: Fig. 12's one protocol (transfer against scratch), supervised (fig12_transfer) and by
direct bootstrapping (fig12_bootstrap); the schedule, the exact starts, the rows."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.goals import split_candidates, split_goals
from uvfa.core.matrix import data_matrix
from uvfa.core.metrics import held_out_scores, split_scores
from uvfa.envs.world import make_world
from uvfa.experiments import transfer as T
from uvfa.experiments.bootstrapping import build_model_for, pairs_per_update
from uvfa.experiments.common import q_table
from uvfa.plots.bootstrap import fig12_series

TINY12 = dict(env="one_room_7x7", seeds=(0,), rank=3, hidden=8, pretrain_steps=30, max_samples=200)
TINY = dict(hidden=8, rank=3, history_steps=300, episode_length=30)
F12 = T.Fig12BootstrapConfig(layout="one_room_7x7", seeds=(0,), pretrain_steps=15, max_samples=100, **TINY)


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Equal rows, NaN equal to NaN (the Q form's lookahead floor is NaN)."""
    same = lambda x, y: x == y or (isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y))  # noqa: E731
    return len(a) == len(b) and all(r.keys() == s.keys() and all(same(r[k], s[k]) for k in r) for r, s in zip(a, b))


# --- the schedule and the protocol -------------------------------------------------------------------------------


def test_fig12_schedule():
    # fig12_transfer: samples 10, 31.6, ..., 1e5 (two points a decade) -> ceil(samples / 20) updates, 0 first
    assert T.fig12_schedule(T.Fig12Config(), 20, 1).tolist() == [0, 1, 2, 5, 16, 50, 159, 500, 1582, 5000]
    assert T.fig12_schedule(T.Fig12Config(max_samples=200, batch_size=20), 20, 1).tolist() == [0, 1, 2, 5, 10]
    # fig12_bootstrap: samples from 1 (10 ** 0) up, 20 pairs per update over 40 test goals at goal_batch 0
    cfg = T.Fig12BootstrapConfig()
    per = pairs_per_update(cfg, 40)
    steps = T.fig12_schedule(cfg, per, 0)
    assert per == 20 and steps[0] == 0 and steps[-1] * per == 100_000
    assert np.all(np.diff(steps) > 0)
    assert pairs_per_update(T.Fig12BootstrapConfig(batch_size=16, goal_batch=1000), 45) == 16 * 45


@pytest.mark.parametrize("first_decade", [0, 1])
@pytest.mark.parametrize(("max_samples", "ppd", "per_update"), [(100000, 2, 20), (200, 3, 7), (99999, 5, 720)])
def test_the_one_schedule_is_each_old_one(first_decade, max_samples, ppd, per_update):
    """The schedule of both sections, written as each was before they shared it: fig12_transfer sliced the
    exponents from points_per_decade up, fig12_bootstrap took them from 0; the same floats, the same steps."""
    cfg = T.Fig12BootstrapConfig(max_samples=max_samples, points_per_decade=ppd)
    top = math.log10(max_samples)
    exponents = np.arange(0, math.floor(top * ppd) + 1)[first_decade * ppd :] / ppd
    samples = 10**exponents
    steps = np.unique(np.ceil(np.append(samples, max_samples) / per_update).astype(np.int64))
    expected = np.concatenate([[0], steps[steps >= 1]])
    got = T.fig12_schedule(cfg, per_update, first_decade)
    assert got.dtype == expected.dtype and got.tolist() == expected.tolist()


def test_transfer_and_scratch_start_from_the_exact_copy_and_from_fresh_weights():
    def fresh():
        return _seeded_linear()

    def pretrain():
        model = fresh()
        with torch.no_grad():
            model.weight.add_(1.0)
        return model

    starts = {}

    def continuation(method, model):
        starts[method] = {k: v.clone() for k, v in model.state_dict().items()}
        with torch.no_grad():
            model.weight.mul_(0.0)  # the continuation trains its own model, not the copy
        return [{"method": method}]

    rows, saved = T.transfer_and_scratch(pretrain, fresh, continuation)
    assert rows == [{"method": "transfer"}, {"method": "scratch"}]
    trained, initial = pretrain().state_dict(), fresh().state_dict()
    for k in saved:
        assert torch.equal(saved[k], trained[k]) and torch.equal(starts["transfer"][k], trained[k])
        assert torch.equal(starts["scratch"][k], initial[k])


def _seeded_linear():
    model = torch.nn.Linear(3, 2)
    with torch.no_grad():  # the seed's initial weights, the same at every call
        model.weight.copy_(torch.arange(6.0).reshape(2, 3))
        model.bias.zero_()
    return model


# --- fig12_transfer: supervised ----------------------------------------------------------------------------------


def test_fig12_transfer_starts_from_the_pretrained_uvfa_and_scratch_from_its_initial_weights():
    from uvfa.learn.training import factor_targets, train_two_stage
    from uvfa.models.architectures import build_uvfa

    cfg = T.Fig12Config(**TINY12)
    rows, pretrained = T.fig12_cell(cfg, 0)
    schedule = T.fig12_schedule(cfg, cfg.batch_size, 1)
    assert [(r["method"], r["steps"]) for r in rows] == [
        (m, int(st)) for m in ("transfer", "scratch") for st in schedule
    ]
    assert all(r["samples"] == r["steps"] * cfg.batch_size for r in rows)
    assert same_rows(rows, T.fig12_cell(cfg, 0)[0])  # deterministic
    # rebuild both starting points by hand: the pre-trained state dict is the two-stage model of the training goals
    world = make_world(cfg.env, None, cfg.gamma)
    q_star, x = world.q_star, world.features("observation")
    train, test = split_candidates(world.goal_candidates(False), cfg.train_goal_fraction, 0, "s")
    splits = {"test": test, "train": train}
    gen = torch.Generator().manual_seed(0)
    model = build_uvfa("partially_symmetric", "V", "dot", x.shape[1], x.shape[1], 4, 3, 8, generator=gen)
    init = {k: v.clone() for k, v in model.state_dict().items()}
    targets = factor_targets(data_matrix(q_star, train, "V"), 3)
    train_two_stage(model, x, targets.phi, x[train], targets.psi, 30, generator=gen, lr=cfg.lr, eval_every=30)
    for k, v in model.state_dict().items():
        assert torch.equal(v, pretrained[k]), k
    first = {r["method"]: r for r in rows if r["steps"] == 0}
    for method, state in (("transfer", pretrained), ("scratch", init)):
        model.load_state_dict(state)
        expected = split_scores(q_table(model, x, x), "V", q_star, world.mdp, splits, cfg.tau, acted_mse=True)
        for k, v in expected.items():
            assert first[method][k] == pytest.approx(v, rel=1e-12), (method, k)
    # the floors are the same for both methods, and the goal-blind one is below what pre-training gives train goals
    assert first["transfer"]["floor_goal_blind_test"] == first["scratch"]["floor_goal_blind_test"]
    assert rows[-1]["mse_test"] < first["scratch"]["mse_test"]  # scratch learns from the test goals' values


def test_fig12_bad_seed():
    with pytest.raises(ConfigError, match=r"fig12_transfer\.seeds"):
        T.fig12_cell(T.Fig12Config(**TINY12), -1)
    with pytest.raises(ConfigError, match=r"fig12_bootstrap\.seeds"):
        T.fig12_bootstrap_cell(F12, -1)


# --- fig12_bootstrap: direct bootstrapping -----------------------------------------------------------------------


def test_fig12_bootstrap_transfer_starts_from_the_saved_exact_weights():
    rows, saved = T.fig12_bootstrap_cell(F12, 0)
    buf = io.BytesIO()
    torch.save(saved, buf)  # as the cell stage saves the UVFA
    buf.seek(0)
    loaded = torch.load(buf)
    world = make_world(F12.layout, None, F12.gamma)
    x = world.features("observation")
    _, test = split_goals(world.n_states, F12.train_goal_fraction, np.random.default_rng([0, 12]))
    start = build_model_for(F12, x.shape[1], world.n_actions, 0)
    initial = {k: v.clone() for k, v in start.state_dict().items()}
    assert any(not torch.equal(initial[k], loaded[k]) for k in initial)  # pre-training moved the weights
    first = {r["method"]: r for r in rows if r["samples"] == 0}
    assert rows[0]["method"] == "transfer" and rows[0]["samples"] == 0
    for method, state in (("transfer", loaded), ("scratch", initial)):
        start.load_state_dict(state, strict=True)
        zero = held_out_scores(q_table(start, x, x[test]), world.q_star[test], world.mdp, test, F12.tau)
        assert first[method]["policy_quality_test"] == zero["policy_quality"], method
        assert first[method]["mse_test"] == zero["mse"], method


def test_fig12_bootstrap_cell_rows_and_determinism():
    rows, _ = T.fig12_bootstrap_cell(F12, 0)
    methods = [r["method"] for r in rows]
    assert set(methods) == {"transfer", "scratch"} and methods.count("transfer") == methods.count("scratch")
    assert rows == T.fig12_bootstrap_cell(F12, 0)[0]
    assert "seeds" not in rows[0] and rows[0]["layout"] == "one_room_7x7"
    series = fig12_series(rows)
    assert set(series) == {"transfer", "scratch"} and series["transfer"]["samples"][-1] == 100
