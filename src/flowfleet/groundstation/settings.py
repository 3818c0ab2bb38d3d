"""The ground station's settings (ch. 7): :class:`LoopConfig`, the observer's gains, and the
loop's settings as a result Dataset records them (:func:`loop_attrs`).

Each setting is a field of :class:`LoopConfig` (SI units, radians); a constructor refuses
values outside the loop's domain naming its own parameter (``"rate"``, ``"bank_max"``),
and the config layer (:mod:`flowfleet.config.schema.groundstation`) validates the
``[loop]`` table of a scenario file with its TOML paths before it builds one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from flowfleet.aircraft.pid import PIDGains
from flowfleet.core.errors import ConfigError

__all__ = ["ObserverSettings", "LoopConfig", "loop_attrs", "WIND_SOURCES", "STALE_POLICIES",
           "COMPENSATIONS", "PHASE_AT", "SPLAY_RADII"]

WIND_SOURCES = ("known", "autopilot", "observer")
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
