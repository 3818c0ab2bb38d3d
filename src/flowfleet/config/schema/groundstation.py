"""``[aircraft]``, ``[link]`` and ``[loop]``: the ground-station runs of ch. 7.

A scenario with a ``[loop]`` table is flown by the discrete-time ground station
(:mod:`flowfleet.groundstation.station`) on the plant ``[aircraft]`` names (``plant = "particle"``
or
``"jsbsim"``, a tagged union), through the link ``[link]`` describes. Angles are in
degrees in the file (``bank_max``, ``loiter_bank``, ``sweep_banks``) and in radians in
Python; everything else is SI. Conditions on the built objects — (7.11) for the radius
in the wind, Lemma 1 per airspeed, Lemmas 4/6 for the observer gains, the JSBSim
envelope — are checked by :func:`flowfleet.runs.groundstation.build_groundstation`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BeforeValidator, Field, WithJsonSchema, model_validator

from flowfleet.config.schema.base import (
    Count,
    Index,
    NonNegative,
    Point,
    Positive,
    Real,
    Table,
    _finite_number,
    _turn_rate_bound,
    refuse_all,
    tagged,
)
from flowfleet.core.errors import ConfigError

if TYPE_CHECKING:  # built on demand: importing them here would load the plants
    from flowfleet.aircraft.pid import PIDGains
    from flowfleet.groundstation.link import LinkConfig
    from flowfleet.groundstation.plants.autopilot import LoopDesign

__all__ = ["AircraftSpec", "ParticleAircraftTable", "JSBSimAircraftTable", "AutopilotTable",
           "LinkTable",
           "COMMON_AIRCRAFT_KEYS", "switch_plant",
           "LossSpec", "LoopTable", "PIDTable", "ObserverTable", "TurbulenceTable",
           "PLANTS", "EXPERIMENTS"]

#: Plants a scenario can fly (``aircraft.plant``).
PLANTS = ("particle", "jsbsim")
#: What a ground-station scenario does (``loop.experiment``).
EXPERIMENTS = ("formation", "bank_sweep")

#: A probability in [0, 1].
Probability = Annotated[float, Field(allow_inf_nan=False, ge=0, le=1),
                        BeforeValidator(_finite_number)]
#: A bank angle in degrees, 0 < phi < 90.
BankDeg = Annotated[float, Field(allow_inf_nan=False, gt=0, lt=90),
                    BeforeValidator(_finite_number)]
#: A duration (s) > 0, or inf (or "inf") for never.
DurationOrInf = Annotated[float, Field(gt=0), BeforeValidator(_turn_rate_bound),
                          WithJsonSchema({"oneOf": [{"type": "number", "exclusiveMinimum": 0},
                                                    {"enum": ["inf", "infinity"]}]})]
#: One positive number for every aircraft, or one per aircraft.
PerVehiclePositive = Positive | list[Positive]
#: One non-negative number for every aircraft, or one per aircraft.
PerVehicleNonNegative = NonNegative | list[NonNegative]


@contextlib.contextmanager
def _at_path(prefix: str, **paths: str) -> Iterator[None]:
    """Report a domain constructor's ConfigError about its parameter ``name`` under the TOML
    path ``prefix.name``, or ``paths[name]`` for a parameter set from another key."""
    try:
        yield
    except ConfigError as err:
        raise type(err)(paths.get(err.field, f"{prefix}.{err.field}"), err.message) from None


def per_vehicle(value: float | list[float] | None, n: int, default: float) -> tuple[float, ...]:
    """A per-vehicle key as N numbers (one number is repeated; None gives ``default``)."""
    if value is None:
        return (float(default),) * n
    if isinstance(value, list):
        return tuple(float(v) for v in value)
    return (float(value),) * n


# --------------------------------------------------------------------------- [aircraft]

#: Keys every plant's ``[aircraft]`` table has; the others belong to one plant.
COMMON_AIRCRAFT_KEYS = ("plant", "airspeed", "altitude", "bank_max")


def _check_alternate(table: Any, plant: str) -> None:
    """An ``[aircraft.<plant>]`` sub-table holds keys the other plant's table accepts."""
    alt = getattr(table, plant)
    if alt is None:
        return
    model = {"particle": ParticleAircraftTable, "jsbsim": JSBSimAircraftTable}[plant]
    common = [k for k in alt if k in COMMON_AIRCRAFT_KEYS]
    if common:
        refuse_all([(f"{plant}.{common[0]}", f"{common[0]!r} is common to every plant: set it "
                                            "in [aircraft] itself")])
    model(**{**alt, "plant": plant})  # its own keys and values, checked (raises ConfigError)


def switch_plant(aircraft: dict[str, Any], plant: str) -> dict[str, Any]:
    """The ``[aircraft]`` table of a scenario flown on another plant (``--plant``).

    The common keys (:data:`COMMON_AIRCRAFT_KEYS`) stay; the new plant's own keys come
    from the ``[aircraft.<plant>]`` sub-table (its defaults where there is none); the old
    plant's own keys move into ``[aircraft.<old plant>]``, so switching back restores
    them. A plant's table does not set the other's ``bank_max`` default: a given
    ``bank_max`` is kept.
    """
    old = aircraft.get("plant", "particle")
    if plant == old:
        return dict(aircraft)
    own = {k: v for k, v in aircraft.items() if k not in COMMON_AIRCRAFT_KEYS
           and k not in PLANTS}
    out = {k: v for k, v in aircraft.items() if k in COMMON_AIRCRAFT_KEYS}
    out["plant"] = plant
    out.update(aircraft.get(plant) or {})
    if own:
        out[old] = own
    return out


class _Aircraft(Table):
    """What both plants take: the airspeeds, altitudes and the aircraft's bank limit."""

    plant: str
    airspeed: PerVehiclePositive | None = Field(
        None, description="airspeed v0 (m/s) the autopilot holds: one number or one per "
                          "aircraft; default fleet.speed")
    altitude: PerVehiclePositive = Field(100.0, description="altitude the autopilot holds (m)")
    bank_max: BankDeg | None = Field(None, description="the aircraft's bank limit (deg), "
                                                       "0 < bank_max < 90")

    def airspeeds(self, n: int, speed: float) -> tuple[float, ...]:
        """The N airspeeds (m/s)."""
        return per_vehicle(self.airspeed, n, speed)


class ParticleAircraftTable(_Aircraft):
    """``plant = "particle"``: the ch. 2 aircraft with a first-order bank response."""

    plant: Literal["particle"] = "particle"
    bank_max: BankDeg | None = Field(45.0, description="the aircraft's bank limit (deg), "
                                                       "0 < bank_max < 90; commands are "
                                                       "clipped to it")
    stall_speed: Positive | None = Field(None, description="stall speed (m/s): airspeeds at "
                                                           "or below it are refused")
    max_speed: Positive | None = Field(None, description="largest airspeed (m/s): faster "
                                                         "ones are refused")
    bank_time_constant: Positive = Field(0.5, description="first-order bank response (s)")
    wind_filter_time: Positive = Field(20.0, description="time constant of the autopilot's "
                                                         "wind estimate (s)")
    wind_estimate_start: Literal["true", "zero"] = Field(
        "true", description="the wind estimate at t = 0: the true wind or zero")
    airspeed_oscillation: PerVehicleNonNegative = Field(
        0.0, description="amplitude of an airspeed oscillation (m/s), Fig. 7.19")
    airspeed_period: Positive = Field(2.0, description="period of that oscillation (s)")
    airspeed_noise: PerVehicleNonNegative = Field(
        0.0, description="standard deviation of the airspeed wander (m/s)")
    altitude_noise: PerVehicleNonNegative = Field(
        0.0, description="standard deviation of the altitude wander (m)")
    noise_time: Positive = Field(5.0, description="correlation time of the wander (s)")
    turn_rate_noise: PerVehicleNonNegative = Field(
        0.0, description="white noise on the reported turn rate (rad/s)")
    position_noise: PerVehicleNonNegative = Field(
        0.0, description="white noise per axis on the reported position (m)")
    loiter_radius: Positive = Field(100.0, description="radius of the autopilot's circle "
                                                       "hold after a hand-off (m)")
    loiter_gain: Positive = Field(0.05, description="gain K (1/s) of that circle hold, (3.10) "
                                                    "for one vehicle")
    jsbsim: dict[str, Any] | None = Field(
        None, description="the JSBSim plant's own keys, used when the scenario is flown with "
                          "plant = \"jsbsim\" (e.g. --plant jsbsim)")

    @model_validator(mode="after")
    def _alternate(self) -> ParticleAircraftTable:
        _check_alternate(self, "jsbsim")
        return self


class TurbulenceTable(Table):
    """``aircraft.turbulence``: JSBSim's turbulence model on top of the flowfield."""

    kind: Literal["milspec", "tustin"] = Field("milspec", description="MIL-F-8785C / "
                                                                      "MIL-HDBK-1797 form")
    wind_at_20ft: NonNegative = Field(5.0, description="reference wind 6 m above ground "
                                                       "(m/s)")
    severity: Annotated[int, Field(ge=1, le=7)] = Field(3, description="probability-of-"
                                                                       "exceedance index 1..7")


class AutopilotTable(Table):
    """``aircraft.autopilot``: the inner loops' design (Beard & McLain ch. 6), see LoopDesign.

    Defaults are :class:`flowfleet.groundstation.plants.autopilot.LoopDesign`'s. A lightly damped
    airspeed loop (small ``zeta_V``, large ``omega_V``) and a slow, lightly damped
    altitude loop (large ``W_h``, small ``zeta_h``) make an aircraft that holds its
    airspeed and altitude poorly (Fig. 7.19).
    """

    omega_V: Positive = Field(1.0, description="airspeed loop natural frequency (rad/s)")
    zeta_V: Positive = Field(1.0, description="airspeed loop damping ratio")
    W_h: Positive = Field(10.0, description="bandwidth separation of altitude from pitch")
    zeta_h: Positive = Field(0.9, description="altitude loop damping ratio")
    zeta_phi: Positive = Field(0.9, description="roll loop damping ratio")

    def build(self) -> LoopDesign:
        """The :class:`flowfleet.groundstation.plants.autopilot.LoopDesign`."""
        from flowfleet.groundstation.plants.autopilot import LoopDesign

        return LoopDesign(omega_V=self.omega_V, zeta_V=self.zeta_V, W_h=self.W_h,
                          zeta_h=self.zeta_h, zeta_phi=self.zeta_phi)


class JSBSimAircraftTable(_Aircraft):
    """``plant = "jsbsim"``: N JSBSim 6-DOF aircraft with flowfleet's inner autopilot."""

    plant: Literal["jsbsim"]
    model: str = Field("aerosonde", description="bundled airframe, a JSBSim aircraft name, "
                                                "or a model path")
    altitude: PerVehiclePositive = Field(100.0, description="altitude the autopilot holds "
                                                            "(m), one or one per aircraft")
    autopilot: AutopilotTable | list[AutopilotTable] | None = Field(
        None, description="the inner loops' design, one table for all or one per aircraft "
                          "(default Beard & McLain ch. 6 as in docs/aircraft.md)")
    fdm_rate: Annotated[float, Field(ge=20, le=2000)] = Field(
        120.0, description="FDM and autopilot rate (Hz), 20..2000")
    wind_filter_time: Positive = Field(10.0, description="time constant of the wind "
                                                         "estimate (s)")
    loiter_bank: BankDeg = Field(20.0, description="bank of the loiter after a hand-off "
                                                   "(deg), at most bank_max")
    turbulence: TurbulenceTable | None = Field(None, description="JSBSim turbulence; none "
                                                                 "by default")
    origin: Annotated[list[Real], Field(min_length=3, max_length=3)] = Field(
        [39.16, -76.90, 0.0], description="latitude, longitude (deg) and height (m) of the "
                                          "local frame's origin")
    similar_airspeed: Positive | None = Field(
        None, description="fly the aircraft dynamically similar: fleet.speed maps to this "
                          "airspeed (m/s), velocities scale by k = similar_airspeed / "
                          "fleet.speed, lengths by k^2, times by k; none: the scenario's "
                          "own airspeeds")
    particle: dict[str, Any] | None = Field(
        None, description="the particle plant's own keys, used when the scenario is flown "
                          "with plant = \"particle\" (e.g. --plant particle)")

    @model_validator(mode="after")
    def _alternate(self) -> JSBSimAircraftTable:
        _check_alternate(self, "particle")
        return self


#: ``[aircraft]``, selected by its ``plant`` (default "particle").
AircraftSpec = tagged("plant", "plant", ParticleAircraftTable, JSBSimAircraftTable,
                      default="particle")


# --------------------------------------------------------------------------- [link]


class NoLoss(Table):
    """``loss = "none"``: every packet arrives."""

    kind: Literal["none"]


class BernoulliLoss(Table):
    """``{kind = "bernoulli", p}``: each packet lost independently with probability p."""

    kind: Literal["bernoulli"]
    p: Probability = Field(description="loss probability per packet, 0..1")


class GilbertElliottLoss(Table):
    """``{kind = "gilbert_elliott", ...}``: bursty loss, a good and a bad state per vehicle."""

    kind: Literal["gilbert_elliott"]
    p_good_bad: Probability = Field(description="good -> bad probability per packet, 0..1")
    p_bad_good: Annotated[float, Field(allow_inf_nan=False, gt=0, le=1),
                          BeforeValidator(_finite_number)] = Field(
        description="bad -> good probability per packet, 0 < p <= 1 (else the bad state "
                    "never ends)")
    loss_good: Probability = Field(0.0, description="loss probability in the good state")
    loss_bad: Probability = Field(1.0, description="loss probability in the bad state")


#: ``link.loss``: "none" or a loss-model table.
LossSpec = tagged("kind", "loss model", NoLoss, BernoulliLoss, GilbertElliottLoss,
                  shorthand=("none",))


class OutageTable(Table):
    """``{start, end, vehicles}``: no link either way for some vehicles."""

    start: NonNegative = Field(description="start of the outage (s)")
    end: Positive = Field(description="end of the outage (s), after its start")
    vehicles: list[Index] | None = Field(None, description="vehicles affected (indices within "
                                                           "a run); default all")


_Pair = Annotated[list[NonNegative], Field(min_length=2, max_length=2)]


class LinkTable(Table):
    """``[link]``: the telemetry link's rate, delays, losses, outages and stamp faults."""

    rate: Positive = Field(3.0, description="telemetry packets per second per vehicle (Hz), "
                                            "section 7.2: about 3")
    latency: NonNegative = Field(0.0, description="downlink delay (s)")
    jitter: NonNegative = Field(0.0, description="standard deviation of the delay (s); "
                                                 "packets may arrive out of order")
    loss: LossSpec = Field("none", description='packet loss: "none" or {kind = "bernoulli", '
                                               'p} or {kind = "gilbert_elliott", ...}')
    outages: list[_Pair | OutageTable] = Field([], description="outages: [start, end] pairs "
                                                               "(s) or {start, end, vehicles}")
    stamp_missing: Probability = Field(0.0, description="probability a packet carries no "
                                                        "time stamp")
    stamp_wrong: Probability = Field(0.0, description="probability a stamp is wrong")
    stamp_error: NonNegative = Field(1.0, description="standard deviation of a wrong stamp "
                                                      "(s)")
    uplink_latency: NonNegative = Field(0.0, description="delay of the bank commands (s)")
    uplink_jitter: NonNegative = Field(0.0, description="standard deviation of that delay (s)")
    uplink_loss: Probability = Field(0.0, description="probability a bank command is lost")
    phase: Literal["random", "aligned"] = Field("random", description="vehicles' send times: "
                                                                      "offset at random, or "
                                                                      "all at once")

    @model_validator(mode="after")
    def _outages_ordered(self) -> LinkTable:
        problems = []
        for j, o in enumerate(self.outages):
            start, end = (o[0], o[1]) if isinstance(o, list) else (o.start, o.end)
            if not start < end:
                problems.append((f"outages[{j}]", f"an outage needs start < end (s), got "
                                                  f"[{start:g}, {end:g}]"))
        refuse_all(problems)
        return self

    def build(self) -> LinkConfig:
        """The :class:`flowfleet.groundstation.link.LinkConfig`."""
        from flowfleet.groundstation.link import LinkConfig, LossModel, Outage

        loss = self.loss
        with _at_path("link.loss"):
            if isinstance(loss, str) or loss.kind == "none":
                model = LossModel()
            else:
                model = LossModel(**loss.to_table())
        outages = []
        for j, o in enumerate(self.outages):
            where = f"link.outages[{j}]"
            with _at_path(where, start=where, end=where):
                if isinstance(o, list):
                    outages.append(Outage(float(o[0]), float(o[1])))
                else:
                    outages.append(Outage(o.start, o.end, None if o.vehicles is None
                                          else tuple(o.vehicles)))
        with _at_path("link"):
            return LinkConfig(self.rate, self.latency, self.jitter, model, tuple(outages),
                              self.stamp_missing, self.stamp_wrong, self.stamp_error,
                              self.uplink_latency, self.uplink_jitter, self.uplink_loss,
                              self.phase)


# --------------------------------------------------------------------------- [loop]


class PIDTable(Table):
    """``loop.pid``: the turn-rate PID of (7.8); defaults are the dissertation's HIL gains."""

    K_P: NonNegative = Field(0.2, description="proportional gain of (7.8) (rad per rad/s)")
    K_D: NonNegative = Field(0.2, description="derivative gain of (7.8) (rad per rad/s^2)")
    K_I: NonNegative = Field(1.0, description="integral gain of (7.8) (rad per rad)")
    alpha: Annotated[float, Field(allow_inf_nan=False, ge=0, lt=1),
                     BeforeValidator(_finite_number)] = Field(
        0.5, description="smoothing weight of the previous error in (7.8), 0 <= alpha < 1")
    smoothing: Literal["printed", "exponential"] = Field(
        "printed", description="the printed two-tap smoothing of (7.8) or a recursive "
                               "first-order low-pass (derivative = \"printed\")")
    derivative: Literal["filtered", "printed"] = Field(
        "filtered", description="\"filtered\": the derivative of the measured turn rate "
                                "through a first-order filter of time constant "
                                "derivative_time, from the packets' stamps; \"printed\": "
                                "the difference quotient of the smoothed error, as (7.8) "
                                "prints it")
    measurement: Literal["auto", "interval", "sample"] = Field(
        "auto", description="the measured turn rate u~ of (7.8): \"interval\", the "
                            "mean over each packet interval from the change of the "
                            "flow-relative heading (2.5)-(2.6), which makes the integral "
                            "exact; \"sample\", the rate the packet carries, as printed; "
                            "\"auto\": interval on the simulated plants, whose packets "
                            "carry the heading at their stamp, sample over MAVLink "
                            "(flowfleet fly), whose packets are assembled from separate "
                            "messages")
    derivative_time: Positive | None = Field(
        None, description="time constant tau_d (s) of the filtered derivative; default "
                          "K_D / K_P (1 s for the dissertation's gains)")

    def build(self) -> PIDGains:
        """The :class:`flowfleet.aircraft.pid.PIDGains`."""
        from flowfleet.aircraft.pid import PIDGains

        measurement = "interval" if self.measurement == "auto" else self.measurement
        with _at_path("loop.pid"):
            return PIDGains(self.K_P, self.K_D, self.K_I, self.alpha, self.smoothing,
                            self.derivative, self.derivative_time, measurement)


class ObserverTable(Table):
    """``loop.observer``: the ch. 4 flow observer (4.2) (or (4.16)) run per vehicle."""

    K1: Positive | None = Field(None, description="observer gain K1 (1/s); default 2 sqrt(K2) "
                                                  "(Lemma 4)")
    K2: Positive | None = Field(None, description="observer gain K2 (1/s^2); default "
                                                  "(K1/2)^2, or (K1^2 - Omega^2)/4 (Lemma 6)")
    Omega: Real = Field(0.0, description="known rotation rate of the wind (rad/s), 0 for (4.2)")
    initial_flow: Point = Field(0j, description="initial estimate f_hat(0) [east, north] (m/s)")
    allow_gains: bool = Field(False, description="run gains that break Lemma 4 / Lemma 6")

    @model_validator(mode="after")
    def _gains(self) -> ObserverTable:
        if self.K1 is None and self.K2 is None:
            refuse_all([("K2", "give the observer gain K2 > 0 (1/s^2; K1 = 2 sqrt(K2) by "
                               "Lemma 4)")])
        if self.Omega != 0.0 and self.K1 is None:
            refuse_all([("K1", "a rotating wind needs K1 > |Omega| (Lemma 6)")])
        return self


_Banks = Annotated[list[Annotated[float, Field(allow_inf_nan=False, gt=-90, lt=90),
                                  BeforeValidator(_finite_number)]],
                   Field(min_length=2, max_length=2)]


class LoopTable(Table):
    """``[loop]``: the ground station (its rate, wind source, PID, limits, fault policies)."""

    experiment: Literal["formation", "bank_sweep"] = Field(
        "formation", description='"formation" (the ground-station loop) or "bank_sweep" '
                                 "(hil7.6: constant banks against (7.6))")
    rate: Positive = Field(3.0, description="ground-station ticks per second (Hz)")
    wind: Literal["known", "autopilot", "observer"] = Field(
        "autopilot", description="the wind in (2.11): the scenario's field, the autopilot's "
                                 "estimate (Fig. 7.4) or a ch. 4 observer (loop.observer)")
    observer: ObserverTable | None = Field(None, description="gains of the ch. 4 observer, "
                                                             "with wind = \"observer\"")
    pid: PIDTable = Field(default_factory=PIDTable, description="the PID of (7.8)")
    bank_max: BankDeg = Field(30.0, description="bank limit of the commands (deg), at most "
                                                "aircraft.bank_max")
    anti_windup: bool = Field(True, description="stop integrating (7.8) while the command "
                                                "is saturated")
    stamp_tolerance: NonNegative = Field(1.0, description="largest stamp-vs-receive interval "
                                                          "disagreement that trusts a stamp (s)")
    stale_after: Positive = Field(1.0, description="age of the newest packet after which the "
                                                   "data is stale (s)")
    loiter_after: DurationOrInf = Field(5.0, description="age after which the vehicle goes to "
                                                         "its autopilot's loiter (s), >= "
                                                         "stale_after; inf for never")
    on_stale: Literal["hold", "level"] = Field("hold", description="while stale: hold the last "
                                                                   "bank or level the wings")
    loiter_mode: Literal["loiter", "rtl"] = Field("loiter", description="the autopilot mode "
                                                                        "of the hand-off")
    compensation: Literal["none", "predict"] = Field(
        "none", description='"predict": the delay-compensated form of the laws')
    bank_lag: NonNegative = Field(0.5, description="bank lag the predictor assumes (s)")
    retabulate: NonNegative = Field(10.0, description="seconds between recomputations of the "
                                                      "time-phase tables (section 7.2); 0: never")
    phase_at: Literal["tick", "packet"] = Field(
        "tick", description="time-splay: compare the time-phases (3.19) at the tick, each "
                            "advanced by its report's age (2 pi age / T), or at the "
                            "packets' own times")
    splay_radii: Literal["prescribed", "equal_periods"] = Field(
        "prescribed", description="time-splay with different airspeeds: all on the "
                                  "prescribed circle, or each on the radius that gives it "
                                  "the fastest one's period (3.20) (beyond the "
                                  "dissertation; the slower fly smaller circles)")
    metrics_after: NonNegative = Field(100.0, description="metrics are means after this time "
                                                          "(s), section 7.2")
    reconverge_tolerance: Positive = Field(0.05, description="re-converged: center error "
                                                             "within this fraction of the radius")
    sweep_winds: list[Point] | None = Field(None, description="bank sweep: the winds [east, "
                                                              "north] (m/s), one run each")
    sweep_banks: _Banks | None = Field(None, description="bank sweep: first and last bank "
                                                         "(deg); the fleet flies banks evenly "
                                                         "between them")

    @model_validator(mode="after")
    def _consistent(self) -> LoopTable:
        problems = []
        if self.wind == "observer" and self.observer is None:
            problems.append(("observer", 'wind = "observer" needs the observer gains '
                                         "{K2 = ...} (K1 = 2 sqrt(K2), Lemma 4)"))
        if self.observer is not None and self.wind != "observer":
            problems.append(("observer", 'only used with loop.wind = "observer"'))
        if not self.loiter_after >= self.stale_after:
            problems.append(("loiter_after", f"must be >= loop.stale_after = "
                                             f"{self.stale_after:g} s, got "
                                             f"{self.loiter_after:g}"))
        if self.experiment != "bank_sweep":
            for key in ("sweep_winds", "sweep_banks"):
                if getattr(self, key) is not None:
                    problems.append((key, 'only used with loop.experiment = "bank_sweep"'))
        elif self.sweep_banks is not None and not self.sweep_banks[0] <= self.sweep_banks[1]:
            problems.append(("sweep_banks", "must be [first, last] with first <= last (deg)"))
        refuse_all(problems)
        return self

    def build(self, uplink_delay: float, observer: Any = None) -> Any:
        """The :class:`flowfleet.groundstation.settings.LoopConfig` (radians).

        ``uplink_delay`` is what the predictor assumes (``link.uplink_latency``);
        ``observer`` the :class:`~flowfleet.groundstation.settings.ObserverSettings` with the
        gains completed and checked (Lemmas 4 and 6) by the builder. A value the settings
        refuse is reported under its TOML path (``loop.<key>``).
        """
        from flowfleet.groundstation.settings import LoopConfig

        pid = self.pid.build()
        with _at_path("loop", uplink_delay="link.uplink_latency"):
            return LoopConfig(
                rate=self.rate, wind=self.wind, observer=observer, pid=pid,
                bank_max=math.radians(self.bank_max), anti_windup=self.anti_windup,
                stamp_tolerance=self.stamp_tolerance, stale_after=self.stale_after,
                loiter_after=self.loiter_after, on_stale=self.on_stale,
                loiter_mode=self.loiter_mode, compensation=self.compensation,
                uplink_delay=uplink_delay, bank_lag=self.bank_lag,
                retabulate=self.retabulate, phase_at=self.phase_at,
                splay_radii=self.splay_radii)


_ = Count  # value type of other tables
