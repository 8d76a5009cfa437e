"""uvfa.models.reachability: supplement D's distance-based UVFAs, h = gamma ** D."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uvfa.data.experience import History
from uvfa.learn.bootstrap import BootstrapConfig, train_bootstrap
from uvfa.models.reachability import MODELS, ReachabilityUVFA, build_model, build_reachability

GAMMA = 0.9


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def gen(seed):
    return torch.Generator().manual_seed(seed)


X = torch.rand(6, 5, generator=gen(1))


@pytest.mark.parametrize("name", list(MODELS))
def test_shapes_and_range(name):
    model = build_model(name, 5, 4, rank=3, hidden=8, gamma=GAMMA, generator=gen(0))
    assert isinstance(model, ReachabilityUVFA)
    out, tab = model(X, X), model.table(X, X[:4])
    a = () if model.form == "V" else (4,)
    assert out.shape == (6, *a) and tab.shape == (4, 6, *a)
    assert torch.all(out > 0) and torch.all(out <= 1) and torch.all(tab > 0) and torch.all(tab <= 1)
    assert torch.allclose(
        tab.transpose(0, 1)[torch.arange(4), torch.arange(4)], out[:4], atol=1e-6
    )  # paired = diagonal
    n_goal = 6 if MODELS[name][0] == "asymmetric" else 3
    assert model.embed_goal(X).shape == (6, n_goal)
    assert model.embed_state(X).shape == ((6, 3) if model.form == "V" else (6, 4, 3))


def test_asymmetric_distance_by_hand():
    model = build_reachability("asymmetric", "V", False, 5, 5, None, 3, hidden=8, gamma=GAMMA, generator=gen(0))
    with torch.no_grad():
        e_s, e_g = model.phi(X), model.psi(X)
        d = torch.linalg.vector_norm(torch.sigmoid(e_g[:, :3]) * (e_s - e_g[:, 3:]), dim=1)
        assert torch.allclose(model(X, X), GAMMA**d, rtol=1e-5)
        # not symmetric in general
        assert not torch.allclose(model.table(X, X), model.table(X, X).T, atol=1e-4)


def test_symmetric_shared_really_shares():
    model = build_model("ds_shared", 5, 4, rank=3, hidden=8, generator=gen(0))
    assert model.phi is model.psi
    unshared = build_model("ds_unshared", 5, 4, rank=3, hidden=8, generator=gen(0))
    n_shared = sum(p.numel() for p in model.parameters())
    assert 2 * n_shared == sum(p.numel() for p in unshared.parameters())
    with torch.no_grad():
        tab = model.table(X, X)
        assert torch.allclose(tab, tab.T)  # V(s, g) = V(g, s)
        assert torch.all(torch.diagonal(tab) == 1.0)  # D(s, s) = 0: a state is its own goal
    # one gradient step moves the one network both sides use
    model.table(X, X[:2]).sum().backward()
    assert all(p.grad is not None for p in model.psi.parameters())


def test_asymmetric_shared_uses_second_half_as_phi():
    model = build_reachability("asymmetric", "V", True, 5, 5, None, 3, hidden=8, generator=gen(0))
    with torch.no_grad():
        assert torch.equal(model.embed_state(X), model.psi(X)[:, 3:])
        assert torch.all(torch.diagonal(model.table(X, X)) == 1.0)
    # figD's main D_A model is this one; da_unshared is the ablation with two networks
    named = build_model("da_shared", 5, 4, rank=3, hidden=8, generator=gen(0))
    assert named.distance == "asymmetric" and named.shared and named.phi is named.psi
    ablation = build_model("da_unshared", 5, 4, rank=3, hidden=8, generator=gen(0))
    assert ablation.distance == "asymmetric" and not ablation.shared and ablation.phi is not ablation.psi


def test_bad_combinations():
    with pytest.raises(ValueError, match="form V"):
        build_reachability("symmetric", "Q", True, 5, 5, 4, 3)
    with pytest.raises(ValueError, match="same|state features"):
        build_reachability("symmetric", "V", True, 5, 6, None, 3)
    with pytest.raises(ValueError, match="distance"):
        build_reachability("manhattan", "V", False, 5, 5, None, 3)
    with pytest.raises(ValueError, match="model must be"):
        build_model("dx", 5, 4, 3)
    with pytest.raises(ValueError, match="model must be one of ds_shared, da_shared"):
        build_model("da", 5, 4, 3)  # the unshared D_A is named da_unshared


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_trains_with_train_bootstrap_both_forms():
    """A 3-state chain, goal 2: V models by V-only bootstrapping with the model, Q by Equation 1."""
    x = np.array([[0.0], [0.5], [1.0]], dtype=np.float32)
    t_chain = np.array([[0, 1, 0, 0], [1, 2, 1, 0], [2, 2, 2, 1]])
    s = np.array([0, 1, 1, 2])
    a = np.array([1, 1, 3, 3])
    s2 = t_chain[s, a]
    z = np.zeros(4, dtype=np.int64)
    hist = History(
        t=np.arange(4),
        episode=z,
        state=s,
        row=z,
        col=s,
        action=a,
        next_state=s2,
        next_row=z,
        next_col=s2,
        reward=np.zeros(4),
        discount=np.full(4, GAMMA),
        state_discount=np.full(4, GAMMA),
    )
    for name in MODELS:
        model = build_model(name, 1, 4, rank=2, hidden=8, gamma=GAMMA, generator=gen(0))
        before = [p.detach().clone() for p in model.parameters()]
        curve = train_bootstrap(
            model,
            hist,
            x,
            x,
            np.arange(3),
            BootstrapConfig(steps=300, batch_size=4, goal_batch=3, lr=0.01),
            generator=gen(0),
            next_state_table=t_chain if model.form == "V" else None,
            eval_every=100,
        )
        assert np.all(np.isfinite(curve.loss)) and list(curve.step) == [100, 200, 300], name
        assert any(not torch.equal(p, q) for p, q in zip(before, model.parameters())), name
