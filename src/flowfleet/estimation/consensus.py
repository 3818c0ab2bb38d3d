"""Proportional-integral consensus filter (5.7) and the information-consensus filter (Table 5.2).

The PI consensus filter
-----------------------
Each vehicle ``k`` holds, for every entry of its information input, a consensus variable
``tau_k`` (its estimate of the network average of the inputs ``tau_{0,j}``) and an
integrator ``eta_k``. Eq. (5.7) reads, with ``N_k`` the vehicles that ``k`` hears,

    d tau_k / dt = xi (tau_{0,k} - tau_k) - K_P sum_{j in N_k} (tau_k - tau_j)
                                          + K_I sum_{j in N_k} (eta_k - eta_j)
    d eta_k / dt = -K_I sum_{j in N_k} (tau_k - tau_j),

i.e. ``tau' = xi (u - tau) - K_P L tau + K_I L eta``, ``eta' = -K_I L tau`` with the
in-neighbour Laplacian ``L`` (row ``k``: ``d_k`` on the diagonal, ``-1`` for each vehicle
``k`` hears; the convention of :class:`flowfleet.models.graphs.GraphCoupling`). ``xi > 0`` is a
gain, not a time step: the rate at which a vehicle's estimate is pulled towards its own
input ("how much the consensus filter relies upon its own input", §5.1). ``K_P`` and
``K_I`` are the proportional and integral gains. Defaults are those of Fig. 5.3:
``xi = 0.01``, ``K_P = 0.5``, ``K_I = 0.05``.

Discretization. The dissertation runs ``p`` consensus iterations between measurement
steps (Tables 5.2-5.3) without stating the iteration; here one iteration is one forward
Euler step of length ``dt`` with the input held constant:

    tau <- tau + dt [xi (u - tau) - K_P L tau + K_I L eta],   eta <- eta - dt K_I L tau.

Euler is stable iff ``|1 + dt s| < 1`` for every nonzero eigenvalue ``s`` of the
continuous system; these are the roots of ``s^2 + (xi + K_P lam) s + K_I^2 lam^2`` over
the eigenvalues ``lam`` of ``L`` (its blocks commute), giving the limit
``dt < min -2 Re(s) / |s|^2`` (:func:`stable_step_limit`). By default ``dt`` is half of it.

Limit. At a constant input the equilibrium has ``L tau = 0``, so ``tau = c 1`` on a graph
with a spanning tree, and ``xi (u - c 1) + K_I L eta = 0``; multiplying by the left null
vector ``q`` of ``L`` gives ``c = q^T u / q^T 1``. On a balanced graph ``q = 1`` and every
vehicle converges to the true average; on an unbalanced one the limit is a weighted
average, not the true one (:func:`consensus_limit` returns the discrepancy).

Information-consensus filter (Table 5.2)
----------------------------------------
The inputs are a vehicle's own information ``C_k``, ``y_k`` of the current measurement
(:mod:`flowfleet.estimation.information`). ``C_k`` is symmetric, so its ``n(n+1)/2``
upper-triangular entries and the ``n`` entries of ``y_k`` are packed into one vector of
length ``m = n(n+1)/2 + n`` and all entries of all vehicles (and runs) are filtered in
one array operation. After the ``p`` iterations each vehicle adds ``N tau_k`` (its
estimate of ``C = sum C_k`` and ``y``) to its own information, eq. (5.6), and solves for
its own ``a^_k`` (:func:`coefficient_estimates`). The consensus state persists from one
measurement step to the next (the filter is a continuously running dynamic-average
estimator); on the first step it starts at ``tau = u`` (each vehicle's own input, so that
the network mean is right from the start) and ``eta = 0``.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Literal

import networkx as nx
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from flowfleet.core.errors import ConfigError
from flowfleet.estimation.consensus_graph import (
    _FIELD,
    ConsensusGains,
    ConsensusLimit,
    GraphCheck,
    _iterations,
    check_consensus_graph,
    consensus_laplacian,
    consensus_limit,
    limit_weights,
    resolve_step,
    stable_step_limit,
)
from flowfleet.estimation.information import (
    DEFAULT_PRIOR,
    _basis_size,
    _finite_array,
    _forgetting,
    _nonnegative,
    measurement_matrix,
    measurement_vector,
    unstack_coefficients,
)
from flowfleet.estimation.packed import (
    _size_from_packed,
    pack_information,
    packed_contribution,
    packed_size,
    unpack_information,
)

__all__ = [
    "ConsensusGains",
    "packed_size",
    "pack_information",
    "unpack_information",
    "packed_contribution",
    "consensus_laplacian",
    "GraphCheck",
    "check_consensus_graph",
    "stable_step_limit",
    "resolve_step",
    "consensus_update",
    "direct_consensus_update",
    "ConsensusLimit",
    "consensus_limit",
    "limit_weights",
    "ConsensusOperator",
    "coefficient_estimates",
    "ConsensusFilter",
]

FloatArray = NDArray[np.float64]
Method = Literal["auto", "sparse", "dense", "propagator"]


# ---------------------------------------------------------------- layout helpers
def _to_internal(a: FloatArray) -> FloatArray:
    """(..., N, m) -> (N, R*m) with the vehicle axis first (a view when there is no batch)."""
    if a.ndim == 2:
        return a
    return np.ascontiguousarray(np.moveaxis(a, -2, 0)).reshape(a.shape[-2], -1)


def _from_internal(a: FloatArray, shape: tuple[int, ...]) -> FloatArray:
    if len(shape) == 2:
        return a.reshape(shape)
    n = shape[-2]
    return np.moveaxis(a.reshape((n,) + shape[:-2] + shape[-1:]), 0, -2)


def _check_state(
    tau: ArrayLike, eta: ArrayLike, u: ArrayLike, n_vehicles: int
) -> tuple[FloatArray, ...]:
    tau = _finite_array(tau, f"{_FIELD}.tau", "consensus variables tau")
    eta = _finite_array(eta, f"{_FIELD}.eta", "integrator variables eta")
    u = _finite_array(u, f"{_FIELD}.u", "consensus inputs tau_0")
    if tau.ndim < 2 or tau.shape[-2] != n_vehicles or not (tau.shape == eta.shape == u.shape):
        raise ConfigError(
            f"{_FIELD}.tau",
            f"tau, eta and the inputs must share one shape (..., n_vehicles={n_vehicles}, m); "
            f"got {tau.shape}, {eta.shape}, {u.shape}",
        )
    return tau, eta, u


def _block_operator(L: Any, gains: ConsensusGains, dt: float) -> sp.csr_array:
    """One Euler iteration as a sparse ``2N x 2N`` map of ``[tau; eta]`` (input term apart)."""
    L = sp.csr_array(L, dtype=np.float64)
    n = L.shape[0]
    eye = sp.identity(n, format="csr")
    top = sp.hstack([(1.0 - dt * gains.xi) * eye - (dt * gains.k_p) * L, (dt * gains.k_i) * L])
    bottom = sp.hstack([-(dt * gains.k_i) * L, eye])
    return sp.csr_array(sp.vstack([top, bottom]).tocsr())


# --------------------------------------------------------------------- the updates
def consensus_update(
    tau: ArrayLike,
    eta: ArrayLike,
    u: ArrayLike,
    laplacian: Any,
    gains: ConsensusGains,
    p: int,
) -> tuple[FloatArray, FloatArray]:
    """``p`` Euler iterations of the PI consensus filter, eq. (5.7), for all vehicles at once.

    Every vehicle, every packed entry and every run is updated by one sparse product
    ``[tau; eta] <- A [tau; eta] + dt xi [u; 0]`` per iteration, where the ``2N x 2N``
    sparse ``A`` is built from ``L`` (so ``L`` acts on (N, runs * m) data); only the
    iterations are a Python loop. The step ``dt`` is resolved and checked, and ``A``
    built, on every call; :class:`ConsensusOperator` precomputes them for repeated use.

    Parameters
    ----------
    tau, eta : array_like of float, shape (..., n_vehicles, m)
        Consensus and integrator variables.
    u : array_like of float, shape (..., n_vehicles, m)
        Inputs ``tau_{0,k}`` (held constant over the ``p`` iterations).
    laplacian : sparse or dense array, shape (n_vehicles, n_vehicles)
        In-neighbour Laplacian (:func:`consensus_laplacian`).
    gains : ConsensusGains
    p : int
        Number of iterations, >= 1.

    Returns
    -------
    tau, eta : ndarray, shape (..., n_vehicles, m)
        New arrays.
    """
    p = _iterations(p)
    n = laplacian.shape[0]
    tau, eta, u = _check_state(tau, eta, u, n)
    dt = resolve_step(laplacian, gains)
    A = _block_operator(laplacian, gains, dt)
    shape = tau.shape
    Z = np.concatenate([_to_internal(tau), _to_internal(eta)], axis=0)
    drive = (dt * gains.xi) * _to_internal(u)
    for _ in range(p):
        Z = A @ Z
        Z[:n] += drive
    return _from_internal(Z[:n], shape), _from_internal(Z[n:], shape)


def _in_neighbours(graph: nx.Graph, k: int) -> list[int]:
    nbrs = graph.predecessors(k) if graph.is_directed() else graph.neighbors(k)
    return [int(j) for j in nbrs if j != k]


def direct_consensus_update(
    tau: ArrayLike,
    eta: ArrayLike,
    u: ArrayLike,
    graph: nx.Graph,
    gains: ConsensusGains,
    p: int,
) -> tuple[FloatArray, FloatArray]:
    """Reference implementation of :func:`consensus_update`, eq. (5.7), with explicit loops.

    Loops over iterations, runs, vehicles, packed entries and neighbours and evaluates
    (5.7) term by term as printed (Euler step ``dt``). Slow; for tests and the benchmark.

    Parameters
    ----------
    tau, eta, u : array_like of float, shape (..., n_vehicles, m)
    graph : networkx.Graph or networkx.DiGraph
        Edge ``j -> k``: ``k`` hears ``j``.
    gains : ConsensusGains
    p : int

    Returns
    -------
    tau, eta : ndarray, shape (..., n_vehicles, m)
    """
    p = _iterations(p)
    n = graph.number_of_nodes()
    tau, eta, u = _check_state(tau, eta, u, n)
    dt = resolve_step(consensus_laplacian(graph, n), gains)
    xi, kp, ki = gains.xi, gains.k_p, gains.k_i
    nbrs = [_in_neighbours(graph, k) for k in range(n)]
    tau = tau.copy()
    eta = eta.copy()
    m = tau.shape[-1]
    for _ in range(p):
        new_tau = tau.copy()
        new_eta = eta.copy()
        for run in np.ndindex(tau.shape[:-2]):
            t, e, inp = tau[run], eta[run], u[run]
            for k in range(n):
                for q in range(m):
                    tk, ek = float(t[k, q]), float(e[k, q])
                    d_tau = 0.0
                    d_eta = 0.0
                    for j in nbrs[k]:
                        d_tau += tk - float(t[j, q])
                        d_eta += ek - float(e[j, q])
                    rate_tau = xi * (float(inp[k, q]) - tk) - kp * d_tau + ki * d_eta
                    rate_eta = -ki * d_tau
                    new_tau[run + (k, q)] = tk + dt * rate_tau
                    new_eta[run + (k, q)] = ek + dt * rate_eta
        tau, eta = new_tau, new_eta
    return tau, eta


# ------------------------------------------------------------------ fast operator
def _power_and_sum(A: FloatArray, p: int) -> tuple[FloatArray, FloatArray]:
    """``A^p`` and ``sum_{j<p} A^j`` by binary doubling, O(N^3 log p)."""
    eye = np.eye(A.shape[0])
    P, S = eye.copy(), np.zeros_like(A)  # (A^k, sum_{j<k} A^j) for k = 0
    Pb, Sb = A.copy(), eye.copy()  # the same for k = 2^bit
    while p:
        if p & 1:
            S = S + P @ Sb
            P = P @ Pb
        p >>= 1
        if p:
            Sb = Sb + Pb @ Sb
            Pb = Pb @ Pb
    return P, S


class ConsensusOperator:
    """``p`` iterations of (5.7) on one graph, precomputed for repeated use.

    Methods (all give the same result up to rounding):

    * ``"sparse"``: per iteration one sparse product ``A @ [tau; eta]`` (2N x 2N sparse
      ``A`` built from ``L``), as in :func:`consensus_update`; cost ``p nnz(A) m``.
    * ``"dense"``: the same with ``A`` dense and preallocated buffers (small ``N``).
    * ``"propagator"``: the input is constant over the ``p`` iterations, so they compose
      into one linear map, ``[tau; eta]_p = A^p [tau; eta]_0 + (sum_{j<p} A^j) [dt xi u; 0]``;
      both matrices are precomputed and one step is two dense products, cost ``6 N^2 m``.
    * ``"auto"``: ``"propagator"`` unless ``N`` is so large that ``6 N^2`` exceeds the
      sparse cost by the measured BLAS/sparse speed ratio (about 10) or ``N > 500``, then
      ``"sparse"``.

    Parameters
    ----------
    laplacian : sparse or dense array, shape (N, N)
    gains : ConsensusGains
    p : int
        Iterations per measurement step, >= 1.
    method : {"auto", "sparse", "dense", "propagator"}
    """

    #: Speed of dense BLAS products relative to scipy's sparse-dense product per flop
    #: (measured on one core with benchmarks/bench_consensus.py).
    BLAS_ADVANTAGE = 10.0
    #: Largest fleet for which ``"auto"`` precomputes the dense ``2N x 3N`` propagator
    #: (its set-up is O(N^3 log p)).
    MAX_PROPAGATOR_N = 500

    def __init__(
        self, laplacian: Any, gains: ConsensusGains, p: int, method: Method = "auto"
    ) -> None:
        self.p = _iterations(p)
        self.gains = gains
        self.laplacian = sp.csr_array(laplacian, dtype=np.float64)
        n = self.n_vehicles = self.laplacian.shape[0]
        self.dt = resolve_step(self.laplacian, gains)
        self.sparse_matrix = _block_operator(self.laplacian, gains, self.dt)
        self.input_gain = self.dt * gains.xi
        if method == "auto":
            sparse_cost = self.p * self.sparse_matrix.nnz
            cheaper = 6 * n * n <= self.BLAS_ADVANTAGE * sparse_cost
            method = "propagator" if cheaper and n <= self.MAX_PROPAGATOR_N else "sparse"
        if method not in ("sparse", "dense", "propagator"):
            raise ConfigError(
                f"{_FIELD}.method",
                f"unknown method {method!r}; admissible: 'auto', 'sparse', 'dense', 'propagator'",
            )
        self.method = method
        if method == "dense":
            self.dense_matrix = np.ascontiguousarray(self.sparse_matrix.toarray())
        elif method == "propagator":
            P, S = _power_and_sum(self.sparse_matrix.toarray(), self.p)
            G = self.input_gain * S[:, :n]  # sum_{j<p} A^j [dt xi I; 0]
            self.state_matrix = np.ascontiguousarray(P)
            self.input_matrix = np.ascontiguousarray(G)
            self.fused_matrix = np.ascontiguousarray(np.hstack([P, G]))
            self.reset_matrix = np.ascontiguousarray(P[:, :n] + G)
        self._buffers: dict[tuple[int, int], FloatArray] = {}

    def _buffer(self, shape: tuple[int, int]) -> FloatArray:
        buf = self._buffers.get(shape)
        if buf is None:
            buf = self._buffers[shape] = np.empty(shape)
        return buf

    def propagate_internal(self, Z: FloatArray, U: FloatArray, reset: bool = False) -> FloatArray:
        """``p`` iterations on internal layout; ``Z`` (2N, M) stacked ``[tau; eta]``, ``U`` (N, M).

        With ``reset`` the iterations start from ``tau = U``, ``eta = 0`` (``Z`` is
        ignored). Returns the new ``Z`` (may reuse an internal buffer; copy to keep).
        """
        n = self.n_vehicles
        if reset:
            Z = np.concatenate([U, np.zeros_like(U)], axis=0)
            if self.method == "propagator":
                return self.reset_matrix @ U
        if self.method == "propagator":
            out = self._buffer(Z.shape)
            np.matmul(self.state_matrix, Z, out=out)
            out += self.input_matrix @ U
            return out
        drive = self.input_gain * U
        if self.method == "sparse":
            A = self.sparse_matrix
            for _ in range(self.p):
                Z = A @ Z
                Z[:n] += drive
            return Z
        A = self.dense_matrix
        cur = self._buffer(Z.shape)
        nxt = np.empty_like(cur)
        cur[...] = Z
        for _ in range(self.p):
            np.matmul(A, cur, out=nxt)
            nxt[:n] += drive
            cur, nxt = nxt, cur
        self._buffers[Z.shape] = nxt  # keep one buffer; ``cur`` is returned
        return cur

    def propagate(
        self, tau: ArrayLike, eta: ArrayLike, u: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """Same contract as :func:`consensus_update` (shapes (..., N, m)); new arrays."""
        n = self.n_vehicles
        tau, eta, u = _check_state(tau, eta, u, n)
        shape = tau.shape
        Z = np.concatenate([_to_internal(tau), _to_internal(eta)], axis=0)
        Z = self.propagate_internal(Z, _to_internal(u)).copy()
        return _from_internal(Z[:n], shape), _from_internal(Z[n:], shape)


# -------------------------------------------------------------- coefficient solve
def coefficient_estimates(
    packed: ArrayLike, n: int | None = None, ridge: float = 0.0
) -> FloatArray:
    """Every vehicle's ``a^_k`` from ``(I_k + ridge * eye) a^_k = i_k``, Table 5.2 step 4.

    One batched :func:`numpy.linalg.solve` for all vehicles (and runs).

    Parameters
    ----------
    packed : array_like of float, shape (..., m)
        Packed accumulated information ``[triu(I_k), i_k]`` per vehicle, e.g.
        ``(n_runs, n_vehicles, m)``.
    n : int, optional
        State size (inferred from ``m`` if omitted).
    ridge : float, optional
        ``eps >= 0`` added to the diagonal (the prior ``Y0 = eps I``). Default 0.

    Returns
    -------
    state : ndarray of float, shape (..., n)
        Real coefficient state of every vehicle.
    """
    packed = np.asarray(packed, dtype=np.float64)
    n = _size_from_packed(packed.shape[-1]) if n is None else int(n)
    ridge = _nonnegative(ridge, "estimation.prior", "ridge / prior eps")
    C, y = unpack_information(packed, n)
    if ridge:
        diag = np.arange(n)
        C[..., diag, diag] += ridge
    return np.linalg.solve(C, y[..., None])[..., 0]


# ------------------------------------------------------------------------- filter
class ConsensusFilter:
    """Decentralized information-consensus filter, Table 5.2 / 5.3 (Propositions 2-3).

    Each vehicle ``k`` keeps its consensus state ``tau_k``, ``eta_k`` (packed, one entry per
    element of ``triu(C)`` and ``y``), its accumulated information ``I_k = sum N tau_C,k``,
    ``i_k = sum N tau_y,k`` and its own estimate ``a^_k``. One :meth:`step` is: the
    information of the new measurements, ``p`` consensus iterations (5.7), the update
    (5.6) with ``N tau_k`` in place of ``C``, ``y`` (optionally with forgetting), and the
    batched solve for all ``a^_k``.

    Parameters
    ----------
    graph : networkx.Graph or networkx.DiGraph
        Communication topology (edge ``j -> k``: ``k`` hears ``j``); must be strongly
        connected and balanced unless ``allow_unbalanced``.
    n_vehicles : int
    n_coefficients : int
        ``l >= 1``.
    complex_coefficients : bool, optional
        Complex coefficients (cosine basis (5.10)): state size ``n = 2l``.
    gains : ConsensusGains, optional
        Default: Fig. 5.3 gains, ``dt`` half the stability limit.
    p : int, optional
        Consensus iterations per measurement step, >= 1 (Fig. 5.3: up to 10; Fig. 5.6: 40).
    prior : float, optional
        ``eps >= 0`` of the prior ``Y0 = eps I`` added before each solve (not forgotten).
    forgetting : float, optional
        ``lam`` in (0, 1] applied to ``I_k``, ``i_k`` each step; 1 = the dissertation.
    batch_shape : tuple of int, optional
        Leading shape of independent runs sharing the graph.
    method : {"auto", "sparse", "dense", "propagator"}, optional
        See :class:`ConsensusOperator`.
    reset_each_step : bool, optional
        Restart the consensus at ``tau = u``, ``eta = 0`` at every measurement step
        instead of continuing it (default False).
    allow_unbalanced : bool, optional
        Accept a graph that breaks the conditions; a :class:`RuntimeWarning` is issued and
        :attr:`limit_weights` / :attr:`graph_check` report the bias.

    Attributes
    ----------
    estimates : ndarray of float, shape batch_shape + (n_vehicles, n)
        Latest ``a^_k`` (real state form); :attr:`coefficients` as complex.
    limit_weights : ndarray, shape (n_vehicles,)
        ``q`` of :func:`limit_weights` (all ones when balanced), None without a unique limit.
    """

    def __init__(
        self,
        graph: nx.Graph,
        n_vehicles: int,
        n_coefficients: int,
        *,
        complex_coefficients: bool = False,
        gains: ConsensusGains | None = None,
        p: int = 10,
        prior: float = DEFAULT_PRIOR,
        forgetting: float = 1.0,
        batch_shape: tuple[int, ...] = (),
        method: Method = "auto",
        reset_each_step: bool = False,
        allow_unbalanced: bool = False,
    ) -> None:
        self.graph_check = check_consensus_graph(graph, n_vehicles, allow=allow_unbalanced)
        self.n_vehicles = int(n_vehicles)
        self.n_coefficients = _basis_size(n_coefficients)
        self.complex_coefficients = bool(complex_coefficients)
        self.size = self.n_coefficients * (2 if self.complex_coefficients else 1)
        self.m = packed_size(self.size)
        self.gains = gains if gains is not None else ConsensusGains()
        self.operator = ConsensusOperator(self.graph_check.laplacian, self.gains, p, method)
        self.p = self.operator.p
        self.prior = _nonnegative(prior, "estimation.prior", "prior information eps")
        self.forgetting = _forgetting(forgetting)
        self.batch_shape = tuple(int(b) for b in batch_shape)
        self.reset_each_step = bool(reset_each_step)
        try:
            self.limit_weights: FloatArray | None = limit_weights(self.graph_check.laplacian)
        except ConfigError:
            self.limit_weights = None
        if not self.graph_check.ok:
            warnings.warn(
                "consensus graph is not strongly connected and balanced: the consensus filter "
                "does not converge to the true average (see ConsensusFilter.limit_weights)",
                RuntimeWarning,
                stacklevel=2,
            )
        n_runs = math.prod(self.batch_shape)
        M = n_runs * self.m
        # Internal layout, vehicle axis first: two buffers [tau; eta; u] of shape (3N, runs m);
        # the current state is rows 0..2N of self._W[self._cur] (ping-pong, no copies).
        self._W = [np.zeros((3 * self.n_vehicles, M)), np.zeros((3 * self.n_vehicles, M))]
        self._cur = 0
        self._info = np.zeros((self.n_vehicles, n_runs, self.m))
        self._started = False
        self.n_steps = 0
        self.estimates = np.zeros(self.batch_shape + (self.n_vehicles, self.size))

    # --- state in the public layout (..., N, m)
    def _public(self, block: FloatArray) -> FloatArray:
        shape = self.batch_shape + (self.n_vehicles, self.m)
        return _from_internal(block.reshape(self.n_vehicles, -1), shape).copy()

    @property
    def tau(self) -> FloatArray:
        """Consensus variables, shape batch_shape + (N, m) (copy)."""
        return self._public(self._W[self._cur][: self.n_vehicles])

    @property
    def eta(self) -> FloatArray:
        """Integrator variables, shape batch_shape + (N, m) (copy)."""
        return self._public(self._W[self._cur][self.n_vehicles : 2 * self.n_vehicles])

    @property
    def information(self) -> FloatArray:
        """Packed accumulated information ``[triu(I_k), i_k]``, shape batch_shape + (N, m)."""
        return self._public(self._info)

    @property
    def coefficients(self) -> NDArray[np.complex128]:
        """Latest ``a^_k`` as complex coefficients, shape batch_shape + (N, l)."""
        return unstack_coefficients(self.estimates, self.complex_coefficients)

    def step_packed(self, u: ArrayLike) -> FloatArray:
        """Table 5.2 steps 3-4 from packed inputs ``u`` (batch_shape + (N, m)); returns ``a^``."""
        u = np.asarray(u, dtype=np.float64)
        want = self.batch_shape + (self.n_vehicles, self.m)
        if u.shape != want:
            raise ConfigError(f"{_FIELD}.u", f"packed inputs must have shape {want}, got {u.shape}")
        n = self.n_vehicles
        op = self.operator
        W = self._W[self._cur]
        W[2 * n :] = _to_internal(u)
        U = W[2 * n :]
        reset = self.reset_each_step or not self._started
        if op.method == "propagator" and not reset:
            nxt = 1 - self._cur
            np.matmul(op.fused_matrix, W, out=self._W[nxt][: 2 * n])
            self._cur = nxt
        else:
            W[: 2 * n] = op.propagate_internal(W[: 2 * n], U, reset=reset)
        self._started = True
        tau = self._W[self._cur][:n]
        info = self._info.reshape(n, -1)
        if self.forgetting != 1.0:
            info *= self.forgetting
        info += n * tau  # N tau_k approximates C and y, eq. (5.6)
        est = coefficient_estimates(self._info, self.size, self.prior)  # (N, runs, n)
        if self.batch_shape:
            est = np.moveaxis(est.reshape((n,) + self.batch_shape + (self.size,)), 0, -2)
        else:
            est = est.reshape(n, self.size)
        self.estimates = est
        self.n_steps += 1
        return est

    def step(self, H: ArrayLike, R: ArrayLike, z: ArrayLike) -> FloatArray:
        """One measurement step (Table 5.2 steps 1-4) for all vehicles and runs.

        Parameters
        ----------
        H : array_like of float, shape batch_shape + (N, 2, n)
            Measurement matrices (:func:`~flowfleet.estimation.information.measurement_matrix`).
        R : float or array_like
            Noise variance of each flow component, > 0.
        z : array_like of float, shape batch_shape + (N, 2)

        Returns
        -------
        ndarray of float, shape batch_shape + (N, n)
            Every vehicle's coefficient estimate (real state form).
        """
        H = np.asarray(H, dtype=np.float64)
        want = self.batch_shape + (self.n_vehicles, 2, self.size)
        if H.shape != want:
            raise ConfigError("estimation.H", f"H must have shape {want}, got {H.shape}")
        return self.step_packed(packed_contribution(H, R, z))

    def measure(self, psi: ArrayLike, f: ArrayLike, R: ArrayLike) -> NDArray[np.complex128]:
        """:meth:`step` from basis values ``psi`` (batch + (N, l)) and flows ``f`` (batch + (N,)).

        Returns
        -------
        ndarray of complex, shape batch_shape + (N, l)
        """
        H = measurement_matrix(psi, self.complex_coefficients)
        self.step(H, R, measurement_vector(f))
        return self.coefficients
