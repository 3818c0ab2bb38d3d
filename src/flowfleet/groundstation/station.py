"""The discrete-time ground-station loop of ch. 7 (Figs. 7.2-7.4), against any plant.

At each tick the ground station takes the newest telemetry of every vehicle that the
link delivered (position, course, ground speed, airspeed, bank, turn rate, the
autopilot's wind estimate, time stamp), computes the inertial steering nu with a ch. 3
law (:mod:`flowfleet.laws`, unchanged, acting on arrays of shape ``(runs, N)``),
turns it into a heading rate u with (2.11) and the wind, into a bank with (7.7), adds
the PID correction (7.8) and sends phi_C (7.9), clipped to the bank limit::

    for t in ticks:
        plant.advance(t)
        link.send(plant.telemetry(), t)          # drops, delays, stale stamps happen here
        seen = link.receive(t)
        bank = station.tick(t, seen)             # (3.6)/(3.10)/(3.25)/(3.31), (2.11), (7.7)-(7.9)
        link.uplink(bank, t); plant.command_bank(link.deliver_commands(t))

The wind the station uses is the known field, the autopilot's estimate (§7.2), or a
per-vehicle ch. 4 observer (4.2)/(4.16) fed with the packets. Data older than
``stale_after`` is stale: the station then holds the last command or levels the wings;
after ``loiter_after`` it hands the vehicle to the autopilot's loiter, and takes it back
(with a fresh PID) when data returns. With ``compensation = "predict"`` each vehicle's
state is propagated by the ch. 2 model from the packet's stamp to the time its command
takes effect (age + uplink delay + half a tick + the bank lag), a delay-compensated
discrete-time form of the laws (beyond the dissertation; ch. 8 lists delays as open), and
the PID acts on the error of (7.6) at the measurement instant, which the delay cannot
excite.

The same code runs against every :class:`~flowfleet.groundstation.plants.base.Plant`. Vehicles of
all
runs of a batch are one flat plant of ``runs * N`` vehicles; the station reshapes.

A :class:`~flowfleet.engines.divergence.LoopGuard` passed to :func:`run_loop` tests, at every
tick, what the station computed for the vehicles it commands (wind, nu, u, banks,
observer states) before any command is sent, and at every recorded sample the plant's
true state (finite, no vehicle run away; the plants test their own states every step);
a failure stops the run with a :class:`~flowfleet.core.errors.DivergenceError` naming the
time, run, vehicle and quantity.
A plant's own :class:`~flowfleet.core.errors.DivergenceError` or
:class:`~flowfleet.core.errors.VehicleLostError` about an aircraft (its failure's
:attr:`~flowfleet.core.errors.RunFailure.aircraft`) is re-raised with the run and vehicle
that aircraft is.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flowfleet.aircraft.bank import bank_from_turn_rate
from flowfleet.aircraft.pid import PIDGains, TurnRatePID
from flowfleet.core.errors import (
    ConfigError,
    DivergenceError,
    RunError,
    RunFailure,
    VehicleLostError,
)
from flowfleet.engines import rk4
from flowfleet.engines.divergence import LoopGuard
from flowfleet.groundstation.link import Reception, TelemetryLink
from flowfleet.groundstation.plants.base import GRAVITY, Plant, Telemetry
from flowfleet.laws import Controller, TimeSplayController
from flowfleet.laws.phase import equal_period_curvatures
from flowfleet.models.flows import Flow, RotatingFlow
from flowfleet.models.kinematics import flow_relative_turn_rate

__all__ = ["ObserverSettings", "LoopConfig", "GroundStation", "LoopRecord", "run_loop",
           "WIND_SOURCES", "STALE_POLICIES", "COMPENSATIONS", "PHASE_AT", "SPLAY_RADII"]

WIND_SOURCES = ("known", "autopilot", "observer")
#: Longest RK4 substep (s) of the per-vehicle observer between two packets.
OBSERVER_SUBSTEP = 0.1
STALE_POLICIES = ("hold", "level")
COMPENSATIONS = ("none", "predict")
PHASE_AT = ("tick", "packet")
SPLAY_RADII = ("prescribed", "equal_periods")


@dataclass(frozen=True)
class ObserverSettings:
    """Gains of the ch. 4 flow observer run per vehicle in the loop, (4.2) or (4.16).

    ``K1``, ``K2`` (1/s, 1/s^2); ``Omega`` the known rotation rate of the wind (rad/s, 0
    for (4.2)); ``initial_flow`` f_hat(0) (m/s).
    """

    K1: float
    K2: float
    Omega: float = 0.0
    initial_flow: complex = 0j


@dataclass(frozen=True)
class LoopConfig:
    """The ground station's settings (SI units; angles in radians).

    Attributes
    ----------
    rate : float
        Ticks per second (Hz).
    wind : {"known", "autopilot", "observer"}
        The wind in (2.11): the scenario's field, the autopilot's estimate, or a ch. 4
        observer per vehicle (``observer``).
    pid : PIDGains
        (7.8) gains and smoothing.
    bank_max : float
        Bank limit of the commands (rad).
    anti_windup : bool
        Stop integrating (7.8) while the command is saturated by the error's sign.
    stamp_tolerance : float
        See :class:`~flowfleet.aircraft.pid.TurnRatePID` (s).
    stale_after, loiter_after : float
        Age of the newest packet (s) after which a vehicle's data is stale, and after
        which the vehicle is handed to its autopilot's loiter (``inf``: never).
    on_stale : {"hold", "level"}
        Keep the last command while stale, or command wings level.
    loiter_mode : str
        Mode passed to :meth:`Plant.release`.
    compensation : {"none", "predict"}
        Predict each vehicle's state to when its command takes effect.
    uplink_delay : float
        The uplink delay the predictor assumes (s).
    bank_lag : float
        The lag between a bank command and the turn it makes that the predictor assumes
        (s; the time constant of a first-order bank response).
    retabulate : float
        Seconds between recomputations of the time-phase tables from the measured
        airspeeds and wind (§7.2); 0 keeps the nominal tables.
    phase_at : {"tick", "packet"}
        Time-splay: compare the vehicles' time-phases (3.19) at the tick, each advanced
        by its report's age on its reference circle (2 pi age / T_k), or at their
        packets' own (different) times, as the reports come.
    splay_radii : {"prescribed", "equal_periods"}
        Time-splay with different airspeeds: every vehicle on the prescribed circle, or
        each on the radius that gives it the fastest one's period (3.20)
        (:func:`~flowfleet.laws.phase.equal_period_curvatures`; recomputed with the
        tables).
    """

    rate: float = 3.0
    wind: str = "autopilot"
    observer: ObserverSettings | None = None
    pid: PIDGains = field(default_factory=PIDGains)
    bank_max: float = math.radians(30.0)
    anti_windup: bool = True
    stamp_tolerance: float = 1.0
    stale_after: float = 1.0
    loiter_after: float = 5.0
    on_stale: str = "hold"
    loiter_mode: str = "loiter"
    compensation: str = "none"
    uplink_delay: float = 0.0
    bank_lag: float = 0.5
    retabulate: float = 10.0
    phase_at: str = "tick"
    splay_radii: str = "prescribed"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ConfigError("loop.rate", f"ground-station rate must be > 0 Hz, got {self.rate}")
        if self.wind not in WIND_SOURCES:
            raise ConfigError("loop.wind", f"unknown wind source {self.wind!r}; admissible: "
                                           f"{list(WIND_SOURCES)}")
        if self.wind == "observer" and self.observer is None:
            raise ConfigError("loop.observer", "wind = 'observer' needs the observer gains "
                                               "{K2 = ...} (K1 = 2 sqrt(K2), Lemma 4)")
        if not 0 < self.bank_max < math.pi / 2:
            raise ConfigError("loop.bank_max", f"must lie in (0, 90) deg, got "
                                                   f"{math.degrees(self.bank_max):g}")
        if self.on_stale not in STALE_POLICIES:
            raise ConfigError("loop.on_stale", f"must be one of {list(STALE_POLICIES)}, got "
                                               f"{self.on_stale!r}")
        if self.compensation not in COMPENSATIONS:
            raise ConfigError("loop.compensation", f"must be one of {list(COMPENSATIONS)}, "
                                                   f"got {self.compensation!r}")
        if not self.stale_after > 0:
            raise ConfigError("loop.stale_after", f"must be > 0 s, got {self.stale_after}")
        if not self.loiter_after >= self.stale_after:
            raise ConfigError("loop.loiter_after", f"must be >= loop.stale_after = "
                                                   f"{self.stale_after} s, got {self.loiter_after}")
        if self.phase_at not in PHASE_AT:
            raise ConfigError("loop.phase_at", f"must be one of {list(PHASE_AT)}, got "
                                               f"{self.phase_at!r}")
        if self.splay_radii not in SPLAY_RADII:
            raise ConfigError("loop.splay_radii", f"must be one of {list(SPLAY_RADII)}, got "
                                                  f"{self.splay_radii!r}")
        for name in ("stamp_tolerance", "uplink_delay", "bank_lag", "retabulate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"loop.{name}", f"must be a finite number >= 0, got {value}")

    @property
    def period(self) -> float:
        """Seconds between ticks."""
        return 1.0 / self.rate


@dataclass
class TickOutput:
    """What one tick decided, per vehicle (flat arrays)."""

    command: NDArray[np.float64]      # bank sent (rad), NaN: nothing sent
    release: NDArray[np.bool_]        # hand to the autopilot's loiter now


def _predict(r, theta, va, f, u, tau):
    """The ch. 2 model (7.1), (7.6) run ahead by tau with constant heading rate u and wind.

    ``theta(tau) = theta + u tau``; ``r(tau) = r + f tau + va (e^{i theta(tau)} -
    e^{i theta}) / (i u)`` (-> ``va e^{i theta} tau`` as u -> 0).
    """
    dth = u * tau
    small = np.abs(dth) < 1e-6
    safe_u = np.where(small, 1.0, u)
    arc = np.where(small, tau * (1 + 0.5j * dth),
                   (np.exp(1j * dth) - 1.0) / (1j * safe_u))
    r_new = r + f * tau + va * np.exp(1j * theta) * arc
    return r_new, theta + dth


class _Observer:
    """Per-vehicle flow observer (4.2)/(4.16), integrated between packets.

    Between two packets the measured position and the air velocity v e^{i theta} are
    interpolated linearly in time, and (4.2) is integrated with RK4 over the interval.
    """

    def __init__(self, n: int, settings: ObserverSettings) -> None:
        self.s = settings
        self.r_hat = np.full(n, np.nan, dtype=complex)
        self.f_hat = np.full(n, complex(settings.initial_flow))
        self._t = np.full(n, np.nan)
        self._r = np.full(n, np.nan, dtype=complex)
        self._w = np.full(n, np.nan, dtype=complex)

    def update(self, fresh, t_meas, r_meas, air_velocity):
        s = self.s
        first = fresh & ~np.isfinite(self._t)
        self.r_hat = np.where(first, r_meas, self.r_hat)
        go = fresh & np.isfinite(self._t)
        if go.any():
            span = np.where(go, t_meas - self._t, 0.0)
            span = np.where(np.isfinite(span) & (span > 0), span, 0.0)
            n_sub = int(min(200, max(1, math.ceil(float(np.max(span)) / OBSERVER_SUBSTEP))))
            h = 1.0 / n_sub
            r0, r1 = self._r, r_meas
            w0, w1 = self._w, air_velocity
            rh, fh = self.r_hat.copy(), self.f_hat.copy()

            def rates(tau, y):
                rh, fh = y
                rm = r0 + (r1 - r0) * tau
                w = w0 + (w1 - w0) * tau
                inn = rh - rm
                return span * (w + fh - s.K1 * inn), span * (-s.K2 * inn + 1j * s.Omega * fh)

            for j in range(n_sub):  # the sum of the rates in this observer's order
                rh, fh = rk4.step(rates, j * h, (rh, fh), h, grouping="sequential")
            self.r_hat = np.where(go, rh, self.r_hat)
            self.f_hat = np.where(go, fh, self.f_hat)
        self._t = np.where(fresh, t_meas, self._t)
        self._r = np.where(fresh, r_meas, self._r)
        self._w = np.where(fresh, air_velocity, self._w)

    @property
    def seen_time(self) -> NDArray:
        """Time of each vehicle's last packet the observer used (NaN before the first)."""
        return self._t


class GroundStation:
    """The ground station of Fig. 7.4 for N vehicles in each of ``runs`` runs.

    Parameters
    ----------
    controller : Controller
        A ch. 3 steering law for arrays of shape ``(runs, N)``.
    config : LoopConfig
        Tick rate, wind source, PID, limits and link-fault policies.
    n_runs, n_vehicles : int
        Batch shape; the plant and link see ``n_runs * n_vehicles`` vehicles.
    flow : Flow
        The scenario's wind (used when ``config.wind == "known"``).
    airspeeds : ndarray, shape (n_runs * n_vehicles,)
        Nominal airspeeds (m/s), for the time-phase tables.

    Attributes
    ----------
    diagnostics : dict of ndarray
        Per-vehicle values of the last tick: ``nu``, ``u``, ``bank_approx``,
        ``bank_pid``, ``bank_command``, ``wind`` (complex), ``data_age``, ``stale``,
        ``released``, ``at_limit``, and the masks ``have`` (heard from) and ``active``
        (commanded by the law at this tick; the others hold NaN).
    counters : dict of ndarray
        Cumulative per vehicle: ``stale_ticks``, ``ticks_at_limit``, ``releases``,
        ``reengagements``, ``ticks``.
    """

    def __init__(self, controller: Controller, config: LoopConfig, n_runs: int,
                 n_vehicles: int, flow: Flow, airspeeds: NDArray) -> None:
        self.controller = controller
        self.config = config
        self.runs, self.N = int(n_runs), int(n_vehicles)
        self.n = n = self.runs * self.N
        self.flow = flow
        self.airspeeds = np.asarray(airspeeds, dtype=float).reshape(n)
        self.pid = TurnRatePID(n, config.pid, config.stamp_tolerance)
        self.observer = (_Observer(n, config.observer) if config.wind == "observer" else None)
        self.released = np.zeros(n, dtype=bool)
        self.last_command = np.full(n, np.nan)
        self.counters = {k: np.zeros(n, dtype=np.int64)
                         for k in ("stale_ticks", "ticks_at_limit", "releases", "reengagements",
                                   "ticks")}
        nan = np.full(n, np.nan)
        self.diagnostics: dict[str, NDArray] = {
            "nu": nan.copy(), "u": nan.copy(), "bank_approx": nan.copy(),
            "bank_pid": nan.copy(), "bank_command": nan.copy(),
            "wind": np.full(n, np.nan, dtype=complex), "data_age": nan.copy(),
            "stale": np.zeros(n, dtype=bool), "released": np.zeros(n, dtype=bool),
            "at_limit": np.zeros(n, dtype=bool), "have": np.zeros(n, dtype=bool),
            "active": np.zeros(n, dtype=bool),
        }
        # the prescribed circle's signed curvature (rad/m); of per-vehicle ones
        # (equal periods) the fastest vehicle's, which keeps it
        w = np.asarray(controller.omega0, dtype=float).reshape(-1)
        self.omega0 = float(w[0] if w.size == 1 else
                            w[int(np.argmax(self.airspeeds[:self.N]))])
        #: each vehicle's design curvature (rad/m), flat: the centers (3.1) of the metrics
        self.curvatures0 = self.curvatures()
        self._next_table = config.retabulate
        self._sum_va = np.zeros(n)
        self._sum_w = np.zeros(n, dtype=complex)
        self._count = np.zeros(n)

    # ------------------------------------------------------------------ helpers

    def curvatures(self) -> NDArray:
        """Each vehicle's circle curvature omega0_k (rad/m), flat ``(runs * N,)``."""
        w = np.asarray(self.controller.omega0, dtype=float)
        return np.full(self.n, float(w)) if w.ndim == 0 else np.tile(w, self.runs)

    def _shape(self, a: NDArray) -> NDArray:
        return a.reshape(self.runs, self.N)

    def _wind(self, t: float, tel: Telemetry, r: NDArray, e: NDArray, s: NDArray,
              fresh: NDArray, t_meas: NDArray, va: NDArray, theta: NDArray | None):
        """Wind f and its rate along the path f_dot for (2.11), per vehicle."""
        src = self.config.wind
        if src == "known":
            sample = self.flow.evaluate(r, t)
            rdot = s * e
            fdot = sample.dfdx * rdot.real + sample.dfdy * rdot.imag + sample.dfdt  # (2.10)
            return np.asarray(sample.f, dtype=complex), np.asarray(fdot, dtype=complex)
        if src == "autopilot":
            w = np.asarray(tel.wind, dtype=complex)
            return np.where(np.isfinite(w), w, 0j), np.zeros(self.n, dtype=complex)
        obs = self.observer
        # before the first packet there is no heading, and nothing fresh to observe
        air = va * np.exp(1j * (np.zeros(self.n) if theta is None else theta))
        obs.update(fresh & tel.valid, t_meas, r, air)
        fdot = 1j * obs.s.Omega * obs.f_hat                                   # (4.16)
        return obs.f_hat.copy(), fdot

    def _retabulate(self, t: float, va: NDArray, wind: NDArray, have: NDArray) -> None:
        """Recompute the time-phase tables from the measured airspeeds and wind (§7.2)."""
        ctrl = self.controller
        if not isinstance(ctrl, TimeSplayController) or self.config.retabulate <= 0:
            return
        ok = have & np.isfinite(va) & np.isfinite(wind)
        self._sum_va += np.where(ok, va, 0.0)
        self._sum_w += np.where(ok, wind, 0.0)
        self._count += ok
        if t < self._next_table:
            return
        self._next_table = t + self.config.retabulate
        if not np.all(self._count > 0):
            return
        mean_va = self._shape(self._sum_va / self._count).mean(axis=0)
        mean_w = complex(np.mean(self._sum_w / self._count))
        self._sum_va[:] = 0.0
        self._sum_w[:] = 0.0
        self._count[:] = 0.0
        speeds = np.round(mean_va / 0.05) * 0.05
        eta0 = round(abs(mean_w) / 0.05) * 0.05
        xi0 = float(np.angle(mean_w)) if eta0 > 0 else 0.0
        old = np.broadcast_to(np.asarray(ctrl.v0, dtype=float), speeds.shape)
        if (np.allclose(old, speeds) and abs(ctrl.eta0 - eta0) < 1e-9
                and (eta0 == 0 or abs(np.angle(np.exp(1j * (ctrl.xi0 - xi0)))) < 0.02)):
            return
        if np.any(eta0 >= speeds):
            return
        omega0 = self.omega0
        if self.config.splay_radii == "equal_periods":
            try:
                omega0 = equal_period_curvatures(self.omega0, eta0, ctrl.Omega, speeds)
            except ValueError:
                return
        self.controller = TimeSplayController(
            omega0, ctrl.gain, ctrl.coupling, eta0=eta0, Omega=ctrl.Omega, xi0=xi0,
            phase_gains=ctrl.phase_gains, v0=speeds, center=ctrl.center,
            informed=ctrl.informed)

    def _impute(self, have: NDArray, r: NDArray, e: NDArray, s: NDArray):
        """Vehicles never heard from sit at the mean center of the others (no pull on them)."""
        if have.all():
            return r, e, s
        omega0 = self.curvatures()
        c = r + 1j * e / omega0
        hv = self._shape(have)
        cs = self._shape(np.where(have, c, 0))
        mean_c = cs.sum(axis=1, keepdims=True) / np.maximum(hv.sum(axis=1, keepdims=True), 1)
        fill = np.broadcast_to(mean_c, hv.shape).reshape(-1)
        e = np.where(have, e, 1.0 + 0j)
        s = np.where(have, s, self.airspeeds)
        r = np.where(have, r, fill - 1j / omega0)
        return r, e, s

    # ------------------------------------------------------------------ one tick

    def tick(self, t: float, seen: Reception) -> TickOutput:
        """Decide the bank commands of every vehicle from what the link delivered by ``t``."""
        cfg = self.config
        tel = seen.telemetry
        have = np.asarray(tel.valid, dtype=bool)
        fresh = seen.fresh & have
        age = np.where(have, t - seen.receive_time, t)
        stale = ~have | (age > cfg.stale_after + 1e-9)
        self.counters["ticks"] += 1
        self.counters["stale_ticks"] += stale
        release = stale & ~self.released & (age > cfg.loiter_after + 1e-9)
        back = self.released & fresh
        self.released = (self.released | release) & ~back
        self.counters["releases"] += release
        self.counters["reengagements"] += back
        if back.any():
            self.pid.reset(back)
        active = have & ~stale & ~self.released

        r = np.where(have, np.asarray(tel.position, dtype=complex), 0j)
        course = np.where(have, np.asarray(tel.course, dtype=float), 0.0)
        s = np.where(have, np.asarray(tel.ground_speed, dtype=float), 1.0)
        va = np.where(have, np.asarray(tel.airspeed, dtype=float), self.airspeeds)
        va = np.where(np.isfinite(va) & (va > 0), va, self.airspeeds)
        turn = np.where(have, np.asarray(tel.turn_rate, dtype=float), 0.0)
        e = np.exp(1j * course)
        stamp = np.asarray(tel.stamp, dtype=float)
        t_meas = np.where(np.isfinite(stamp), stamp, seen.receive_time)
        theta = None
        if tel.heading is not None:
            theta = np.where(have, np.asarray(tel.heading, dtype=float), 0.0)
        f, fdot = self._wind(t, tel, r, e, s, fresh, t_meas, va, theta)
        if theta is None:
            theta = np.angle(s * e - f)                      # (2.5)-(2.6)
        self._retabulate(t, va, f, have)
        ri, ei, si = self._impute(have, r, e, s)
        # age of each report by the vehicle's clock where its stamp is plausible
        lag = t - np.where(np.isfinite(stamp) & (stamp <= t + 1e-9)
                           & (t - stamp < cfg.loiter_after), stamp, seen.receive_time)
        ctrl = self.controller
        if isinstance(ctrl, TimeSplayController) and cfg.phase_at == "tick" \
                and cfg.compensation != "predict":
            # the time-phases (3.19) of reports of different ages, compared at the tick
            lead = self._shape(np.where(have, lag, 0.0))
            nu = ctrl.steer(t, self._shape(ri), self._shape(ei), self._shape(si),
                            lead=lead).reshape(-1)
        else:
            nu = ctrl.steer(t, self._shape(ri), self._shape(ei), self._shape(si)).reshape(-1)
        u = flow_relative_turn_rate(nu, ei, si, f, fdot)                        # (2.11)
        u_law = u
        if cfg.compensation == "predict":
            # stale vehicles keep their last report: the center (3.1) of a vehicle on its
            # circle does not move, a long extrapolation would
            tau = (np.where(have & ~stale, lag, 0.0) + cfg.uplink_delay + 0.5 * cfg.period
                   + cfg.bank_lag)
            rp, thp = _predict(r, theta, va, f, turn, tau)
            vp = va * np.exp(1j * thp) + f
            sp = np.abs(vp)
            ep = vp / sp
            rp, ep, sp = self._impute(have, rp, ep, sp)
            nu = self.controller.steer(t, self._shape(rp), self._shape(ep),
                                       self._shape(sp)).reshape(-1)
            u = flow_relative_turn_rate(nu, ep, sp, f, fdot)
        phi_a = bank_from_turn_rate(u, va, GRAVITY)                              # (7.7)
        z = u_law - turn
        if cfg.compensation == "predict":
            # delay-compensated form: the PID acts on the error of the coordinated-turn
            # model (7.6) at the measurement instant, g tan(bank)/v0 - u~, which the delay
            # cannot excite; the predictor has already accounted for where the vehicle is
            bank = np.where(have, np.asarray(tel.bank, dtype=float), 0.0)
            z = GRAVITY * np.tan(bank) / va - turn
        prev = self.last_command
        saturation = None
        if cfg.anti_windup:   # the PID stops integrating an error that pushes into the limit
            sat = np.isfinite(prev) & (np.abs(prev) >= cfg.bank_max - 1e-12)
            saturation = np.where(sat, np.sign(np.where(sat, prev, 0.0)), 0.0)
        # (7.8) on the mean heading rate over each packet interval (measurement =
        # "interval") or on the packet's rate; predict: on the (7.6) model error z
        phi_p = self.pid.update(z, stamp, seen.receive_time, fresh & active,
                                measured=turn, heading=theta,
                                desired=None if cfg.compensation == "predict" else u_law,
                                saturation=saturation)
        phi_c = phi_a + phi_p                                                    # (7.9)
        at_limit = np.abs(phi_c) >= cfg.bank_max
        phi_c = np.clip(phi_c, -cfg.bank_max, cfg.bank_max)
        command = np.where(active, phi_c, np.nan)
        hold = have & stale & ~self.released
        if cfg.on_stale == "level":
            command = np.where(hold, 0.0, command)
        else:
            command = np.where(hold, self.last_command, command)
        self.counters["ticks_at_limit"] += active & at_limit
        self.last_command = np.where(np.isfinite(command), command, self.last_command)
        d = self.diagnostics
        d["nu"], d["u"] = np.where(active, nu, np.nan), np.where(active, u, np.nan)
        d["bank_approx"] = np.where(active, phi_a, np.nan)
        d["bank_pid"] = np.where(active, phi_p, np.nan)
        d["bank_command"] = command
        d["wind"] = np.where(have, f, np.nan)
        d["data_age"] = np.where(have, age, np.nan)
        d["stale"], d["released"], d["at_limit"] = stale, self.released.copy(), active & at_limit
        d["have"], d["active"] = have, active
        return TickOutput(command, release)


# --------------------------------------------------------------------------- the loop


@dataclass
class LoopRecord:
    """Samples of a loop run: per-vehicle arrays of shape ``(time, runs * N)``."""

    time: NDArray
    values: dict[str, NDArray]
    lyapunov: dict[str, NDArray]
    psi: NDArray | None
    n_steps: int
    wall_time_s: float
    link_counters: dict[str, NDArray]
    station_counters: dict[str, NDArray]
    stamp_fallbacks: NDArray
    #: Largest |u| (2.11) the station commanded at any tick, per vehicle (rad/s).
    peak_turn_rate: NDArray | None = None


def _steps(interval: float, dt: float, name: str) -> int:
    n = interval / dt
    k = round(n)
    if k < 1 or abs(n - k) > 1e-9 * max(1.0, n):
        raise ConfigError(f"simulation.{name}", f"must be a positive integer multiple of "
                                                f"simulation.dt = {dt} (got {interval})")
    return k


def run_loop(plant: Plant, link: TelemetryLink, station: GroundStation, *, t_final: float,
             dt: float, sample_dt: float, flow: Flow,
             progress: Callable[[float], None] | None = None,
             guard: LoopGuard | None = None,
             on_sample: Callable[[LoopRecord], None] | None = None) -> LoopRecord:
    """Fly the plant under the ground station through the link from 0 to ``t_final``.

    Parameters
    ----------
    plant : Plant
        ``n_runs * N`` vehicles.
    link : TelemetryLink
        The radio link.
    station : GroundStation
        The control loop.
    t_final, dt, sample_dt : float
        Duration, base step (plant advance, packets, commands) and recording interval (s).
    flow : Flow
        The true wind, recorded at each vehicle.
    progress : callable, optional
        Called with the simulated time.
    guard : LoopGuard, optional
        The divergence test: the station's outputs at every tick, the plant's true state
        at every sample (without one, only the recorded positions are tested for
        finiteness).
    on_sample : callable, optional
        Called after each recorded sample with a :class:`LoopRecord` of the samples so far
        (``time`` holds them; rows ``:len(time)`` of the other arrays, which are views of
        the loop's own, no copy), e.g. by the live page (:mod:`flowfleet.runs.live`).

    Returns
    -------
    LoopRecord

    Raises
    ------
    DivergenceError
        A non-finite state, estimate or command, or a vehicle that ran away (exit 4).
    VehicleLostError
        The plant lost an aircraft (exit 5).
    """
    # floating-point warnings are silenced: the guard reports what they would
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _fly(plant, link, station, t_final=t_final, dt=dt, sample_dt=sample_dt,
                    flow=flow, progress=progress, guard=guard, on_sample=on_sample)


def _fly(plant: Plant, link: TelemetryLink, station: GroundStation, *, t_final: float,
         dt: float, sample_dt: float, flow: Flow, progress: Callable[[float], None] | None,
         guard: LoopGuard | None,
         on_sample: Callable[[LoopRecord], None] | None = None) -> LoopRecord:
    """The loop of :func:`run_loop`."""
    n_steps = _steps(t_final, dt, "t_final")
    every = _steps(sample_dt, dt, "sample_dt")
    n_samples = n_steps // every + 1
    n = station.n
    truth = plant.truth
    names = ("x", "y", "theta", "gamma", "speed", "bank", "turn_rate", "airspeed", "altitude",
             "flow", "nu", "u", "bank_approx", "bank_pid", "bank_command", "wind_used",
             "data_age", "stale", "released", "link_down", "stamp")
    values = {k: np.empty((n_samples, n), dtype=complex if k in ("flow", "wind_used")
                          else float) for k in names}
    counters: dict[str, NDArray] = {}
    lyap: dict[str, NDArray] = {}
    ctrl0 = station.controller
    psi = np.empty((n_samples, n)) if isinstance(ctrl0, TimeSplayController) else None
    times = np.empty(n_samples)
    peak = np.zeros(n)
    next_tick = 0.0
    start = _time.perf_counter()
    i = 0
    for k in range(n_steps + 1):
        t = k * dt
        if k:
            try:
                plant.advance(t)
            except (DivergenceError, VehicleLostError) as exc:
                _reraise_for_vehicle(exc, station.N)
                raise
        if link.due(t):
            link.send(plant.telemetry(), t)
        if t >= next_tick - 1e-9:
            out = station.tick(t, link.receive(t))
            if guard is not None:  # before anything is sent
                guard.check_station(t, station)
            np.fmax(peak, np.abs(station.diagnostics["u"]), out=peak)  # NaN: not commanded
            if out.release.any():
                plant.release(out.release, station.config.loiter_mode)
            link.uplink(out.command, t)
            next_tick += station.config.period
        cmd = link.deliver_commands(t)
        if np.isfinite(cmd).any():
            plant.command_bank(cmd)
        if k % every:
            continue
        tel = truth()
        r = np.asarray(tel.position, dtype=complex)
        if guard is not None:
            guard.check_state(t, tel)
        elif not np.all(np.isfinite(r)):
            raise DivergenceError(RunFailure(
                "diverged", "became non-finite", "position", time=float(t),
                description=f"a vehicle's position became non-finite at t = {t:.6g} s"))
        gamma = np.asarray(tel.course, dtype=float)
        s = np.asarray(tel.ground_speed, dtype=float)
        theta = (tel.heading if tel.heading is not None
                 else np.angle(s * np.exp(1j * gamma) - flow.velocity(r, t)))
        d = station.diagnostics
        row = {"x": r.real, "y": r.imag, "theta": theta, "gamma": gamma, "speed": s,
               "bank": tel.bank, "turn_rate": tel.turn_rate, "airspeed": tel.airspeed,
               "altitude": tel.altitude, "flow": flow.velocity(r, t), "nu": d["nu"],
               "u": d["u"], "bank_approx": d["bank_approx"], "bank_pid": d["bank_pid"],
               "bank_command": d["bank_command"], "wind_used": d["wind"],
               "data_age": d["data_age"], "stale": d["stale"], "released": d["released"],
               "link_down": link.in_outage(t), "stamp": tel.stamp}
        for key, value in row.items():
            values[key][i] = value
        for key, value in {**link.counters, **station.counters,
                           "stamp_fallbacks": station.pid.stamp_fallbacks}.items():
            if key not in counters:
                counters[key] = np.zeros((n_samples, n), dtype=np.int64)
            counters[key][i] = value
        e = np.exp(1j * gamma)
        ctrl = station.controller
        shp = (station.runs, station.N)
        for key, value in ctrl.lyapunov(t, r.reshape(shp), e.reshape(shp),
                                        s.reshape(shp)).items():
            if key not in lyap:
                lyap[key] = np.empty((n_samples, station.runs))
            lyap[key][i] = value
        if psi is not None:
            psi[i] = ctrl.time_phase(t, e.reshape(shp)).reshape(-1)
        times[i] = t
        i += 1
        if on_sample is not None:  # the samples so far: rows :i (views, no copy)
            on_sample(LoopRecord(times[:i], {**values, **{f"count_{c}": v for c, v in
                                                          counters.items()}}, lyap, psi, k,
                                 _time.perf_counter() - start, link.counters,
                                 station.counters, station.pid.stamp_fallbacks, peak))
        if progress is not None:
            progress(t)
    wall = _time.perf_counter() - start
    values.update({f"count_{k}": v for k, v in counters.items()})
    return LoopRecord(times, values, lyap, psi, n_steps, wall, dict(link.counters),
                      dict(station.counters), station.pid.stamp_fallbacks.copy(), peak)


def _reraise_for_vehicle(exc: RunError, n_vehicles: int) -> None:
    """Re-raise a plant's error about flat aircraft ``exc.failure.aircraft`` naming its run
    and vehicle (a no-op when the plant did not say which aircraft, or the run is named)."""
    failure = exc.failure
    if failure.aircraft is None or failure.run is not None:
        return
    run, vehicle = divmod(int(failure.aircraft), int(n_vehicles))
    raise type(exc)(failure.at_vehicle(run, vehicle)) from None


def loop_attrs(config: LoopConfig) -> dict[str, Any]:
    """The loop's settings as Dataset attributes (angles in degrees)."""
    g = config.pid
    out: dict[str, Any] = {
        "loop_rate": config.rate, "wind_source": config.wind,
        "bank_max_deg": math.degrees(config.bank_max), "pid_K_P": g.K_P, "pid_K_D": g.K_D,
        "pid_K_I": g.K_I, "pid_alpha": g.alpha, "pid_smoothing": g.smoothing,
        "pid_derivative": g.derivative, "pid_derivative_time": g.tau_d,
        "anti_windup": int(config.anti_windup), "stale_after": config.stale_after,
        "loiter_after": config.loiter_after if math.isfinite(config.loiter_after) else -1.0,
        "on_stale": config.on_stale, "compensation": config.compensation,
        "retabulate": config.retabulate,
    }
    if config.observer is not None:
        out.update({"observer_K1": config.observer.K1, "observer_K2": config.observer.K2,
                    "observer_Omega": config.observer.Omega})
    return out


def wind_parameters(flow: Flow, where: complex) -> tuple[float, float, float]:
    """``(eta0, Omega, xi0)`` for the time-phase tables: a rotating wind's, else the wind at
    ``where`` at t = 0 taken as steady (the tables are refreshed from the measured wind)."""
    if isinstance(flow, RotatingFlow):
        return flow.eta0, flow.Omega, flow.xi0
    w = complex(np.asarray(flow.velocity(np.array([where]), 0.0))[0])
    return abs(w), 0.0, float(np.angle(w)) if abs(w) > 0 else 0.0
