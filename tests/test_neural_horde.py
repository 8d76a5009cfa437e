"""Neural Horde demons (section 5.1, supplement C): a hand-computed SGD step, the target network
against a looped reference, Huber vs MSE, shared vs separate demons, convergence to Q* on a
tabular chain, determinism, the divergence guard and input checks."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from torch import nn

from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError, UvfaError
from uvfa.core.mdp import TabularMDP
from uvfa.core.truth import value_iteration
from uvfa.data.experience import History
from uvfa.learn.bootstrap import DivergenceError
from uvfa.learn.neural_horde import (
    NeuralHordeConfig,
    SeparateHorde,
    SharedTorsoHorde,
    action_values,
    atari_torso,
    demon_values,
    goal_reward_discount,
    indexed_observer,
    mlp_torso,
    td_loss,
    train_neural_horde,
)


@pytest.fixture(autouse=True)
def _one_thread():
    """These tensors are tiny: intra-op threads only spin against the other jobs on a shared CPU."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _history(state, action, next_state, gamma_ext) -> History:
    state, next_state = np.asarray(state, dtype=np.int64), np.asarray(next_state, dtype=np.int64)
    gamma_ext = np.asarray(gamma_ext, dtype=np.float64)
    n = len(state)
    zeros = np.zeros(n, dtype=np.int64)
    return History(
        t=np.arange(n),
        episode=zeros,
        state=state,
        row=zeros,
        col=zeros,
        action=np.asarray(action, dtype=np.int64),
        next_state=next_state,
        next_row=zeros,
        next_col=zeros,
        reward=np.zeros(n),
        discount=gamma_ext[next_state],
        state_discount=gamma_ext[state],
    )


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _weights(model: nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


# The 3-state chain 0 - 1 - 2 (actions 0 = left, 1 = right), gamma_ext = 0.9, goals (2, 0).
CHAIN_S, CHAIN_A, CHAIN_S2 = [0, 1, 1], [1, 1, 0], [1, 2, 0]
CHAIN_GOALS = np.array([2, 0])
CHAIN_R = np.array([[0, 0], [1, 0], [0, 1]], dtype=np.float32)  # R_g: s' = g
CHAIN_D = np.array([[0.9, 0.9], [0.0, 0.9], [0.9, 0.0]], dtype=np.float32)  # gamma_g(s'): 0 at s' = g
ONEHOT3 = np.eye(3, dtype=np.float32)


def _chain_observers():
    return indexed_observer(ONEHOT3, np.array(CHAIN_S)), indexed_observer(ONEHOT3, np.array(CHAIN_S2))


def test_goal_reward_discount_by_hand():
    history = _history(CHAIN_S, CHAIN_A, CHAIN_S2, [0.9, 0.9, 0.9])
    r, d = goal_reward_discount(history, CHAIN_GOALS)
    assert r.dtype == np.float32 and d.dtype == np.float32
    np.testing.assert_array_equal(r, CHAIN_R)
    np.testing.assert_array_equal(d, CHAIN_D)
    # Leaving an externally terminal state earns nothing; entering one stops bootstrapping.
    history = _history([0, 1], [1, 1], [1, 2], [0.0, 0.9, 0.0])
    r, d = goal_reward_discount(history, np.array([1, 0]))
    np.testing.assert_array_equal(r, [[0, 0], [0, 0]])
    np.testing.assert_array_equal(d, np.array([[0, 0.9], [0, 0]], dtype=np.float32))


def test_one_sgd_update_matches_hand_computation():
    w1 = np.array([[0.5, -0.2, 0.1], [0.3, 0.4, -0.6]], dtype=np.float32)  # torso (F=2, 3)
    w2 = np.array([[0.2, -0.1], [0.7, 0.3], [-0.4, 0.5], [0.1, 0.9]], dtype=np.float32)  # head (G*A=4, F)
    b2 = np.array([0.05, -0.02, 0.1, 0.0], dtype=np.float32)
    torso = nn.Linear(3, 2, bias=False)
    model = SharedTorsoHorde(torso, 2, 2, 2)
    with torch.no_grad():
        torso.weight.copy_(torch.from_numpy(w1))
        model.head.weight.copy_(torch.from_numpy(w2))
        model.head.bias.copy_(torch.from_numpy(b2))
    lr, batch = 0.1, 4
    config = NeuralHordeConfig(updates=1, batch_size=batch, lr=lr, optimiser="sgd", loss="mse", target_update_every=0)
    observe, observe_next = _chain_observers()
    train_neural_horde(model, observe, observe_next, np.array(CHAIN_A), CHAIN_R, CHAIN_D, config, _gen(7))

    idx = torch.randint(3, (batch,), generator=_gen(7)).numpy()  # the trainer's draw (line 7)
    g_n, a_n = 2, 2
    q_of = lambda s: (w2 @ (w1 @ ONEHOT3[s]) + b2).reshape(g_n, a_n)  # noqa: E731
    gw1, gw2, gb2 = np.zeros_like(w1), np.zeros_like(w2), np.zeros_like(b2)
    for t in idx:
        s, a, s2 = CHAIN_S[t], CHAIN_A[t], CHAIN_S2[t]
        f = w1 @ ONEHOT3[s]
        for g in range(g_n):
            y = CHAIN_R[t, g] + CHAIN_D[t, g] * q_of(s2)[g].max()
            delta = q_of(s)[g, a] - y
            coef = delta / (batch * g_n)  # d/dQ of mean_{b,g} 0.5 delta^2
            row = g * a_n + a
            gw2[row] += coef * f
            gb2[row] += coef
            gw1 += coef * np.outer(w2[row], ONEHOT3[s])
    np.testing.assert_allclose(torso.weight.detach().numpy(), w1 - lr * gw1, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(model.head.weight.detach().numpy(), w2 - lr * gw2, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(model.head.bias.detach().numpy(), b2 - lr * gb2, rtol=1e-6, atol=1e-7)


def _reference_train(model, obs, obs_next, action, reward, discount, updates, batch, lr, k, seed):
    """Loops over transitions and goals; the target is an explicit frozen copy refreshed every k."""
    gen = _gen(seed)
    target = copy.deepcopy(model)
    for step in range(1, updates + 1):
        idx = torch.randint(len(action), (batch,), generator=gen).numpy()
        terms = []
        for t in idx:
            q = model(obs[t][None])[0]
            with torch.no_grad():
                q_next = (target if k > 0 else model)(obs_next[t][None])[0]
            for g in range(reward.shape[1]):
                y = float(reward[t, g]) + float(discount[t, g]) * q_next[g].max()
                terms.append(0.5 * (q[g, action[t]] - y) ** 2)
        loss = torch.stack(terms).mean()
        model.zero_grad()
        loss.backward()
        with torch.no_grad():
            for p in model.parameters():
                p -= lr * p.grad
        if k > 0 and step % k == 0:
            target.load_state_dict(model.state_dict())
    return model


def _random_problem(rng, n_t=12, n_obs=6, n_goals=3, n_actions=2):
    obs = torch.from_numpy(rng.normal(size=(n_t, n_obs)).astype(np.float32))
    obs_next = torch.from_numpy(rng.normal(size=(n_t, n_obs)).astype(np.float32))
    action = rng.integers(n_actions, size=n_t)
    reward = (rng.random((n_t, n_goals)) < 0.3).astype(np.float32)
    discount = np.where(reward > 0, 0.0, 0.9).astype(np.float32)
    return obs, obs_next, action, reward, discount


@pytest.mark.parametrize("k", [0, 1, 2, 100])
def test_target_network_matches_looped_reference(k):
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(3))
    model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2, generator=_gen(0))
    ref = _reference_train(copy.deepcopy(model), obs, obs_next, action, reward, discount, 5, 4, 0.5, k, seed=11)
    config = NeuralHordeConfig(updates=5, batch_size=4, lr=0.5, optimiser="sgd", loss="mse", target_update_every=k)
    train_neural_horde(model, lambda i: obs[i], lambda i: obs_next[i], action, reward, discount, config, _gen(11))
    for name, value in model.state_dict().items():
        torch.testing.assert_close(value, ref.state_dict()[name], rtol=1e-5, atol=1e-6)


def test_target_every_update_equals_no_target_and_frozen_differs():
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(4))
    results = {}
    for k in (0, 1, 100):
        model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2, generator=_gen(0))
        config = NeuralHordeConfig(updates=6, batch_size=4, lr=0.5, optimiser="sgd", loss="mse", target_update_every=k)
        train_neural_horde(model, lambda i: obs[i], lambda i: obs_next[i], action, reward, discount, config, _gen(5))
        results[k] = _weights(model)
    assert all(torch.equal(results[0][n], results[1][n]) for n in results[0])
    assert not all(torch.equal(results[0][n], results[100][n]) for n in results[0])


def test_huber_and_mse_differ_only_beyond_one():
    delta = torch.linspace(-3, 3, 601)
    huber, mse = td_loss(delta, "huber"), td_loss(delta, "mse")
    inside = delta.abs() <= 1
    torch.testing.assert_close(huber[inside], mse[inside])
    torch.testing.assert_close(huber[~inside], delta[~inside].abs() - 0.5)
    assert bool((huber[~inside] < mse[~inside]).all())
    with pytest.raises(ValueError, match="loss must be one of"):
        td_loss(delta, "l1")


@pytest.mark.parametrize("scale, same", [(0.1, True), (20.0, False)])
def test_huber_and_mse_training_agree_for_small_errors(scale, same):
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(5))
    reward = reward * scale  # 0.1: every |delta| < 1 at the start; 20: far beyond
    out = {}
    for loss in ("huber", "mse"):
        model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2, generator=_gen(1))
        with torch.no_grad():
            model.head.weight.mul_(0.01)
            model.head.bias.zero_()
        config = NeuralHordeConfig(updates=1, batch_size=8, lr=0.1, optimiser="sgd", loss=loss, target_update_every=0)
        train_neural_horde(model, lambda i: obs[i], lambda i: obs_next[i], action, reward, discount, config, _gen(2))
        out[loss] = _weights(model)
    # Exact on purpose (not CPU-dependent): same network, same kernels, and for |delta| <= 1 the two
    # losses' gradients are equal under IEEE rounding (huber: g * delta; mse: 0.5 (g delta) + g (0.5 delta),
    # halving is exact), so everything downstream sees bit-identical inputs.
    equal = all(torch.equal(out["huber"][n], out["mse"][n]) for n in out["mse"])
    assert equal == same


def test_shapes_of_shared_and_separate():
    x = torch.rand(5, 7, 7, 4) < 0.5  # LavaWorld-like binary pixels
    shared = SharedTorsoHorde(mlp_torso(196, 16), 16, 3, 4, generator=_gen(0))
    separate = SeparateHorde(lambda: mlp_torso(196, 16), 16, 3, 4, generator=_gen(0))
    assert shared(x).shape == (5, 3, 4) and separate(x).shape == (5, 3, 4)
    frames = torch.randint(0, 256, (2, 4, 84, 84), dtype=torch.uint8)
    assert atari_torso()(frames).shape == (2, 256)
    assert SharedTorsoHorde(atari_torso(), 256, 29, 4)(frames).shape == (2, 29, 4)
    with pytest.raises(ValueError, match=r"\(B, 4, 84, 84\)"):
        atari_torso()(torch.zeros(2, 84, 84, 4, dtype=torch.uint8))


def test_separate_demon_equals_its_own_network():
    x = torch.randn(6, 5)
    separate = SeparateHorde(lambda: mlp_torso(5, 8), 8, 3, 2, generator=_gen(0))
    q = separate(x)
    for g in range(3):
        demon = nn.Sequential(mlp_torso(5, 8), nn.Linear(8, 2))
        demon.load_state_dict({n: getattr(separate, n.replace(".", "__"))[g] for n, _ in demon.named_parameters()})
        torch.testing.assert_close(q[:, g], demon(x))


def test_shared_and_separate_agree_for_one_goal():
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(6), n_goals=1)
    shared = SharedTorsoHorde(mlp_torso(6, 8), 8, 1, 2, generator=_gen(3))
    separate = SeparateHorde(lambda: mlp_torso(6, 8), 8, 1, 2, generator=_gen(3))
    # The weights are equal bit for bit (same generator draws), but the forward passes are two
    # computation paths: plain nn.Linear vs torch.func.vmap over stacked weights, for which torch
    # (MKL / oneDNN) may pick different GEMM kernels per CPU, so the float32 Q-values (here |Q| < 1)
    # can differ in the last bits (1.5e-8 seen on an AVX-512 Xeon). rtol=1e-5, atol=1e-6 is a few
    # hundred float32 ulps at these magnitudes: far above kernel rounding, far below a real
    # difference (another init seed moves Q by ~0.5, one SGD update at lr 0.01 by ~0.04).
    torch.testing.assert_close(shared(obs), separate(obs), rtol=1e-5, atol=1e-6)
    config = NeuralHordeConfig(updates=30, batch_size=4, lr=0.01, target_update_every=7)
    for model in (shared, separate):
        train_neural_horde(model, lambda i: obs[i], lambda i: obs_next[i], action, reward, discount, config, _gen(4))
    torch.testing.assert_close(shared(obs), separate(obs), rtol=1e-5, atol=1e-6)


def _chain5():
    n = 5
    nxt = np.array([[max(s - 1, 0), min(s + 1, n - 1)] for s in range(n)], dtype=np.int64)
    return TabularMDP(next_state=nxt, gamma_ext=np.full(n, 0.9))


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
@pytest.mark.parametrize("kind", ["shared", "separate"])
def test_converges_to_value_iteration_on_a_tabular_chain(kind):
    mdp, goals = _chain5(), np.array([4, 1])
    s = np.repeat(np.arange(5), 2)
    a = np.tile(np.arange(2), 5)
    history = _history(s, a, mdp.next_state[s, a], mdp.gamma_ext)
    reward, discount = goal_reward_discount(history, goals)
    onehot = np.eye(5, dtype=np.float32)
    observe, observe_next = indexed_observer(onehot, history.state), indexed_observer(onehot, history.next_state)
    if kind == "shared":
        model = SharedTorsoHorde(mlp_torso(5, 32), 32, 2, 2, generator=_gen(0))
    else:
        model = SeparateHorde(lambda: mlp_torso(5, 32), 32, 2, 2, generator=_gen(0))
    # The frozen target matters here: without it the MLP demons plateau short of Q* on some seeds.
    config = NeuralHordeConfig(updates=1000, batch_size=32, lr=0.01, loss="mse", target_update_every=20)
    curve = train_neural_horde(
        model, observe, observe_next, history.action, reward, discount, config, _gen(1), eval_every=500
    )
    assert curve.step.tolist() == [500, 1000]
    q_star = value_iteration(mdp, goals)  # (G, S, A)
    values = demon_values(model, observe, np.arange(len(history)), chunk=3)  # (T, G, A)
    np.testing.assert_allclose(values, q_star[:, s].transpose(1, 0, 2), atol=0.03)
    m = action_values(values, history.action)
    np.testing.assert_allclose(m, q_star[:, s, a].T, atol=0.03)


@pytest.mark.parametrize("kind", ["shared", "separate"])
def test_equal_seeds_give_bit_identical_weights(kind):
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(7))
    config = NeuralHordeConfig(updates=20, batch_size=4, lr=0.01, target_update_every=5, grad_clip=1.0)

    def run(model_seed, draw_seed):
        if kind == "shared":
            model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2, generator=_gen(model_seed))
        else:
            model = SeparateHorde(lambda: mlp_torso(6, 8), 8, 3, 2, generator=_gen(model_seed))
        train_neural_horde(
            model, lambda i: obs[i], lambda i: obs_next[i], action, reward, discount, config, _gen(draw_seed)
        )
        return _weights(model)

    a, b, c = run(0, 1), run(0, 1), run(0, 2)
    assert all(torch.equal(a[n], b[n]) for n in a)
    assert not all(torch.equal(a[n], c[n]) for n in a)


def test_default_generator_comes_from_config_seed():
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(8))
    out = []
    for gen in (None, _gen(9)):
        model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2, generator=_gen(0))
        config = NeuralHordeConfig(updates=5, batch_size=4, seed=9)
        train_neural_horde(model, lambda i: obs[i], lambda i: obs_next[i], action, reward, discount, config, gen)
        out.append(_weights(model))
    assert all(torch.equal(out[0][n], out[1][n]) for n in out[0])


def test_learning_curve_and_eval_fn():
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(9))
    model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2, generator=_gen(0))
    calls = []

    def eval_fn(m):
        calls.append(torch.is_grad_enabled())
        return {"q0": float(m(obs[:1])[0, 0, 0])}

    config = NeuralHordeConfig(updates=25, batch_size=4)
    curve = train_neural_horde(
        model,
        lambda i: obs[i],
        lambda i: obs_next[i],
        action,
        reward,
        discount,
        config,
        _gen(0),
        eval_fn=eval_fn,
        eval_every=10,
    )
    assert calls == [False, False, False]  # under no_grad
    assert curve.step.tolist() == [10, 20, 25]
    assert curve.loss.shape == (3,) and np.isfinite(curve.loss).all() and curve.metrics["q0"].shape == (3,)


def test_divergence_guard_on_a_huge_lr():
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(10))
    model = SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2, generator=_gen(0))
    config = NeuralHordeConfig(updates=50, batch_size=4, lr=1e30, optimiser="sgd", loss="mse")
    with pytest.raises(DivergenceError, match="diverged at update") as info:
        train_neural_horde(model, lambda i: obs[i], lambda i: obs_next[i], action, reward, discount, config, _gen(0))
    err = info.value
    assert isinstance(err, UvfaError) and err.config is config
    assert 1 <= err.step < 50 and len(err.loss_history) == err.step


@pytest.mark.parametrize(
    "key, value",
    [
        ("updates", 0),
        ("updates", 1.5),
        ("batch_size", 0),
        ("lr", 0.0),
        ("lr", float("nan")),
        ("lr", True),
        ("optimiser", "adagrad"),
        ("loss", "l1"),
        ("target_update_every", -1),
        ("grad_clip", -1.0),
        ("grad_clip", float("inf")),
        ("seed", -1),
    ],
)
def test_bad_config_values_name_the_param(key, value):
    with pytest.raises(ConfigError, match=rf"^horde\.{key}: "):
        NeuralHordeConfig(**{key: value})


def test_config_from_mapping():
    config = from_mapping(NeuralHordeConfig, "horde", {"lr": 0.01, "optimiser": "rmsprop", "grad_clip": 10})
    assert config.lr == 0.01 and config.optimiser == "rmsprop" and config.grad_clip == 10.0
    with pytest.raises(ConfigError, match=r"horde\.loss"):
        from_mapping(NeuralHordeConfig, "horde", {"loss": "l2"})


def _bad_call(**overrides):
    obs, obs_next, action, reward, discount = _random_problem(np.random.default_rng(11))
    args = dict(
        model=SharedTorsoHorde(mlp_torso(6, 8), 8, 3, 2),
        observe=lambda i: obs[i],
        observe_next=lambda i: obs_next[i],
        action=action,
        reward=reward,
        discount=discount,
        config=NeuralHordeConfig(updates=2, batch_size=4),
        generator=_gen(0),
    )
    args.update(
        {k: (v(args) if callable(v) and k not in ("observe", "observe_next") else v) for k, v in overrides.items()}
    )
    return train_neural_horde(**args)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"reward": lambda a: a["reward"][:, :2]}, r"reward must be \(T, G\) = \(12, 3\)"),
        ({"discount": lambda a: a["discount"][:5]}, r"discount must be \(T, G\)"),
        ({"reward": lambda a: a["reward"].astype(np.int64)}, "reward must hold floats"),
        ({"discount": lambda a: a["discount"] * 2}, r"discount must lie in \[0, 1\]"),
        ({"reward": lambda a: np.where(a["reward"] > 0, np.nan, 0).astype(np.float32)}, "NaN or infinite"),
        ({"action": lambda a: a["action"] + 5}, r"action must lie in \[0, 2\)"),
        ({"action": lambda a: a["action"].astype(np.float32)}, r"action must be a \(T,\) integer array"),
        ({"action": lambda a: a["action"][:0]}, "history is empty"),
        ({"observe": lambda i: torch.zeros(len(i) + 1, 6)}, "observe must return one observation per index"),
        (
            {"observe_next": lambda i: np.zeros((len(i), 6), dtype=np.float32)},
            "observe_next must return a torch.Tensor",
        ),
        ({"observe": lambda i: torch.zeros(len(i), 7)}, r"mat1 and mat2|shapes cannot be multiplied"),
        ({"model": lambda a: nn.Linear(6, 6)}, "model must be a SharedTorsoHorde or SeparateHorde"),
        ({"config": lambda a: {"updates": 2}}, "config must be a NeuralHordeConfig"),
        ({"generator": lambda a: np.random.default_rng(0)}, "generator must be a torch.Generator"),
    ],
)
def test_bad_inputs_raise_clear_errors(overrides, message):
    with pytest.raises((ValueError, RuntimeError), match=message):
        _bad_call(**overrides)


def test_bad_constructor_and_readout_arguments():
    with pytest.raises(ValueError, match="n_goals must be an integer >= 1"):
        SharedTorsoHorde(nn.Identity(), 3, 0, 2)
    torso = mlp_torso(3, 4)
    with pytest.raises(ValueError, match="new module on every call"):
        SeparateHorde(lambda: torso, 4, 2, 2)
    with pytest.raises(ValueError, match=r"index must lie in \[0, 3\)"):
        indexed_observer(ONEHOT3, np.array([0, 3]))
    model = SharedTorsoHorde(nn.Identity(), 3, 2, 2)
    with pytest.raises(ValueError, match="indices must be a 1-D integer array"):
        demon_values(model, lambda i: torch.from_numpy(ONEHOT3[i]), np.array([0.5]))
    with pytest.raises(ValueError, match="chunk must be"):
        demon_values(model, lambda i: torch.from_numpy(ONEHOT3[i]), np.array([0]), chunk=0)
    with pytest.raises(ValueError, match="values must be"):
        action_values(np.zeros((3, 2, 2)), np.array([0, 1]))
