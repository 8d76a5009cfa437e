"""Input features, the two-stream UVFA of the main pipeline (phi over (s, a) rows), seeded initialisation, devices
and the embedding regression of Algorithm 1, lines 18-24 (uvfa.learn.training.train_two_stage)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.envs.world import grid_world
from uvfa.learn.training import train_two_stage
from uvfa.models.architectures import build_uvfa
from uvfa.models.networks import MLP, init_, resolve_device, state_action_features


@pytest.fixture(scope="module")
def four_rooms_world(four_rooms, four_rooms_mdp):
    return grid_world(four_rooms, four_rooms_mdp)


def test_world_features_coords(four_rooms_world):
    f = four_rooms_world.features("coords")
    assert f.shape == (68, 2) and f.dtype == np.float32
    assert f.min() >= 0.0 and f.max() <= 1.0
    np.testing.assert_allclose(f[0], [0.1, 0.1])  # (1, 1) / 10
    np.testing.assert_allclose(f[-1], [0.9, 0.9])  # (9, 9) / 10


def test_world_features_onehot(four_rooms_world, four_rooms):
    f = four_rooms_world.features("onehot")
    assert f.shape == (68, 121) and f.dtype == np.float32
    np.testing.assert_array_equal(f.sum(axis=1), 1.0)
    assert set(np.unique(f)) == {0.0, 1.0}
    for k, (r, c) in enumerate(four_rooms.cells):
        assert f[k, r * 11 + c] == 1.0
    # walls never lit
    assert not f[:, four_rooms.walls.reshape(-1)].any()


def test_world_features_unknown_kind(four_rooms_world):
    with pytest.raises(ConfigError, match="pixels"):
        four_rooms_world.features("pixels", np.zeros(1, int))


def test_state_action_features():
    sf = np.array([[0.5, 0.25], [1.0, 0.0], [0.0, 0.0]], dtype=np.float64)
    x = state_action_features(sf, np.array([3, 0, 1]), 4)
    assert x.shape == (3, 6) and x.dtype == np.float32
    np.testing.assert_array_equal(x, [[0.5, 0.25, 0, 0, 0, 1], [1.0, 0.0, 1, 0, 0, 0], [0.0, 0.0, 0, 1, 0, 0]])


def test_mlp_architecture():
    mlp = MLP(5, 3, hidden=128)
    linears = [m for m in mlp if isinstance(m, torch.nn.Linear)]
    assert [(lin.in_features, lin.out_features) for lin in linears] == [(5, 128), (128, 128), (128, 3)]
    assert sum(isinstance(m, torch.nn.ReLU) for m in mlp) == 2
    assert not isinstance(list(mlp)[-1], torch.nn.ReLU)  # linear output


def _model(seed, n_phi=6, n_psi=3, rank=4, hidden=16):
    # the main pipeline's model (stages/regress.py): two_stream over (s, a) rows of n_phi features
    return build_uvfa(
        "two_stream", "V", "dot", n_phi, n_psi, None, rank, hidden, generator=torch.Generator().manual_seed(seed)
    )


def test_forward_equals_q_table_diagonal_and_dot():
    model = _model(0).double()
    g = torch.Generator().manual_seed(1)
    x_phi = torch.rand(7, 6, generator=g, dtype=torch.float64)
    x_psi = torch.rand(7, 3, generator=g, dtype=torch.float64)
    with torch.no_grad():
        q = model(x_phi, x_psi)
        table = model.table(x_phi, x_psi)
        phi, psi = model.phi(x_phi), model.psi(x_psi)
    assert q.shape == (7,) and table.shape == (7, 7) and phi.shape == (7, 4)
    torch.testing.assert_close(q, torch.diagonal(table), rtol=1e-12, atol=1e-12)
    for i in range(7):
        torch.testing.assert_close(q[i], torch.dot(phi[i], psi[i]), rtol=1e-12, atol=1e-12)
    # table[g, k] = psi(g) . phi(k), for unequal K and G
    table = model.table(x_phi[:5], x_psi[:2]).detach()
    assert table.shape == (2, 5)
    torch.testing.assert_close(table[1, 3], torch.dot(psi[1], phi[3]), rtol=1e-12, atol=1e-12)


def test_init_seeded():
    a, b, c = _model(5), _model(5), _model(6)
    for (name, pa), pb, pc in zip(a.named_parameters(), b.parameters(), c.parameters()):
        assert torch.equal(pa, pb), name
        assert not torch.equal(pa, pc), name
    # within torch's default bound 1/sqrt(fan_in)
    first = a.phi[0]
    assert first.weight.abs().max() <= 1 / np.sqrt(6)
    assert first.weight.abs().max() > 0.5 / np.sqrt(6)


def test_init_does_not_touch_global_rng():
    model = MLP(6, 4, 16)  # construction itself draws from the global RNG
    torch.manual_seed(0)
    expected = torch.rand(3)
    torch.manual_seed(0)
    init_(model, torch.Generator().manual_seed(1))
    assert torch.equal(torch.rand(3), expected)


def test_resolve_device():
    assert resolve_device("cpu", "regress.device") == torch.device("cpu")
    with pytest.raises(ConfigError, match="^evaluate.device: must be one of cpu, cuda"):
        resolve_device("gpu", "evaluate.device")


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is available here")
def test_resolve_device_cuda_unavailable():
    with pytest.raises(ConfigError, match="^regress.device: 'cuda'"):
        resolve_device("cuda", "regress.device")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here")
def test_resolve_device_cuda_available():
    assert resolve_device("cuda", "regress.device").type == "cuda"


def _regression_problem():
    g = torch.Generator().manual_seed(0)
    x_phi = torch.rand(12, 6, generator=g)
    x_psi = torch.rand(5, 3, generator=g)
    phi_hat = torch.rand(12, 4, generator=g) - 0.5
    psi_hat = torch.rand(5, 4, generator=g) - 0.5
    return x_phi, phi_hat, x_psi, psi_hat


def _regress(seed, steps=300):
    model = _model(seed)
    x_phi, phi_hat, x_psi, psi_hat = _regression_problem()
    curve = train_two_stage(
        model,
        x_phi,
        phi_hat,
        x_psi,
        psi_hat,
        steps,
        lr=0.01,
        batch_size=4,
        generator=torch.Generator().manual_seed(seed),
        eval_every=50,
    )
    return model, curve


def test_regress_reduces_loss():
    model, curve = _regress(3)
    np.testing.assert_array_equal(curve.step, [50, 100, 150, 200, 250, 300])
    assert curve.metrics["phi_loss"].shape == curve.metrics["psi_loss"].shape == (6,)
    assert curve.metrics["phi_loss"][-1] < 0.5 * curve.metrics["phi_loss"][0]
    assert curve.metrics["psi_loss"][-1] < 0.5 * curve.metrics["psi_loss"][0]
    # the full-batch error is small at the end, against the targets
    x_phi, phi_hat, x_psi, psi_hat = _regression_problem()
    with torch.no_grad():
        before_phi = torch.mean((_model(3).phi(x_phi) - phi_hat) ** 2)
        after_phi = torch.mean((model.phi(x_phi) - phi_hat) ** 2)
        after_psi = torch.mean((model.psi(x_psi) - psi_hat) ** 2)
    assert after_phi < 0.5 * before_phi
    assert after_psi < 0.02


def test_regress_deterministic_per_seed():
    m1, c1 = _regress(4, steps=120)
    m2, c2 = _regress(4, steps=120)
    np.testing.assert_array_equal(c1.metrics["phi_loss"], c2.metrics["phi_loss"])
    np.testing.assert_array_equal(c1.metrics["psi_loss"], c2.metrics["psi_loss"])
    for p1, p2 in zip(m1.parameters(), m2.parameters()):
        assert torch.equal(p1, p2)
    _, c3 = _regress(5, steps=120)
    assert not np.array_equal(c1.metrics["phi_loss"], c3.metrics["phi_loss"])


def test_regress_log_every_not_dividing_steps():
    model = _model(0)
    x_phi, phi_hat, x_psi, psi_hat = _regression_problem()
    curve = train_two_stage(
        model,
        x_phi,
        phi_hat,
        x_psi,
        psi_hat,
        7,
        lr=0.01,
        batch_size=2,
        generator=torch.Generator().manual_seed(0),
        eval_every=3,
    )
    np.testing.assert_array_equal(curve.step, [3, 6, 7])
    assert np.all(np.isfinite(curve.metrics["phi_loss"])) and np.all(curve.metrics["phi_loss"] > 0)


def test_regress_matches_reference_loop():
    """Against a plain reference: one Adam per network, each stepped on its own loss (supplement B)."""
    x_phi, phi_hat, x_psi, psi_hat = _regression_problem()
    steps, lr, batch = 40, 0.01, 3
    model = _model(7)
    curve = train_two_stage(
        model,
        x_phi,
        phi_hat,
        x_psi,
        psi_hat,
        steps,
        lr=lr,
        batch_size=batch,
        generator=torch.Generator().manual_seed(11),
        eval_every=10,
    )
    ref = _model(7)
    opt_phi = torch.optim.Adam(ref.phi.parameters(), lr=lr)
    opt_psi = torch.optim.Adam(ref.psi.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(11)
    losses = []
    for _ in range(steps):
        t_idx = torch.randint(x_phi.shape[0], (batch,), generator=gen)
        g_idx = torch.randint(x_psi.shape[0], (batch,), generator=gen)
        loss_phi = torch.mean((ref.phi(x_phi[t_idx]) - phi_hat[t_idx]) ** 2)
        opt_phi.zero_grad()
        loss_phi.backward()
        opt_phi.step()
        loss_psi = torch.mean((ref.psi(x_psi[g_idx]) - psi_hat[g_idx]) ** 2)
        opt_psi.zero_grad()
        loss_psi.backward()
        opt_psi.step()
        losses.append((float(loss_phi.detach()), float(loss_psi.detach())))
    for p, q in zip(model.parameters(), ref.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
    losses = np.array(losses).reshape(4, 10, 2).mean(axis=1)
    np.testing.assert_allclose(curve.metrics["phi_loss"], losses[:, 0], rtol=1e-5)
    np.testing.assert_allclose(curve.metrics["psi_loss"], losses[:, 1], rtol=1e-5)
