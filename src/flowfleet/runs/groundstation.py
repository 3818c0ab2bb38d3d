"""A ground-station scenario end to end: validated config -> plant, link, station -> Dataset.

:func:`run_groundstation` is what ``flowfleet run hil7.9`` calls for a scenario with a
``[loop]`` table. It checks the conditions of ch. 7 before any work — the wind below
every airspeed (2.4), the airspeeds inside the aircraft's envelope, the bank a circle
needs in the wind within the bank limit (7.11), Lemma 1 (3.15) per airspeed for
time-splay — builds the plant (``aircraft.plant``), the link and the station, flies the
loop (:func:`flowfleet.groundstation.loop.run_loop`) and packs the samples into a result Dataset
in
the conventions of :mod:`flowfleet.results.dataset` plus the ch. 7 variables. A bank sweep
(``loop.experiment = "bank_sweep"``, hil7.6) flies each aircraft at one constant bank
and compares the measured turn rate with (7.6).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from flowfleet.aircraft.bank import check_bank_feasible, turn_rate_from_bank
from flowfleet.config import ScenarioConfig
from flowfleet.config.builders import build_controller, initial_conditions
from flowfleet.config.groundstation import GroundStationConfig
from flowfleet.config.schema.control import graph_spec
from flowfleet.config.tables import coupling_from_config
from flowfleet.core.errors import ConfigError, DivergenceError, FeasibilityError, RunFailure
from flowfleet.engines.divergence import LoopGuard
from flowfleet.groundstation.link import TelemetryLink
from flowfleet.groundstation.loop import LoopRecord, run_loop
from flowfleet.groundstation.observer import OBSERVER_SUBSTEP
from flowfleet.groundstation.plants.base import GRAVITY, Plant
from flowfleet.groundstation.plants.particle import ParticleAircraft, ParticlePlant
from flowfleet.groundstation.settings import loop_attrs
from flowfleet.groundstation.station import GroundStation, wind_parameters
from flowfleet.laws import TimeSplayController, feasibility, splay_gains
from flowfleet.laws.phase import equal_period_curvatures
from flowfleet.models.flows import Flow, UniformFlow

__all__ = ["GroundStationRun", "groundstation_settings", "build_groundstation", "build_plant",
           "prepare_groundstation",
           "run_groundstation", "run_bank_sweep", "loop_guard", "LoopSamples", "loop_hook"]


@dataclass
class GroundStationRun:
    """Everything a ground-station run needs, built and checked."""

    plant: Plant
    link: TelemetryLink
    station: GroundStation
    flow: Flow
    verdict: str
    airspeeds: NDArray[np.float64]     # (N,)
    #: The scenario's ground-station settings, as built once for this run.
    gs: GroundStationConfig
    guard: LoopGuard | None = None


def groundstation_settings(cfg: ScenarioConfig) -> GroundStationConfig:
    """``cfg``'s ground-station settings (built once per config object, see
    :func:`flowfleet.config.groundstation.groundstation_config`); a ConfigError for a
    scenario without a ``[loop]`` table."""
    gs = cfg.groundstation
    if gs is None:
        raise ConfigError("loop", "not a ground-station scenario (it has no [loop] table)")
    return gs


def _wind_bound(flow: Flow, r0: NDArray) -> tuple[float, str]:
    """Largest wind speed to check against: the exact supremum, a bound, or the start."""
    sup = flow.sup_speed()
    if sup is not None:
        return float(sup), "sup |f|"
    bound = getattr(flow, "speed_bound", None)
    if bound is not None:
        return float(bound()), "a bound of |f|"
    parts = getattr(flow, "parts", None)
    if parts is not None:
        total = 0.0
        for p in parts:
            value, _ = _wind_bound(p, r0)
            total += value
        return total, "a bound of |f|"
    return float(np.max(np.abs(flow.velocity(r0, 0.0)))), "|f| at the start"


def build_plant(cfg: ScenarioConfig, flow: Flow, r0: NDArray, theta0: NDArray,
                runs: int | None = None, vehicles: NDArray | None = None, *,
                gs: GroundStationConfig | None = None) -> Plant:
    """The plant ``aircraft.plant`` names, with ``runs * N`` vehicles (flat arrays).

    ``r0`` and ``theta0`` are the initial positions and headings relative to the air,
    shape ``(runs, N)``. A JSBSim plant takes courses: each is the course of the heading
    in the wind at the aircraft at t = 0, (2.7). With ``aircraft.similar_airspeed`` the
    JSBSim aircraft fly dynamically similar
    (:class:`~flowfleet.groundstation.plants.similar.SimilarPlant`)
    and the loop sees them in the scenario's units. Each run's noise (the particle's
    wander and telemetry noise, JSBSim's turbulence seeds) comes from its own stream
    (:mod:`flowfleet.core.streams`), so run j is the same whatever the batch size.
    ``vehicles`` (flat indices) builds only those vehicles (a simulated MAVLink vehicle
    flies one of a scenario's aircraft). ``gs`` is ``cfg``'s ground-station settings
    (default :func:`groundstation_settings`).
    """
    from flowfleet.core.streams import PLANT, TURBULENCE, RunStreams, run_seeds

    gs = groundstation_settings(cfg) if gs is None else gs
    a = gs.aircraft
    runs = cfg.fleet.runs if runs is None else int(runs)
    n = cfg.fleet.n_vehicles
    sel = slice(None) if vehicles is None else np.asarray(vehicles, dtype=int)
    per_run = n if vehicles is None else len(sel)
    r = np.asarray(r0, dtype=complex).reshape(-1)[sel]
    theta = np.asarray(theta0, dtype=float).reshape(-1)[sel]

    def tile(values: tuple[float, ...]) -> NDArray:
        return np.tile(np.asarray(values, dtype=float), runs)[sel]

    if a.plant == "jsbsim":
        try:
            from flowfleet.groundstation.plants.jsbsim import JSBSimPlant, Turbulence
        except ImportError as exc:  # pragma: no cover - jsbsim is a dependency
            raise ConfigError("aircraft.plant",
                              f"the JSBSim plant is not available in this installation "
                              f"({exc}); admissible here: plant = \"particle\"") from None
        from flowfleet.groundstation.plants.similar import ScaledFlow, SimilarPlant

        t = a.table
        v = tile(a.airspeeds)
        course = np.angle(v * np.exp(1j * theta) + np.asarray(flow.velocity(r, 0.0)))
        k = 1.0 if t.similar_airspeed is None else t.similar_airspeed / cfg.fleet.speed
        turbulence = (None if t.turbulence is None else
                      Turbulence(t.turbulence.kind, k * t.turbulence.wind_at_20ft,
                                 t.turbulence.severity))
        seeds = np.concatenate([s.generate_state(n) for s in
                                run_seeds(cfg.fleet.seed, runs, TURBULENCE)])[sel]
        ap = t.autopilot
        designs = (None if ap is None else
                   [d.build() for d in ap] * runs if isinstance(ap, list) else ap.build())
        if isinstance(designs, list):
            designs = [designs[i] for i in np.arange(len(designs))[sel]]
        inner = JSBSimPlant(k**2 * r, course, k * v, tile(a.altitude),
                            flow=flow if k == 1.0 else ScaledFlow(flow, k), aircraft=t.model,
                            bank_limit=a.bank_limit, turbulence=turbulence,
                            seed=seeds, fdm_rate=t.fdm_rate, origin=tuple(t.origin),
                            wind_filter_time=k * t.wind_filter_time,
                            loiter_bank=math.radians(t.loiter_bank), design=designs)
        return inner if k == 1.0 else SimilarPlant(inner, k)
    params = ParticleAircraft(
        airspeed=tile(a.airspeeds), altitude=tile(a.altitude),
        bank_time_constant=a.bank_time_constant, bank_limit=a.bank_limit,
        wind_time_constant=a.wind_time_constant, wind_estimate_start=a.wind_estimate_start,
        airspeed_oscillation=tile(a.airspeed_oscillation), airspeed_period=a.airspeed_period,
        airspeed_noise=tile(a.airspeed_noise), altitude_noise=tile(a.altitude_noise),
        noise_time=a.noise_time, turn_rate_noise=tile(a.turn_rate_noise),
        position_noise=tile(a.position_noise), loiter_radius=a.loiter_radius,
        loiter_gain=a.loiter_gain)
    return ParticlePlant(flow, r, theta, params, dt=cfg.simulation.dt,
                         rng=RunStreams(run_seeds(cfg.fleet.seed, runs, PLANT), per_run),
                         check_flow=cfg.checks.flow_check)


def _controller(cfg: ScenarioConfig, gs: GroundStationConfig, flow: Flow, airspeeds: NDArray,
                r0: NDArray):
    c = cfg.control
    if "timesplay" not in c.law:
        return build_controller(cfg, flow)
    n = cfg.fleet.n_vehicles
    eta0, omega_flow, xi0 = wind_parameters(flow, complex(np.mean(r0)))
    for k, v0 in enumerate(airspeeds):
        try:
            feasibility.check_lemma1(c.omega0, eta0, omega_flow, float(v0),
                                     field="control.omega0")
        except FeasibilityError as exc:
            raise FeasibilityError(exc.field, f"aircraft {k} (airspeed {v0:g} m/s): "
                                              f"{exc.message}") from None
    omega0: float | NDArray = c.omega0
    if gs.loop.splay_radii == "equal_periods":
        # beyond the dissertation: each on the radius of the fastest one's period (3.20)
        try:
            omega0 = equal_period_curvatures(c.omega0, eta0, omega_flow, airspeeds)
        except ValueError as exc:
            raise FeasibilityError("loop.splay_radii", str(exc)) from None
    informed = None
    if c.center is not None:
        informed = np.zeros(n)
        informed[list(cfg.informed)] = 1.0
    return TimeSplayController(omega0, c.gain, coupling_from_config(graph_spec(c.graph), n,
                                                                      "control.graph"),
                               eta0=eta0, Omega=omega_flow, xi0=xi0,
                               phase_gains=splay_gains(n, c.phase_gain, c.harmonics),
                               v0=airspeeds, center=c.center, informed=informed)


def build_groundstation(cfg: ScenarioConfig,
                        plant_factory: Callable[[], Plant] | None = None,
                        link_factory: Callable[[Plant], Any] | None = None, *,
                        gs: GroundStationConfig | None = None) -> GroundStationRun:
    """Check the scenario's ch. 7 conditions and build plant, link and station.

    ``plant_factory`` and ``link_factory`` (called after every check passed) replace the
    scenario's plant and its modelled link, e.g. by real aircraft over MAVLink
    (:mod:`flowfleet.groundstation.mavlink`). ``gs`` is ``cfg``'s ground-station settings
    (default :func:`groundstation_settings`); the run carries them (``run.gs``).

    Raises
    ------
    ConfigError, FeasibilityError
        (exit 2, before any work) for a wind as fast as an airspeed, a radius the bank
        limit cannot fly in the wind (7.11), a time-splay circle that breaks Lemma 1, or an
        unavailable plant.
    """
    gs = groundstation_settings(cfg) if gs is None else gs
    flow = cfg.flow.build()
    airspeeds = np.asarray(gs.aircraft.airspeeds, dtype=float)
    r0, th0 = initial_conditions(cfg)
    wind, how = _wind_bound(flow, r0)
    slowest = float(np.min(airspeeds))
    if cfg.checks.flow_check and wind >= slowest:
        raise ConfigError("flow", f"moderate-flow assumption |f| < v0 of (2.4) violated: "
                                  f"{how} = {wind:.6g} m/s >= the slowest airspeed "
                                  f"{slowest:.6g} m/s (aircraft {int(np.argmin(airspeeds))}); "
                                  f"admissible: wind < {slowest:.6g} m/s (set checks."
                                  "flow_check = false to run anyway)")
    radius = 1.0 / abs(cfg.control.omega0)
    fastest = int(np.argmax(airspeeds))
    try:
        need = check_bank_feasible(
            radius, float(airspeeds[fastest]), min(wind, 0.999 * slowest), gs.loop.bank_max,
            fields={"radius": "control.radius", "bank_max": "loop.bank_max",
                    "airspeed": "aircraft.airspeed", "wind": "flow"},
            who=f"aircraft {fastest}")
        verdict = (f"(7.11): the {radius:g} m circle needs up to {math.degrees(need):.3g} deg "
                   f"of bank at {airspeeds[fastest]:g} m/s in {wind:.3g} m/s wind ({how}); "
                   f"limit {math.degrees(gs.loop.bank_max):g} deg")
    except FeasibilityError:
        if not cfg.checks.allow_infeasible:
            raise
        verdict = "(7.11) violated: run anyway (checks.allow_infeasible = true)"
    controller = _controller(cfg, gs, flow, airspeeds, r0)
    plant = build_plant(cfg, flow, r0, th0, gs=gs) if plant_factory is None else plant_factory()
    try:
        limit = plant.bank_limit
        if limit is not None and gs.loop.bank_max > limit + 1e-12:
            raise ConfigError("loop.bank_max", f"the loop's bank limit "
                                               f"{math.degrees(gs.loop.bank_max):g} deg is beyond "
                                               f"the aircraft's {math.degrees(limit):.4g} deg "
                                               f"({gs.aircraft.model or gs.aircraft.plant}); "
                                               f"admissible: <= {math.degrees(limit):.4g} deg")
        if gs.loop.wind == "observer" and plant.telemetry().heading is None:
            raise ConfigError("loop.wind", "the ch. 4 observer (4.2) needs each vehicle's "
                                           "heading theta, which this plant does not report; "
                                           "use \"autopilot\" or \"known\"")
    except ConfigError:
        plant.close()
        raise
    from flowfleet.core.streams import LINK, RunStreams, run_seeds

    runs, n = cfg.fleet.runs, cfg.fleet.n_vehicles
    if link_factory is not None:
        link = link_factory(plant)
    else:
        link = TelemetryLink(gs.link, runs * n,
                             RunStreams(run_seeds(cfg.fleet.seed, runs, LINK), n),
                             vehicles_per_run=n)
    station = GroundStation(controller, gs.loop, runs, n, flow, np.tile(airspeeds, runs))
    guard = loop_guard(cfg, r0, gs)
    return GroundStationRun(plant, link, station, flow, verdict, airspeeds, gs, guard)


def loop_guard(cfg: ScenarioConfig, r0: NDArray, gs: GroundStationConfig | None = None
               ) -> LoopGuard:
    """The divergence guard of a ground-station run, with the likely causes it can name.

    The box is ``simulation.runaway_factor`` formation scales about each run's start; the
    hints quote the RK4 stability limit (:mod:`flowfleet.engines.stability`) of the per-vehicle
    observer (4.3)/(4.17), integrated between packets in substeps of up to
    :data:`~flowfleet.groundstation.observer.OBSERVER_SUBSTEP` s, when its gains pass it.
    """
    from flowfleet.engines.stability import observer_step_limit

    gs = groundstation_settings(cfg) if gs is None else gs
    c = cfg.control
    hints = {
        "runaway": "Likely cause: the loop no longer steers it (stale data with loop.on_stale "
                   "= \"level\" and no loiter hand-off, loop.loiter_after = inf, or commands "
                   "lost), or a law the aircraft cannot follow at this bank limit.",
        "command": "Likely cause: a wind, position or speed the law cannot use (check the "
                   "telemetry the plant reports) or gains that make (2.11) or (7.7) overflow.",
    }
    obs = gs.loop.observer
    if gs.loop.wind == "observer" and obs is not None:
        limit, eig = observer_step_limit(obs.K1, obs.K2, obs.Omega)
        text = ", ".join(f"{complex(e).real:.4g}{complex(e).imag:+.4g}i" for e in eig)
        if math.isfinite(limit) and limit < OBSERVER_SUBSTEP:
            hints["observer"] = (
                f"Likely cause: observer error dynamics (4.3) with K1 = {obs.K1:.4g}, K2 = "
                f"{obs.K2:.4g} (eigenvalues {text}) are integrated stably by RK4 only for "
                f"steps <= {limit:.4g} s, and the ground station integrates them between "
                f"packets in steps of up to {OBSERVER_SUBSTEP:g} s: use gentler gains "
                "(loop.observer.K2).")
        else:
            hints["observer"] = (f"The observer's RK4 limit holds (steps <= {limit:.4g} s, "
                                 f"eigenvalues {text}); check the packets it is fed.")
    return LoopGuard(np.asarray(r0).reshape(-1), cfg.fleet.n_vehicles, 1.0 / abs(c.omega0),
                     center=c.center, runaway_factor=cfg.simulation.runaway_factor,
                     hints=hints)


def _var(data, dims, units: str, long_name: str) -> xr.Variable:
    return xr.Variable(dims, np.asarray(data), {"units": units, "long_name": long_name})


#: Ch. 7 variables of a loop Dataset: name -> (record key, units, long name).
_CH7_VARIABLES = {
    "bank": ("bank", "rad", "bank angle phi, measured (> 0 counter-clockwise)"),
    "bank_command": ("bank_command", "rad", "bank command phi_C sent (7.9); NaN: none"),
    "bank_approx": ("bank_approx", "rad", "approximate bank phi_A (7.7)"),
    "bank_pid": ("bank_pid", "rad", "PID correction phi_P (7.8)"),
    "turn_rate": ("turn_rate", "rad s-1", "measured turn rate u~ (heading rate)"),
    "turn_rate_desired": ("u", "rad s-1", "desired turn rate u (2.11)"),
    "airspeed": ("airspeed", "m s-1", "airspeed v0"),
    "altitude": ("altitude", "m", "altitude"),
    "data_age": ("data_age", "s", "age of the newest packet at the ground station"),
    "stale": ("stale", "1", "1 where the ground station's data is stale"),
    "released": ("released", "1", "1 while handed to the autopilot's loiter"),
    "link_down": ("link_down", "1", "1 during a link outage"),
    "stamp": ("stamp", "s", "the vehicle's time stamp"),
}
_COUNTERS = {
    "sent": "packets_sent", "lost": "packets_lost", "late": "packets_late",
    "out_of_order": "packets_out_of_order", "superseded": "packets_superseded",
    "stamp_missing": "stamps_missing", "stamp_wrong": "stamps_wrong",
    "commands_sent": "commands_sent", "commands_lost": "commands_lost",
    "stale_ticks": "stale_ticks", "ticks_at_limit": "ticks_at_bank_limit",
    "releases": "releases", "reengagements": "reengagements", "ticks": "ticks",
    "stamp_fallbacks": "stamp_fallbacks",
}


def _dataset(rec: LoopRecord, cfg: ScenarioConfig, run: GroundStationRun) -> xr.Dataset:
    from flowfleet.engines.simulation import Trajectory
    from flowfleet.results.dataset import to_dataset

    runs, n = cfg.fleet.runs, cfg.fleet.n_vehicles
    shp = (rec.time.size, runs, n)

    def cube(key: str) -> NDArray:
        return rec.values[key].reshape(shp)

    r = cube("x") + 1j * cube("y")
    traj = Trajectory(time=rec.time, r=r, theta=cube("theta"), nu=cube("nu"), u=cube("u"),
                      lyapunov=rec.lyapunov,
                      psi=None if rec.psi is None else rec.psi.reshape(shp),
                      flow=cube("flow"), wall_time_s=rec.wall_time_s, n_steps=rec.n_steps,
                      rhs_evaluations=rec.n_steps,
                      peak_turn_rate=(None if rec.peak_turn_rate is None else
                                      rec.peak_turn_rate.reshape(runs, n).max(axis=1)))
    ds = to_dataset(traj, cfg, run.verdict)
    tv = ("time", "run", "vehicle")
    gamma, speed = cube("gamma"), cube("speed")
    e = np.exp(1j * gamma)
    omega0 = run.station.curvatures0.reshape(runs, n)                      # per vehicle
    c = r + 1j * e / omega0                                                 # (3.1)
    ds["gamma"] = _var(gamma, tv, "rad", "inertial course gamma (2.7)")
    ds["speed"] = _var(speed, tv, "m s-1", "ground speed s (7.2)")
    ds["center_x"] = _var(c.real, tv, "m", "circle center c, east (3.1)")
    ds["center_y"] = _var(c.imag, tv, "m", "circle center c, north (3.1)")
    for name, (key, units, long_name) in _CH7_VARIABLES.items():
        ds[name] = _var(cube(key), tv, units, long_name)
    w = cube("wind_used")
    ds["wind_estimate_x"] = _var(w.real, tv, "m s-1", "wind used by the ground station, east")
    ds["wind_estimate_y"] = _var(w.imag, tv, "m s-1", "wind used by the ground station, north")
    for key, name in _COUNTERS.items():
        ds[name] = _var(cube(f"count_{key}"), tv, "1", f"cumulative {name.replace('_', ' ')}")
    gs = run.gs
    lk = gs.link
    a = gs.aircraft
    ds.attrs.update({
        "method": "groundstation", "plant": a.plant, "experiment": "formation",
        "aircraft_model": a.model or "", "v0": float(np.mean(run.airspeeds)),
        "airspeeds": run.airspeeds,
        "u_max": float(turn_rate_from_bank(gs.loop.bank_max, np.min(run.airspeeds), GRAVITY)),
        "bank_limit_deg": math.degrees(run.plant.bank_limit or a.bank_limit or 0.0),
        "link_rate": lk.rate, "link_latency": lk.latency, "link_jitter": lk.jitter,
        "link_loss": lk.loss.kind, "link_mean_loss": lk.loss.mean_loss,
        "link_uplink_latency": lk.uplink_latency,
        "link_outages": np.array([[o.start, o.end] for o in lk.outages], dtype=float).reshape(-1),
        "metrics_after": gs.metrics_after, "reconverge_tolerance": gs.reconverge_tolerance,
        **loop_attrs(gs.loop),
    })
    return ds


def prepare_groundstation(cfg: ScenarioConfig) -> GroundStationRun | None:
    """Every check of a ground-station scenario that comes before any work (exit 2).

    Returns the built :class:`GroundStationRun` (its plant open: fly it with
    :func:`run_groundstation` or close it), or None for a bank sweep, whose checks need
    no plant.
    """
    gs = groundstation_settings(cfg)
    if gs.experiment == "bank_sweep":
        _check_bank_sweep(cfg, gs)
        return None
    return build_groundstation(cfg, gs=gs)


def run_groundstation(cfg: ScenarioConfig, progress: bool = False,
                      prepared: GroundStationRun | None = None,
                      on_sample: Callable[[Any], None] | None = None) -> xr.Dataset:
    """Fly a ground-station scenario (or its bank sweep) and return the result Dataset.

    ``prepared`` is the output of :func:`prepare_groundstation` when the caller built it
    already (its plant is closed here, whatever happens). ``on_sample`` is called after
    each recorded sample of the loop with a :class:`flowfleet.runs.groundstation.LoopSamples` of the
    samples so far (e.g. the live page).

    Raises
    ------
    DivergenceError
        A non-finite state, estimate or command, or an aircraft that ran away (exit 4).
    FlowSpeedError, VehicleLostError
        A wind as fast as an aircraft (exit 3), a lost aircraft (exit 5).
    """
    gs = groundstation_settings(cfg) if prepared is None else prepared.gs
    if gs.experiment == "bank_sweep":
        return run_bank_sweep(cfg, progress, gs=gs)
    run = build_groundstation(cfg, gs=gs) if prepared is None else prepared
    bar, callback = _progress(cfg, progress)
    sim = cfg.simulation
    try:
        rec = run_loop(run.plant, run.link, run.station, t_final=sim.t_final, dt=sim.dt,
                       sample_dt=sim.sample_dt if sim.sample_dt is not None else sim.dt,
                       flow=run.flow, progress=callback, guard=run.guard,
                       on_sample=loop_hook(on_sample, cfg, run))
    finally:
        run.plant.close()
        if bar is not None:
            bar.close()
    return _dataset(rec, cfg, run)


def _progress(cfg: ScenarioConfig, progress: bool):
    if not progress:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=cfg.simulation.t_final, unit="s(sim)", desc=cfg.name, leave=False,
               mininterval=0.5, disable=None)

    def callback(t: float) -> None:
        bar.update(min(t, cfg.simulation.t_final) - bar.n)

    return bar, callback


def run_bank_sweep(cfg: ScenarioConfig, progress: bool = False, *,
                   gs: GroundStationConfig | None = None) -> xr.Dataset:
    """hil7.6: each aircraft holds one bank; measured turn rate against (7.6), per wind.

    The N aircraft of ``[fleet]`` fly banks evenly spaced over ``loop.sweep_banks_deg``;
    each wind of ``loop.sweep_winds`` is one run. The measured turn rate is the mean of
    the reported turn rate over the second half of ``simulation.t_final`` (after the
    transient), compared with ``g tan(phi) / v_a`` (7.6) at the mean measured airspeed.
    ``gs`` is ``cfg``'s ground-station settings (default :func:`groundstation_settings`).
    """
    import time

    gs = groundstation_settings(cfg) if gs is None else gs
    n = cfg.fleet.n_vehicles
    banks = _check_bank_sweep(cfg, gs)
    sim = cfg.simulation
    steps = max(1, round(sim.t_final / sim.dt))
    every = max(1, round((sim.sample_dt if sim.sample_dt is not None else sim.dt) / sim.dt))
    series: dict[str, list[NDArray]] = {k: [] for k in ("x", "y", "theta", "gamma", "bank",
                                                        "turn_rate", "airspeed", "altitude")}
    start = time.perf_counter()
    positions = 1000.0 * np.arange(n) + 0j            # far apart; they do not interact
    for w in gs.sweep_winds:
        plant = build_plant(cfg, UniformFlow(w), positions.reshape(1, n), np.zeros((1, n)),
                            runs=1, gs=gs)
        rows: dict[str, list[NDArray]] = {k: [] for k in series}
        try:
            plant.command_bank(banks)
            for k in range(steps + 1):
                if k:
                    plant.advance(k * sim.dt)
                if k % every == 0:
                    tel = plant.telemetry()
                    rows["x"].append(tel.position.real)
                    rows["y"].append(tel.position.imag)
                    gamma = np.asarray(tel.course, dtype=float)
                    rows["gamma"].append(gamma)
                    if tel.heading is not None:
                        rows["theta"].append(np.asarray(tel.heading, dtype=float))
                    else:  # (2.5)-(2.6) with the sweep's wind
                        rows["theta"].append(np.angle(tel.ground_speed * np.exp(1j * gamma) - w))
                    for key in ("bank", "turn_rate", "airspeed", "altitude"):
                        rows[key].append(np.asarray(getattr(tel, key), dtype=float))
                    _sweep_finite(k * sim.dt, w, rows)
        finally:
            plant.close()
        for key in series:
            series[key].append(np.stack(rows[key]))
    wall = time.perf_counter() - start
    time_axis = np.arange(series["x"][0].shape[0]) * every * sim.dt
    cube = {k: np.stack(v, axis=1) for k, v in series.items()}       # (time, wind, vehicle)
    late = time_axis >= 0.5 * time_axis[-1]
    measured = cube["turn_rate"][late].mean(axis=0)
    va = cube["airspeed"][late].mean(axis=0)
    predicted = turn_rate_from_bank(banks[None, :], va, GRAVITY)     # (7.6)
    tv = ("time", "run", "vehicle")
    data = {
        "x": _var(cube["x"], tv, "m", "position, east"),
        "y": _var(cube["y"], tv, "m", "position, north"),
        "theta": _var(cube["theta"], tv, "rad", "heading relative to the air theta"),
        "gamma": _var(cube["gamma"], tv, "rad", "course over the ground gamma (2.7)"),
        "bank": _var(cube["bank"], tv, "rad", "bank angle phi, measured"),
        "turn_rate": _var(cube["turn_rate"], tv, "rad s-1", "measured turn rate"),
        "airspeed": _var(cube["airspeed"], tv, "m s-1", "airspeed"),
        "altitude": _var(cube["altitude"], tv, "m", "altitude"),
        "bank_commanded": _var(banks, ("vehicle",), "rad", "commanded bank"),
        "measured_turn_rate": _var(measured, ("run", "vehicle"), "rad s-1",
                                   "mean measured turn rate after the transient"),
        "predicted_turn_rate": _var(predicted, ("run", "vehicle"), "rad s-1",
                                    "coordinated-turn rate g tan(phi)/v0 (7.6)"),
    }
    winds = np.array(gs.sweep_winds, dtype=complex)
    attrs = _sweep_attrs(cfg, gs, winds, wall, steps)
    coords = {"time": ("time", time_axis, {"units": "s", "long_name": "time"}),
              "run": ("run", np.arange(winds.size)), "vehicle": ("vehicle", np.arange(n))}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _check_bank_sweep(cfg: ScenarioConfig, gs: GroundStationConfig) -> NDArray:
    """The bank sweep's conditions (exit 2 before any work); returns its banks (rad)."""
    n = cfg.fleet.n_vehicles
    banks = np.linspace(gs.sweep_banks[0], gs.sweep_banks[1], n)
    airspeeds = np.asarray(gs.aircraft.airspeeds)
    for w in gs.sweep_winds:
        if abs(w) >= np.min(airspeeds):
            raise ConfigError("loop.sweep_winds", f"wind {abs(w):g} m/s is not below the "
                                                  f"slowest airspeed {np.min(airspeeds):g} "
                                                  "m/s (2.4)")
    limit = gs.aircraft.bank_limit
    if limit is not None and np.any(np.abs(banks) > limit):
        raise ConfigError("loop.sweep_banks", f"banks up to "
                                              f"{math.degrees(np.max(np.abs(banks))):g} deg "
                                              "exceed the aircraft's bank limit "
                                              f"{math.degrees(limit):g} deg (aircraft.bank_max)")
    return banks


def _sweep_finite(t: float, wind: complex, rows: dict[str, list[NDArray]]) -> None:
    """The newest sample of a bank sweep is finite; else DivergenceError (exit 4)."""
    for key, values in rows.items():
        bad = ~np.isfinite(values[-1])
        if bad.any():
            k = int(np.argmax(bad))
            raise DivergenceError(RunFailure(
                "diverged", "became non-finite", key, time=float(t), aircraft=k,
                description=f"the bank sweep diverged at t = {t:.6g} s in the "
                            f"{abs(wind):g} m/s wind, aircraft {k}: {key} became "
                            "non-finite. Nothing was published."))


def _sweep_attrs(cfg: ScenarioConfig, gs: GroundStationConfig, winds: NDArray, wall: float,
                 steps: int) -> dict[str, Any]:
    from datetime import UTC, datetime

    from flowfleet import __version__

    return {
        "title": cfg.title, "scenario": cfg.name, "figure": cfg.figure,
        "experiment": "bank_sweep", "plant": gs.aircraft.plant,
        "aircraft_model": gs.aircraft.model or "", "n_vehicles": cfg.fleet.n_vehicles,
        "runs": int(winds.size), "seed": cfg.fleet.seed,
        "sweep_wind_x": winds.real, "sweep_wind_y": winds.imag,
        "airspeeds": np.asarray(gs.aircraft.airspeeds, dtype=float),
        "bank_limit_deg": (math.degrees(gs.aircraft.bank_limit)
                           if gs.aircraft.bank_limit is not None else -1.0),
        "dt": cfg.simulation.dt, "n_steps": steps, "wall_time_s": wall,
        "method": "groundstation", "flowfleet_version": __version__,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "scenario_json": cfg.to_json(),
        "Conventions": "CF-1.8",
    }


@dataclasses.dataclass(frozen=True)
class LoopSamples:
    """What the ground-station loop hands its ``on_sample`` hook (via :func:`loop_hook`):
    its samples so far and how to pack them into the run's Dataset.

    Attributes
    ----------
    record : flowfleet.groundstation.loop.LoopRecord
        The samples so far: ``record.time`` holds them, the other arrays their rows
        ``:len(record.time)`` (views of the loop's arrays).
    cfg : ScenarioConfig
        The scenario flown.
    run : flowfleet.runs.groundstation.GroundStationRun
        Its plant, link and station.
    """

    record: Any
    cfg: Any
    run: Any

    @property
    def time(self) -> np.ndarray:
        """Times of the samples so far (s)."""
        return self.record.time

    def dataset(self, lo: int, hi: int) -> xr.Dataset:
        """The result Dataset of the samples ``lo:hi``, packed as a finished run's is."""
        rec, sl = self.record, slice(lo, hi)
        part = dataclasses.replace(
            rec, time=rec.time[sl], values={k: v[sl] for k, v in rec.values.items()},
            lyapunov={k: v[sl] for k, v in rec.lyapunov.items()},
            psi=None if rec.psi is None else rec.psi[sl])
        return _dataset(part, self.cfg, self.run)


def loop_hook(on_sample: Callable[[LoopSamples], None] | None, cfg: Any, run: Any
              ) -> Callable[[Any], None] | None:
    """The ``on_sample`` of :func:`~flowfleet.groundstation.loop.run_loop` that hands
    ``on_sample`` a :class:`LoopSamples` of ``cfg`` and ``run`` after each sample (None for
    None)."""
    if on_sample is None:
        return None

    def hook(record: Any) -> None:
        on_sample(LoopSamples(record, cfg, run))

    return hook
