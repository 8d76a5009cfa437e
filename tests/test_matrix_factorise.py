"""The data matrix M[t, g] = Q_g(s_t, a_t), its long form, and the truncated-SVD factorisation."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.core.factorise import Factors, reconstruction_error, svd_factorise
from uvfa.core.matrix import distinct_rows, from_long, to_long, value_matrix

# --------------------------------------------------------------------------- matrix


def test_value_matrix_matches_loop():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(5, 9, 4))
    state = rng.integers(9, size=30)
    action = rng.integers(4, size=30)
    m = value_matrix(q, state, action)
    assert m.shape == (30, 5)
    expected = np.empty((30, 5))
    for t in range(30):
        for g in range(5):
            expected[t, g] = q[g, state[t], action[t]]
    np.testing.assert_array_equal(m, expected)
    assert m.flags["C_CONTIGUOUS"]
    m[0, 0] = 123.0
    assert q[0, state[0], action[0]] != 123.0  # a copy, not a view


def test_value_matrix_by_hand():
    q = np.arange(2 * 3 * 2, dtype=float).reshape(2, 3, 2)  # q[g, s, a] = 6g + 2s + a
    m = value_matrix(q, np.array([0, 2, 1]), np.array([1, 0, 1]))
    np.testing.assert_array_equal(m, [[1, 7], [4, 10], [3, 9]])


def test_to_long_by_hand():
    m = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    long = to_long(
        m, t=np.array([10, 11, 12]), state=np.array([4, 5, 6]), action=np.array([0, 1, 2]), goals=np.array([7, 9])
    )
    np.testing.assert_array_equal(long["t"], [10, 10, 11, 11, 12, 12])
    np.testing.assert_array_equal(long["state"], [4, 4, 5, 5, 6, 6])
    np.testing.assert_array_equal(long["action"], [0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(long["goal"], [7, 9, 7, 9, 7, 9])
    np.testing.assert_array_equal(long["value"], [1, 2, 3, 4, 5, 6])


def test_distinct_rows_by_hand():
    """(s, a) pairs (2,1) (0,0) (2,1) (1,3) (0,0) (2,1): three distinct, first seen at 0, 1, 3."""
    state = np.array([2, 0, 2, 1, 0, 2])
    action = np.array([1, 0, 1, 3, 0, 1])
    first, count = distinct_rows(state, action, 4)
    np.testing.assert_array_equal(first, [0, 1, 3])
    np.testing.assert_array_equal(count, [3, 2, 1])


def test_distinct_rows_match_a_loop():
    rng = np.random.default_rng(0)
    state, action = rng.integers(9, size=500), rng.integers(4, size=500)
    seen: dict = {}
    for t, key in enumerate(zip(state.tolist(), action.tolist())):
        seen.setdefault(key, [t, 0])[1] += 1
    first, count = distinct_rows(state, action, 4)
    assert [tuple(v) for v in seen.values()] == list(zip(first.tolist(), count.tolist()))
    assert count.sum() == 500


def test_distinct_rows_same_state_other_action_is_another_row():
    """s * A + a keys: (0, 1) and (1, 0) stay apart however A is chosen."""
    first, count = distinct_rows(np.array([0, 1, 0]), np.array([1, 0, 1]), 2)
    np.testing.assert_array_equal(first, [0, 1])
    np.testing.assert_array_equal(count, [2, 1])


@pytest.mark.parametrize(
    "state, action, match",
    [
        (np.array([0, 1]), np.array([0]), "one length"),
        (np.zeros((2, 2), dtype=int), np.zeros((2, 2), dtype=int), r"\(T,\)"),
        (np.array([0, 1]), np.array([0, 4]), r"\[0, 4\)"),
        (np.array([0, 1]), np.array([-1, 0]), r"\[0, 4\)"),
    ],
)
def test_distinct_rows_bad_input(state, action, match):
    with pytest.raises(ValueError, match=match):
        distinct_rows(state, action, 4)


def test_to_long_with_count():
    long = to_long(np.array([[1.0, 2.0]]), np.array([5]), np.array([3]), np.array([1]), np.array([7, 9]), np.array([4]))
    np.testing.assert_array_equal(long["count"], [4, 4])
    assert "count" not in to_long(np.array([[1.0]]), np.array([0]), np.array([0]), np.array([0]), np.array([0]))


def test_long_round_trip():
    rng = np.random.default_rng(1)
    m = rng.normal(size=(17, 6))
    t = np.arange(17) * 3
    goals = np.sort(rng.choice(50, size=6, replace=False))
    long = to_long(m, t, rng.integers(9, size=17), rng.integers(4, size=17), goals)
    back, t_back, g_back = from_long(long["t"], long["goal"], long["value"])
    np.testing.assert_array_equal(back, m)
    np.testing.assert_array_equal(t_back, t)
    np.testing.assert_array_equal(g_back, goals)
    # row order does not matter
    perm = rng.permutation(len(long["value"]))
    back2, _, _ = from_long(long["t"][perm], long["goal"][perm], long["value"][perm])
    np.testing.assert_array_equal(back2, m)


def test_from_long_missing_entry():
    t = np.array([0, 0, 1])
    goal = np.array([5, 6, 5])
    with pytest.raises(ValueError, match="do not fill"):
        from_long(t, goal, np.array([1.0, 2.0, 3.0]))


def test_from_long_repeated_entry():
    # right count (4 = 2 x 2) but (0, 5) twice and (1, 6) never
    t = np.array([0, 0, 1, 0])
    goal = np.array([5, 6, 5, 5])
    with pytest.raises(ValueError, match="missing or repeated"):
        from_long(t, goal, np.array([1.0, 2.0, 3.0, 4.0]))


# --------------------------------------------------------------------------- factorise


def _random_rank(rng, n_rows, n_cols, rank):
    return rng.normal(size=(n_rows, rank)) @ rng.normal(size=(rank, n_cols))


def test_svd_exact_low_rank_reconstruction():
    rng = np.random.default_rng(2)
    m = _random_rank(rng, 40, 12, 3)
    f = svd_factorise(m, 3)
    assert f.phi_hat.shape == (40, 3) and f.psi_hat.shape == (12, 3)
    assert f.singular_values.shape == (12,)
    np.testing.assert_allclose(f.reconstruct(), m, rtol=0, atol=1e-10)
    assert np.all(f.singular_values[3:] < 1e-10)
    err = reconstruction_error(m, f)
    assert err["rmse"] < 1e-10 and err["max_abs_error"] < 1e-10 and err["relative_error"] < 1e-12


@pytest.mark.parametrize("rank", [1, 2, 4, 7, 10])
def test_svd_eckart_young(rank):
    rng = np.random.default_rng(rank)
    m = rng.normal(size=(25, 10))
    f = svd_factorise(m, rank)
    s = np.linalg.svd(m, compute_uv=False)
    np.testing.assert_allclose(f.singular_values, s, rtol=1e-12)
    assert np.all(np.diff(f.singular_values) <= 0)
    residual = np.linalg.norm(m - f.reconstruct())
    np.testing.assert_allclose(residual, np.sqrt(np.sum(s[rank:] ** 2)), rtol=1e-9, atol=1e-12)
    # no other rank-n matrix does better, e.g. a perturbed one
    other = f.phi_hat @ (f.psi_hat + 1e-3 * rng.normal(size=f.psi_hat.shape)).T
    assert np.linalg.norm(m - other) > residual


def test_svd_factors_split_singular_values_evenly():
    rng = np.random.default_rng(5)
    m = rng.normal(size=(8, 5))
    f = svd_factorise(m, 4)
    s = np.linalg.svd(m, compute_uv=False)[:4]
    # columns of phi_hat and psi_hat both have norm sqrt(s_i), and are orthogonal
    np.testing.assert_allclose(np.linalg.norm(f.phi_hat, axis=0) ** 2, s, rtol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(f.psi_hat, axis=0) ** 2, s, rtol=1e-10)
    np.testing.assert_allclose(f.psi_hat.T @ f.psi_hat, np.diag(s), atol=1e-10)
    # the sign convention: the largest-magnitude entry of each psi_hat column is positive
    cols = np.arange(4)
    assert np.all(f.psi_hat[np.abs(f.psi_hat).argmax(axis=0), cols] > 0)
    # factorising -M reconstructs -M (the sign fix does not break the product)
    f_neg = svd_factorise(-m, 4)
    np.testing.assert_allclose(f_neg.reconstruct(), -f.reconstruct(), atol=1e-10)


def test_svd_deterministic():
    m = np.random.default_rng(6).normal(size=(30, 9))
    a, b = svd_factorise(m, 5), svd_factorise(m.copy(), 5)
    np.testing.assert_array_equal(a.phi_hat, b.phi_hat)
    np.testing.assert_array_equal(a.psi_hat, b.psi_hat)


def test_svd_by_hand_diagonal():
    m = np.diag([3.0, 2.0, 1.0])
    f = svd_factorise(m, 2)
    np.testing.assert_allclose(f.singular_values, [3, 2, 1])
    np.testing.assert_allclose(f.reconstruct(), np.diag([3.0, 2.0, 0.0]), atol=1e-12)
    np.testing.assert_allclose(np.abs(f.psi_hat), [[np.sqrt(3), 0], [0, np.sqrt(2)], [0, 0]], atol=1e-12)
    err = reconstruction_error(m, f)
    assert err["rmse"] == pytest.approx(1 / 3)
    assert err["max_abs_error"] == pytest.approx(1.0)
    assert err["relative_error"] == pytest.approx(1 / np.sqrt(14))


@pytest.mark.parametrize("rank", [0, -1, 6, 100])
def test_svd_rank_out_of_range(rank):
    with pytest.raises(ValueError, match="rank must lie in"):
        svd_factorise(np.ones((9, 5)), rank)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_svd_non_finite(bad):
    m = np.ones((4, 3))
    m[2, 1] = bad
    with pytest.raises(ValueError, match="non-finite"):
        svd_factorise(m, 2)


def test_svd_not_2d():
    with pytest.raises(ValueError, match="2-D"):
        svd_factorise(np.ones(5), 1)
    with pytest.raises(ValueError, match="2-D"):
        svd_factorise(np.ones((2, 2, 2)), 1)


def test_reconstruction_error_hand_cases():
    m = np.array([[3.0, 0.0], [0.0, 4.0]])
    zero = Factors(phi_hat=np.zeros((2, 1)), psi_hat=np.zeros((2, 1)), singular_values=np.array([4.0, 3.0]))
    assert reconstruction_error(m, zero) == {"rmse": 2.5, "max_abs_error": 4.0, "relative_error": 1.0}
    # reconstruct [[3, 0], [0, 0]]: residual [[0, 0], [0, 4]]
    part = Factors(
        phi_hat=np.array([[3.0], [0.0]]), psi_hat=np.array([[1.0], [0.0]]), singular_values=np.array([4.0, 3.0])
    )
    err = reconstruction_error(m, part)
    assert err["rmse"] == pytest.approx(2.0)
    assert err["max_abs_error"] == 4.0
    assert err["relative_error"] == pytest.approx(0.8)
    # a zero matrix reconstructed exactly: relative error 0, not NaN
    z = np.zeros((2, 2))
    assert reconstruction_error(z, zero) == {"rmse": 0.0, "max_abs_error": 0.0, "relative_error": 0.0}
    assert all(isinstance(v, float) for v in err.values())
