"""Compiled RK4 loop (numba) for the known-flow formation laws of ch. 3.

The same integration as :func:`flowfleet.simulation.simulate` with ``method = "rk4"``,
written as one compiled loop over runs (in parallel threads), steps and vehicles. It holds
no equation of its own: it dispatches, by integer kind codes, to the kernels that live
beside the NumPy form of each equation,

* flows: :func:`~flowfleet.flows.uniform.uniform_flow_kernel`,
  :func:`~flowfleet.flows.uniform.time_varying_flow_kernel`,
  :func:`~flowfleet.flows.uniform.rotating_flow_kernel` and
  :func:`~flowfleet.flows.periodic.periodic_flow_kernel` (ch. 2-3);
* laws: the kernels of :mod:`flowfleet.control.laws`, (3.6), (3.10), (3.25), (3.31);
* the time-phase (3.19) and the phase potential (3.30) of :mod:`flowfleet.control.phase`;
* the turn rate (2.11) of :mod:`flowfleet.kinematics`.

Parameters are arrays over runs (omega0, K, u_max, flow parameters, phase gains, center,
informed vehicles, time-phase tables), so a grid of parameters x seeds is one call
(:func:`simulate_runs`).

Guarantees kept from the NumPy loop: the per-step runaway box of
:class:`~flowfleet.divergence.DivergenceGuard` (plus finiteness of headings and turn rates
at every step), the moderate-flow check at every stage, step doubling on the same sampled
steps (:class:`~flowfleet.steperror.StepDoubling`), and the same recorded samples. When a
run fails any test, the loop stops and the batch is replayed by the NumPy reference
(:mod:`flowfleet.simulation`), which raises the error with its full diagnosis (time, run,
vehicle, quantity, step limit), so both paths fail with the same error and message.

numba's on-disk cache tracks the source file of the cached function only; the loop below
calls kernels from other files. At import this module hashes those files and, when they
changed, deletes its own cache entries so that the loop is recompiled against them
(:func:`clear_cache` does it by hand).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from . import kinematics as _kinematics
from .control import CircularController, TimeSplayController
from .control import laws as _laws
from .control import phase as _phase
from .control.laws import (
    circular_steering_kernel,
    prescribed_center_steering_kernel,
    prescribed_timesplay_steering_kernel,
    timesplay_steering_kernel,
)
from .control.phase import phase_gradient_kernel, phase_potential_kernel, time_phase_kernel
from .divergence import DivergenceGuard
from .errors import ConfigError
from .flows import PeriodicFlow, RotatingFlow, TimeVaryingUniformFlow, UniformFlow
from .flows import periodic as _periodic
from .flows import uniform as _uniform
from .flows.periodic import periodic_flow_kernel
from .flows.uniform import rotating_flow_kernel, time_varying_flow_kernel, uniform_flow_kernel
from .graphs import AllToAll
from .kinematics import turn_rate_kernel
from .steperror import StepDoubling

__all__ = ["unsupported_reason", "simulate_compiled", "simulate_runs", "clear_cache",
           "KERNEL_MODULES"]

#: Flow classes of the compiled path and their kind codes.
_FLOW_CODES = {UniformFlow: 0, TimeVaryingUniformFlow: 1, RotatingFlow: 2, PeriodicFlow: 3}
#: Law codes: circular (3.6), prescribed center (3.10), time-splay (3.25), (3.31).
_LAW_CODES = {"circular": 0, "prescribed_center": 1, "timesplay": 2, "prescribed_timesplay": 3}

#: Modules whose kernels the loop calls (their changes invalidate the loop's cache).
KERNEL_MODULES = (_laws, _phase, _uniform, _periodic, _kinematics)

_OK, _DIVERGED, _FLOW = 0, 1, 2


# --------------------------------------------------------------------------- kernels

@njit(cache=True)
def _flow(kind, x, y, t, p):
    """Dispatch to the flow kernel of ``kind`` (codes of ``_FLOW_CODES``)."""
    if kind == 0:
        return uniform_flow_kernel(x, y, t, p)
    if kind == 1:
        return time_varying_flow_kernel(x, y, t, p)
    if kind == 2:
        return rotating_flow_kernel(x, y, t, p)
    return periodic_flow_kernel(x, y, t, p)


@njit(cache=True)
def _rhs(t, r, z, law, fkind, fp, check, v0, omega0, gain, c0, informed, ts_omega, ts_xi0,
         cells, inv_step, period, gains, u_max, rdot, w, u, nu, fl, psi, c, grad, work, fd):
    """(2.1) with (2.11) and the law for one run at time t; fills rdot, w = theta_dot, u, nu,
    the flow fl and psi (time-splay). Returns a status code (0 ok, 1 diverged, 2 |f| >= v0)."""
    n = r.size
    csum = 0j
    status = 0
    for k in range(n):
        f, fx, fy, ft = _flow(fkind, r[k].real, r[k].imag, t, fp)
        if check and not (f.real * f.real + f.imag * f.imag < v0 * v0):
            status = 2
        rd = v0 * z[k] + f
        s = abs(rd)
        e = rd * (1.0 / s)
        fl[k] = f
        rdot[k] = rd
        # keep f_dot (2.10) in u until the steering is known
        u[k] = 0.0
        nu[k] = s
        fd[k] = fx * rd.real + fy * rd.imag + ft if fkind == 3 else ft
        ck = r[k] + e * (1j / omega0)
        c[k] = ck
        csum += ck
    if status:
        for k in range(n):
            if not (math.isfinite(r[k].real) and math.isfinite(r[k].imag)):
                return 1
        return 2
    mean = csum * (1.0 / n)
    if law >= 2:
        for k in range(n):
            e = rdot[k] * (1.0 / nu[k])
            psi[k] = time_phase_kernel(math.atan2(e.imag, e.real) - ts_omega * t - ts_xi0,
                                       cells, inv_step, period)
        phase_gradient_kernel(psi, gains, grad, work)
    for k in range(n):
        s = nu[k]
        e = rdot[k] * (1.0 / s)
        pc = c[k] - mean
        if law == 0:
            steer = circular_steering_kernel(s, e, pc, omega0, gain)
        elif law == 1:
            steer = prescribed_center_steering_kernel(s, e, pc, c[k], c0, informed[k],
                                                      omega0, gain)
        elif law == 2:
            steer = timesplay_steering_kernel(s, e, pc, grad[k], omega0, ts_omega, gain)
        else:
            steer = prescribed_timesplay_steering_kernel(s, e, pc, c[k], c0, informed[k],
                                                         grad[k], omega0, ts_omega, gain)
        nu[k] = steer
        uk = turn_rate_kernel(steer, e, s, fl[k], fd[k])
        u[k] = uk
        w[k] = uk if math.isinf(u_max) else min(max(uk, -u_max), u_max)  # (2.2)
    return status


@njit(cache=True)
def _lyapunov(c, law, c0, informed, psi, gains, period, out):
    """S (3.4), S_tilde (3.8), U (3.30) and V (3.22) of one run into ``out`` (4,)."""
    n = c.size
    mean = 0j
    for k in range(n):
        mean += c[k]
    mean = mean * (1.0 / n)
    s_val = 0.0
    s0 = 0.0
    for k in range(n):
        pc = c[k] - mean
        s_val += c[k].real * pc.real + c[k].imag * pc.imag
        d = c[k] - c0
        s0 += informed[k] * (d.real * d.real + d.imag * d.imag)
    out[0] = 0.5 * s_val
    out[1] = out[0] + 0.5 * s0
    if law >= 2:
        out[2] = phase_potential_kernel(psi, gains)
        base = out[1] if law == 3 else out[0]
        out[3] = base + abs(period) / (2.0 * math.pi) * out[2]


#: Rows of the work buffers of one run: complex ``bc`` and float ``bf``.
_BC_ROWS, _BF_ROWS = 15, 11
_FL1, _C1 = 4, 14  # bc rows of stage 1: flow, centers
_U1, _NU1, _PSI1 = 4, 5, 6  # bf rows of stage 1: turn rate, steering, time-phase


@njit(cache=True)
def _stage1(t, r, z, law, fkind, fp, check, v0, omega0, gain, c0, informed, ts_omega,
            ts_xi0, cells, inv_step, period, gains, u_max, bc, bf):
    """The right-hand side at (t, r, z) into the stage-1 rows (what a sample records)."""
    return _rhs(t, r, z, law, fkind, fp, check, v0, omega0, gain, c0, informed, ts_omega,
                ts_xi0, cells, inv_step, period, gains, u_max, bc[0], bf[0], bf[_U1],
                bf[_NU1], bc[_FL1], bf[_PSI1], bc[_C1], bf[7], bc[6], bc[13])


@njit(cache=True)
def _rk4_step(t, dt, r, z, law, fkind, fp, check, v0, omega0, gain, c0, informed, ts_omega,
              ts_xi0, cells, inv_step, period, gains, u_max, bc, bf, r_out, z_out):
    """One classical RK4 step (as ``simulation._rk4_step``) into r_out, z_out; bc, bf hold
    the work rows (stage 1's values stay in the stage-1 rows). Returns the stages' status."""
    half = 0.5 * dt
    sixth = dt / 6.0
    n = r.size
    k1r, k2r, k3r, k4r = bc[0], bc[1], bc[2], bc[3]
    c_s, work, rs, zs, fl_s = bc[5], bc[6], bc[7], bc[8], bc[9]
    k1z, k2z, k3z, fd = bc[10], bc[11], bc[12], bc[13]
    w1, w2, w3, w4 = bf[0], bf[1], bf[2], bf[3]
    grad, u_s, nu_s, psi_s = bf[7], bf[8], bf[9], bf[10]
    st = _stage1(t, r, z, law, fkind, fp, check, v0, omega0, gain, c0, informed, ts_omega,
                 ts_xi0, cells, inv_step, period, gains, u_max, bc, bf)
    if st:
        return st
    for k in range(n):
        k1z[k] = 1j * w1[k] * z[k]
        zs[k] = z[k] + half * k1z[k]
        rs[k] = r[k] + half * k1r[k]
    st = _rhs(t + half, rs, zs, law, fkind, fp, check, v0, omega0, gain, c0, informed,
              ts_omega, ts_xi0, cells, inv_step, period, gains, u_max, k2r, w2, u_s, nu_s,
              fl_s, psi_s, c_s, grad, work, fd)
    if st:
        return st
    for k in range(n):
        k2z[k] = 1j * w2[k] * zs[k]
        zs[k] = z[k] + half * k2z[k]
        rs[k] = r[k] + half * k2r[k]
    st = _rhs(t + half, rs, zs, law, fkind, fp, check, v0, omega0, gain, c0, informed,
              ts_omega, ts_xi0, cells, inv_step, period, gains, u_max, k3r, w3, u_s, nu_s,
              fl_s, psi_s, c_s, grad, work, fd)
    if st:
        return st
    for k in range(n):
        k3z[k] = 1j * w3[k] * zs[k]
        zs[k] = z[k] + dt * k3z[k]
        rs[k] = r[k] + dt * k3r[k]
    st = _rhs(t + dt, rs, zs, law, fkind, fp, check, v0, omega0, gain, c0, informed,
              ts_omega, ts_xi0, cells, inv_step, period, gains, u_max, k4r, w4, u_s, nu_s,
              fl_s, psi_s, c_s, grad, work, fd)
    if st:
        return st
    for k in range(n):
        k4z = 1j * w4[k] * zs[k]
        r_out[k] = r[k] + (((k2r[k] + k3r[k]) * 2.0 + k1r[k]) + k4r[k]) * sixth
        zn = z[k] + (((k2z[k] + k3z[k]) * 2.0 + k1z[k]) + k4z) * sixth
        z_out[k] = zn * (1.0 / abs(zn))
    return 0


@njit(cache=True)
def _record(i, j, r, z, law, c0, informed, gains, period, bc, bf, lyap, rec_r, rec_theta,
            rec_nu, rec_u, rec_f, rec_psi, rec_lyap):
    """Sample i of run j from the stage-1 rows (as ``simulation._Recorder.record``)."""
    for k in range(r.size):
        rec_r[i, j, k] = r[k]
        rec_theta[i, j, k] = math.atan2(z[k].imag, z[k].real)
        rec_nu[i, j, k] = bf[_NU1, k]
        rec_u[i, j, k] = bf[_U1, k]
        rec_f[i, j, k] = bc[_FL1, k]
        rec_psi[i, j, k] = bf[_PSI1, k]
    _lyapunov(bc[_C1], law, c0, informed, bf[_PSI1], gains, period, lyap)
    for q in range(4):
        rec_lyap[i, j, q] = lyap[q]


@njit(cache=True)
def _run(j, n_steps, dt, every, dbl_every, bound, r0, z0, law, fkind, fp, check, v0, omega0,
         gain, c0, informed, ts_omega, ts_xi0, cells, inv_step, period, gains, u_max,
         rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap, peak, dbl, status):
    """Integrate run j from step 0 to n_steps, recording every ``every`` steps and at the end."""
    n = r0.shape[1]
    bc = np.zeros((_BC_ROWS, n), dtype=np.complex128)
    bf = np.zeros((_BF_ROWS, n))
    r = r0[j].copy()
    z = z0[j].copy()
    r1 = np.empty(n, np.complex128)
    z1 = np.empty(n, np.complex128)
    ra = np.empty(n, np.complex128)
    za = np.empty(n, np.complex128)
    lyap = np.zeros(4)
    i = 0
    top = 0.0
    for step in range(n_steps):
        t = step * dt
        st = _rk4_step(t, dt, r, z, law, fkind, fp, check, v0, omega0, gain, c0, informed,
                       ts_omega, ts_xi0, cells, inv_step, period, gains, u_max, bc, bf, r1,
                       z1)
        if step % every == 0 and st == 0:  # stage 1 of the step holds the sample at t
            _record(i, j, r, z, law, c0, informed, gains, period, bc, bf, lyap, rec_r,
                    rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap)
            i += 1
        if st:
            status[j, 0] = st
            status[j, 1] = step
            return
        for k in range(n):
            a = abs(bf[_U1, k])
            if not a <= top:
                top = a if math.isfinite(a) else math.inf
        if dbl_every > 0 and step % dbl_every == 0:
            st = _rk4_step(t, 0.5 * dt, r, z, law, fkind, fp, check, v0, omega0, gain, c0,
                           informed, ts_omega, ts_xi0, cells, inv_step, period, gains, u_max,
                           bc, bf, ra, za)
            if st == 0:
                st = _rk4_step(t + 0.5 * dt, 0.5 * dt, ra, za, law, fkind, fp, check, v0,
                               omega0, gain, c0, informed, ts_omega, ts_xi0, cells, inv_step,
                               period, gains, u_max, bc, bf, ra, za)
            if st:
                status[j, 0] = st
                status[j, 1] = step
                return
            dr = 0.0
            dz = 0.0
            for k in range(n):
                dr = max(dr, abs(r1[k] - ra[k]))
                dz = max(dz, abs(z1[k] - za[k]))
            dbl[step // dbl_every, j, 0] = dr
            dbl[step // dbl_every, j, 1] = dz
        ok = math.isfinite(top)
        for k in range(n):
            r[k] = r1[k]
            z[k] = z1[k]
            x = r1[k].real
            y = r1[k].imag
            if not (x <= bound and x >= -bound and y <= bound and y >= -bound):
                ok = False
            if not (math.isfinite(z1[k].real) and math.isfinite(z1[k].imag)):
                ok = False
        if not ok:
            status[j, 0] = 1
            status[j, 1] = step
            return
    peak[j] = top
    t_end = n_steps * dt
    st = _stage1(t_end, r, z, law, fkind, fp, check, v0, omega0, gain, c0, informed,
                 ts_omega, ts_xi0, cells, inv_step, period, gains, u_max, bc, bf)
    if st:
        status[j, 0] = st
        status[j, 1] = n_steps
        return
    _record(i, j, r, z, law, c0, informed, gains, period, bc, bf, lyap, rec_r, rec_theta,
            rec_nu, rec_u, rec_f, rec_psi, rec_lyap)


@njit(cache=True, parallel=True)
def _integrate(n_steps, dt, every, dbl_every, bounds, r0, z0, law, fkind, fp, check, v0,
               omega0, gain, c0, informed, ts_omega, ts_xi0, tables, inv_steps, periods,
               table_of_run, gains, u_max, rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi,
               rec_lyap, peak, dbl, status):
    """All runs, in parallel threads over the run axis (runs are independent)."""
    for j in prange(r0.shape[0]):
        q = table_of_run[j]
        _run(j, n_steps, dt, every, dbl_every, bounds[j], r0, z0, law, fkind, fp[j], check,
             v0[j], omega0[j], gain[j], c0[j], informed[j], ts_omega[j], ts_xi0[j],
             tables[q], inv_steps[q], periods[q], gains[j], u_max[j], rec_r, rec_theta,
             rec_nu, rec_u, rec_f, rec_psi, rec_lyap, peak, dbl, status)


# --------------------------------------------------------------------------- cache

def _kernel_stamp() -> str:
    digest = hashlib.sha256()
    for module in KERNEL_MODULES:
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()


def _cache_dir() -> Path | None:
    try:
        return Path(_integrate._cache._cache_path)  # numba's locator (private API)
    except AttributeError:
        return None


def clear_cache() -> int:
    """Delete this module's compiled-loop cache files; returns how many were removed."""
    folder = _cache_dir()
    if folder is None or not folder.is_dir():
        return 0
    removed = 0
    for path in folder.glob("compiled.*.nb[ic]"):
        try:
            path.unlink()
            removed += 1
        except OSError:
            pass
    return removed


def _refresh_cache() -> None:
    """Drop the loop's cache when a kernel module changed since it was compiled."""
    folder = _cache_dir()
    if folder is None:
        return
    stamp_file = folder / "compiled.kernels.sha256"
    stamp = _kernel_stamp()
    try:
        if stamp_file.read_text() == stamp:
            return
    except OSError:
        pass
    clear_cache()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        stamp_file.write_text(stamp)
    except OSError:
        pass


_refresh_cache()


# --------------------------------------------------------------------------- packing

def _per_run(value, runs: int) -> NDArray | None:
    """A scalar or (runs,)/(runs, 1) parameter as a (runs,) array; None if per vehicle."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.full(runs, float(a))
    if a.shape in ((runs,), (runs, 1)):
        return a.reshape(runs).copy()
    return None


def unsupported_reason(model, settings, runs: int = 1) -> str | None:
    """Why the compiled loop cannot run ``model`` with ``settings``, or None if it can."""
    ctrl = model.controller
    if settings.method != "rk4":
        return "the compiled loop is RK4 (simulation.method = 'rk4')"
    if settings.control_dt is not None:
        return "a held control rate (simulation.control_dt) runs on the NumPy path"
    if model.estimator is not None:
        return "flow estimators (ch. 4-6) run on the NumPy path"
    if type(model.flow) not in _FLOW_CODES:
        return (f"flow kind {model.flow.kind!r} has no compiled kernel (compiled: uniform, "
                "time_varying_uniform, rotating, periodic)")
    if type(ctrl) not in (CircularController, TimeSplayController):
        return f"controller {type(ctrl).__name__} has no compiled kernel"
    if not isinstance(ctrl.coupling, AllToAll):
        return "only all-to-all coupling (3.3) is compiled; a graph runs on the NumPy path"
    if ctrl.law not in _LAW_CODES:
        return f"law {ctrl.law!r} has no compiled kernel"
    if np.ndim(model.v0) or _per_run(ctrl.omega0, runs) is None \
            or _per_run(ctrl.gain, runs) is None or np.ndim(model.u_max):
        return "per-vehicle speeds, radii, gains or turn-rate bounds run on the NumPy path"
    if isinstance(ctrl, TimeSplayController) and ctrl._group is not None:
        return "one speed per vehicle runs on the NumPy path"
    return None


@dataclass
class _Packed:
    law: int
    fkind: int
    check: bool
    fp: NDArray
    v0: NDArray
    omega0: NDArray
    gain: NDArray
    c0: NDArray
    informed: NDArray
    ts_omega: NDArray
    ts_xi0: NDArray
    tables: NDArray
    inv_steps: NDArray
    periods: NDArray
    table_of_run: NDArray
    gains: NDArray
    u_max: NDArray


def _pack(models: Sequence, counts: Sequence[int], n: int) -> _Packed:
    """Parameter arrays over runs from models covering ``counts`` runs each."""
    first = models[0]
    law = _LAW_CODES[first.controller.law]
    fkind = _FLOW_CODES[type(first.flow)]
    runs = int(sum(counts))
    fps, v0, om, gain, c0, inf, tso, tsx, gains_l, umax, tor = ([] for _ in range(11))
    tables: list[NDArray] = []
    inv_steps: list[float] = []
    periods: list[float] = []
    table_ids: dict[int, int] = {}
    for model, count in zip(models, counts, strict=True):
        ctrl = model.controller
        if _LAW_CODES.get(ctrl.law) != law or _FLOW_CODES.get(type(model.flow)) != fkind \
                or bool(model.check_flow) != bool(first.check_flow):
            raise ConfigError("batch", "runs of one compiled call share the law, the flow "
                                       "kind and checks.flow_check")
        fps += [model.flow.kernel_params()] * count
        v0 += [float(model.v0)] * count
        om.append(_per_run(ctrl.omega0, count))
        gain.append(_per_run(ctrl.gain, count))
        c0 += [complex(ctrl.center) if ctrl.center is not None else 0j] * count
        inf += [np.zeros(n) if ctrl.informed is None else np.asarray(ctrl.informed, float)
                ] * count
        umax += [float(model.u_max)] * count
        if isinstance(ctrl, TimeSplayController):
            table = ctrl.phase
            key = id(table)
            if key not in table_ids:
                table_ids[key] = len(tables)
                tables.append(table._cells)
                inv_steps.append(1.0 / table._step)
                periods.append(table.period)
            tor += [table_ids[key]] * count
            tso += [ctrl.Omega] * count
            tsx += [ctrl.xi0] * count
            gains_l += [ctrl.phase_gains] * count
        else:
            tor += [0] * count
            tso += [0.0] * count
            tsx += [0.0] * count
            gains_l += [np.zeros(0)] * count
    if not tables:
        tables, inv_steps, periods = [np.zeros((1, 4))], [1.0], [1.0]
    m = max(g.size for g in gains_l)
    gains_arr = np.zeros((runs, m))
    for j, g in enumerate(gains_l):
        if g.size != m:
            raise ConfigError("control.harmonics", "runs of one compiled call share the "
                                                   "number of phase harmonics M")
        gains_arr[j] = g
    grid = {t.shape for t in tables}
    if len(grid) != 1:
        raise ConfigError("batch", "time-phase tables of one compiled call share their grid")
    return _Packed(law, fkind, bool(first.check_flow), np.array(fps, dtype=float),
                   np.array(v0), np.concatenate(om), np.concatenate(gain),
                   np.array(c0, dtype=complex), np.array(inf, dtype=float).reshape(runs, n),
                   np.array(tso), np.array(tsx), np.ascontiguousarray(np.stack(tables)),
                   np.array(inv_steps), np.array(periods), np.array(tor, dtype=np.int64),
                   gains_arr, np.array(umax))


# --------------------------------------------------------------------------- drivers

def _bounds(models: Sequence, counts: Sequence[int], r: NDArray, dt: float,
            factor: float, joint: bool) -> NDArray:
    if joint:
        return np.full(r.shape[0], DivergenceGuard(models[0], r, dt, factor).bound)
    out = np.empty(r.shape[0])
    a = 0
    for model, count in zip(models, counts, strict=True):
        for j in range(a, a + count):
            out[j] = DivergenceGuard(model, r[j:j + 1], dt, factor).bound
        a += count
    return out


def _integrate_packed(models, counts, r, theta, settings, joint):
    """Run the compiled loop; returns (trajectory or None on failure, first failing run)."""
    from .simulation import Trajectory, _length_scale

    runs, n = r.shape
    dt = settings.dt
    n_steps = settings.steps(settings.t_final, "t_final")
    every = settings.steps(settings.sample_dt, "sample_dt")
    n_samples = n_steps // every + 1 + (1 if n_steps % every else 0)
    packed = _pack(models, counts, n)
    doubling = StepDoubling(n_steps, max(_length_scale(m) for m in models),
                            float(models[0].v0))
    dbl_every = doubling.every
    n_dbl = (n_steps - 1) // dbl_every + 1 if dbl_every else 0
    rec_r = np.zeros((n_samples, runs, n), complex)
    rec_theta = np.zeros((n_samples, runs, n))
    rec_nu = np.zeros((n_samples, runs, n))
    rec_u = np.zeros((n_samples, runs, n))
    rec_f = np.zeros((n_samples, runs, n), complex)
    rec_psi = np.zeros((n_samples, runs, n))
    rec_lyap = np.zeros((n_samples, runs, 4))
    peak = np.zeros(runs)
    dbl = np.zeros((n_dbl, runs, 2))
    status = np.zeros((runs, 2), dtype=np.int64)
    bounds = _bounds(models, counts, r, dt, settings.runaway_factor, joint)
    z0 = np.exp(1j * theta)
    p = packed
    _integrate(n_steps, dt, every, dbl_every, bounds, np.ascontiguousarray(r), z0, p.law,
               p.fkind, p.fp, p.check, p.v0, p.omega0, p.gain, p.c0, p.informed, p.ts_omega,
               p.ts_xi0, p.tables, p.inv_steps, p.periods, p.table_of_run, p.gains, p.u_max,
               rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap, peak, dbl, status)
    failed = np.flatnonzero(status[:, 0])
    if failed.size:
        return None, int(failed[np.argmin(status[failed, 1])])
    for q in range(n_dbl):
        doubling.add_max({"r": float(np.max(dbl[q, :, 0])),
                          "theta": float(np.max(dbl[q, :, 1]))})
    time_axis = (np.arange(n_samples) * every) * dt  # step * dt, as the NumPy loop
    time_axis[-1] = n_steps * dt
    names = ["S"]
    if p.law in (1, 3):
        names.append("S_tilde")
    if p.law >= 2:
        names += ["U", "V"]
    index = {"S": 0, "S_tilde": 1, "U": 2, "V": 3}
    lyap = {name: rec_lyap[:, :, index[name]].copy() for name in names}
    traj = Trajectory(
        time=time_axis, r=rec_r, theta=rec_theta, nu=rec_nu, u=rec_u, lyapunov=lyap,
        psi=rec_psi if p.law >= 2 else None, flow=rec_f, peak_turn_rate=peak,
        n_steps=n_steps, rhs_evaluations=4 * n_steps + 8 * doubling.sampled,
        integration_error={"method": "rk4 step doubling", **doubling.summary()},
        path="compiled")
    return traj, -1


def simulate_compiled(model, r0: NDArray, theta0: NDArray, settings):
    """:func:`flowfleet.simulation.simulate` on the compiled loop (RK4, known flow).

    Same arguments and result as ``simulate``; raises :class:`ConfigError` naming
    ``simulation.path`` when the model has no compiled form (:func:`unsupported_reason`).
    A failing run is replayed by the NumPy reference, which raises its error.
    """
    from .simulation import simulate

    r = np.array(r0, dtype=complex, ndmin=2)
    theta = np.array(theta0, dtype=float, ndmin=2)
    reason = unsupported_reason(model, settings, r.shape[0])
    if reason is not None:
        raise ConfigError("simulation.path", f"'compiled' is not available: {reason}; use "
                                             "path = 'auto' or 'numpy'")
    start = time.perf_counter()
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        traj, _ = _integrate_packed([model], [r.shape[0]], r, theta, settings, joint=True)
    if traj is None:  # the reference path raises the run's error with its diagnosis
        traj = simulate(model, r, theta, _numpy_settings(settings))
        traj.path = "numpy (replay of a compiled run that failed its checks)"
        return traj
    traj.wall_time_s = time.perf_counter() - start
    return traj


def _numpy_settings(settings):
    from dataclasses import replace

    return replace(settings, path="numpy")


def simulate_runs(models: Sequence, r0: NDArray, theta0: NDArray, settings):
    """Runs with their own parameters in one compiled call: run j follows ``models[j]``.

    Parameters
    ----------
    models : sequence of VehicleModel
        One per run (length ``n_runs``), sharing the law, the flow kind and the number of
        phase harmonics; gains, radius, flow parameters, u_max, center, informed set may
        differ. Every model must be supported (:func:`unsupported_reason`).
    r0 : ndarray of complex, shape (n_runs, n_vehicles)
    theta0 : ndarray of float, shape (n_runs, n_vehicles)
    settings : SimulationSettings

    Returns
    -------
    Trajectory
        Arrays ``(n_samples, n_runs, n_vehicles)``. Each run has its own runaway box (as
        if it ran alone). A failing run is replayed alone by the NumPy reference, whose
        error (message prefixed with the run's index) is raised.
    """
    from .simulation import simulate

    r = np.array(r0, dtype=complex, ndmin=2)
    theta = np.array(theta0, dtype=float, ndmin=2)
    if len(models) != r.shape[0]:
        raise ConfigError("batch", f"{len(models)} models for {r.shape[0]} runs")
    for j, model in enumerate(models):
        reason = unsupported_reason(model, settings)
        if reason is not None:
            raise ConfigError("simulation.path", f"run {j}: 'compiled' is not available: "
                                                 f"{reason}")
    start = time.perf_counter()
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        traj, bad = _integrate_packed(list(models), [1] * len(models), r, theta, settings,
                                      joint=False)
    if traj is None:
        try:
            simulate(models[bad], r[bad:bad + 1], theta[bad:bad + 1], _numpy_settings(settings))
        except (ConfigError, ArithmeticError, RuntimeError) as exc:
            exc.args = (f"run {bad} of the batch: {exc.args[0]}",) + exc.args[1:] \
                if exc.args else exc.args
            raise
        raise RuntimeError(f"run {bad} failed the compiled loop's checks but not the NumPy "
                           "reference's; rerun with simulation.path = 'numpy'")
    traj.wall_time_s = time.perf_counter() - start
    return traj
