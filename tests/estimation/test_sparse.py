"""Sparse cosine bases (open problem of ch. 8, §5.5): IndexedCosineBasis and term selection."""

from __future__ import annotations

import numpy as np
import pytest

from flowfleet.core.errors import ConfigError
from flowfleet.estimation.information import InformationFilter
from flowfleet.estimation.sparse import (
    compare_sparse_to_full,
    fit_coefficients,
    flow_error_over_region,
    select_cosine_terms,
    sparse_basis_from_samples,
)
from flowfleet.models.flows.basis import (
    BasisFlow,
    CosineBasis,
    IndexedCosineBasis,
    random_cosine_flow,
)

X = Y = 50.0
REGION = (0.0, X, 0.0, Y)


def _positions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(0.0, X, n) + 1j * rng.uniform(0.0, Y, n)


def _sparse_flow(seed: int, n_support: int = 4) -> tuple[BasisFlow, list[tuple[int, int]]]:
    """A flow of ``n_support`` random terms of the 6 x 6 dictionary, |a| in [0.5, 1]."""
    rng = np.random.default_rng(seed)
    flat = np.sort(rng.choice(36, size=n_support, replace=False))
    support = [(int(n) // 6, int(n) % 6) for n in flat]
    a = rng.uniform(0.5, 1.0, n_support) * np.exp(2j * np.pi * rng.uniform(size=n_support))
    return BasisFlow(IndexedCosineBasis(X, Y, support), a), support


# --------------------------------------------------------------------- IndexedCosineBasis
def test_indexed_equals_cosine_basis_all_terms() -> None:
    full = CosineBasis(X, Y, 3, 4)
    indexed = IndexedCosineBasis(X, Y, full.indices.tolist())
    r = _positions(np.random.default_rng(0), 30).reshape(5, 6)
    for got, want in zip(indexed.evaluate(r), full.evaluate(r), strict=True):
        assert got.shape == r.shape + (12,) and got.dtype == np.complex128
        assert np.all(got.imag == 0.0)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    a = np.random.default_rng(1).standard_normal((12, 2)) @ np.array([1.0, 1j])
    for got, want in zip(indexed.combine(r, a), full.combine(r, a), strict=True):
        assert got.shape == r.shape
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)


def test_indexed_subset_matches_cosine_columns_any_order() -> None:
    full = CosineBasis(X, Y, 6, 6)
    pairs = [(3, 1), (0, 0), (5, 5), (1, 4)]
    cols = [j * 6 + k for j, k in pairs]
    indexed = IndexedCosineBasis(X, Y, pairs)
    assert indexed.size == 4 and indexed.kind == "cosine_indexed"
    r = _positions(np.random.default_rng(2), 50)
    for got, want in zip(indexed.evaluate(r), full.evaluate(r), strict=True):
        np.testing.assert_allclose(got, want[:, cols], rtol=1e-12, atol=1e-14)
    # the flow of the subset equals the full basis with the other coefficients zero
    a = np.array([0.3 - 0.1j, 0.2, -0.05j, 0.1 + 0.1j])
    a_full = np.zeros(36, complex)
    a_full[cols] = a
    np.testing.assert_allclose(indexed.combine(r, a)[0], full.combine(r, a_full)[0], atol=1e-13)


def test_indexed_derivatives_by_finite_differences() -> None:
    basis = IndexedCosineBasis(X, Y, [[2, 3], [1, 0], [0, 5]])
    r = np.array([3.0 + 7.0j, 21.5 + 40.25j])
    h = 1e-6
    psi, dx, dy = basis.evaluate(r)
    fd_x = (basis.evaluate(r + h)[0] - basis.evaluate(r - h)[0]) / (2 * h)
    fd_y = (basis.evaluate(r + 1j * h)[0] - basis.evaluate(r - 1j * h)[0]) / (2 * h)
    np.testing.assert_allclose(dx, fd_x, atol=1e-8)
    np.testing.assert_allclose(dy, fd_y, atol=1e-8)


def test_indexed_config_round_trip_and_basis_flow() -> None:
    basis = IndexedCosineBasis(50, 40.0, np.array([[0, 0], [2, 1]]))
    cfg = basis.to_config()
    assert cfg == {"kind": "cosine_indexed", "X": 50.0, "Y": 40.0, "indices": [[0, 0], [2, 1]]}
    assert all(type(v) is int for pair in cfg["indices"] for v in pair)
    again = IndexedCosineBasis(cfg["X"], cfg["Y"], cfg["indices"])
    assert again.to_config() == cfg
    assert "IndexedCosineBasis" in repr(basis)
    flow = BasisFlow(basis, [0.1 + 0.2j, -0.05])
    assert flow.to_config()["basis"] == cfg
    assert np.isclose(flow.velocity(0.0, 0.0), 0.05 + 0.2j)
    with pytest.raises(ValueError):
        basis.indices[0, 0] = 3  # read-only


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"indices": []}, "indices"),
        ({"indices": "00"}, "indices"),
        ({"indices": 3}, "indices"),
        ({"indices": [[0, -1]]}, "indices[0]"),
        ({"indices": [[0, 0], [1.5, 0]]}, "indices[1]"),
        ({"indices": [[0, 0], [1.0, 0]]}, "indices[1]"),
        ({"indices": [[True, 0]]}, "indices[0]"),
        ({"indices": [[0, 1, 2]]}, "indices[0]"),
        ({"indices": [0, 1]}, "indices[0]"),
        ({"indices": [[0, 1], [2, 2], [0, 1]]}, "indices[2]"),
        ({"X": 0.0}, "X"),
        ({"Y": -5.0}, "Y"),
        ({"X": float("nan")}, "X"),
    ],
)
def test_indexed_refuses_bad_input(kwargs: dict, field: str) -> None:
    args = {"X": X, "Y": Y, "indices": [[0, 0], [1, 2]]} | kwargs
    with pytest.raises(ConfigError) as err:
        IndexedCosineBasis(**args)
    assert err.value.field == field


def test_indexed_error_names_the_given_field() -> None:
    with pytest.raises(ConfigError) as err:
        IndexedCosineBasis(X, Y, [[0, 0], [0, 0]], field="estimation.basis")
    assert err.value.field == "estimation.basis.indices[1]"
    assert "distinct" in str(err.value)


# --------------------------------------------------------------------------- selection
@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("method", ["omp", "energy"])
def test_selection_recovers_exact_support_noise_free(seed: int, method: str) -> None:
    flow, support = _sparse_flow(seed)
    r = _positions(np.random.default_rng(100 + seed), 120)
    f = flow.velocity(r, 0.0)
    assert select_cosine_terms(r, f, X, Y, 6, 6, 4, method=method) == support


@pytest.mark.parametrize("seed", range(5))
def test_omp_recovers_exact_support_small_noise(seed: int) -> None:
    flow, support = _sparse_flow(seed)
    rng = np.random.default_rng(200 + seed)
    r = _positions(rng, 200)
    sigma = 0.02
    f = flow.velocity(r, 0.0) + sigma * (rng.standard_normal(200) + 1j * rng.standard_normal(200))
    assert select_cosine_terms(r, f, X, Y, 6, 6, 4, R=sigma**2) == support
    basis = sparse_basis_from_samples(r, f, X, Y, 6, 6, 4, R=sigma**2)
    assert isinstance(basis, IndexedCosineBasis)
    assert basis.indices.tolist() == [list(p) for p in support]
    a = fit_coefficients(basis, r, f, sigma**2)
    np.testing.assert_allclose(a, flow.coefficients, atol=0.02)
    assert flow_error_over_region(flow, basis, a, REGION) < 2.0


def test_selection_is_nested_and_sorted() -> None:
    flow = random_cosine_flow(X, Y, 6, 6, 0.5, np.random.default_rng(3), decay=2.5)
    rng = np.random.default_rng(4)
    r = _positions(rng, 300)
    f = flow.velocity(r, 0.0) + 0.05 * (rng.standard_normal(300) + 1j * rng.standard_normal(300))
    small = select_cosine_terms(r, f, X, Y, 6, 6, 4)
    large = select_cosine_terms(r, f, X, Y, 6, 6, 8)
    assert small == sorted(small) and large == sorted(large)
    assert set(small) <= set(large) and len(set(large)) == 8
    assert (0, 0) in small  # the mean flow comes first for a nonzero-mean random flow


def test_weights_change_nothing_when_common() -> None:
    flow, _ = _sparse_flow(7, n_support=5)
    rng = np.random.default_rng(8)
    r = _positions(rng, 80)
    f = flow.velocity(r, 0.0) + 0.05 * rng.standard_normal(80)
    assert select_cosine_terms(r, f, X, Y, 6, 6, 5, R=1.0) == select_cosine_terms(
        r, f, X, Y, 6, 6, 5, R=np.full(80, 0.3)
    )


def test_fit_coefficients_is_the_information_filter() -> None:
    basis = IndexedCosineBasis(X, Y, [[0, 0], [1, 2], [3, 1]])
    rng = np.random.default_rng(9)
    r = _positions(rng, 40)
    f = rng.standard_normal(40) + 1j * rng.standard_normal(40)
    R = rng.uniform(0.01, 0.1, 40)
    filt = InformationFilter.for_basis(basis, prior=1e-3)
    filt.measure(basis.evaluate(r)[0], f, R)
    np.testing.assert_allclose(
        fit_coefficients(basis, r, f, R, prior=1e-3), filt.estimate().coefficients, rtol=1e-10
    )


# --------------------------------------------------------------------------- flow error
def test_flow_error_zero_for_exact_coefficients() -> None:
    flow, support = _sparse_flow(11)
    assert flow_error_over_region(flow, flow.basis, flow.coefficients, REGION) < 1e-10
    dense = random_cosine_flow(X, Y, 6, 6, 0.5, np.random.default_rng(12), decay=2.5)
    err = flow_error_over_region(dense, dense.basis, dense.coefficients, REGION, grid=21)
    assert err < 1e-10
    # the zero estimate gives 100 mean|f| / rms|f|, in (0, 100]
    zero = flow_error_over_region(dense, dense.basis, np.zeros(36), REGION)
    assert 0.0 < zero <= 100.0


def test_flow_error_refuses_bad_input() -> None:
    flow, _ = _sparse_flow(13)
    with pytest.raises(ConfigError):
        flow_error_over_region(flow, flow.basis, flow.coefficients, (0.0, 0.0, 0.0, 1.0))
    with pytest.raises(ConfigError):
        flow_error_over_region(flow, flow.basis, flow.coefficients[:2], REGION)
    with pytest.raises(ConfigError):
        flow_error_over_region(flow, flow.basis, flow.coefficients, REGION, grid=1)


# --------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("n_terms", [0, -1, 37, True, 2.5])
def test_selection_refuses_bad_n_terms(n_terms: object) -> None:
    r = _positions(np.random.default_rng(0), 50)
    with pytest.raises(ConfigError) as err:
        select_cosine_terms(r, np.ones(50, complex), X, Y, 6, 6, n_terms)
    assert err.value.field == "n_terms"


def test_selection_refuses_bad_samples() -> None:
    r = _positions(np.random.default_rng(0), 10)
    f = np.ones(10, complex)
    with pytest.raises(ConfigError, match="at least one sample"):
        select_cosine_terms([], [], X, Y, 6, 6, 3)
    bad = f.copy()
    bad[3] = np.nan
    with pytest.raises(ConfigError, match="finite"):
        select_cosine_terms(r, bad, X, Y, 6, 6, 3)
    bad_r = r.copy()
    bad_r[0] = complex(np.inf, 0)
    with pytest.raises(ConfigError, match="finite"):
        select_cosine_terms(bad_r, f, X, Y, 6, 6, 3)
    with pytest.raises(ConfigError, match="shape"):
        select_cosine_terms(r, f[:5], X, Y, 6, 6, 3)
    with pytest.raises(ConfigError, match="unknown method"):
        select_cosine_terms(r, f, X, Y, 6, 6, 3, method="lasso")
    with pytest.raises(ConfigError):
        select_cosine_terms(r, f, X, Y, 6, 6, 3, R=0.0)
    with pytest.raises(ConfigError) as err:
        select_cosine_terms(r, f, X, Y, 0, 6, 3)
    assert err.value.field == "n_x"
    # two samples cannot separate more than two terms
    with pytest.raises(ConfigError, match="linearly independent"):
        select_cosine_terms(r[:2], f[:2], X, Y, 6, 6, 3)


# --------------------------------------------------------------------------- the claim
def _compare(seeds: range, n_full: tuple[int, int]) -> list[dict]:
    out = []
    for s in seeds:
        flow = random_cosine_flow(X, Y, 6, 6, 0.5, np.random.default_rng(s), decay=2.5)
        out.append(
            compare_sparse_to_full(
                flow, X, Y, n_full, 8, 1000, 0.05, np.random.default_rng(100 + s)
            )
        )
    return out


def test_sparse_vs_full_2x5_basis_of_fig_5_6() -> None:
    """Measured on seeds 0-9 (1000 uniform samples, noise 0.05 per component):
    sparse 6-term error <= the 2 x 5 = 10-term error on 8 of 10 seeds, 8 terms on all 10."""
    rows = _compare(range(10), (2, 5))
    full = np.array([d["full_error"] for d in rows])
    path = np.array([d["path_errors"] for d in rows])
    assert all(d["full_terms"] == 10 and d["sparse_terms"] == 8 for d in rows)
    assert all(len(d["sparse_indices"]) == 8 for d in rows)
    np.testing.assert_allclose(path[:, 7], [d["sparse_error"] for d in rows])
    assert np.all(path[:, 7] <= full)  # 8 sparse terms beat 10 full terms on every seed
    assert np.sum(path[:, 5] <= full) >= 7  # 6 terms: a clear majority (measured 8 / 10)
    assert np.median(path[:, 5] / full) < 1.0
    mins = [d["min_matching_terms"] for d in rows]
    assert all(m is not None and m <= 8 for m in mins)


def test_sparse_vs_square_3x3_basis_is_a_closer_call() -> None:
    """Against the 3 x 3 = 9-term basis the gain is smaller (measured: 6 terms win on
    3 of 10 seeds, 8 terms on 8 of 10): much of the 2 x 5 deficit is its shape."""
    rows = _compare(range(10), (3, 3))
    full = np.array([d["full_error"] for d in rows])
    path = np.array([d["path_errors"] for d in rows])
    assert np.sum(path[:, 5] <= full) <= 5
    assert np.sum(path[:, 7] <= full) >= 7
