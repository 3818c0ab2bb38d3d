"""Tests of the information filter (5.2)-(5.6) and the PI information-consensus filter (5.7)."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flowfleet.core.errors import ConfigError
from flowfleet.estimation import consensus as cs
from flowfleet.estimation import information as inf
from flowfleet.models.flows.basis import BasisFlow, CosineBasis, SinCosBasis
from flowfleet.models.graphs import circulant_graph, complete_graph

R_FIG53 = 0.01  # sensor variance of Fig. 5.3


def _noisy_measurements(flow, r, rng, R):
    """Flow at positions ``r`` plus complex noise with component variance ``R``."""
    R = np.broadcast_to(R, r.shape)
    noise = np.sqrt(R) * (rng.normal(size=r.shape) + 1j * rng.normal(size=r.shape))
    return flow.evaluate(r, 0.0).f + noise


def _batch_lstsq(H_all, z_all, R_all):
    """Weighted least squares of all measurements stacked, via numpy.linalg.lstsq."""
    w = 1.0 / np.sqrt(R_all)
    A = (H_all * w[:, None, None]).reshape(-1, H_all.shape[-1])
    b = (z_all * w[:, None]).reshape(-1)
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _run_centralized(basis, coefficients, n_vehicles, n_steps, rng, extent, **kw):
    flow = BasisFlow(basis, coefficients)
    filt = inf.InformationFilter.for_basis(basis, **kw)
    R = rng.uniform(0.005, 0.05, size=n_vehicles)  # heterogeneous sensors
    Hs, zs, Rs = [], [], []
    for _ in range(n_steps):
        r = extent * (rng.uniform(size=n_vehicles) + 1j * rng.uniform(size=n_vehicles))
        psi = basis.evaluate(r)[0]
        f = _noisy_measurements(flow, r, rng, R)
        filt.measure(psi, f, R)
        Hs.append(inf.measurement_matrix(psi, not basis.coefficients_real))
        zs.append(inf.measurement_vector(f))
        Rs.append(R)
    return filt, np.concatenate(Hs), np.concatenate(zs), np.concatenate(Rs)


# ------------------------------------------------------------------ information filter
@pytest.mark.parametrize(
    "basis, coefficients, extent",
    [
        (SinCosBasis(), np.full(4, 0.5), 2 * math.pi),
        (
            CosineBasis(50.0, 50.0, 3, 3),
            np.random.default_rng(3).normal(size=9) + 1j * np.random.default_rng(4).normal(size=9),
            50.0,
        ),
    ],
    ids=["sincos", "cosine"],
)
def test_information_filter_equals_batch_least_squares(basis, coefficients, extent):
    rng = np.random.default_rng(11)
    filt, H, z, R = _run_centralized(basis, coefficients, 5, 8, rng, extent, prior=0.0)
    ref = _batch_lstsq(H, z, R)
    est = filt.estimate()
    assert est.rank == est.size and bool(est.observable)
    np.testing.assert_allclose(est.state, ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        est.coefficients, inf.unstack_coefficients(ref, not basis.coefficients_real), atol=1e-10
    )
    # A vanishing prior eps I gives the same estimate in the limit.
    with_prior = inf.solve_information(filt.Y, filt.i, prior=1e-10)
    np.testing.assert_allclose(with_prior.state, ref, atol=1e-7)
    # and the information terms are H^T R^-1 H, H^T R^-1 z
    np.testing.assert_allclose(filt.Y, (H.transpose(0, 2, 1) / R[:, None, None] @ H).sum(0))


def test_real_coefficient_information_is_hermitian_real_part():
    """For real coefficients C_k = Re(conj(psi) psi^T) / R, y_k = Re(conj(psi) f) / R."""
    rng = np.random.default_rng(0)
    r = rng.uniform(0, 6, 7) + 1j * rng.uniform(0, 6, 7)
    psi = SinCosBasis().evaluate(r)[0]
    f = rng.normal(size=7) + 1j * rng.normal(size=7)
    C, y = inf.information_contribution(
        inf.measurement_matrix(psi, False), 0.2, inf.measurement_vector(f)
    )
    np.testing.assert_allclose(C, (np.conj(psi)[..., :, None] * psi[..., None, :]).real / 0.2)
    np.testing.assert_allclose(y, (np.conj(psi) * f[:, None]).real / 0.2)
    # full covariance form with R = 0.2 I agrees
    C2, y2 = inf.information_contribution(
        inf.measurement_matrix(psi, False),
        0.2 * np.eye(2),
        inf.measurement_vector(f),
        full_covariance=True,
    )
    np.testing.assert_allclose(C2, C)
    np.testing.assert_allclose(y2, y)


def test_rank_reported_when_not_observable():
    rng = np.random.default_rng(5)
    basis = SinCosBasis()
    flow = BasisFlow(basis, np.full(4, 0.5))
    filt = inf.InformationFilter.for_basis(basis, prior=0.0)
    r = np.array([1.0 + 2.0j])  # one vehicle, one measurement: 2 equations, 4 unknowns
    psi = basis.evaluate(r)[0]
    filt.measure(psi, flow.evaluate(r, 0.0).f, R_FIG53)
    est = filt.estimate()
    assert int(est.rank) == 2 and not bool(est.observable)
    assert np.all(np.isfinite(est.state))  # pseudo-solve, no singular inverse
    H = inf.measurement_matrix(psi, False)[0]
    np.testing.assert_allclose(est.state, np.linalg.lstsq(H, H @ est.state, rcond=None)[0])
    # the default prior also gives a finite (regularized) estimate and the same rank
    est2 = inf.solve_information(filt.Y, filt.i)
    assert int(est2.rank) == 2 and np.all(np.isfinite(est2.state))
    # a second vehicle at a generic position completes the rank
    r2 = np.array([0.3 + 0.7j])
    filt.measure(basis.evaluate(r2)[0], flow.evaluate(r2, 0.0).f, R_FIG53)
    assert int(filt.estimate().rank) == 4

    cos = CosineBasis(50.0, 50.0, 3, 3)  # 9 complex coefficients: 18 real unknowns
    cfilt = inf.InformationFilter.for_basis(cos, prior=0.0)
    r = rng.uniform(0, 50, 3) + 1j * rng.uniform(0, 50, 3)
    cfilt.measure(cos.evaluate(r)[0], np.zeros(3, complex), R_FIG53)
    est = cfilt.estimate()
    assert int(est.rank) == 6 and est.size == 18 and not bool(est.observable)


def test_batched_filters_over_runs():
    rng = np.random.default_rng(2)
    basis = SinCosBasis()
    filt = inf.InformationFilter.for_basis(basis, prior=0.0, batch_shape=(3,))
    r = rng.uniform(0, 6, (4, 3, 5)) + 1j * rng.uniform(0, 6, (4, 3, 5))
    f = rng.normal(size=r.shape) + 1j * rng.normal(size=r.shape)
    for t in range(4):
        filt.measure(basis.evaluate(r[t])[0], f[t], 0.1)
    est = filt.estimate()
    for run in range(3):
        single = inf.InformationFilter.for_basis(basis, prior=0.0)
        for t in range(4):
            single.measure(basis.evaluate(r[t, run])[0], f[t, run], 0.1)
        np.testing.assert_allclose(est.state[run], single.estimate().state, atol=1e-12)


def test_forgetting_one_is_plain_filter_and_smaller_tracks_step_change():
    rng = np.random.default_rng(8)
    basis = SinCosBasis()
    a1, a2 = np.full(4, 0.5), np.array([0.2, 0.8, -0.3, 0.6])
    plain = inf.InformationFilter.for_basis(basis)
    lam1 = inf.InformationFilter.for_basis(basis, forgetting=1.0)
    fast = inf.InformationFilter.for_basis(basis, forgetting=0.8)
    Y = np.zeros((4, 4))
    i = np.zeros(4)
    for t in range(75):
        flow = BasisFlow(basis, a1 if t < 60 else a2)
        r = 2 * math.pi * (rng.uniform(size=6) + 1j * rng.uniform(size=6))
        psi = basis.evaluate(r)[0]
        f = _noisy_measurements(flow, r, rng, R_FIG53)
        for filt in (plain, lam1, fast):
            filt.predict()
            filt.measure(psi, f, R_FIG53)
        C_k, y_k = inf.information_contribution(
            inf.measurement_matrix(psi, False), R_FIG53, inf.measurement_vector(f)
        )
        Y, i = inf.information_update(Y, i, *inf.total_information(C_k, y_k))
    np.testing.assert_array_equal(lam1.Y, plain.Y)
    np.testing.assert_allclose(plain.Y, Y)
    np.testing.assert_array_equal(lam1.estimate().state, plain.estimate().state)
    err_plain = np.abs(plain.estimate().state - a2).max()
    err_fast = np.abs(fast.estimate().state - a2).max()
    assert err_fast < 0.05 < err_plain
    # forgetting as one update: Y <- lam Y + C
    Yf, _ = inf.information_update(np.eye(4), np.zeros(4), np.eye(4), np.zeros(4), forgetting=0.5)
    np.testing.assert_allclose(Yf, 1.5 * np.eye(4))


# ------------------------------------------------------------------------- packing
@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 8), batch=st.integers(1, 3), seed=st.integers(0, 2**16))
def test_pack_unpack_roundtrip(n, batch, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(batch, n, n))
    C = A + A.transpose(0, 2, 1)
    y = rng.normal(size=(batch, n))
    packed = cs.pack_information(C, y)
    assert packed.shape == (batch, cs.packed_size(n))
    C2, y2 = cs.unpack_information(packed)
    np.testing.assert_array_equal(C2, C)
    np.testing.assert_array_equal(y2, y)
    H = rng.normal(size=(batch, 2, n))
    z = rng.normal(size=(batch, 2))
    np.testing.assert_allclose(
        cs.packed_contribution(H, 0.3, z),
        cs.pack_information(*inf.information_contribution(H, 0.3, z)),
        atol=1e-12,
    )


# ------------------------------------------------------------------ consensus update
def _random_connected_graph(n, seed):
    for s in range(seed, seed + 100):
        g = nx.gnp_random_graph(n, 0.3, seed=s)
        if nx.is_connected(g):
            return g
    raise AssertionError("no connected graph drawn")


GRAPHS = {
    "all-to-all": complete_graph(7),
    "circulant": circulant_graph(7, [1, 2]),
    "random": _random_connected_graph(7, 3),
}


@pytest.mark.parametrize("name", list(GRAPHS))
@pytest.mark.parametrize("method", ["sparse", "dense", "propagator"])
def test_vectorized_consensus_equals_direct_loops(name, method):
    graph = GRAPHS[name]
    n = graph.number_of_nodes()
    rng = np.random.default_rng(1)
    m = cs.packed_size(3)
    tau, eta, u = rng.normal(size=(3, 2, n, m))  # two runs
    gains = cs.ConsensusGains()
    p = 6
    ref_tau, ref_eta = cs.direct_consensus_update(tau, eta, u, graph, gains, p)
    L = cs.consensus_laplacian(graph, n)
    if method == "sparse":
        new_tau, new_eta = cs.consensus_update(tau, eta, u, L, gains, p)
    else:
        new_tau, new_eta = cs.ConsensusOperator(L, gains, p, method).propagate(tau, eta, u)
    np.testing.assert_allclose(new_tau, ref_tau, rtol=0, atol=1e-12)
    np.testing.assert_allclose(new_eta, ref_eta, rtol=0, atol=1e-12)
    # the batch axis is independent runs
    one_tau, _ = cs.consensus_update(tau[1], eta[1], u[1], L, gains, p)
    np.testing.assert_allclose(new_tau[1], one_tau, atol=1e-12)


def test_consensus_converges_to_true_average_on_balanced_graph():
    rng = np.random.default_rng(4)
    n = 8
    L = cs.check_consensus_graph(circulant_graph(n, [1, 2]), n).laplacian
    gains = cs.ConsensusGains(xi=0.2, k_p=0.5, k_i=0.3)
    C = rng.normal(size=(n, 3, 3))
    u = cs.pack_information(C + C.transpose(0, 2, 1), rng.normal(size=(n, 3)))
    tau, eta = cs.consensus_update(np.zeros_like(u), np.zeros_like(u), u, L, gains, 3000)
    # every vehicle's N tau_k is the sum of N C_k / N, i.e. C = sum C_k (and y)
    np.testing.assert_allclose(n * tau, np.broadcast_to(u.sum(0), u.shape), atol=1e-8)
    lim = cs.consensus_limit(L, u)
    assert lim.max_discrepancy < 1e-12
    np.testing.assert_allclose(lim.weights, np.ones(n), atol=1e-12)
    np.testing.assert_allclose(tau, np.broadcast_to(lim.limit, u.shape), atol=1e-8)


def _unbalanced_digraph(n):
    g = nx.DiGraph()
    g.add_edges_from((k, (k + 1) % n) for k in range(n))  # directed ring: balanced
    g.add_edge(0, n // 2)  # chord: 0 sends twice, n/2 hears twice -> unbalanced
    return g


def test_unbalanced_digraph_limit_is_wrong_and_reported():
    n = 6
    g = _unbalanced_digraph(n)
    with pytest.raises(ConfigError, match="balanced"):
        cs.check_consensus_graph(g, n)
    report = cs.check_consensus_graph(g, n, allow=True)
    assert report.strongly_connected and not report.balanced and not report.ok
    assert report.unbalanced_vehicles == [0, n // 2]
    rng = np.random.default_rng(6)
    u = rng.normal(size=(n, 5))
    lim = cs.consensus_limit(report.laplacian, u)
    assert lim.max_discrepancy > 1e-2
    assert not np.allclose(lim.weights, 1.0)
    gains = cs.ConsensusGains(xi=0.2, k_p=0.5, k_i=0.3)
    op = cs.ConsensusOperator(report.laplacian, gains, 4000, "propagator")
    tau, _ = op.propagate(np.zeros_like(u), np.zeros_like(u), u)
    # the filter does converge -- to the weighted limit, not to the true average
    np.testing.assert_allclose(tau, np.broadcast_to(lim.limit, u.shape), atol=1e-8)
    assert np.abs(tau - lim.average).max() > 1e-2
    with pytest.warns(RuntimeWarning, match="true average"):
        filt = cs.ConsensusFilter(g, n, 2, allow_unbalanced=True)
    np.testing.assert_allclose(filt.limit_weights, lim.weights)


def test_graph_check_refuses_disconnected_graph():
    g = nx.Graph()
    g.add_nodes_from(range(6))
    g.add_edges_from([(0, 1), (1, 2), (3, 4), (4, 5)])
    with pytest.raises(ConfigError, match="connected"):
        cs.check_consensus_graph(g, 6)
    with pytest.raises(ConfigError, match="connected"):
        cs.ConsensusFilter(g, 6, 4)
    assert not cs.check_consensus_graph(g, 6, allow=True).strongly_connected
    with pytest.raises(ConfigError, match="unique limit"):
        cs.consensus_limit(cs.consensus_laplacian(g, 6), np.zeros((6, 2)))
    dg = nx.DiGraph([(0, 1), (1, 2), (2, 0), (2, 3)])  # vehicle 3 never sends
    with pytest.raises(ConfigError, match="strongly connected"):
        cs.check_consensus_graph(dg, 4)
    for graph in GRAPHS.values():
        assert cs.check_consensus_graph(graph, 7).ok


def test_step_stability_limit():
    n = 15
    L = cs.consensus_laplacian(complete_graph(n), n)
    gains = cs.ConsensusGains()
    limit = cs.stable_step_limit(L, gains)
    # fastest mode of the complete graph: lam = N, s^2 + (xi + K_P N) s + (K_I N)^2 = 0
    b, c = 0.01 + 0.5 * n, (0.05 * n) ** 2
    s = (-b - math.sqrt(b * b - 4 * c)) / 2
    assert limit == pytest.approx(-2 / s, rel=1e-9)
    assert cs.resolve_step(L, gains) == pytest.approx(limit / 2)
    with pytest.raises(ConfigError, match="dt"):
        cs.resolve_step(L, cs.ConsensusGains(dt=1.01 * limit))
    # just below the limit the iteration stays bounded; just above it diverges
    for factor, bounded in ((0.99, True), (1.01, False)):
        A = cs._block_operator(L, gains, factor * limit).toarray()
        assert (np.max(np.abs(np.linalg.eigvals(A))) <= 1 + 1e-12) == bounded


# ---------------------------------------------------------- information-consensus
def test_consensus_filter_all_to_all_converged_equals_centralized():
    rng = np.random.default_rng(9)
    basis = SinCosBasis()
    flow = BasisFlow(basis, np.full(4, 0.5))
    n = 6
    gains = cs.ConsensusGains(xi=0.01, k_p=0.5, k_i=0.5)
    dec = cs.ConsensusFilter(
        complete_graph(n), n, 4, gains=gains, p=300, prior=1e-6, reset_each_step=True
    )
    cen = inf.InformationFilter.for_basis(basis, prior=1e-6)
    for _ in range(5):
        r = 2 * math.pi * (rng.uniform(size=n) + 1j * rng.uniform(size=n))
        psi = basis.evaluate(r)[0]
        f = _noisy_measurements(flow, r, rng, R_FIG53)
        est = dec.measure(psi, f, R_FIG53)
        cen.measure(psi, f, R_FIG53)
    ref = cen.estimate().coefficients
    np.testing.assert_allclose(est, np.broadcast_to(ref, est.shape), atol=1e-8)
    C_all, y_all = cs.unpack_information(dec.information)
    np.testing.assert_allclose(C_all, np.broadcast_to(cen.Y, C_all.shape), rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("method", ["sparse", "propagator"])
def test_every_vehicle_estimate_converges_to_true_coefficients(method):
    """Proposition 2: noisy flow measurements, circulant k +/- 1, 2 graph (Fig. 5.3 gains)."""
    rng = np.random.default_rng(12)
    n = 15
    basis = SinCosBasis()
    a = np.full(4, 0.5)
    flow = BasisFlow(basis, a)
    filt = cs.ConsensusFilter(circulant_graph(n, [1, 2]), n, 4, p=10, method=method)
    r = 2 * math.pi * (rng.uniform(size=n) + 1j * rng.uniform(size=n))
    errors = []
    for _ in range(150):
        r = r + 0.3 * np.exp(2j * math.pi * rng.uniform(size=n))  # vehicles move about
        est = filt.measure(
            basis.evaluate(r)[0], _noisy_measurements(flow, r, rng, R_FIG53), R_FIG53
        )
        errors.append(np.abs(est - a).max())
    assert est.shape == (n, 4)
    assert errors[-1] < 0.03
    assert errors[-1] < errors[0]


def test_consensus_filter_batch_runs_match_single_runs():
    rng = np.random.default_rng(13)
    n, runs = 5, 2
    graph = circulant_graph(n, [1])
    H = rng.normal(size=(3, runs, n, 2, 3))
    z = rng.normal(size=(3, runs, n, 2))
    batch = cs.ConsensusFilter(graph, n, 3, p=4, batch_shape=(runs,))
    for t in range(3):
        est = batch.step(H[t], 0.1, z[t])
    for run in range(runs):
        single = cs.ConsensusFilter(graph, n, 3, p=4)
        for t in range(3):
            one = single.step(H[t, run], 0.1, z[t, run])
        np.testing.assert_allclose(est[run], one, atol=1e-10)
        np.testing.assert_allclose(batch.tau[run], single.tau, atol=1e-12)


def test_coefficient_estimates_batched_solve():
    rng = np.random.default_rng(14)
    A = rng.normal(size=(2, 4, 5, 5))
    C = A @ A.transpose(0, 1, 3, 2) + np.eye(5)
    y = rng.normal(size=(2, 4, 5))
    est = cs.coefficient_estimates(cs.pack_information(C, y), 5, ridge=0.5)
    np.testing.assert_allclose(est, np.linalg.solve(C + 0.5 * np.eye(5), y[..., None])[..., 0])


# ------------------------------------------------------------------- bad inputs
def test_bad_inputs_refused():
    H = np.zeros((3, 2, 4))
    z = np.zeros((3, 2))
    graph = circulant_graph(5, [1])
    with pytest.raises(ConfigError, match="p"):
        cs.ConsensusFilter(graph, 5, 4, p=0)
    with pytest.raises(ConfigError, match="p"):
        cs.consensus_update(
            np.zeros((5, 2)),
            np.zeros((5, 2)),
            np.zeros((5, 2)),
            cs.consensus_laplacian(graph, 5),
            cs.ConsensusGains(),
            -1,
        )
    for R in (0.0, -0.1, math.nan):
        with pytest.raises(ConfigError, match="R"):
            inf.information_contribution(H, R, z)
        with pytest.raises(ConfigError, match="R"):
            cs.packed_contribution(H, R, z)
    with pytest.raises(ConfigError, match="positive definite"):
        inf.information_contribution(H, -np.eye(2), z, full_covariance=True)
    for size in (0, -2, 2.5, True):
        with pytest.raises(ConfigError):
            inf.InformationFilter(size)
        with pytest.raises(ConfigError):
            cs.ConsensusFilter(graph, 5, size)
    with pytest.raises(ConfigError, match="l >= 1"):
        inf.measurement_matrix(np.zeros((3, 0)), False)
    with pytest.raises(ConfigError, match="finite"):
        inf.measurement_vector([1.0, math.nan])
    with pytest.raises(ConfigError, match="finite"):
        inf.measurement_matrix([[1.0, math.inf]], True)
    bad_H = H.copy()
    bad_H[0, 0, 0] = math.nan
    with pytest.raises(ConfigError, match="finite"):
        inf.information_contribution(bad_H, 0.1, z)
    with pytest.raises(ConfigError, match="finite"):
        cs.ConsensusFilter(graph, 5, 4).step(np.full((5, 2, 4), math.inf), 0.1, np.zeros((5, 2)))
    with pytest.raises(ConfigError, match="finite"):
        cs.consensus_update(
            np.full((5, 2), math.nan),
            np.zeros((5, 2)),
            np.zeros((5, 2)),
            cs.consensus_laplacian(graph, 5),
            cs.ConsensusGains(),
            1,
        )
    for lam in (0.0, -0.5, 1.5, math.nan, math.inf):
        with pytest.raises(ConfigError, match="lambda"):
            inf.InformationFilter(4, forgetting=lam)
        with pytest.raises(ConfigError, match="lambda"):
            cs.ConsensusFilter(graph, 5, 4, forgetting=lam)
        with pytest.raises(ConfigError, match="lambda"):
            inf.information_update(np.eye(2), np.zeros(2), np.eye(2), np.zeros(2), lam)
    for kw in ({"xi": 0.0}, {"k_p": -1.0}, {"k_i": math.nan}, {"dt": 0.0}):
        with pytest.raises(ConfigError):
            cs.ConsensusGains(**kw)
    with pytest.raises(ConfigError, match="prior"):
        inf.InformationFilter(4, prior=-1.0)
    with pytest.raises(ConfigError, match="method"):
        cs.ConsensusOperator(cs.consensus_laplacian(graph, 5), cs.ConsensusGains(), 3, "fast")
    with pytest.raises(ConfigError, match="nodes"):
        cs.check_consensus_graph(graph, 6)
