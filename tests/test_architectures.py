"""uvfa.models.architectures: every section 3 architecture by name, shapes, sharing, h, determinism."""

from __future__ import annotations

import itertools
import math

import pytest
import torch

from uvfa.models.architectures import ARCHS, FORMS, HS, build_uvfa, h_distance, h_dot, parameter_groups

F, A, N, HID = 3, 4, 5, 16  # features, actions, rank, hidden width (small for speed)


def allowed():
    """Every (arch, form, h) that build_uvfa accepts with equal state and goal features."""
    combos = []
    for arch, form in itertools.product(ARCHS, FORMS):
        if arch == "symmetric" and form == "Q":
            continue
        for h in [None, "dot"] if arch == "concat" else list(HS):
            combos.append((arch, form, h))
    return combos


def make(arch, form="V", h="dot", seed=0, n_s=F, n_g=F, gamma=0.9):
    return build_uvfa(
        arch, form, h, n_s, n_g, A, N, hidden=HID, gamma=gamma, generator=torch.Generator().manual_seed(seed)
    )


def inputs(k=6, g=4, seed=1):
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(k, F, generator=gen), torch.rand(g, F, generator=gen)


def test_allowed_list_is_what_we_expect():
    # 4 archs x 2 forms, minus symmetric Q; concat: h None or 'dot'; the others: dot or distance
    assert len(allowed()) == 14


@pytest.mark.parametrize("arch,form,h", allowed())
def test_shapes_forward_table_embeddings(arch, form, h):
    model = make(arch, form, h)
    x_s, x_g = inputs(k=6, g=4)
    out_pairs = model(x_s[:4], x_g)
    table = model.table(x_s, x_g)
    if form == "V":
        assert out_pairs.shape == (4,)
        assert table.shape == (4, 6)
    else:
        assert out_pairs.shape == (4, A)
        assert table.shape == (4, 6, A)
    if arch == "concat":
        with pytest.raises(TypeError, match="no state embedding"):
            model.embed_state(x_s)
        with pytest.raises(TypeError, match="no goal embedding"):
            model.embed_goal(x_g)
    else:
        assert model.embed_state(x_s).shape == ((6, N) if form == "V" else (6, A, N))
        assert model.embed_goal(x_g).shape == (4, N)


@pytest.mark.parametrize("arch,form,h", allowed())
def test_table_agrees_with_forward_on_paired_rows(arch, form, h):
    model = make(arch, form, h)
    x_s, x_g = inputs(k=6, g=4)
    table = model.table(x_s, x_g)  # [g, k]
    gg, kk = torch.meshgrid(torch.arange(4), torch.arange(6), indexing="ij")
    paired = model(x_s[kk.flatten()], x_g[gg.flatten()])
    expected = table.reshape(24) if form == "V" else table.reshape(24, A)
    torch.testing.assert_close(paired, expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(arch="partially_symmetric", n_s=3, n_g=5), "same features"),
        (dict(arch="symmetric", n_s=3, n_g=5), "same features"),
        (dict(arch="symmetric", form="Q"), "symmetric needs form 'V'"),
        (dict(arch="symmetric", form="Q", h="distance"), "symmetric needs form 'V'"),
        (dict(arch="concat", h="distance"), "concat architecture has no output function h"),
        (dict(arch="concat", h="cosine"), "concat architecture has no output function h"),
        (dict(arch="two_stream", h="cosine"), "h must be one of dot, distance"),
        (dict(arch="two_stream", h=None), "h must be one of dot, distance"),
        (dict(arch="three_stream"), "arch must be one of concat, two_stream"),
        (dict(arch="two_stream", form="W"), "form must be one of V, Q"),
        (dict(arch="two_stream", h="distance", gamma=1.0), "gamma must lie in"),
        (dict(arch="two_stream", h="distance", gamma=0.0), "gamma must lie in"),
    ],
)
def test_invalid_combinations_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make(**kwargs)


def test_invalid_sizes_raise():
    with pytest.raises(ValueError, match="rank must be a positive integer"):
        build_uvfa("two_stream", "V", "dot", F, F, None, 0)
    with pytest.raises(ValueError, match="n_actions must be a positive integer"):
        build_uvfa("two_stream", "Q", "dot", F, F, None, N)
    with pytest.raises(ValueError, match="n_state_in must be a positive integer"):
        build_uvfa("concat", "V", None, 0, F, None, None)


def test_concat_h_unused_is_none():
    assert make("concat", h="dot").h is None and make("concat", h=None).h is None


def test_two_stream_accepts_different_feature_sizes():
    model = make("two_stream", "Q", "dot", n_s=3, n_g=5)
    assert model.table(torch.rand(2, 3), torch.rand(7, 5)).shape == (7, 2, A)


def test_bad_input_shapes_raise():
    model = make("two_stream")
    with pytest.raises(ValueError, match="x_s must be"):
        model(torch.rand(4, F + 1), torch.rand(4, F))
    with pytest.raises(ValueError, match="paired rows"):
        model(torch.rand(4, F), torch.rand(3, F))


# --- partially symmetric: one shared first layer ---------------------------------------------


def test_partially_symmetric_first_layer_is_one_tensor():
    model = make("partially_symmetric", "Q")
    assert model.phi[0] is model.psi[0] is model.shared
    assert model.phi[0].weight.data_ptr() == model.psi[0].weight.data_ptr()
    params = list(model.parameters())
    assert sum(p is model.shared.weight for p in params) == 1
    assert sum(p is model.shared.bias for p in params) == 1
    separate = make("two_stream", "Q")
    n_sep = sum(p.numel() for p in separate.parameters())
    n_shared = sum(p.numel() for p in params)
    assert n_sep - n_shared == F * HID + HID  # the first layer counted once instead of twice
    # and the layers above it are separate objects
    assert model.phi[2] is not model.psi[2]


def test_partially_symmetric_gradient_step_on_psi_changes_phi():
    model = make("partially_symmetric")
    x_s, x_g = inputs()
    phi_before = model.embed_state(x_s).detach().clone()
    phi_rest_before = [p.detach().clone() for p in model.phi[2:].parameters()]
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    model.embed_goal(x_g).pow(2).sum().backward()  # a loss on psi only
    assert model.shared.weight.grad is not None and model.shared.weight.grad.abs().sum() > 0
    opt.step()
    # phi's own layers got no gradient and are unchanged, yet phi's output moved: via the shared layer
    assert all(torch.equal(a, b) for a, b in zip(phi_rest_before, model.phi[2:].parameters()))
    assert not torch.allclose(model.embed_state(x_s), phi_before)


def test_parameter_groups():
    model = make("partially_symmetric")
    ps = parameter_groups(model)
    assert ps["shared"][0] is model.shared.weight and ps["shared"][1] is model.shared.bias
    assert len(ps["shared"]) == 2 and len(ps["phi"]) == 4 and len(ps["psi"]) == 4
    ts = parameter_groups(make("two_stream"))
    assert len(ts["shared"]) == 0 and len(ts["phi"]) == 6 and len(ts["psi"]) == 6
    sy = parameter_groups(make("symmetric"))
    assert len(sy["shared"]) == 6 and not sy["phi"] and not sy["psi"]
    model = make("partially_symmetric")
    groups = parameter_groups(model)
    assert sorted(id(p) for g in groups.values() for p in g) == sorted(id(p) for p in model.parameters())
    with pytest.raises(ValueError, match="two-stream"):
        parameter_groups(make("concat"))


# --- symmetric: phi is psi ---------------------------------------------------------------------


@pytest.mark.parametrize("h", HS)
def test_symmetric_phi_is_psi_and_table_symmetric(h):
    model = make("symmetric", "V", h)
    assert model.phi is model.psi
    x, _ = inputs(k=7)
    table = model.table(x, x)
    torch.testing.assert_close(table, table.T, rtol=1e-6, atol=1e-7)
    if h == "distance":
        assert torch.equal(torch.diagonal(table), torch.ones(7))
    assert sum(p.numel() for p in model.parameters()) == sum(p.numel() for p in model.phi.parameters())


def test_two_stream_table_is_not_symmetric():
    # the symmetry test above can fail: separate streams give an asymmetric table
    model = make("two_stream")
    x, _ = inputs(k=7)
    table = model.table(x, x)
    assert not torch.allclose(table, table.T, atol=1e-4)


# --- h -------------------------------------------------------------------------------------


def test_h_distance_range_and_identity():
    gen = torch.Generator().manual_seed(3)
    a = torch.randn(50, 5, generator=gen) * 10
    b = torch.randn(50, 5, generator=gen) * 10
    out = h_distance(a, b, 0.9)
    assert (out > 0).all() and (out <= 1).all()
    assert torch.equal(h_distance(a, a, 0.9), torch.ones(50))  # exactly 1
    far = h_distance(torch.zeros(1, 2), torch.tensor([[1e6, 0.0]]), 0.9)
    assert far.item() > 0  # no underflow to 0
    torch.testing.assert_close(h_distance(torch.zeros(1, 2), torch.tensor([[3.0, 4.0]]), 0.5), torch.tensor([0.5**5]))


@pytest.mark.parametrize("form", FORMS)
def test_distance_model_in_unit_interval_with_identical_embeddings(form):
    model = make("partially_symmetric", form, "distance")
    x, _ = inputs(k=5)
    table = model.table(x, x)
    assert (table > 0).all() and (table <= 1).all()
    sym = make("symmetric", "V", "distance")
    assert torch.equal(sym(x, x), torch.ones(5))


def test_distance_gradient_finite_at_identical_embeddings():
    model = make("symmetric", "V", "distance")
    x, _ = inputs(k=5)
    model(x, x).sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in model.parameters())


def test_h_dot_equals_einsum():
    model = make("two_stream", "Q", "dot")
    x_s, x_g = inputs(k=6, g=4)
    e_s, e_g = model.embed_state(x_s), model.embed_goal(x_g)
    torch.testing.assert_close(model.table(x_s, x_g), torch.einsum("kan,gn->gka", e_s, e_g))
    v = make("two_stream", "V", "dot")
    torch.testing.assert_close(v.table(x_s, x_g), torch.einsum("kn,gn->gk", v.embed_state(x_s), v.embed_goal(x_g)))
    torch.testing.assert_close(h_dot(torch.tensor([1.0, 2.0]), torch.tensor([3.0, -1.0])), torch.tensor(1.0))


def test_distance_table_matches_manual():
    model = make("two_stream", "V", "distance", gamma=0.8)
    x_s, x_g = inputs(k=6, g=4)
    e_s, e_g = model.embed_state(x_s), model.embed_goal(x_g)
    manual = torch.tensor([[0.8 ** math.dist(e_g[g].tolist(), e_s[k].tolist()) for k in range(6)] for g in range(4)])
    torch.testing.assert_close(model.table(x_s, x_g), manual, rtol=1e-5, atol=1e-6)


def test_q_heads_are_phi_s_a():
    # Q(s, a, g) = phi(s)[a] . psi(g): head a of the phi output
    model = make("two_stream", "Q", "dot")
    x_s, x_g = inputs(k=1, g=1)
    e_s = model.phi(x_s).reshape(A, N)
    expected = e_s @ model.psi(x_g)[0]
    torch.testing.assert_close(model(x_s, x_g)[0], expected)


# --- init --------------------------------------------------------------------------------------


@pytest.mark.parametrize("arch,form,h", allowed())
def test_init_deterministic_for_a_seed(arch, form, h):
    a, b, c = make(arch, form, h, seed=5), make(arch, form, h, seed=5), make(arch, form, h, seed=6)
    sa, sb, sc = a.state_dict(), b.state_dict(), c.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert not all(torch.equal(sa[k], sc[k]) for k in sa)
