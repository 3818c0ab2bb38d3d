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

Fleets of at least :data:`~flowfleet.compiled_fleet.FLEET_MIN_VEHICLES` vehicles under
the circular laws (3.6), (3.10) in a flow uniform in space run on the one-pass loop of
:mod:`flowfleet.compiled_fleet` instead (same arguments, same guarantees): at large N it
moves about half the memory per stage and is vectorized.

numba's on-disk cache tracks the source file of the cached function only; the loops call
kernels from other files. At import this module hashes those files (and itself, for the
one-pass loop) and, when they changed, deletes the loops' cache entries so that they are
recompiled against them (:func:`clear_cache` does it by hand).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from . import kinematics as _kinematics
from . import trig as _trig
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
from .kinematics import speed_kernel, turn_rate_kernel
from .steperror import StepDoubling
from .trig import atan2_kernel

__all__ = ["unsupported_reason", "simulate_compiled", "simulate_runs", "simulate_groups",
           "clear_cache",
           "KERNEL_MODULES"]

#: Flow classes of the compiled path and their kind codes.
_FLOW_CODES = {UniformFlow: 0, TimeVaryingUniformFlow: 1, RotatingFlow: 2, PeriodicFlow: 3}
#: Law codes: circular (3.6), prescribed center (3.10), time-splay (3.25), (3.31).
_LAW_CODES = {"circular": 0, "prescribed_center": 1, "timesplay": 2, "prescribed_timesplay": 3}

#: Modules whose kernels the loop calls (their changes invalidate the loop's cache).
KERNEL_MODULES = (_laws, _phase, _uniform, _periodic, _kinematics, _trig)

_OK, _DIVERGED, _FLOW = 0, 1, 2


# --------------------------------------------------------------------------- kernels

# Per-run scalar parameters, one row of ``q`` per run:
_Q_V0, _Q_OMEGA0, _Q_GAIN, _Q_TS_OMEGA, _Q_TS_XI0, _Q_UMAX, _Q_INV_STEP, _Q_PERIOD = range(8)
_Q_K1, _Q_K2, _Q_EST_OMEGA, _Q_C0_RE, _Q_C0_IM = range(8, 13)
_NQ = 13

# State rows (complex, two sets per run: the state at t and the step's result): r, z,
# r_hat, f_hat. Work rows of one run, complex ``wc`` and float ``wf``: a stage reads the
# rates of the stage before (_KR..) and overwrites them with its own; _AR.. accumulate
# the RK4 sum; _RS.. hold the stage state between the two passes of a stage (the centers
# and their mean, then the law); _C1, _FL1, _U1, _NU1, _PSI1 what a sample records (stage 1).
_S_R, _S_Z, _S_RH, _S_FH = range(4)
_KR, _KZ, _KRH, _KFH, _AR, _AZ, _ARH, _AFH, _RS, _ZS, _RHS, _FHS = range(12)
_C1, _FL1 = 12, 13
# what pass 1 of a stage computes for pass 2: course direction, center, rate, the flow
# the law uses and its rate (with an observer or a non-uniform flow), observer rates
_E, _CC, _RD, _FU, _FD, _RHD, _FHD = range(14, 21)
_WC_ROWS = 21
_U1, _NU1, _PSI1, _SP = range(4)  # _SP: the speed s of pass 1
_WF_ROWS = 4

#: Bytes per vehicle of one run being integrated (one run per thread at a time): the
#: complex work rows, the phase-gradient harmonics (2) and the three state slots (3 x 4),
#: the float rows, the time-phases and their gradient.
WORK_BYTES_PER_VEHICLE = 16 * (_WC_ROWS + 2 + 12) + 8 * (_WF_ROWS + 2)


@njit(cache=True, error_model="numpy", inline="always")
def _flow(kind, x, y, t, p):
    """Dispatch to the flow kernel of ``kind`` (codes of ``_FLOW_CODES``)."""
    if kind == 0:
        return uniform_flow_kernel(x, y, t, p)
    if kind == 1:
        return time_varying_flow_kernel(x, y, t, p)
    if kind == 2:
        return rotating_flow_kernel(x, y, t, p)
    return periodic_flow_kernel(x, y, t, p)


@njit(cache=True, error_model="numpy", inline="always")
def _kinematics(r, z, rh, fh, f, fx, fy, ft, uniform, est, v0, i_over_omega0, k1, k2,
                est_omega):
    """(2.1) of one vehicle with the flow (f, df/dx, df/dy, df/dt) at r: the rate r_dot,
    the speed s, the course direction e, the center c (3.1), the flow fu and its rate fd
    the law uses (2.10) and the observer's rates (4.2)/(4.16); with an observer the law
    steers with the estimated kinematics (4.1) and centers (4.6)."""
    rd = v0 * z + f
    if est:
        innovation = rh - r
        rhd = v0 * z + fh - k1 * innovation
        fhd = -k2 * innovation
        if est_omega != 0.0:
            fhd = fhd + 1j * est_omega * fh
        vh = v0 * z + fh
        s = speed_kernel(vh)
        e = vh * (1.0 / s)
        return rd, s, e, rh + e * i_over_omega0, fh, fhd, rhd, fhd
    s = speed_kernel(rd)
    e = rd * (1.0 / s)
    fd = ft if uniform else fx * rd.real + fy * rd.imag + ft  # (2.10)
    return rd, s, e, r + e * i_over_omega0, f, fd, 0j, 0j


@njit(cache=True, error_model="numpy")
def _lyapunov(c, r, rh, fh, fl, law, est, q, informed, psi, gains, work, out):
    """S (3.4), S_tilde (3.8), U (3.30), V (3.22) and the observer term of (4.7)/(4.21)
    of one run into ``out`` (5,); with an observer all but U include the observer term."""
    n = c.size
    mean = 0j
    for k in range(n):
        mean += c[k]
    mean = mean * (1.0 / n)
    c0 = complex(q[_Q_C0_RE], q[_Q_C0_IM])
    s_val = 0.0
    s0 = 0.0
    obs = 0.0
    for k in range(n):
        pc = c[k] - mean
        s_val += c[k].real * pc.real + c[k].imag * pc.imag
        d = c[k] - c0
        s0 += informed[k] * (d.real * d.real + d.imag * d.imag)
        if est:
            obs += abs(rh[k] - r[k]) ** 2 + abs(fh[k] - fl[k]) ** 2
    extra = 0.5 * obs if est else 0.0
    out[4] = extra
    out[0] = 0.5 * s_val
    out[1] = out[0] + 0.5 * s0
    if law >= 2:
        out[2] = phase_potential_kernel(psi, gains, work)
        base = out[1] if law == 3 else out[0]
        out[3] = base + abs(q[_Q_PERIOD]) / (2.0 * math.pi) * out[2] + extra
    out[0] += extra
    out[1] += extra


@njit(cache=True, error_model="numpy")
def _record(i, j, xs, si, law, est, q, informed, gains, wc, wf, work, lyap, rec_r,
            rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap, rec_est):
    """Sample i of run j from state slot ``si`` and the stage-1 rows (as
    ``simulation._Recorder.record``)."""
    x = xs[si]
    for k in range(x.shape[1]):
        z = x[_S_Z, k]
        rec_r[j, i, k] = x[_S_R, k]
        rec_theta[j, i, k] = atan2_kernel(z.imag, z.real)
        rec_nu[j, i, k] = wf[_NU1, k]
        rec_u[j, i, k] = wf[_U1, k]
        rec_f[j, i, k] = wc[_FL1, k]
        rec_psi[j, i, k] = wf[_PSI1, k]
        if est:  # r_hat, f_hat, r_measured, z1, z2 of ObserverEstimator.diagnostics
            rec_est[0, j, i, k] = x[_S_RH, k]
            rec_est[1, j, i, k] = x[_S_FH, k]
            rec_est[2, j, i, k] = x[_S_R, k]
            rec_est[3, j, i, k] = x[_S_RH, k] - x[_S_R, k]
            rec_est[4, j, i, k] = x[_S_FH, k] - wc[_FL1, k]
    _lyapunov(wc[_C1], x[_S_R], x[_S_RH], x[_S_FH], wc[_FL1], law, est, q, informed,
              wf[_PSI1], gains, work, lyap)
    for m in range(5):
        rec_lyap[j, i, m] = lyap[m]


@njit(cache=True, error_model="numpy")
def _fail(status, j, code, step):
    status[j, 0] = code
    status[j, 1] = step


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _run(j, n_steps, dt, every, dbl_every, bound, r0, z0, est0, law, fkind, check, est, fp,
         q, informed, cells, gains, rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi,
         rec_lyap, rec_est, peak, dbl, status):
    """Integrate run j by classical RK4 (as ``simulation._rk4_step``) from step 0 to
    n_steps, recording every ``every`` steps and at the end; on a sampled step of the
    step doubling the same step again as two half steps.

    One stage is (2.1) with (2.11) and the law in two passes over the vehicles: the stage
    state from the rates of the stage before, the centers (3.1) and, for the time-splay
    laws, the time-phases (3.19) and the gradient of (3.30); then the steering, its rates
    accumulated into the RK4 sum; the last stage writes the step's result (z
    renormalized; the runaway box and finiteness tested). Stage 0 keeps what a sample
    records. The stage is written out in this loop rather than called: every array a
    numba function receives costs two atomic reference-count operations per call, which
    were a third of the loop's time at N = 5; the kernels called per stage or vehicle
    are inlined (numba ``inline="always"``) for the same reason. The course angles and
    the time-phases are loops of their own: at N = 5 the loop is bound by the latency
    of each vehicle's chain of dependent operations, and short loops let the processor
    overlap the vehicles' chains (one long loop body did not). The loop is compiled
    with FMA contraction (``fastmath={"contract"}`` only: a * b + c in one rounding, no
    reassociation, NaN and infinity kept), which shortens those chains; it moves the
    results from the NumPy reference's by round-off only. The work rows are allocated
    once per run; the state slots swap by index.
    """
    n = r0.shape[1]
    # private copies of the run's parameters: the reference counting of the threads then
    # touches no memory shared with the other threads
    fp = fp.copy()
    q = q.copy()
    informed = informed.copy()
    cells = cells.copy()
    gains = gains.copy()
    wc = np.zeros((_WC_ROWS, n), dtype=np.complex128)
    wf = np.zeros((_WF_ROWS, n))
    psi = np.zeros(n)
    grad = np.zeros(n)
    work = np.zeros((2, max(n, gains.shape[0])), dtype=np.complex128)
    # the state slots: the state at t, the step's result, the two half steps' result
    xs = np.zeros((3, 4, n), np.complex128)
    # int64, not literal constants: numba would also compile the callees for literal 0
    cur, nxt, half = np.int64(0), np.int64(1), np.int64(2)
    for k in range(n):
        xs[cur, _S_R, k] = r0[j, k]
        xs[cur, _S_Z, k] = z0[j, k]
        xs[cur, _S_RH, k] = est0[0, j, k]
        xs[cur, _S_FH, k] = est0[1, j, k]
    lyap = np.zeros(5)
    two_pi = 2.0 * math.pi
    inv_two_pi = 1.0 / two_pi
    v0 = q[_Q_V0]
    omega0 = q[_Q_OMEGA0]
    i_over_omega0 = 1j / omega0  # of (3.1), as the NumPy form
    k1, k2, est_omega = q[_Q_K1], q[_Q_K2], q[_Q_EST_OMEGA]
    ts_omega, ts_xi0, inv_step, period = (q[_Q_TS_OMEGA], q[_Q_TS_XI0], q[_Q_INV_STEP],
                                          q[_Q_PERIOD])
    gain = q[_Q_GAIN]
    c0 = complex(q[_Q_C0_RE], q[_Q_C0_IM])
    u_max = q[_Q_UMAX]
    bounded = not math.isinf(u_max)
    uniform = fkind != 3
    varying = est or not uniform  # the flow the law uses differs between vehicles
    rhd = fhd = 0j
    i = np.int64(0)
    top = 0.0
    st = 0
    # step n_steps is only its first stage: the right-hand side at the end, recorded
    for step in range(n_steps + 1):
        last = step == n_steps
        t = step * dt
        doubling = not last and dbl_every > 0 and step % dbl_every == 0
        for sub in range(3 if doubling else 1):
            if sub == 0:
                si, di, t0, hstep = cur, nxt, t, dt
            elif sub == 1:
                si, di, t0, hstep = cur, half, t, 0.5 * dt
            else:
                si, di, t0, hstep = half, half, t + 0.5 * dt, 0.5 * dt
            guard = sub == 0
            for stage in range(1 if last else 4):
                h = 0.0 if stage == 0 else (hstep if stage == 3 else 0.5 * hstep)
                first = stage == 0
                tt = t0 + h
                f, fx, fy, ft = _flow(fkind, 0.0, 0.0, tt, fp)  # uniform: once per stage
                # Omega t + xi0 of (3.19) reduced once per stage (to round-off of
                # Omega t, without a call to fmod), so gamma' below lies in (-3 pi, pi]
                # (to round-off), where the time-phase's reduction calls no fmod either
                shift = 0.0
                if law >= 2:
                    turns = ts_omega * tt + ts_xi0
                    shift = turns - math.floor(turns * inv_two_pi) * two_pi
                csum = 0j
                for k in range(n):  # pass 1: stage state, centers, time-phases
                    if first:
                        r, z = xs[si, _S_R, k], xs[si, _S_Z, k]
                        rh, fh = xs[si, _S_RH, k], xs[si, _S_FH, k]
                    else:
                        r = xs[si, _S_R, k] + h * wc[_KR, k]
                        z = xs[si, _S_Z, k] + h * wc[_KZ, k]
                        wc[_RS, k] = r
                        wc[_ZS, k] = z
                        rh = fh = 0j
                        if est:
                            rh = xs[si, _S_RH, k] + h * wc[_KRH, k]
                            fh = xs[si, _S_FH, k] + h * wc[_KFH, k]
                            wc[_RHS, k] = rh
                            wc[_FHS, k] = fh
                    if not uniform:
                        f, fx, fy, ft = _flow(fkind, r.real, r.imag, tt, fp)
                    if check and not (f.real * f.real + f.imag * f.imag < v0 * v0):
                        st = 2
                    rd, s, e, c, fu, fd, rhd, fhd = _kinematics(r, z, rh, fh, f, fx, fy, ft,
                                                                uniform, est, v0,
                                                                i_over_omega0, k1, k2,
                                                                est_omega)
                    wc[_E, k] = e
                    wc[_CC, k] = c
                    wc[_RD, k] = rd
                    wf[_SP, k] = s
                    if varying:
                        wc[_FU, k] = fu
                        wc[_FD, k] = fd
                    if est:
                        wc[_RHD, k] = rhd
                        wc[_FHD, k] = fhd
                    csum += c
                    if first:
                        wc[_C1, k] = c
                        wc[_FL1, k] = f
                if law >= 2:  # the time-phases (3.19), in loops of their own (below)
                    for k in range(n):
                        e = wc[_E, k]
                        psi[k] = atan2_kernel(e.imag, e.real) - shift
                    for k in range(n):
                        psi[k] = time_phase_kernel(psi[k], cells, inv_step, period)
                if st:  # |f| >= v0, or a state that ran away before it
                    for k in range(n):
                        r = xs[si, _S_R, k] if first else wc[_RS, k]
                        if not (math.isfinite(r.real) and math.isfinite(r.imag)):
                            st = 1
                    break
                mean = csum * (1.0 / n)
                if law >= 2:
                    phase_gradient_kernel(psi, gains, grad, work)
                sixth = h / 6.0
                for k in range(n):  # pass 2: the law, the turn rate, the RK4 sum
                    z = xs[si, _S_Z, k] if first else wc[_ZS, k]
                    e, c, rd, s = wc[_E, k], wc[_CC, k], wc[_RD, k], wf[_SP, k]
                    if varying:
                        fu, fd = wc[_FU, k], wc[_FD, k]
                    else:
                        fu, fd = f, ft
                    if est:
                        rhd, fhd = wc[_RHD, k], wc[_FHD, k]
                    pc = c - mean
                    if law == 0:
                        steer = circular_steering_kernel(s, e, pc, omega0, gain)
                    elif law == 1:
                        steer = prescribed_center_steering_kernel(s, e, pc, c, c0, informed[k],
                                                                  omega0, gain)
                    elif law == 2:
                        steer = timesplay_steering_kernel(s, e, pc, grad[k], omega0, ts_omega,
                                                          gain)
                    else:
                        steer = prescribed_timesplay_steering_kernel(
                            s, e, pc, c, c0, informed[k], grad[k], omega0, ts_omega, gain)
                    uk = turn_rate_kernel(steer, e, s, fu, fd)
                    w = min(max(uk, -u_max), u_max) if bounded else uk  # (2.2)
                    kz = 1j * w * z
                    if first:
                        wf[_U1, k] = uk
                        wf[_NU1, k] = steer
                        wf[_PSI1, k] = psi[k]
                        wc[_AR, k] = rd
                        wc[_AZ, k] = kz
                        if est:
                            wc[_ARH, k] = rhd
                            wc[_AFH, k] = fhd
                    elif stage == 2:  # ((k2 + k3) * 2 + k1) of the NumPy form
                        wc[_AR, k] = (wc[_KR, k] + rd) * 2.0 + wc[_AR, k]
                        wc[_AZ, k] = (wc[_KZ, k] + kz) * 2.0 + wc[_AZ, k]
                        if est:
                            wc[_ARH, k] = (wc[_KRH, k] + rhd) * 2.0 + wc[_ARH, k]
                            wc[_AFH, k] = (wc[_KFH, k] + fhd) * 2.0 + wc[_AFH, k]
                    elif stage == 3:  # (... + k4) * dt/6: the step's result
                        rn = xs[si, _S_R, k] + (wc[_AR, k] + rd) * sixth
                        zn = xs[si, _S_Z, k] + (wc[_AZ, k] + kz) * sixth
                        zn = zn * (1.0 / speed_kernel(zn))
                        xs[di, _S_R, k] = rn
                        xs[di, _S_Z, k] = zn
                        if est:
                            xs[di, _S_RH, k] = xs[si, _S_RH, k] + (wc[_ARH, k] + rhd) * sixth
                            xs[di, _S_FH, k] = xs[si, _S_FH, k] + (wc[_AFH, k] + fhd) * sixth
                        if guard:
                            if not (rn.real <= bound and rn.real >= -bound
                                    and rn.imag <= bound and rn.imag >= -bound
                                    and math.isfinite(zn.real) and math.isfinite(zn.imag)):
                                st = 1
                            if est:
                                a, b = xs[di, _S_RH, k], xs[di, _S_FH, k]
                                if not (math.isfinite(a.real) and math.isfinite(a.imag)
                                        and math.isfinite(b.real) and math.isfinite(b.imag)):
                                    st = 1
                    wc[_KR, k] = rd
                    wc[_KZ, k] = kz
                    if est:
                        wc[_KRH, k] = rhd
                        wc[_KFH, k] = fhd
                if st:
                    break
            if st:
                break
            if sub == 0:
                if last or step % every == 0:  # stage 1 of the step holds the sample at t
                    _record(i, j, xs, cur, law, est, q, informed, gains, wc, wf, work, lyap,
                            rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap,
                            rec_est)
                    i += 1
                if last:
                    break
                for k in range(n):
                    a = abs(wf[_U1, k])
                    if not a <= top:
                        top = a if math.isfinite(a) else math.inf
                if not math.isfinite(top):
                    st = 1
                    break
        if st:  # a failed check (the NumPy reference replays the run and explains it)
            _fail(status, j, st, step)
            return
        if last:
            break
        if doubling:
            row = step // dbl_every
            for m in range(4 if est else 2):
                top_m = dbl[row, j, m]
                for k in range(n):
                    top_m = max(top_m, abs(xs[nxt, m, k] - xs[half, m, k]))
                dbl[row, j, m] = top_m
        cur, nxt = nxt, cur
    peak[j] = top


@njit(cache=True, parallel=True, error_model="numpy")
def _integrate(n_steps, dt, every, dbl_every, bounds, r0, z0, est0, law, fkind, check, est,
               fp, q, informed, tables, table_of_run, gains, rec_r, rec_theta, rec_nu, rec_u,
               rec_f, rec_psi, rec_lyap, rec_est, peak, dbl, status):
    """All runs, in parallel threads over the run axis (runs are independent)."""
    for j in prange(r0.shape[0]):
        # the prange index is unsigned: as int64 the run's loop is the serial one's
        # (otherwise numba compiles it, and everything it calls, a second time)
        _run(np.int64(j), n_steps, dt, every, dbl_every, bounds[j], r0, z0, est0, law, fkind,
             check, est, fp[j], q[j], informed[j], tables[table_of_run[j]], gains[j], rec_r,
             rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap, rec_est, peak, dbl, status)


@njit(cache=True, error_model="numpy")
def _integrate_serial(n_steps, dt, every, dbl_every, bounds, r0, z0, est0, law, fkind, check,
                      est, fp, q, informed, tables, table_of_run, gains, rec_r, rec_theta,
                      rec_nu, rec_u, rec_f, rec_psi, rec_lyap, rec_est, peak, dbl, status):
    """All runs in this thread: a single run pays no thread start-up and leaves no worker
    thread spinning on the other cores after it."""
    for j in range(r0.shape[0]):
        _run(j, n_steps, dt, every, dbl_every, bounds[j], r0, z0, est0, law, fkind, check,
             est, fp[j], q[j], informed[j], tables[table_of_run[j]], gains[j], rec_r,
             rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap, rec_est, peak, dbl, status)


# --------------------------------------------------------------------------- cache

def _kernel_stamp() -> str:
    """Hash of the kernel modules and of this one (whose kernels the one-pass loop of
    :mod:`flowfleet.compiled_fleet` calls)."""
    digest = hashlib.sha256()
    for path in [Path(module.__file__) for module in KERNEL_MODULES] + [Path(__file__)]:
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _cache_dir() -> Path | None:
    try:
        return Path(_integrate._cache._cache_path)  # numba's locator (private API)
    except AttributeError:
        return None


def clear_cache() -> int:
    """Delete the compiled loops' cache files (this module's and those of
    :mod:`flowfleet.compiled_fleet`); returns how many were removed."""
    folder = _cache_dir()
    if folder is None or not folder.is_dir():
        return 0
    removed = 0
    for path in [*folder.glob("compiled.*.nb[ic]"), *folder.glob("compiled_fleet.*.nb[ic]")]:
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
    if model.estimator is not None and _observer(model) is None:
        return ("of the estimators only the noise-free observers (4.2), (4.16) are "
                "compiled; this one runs on the NumPy path")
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
    est: bool
    fp: NDArray  # (runs, P) flow parameters
    q: NDArray  # (runs, _NQ) scalar parameters
    informed: NDArray  # (runs, N)
    tables: NDArray  # (n_tables, n_grid, 4) time-phase tables
    table_of_run: NDArray  # (runs,)
    gains: NDArray  # (runs, M) phase gains


def _observer(model):
    """The noise-free ObserverEstimator of the model, or None."""
    from .estimation.estimators import ObserverEstimator

    est = model.estimator
    return est if type(est) is ObserverEstimator and est.noise is None else None


def _pack(models: Sequence, counts: Sequence[int], n: int) -> _Packed:
    """Parameter arrays over runs from models covering ``counts`` runs each."""
    first = models[0]
    law = _LAW_CODES[first.controller.law]
    fkind = _FLOW_CODES[type(first.flow)]
    est = first.estimator is not None
    runs = int(sum(counts))
    q = np.zeros((runs, _NQ))
    fps, inf, gains_l, tor = [], [], [], []
    tables: list[NDArray] = []
    table_ids: dict[int, int] = {}
    a = 0
    for model, count in zip(models, counts, strict=True):
        ctrl = model.controller
        if _LAW_CODES.get(ctrl.law) != law or _FLOW_CODES.get(type(model.flow)) != fkind \
                or bool(model.check_flow) != bool(first.check_flow) \
                or (model.estimator is not None) != est:
            raise ConfigError("batch", "runs of one compiled call share the law, the flow "
                                       "kind, the estimator kind and checks.flow_check")
        rows = slice(a, a + count)
        a += count
        fps += [model.flow.kernel_params()] * count
        q[rows, _Q_V0] = float(model.v0)
        q[rows, _Q_OMEGA0] = _per_run(ctrl.omega0, count)
        q[rows, _Q_GAIN] = _per_run(ctrl.gain, count)
        q[rows, _Q_UMAX] = float(model.u_max)
        if ctrl.center is not None:
            q[rows, _Q_C0_RE] = complex(ctrl.center).real
            q[rows, _Q_C0_IM] = complex(ctrl.center).imag
        inf += [np.zeros(n) if ctrl.informed is None else np.asarray(ctrl.informed, float)
                ] * count
        observer = model.estimator
        if observer is not None:
            q[rows, _Q_K1] = observer.K1
            q[rows, _Q_K2] = observer.K2
            q[rows, _Q_EST_OMEGA] = observer.Omega
        if isinstance(ctrl, TimeSplayController):
            table = ctrl.phase
            if id(table) not in table_ids:
                table_ids[id(table)] = len(tables)
                tables.append(table._cells)
            tor += [table_ids[id(table)]] * count
            q[rows, _Q_TS_OMEGA] = ctrl.Omega
            q[rows, _Q_TS_XI0] = ctrl.xi0
            q[rows, _Q_INV_STEP] = 1.0 / table._step
            q[rows, _Q_PERIOD] = table.period
            gains_l += [ctrl.phase_gains] * count
        else:
            tor += [0] * count
            q[rows, _Q_INV_STEP] = q[rows, _Q_PERIOD] = 1.0
            gains_l += [np.zeros(0)] * count
    if not tables:
        tables = [np.zeros((1, 4))]
    m = max(g.size for g in gains_l)
    if any(g.size != m for g in gains_l):
        raise ConfigError("control.harmonics", "runs of one compiled call share the number "
                                               "of phase harmonics M")
    if len({t.shape for t in tables}) != 1:
        raise ConfigError("batch", "time-phase tables of one compiled call share their grid")
    return _Packed(law, fkind, bool(first.check_flow), est, np.array(fps, dtype=float), q,
                   np.array(inf, dtype=float).reshape(runs, n),
                   np.ascontiguousarray(np.stack(tables)), np.array(tor, dtype=np.int64),
                   np.array(gains_l, dtype=float).reshape(runs, m))


# --------------------------------------------------------------------------- drivers

def _bounds(models: Sequence, counts: Sequence[int], r: NDArray, dt: float,
            factor: float) -> NDArray:
    """The runaway box of each run: that of its group of runs (one model), as
    :class:`~flowfleet.divergence.DivergenceGuard` draws it for the group run alone."""
    out = np.empty(r.shape[0])
    a = 0
    for model, count in zip(models, counts, strict=True):
        out[a:a + count] = DivergenceGuard(model, r[a:a + count], dt, factor).bound
        a += count
    return out


def _integrate_packed(models, counts, r, theta, settings):
    """Run the compiled loop over groups of runs (``counts[g]`` runs follow ``models[g]``).

    Returns (one trajectory per group, or None on a failure; the first failing run)."""
    from .compiled_fleet import fleet_loop_applies, integrate_fleet, integrate_fleet_serial
    from .simulation import Trajectory, _length_scale

    runs, n = r.shape
    dt = settings.dt
    n_steps = settings.steps(settings.t_final, "t_final")
    every = settings.steps(settings.sample_dt, "sample_dt")
    n_samples = n_steps // every + 1 + (1 if n_steps % every else 0)
    start = time.perf_counter()
    p = _pack(models, counts, n)
    dbl_every = StepDoubling(n_steps, 1.0, 1.0).every
    n_dbl = (n_steps - 1) // dbl_every + 1 if dbl_every else 0
    # recorded as (run, sample, vehicle): a run writes its samples contiguously (a
    # (sample, run, vehicle) layout put every sample of a run on another page); the
    # trajectories get (sample, run, vehicle) views
    shape = (runs, n_samples, n)
    rec_r, rec_f = np.zeros(shape, complex), np.zeros(shape, complex)
    rec_theta, rec_nu, rec_u, rec_psi = (np.zeros(shape) for _ in range(4))
    rec_lyap = np.zeros((runs, n_samples, 5))
    rec_est = np.zeros((5,) + shape if p.est else (5, 1, 1, 1), complex)
    peak = np.zeros(runs)
    dbl = np.zeros((n_dbl, runs, 4))
    status = np.zeros((runs, 2), dtype=np.int64)
    bounds = _bounds(models, counts, r, dt, settings.runaway_factor)
    z0 = np.exp(1j * theta)
    est0 = np.zeros((2, runs, n), complex)
    if p.est:  # ObserverEstimator.initial_state without noise: r_hat = r, f_hat = f_hat(0)
        est0[0] = r
        a = 0
        for model, count in zip(models, counts, strict=True):
            est0[1, a:a + count] = model.estimator.initial_flow
            a += count
    threads = runs > 1 and numba.get_num_threads() > 1
    if fleet_loop_applies(p.law, p.fkind, p.est, n):  # one pass per stage
        loop = integrate_fleet if threads else integrate_fleet_serial
        loop(n_steps, dt, every, dbl_every, bounds, np.ascontiguousarray(r), z0, p.law,
             p.fkind, p.check, p.fp, p.q, p.informed, rec_r, rec_theta, rec_nu, rec_u, rec_f,
             rec_psi, rec_lyap, peak, dbl, status)
    else:
        loop = _integrate if threads else _integrate_serial
        loop(n_steps, dt, every, dbl_every, bounds, np.ascontiguousarray(r), z0, est0,
             p.law, p.fkind, p.check, p.est, p.fp, p.q, p.informed, p.tables,
             p.table_of_run, p.gains, rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi,
             rec_lyap, rec_est, peak, dbl, status)
    failed = np.flatnonzero(status[:, 0])
    if failed.size:
        return None, int(failed[np.argmin(status[failed, 1])])
    rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi, rec_lyap = (
        a.transpose(1, 0, 2) for a in (rec_r, rec_theta, rec_nu, rec_u, rec_f, rec_psi,
                                       rec_lyap))
    rec_est = rec_est.transpose(0, 2, 1, 3)
    wall = time.perf_counter() - start
    keys = ("r", "theta", "r_hat", "f_hat") if p.est else ("r", "theta")
    time_axis = (np.arange(n_samples) * every) * dt  # step * dt, as the NumPy loop
    time_axis[-1] = n_steps * dt
    names = ["S"]
    if p.law in (1, 3):
        names.append("S_tilde")
    if p.law >= 2:
        names += ["U", "V"]
    index = {"S": 0, "S_tilde": 1, "U": 2, "V": 3}
    suffix = "_hat" if p.est else ""
    out = []
    a = 0
    for model, count in zip(models, counts, strict=True):
        g = slice(a, a + count)
        a += count
        doubling = StepDoubling(n_steps, _length_scale(model), float(model.v0),
                                getattr(model.estimator, "state_units", None))
        if n_dbl:
            doubling.add_max_rows({key: dbl[:, g, c] for c, key in enumerate(keys)})
        estimator = {}
        if p.est:
            estimator = {name: rec_est[q, :, g] for q, name in
                         enumerate(("r_hat", "f_hat", "r_measured", "z1", "z2"))}
        out.append(Trajectory(
            time=time_axis.copy(), r=rec_r[:, g], theta=rec_theta[:, g], nu=rec_nu[:, g],
            u=rec_u[:, g],
            lyapunov={name + suffix: rec_lyap[:, g, index[name]] for name in names},
            psi=rec_psi[:, g] if p.law >= 2 else None, flow=rec_f[:, g],
            estimator=estimator, peak_turn_rate=peak[g], n_steps=n_steps,
            rhs_evaluations=4 * n_steps + 8 * doubling.sampled,
            integration_error={"method": "rk4 step doubling", **doubling.summary()},
            wall_time_s=wall * count / runs, path="compiled"))
    return out, -1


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
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        trajs, _ = _integrate_packed([model], [r.shape[0]], r, theta, settings)
    if trajs is None:  # the reference path raises the run's error with its diagnosis
        traj = simulate(model, r, theta, _numpy_settings(settings))
        traj.path = "numpy (replay of a compiled run that failed its checks)"
        return traj
    return trajs[0]


def _numpy_settings(settings):
    from dataclasses import replace

    return replace(settings, path="numpy")


def simulate_groups(models: Sequence, counts: Sequence[int], r0: NDArray, theta0: NDArray,
                    settings) -> list | None:
    """Groups of runs with their own parameters in one compiled call.

    Group g is ``counts[g]`` consecutive runs of ``models[g]`` (e.g. the replicates of one
    parameter point); its trajectory equals ``simulate(models[g], ...)`` of those runs
    alone (same runaway box, same step-doubling estimate). Returns one
    :class:`~flowfleet.simulation.Trajectory` per group, or None when a model has no
    compiled form, the groups cannot share one call (law, flow kind, estimator, number
    of phase harmonics differ) or a run fails a check: the caller then runs the groups
    one by one, which raises the failing run's error.
    """
    r = np.array(r0, dtype=complex, ndmin=2)
    theta = np.array(theta0, dtype=float, ndmin=2)
    if settings.path == "numpy" or sum(counts) != r.shape[0]:
        return None
    if any(unsupported_reason(m, settings, c) is not None
           for m, c in zip(models, counts, strict=True)):
        return None
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            trajs, _ = _integrate_packed(list(models), list(counts), r, theta, settings)
    except ConfigError:  # groups that cannot share a call
        return None
    return trajs


def simulate_runs(models: Sequence, r0: NDArray, theta0: NDArray, settings):
    """Runs with their own parameters in one compiled call: run j follows ``models[j]``.

    Parameters
    ----------
    models : sequence of VehicleModel
        One per run (length ``n_runs``), sharing the law, the flow kind, the estimator
        kind and the number of phase harmonics; gains, radius, flow parameters, u_max,
        center, informed set, observer gains may differ. Every model must be supported
        (:func:`unsupported_reason`).
    r0 : ndarray of complex, shape (n_runs, n_vehicles)
    theta0 : ndarray of float, shape (n_runs, n_vehicles)
    settings : SimulationSettings

    Returns
    -------
    Trajectory
        Arrays ``(n_samples, n_runs, n_vehicles)``; each run has its own runaway box and
        step-doubling estimate (as if it ran alone). A failing run is replayed alone by the
        NumPy reference, whose error (message prefixed with the run's index) is raised.
    """
    from .simulation import Trajectory, simulate

    r = np.array(r0, dtype=complex, ndmin=2)
    theta = np.array(theta0, dtype=float, ndmin=2)
    if len(models) != r.shape[0]:
        raise ConfigError("batch", f"{len(models)} models for {r.shape[0]} runs")
    for j, model in enumerate(models):
        reason = unsupported_reason(model, settings)
        if reason is not None:
            raise ConfigError("simulation.path", f"run {j}: 'compiled' is not available: "
                                                 f"{reason}")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        trajs, bad = _integrate_packed(list(models), [1] * len(models), r, theta, settings)
    if trajs is None:
        try:
            simulate(models[bad], r[bad:bad + 1], theta[bad:bad + 1], _numpy_settings(settings))
        except (ConfigError, ArithmeticError, RuntimeError) as exc:
            exc.args = (f"run {bad} of the batch: {exc.args[0]}",) + exc.args[1:] \
                if exc.args else exc.args
            raise
        raise RuntimeError(f"run {bad} failed the compiled loop's checks but not the NumPy "
                           "reference's; rerun with simulation.path = 'numpy'")
    first = trajs[0]
    cat = np.concatenate
    errors = [t.integration_error for t in trajs]
    per_run = [e["per_run"][0] if e.get("per_run") else None for e in errors]
    merged = dict(errors[0])
    merged["per_run"] = None if per_run[0] is None else per_run
    merged["estimate"] = None if per_run[0] is None else max(per_run)
    return Trajectory(
        time=first.time, r=cat([t.r for t in trajs], axis=1),
        theta=cat([t.theta for t in trajs], axis=1), nu=cat([t.nu for t in trajs], axis=1),
        u=cat([t.u for t in trajs], axis=1),
        lyapunov={k: cat([t.lyapunov[k] for t in trajs], axis=1) for k in first.lyapunov},
        psi=None if first.psi is None else cat([t.psi for t in trajs], axis=1),
        flow=cat([t.flow for t in trajs], axis=1),
        estimator={k: cat([t.estimator[k] for t in trajs], axis=1) for k in first.estimator},
        peak_turn_rate=cat([t.peak_turn_rate for t in trajs]), n_steps=first.n_steps,
        rhs_evaluations=first.rhs_evaluations, integration_error=merged,
        wall_time_s=sum(t.wall_time_s for t in trajs), path="compiled")
