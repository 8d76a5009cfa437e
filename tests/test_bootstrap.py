"""uvfa.learn.bootstrap: direct bootstrapping with the Q-learning form of Equation 1 (section 5.3)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from uvfa.core.errors import UvfaError
from uvfa.core.policy import policy_quality
from uvfa.core.truth import value_iteration
from uvfa.data.experience import History, random_walk
from uvfa.envs.gridworld import grid_mdp, load_layout
from uvfa.envs.world import make_world
from uvfa.learn.bootstrap import (
    BootstrapConfig,
    DivergenceError,
    bootstrap_targets,
    held_out_pairs,
    lr_at,
    train_bootstrap,
)
from uvfa.models.architectures import build_uvfa

GAMMA = 0.9
RIGHT = 1


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


# The chain 0 - 1 - 2 (a 1 x 3 corridor), states at x = 0, 0.5, 1; one goal: state 2.
X_CHAIN = np.array([[0.0], [0.5], [1.0]], dtype=np.float32)
GOAL_STATES = np.array([2])
X_GOAL = X_CHAIN[GOAL_STATES]


def history(transitions: list[tuple[int, int, int]], gamma_ext=(GAMMA, GAMMA, GAMMA)) -> History:
    """A History of (s, a, s') triples on the chain, gamma_ext per state."""
    s, a, s2 = (np.array(c, dtype=np.int64) for c in zip(*transitions))
    g = np.asarray(gamma_ext, dtype=np.float64)
    n = len(s)
    zeros = np.zeros(n, dtype=np.int64)
    return History(
        t=np.arange(n),
        episode=zeros,
        state=s,
        row=zeros,
        col=s,
        action=a,
        next_state=s2,
        next_row=zeros,
        next_col=s2,
        reward=np.zeros(n),
        discount=g[s2],
        state_discount=g[s],
    )


def chain_model(h="distance", seed=0):
    return build_uvfa("two_stream", "Q", h, 1, 1, 4, 3, hidden=8, gamma=GAMMA, generator=gen(seed))


def q_of(model, s: int) -> torch.Tensor:
    """Q(s, ., goal 2): (A,)."""
    with torch.no_grad():
        return model(torch.as_tensor(X_CHAIN[[s]]), torch.as_tensor(X_GOAL))[0]


def params(model) -> list[torch.Tensor]:
    return [p.detach().clone() for p in model.parameters()]


# --- bootstrap_targets ---------------------------------------------------------------------------


def test_bootstrap_targets_by_hand():
    q_next = torch.tensor([[0.1, 0.7, 0.3], [0.5, 0.2, 0.4], [0.9, 0.9, 0.0]])
    reward = torch.tensor([0.0, 1.0, 0.0])
    discount = torch.tensor([0.9, 0.0, 0.5])
    out = bootstrap_targets(q_next, reward, discount)
    assert torch.allclose(out, torch.tensor([0.9 * 0.7, 1.0, 0.5 * 0.9]))
    with pytest.raises(ValueError, match="q_next must be"):
        bootstrap_targets(q_next[0, 0], reward[0], discount[0])
    with pytest.raises(ValueError, match="reward and discount"):
        bootstrap_targets(q_next[0], reward, discount)
    with pytest.raises(ValueError, match="reward and discount"):
        bootstrap_targets(q_next, reward[:2], discount)


# --- one update on the hand-made chain -----------------------------------------------------------


def test_update_into_goal_has_target_one():
    """From s=1, right into the goal 2: r_g = 1, gamma_g(2) = 0, so the target is 1."""
    model = chain_model()
    q1 = float(q_of(model, 1)[RIGHT])
    curve = train_bootstrap(
        model,
        history([(1, RIGHT, 2)]),
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=1, batch_size=1),
        generator=gen(0),
    )
    assert curve.loss[0] == pytest.approx((q1 - 1.0) ** 2, rel=1e-5)


def test_update_one_step_away_bootstraps_on_current_q():
    """From s=0, right into 1: r_g = 0, gamma_g(1) = gamma, so the target is gamma max_a Q(1, a, 2)."""
    model = chain_model()
    q0 = float(q_of(model, 0)[RIGHT])
    target = GAMMA * float(q_of(model, 1).max())
    assert abs(target) > 0.05  # the bootstrap term is not negligible, so a wrong target shows
    curve = train_bootstrap(
        model,
        history([(0, RIGHT, 1)]),
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=1, batch_size=1),
        generator=gen(0),
    )
    assert curve.loss[0] == pytest.approx((q0 - target) ** 2, rel=1e-5)
    assert curve.loss[0] != pytest.approx(q0**2, rel=1e-3)  # not a target of 0


def test_no_reward_when_leaving_an_externally_terminal_state():
    """R_g = 0 when gamma_ext(s_t) = 0, even on entering g; gamma_g(g) = 0 still: target 0."""
    model = chain_model()
    q1 = float(q_of(model, 1)[RIGHT])
    curve = train_bootstrap(
        model,
        history([(1, RIGHT, 2)], gamma_ext=(GAMMA, 0.0, GAMMA)),
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=1, batch_size=1),
        generator=gen(0),
    )
    assert curve.loss[0] == pytest.approx(q1**2, rel=1e-5)


def test_target_network_is_frozen_between_copies():
    """target_update_every > steps: step 2 bootstraps on the initial Q(1, ., 2); 0 or 1: on the updated one."""
    hist, cfg = history([(0, RIGHT, 1)]), dict(batch_size=1, lr=0.05)
    initial = chain_model()
    frozen_target = GAMMA * float(q_of(initial, 1).max())
    after_one = chain_model()
    train_bootstrap(after_one, hist, X_CHAIN, X_GOAL, GOAL_STATES, BootstrapConfig(steps=1, **cfg), generator=gen(0))
    q0_step2 = float(q_of(after_one, 0)[RIGHT])
    live_target = GAMMA * float(q_of(after_one, 1).max())
    assert abs(frozen_target - live_target) > 1e-4
    for every, target in ((1000, frozen_target), (0, live_target), (1, live_target)):
        curve = train_bootstrap(
            chain_model(),
            hist,
            X_CHAIN,
            X_GOAL,
            GOAL_STATES,
            BootstrapConfig(steps=2, target_update_every=every, **cfg),
            generator=gen(0),
            eval_every=1,
        )
        assert curve.loss[1] == pytest.approx((q0_step2 - target) ** 2, rel=1e-4)


# --- held-out pairs ------------------------------------------------------------------------------


def test_held_out_pairs_count_and_seed():
    mask = held_out_pairs(10, 7, 0.3, gen(1))
    assert mask.shape == (10, 7) and mask.dtype == torch.bool
    assert int(mask.sum()) == round(0.3 * 70)
    assert torch.equal(mask, held_out_pairs(10, 7, 0.3, gen(1)))
    assert not torch.equal(mask, held_out_pairs(10, 7, 0.3, gen(2)))
    assert int(held_out_pairs(3, 4, 0.0, gen(0)).sum()) == 0
    with pytest.raises(ValueError, match="fraction"):
        held_out_pairs(3, 4, 1.5, gen(0))


def test_held_out_pairs_get_no_gradient():
    """Every transition starts at state 0 and the only goal is 2: held out (0, 2), nothing moves."""
    hist = history([(0, RIGHT, 1), (0, 0, 0), (0, 3, 0), (0, 2, 0)])
    held = np.zeros((3, 1), dtype=bool)
    held[0, 0] = True
    model = chain_model()
    before = params(model)
    curve = train_bootstrap(
        model,
        hist,
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=50, batch_size=4),
        generator=gen(0),
        held_out=held,
        eval_every=10,
    )
    assert all(torch.equal(p, q) for p, q in zip(before, params(model)))
    assert np.all(curve.metrics["kept"] == 0.0)
    # positive control: the same run without the mask changes the model
    control = chain_model()
    curve = train_bootstrap(
        control,
        hist,
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=50, batch_size=4),
        generator=gen(0),
        held_out=None,
        eval_every=10,
    )
    assert any(not torch.equal(p, q) for p, q in zip(before, params(control)))
    assert np.all(curve.metrics["kept"] == 1.0)
    # a mask of other pairs does not stop the updates
    other = np.zeros((3, 1), dtype=bool)
    other[1, 0] = True
    model = chain_model()
    train_bootstrap(
        model,
        hist,
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=50, batch_size=4),
        generator=gen(0),
        held_out=other,
    )
    assert all(torch.equal(p, q) for p, q in zip(params(control), params(model)))


# --- divergence guard ----------------------------------------------------------------------------


def test_divergence_guard_fires_on_huge_learning_rate():
    hist = history([(0, RIGHT, 1), (1, RIGHT, 2), (1, 3, 0)])
    model = chain_model(h="dot")
    cfg = BootstrapConfig(steps=100, batch_size=3, lr=1e30)
    with pytest.raises(DivergenceError) as info:
        train_bootstrap(model, hist, X_CHAIN, X_GOAL, GOAL_STATES, cfg, generator=gen(0))
    err = info.value
    assert isinstance(err, UvfaError)
    assert 1 <= err.step < 100
    assert f"step {err.step}" in str(err)
    assert isinstance(err.loss_history, list) and len(err.loss_history) == err.step
    assert np.isfinite(err.loss_history[0])
    assert err.config is cfg


# --- config and inputs ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change,field",
    [
        (dict(steps=0), "steps"),
        (dict(steps=2.5), "steps"),
        (dict(batch_size=0), "batch_size"),
        (dict(lr=0.0), "lr"),
        (dict(lr=float("inf")), "lr"),
        (dict(lr=float("nan")), "lr"),
        (dict(target_update_every=-1), "target_update_every"),
        (dict(held_out_fraction=1.0), "held_out_fraction"),
        (dict(held_out_fraction=-0.1), "held_out_fraction"),
        (dict(seed=-1), "seed"),
        (dict(check_every=0), "check_every"),
        (dict(fused_adam=1), "fused_adam"),
        (dict(reuse_psi="yes"), "reuse_psi"),
        (dict(lr_decay_from=1.5), "lr_decay_from"),
        (dict(lr_decay_from=-0.1), "lr_decay_from"),
        (dict(lr_decay_from=True), "lr_decay_from"),
        (dict(lr_final=0.0), "lr_final"),
        (dict(lr_final=1.5), "lr_final"),
        (dict(lr_final="0.1"), "lr_final"),
    ],
)
def test_config_validation_names_the_field(change, field):
    kwargs = dict(steps=10)
    kwargs.update(change)
    with pytest.raises(ValueError, match=f"^{field} must"):
        BootstrapConfig(**kwargs)


def test_config_is_a_declared_config():
    """BootstrapConfig is a uvfa.core.validate.Config of no section: every field declares its check (no validate of
    its own), and the messages name the bare field."""
    from uvfa.core.validate import Config

    assert issubclass(BootstrapConfig, Config) and BootstrapConfig.section == ""
    assert "validate" not in vars(BootstrapConfig)
    assert all("check" in f.metadata for f in dataclasses.fields(BootstrapConfig))
    with pytest.raises(TypeError, match="steps"):
        BootstrapConfig()  # steps has no default


def test_from_config_takes_the_shared_fields_by_name():
    """The root stage's section gives the learner its eight shared fields, as stages/bootstrap.py once wrote out."""
    from uvfa.core.config import BootstrapStageConfig

    for cfg in (BootstrapStageConfig(), BootstrapStageConfig(steps=7, goal_batch=0, held_out_fraction=0.1, seed=9)):
        by_hand = BootstrapConfig(
            steps=cfg.steps,
            batch_size=cfg.batch_size,
            goal_batch=cfg.goal_batch,
            lr=cfg.lr,
            target_update_every=cfg.target_update_every,
            held_out_fraction=cfg.held_out_fraction,
            seed=cfg.seed,
            compiled=cfg.compiled,
        )
        assert BootstrapConfig.from_config(cfg) == by_hand
    assert BootstrapConfig.from_config(cfg, steps=3, check_every=2) == dataclasses.replace(
        by_hand, steps=3, check_every=2
    )


def test_lr_at_by_hand():
    """lr for the first half of 10 updates, then lr * 0.1 ** ((step / 10 - 0.5) / 0.5): 0.1 ** 0.2 at step 6, 0.1 at
    the last; constant when either end is 1."""
    c = BootstrapConfig(steps=10, lr=2.0, lr_decay_from=0.5, lr_final=0.1)
    assert [lr_at(c, s) for s in (1, 5)] == [2.0, 2.0]
    assert lr_at(c, 6) == pytest.approx(2.0 * 0.1**0.2, rel=1e-12)
    assert lr_at(c, 8) == pytest.approx(2.0 * 0.1**0.6, rel=1e-12)
    assert lr_at(c, 10) == pytest.approx(0.2, rel=1e-12)
    assert lr_at(BootstrapConfig(steps=4, lr=0.5, lr_decay_from=0.0, lr_final=0.25), 2) == pytest.approx(0.25)
    for constant in (BootstrapConfig(steps=10, lr=2.0), BootstrapConfig(steps=10, lr=2.0, lr_final=0.1)):
        assert constant.constant_lr and {lr_at(constant, s) for s in range(1, 11)} == {2.0}


def test_adam_steps_with_the_scheduled_learning_rate(monkeypatch):
    """Each update's Adam step uses lr_at of that update; the default schedule leaves the rate untouched."""
    from uvfa.learn import training

    seen = []
    step = training.Adam.step
    monkeypatch.setattr(training.Adam, "step", lambda self: (seen.append(self.lr), step(self))[1])
    hist = history([(0, RIGHT, 1), (1, RIGHT, 2)])
    cfg = BootstrapConfig(steps=4, batch_size=2, lr=0.01, lr_decay_from=0.25, lr_final=0.5)
    train_bootstrap(chain_model(), hist, X_CHAIN, X_GOAL, GOAL_STATES, cfg, generator=gen(1))
    assert seen == [lr_at(cfg, s) for s in range(1, 5)] and seen[0] == 0.01 and seen[-1] == pytest.approx(0.005)
    seen.clear()
    train_bootstrap(
        chain_model(), hist, X_CHAIN, X_GOAL, GOAL_STATES, BootstrapConfig(steps=3, lr=0.01), generator=gen(1)
    )
    assert seen == [0.01] * 3


def test_compiled_refuses_a_learning_rate_schedule():
    hist = history([(0, RIGHT, 1)])
    cfg = BootstrapConfig(steps=2, goal_batch=1, compiled=True, lr_final=0.5, lr_decay_from=0.0)
    with pytest.raises(ValueError, match="compiled: true keeps Adam's learning rate constant"):
        train_bootstrap(chain_model(), hist, X_CHAIN, X_GOAL, GOAL_STATES, cfg)


def test_input_errors():
    hist, cfg = history([(0, RIGHT, 1)]), BootstrapConfig(steps=1)
    with pytest.raises(ValueError, match="Q-form"):
        v_model = build_uvfa("two_stream", "V", "distance", 1, 1, None, 3, hidden=8, generator=gen(0))
        train_bootstrap(v_model, hist, X_CHAIN, X_GOAL, GOAL_STATES, cfg)
    with pytest.raises(ValueError, match="held_out must be"):
        train_bootstrap(chain_model(), hist, X_CHAIN, X_GOAL, GOAL_STATES, cfg, held_out=np.zeros((2, 1), bool))
    with pytest.raises(ValueError, match="goal_states must"):
        train_bootstrap(chain_model(), hist, X_CHAIN, X_GOAL, np.array([3]), cfg)
    with pytest.raises(ValueError, match="x_states must be"):
        train_bootstrap(chain_model(), hist, np.zeros((3, 2), np.float32), X_GOAL, GOAL_STATES, cfg)


# --- determinism ---------------------------------------------------------------------------------


def test_same_seed_same_parameters():
    hist = history([(0, RIGHT, 1), (1, RIGHT, 2), (1, 3, 0), (2, 3, 1)])
    cfg = BootstrapConfig(steps=30, batch_size=5, seed=3)
    runs = []
    for seed in (3, 3, 4):
        model = chain_model()
        train_bootstrap(model, hist, X_CHAIN, X_GOAL, GOAL_STATES, BootstrapConfig(steps=30, batch_size=5, seed=seed))
        runs.append(params(model))
    assert all(torch.equal(p, q) for p, q in zip(runs[0], runs[1]))
    assert any(not torch.equal(p, q) for p, q in zip(runs[0], runs[2]))
    model = chain_model()  # an explicit generator overrides config.seed
    train_bootstrap(model, hist, X_CHAIN, X_GOAL, GOAL_STATES, cfg, generator=gen(3))
    assert all(torch.equal(p, q) for p, q in zip(runs[0], params(model)))


# --- four rooms ----------------------------------------------------------------------------------


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_four_rooms_policy_quality_rises():
    """Two far-apart goals (the corner states 0 and 67), a 5000-step random walk, 2000 updates."""
    layout = load_layout("four_rooms")
    mdp = grid_mdp(layout, GAMMA)
    hist = random_walk(mdp, layout, 5000, 50, np.random.default_rng(0))
    x = make_world("four_rooms", None, GAMMA).features("coords")
    goals = np.array([0, layout.n_states - 1])
    q_star = value_iteration(mdp, goals)

    def quality(model) -> float:
        q = model.table(torch.as_tensor(x), torch.as_tensor(x[goals])).detach().numpy().astype(np.float64)
        return float(np.mean(policy_quality(q, q_star, mdp, goals, tau=0.05)))

    model = build_uvfa("two_stream", "Q", "distance", 2, 2, 4, 8, hidden=32, gamma=GAMMA, generator=gen(0))
    before = quality(model)
    curve = train_bootstrap(
        model, hist, x, x[goals], goals, BootstrapConfig(steps=2000), generator=gen(0), eval_fn=quality, eval_every=1000
    )
    assert abs(before) < 0.05
    assert curve.metrics["eval"][-1] > 0.1
    assert curve.loss[-1] < curve.loss[0]


# --- goals vectorised per update, V-only bootstrapping with a model, eval_at ---------------------

# The chain's model T: up and down stay, right +1, left -1 (walls at the ends).
T_CHAIN = np.array([[0, 1, 0, 0], [1, 2, 1, 0], [2, 2, 2, 1]], dtype=np.int64)


def test_goal_batch_gives_the_same_hand_computed_target():
    """goal_batch = 1 with one goal: the B pairs are (s_t, goal 2) as before; target 1 into the goal."""
    model = chain_model()
    q1 = float(q_of(model, 1)[RIGHT])
    curve = train_bootstrap(
        model,
        history([(1, RIGHT, 2)]),
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=1, batch_size=1, goal_batch=1),
        generator=gen(0),
    )
    assert curve.loss[0] == pytest.approx((q1 - 1.0) ** 2, rel=1e-5)


def test_goal_batch_all_goals_loss_by_hand():
    """Goals 1 and 2 (goal_batch >= G: both every update), transition 0 -right-> 1:
    goal 1 is entered (target 1), goal 2 bootstraps (target gamma max_a Q(1, a, 2))."""
    model = chain_model()
    goals = np.array([1, 2])
    xg = X_CHAIN[goals]
    with torch.no_grad():
        q = model.table(torch.as_tensor(X_CHAIN), torch.as_tensor(xg))  # (2, 3, A)
    targets = [1.0, GAMMA * float(q[1, 1].max())]
    expected = np.mean([(float(q[i, 0, RIGHT]) - targets[i]) ** 2 for i in range(2)])
    curve = train_bootstrap(
        model,
        history([(0, RIGHT, 1)]),
        X_CHAIN,
        xg,
        goals,
        BootstrapConfig(steps=1, batch_size=1, goal_batch=5),
        generator=gen(0),
    )
    assert curve.loss[0] == pytest.approx(expected, rel=1e-5)


def test_goal_batch_held_out_pairs_get_no_gradient():
    hist = history([(0, RIGHT, 1), (0, 0, 0), (0, 3, 0)])
    goals = np.array([1, 2])
    held = np.zeros((3, 2), dtype=bool)
    held[0, :] = True  # every pair (s_t = 0, g)
    model = chain_model()
    before = params(model)
    curve = train_bootstrap(
        model,
        hist,
        X_CHAIN,
        X_CHAIN[goals],
        goals,
        BootstrapConfig(steps=20, batch_size=3, goal_batch=2),
        generator=gen(0),
        held_out=held,
        eval_every=5,
    )
    assert all(torch.equal(p, q) for p, q in zip(before, params(model)))
    assert np.all(curve.metrics["kept"] == 0.0)
    held[0, 0] = False  # one pair trained: the model moves
    train_bootstrap(
        model,
        hist,
        X_CHAIN,
        X_CHAIN[goals],
        goals,
        BootstrapConfig(steps=5, batch_size=3, goal_batch=2),
        generator=gen(0),
        held_out=held,
    )
    assert any(not torch.equal(p, q) for p, q in zip(before, params(model)))


def v_chain_model(seed=0):
    return build_uvfa("two_stream", "V", "distance", 1, 1, None, 3, hidden=8, gamma=GAMMA, generator=gen(seed))


def v_of(model, s: int) -> float:
    with torch.no_grad():
        return float(model(torch.as_tensor(X_CHAIN[[s]]), torch.as_tensor(X_GOAL))[0])


def test_v_form_with_model_hand_computed_target():
    """V-only bootstrapping: transition 0 -right-> 1 trains V(1, 2) toward 0 + gamma max_a' V(T_a'(1), 2)
    = gamma max(V(1), V(2), V(1), V(0)); into the goal (1 -right-> 2) V(2, 2) toward 1."""
    model = v_chain_model()
    target = GAMMA * max(v_of(model, 1), v_of(model, 2), v_of(model, 0))
    v1 = v_of(model, 1)
    curve = train_bootstrap(
        model,
        history([(0, RIGHT, 1)]),
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=1, batch_size=1),
        generator=gen(0),
        next_state_table=T_CHAIN,
    )
    assert curve.loss[0] == pytest.approx((v1 - target) ** 2, rel=1e-5)
    model = v_chain_model()
    v2 = v_of(model, 2)
    curve = train_bootstrap(
        model,
        history([(1, RIGHT, 2)]),
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=1, batch_size=1, goal_batch=1),
        generator=gen(0),
        next_state_table=T_CHAIN,
    )
    assert curve.loss[0] == pytest.approx((v2 - 1.0) ** 2, rel=1e-5)


def test_v_form_needs_a_model_and_masks_the_entered_state():
    hist = history([(0, RIGHT, 1)])
    with pytest.raises(ValueError, match="next_state_table"):
        train_bootstrap(v_chain_model(), hist, X_CHAIN, X_GOAL, GOAL_STATES, BootstrapConfig(steps=1))
    held = np.zeros((3, 1), dtype=bool)
    held[1, 0] = True  # the trained pair is (s_{t+1} = 1, g)
    model = v_chain_model()
    before = params(model)
    train_bootstrap(
        model,
        hist,
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=10),
        generator=gen(0),
        held_out=held,
        next_state_table=T_CHAIN,
    )
    assert all(torch.equal(p, q) for p, q in zip(before, params(model)))


def test_eval_at_points():
    hist = history([(0, RIGHT, 1), (1, RIGHT, 2)])
    curve = train_bootstrap(
        chain_model(),
        hist,
        X_CHAIN,
        X_GOAL,
        GOAL_STATES,
        BootstrapConfig(steps=12, batch_size=2),
        generator=gen(0),
        eval_at=[1, 3, 7, 50],
        eval_fn=lambda m: 0.0,
    )
    assert list(curve.step) == [1, 3, 7, 12]


def test_divergence_guard_fires_on_planted_infinite_learning_rate():
    """BootstrapConfig refuses lr = inf, so plant it past the check: the first Adam step makes the
    weights non-finite and the guard stops at step 1 with the loss history and the params."""
    cfg = BootstrapConfig(steps=50, batch_size=3, check_every=1)
    object.__setattr__(cfg, "lr", float("inf"))
    hist = history([(0, RIGHT, 1), (1, RIGHT, 2), (1, 3, 0)])
    with pytest.raises(DivergenceError) as info:
        train_bootstrap(chain_model(), hist, X_CHAIN, X_GOAL, GOAL_STATES, cfg, generator=gen(0))
    err = info.value
    assert err.step == 1 and len(err.loss_history) == 1 and np.isfinite(err.loss_history[0])
    assert err.config is cfg and err.config.lr == float("inf")
    assert "a parameter became non-finite" in str(err)
    # checking the parameters every 50 updates: the next update's loss is non-finite, reported at step 2
    lazy = BootstrapConfig(steps=50, batch_size=3)
    object.__setattr__(lazy, "lr", float("inf"))
    with pytest.raises(DivergenceError, match="diverged at step 2: the TD loss is nan") as info:
        train_bootstrap(chain_model(), hist, X_CHAIN, X_GOAL, GOAL_STATES, lazy, generator=gen(0))
    assert len(info.value.loss_history) == 2


def test_goal_batch_validation():
    with pytest.raises(ValueError, match="^goal_batch must"):
        BootstrapConfig(steps=1, goal_batch=-1)
