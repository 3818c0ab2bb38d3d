"""The kinematic particle plant behind the plant seam: conventions, (7.1), (7.6), the bank
response, the autopilot's wind estimate, one shared wind field, loiter, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowfleet.config.tables import flow_from_config
from flowfleet.core.errors import ConfigError, FlowSpeedError
from flowfleet.groundstation.plants import GRAVITY, Plant
from flowfleet.groundstation.plants.particle import ParticleAircraft, ParticlePlant
from flowfleet.models.flows import GustFlow, TimeVaryingUniformFlow, UniformFlow


def _plant(n=1, wind=0j, airspeed=14.0, heading=0.0, position=0j, dt=0.02, flow=None, **kw):
    a = ParticleAircraft(airspeed=np.full(n, airspeed), altitude=100.0, **kw)
    return ParticlePlant(flow or UniformFlow(wind), np.full(n, position),
                         np.full(n, heading), a, dt=dt)


def test_plant_protocol_and_conventions():
    p = _plant(2, heading=math.pi / 2)
    assert isinstance(p, Plant)
    tel = p.telemetry()
    np.testing.assert_allclose(tel.course, math.pi / 2)    # northbound: course pi/2
    np.testing.assert_allclose(tel.ground_speed, 14.0)
    p.command_bank([math.radians(20), -math.radians(20)])
    p.advance(5.0)
    tel = p.telemetry()
    assert tel.heading[0] > math.pi / 2 > tel.heading[1]    # bank > 0 turns counter-clockwise
    assert tel.turn_rate[0] > 0 > tel.turn_rate[1]


def test_steady_turn_follows_7_6_and_flies_its_radius():
    bank = math.radians(25.0)
    p = _plant(bank_time_constant=0.2)
    p.command_bank([bank])
    p.advance(20.0)
    u = GRAVITY * math.tan(bank) / 14.0                      # (7.6)
    assert p.telemetry().turn_rate[0] == pytest.approx(u, rel=1e-9)
    # over one full turn the track is a circle of radius v0 / u about its center
    e = np.exp(1j * p.telemetry().course[0])
    center = p.telemetry().position[0] + 1j * e * 14.0 / u    # (3.1) with omega0 = u / v0
    dist = []
    for k in range(1, 41):
        p.advance(20.0 + k * 0.5)
        dist.append(abs(p.telemetry().position[0] - center))
    np.testing.assert_allclose(dist, 14.0 / u, rtol=1e-6)


def test_first_order_bank_response_and_limit():
    p = _plant(bank_time_constant=0.5, bank_limit=math.radians(40), dt=0.01)
    p.command_bank([math.radians(20)])
    p.advance(0.5)
    assert p.telemetry().bank[0] == pytest.approx(math.radians(20) * (1 - math.exp(-1)),
                                                  rel=1e-6)
    p.command_bank([math.radians(80)])                       # beyond the aircraft's limit
    p.advance(10.0)
    assert p.telemetry().bank[0] == pytest.approx(math.radians(40), rel=1e-6)
    p.command_bank([np.nan])                                 # NaN keeps the last command
    p.advance(11.0)
    assert p.telemetry().bank[0] == pytest.approx(math.radians(40), rel=1e-6)


def test_ground_velocity_7_1_and_wind_estimate_low_pass():
    wind = 4.0 - 2.0j
    p = _plant(wind=wind, heading=0.3, wind_time_constant=10.0, wind_estimate_start="zero",
               dt=0.01)
    p.advance(7.0)
    tel = p.telemetry()
    np.testing.assert_allclose(tel.ground_speed * np.exp(1j * tel.course),
                               14.0 * np.exp(1j * 0.3) + wind, rtol=1e-12)       # (7.1)
    np.testing.assert_allclose(tel.position, (14.0 * np.exp(0.3j) + wind) * 7.0, rtol=1e-10)
    np.testing.assert_allclose(tel.wind, wind * (1 - math.exp(-0.7)), rtol=1e-8)


def test_shared_space_time_field_and_gusts_missed_by_the_estimate():
    flow = flow_from_config({"kind": "sum", "parts": [
        {"kind": "uniform", "value": [3.0, 0.0]},
        {"kind": "gust", "sigma": 1.0, "length_scale": 100.0, "time_scale": 10.0,
         "n_modes": 8, "seed": 3}]})
    a = ParticleAircraft(airspeed=np.full(2, 14.0), altitude=100.0, wind_time_constant=20.0)
    p = ParticlePlant(flow, np.array([0j, 400 + 300j]), np.zeros(2), a, dt=0.1)
    truth = flow.velocity(p.telemetry().position, 0.0)
    np.testing.assert_allclose(p.telemetry().wind, truth)    # started at the true wind
    assert abs(truth[0] - truth[1]) > 0.1                     # one field, two places
    errs = []
    for k in range(1, 201):
        p.advance(k * 0.4)
        tel = p.telemetry()
        errs.append(np.abs(tel.wind - flow.velocity(tel.position, p.t)))
    # the low-passed estimate follows the mean wind but not the gusts
    assert 0.1 < np.mean(errs) < 1.5


def test_loiter_circles_the_release_point_and_a_command_takes_it_back():
    p = _plant(wind=2.0, loiter_radius=80.0, loiter_gain=0.1, dt=0.1)
    p.command_bank([math.radians(10)])
    p.advance(5.0)
    p.release(np.array([True]), "loiter")
    center = p.loiter_center[0]
    p.advance(150.0)
    dist = []
    for k in range(1, 41):
        p.advance(150.0 + k)
        dist.append(abs(p.telemetry().position[0] - center))
    assert np.mean(dist) == pytest.approx(80.0, rel=0.05)
    p.command_bank([0.0])
    p.advance(205.0)
    assert abs(p.telemetry().bank[0]) < 1e-3                   # back under the loop's command
    with pytest.raises(ConfigError, match=r"^mode: unknown hand-off mode 'land'"):
        p.release(np.array([True]), "land")


def test_wind_as_fast_as_the_airspeed_stops_the_run():
    flow = TimeVaryingUniformFlow(10.0, eta_amp=5.0, eta_freq=0.1, eta_phase=-math.pi / 2)
    p = _plant(flow=flow, dt=0.1)
    with pytest.raises(FlowSpeedError, match=r"aircraft 0.*\(2\.4\).*airspeed 14"):
        p.advance(40.0)


def test_batch_contract_and_seeded_noise():
    """Acting on a batch equals acting on each member (vehicles do not interact)."""
    flow = GustFlow(1.0, 150.0, 15.0, 6, seed=1) + UniformFlow(2.0)
    pos = np.array([0j, 100 + 50j, -80 + 10j])
    hdg = np.array([0.0, 1.0, -2.0])
    banks = np.radians([10.0, -15.0, 25.0])
    a = ParticleAircraft(airspeed=np.array([14.0, 15.0, 13.0]), altitude=100.0)
    batch = ParticlePlant(flow, pos, hdg, a, dt=0.1)
    batch.command_bank(banks)
    batch.advance(15.0)
    for k in range(3):
        one = ParticlePlant(flow, pos[k:k + 1], hdg[k:k + 1],
                            ParticleAircraft(airspeed=a.airspeed[k:k + 1], altitude=100.0),
                            dt=0.1)
        one.command_bank(banks[k:k + 1])
        one.advance(15.0)
        assert one.telemetry().position[0] == pytest.approx(batch.telemetry().position[k],
                                                            abs=1e-9)
    noisy = dict(airspeed_noise=0.5, altitude_noise=5.0, position_noise=1.0,
                 turn_rate_noise=0.02, airspeed_oscillation=1.0)
    runs = []
    for _ in range(2):
        p = ParticlePlant(flow, pos, hdg, ParticleAircraft(airspeed=np.full(3, 14.0),
                                                           altitude=100.0, **noisy),
                          dt=0.05, rng=np.random.default_rng(9))
        p.advance(10.0)
        runs.append(p.telemetry().position)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_parameter_refusals():
    # each error names the plant's own parameter (build_plant reports the scenario's key)
    with pytest.raises(ConfigError, match="must be > 0") as e:
        ParticleAircraft(airspeed=np.array([14.0, -1.0]), altitude=100.0)
    assert e.value.field == "airspeed"
    with pytest.raises(ConfigError, match=r"must lie in \(0, 90\) deg") as e:
        ParticleAircraft(airspeed=np.array([14.0]), altitude=100.0, bank_limit=math.pi / 2)
    assert e.value.field == "bank_limit"
    with pytest.raises(ConfigError, match="one per vehicle") as e:
        ParticleAircraft(airspeed=np.array([14.0, 14.0]), altitude=[1.0, 2.0, 3.0])
    assert e.value.field == "altitude"
    with pytest.raises(ConfigError, match="finite number > 0") as e:
        ParticleAircraft(airspeed=np.array([14.0]), altitude=100.0, wind_time_constant=0.0)
    assert e.value.field == "wind_time_constant"
    with pytest.raises(ConfigError, match="must be >= 0") as e:
        ParticleAircraft(airspeed=np.array([14.0]), altitude=100.0, position_noise=-1.0)
    assert e.value.field == "position_noise"
    with pytest.raises(ConfigError, match="'zero' or 'true'") as e:
        ParticleAircraft(airspeed=np.array([14.0]), altitude=100.0, wind_estimate_start="x")
    assert e.value.field == "wind_estimate_start"
    two = ParticleAircraft(airspeed=np.full(2, 14.0), altitude=100.0)
    with pytest.raises(ConfigError, match="2 positions and headings") as e:
        ParticlePlant(UniformFlow(0.0), [0j, 1j], [0.0], two)
    assert e.value.field == "heading"
    with pytest.raises(ConfigError, match="2 positions and headings") as e:
        ParticlePlant(UniformFlow(0.0), [0j], [0.0, 0.0], two)
    assert e.value.field == "position"
    with pytest.raises(ConfigError, match="must be > 0") as e:
        ParticlePlant(UniformFlow(0.0), [0j, 1j], [0.0, 0.0], two, dt=0.0)
    assert e.value.field == "dt"
