"""JSBSim 6-DOF aircraft behind the plant seam (ch. 7, §7.2).

The seam is :class:`~flowfleet.groundstation.plants.base.Plant`.

N aircraft, each its own ``jsbsim.FGFDMExec`` in this process, trimmed by JSBSim at the
scenario's airspeed and altitude, flown by the inner autopilot of
:mod:`flowfleet.groundstation.plants.autopilot` (bank, altitude and airspeed hold: the role of the
dissertation's Kestrel autopilot). The loop's bank command is its only outside input.
Each aircraft's wind is the scenario's flowfield sampled at its own position at every
FDM step (one shared space-time field), optionally with JSBSim's turbulence on top.

Conventions are converted here and nowhere else: JSBSim works in feet, geodetic
latitude/longitude, headings clockwise from north and roll positive right wing down;
the plant reports positions east + i north (m) in a local tangent plane at ``origin``,
angles counter-clockwise from east, bank positive counter-clockwise (``phi = -roll``).

JSBSim is given a private temporary directory for anything it might write and its
output is disabled; nothing lands in the caller's folder.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsbsim
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from flowfleet.core.errors import (
    ConfigError,
    DivergenceError,
    RunFailure,
    VehicleLostError,
)
from flowfleet.groundstation.plants.airframe import Airframe, level_trim
from flowfleet.groundstation.plants.autopilot import (
    GAIN_ORDER,
    Autopilot,
    AutopilotGains,
    AutopilotTrim,
    LoopDesign,
    autopilot_kernel,
    coefficients_from_linearization,
    design_gains,
    stack_gains,
)
from flowfleet.groundstation.plants.base import (
    GRAVITY,
    RELEASE_MODES,
    PlantDefaults,
    Telemetry,
)
from flowfleet.groundstation.plants.envelope import (
    DEFAULT_ALPHA_STALL,
    DEFAULT_ORIGIN,
    Envelope,
    _radii,
    aircraft_envelope,
    check_directional_stability,
    check_flight_conditions,
    geodetic_from_local,
    local_from_geodetic,
    resolve_aircraft,
    similar_conditions,
)
from flowfleet.models.flows import UniformFlow
from flowfleet.models.kinematics import heading_from_course

__all__ = [
    "Envelope",
    "Turbulence",
    "JSBSimPlant",
    "aircraft_envelope",
    "resolve_aircraft",
    "check_flight_conditions",
    "local_from_geodetic",
    "geodetic_from_local",
    "similar_conditions",
    "DEFAULT_ORIGIN",
]

_FT = 0.3048
#: Height of the centre of gravity above the terrain (m) counted as ground contact.
GROUND_CLEARANCE = 1.0

# Properties read after every FDM step, in this order.
_READ = (
    "position/lat-geod-rad", "position/long-gc-rad", "position/h-sl-ft", "position/h-agl-ft",
    "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
    "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
    "velocities/vt-fps", "velocities/v-north-fps", "velocities/v-east-fps", "aero/alpha-rad",
    "aero/beta-rad",
)
(_LAT, _LON, _H, _HAGL, _PHI, _THETA, _PSI, _P, _Q, _R, _VT, _VN, _VE, _ALPHA,
 _BETA) = range(len(_READ))
# Properties written before every FDM step, in this order.
_WRITE = (
    "atmosphere/wind-north-fps", "atmosphere/wind-east-fps",
    "fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm",
    "fcs/throttle-cmd-norm",
)


# --------------------------------------------------------------------------- JSBSim's log


class _LogCollector(jsbsim.FGLogger):
    """Keeps JSBSim's console messages (trim reports, warnings) instead of printing them."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[str] = []
        self._parts: list[str] = []

    def set_level(self, level: Any) -> None:
        self._parts = []

    def file_location(self, filename: str, line: int) -> None:
        pass

    def message(self, message: str) -> None:
        self._parts.append(message)

    def format(self, format: Any) -> None:
        pass

    def flush(self) -> None:
        text = "".join(self._parts).strip()
        if text:
            self.records.append(text)
        self._parts = []


@contextlib.contextmanager
def _quiet_jsbsim(log: _LogCollector) -> Iterator[_LogCollector]:
    """Route JSBSim's messages to ``log`` (this thread) while the block runs."""
    previous = jsbsim.get_logger()
    jsbsim.set_logger(log)
    try:
        yield log
    finally:
        jsbsim.set_logger(previous)


@dataclass(frozen=True)
class Turbulence:
    """JSBSim's turbulence model on top of the flowfield (seeded per aircraft).

    ``kind`` is ``"milspec"`` or ``"tustin"`` (MIL-F-8785C / MIL-HDBK-1797 Dryden forms);
    ``wind_at_20ft`` the reference wind (m/s) at 6 m above ground; ``severity`` the
    probability-of-exceedance index 1..7 (3 moderate).
    """

    kind: str = "milspec"
    wind_at_20ft: float = 5.0
    severity: int = 3

    def __post_init__(self) -> None:
        if self.kind not in ("milspec", "tustin"):
            raise ConfigError("aircraft.turbulence.kind",
                              f"unknown turbulence {self.kind!r}; admissible: milspec, tustin")
        if not (math.isfinite(self.wind_at_20ft) and self.wind_at_20ft >= 0):
            raise ConfigError("aircraft.turbulence.wind_at_20ft",
                              f"must be >= 0 m/s, got {self.wind_at_20ft}")
        if int(self.severity) != self.severity or not 1 <= self.severity <= 7:
            raise ConfigError("aircraft.turbulence.severity",
                              f"must be an integer 1..7, got {self.severity}")


# --------------------------------------------------------------------------- kernels


@numba.njit(cache=True)
def _control_step(G, trim, trim_surf, limit, ref, x, h0, integ, dt, wind, meas, ctl,
                  out):  # pragma: no cover
    """Autopilot commands and the wind (ft/s) to write into every FDM before one step."""
    n = x.shape[0]
    for k in range(n):
        meas[0, k] = x[k, _PHI]
        meas[1, k] = x[k, _THETA]
        meas[2, k] = x[k, _P]
        meas[3, k] = x[k, _Q]
        meas[4, k] = x[k, _R]
        meas[5, k] = x[k, _H] * _FT - h0
        meas[6, k] = x[k, _VT] * _FT
        meas[7, k] = x[k, _BETA]
    autopilot_kernel(G, trim, limit, ref, meas, integ, dt, ctl)
    for k in range(n):
        out[k, 0] = wind[k].imag / _FT
        out[k, 1] = wind[k].real / _FT
        out[k, 2] = ctl[0, k] + trim_surf[0, k]
        out[k, 3] = ctl[1, k]
        out[k, 4] = ctl[2, k] + trim_surf[2, k]
        out[k, 5] = ctl[3, k]


@numba.njit(cache=True)
def _observe_step(x, lat0, lon0, k_east, k_north, a_wind, position, wind_est, alpha_stall,
                  stall_time, dt):  # pragma: no cover
    """After one step: local positions, the filtered wind estimate, loss flags.

    Returns 0 when every aircraft is in its envelope, else the first problem found:
    1 a non-finite state, 2 ground contact, 3 stalled for 0.5 s, 4 bank beyond 90 deg.
    """
    n = x.shape[0]
    code = 0
    for k in range(n):
        east = (x[k, _LON] - lon0) * k_east
        north = (x[k, _LAT] - lat0) * k_north
        position[k] = east + 1j * north
        vt = x[k, _VT] * _FT * math.cos(x[k, _THETA] - x[k, _ALPHA])
        psi = x[k, _PSI]
        meas = (x[k, _VE] * _FT - vt * math.sin(psi)) + 1j * (x[k, _VN] * _FT - vt * math.cos(psi))
        wind_est[k] += a_wind * (meas - wind_est[k])
        bad = False
        for j in range(x.shape[1]):
            if not math.isfinite(x[k, j]):
                bad = True
        if bad:
            return 1
        if x[k, _HAGL] * _FT <= GROUND_CLEARANCE and code == 0:
            code = 2
        if x[k, _ALPHA] > alpha_stall:
            stall_time[k] += dt
            if stall_time[k] >= 0.5 and code == 0:
                code = 3
        else:
            stall_time[k] = 0.0
        if abs(x[k, _PHI]) > 0.5 * math.pi and code == 0:
            code = 4
    return code


# --------------------------------------------------------------------------- plant


def _as_vector(x: ArrayLike, n: int, field: str, dtype: Any = float) -> NDArray:
    a = np.asarray(x, dtype=dtype)
    try:
        return np.broadcast_to(a, (n,)).copy()
    except ValueError:
        raise ConfigError(field, f"needs one value or {n} values, got shape {a.shape}") from None


class JSBSimPlant(PlantDefaults):
    """N JSBSim aircraft with inner autopilots, stepped together (a :class:`Plant`).

    Parameters
    ----------
    positions : array_like of complex, shape (n,)
        Initial positions, local east + i north (m).
    courses : array_like of float, shape (n,) or scalar
        Initial inertial courses gamma (rad, counter-clockwise from east); the heading
        is set so that the ground track has this course in the initial wind (2.5)-(2.6).
    airspeed : float or array_like, shape (n,)
        Trim and hold airspeed v0 (m/s, true airspeed).
    altitude : float or array_like, shape (n,)
        Trim and hold altitude above the origin (m), one or one per aircraft.
    flow : Flow, optional
        The wind field, sampled at each aircraft's position every FDM step; None for calm.
    aircraft : str
        Bundled airframe (``"aerosonde"``), a jsbsim package aircraft, or a model path.
    bank_limit : float, optional
        Largest bank the autopilot accepts (rad); default and upper bound from the envelope.
    turbulence : Turbulence, optional
        JSBSim turbulence on top of the flowfield.
    seed : int or sequence of int
        Seed of the turbulence: one integer (each aircraft's seed drawn from it) or one
        seed per aircraft (a batch gives run j's aircraft seeds of run j's own stream).
    fdm_rate : float
        FDM (and autopilot) rate (Hz).
    origin : (lat deg, lon deg, height m)
        Origin of the local tangent plane (terrain at its height).
    wind_filter_time : float
        Time constant (s) of the autopilot-like wind estimate.
    loiter_bank : float
        Bank (rad, > 0 counter-clockwise) of the ``"loiter"`` mode of :meth:`release`.
    design : LoopDesign or sequence of LoopDesign, optional
        Choices of the autopilot's loop closure, one for all or one per aircraft (an
        aircraft that holds airspeed and altitude poorly: Fig. 7.19).
    check_directional : bool
        Refuse a bundled airframe that a bank hold makes directionally divergent
        (:func:`~flowfleet.groundstation.plants.envelope.check_directional_stability`); False flies
        it
        anyway (it is then lost within seconds of a bank command, exit 5).
    """

    def __init__(
        self,
        positions: ArrayLike,
        courses: ArrayLike,
        airspeed: ArrayLike,
        altitude: ArrayLike = 100.0,
        *,
        flow: Any = None,
        aircraft: str = "aerosonde",
        bank_limit: float | None = None,
        turbulence: Turbulence | None = None,
        seed: int | Sequence[int] = 0,
        fdm_rate: float = 120.0,
        origin: Sequence[float] = DEFAULT_ORIGIN,
        wind_filter_time: float = 10.0,
        loiter_bank: float = math.radians(20.0),
        design: LoopDesign | Sequence[LoopDesign] | None = None,
        check_directional: bool = True,
    ) -> None:
        r0 = np.atleast_1d(np.asarray(positions, dtype=complex))
        n = r0.shape[0]
        if r0.ndim != 1 or n == 0 or not np.all(np.isfinite(r0)):
            raise ConfigError("fleet.positions", "needs finite positions, one per aircraft")
        if not (math.isfinite(fdm_rate) and 20.0 <= fdm_rate <= 2000.0):
            raise ConfigError("aircraft.fdm_rate", f"must be 20..2000 Hz, got {fdm_rate}")
        h = _as_vector(altitude, n, "aircraft.altitude")
        if not (np.all(np.isfinite(h)) and np.all(h > 0)):
            raise ConfigError("aircraft.altitude",
                              f"must be above the ground (> 0 m), got {h.tolist()}")
        designs = ([design] * n if design is None or isinstance(design, LoopDesign)
                   else list(design))
        if len(designs) != n:
            raise ConfigError("aircraft.autopilot", f"needs one autopilot design or {n} (one "
                                                    f"per aircraft), got {len(designs)}")
        altitude = float(h.max())  # the envelope's checks at the thinnest air
        self.n_vehicles = n
        self.aircraft = str(aircraft)
        self.origin = tuple(float(x) for x in origin)
        v0 = _as_vector(airspeed, n, "aircraft.airspeed")
        gamma0 = _as_vector(courses, n, "fleet.courses")
        root, model, airframe = resolve_aircraft(self.aircraft)
        if check_directional:
            check_directional_stability(self.aircraft)
        limit = check_flight_conditions(self.aircraft, v0, altitude, bank_limit)
        env = aircraft_envelope(self.aircraft, altitude)
        self.bank_limit = limit
        if not 0 < loiter_bank <= limit:
            raise ConfigError("aircraft.loiter_bank",
                              f"loiter bank {math.degrees(loiter_bank):.4g} deg: admissible "
                              f"0 < loiter_bank <= {math.degrees(limit):.4g} deg (the bank limit)")
        if not (math.isfinite(wind_filter_time) and wind_filter_time > 0):
            raise ConfigError("aircraft.wind_filter_time",
                              f"must be a positive time (s), got {wind_filter_time}")
        self.alpha_stall = env.alpha_stall if env is not None else DEFAULT_ALPHA_STALL
        self.airspeed_ref = v0
        self.altitude_ref = h.copy()
        self.flow = flow
        self.dt = 1.0 / float(fdm_rate)
        self.time = 0.0
        self.loiter_bank = float(loiter_bank)
        self._tau_wind = float(wind_filter_time)
        #: JSBSim's messages (trim reports, warnings), kept instead of printed.
        self.log = _LogCollector()
        self._tmp = tempfile.TemporaryDirectory(prefix="flowfleet-jsbsim-")
        weakref.finalize(self, self._tmp.cleanup)
        f0 = self._wind(r0, 0.0)
        theta0 = heading_from_course(gamma0, f0, v0)
        lat0, lon0 = geodetic_from_local(r0, self.origin)
        jsbsim.FGJSBBase().debug_lvl = 0
        with _quiet_jsbsim(self.log):
            self._build(n, root, model, airframe, v0, h, theta0, lat0, lon0, f0, limit,
                        designs, turbulence, seed, r0)

    def _build(self, n: int, root: Path, model: str, airframe: Airframe | None, v0: NDArray,
               altitude: NDArray, theta0: NDArray, lat0: NDArray, lon0: NDArray, f0: NDArray,
               limit: float, design: list[LoopDesign | None], turbulence: Turbulence | None,
               seed: int | Sequence[int], r0: NDArray) -> None:
        self._fdms = []
        self._gain_cache: dict[tuple[Any, ...], AutopilotGains] = {}
        #: Transfer-function coefficients of each distinct trim (Beard & McLain §5.4).
        self.loop_coefficients: list[Any] = []
        gains: list[AutopilotGains] = []
        trims = []
        for k in range(n):
            fdm, g, trim = self._make_fdm(root, model, airframe, k, float(v0[k]),
                                          float(altitude[k]), float(theta0[k]),
                                          float(lat0[k]), float(lon0[k]), complex(f0[k]),
                                          design[k])
            self._fdms.append(fdm)
            gains.append(g)
            trims.append(trim)
        tr = np.array(trims)  # per aircraft: aileron, elevator, rudder, throttle, theta
        self.autopilot = Autopilot(stack_gains(gains),
                                   AutopilotTrim(elevator=tr[:, 1], throttle=tr[:, 3],
                                                 theta=tr[:, 4]),
                                   self.dt, limit)
        if turbulence is not None:
            self._set_turbulence(turbulence, seed)
        pm = [f.get_property_manager() for f in self._fdms]
        self._getters = [pm[k].get_node(p).get_double_value for k in range(n) for p in _READ]
        self._setters = [pm[k].get_node(p, True).set_double_value for k in range(n)
                         for p in _WRITE]
        self.bank_ref = np.zeros(n)  # JSBSim roll convention (right wing down > 0)
        self.released = np.zeros(n, dtype=bool)
        self.release_mode = np.array(["loiter"] * n, dtype=object)
        self._home = r0.copy()
        self._stall_time = np.zeros(n)
        # Arrays the compiled step kernels work on (see _control_step, _observe_step).
        ap = self.autopilot
        self._G = np.array([np.broadcast_to(getattr(ap.gains, f), (n,)) for f in GAIN_ORDER])
        self._trim_rows = np.array([ap.trim.elevator, ap.trim.throttle, ap.trim.theta])
        self._trim_surfaces = np.ascontiguousarray(tr[:, :3].T)
        self._limit = ap.bank_limit
        self._integ = ap.integrators  # one integrator state, shared with the kernel
        self._meas = np.zeros((8, n))
        self._ctl = np.zeros((4, n))
        self._out = np.zeros((n, len(_WRITE)))
        self._ref = np.array([self.bank_ref, self.altitude_ref, self.airspeed_ref])
        # The hold references are views of the kernel's rows: setting them re-targets the
        # autopilot (the loop itself only ever sends bank commands).
        self.altitude_ref = self._ref[1]
        self.airspeed_ref = self._ref[2]
        lat_o, lon_o = math.radians(self.origin[0]), math.radians(self.origin[1])
        rn, rm = _radii(lat_o)
        self._frame = (lat_o, lon_o, (rn + self.origin[2]) * math.cos(lat_o),
                       rm + self.origin[2])
        self._read_state()
        self.wind_estimate = self._measured_wind()

    # ----------------------------------------------------------------- set-up

    def _wind(self, r: NDArray, t: float) -> NDArray[np.complex128]:
        """The flowfield at the aircraft's positions ``r`` and time ``t`` (complex m/s)."""
        if self.flow is None:
            return np.zeros(r.shape, dtype=complex)
        if self.flow.spatially_uniform:  # one evaluation for the fleet, as the simulator does
            return np.full(r.shape, self.flow.uniform_value(t)[0], dtype=complex)
        return np.asarray(self.flow.velocity(r, t), dtype=complex)

    def _make_fdm(self, root: Path, model: str, airframe: Airframe | None, k: int,
                  v0: float, altitude: float, theta: float, lat: float, lon: float,
                  wind: complex, design: LoopDesign | None) -> tuple[Any, AutopilotGains, list]:
        wheel = Path(jsbsim.get_default_root_dir())
        fdm = jsbsim.FGFDMExec(str(root))
        fdm.set_debug_level(0)
        fdm.set_output_path(self._tmp.name)
        engine = root / "engine" if (root / "engine").is_dir() else wheel / "engine"
        systems = root / "systems" if (root / "systems").is_dir() else wheel / "systems"
        ok = fdm.load_model_with_paths(model, str(root / "aircraft"), str(engine), str(systems))
        if not ok:
            raise ConfigError("aircraft.model", f"JSBSim could not load aircraft {model!r}")
        fdm.disable_output()
        fdm.set_dt(self.dt)
        h_sl = self.origin[2] + altitude
        if airframe is not None:
            alpha, _, throttle = level_trim(airframe, v0, altitude)
        else:
            alpha, throttle = None, 0.6
        # Full trim first; JSBSim's lateral solver can fail on the small Coriolis side
        # force away from the equator, so fall back to the longitudinal trim (the roll
        # loop's integrator then holds the wings level).
        failure = None
        for mode in (1, 0):
            fdm["ic/terrain-elevation-ft"] = self.origin[2] / _FT
            fdm["ic/lat-geod-rad"] = lat
            fdm["ic/long-gc-rad"] = lon
            fdm["ic/h-sl-ft"] = h_sl / _FT
            fdm["ic/vt-fps"] = v0 / _FT
            fdm["ic/psi-true-rad"] = (math.pi / 2 - theta) % (2 * math.pi)
            fdm["ic/gamma-rad"] = 0.0
            fdm["ic/phi-rad"] = 0.0
            if alpha is not None:
                fdm["ic/alpha-rad"] = alpha
            for prop in ("aileron", "elevator", "rudder"):
                fdm[f"fcs/{prop}-cmd-norm"] = 0.0
            fdm.run_ic()
            fdm["propulsion/set-running"] = -1
            fdm["fcs/throttle-cmd-norm"] = throttle
            try:
                fdm["simulation/do_simple_trim"] = mode
            except Exception as exc:  # jsbsim.TrimFailureError (a RuntimeError)
                failure = exc
                continue
            failure = None
            break
        if failure is not None:
            raise ConfigError(
                "aircraft.airspeed",
                f"aircraft {k} ({self.aircraft}): JSBSim cannot trim it for level flight at "
                f"airspeed {v0:.4g} m/s and altitude {altitude:.4g} m ({failure}"
                + "".join(f"; {r}" for r in self.log.records if "trimmable" in r)
                + "); admissible: "
                "an airspeed and altitude in the aircraft's envelope (for a bundled airframe, "
                "see aircraft_envelope())") from None
        trim = [fdm["fcs/aileron-cmd-norm"], fdm["fcs/elevator-cmd-norm"],
                fdm["fcs/rudder-cmd-norm"], fdm["fcs/throttle-cmd-norm"],
                fdm["attitude/theta-rad"]]
        key = (round(v0, 6), round(altitude, 3), design)
        gains = self._gain_cache.get(key)
        if gains is None:
            # The loops' gains depend on airspeed and altitude only: one linearization each.
            lin = jsbsim.FGLinearization(fdm)
            A, B, _, _ = lin.state_space
            fdm.set_dt(self.dt)  # FGLinearization leaves the integration suspended (dt = 0)
            coef = coefficients_from_linearization(A, B, lin.x_names, lin.u_names, v0)
            try:
                gains = design_gains(coef, design)
            except ValueError as exc:
                raise ConfigError("aircraft.model",
                                  f"aircraft {k} ({self.aircraft}): {exc}") from None
            self._gain_cache[key] = gains
            self.loop_coefficients.append(coef)
        if wind != 0:
            self._add_wind(fdm, wind)
        return fdm, gains, trim

    @staticmethod
    def _add_wind(fdm: Any, wind: complex) -> None:
        """Put the trimmed aircraft into a steady wind without changing its air-relative state.

        The trim ran in calm air (in a steady uniform wind the air-relative trim is the
        same); the ground velocity becomes the trimmed air velocity plus the wind.
        """
        state = {p: fdm[p] for p in ("attitude/theta-rad", "attitude/phi-rad",
                                     "attitude/psi-rad", "velocities/v-north-fps",
                                     "velocities/v-east-fps", "velocities/v-down-fps",
                                     "position/lat-geod-rad", "position/long-gc-rad",
                                     "position/h-sl-ft")}
        fdm["ic/lat-geod-rad"] = state["position/lat-geod-rad"]
        fdm["ic/long-gc-rad"] = state["position/long-gc-rad"]
        fdm["ic/h-sl-ft"] = state["position/h-sl-ft"]
        fdm["ic/theta-rad"] = state["attitude/theta-rad"]
        fdm["ic/phi-rad"] = state["attitude/phi-rad"]
        fdm["ic/psi-true-rad"] = state["attitude/psi-rad"]
        fdm["ic/vn-fps"] = state["velocities/v-north-fps"] + wind.imag / _FT
        fdm["ic/ve-fps"] = state["velocities/v-east-fps"] + wind.real / _FT
        fdm["ic/vd-fps"] = state["velocities/v-down-fps"]
        fdm["ic/p-rad_sec"] = fdm["ic/q-rad_sec"] = fdm["ic/r-rad_sec"] = 0.0
        fdm.run_ic()
        fdm["atmosphere/wind-north-fps"] = wind.imag / _FT
        fdm["atmosphere/wind-east-fps"] = wind.real / _FT
        fdm["atmosphere/wind-down-fps"] = 0.0
        dt = fdm.get_delta_t()
        fdm.set_dt(0.0)  # evaluate the state in the wind without moving on
        fdm.run()
        fdm.set_dt(dt)

    def _set_turbulence(self, turb: Turbulence, seed: int | Sequence[int]) -> None:
        kinds = {"milspec": 3, "tustin": 4}
        if np.ndim(seed) == 0:
            seeds = np.random.SeedSequence(int(seed)).generate_state(self.n_vehicles)
        else:
            seeds = np.asarray(seed, dtype=np.uint64)
            if seeds.shape != (self.n_vehicles,):
                raise ConfigError("seed", f"needs one seed or {self.n_vehicles} (one per "
                                          f"aircraft), got {seeds.shape[0]}")
        for fdm, s in zip(self._fdms, seeds, strict=True):
            fdm["simulation/randomseed"] = int(s % 2**31)
            fdm["atmosphere/randomseed"] = int(s % 2**31)
            fdm["atmosphere/turb-type"] = kinds[turb.kind]
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = turb.wind_at_20ft / _FT
            fdm["atmosphere/turbulence/milspec/severity"] = int(turb.severity)

    # ----------------------------------------------------------------- state

    def _read_state(self) -> None:
        vals = np.fromiter((g() for g in self._getters), dtype=float,
                           count=len(self._getters))
        self._x = vals.reshape(self.n_vehicles, len(_READ))
        x = self._x.T
        self.position = local_from_geodetic(x[_LAT], x[_LON], self.origin)

    def _ground_velocity(self) -> NDArray[np.complex128]:
        x = self._x.T
        return (x[_VE] + 1j * x[_VN]) * _FT

    def _measured_wind(self) -> NDArray[np.complex128]:
        # Ground velocity minus airspeed along the heading, as an autopilot estimates it.
        x = self._x.T
        air = x[_VT] * _FT * np.cos(x[_THETA] - x[_ALPHA]) * np.exp(1j * (math.pi / 2 - x[_PSI]))
        return self._ground_velocity() - air

    def _turn_rate(self) -> NDArray[np.float64]:
        # Heading rate psi_dot = (q sin phi + r cos phi) / cos theta, counter-clockwise.
        x = self._x.T
        psi_dot = (x[_Q] * np.sin(x[_PHI]) + x[_R] * np.cos(x[_PHI])) / np.cos(x[_THETA])
        return -psi_dot

    # ----------------------------------------------------------------- Plant

    def telemetry(self) -> Telemetry:
        """The aircraft's latest state in flowfleet's conventions (see :mod:`.base`)."""
        x = self._x.T
        vg = self._ground_velocity()
        n = self.n_vehicles
        return Telemetry(
            stamp=np.full(n, self.time),
            position=self.position.copy(),
            course=np.angle(vg),
            ground_speed=np.abs(vg),
            airspeed=x[_VT] * _FT,
            bank=-x[_PHI],
            turn_rate=self._turn_rate(),
            altitude=x[_H] * _FT - self.origin[2],
            wind=self.wind_estimate.copy(),
            valid=np.ones(n, dtype=bool),
        )

    def command_bank(self, bank: NDArray[np.float64]) -> None:
        """Set the bank reference (rad, > 0 counter-clockwise); NaN keeps the current one.

        A finite command takes a released aircraft back from its loiter.
        """
        b = _as_vector(bank, self.n_vehicles, "bank")
        ok = np.isfinite(b)
        self.bank_ref[ok] = -np.clip(b[ok], -self.bank_limit, self.bank_limit)
        self.released[ok] = False
        self._ref[0] = self.bank_ref

    def release(self, which: NDArray[np.bool_], mode: str = "loiter") -> None:
        """Hand the selected aircraft to their autopilot's loiter.

        ``"loiter"``: a constant bank ``loiter_bank`` (counter-clockwise circle);
        ``"rtl"``: an orbit of radius v0^2 / (g tan(loiter_bank)) about the aircraft's
        initial position, followed with the orbit law of Beard & McLain §10.3.
        """
        if mode not in RELEASE_MODES:
            raise ConfigError("mode", f"unknown hand-off mode {mode!r}; admissible: "
                                      f"{list(RELEASE_MODES)}")
        w = _as_vector(which, self.n_vehicles, "which", dtype=bool)
        self.released |= w
        self.release_mode[w] = mode

    def advance(self, t: float) -> None:
        """Step every FDM (and its autopilot) to time ``t`` (s); raises on a lost aircraft.

        Each step samples the flow at every aircraft's position, runs the autopilot
        (compiled, all aircraft at once), writes wind and commands, runs each FDM and
        reads its state back through cached property nodes.
        """
        steps = int(round((float(t) - self.time) / self.dt))
        with _quiet_jsbsim(self.log):
            self._run_steps(max(steps, 0))

    def _run_steps(self, steps: int) -> None:
        setters, getters, fdms = self._setters, self._getters, self._fdms
        n = self.n_vehicles
        G, trim, trim_surf, limit = self._G, self._trim_rows, self._trim_surfaces, self._limit
        integ, meas, ctl, out = self._integ, self._meas, self._ctl, self._out
        ref = self._ref
        h0, dt = self.origin[2], self.dt
        lat0, lon0, k_e, k_n = self._frame
        a_wind = dt / self._tau_wind
        calm = np.zeros(n, dtype=complex)
        steady = self.flow is None or type(self.flow) is UniformFlow
        wind = calm if self.flow is None else self._wind(self.position, self.time)
        released = bool(self.released.any())
        for _ in range(steps):
            if not steady:
                wind = self._wind(self.position, self.time)
            if released:
                ref[0] = self._bank_reference()
            _control_step(G, trim, trim_surf, limit, ref, self._x, h0, integ, dt, wind, meas,
                          ctl, out)
            for s, v in zip(setters, out.ravel().tolist(), strict=True):
                s(v)
            for f in fdms:
                f.run()
            self.time += dt
            self._x = np.array([g() for g in getters]).reshape(n, len(_READ))
            code = _observe_step(self._x, lat0, lon0, k_e, k_n, a_wind, self.position,
                                 self.wind_estimate, self.alpha_stall, self._stall_time, dt)
            if code:
                self._raise_lost(code)

    def set_hold(self, quantity: str, value: float) -> bool:
        """The holds are trimmed when the plant is built and not re-targeted here: True
        when every aircraft already holds ``value`` of ``quantity`` (``"airspeed"`` m/s,
        ``"altitude"`` m) to within 0.5, else False."""
        ref = {"airspeed": self.airspeed_ref, "altitude": self.altitude_ref}.get(quantity)
        if ref is None:
            return False
        return bool(np.all(np.abs(np.asarray(ref, dtype=float) - value) < 0.5))

    def close(self) -> None:
        """Release the FDMs and remove the temporary directory (again: nothing to do)."""
        self._fdms = []
        self._getters = []
        self._setters = []
        self._tmp.cleanup()

    def __enter__(self) -> JSBSimPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----------------------------------------------------------------- internals

    def _bank_reference(self) -> NDArray[np.float64]:
        ref = self.bank_ref.copy()
        loiter = self.released & (self.release_mode == "loiter")
        ref[loiter] = -self.loiter_bank
        rtl = self.released & (self.release_mode == "rtl")
        if rtl.any():
            ref[rtl] = -self._orbit_bank(rtl)
        return ref

    def _orbit_bank(self, sel: NDArray[np.bool_]) -> NDArray[np.float64]:
        # Orbit following (Beard & McLain §10.3), counter-clockwise: course command
        # gamma_c = angle(r - c) + pi/2 + atan(k (d - R) / R), then a course-hold bank.
        x = self._x.T
        v0 = self.airspeed_ref[sel]
        radius = v0**2 / (GRAVITY * math.tan(self.loiter_bank))
        rel = self.position[sel] - self._home[sel]
        d = np.abs(rel)
        gamma_c = np.angle(rel) + math.pi / 2 + np.arctan(2.0 * (d - radius) / radius)
        vg = (x[_VE][sel] + 1j * x[_VN][sel]) * _FT
        err = np.angle(np.exp(1j * (gamma_c - np.angle(vg))))
        ff = np.arctan(v0**2 / (GRAVITY * radius))
        return np.clip(ff + 1.5 * err, -self.bank_limit, self.bank_limit)

    def _raise_lost(self, code: int) -> None:
        """Raise the error ``_observe_step``'s ``code`` stands for, naming aircraft and time
        (:attr:`~flowfleet.core.errors.RunFailure.aircraft`: the loop names its run and
        vehicle)."""
        x = self._x.T
        t = float(self.time)
        if code == 1 or not np.all(np.isfinite(x)):
            k = int(np.flatnonzero(~np.all(np.isfinite(x), axis=0))[0])
            raise DivergenceError(RunFailure(
                "diverged", "became non-finite", "flight model state", time=t, aircraft=k,
                description=f"aircraft {k} ({self.aircraft}): the flight model returned a "
                            f"non-finite state at t = {self.time:.3f} s"))
        hagl = x[_HAGL] * _FT
        if np.any(hagl <= GROUND_CLEARANCE):
            k = int(np.argmin(hagl))
            raise VehicleLostError(RunFailure(
                "vehicle lost", "hit the ground", "height above the terrain", time=t,
                aircraft=k, value=float(hagl[k]), limit=GROUND_CLEARANCE,
                description=f"aircraft {k} ({self.aircraft}) hit the ground at "
                            f"t = {self.time:.2f} s (centre of gravity "
                            f"{hagl[k]:.2f} m above the terrain, less than "
                            f"{GROUND_CLEARANCE:g} m)"))
        if np.any(self._stall_time >= 0.5):
            k = int(np.argmax(self._stall_time))
            rate = abs(self._turn_rate()[k])
            what = "spins" if rate > 1.0 else "stalls"
            raise VehicleLostError(RunFailure(
                "vehicle lost", what, "angle of attack", time=t, aircraft=k,
                value=float(x[_ALPHA][k]), limit=float(self.alpha_stall), description=(
                    f"aircraft {k} ({self.aircraft}) {what} at t = {self.time:.2f} s: angle "
                    f"of attack {math.degrees(x[_ALPHA][k]):.1f} deg above its stall angle "
                    f"{math.degrees(self.alpha_stall):.1f} deg for 0.5 s"
                    + (f", yaw rate {rate:.2f} rad/s" if what == "spins" else ""))))
        if np.any(np.abs(x[_PHI]) > math.pi / 2):
            k = int(np.argmax(np.abs(x[_PHI])))
            raise VehicleLostError(RunFailure(
                "vehicle lost", "lost control", "bank", time=t, aircraft=k,
                value=float(-x[_PHI][k]), limit=math.pi / 2,
                description=f"aircraft {k} ({self.aircraft}) lost control at "
                            f"t = {self.time:.2f} s: bank "
                            f"{math.degrees(-x[_PHI][k]):.0f} deg beyond 90 deg"))
