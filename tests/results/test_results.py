"""Tests of result Datasets (to_dataset, NetCDF save/load) and the formation metrics."""

from __future__ import annotations

import json
import math
import os
import stat

import numpy as np
import pytest
import xarray as xr

import flowfleet
from flowfleet.config import parse_scenario
from flowfleet.engines.simulation import Trajectory
from flowfleet.results import metrics as mt
from flowfleet.results.dataset import load_dataset, save_dataset, scenario_of, to_dataset
from flowfleet.runs.scenario import run

R = 10.0  # radius 1/omega0
C = 2.0 - 1.0j  # circle center
N = 4
PHI = 2 * np.pi * np.arange(N) / N


def scenario(law: str = "timesplay", **control) -> dict:
    ctrl = {"law": law, "omega0": 1 / R, "gain": 0.1}
    if "timesplay" in law:
        ctrl["phase_gain"] = 1.0
    if law.startswith("prescribed"):
        ctrl.update(center=[C.real, C.imag], informed="all")
    ctrl.update(control)
    return {
        "scenario": {"name": f"synthetic-{law}", "title": "synthetic", "figure": "x"},
        "fleet": {"n_vehicles": N, "seed": 7},
        "flow": {"kind": "uniform", "value": 0.0},
        "control": ctrl,
        "simulation": {"t_final": 10.0, "dt": 0.5},
    }


def circle_dataset(law: str = "timesplay", *, eps=None, delta=None, times=None,
                   runs: int = 1, lyap=None, flow: complex = 0j) -> xr.Dataset:
    """Vehicles on the circle |r - C| = R at equal phase gaps, counterclockwise.

    ``eps[t, run]`` moves vehicle 0 radially outward (its circle center moves by the same
    amount); ``delta[t, run]`` shifts the time-phase of vehicle 1.
    """
    times = np.arange(6, dtype=float) * 10.0 if times is None else np.asarray(times, float)
    nt = times.size
    eps = np.zeros((nt, runs)) if eps is None else np.broadcast_to(eps, (nt, runs))
    delta = np.zeros((nt, runs)) if delta is None else np.broadcast_to(delta, (nt, runs))
    r = np.broadcast_to(C + R * np.exp(1j * PHI), (nt, runs, N)).copy()
    r[:, :, 0] += eps * np.exp(1j * PHI[0])
    course = PHI + np.pi / 2
    # heading such that v0 e^{i theta} + f points along the course (|f| < 1)
    s = np.real(flow * np.exp(-1j * course)) + np.sqrt(1 - np.imag(flow * np.exp(-1j * course))
                                                       ** 2)
    theta = np.angle(s * np.exp(1j * course) - flow)
    theta = np.broadcast_to(theta, (nt, runs, N)).copy()
    psi = np.broadcast_to(PHI + 0.3, (nt, runs, N)).copy()
    psi[:, :, 1] += delta
    u = np.full((nt, runs, N), 0.1)
    if lyap is None:
        lyap = np.broadcast_to(np.linspace(5.0, 1.0, nt)[:, None], (nt, runs)).copy()
    traj = Trajectory(
        time=times, r=r, theta=theta, nu=u * 0.9, u=u,
        lyapunov={"S": lyap, "S_tilde": lyap, "U": lyap * 0, "V": lyap},
        psi=psi if "timesplay" in law else None,
        flow=np.full((nt, runs, N), flow, dtype=complex),
        peak_turn_rate=np.full(runs, 0.2), wall_time_s=0.5, n_steps=100,
        rhs_evaluations=400,
    )
    return to_dataset(traj, parse_scenario(scenario(law)), "synthetic verdict")


# --------------------------------------------------------------------------- to_dataset


def test_to_dataset_layout_and_attrs():
    ds = circle_dataset("prescribed_timesplay", runs=2)
    assert dict(ds.sizes) == {"time": 6, "run": 2, "vehicle": N}
    for name in ("x", "y", "theta", "gamma", "speed", "center_x", "center_y", "nu", "u",
                 "flow_x", "flow_y", "psi"):
        assert ds[name].dims == ("time", "run", "vehicle"), name
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]
    for key in ("S", "S_tilde", "U", "V"):
        assert ds[f"lyapunov_{key}"].dims == ("time", "run")
    assert ds["peak_turn_rate"].dims == ("run",)
    a = ds.attrs
    assert a["law"] == "prescribed_timesplay" and "Corollary 1" in a["theorem"]
    assert a["radius"] == pytest.approx(R) and a["omega0"] == pytest.approx(1 / R)
    assert a["seed"] == 7 and a["n_vehicles"] == N
    assert a["flowfleet_version"] == flowfleet.__version__
    assert a["feasibility"] == "synthetic verdict"
    assert (a["center_x"], a["center_y"]) == (C.real, C.imag)
    assert list(a["informed"]) == [0, 1, 2, 3]
    assert a["metrics_splay_tolerance"] == 0.05
    # the canonical document of what ran: equal to the config, defaults included
    recorded = scenario_of(ds)
    assert parse_scenario(recorded) == parse_scenario(scenario("prescribed_timesplay"))
    assert recorded["simulation"] == {**scenario("prescribed_timesplay")["simulation"],
                                      "method": "rk4", "adaptive_method": "DOP853",
                                      "rtol": 1e-9, "atol": 1e-9, "runaway_factor": 100.0,
                                      "path": "auto"}


@pytest.mark.parametrize("flow", [0j, 0.4 + 0.2j])
def test_to_dataset_centers_speed_and_course(flow):
    ds = circle_dataset("timesplay", flow=flow)
    # (3.1): vehicles on the circle turning counterclockwise have their center at C
    np.testing.assert_allclose(ds["center_x"].values, C.real, atol=1e-12)
    np.testing.assert_allclose(ds["center_y"].values, C.imag, atol=1e-12)
    np.testing.assert_allclose(np.exp(1j * ds["gamma"].values),
                               np.broadcast_to(np.exp(1j * (PHI + np.pi / 2)), (6, 1, N)),
                               atol=1e-12)
    theta = ds["theta"].values
    rdot = np.exp(1j * theta) + flow
    np.testing.assert_allclose(ds["speed"].values, np.abs(rdot), rtol=1e-14)
    np.testing.assert_allclose(ds["flow_x"].values, flow.real)
    np.testing.assert_allclose(ds["flow_y"].values, flow.imag)


def test_circular_law_has_no_time_phase():
    ds = circle_dataset("circular")
    assert "psi" not in ds
    assert "center_x" not in ds.attrs
    m = mt.compute_metrics(ds)
    assert "final_splay_error" not in m and "final_center_offset" not in m
    assert m["lyapunov_function"] == "S"


# --------------------------------------------------------------------------- metrics


def test_metrics_exact_circle_are_zero():
    ds = circle_dataset("timesplay")
    np.testing.assert_allclose(mt.center_spread(ds), 0.0, atol=1e-12)
    np.testing.assert_allclose(mt.radius_error(ds), 0.0, atol=1e-12)
    np.testing.assert_allclose(mt.splay_error(ds), 0.0, atol=1e-12)
    assert mt.center_spread(ds).shape == (6, 1)
    m = mt.compute_metrics(ds)
    assert m["converged"] is True and m["converged_fraction"] == 1.0
    assert m["time_to_converge"] == 0.0
    assert m["final_center_spread"] == pytest.approx(0.0, abs=1e-12)
    assert m["final_radius_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["final_splay_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["lyapunov_nonincreasing"] is True and m["lyapunov_function"] == "V"
    assert m["max_turn_rate"] == pytest.approx(0.2)
    assert m["wall_time_s"] == 0.5
    assert m["vehicle_steps_per_s"] == pytest.approx(100 * N / 0.5)
    assert m["u_max"] is None


def test_metrics_exact_circle_prescribed_center():
    ds = circle_dataset("prescribed_timesplay")
    np.testing.assert_allclose(mt.center_offset(ds), 0.0, atol=1e-12)
    np.testing.assert_allclose(mt.radius_error(ds), 0.0, atol=1e-12)
    m = mt.compute_metrics(ds)
    assert m["converged"] is True
    assert m["final_center_offset"] == pytest.approx(0.0, abs=1e-12)


def test_metrics_radial_perturbation_arbitrary_center():
    eps = 0.5
    ds = circle_dataset("timesplay", eps=eps)
    # centers: c_0 = C + eps, the others C; mean C + eps/4
    np.testing.assert_allclose(mt.center_spread(ds), 0.75 * eps, rtol=1e-12)
    # vehicle 0 is at distance R + 3 eps/4 from the mean center
    np.testing.assert_allclose(mt.radius_error(ds), 0.75 * eps, rtol=1e-12)
    np.testing.assert_allclose(mt.splay_error(ds), 0.0, atol=1e-12)
    ind = mt.convergence_indicator(ds)
    np.testing.assert_allclose(ind["center_spread"], 0.75 * eps / (0.05 * R))
    np.testing.assert_allclose(ind["radius_error"], 0.75 * eps / (0.05 * R))
    assert mt.compute_metrics(ds)["converged"] is True  # 0.75 < 1


def test_metrics_radial_perturbation_prescribed_center():
    eps = 0.5
    ds = circle_dataset("prescribed_timesplay", eps=eps)
    np.testing.assert_allclose(mt.center_spread(ds), 0.75 * eps, rtol=1e-12)
    np.testing.assert_allclose(mt.center_offset(ds), eps, rtol=1e-12)
    np.testing.assert_allclose(mt.radius_error(ds), eps, rtol=1e-12)
    m = mt.compute_metrics(ds)
    assert m["final_center_offset"] == pytest.approx(eps)
    assert m["final_radius_error"] == pytest.approx(eps)
    ind = mt.convergence_indicator(ds)
    assert set(ind) == {"center_spread", "radius_error", "center_offset", "splay_error"}
    np.testing.assert_allclose(ind["center_offset"], 1.0)  # exactly at the tolerance
    assert m["converged"] is True  # <= 1 counts as converged


def test_metrics_splay_perturbation():
    delta = 0.1
    ds = circle_dataset("timesplay", delta=delta)
    np.testing.assert_allclose(mt.splay_error(ds), delta, rtol=1e-9)
    m = mt.compute_metrics(ds)
    assert m["final_splay_error"] == pytest.approx(delta)
    # tolerance 0.05 * 2 pi / 4 = 0.0785 < 0.1
    assert m["converged"] is False and m["time_to_converge"] is None
    assert m["final_center_spread"] == pytest.approx(0.0, abs=1e-12)


def test_splay_error_invariant_to_wrapping_offset_and_order():
    ds = circle_dataset("timesplay", delta=0.1)
    base = mt.splay_error(ds)
    shifted = ds.copy(deep=True)
    shifted["psi"].values[...] += np.array([4 * np.pi, -2 * np.pi, 0.0, 6 * np.pi]) + 1.234
    np.testing.assert_allclose(mt.splay_error(shifted), base, rtol=1e-9)
    permuted = ds.copy(deep=True)
    permuted["psi"].values[...] = ds["psi"].values[..., [2, 0, 3, 1]]
    np.testing.assert_allclose(mt.splay_error(permuted), base, rtol=1e-12)


def test_splay_error_one_vehicle_is_zero():
    ds = circle_dataset("timesplay").isel(vehicle=[0])
    np.testing.assert_allclose(mt.splay_error(ds), 0.0, atol=1e-12)


#: 21 samples over 200 s: the trailing window is one orbit, 2 pi R / v0 = 62.8 s
LONG = np.arange(21, dtype=float) * 10.0


def _eps(*bad: int, runs: int = 1) -> np.ndarray:
    """A radial perturbation of 2 m at the sample indices ``bad``, else 0."""
    eps = np.zeros((LONG.size, runs))
    eps[list(bad)] = 2.0
    return eps


def test_metrics_converge_at_known_time():
    eps = _eps(0, 1, 2)
    ds = circle_dataset("timesplay", eps=eps, times=LONG)
    m = mt.compute_metrics(ds)
    assert m["converged"] is True
    assert m["time_to_converge"] == 30.0  # times are 0, 10, ..., 200
    np.testing.assert_allclose(mt.center_spread(ds)[:, 0], 0.75 * eps[:, 0], atol=1e-12)
    window = m["convergence"]["window_s"]
    assert window == pytest.approx(2 * np.pi * R)  # one orbit > 10 % of 200 s
    assert m["convergence"]["window_start"] == pytest.approx(200.0 - window)


def test_metrics_relapse():
    m = mt.compute_metrics(circle_dataset("timesplay", eps=_eps(2), times=LONG))
    assert m["converged"] is True and m["time_to_converge"] == 30.0
    m = mt.compute_metrics(circle_dataset("timesplay", eps=_eps(20), times=LONG))
    assert m["converged"] is False and m["time_to_converge"] is None
    assert m["final_center_spread"] == pytest.approx(1.5)


def test_a_run_that_dips_and_comes_back_has_not_converged():
    # out of tolerance until t = 170, within at 180 .. 200: the last samples dipped below
    # the tolerance, but not for a whole window (62.8 s): not converged
    eps = _eps(*range(18))
    m = mt.compute_metrics(circle_dataset("timesplay", eps=eps, times=LONG))
    assert mt.time_to_converge(LONG, mt.convergence_indicator(
        circle_dataset("timesplay", eps=eps, times=LONG))["center_spread"])[0] == 180.0
    assert m["converged"] is False and m["time_to_converge"] is None
    first = m["convergence"]["ladder"][0]
    assert first["within_tolerance_from"] == 180.0 and first["converged"] is False
    # within tolerance from t = 130, before the window starts at 137.2: converged
    m = mt.compute_metrics(circle_dataset("timesplay", eps=_eps(*range(13)), times=LONG))
    assert m["converged"] is True and m["time_to_converge"] == 130.0


def test_window_can_be_set_and_a_short_run_must_hold_throughout():
    src = scenario("timesplay")
    src["metrics"] = {"convergence_window": 15.0}
    cfg = parse_scenario(src)
    assert cfg.metrics.convergence_window == 15.0
    ds = circle_dataset("timesplay", eps=_eps(*range(18)), times=LONG)
    ds.attrs["metrics_convergence_window"] = 15.0
    m = mt.compute_metrics(ds)
    assert m["converged"] is True and m["time_to_converge"] == 180.0
    # 50 s of samples, shorter than one orbit: converged only if within tolerance all along
    short = circle_dataset("timesplay")
    assert mt.compute_metrics(short)["converged"] is True
    bad_start = circle_dataset("timesplay", eps=np.array([2.0, 0, 0, 0, 0, 0])[:, None])
    m = mt.compute_metrics(bad_start)
    assert m["converged"] is False and m["convergence"]["ladder"][0]["within_tolerance_from"] \
        == 10.0


def test_tolerance_ladder():
    # radial perturbation 0.2 m -> center spread 0.15 m, radius error 0.15 m, R = 10:
    # within the scenario's 5 % (0.5 m), outside 1 % (0.1 m) and 1e-3 m
    eps = np.full((LONG.size, 1), 0.2)
    eps[:3] = 2.0
    m = mt.compute_metrics(circle_dataset("timesplay", eps=eps, times=LONG))
    levels = {e["level"]: e for e in m["convergence"]["ladder"]}
    assert list(levels) == ["scenario", "1%", "absolute 1e-3"]
    assert levels["scenario"]["converged"] and levels["scenario"]["time_to_converge"] == 30.0
    assert levels["1%"]["tolerances"]["center_spread"] == pytest.approx(0.1)
    assert levels["1%"]["tolerances"]["splay_error"] == pytest.approx(0.01 * 2 * np.pi / N)
    assert not levels["1%"]["converged"] and levels["1%"]["time_to_converge"] is None
    assert levels["absolute 1e-3"]["tolerances"] == {"center_spread": 1e-3, "radius_error": 1e-3,
                                                    "splay_error": 1e-3}
    assert not levels["absolute 1e-3"]["converged"]
    # exact circle: every level converges at once
    m = mt.compute_metrics(circle_dataset("timesplay", times=LONG))
    assert all(e["converged"] and e["time_to_converge"] == 0.0
               for e in m["convergence"]["ladder"])


def test_metrics_batch_reports_worst_run():
    eps = np.zeros((LONG.size, 3))
    eps[:, 1] = 2.0
    eps[:2, 2] = 2.0  # run 2 converges at t = 20
    ds = circle_dataset("timesplay", eps=eps, runs=3, times=LONG)
    m = mt.compute_metrics(ds)
    assert m["runs"] == 3
    assert m["converged"] is False
    assert m["converged_fraction"] == pytest.approx(1 / 3 * 2)
    assert m["runs_not_converged"] == [1] and m["runs_not_converged_count"] == 1
    assert m["time_to_converge"] is None
    assert m["final_center_spread"] == pytest.approx(1.5)
    np.testing.assert_allclose(
        mt.time_to_converge(ds["time"].values,
                            np.max(np.stack(list(mt.convergence_indicator(ds).values())), 0)),
        [0.0, np.nan, 20.0])
    assert m["vehicle_steps_per_s"] == pytest.approx(100 * N * 3 / 0.5)


def test_metrics_lyapunov_increase_detected():
    lyap = np.array([5.0, 4.0, 4.5, 3.0, 2.0, 1.0])[:, None]
    m = mt.compute_metrics(circle_dataset("timesplay", lyap=lyap))
    assert m["lyapunov_nonincreasing"] is False
    assert m["lyapunov"]["V"]["max_increase"] == pytest.approx(0.5)
    assert m["lyapunov"]["V"]["initial"] == 5.0 and m["lyapunov"]["V"]["final"] == 1.0


def test_compute_metrics_is_json_ready():
    m = mt.compute_metrics(circle_dataset("prescribed_timesplay", delta=0.1))
    json.dumps(m, allow_nan=False)


# --------------------------------------------------------------------------- time_to_converge


def test_time_to_converge_cases():
    time = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    ind = np.array([
        # never, always, at 2, relapse (ok again from 4), only last, ends bad, boundary 1.0
        [5.0, 0.1, 3.0, 0.5, 2.0, 0.5, 1.0],
        [5.0, 0.2, 2.0, 0.5, 2.0, 0.5, 1.0],
        [5.0, 0.3, 1.0, 0.5, 2.0, 0.5, 1.0],
        [5.0, 0.4, 0.5, 1.5, 2.0, 0.5, 1.0],
        [5.0, 0.5, 0.2, 0.9, 2.0, 0.5, 1.0],
        [5.0, 1.0, 0.1, 0.1, 0.3, 1.1, 1.0],
    ])
    out = mt.time_to_converge(time, ind)
    np.testing.assert_array_equal(out, [np.nan, 0.0, 2.0, 4.0, 5.0, np.nan, 0.0])


def test_time_to_converge_uses_the_time_values_and_nan_is_not_converged():
    time = np.array([100.0, 250.0, 400.0])
    out = mt.time_to_converge(time, np.array([[2.0, np.nan], [0.5, np.nan], [0.5, 0.5]]))
    np.testing.assert_array_equal(out, [250.0, 400.0])


def test_time_to_converge_single_sample():
    np.testing.assert_array_equal(mt.time_to_converge(np.array([3.0]), np.array([[0.5, 2.0]])),
                                  [3.0, np.nan])


# --------------------------------------------------------------------------- lyapunov


def test_lyapunov_max_increase_decreasing():
    v = np.array([[5.0, 3.0], [4.0, 3.0], [1.0, 2.0]])
    assert mt.lyapunov_max_increase(v, 1e-6) == (0.0, True)


def test_lyapunov_max_increase_detects_increase():
    v = np.array([[10.0], [9.0], [9.5], [1.0]])
    inc, ok = mt.lyapunov_max_increase(v, 1e-6)
    assert inc == pytest.approx(0.5) and ok is False


def test_lyapunov_max_increase_within_tolerance():
    v = np.array([[1.0], [0.5], [0.5 + 5e-7], [0.1]])
    inc, ok = mt.lyapunov_max_increase(v, 1e-6)  # 5e-7 <= 1e-6 * 1.0
    assert inc == pytest.approx(5e-7) and ok is True
    inc, ok = mt.lyapunov_max_increase(v, 1e-7)
    assert ok is False


def test_lyapunov_max_increase_worst_run_and_scale():
    v = np.array([[1.0, 100.0], [1.0, 100.0 + 5e-5], [0.0, 0.0]])
    inc, ok = mt.lyapunov_max_increase(v, 1e-6)  # scale max |V(0)| = 100
    assert inc == pytest.approx(5e-5) and ok is True


def test_lyapunov_max_increase_short_and_zero():
    assert mt.lyapunov_max_increase(np.array([[1.0]]), 1e-6) == (0.0, True)
    assert mt.lyapunov_max_increase(np.zeros((4, 2)), 1e-6) == (0.0, True)


# --------------------------------------------------------------------------- NetCDF


TINY = {
    "scenario": {"name": "tiny-pc", "title": "tiny prescribed time-splay"},
    "fleet": {"n_vehicles": 3, "u_max": 0.5, "seed": 1, "runs": 2},
    "flow": {"kind": "rotating", "eta0": 0.3, "Omega": 0.01},
    "control": {"law": "prescribed_timesplay", "radius": 5.0, "gain": 0.05,
                "center": [1.0, 2.0], "informed": [0, 2], "phase_gain": 1.0},
    "simulation": {"t_final": 10.0, "dt": 0.5, "sample_dt": 1.0},
}


@pytest.fixture(scope="module")
def tiny_result():
    cfg = parse_scenario(TINY)
    return cfg, run(cfg)


def test_netcdf_round_trip(tiny_result, tmp_path):
    cfg, res = tiny_result
    ds = res.dataset
    path = save_dataset(ds, tmp_path / "sub" / "result.nc")
    assert path == tmp_path / "sub" / "result.nc"
    assert sorted(os.listdir(tmp_path / "sub")) == ["result.nc"]  # no .partial- left
    loaded = load_dataset(path)
    xr.testing.assert_identical(loaded, ds)
    assert loaded.attrs["seed"] == 1 and loaded.attrs["flowfleet_version"] == flowfleet.__version__
    assert math.isclose(loaded.attrs["u_max"], 0.5)
    assert parse_scenario(scenario_of(loaded)) == cfg
    assert mt.compute_metrics(loaded) == res.metrics


def test_load_dataset_is_in_memory_and_closes_the_file(tiny_result, tmp_path):
    ds = tiny_result[1].dataset
    path = save_dataset(ds, tmp_path / "result.nc")
    loaded = load_dataset(path)
    save_dataset(loaded, path)  # overwrite the file just read
    os.remove(path)
    assert float(loaded["x"].values.sum()) == pytest.approx(float(ds["x"].values.sum()))
    assert os.listdir(tmp_path) == []


def test_unconstrained_u_max_round_trips_as_inf(tmp_path):
    data = json.loads(json.dumps(TINY))
    del data["fleet"]["u_max"]
    ds = run(parse_scenario(data)).dataset
    loaded = load_dataset(save_dataset(ds, tmp_path / "r.nc"))
    assert math.isinf(loaded.attrs["u_max"])
    assert mt.compute_metrics(loaded)["u_max"] is None


def test_save_overwrites_atomically(tiny_result, tmp_path):
    ds = tiny_result[1].dataset
    path = tmp_path / "result.nc"
    path.write_bytes(b"old")
    save_dataset(ds, path)
    assert path.read_bytes()[:4] == b"\x89HDF"
    assert sorted(os.listdir(tmp_path)) == ["result.nc"]


def test_failed_save_leaves_no_partial_and_keeps_old_file(tiny_result, tmp_path, monkeypatch):
    ds = tiny_result[1].dataset
    path = tmp_path / "result.nc"
    path.write_bytes(b"previous result")

    def broken(self, target, *args, **kwargs):
        with open(target, "wb") as fh:
            fh.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    with pytest.raises(OSError, match="disk full"):
        save_dataset(ds, path)
    assert os.listdir(tmp_path) == ["result.nc"]
    assert path.read_bytes() == b"previous result"


def test_interrupted_save_leaves_no_partial(tiny_result, tmp_path, monkeypatch):
    ds = tiny_result[1].dataset

    def interrupted(self, target, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(xr.Dataset, "to_netcdf", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_dataset(ds, tmp_path / "result.nc")
    assert os.listdir(tmp_path) == []


def test_saved_file_mode_follows_umask(tiny_result, tmp_path):
    old = os.umask(0o022)
    try:
        path = save_dataset(tiny_result[1].dataset, tmp_path / "result.nc")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_round_trip_single_informed_vehicle(tmp_path):
    data = json.loads(json.dumps(TINY))
    data["control"]["informed"] = [1]
    data["fleet"]["runs"] = 1
    ds = run(parse_scenario(data)).dataset
    loaded = load_dataset(save_dataset(ds, tmp_path / "r.nc"))
    assert list(np.atleast_1d(loaded.attrs["informed"])) == [1]  # the value survives
    xr.testing.assert_identical(loaded, ds)
