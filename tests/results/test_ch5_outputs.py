"""Chapter-5 metrics and figures (Figs. 5.2, 5.3, 5.5, 5.6) on synthetic estimator datasets.

The datasets are small real runs (known basis flows) to which coefficient estimates
``a_hat`` and the other ch.-5 variables are added by hand, so every metric has a known
answer independent of the estimator.
"""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.quiver import Quiver  # noqa: E402

from flowfleet import figures as plotting  # noqa: E402
from flowfleet.config import parse_scenario  # noqa: E402
from flowfleet.config.tables import flow_from_config  # noqa: E402
from flowfleet.models.flows import CosineBasis, SinCosBasis  # noqa: E402
from flowfleet.results import metrics
from flowfleet.results.dataset import load_dataset, save_dataset  # noqa: E402
from flowfleet.runs.scenario import run  # noqa: E402
from tests.helpers.images import assert_png_drawn, figure_pixels  # noqa: E402

A = 0.35  # sup |f| = 2 sqrt(2) A = 0.99 < 1, the moderate-flow bound (2.4)
REGION = (-12.0, 10.0, -9.0, 14.0)  # not square, not centred: catches x/y mix-ups
CH5_FIGURES = {"coefficient_errors.png", "flow_comparison.png", "flow_percent_error.png"}


def _true_sincos(x, y):
    """The Fig. 5.2 flow with all a_n = A, written out independently of the basis code."""
    return A * (np.sin(x) + np.cos(y)) + 1j * A * (np.sin(2 * x) + np.cos(2 * y))


def _add_estimates(ds, basis, a_target, a_true, region, a0=None):
    """Add the ch.-5 schema: a_hat converging from a0 to a_target with rate 1/(k+1)."""
    t = ds["time"].values
    n_t, n_r, n_v = ds.sizes["time"], ds.sizes["run"], ds.sizes["vehicle"]
    a0 = np.zeros(basis.size, complex) if a0 is None else np.asarray(a0, complex)
    decay = np.exp(-t[:, None, None] / (1.0 + np.arange(n_v)))[..., None]  # (time, 1, N, 1)
    a_hat = a_target + (a0 - a_target) * np.broadcast_to(decay, (n_t, n_r, n_v, 1))
    return _with_estimates(ds, basis, a_hat, a_true, region)


def _with_estimates(ds, basis, a_hat, a_true, region):
    ds = ds.copy()
    tv, tvc = ("time", "run", "vehicle"), ("time", "run", "vehicle", "coefficient")
    a_hat = np.broadcast_to(np.asarray(a_hat, complex),
                            (ds.sizes["time"], ds.sizes["run"], ds.sizes["vehicle"], basis.size))
    r = ds["x"].values + 1j * ds["y"].values
    psi = basis.evaluate(r)[0]
    f_hat = np.sum(psi * a_hat, axis=-1)
    f = ds["flow_x"].values + 1j * ds["flow_y"].values
    ds["a_hat_re"] = (tvc, a_hat.real.copy())
    ds["a_hat_im"] = (tvc, a_hat.imag.copy())
    ds["f_hat_x"], ds["f_hat_y"] = (tv, f_hat.real), (tv, f_hat.imag)
    ds["z2_x"], ds["z2_y"] = (tv, (f_hat - f).real), (tv, (f_hat - f).imag)
    if a_true is None:
        ds["coef_error"] = (tv, np.full(f.shape, np.nan))
    else:
        ds["coef_error"] = (tv, np.max(np.abs(a_hat - a_true), axis=-1))
        ds.attrs["a_true_re"] = np.real(a_true).astype(float)
        ds.attrs["a_true_im"] = np.imag(a_true).astype(float)
    ds["graph_components"] = (("time", "run"), np.ones((ds.sizes["time"], ds.sizes["run"]), int))
    ds.attrs["estimator"] = "consensus"
    for key in [k for k in ds.data_vars if k.startswith("lyapunov_")]:
        ds[f"{key}_hat"] = ds[key]  # with an estimator the law's function is the estimated one
    ds.attrs["basis_json"] = json.dumps(basis.to_config())
    ds.attrs["region"] = list(region)
    return ds


@pytest.fixture(scope="module")
def plain_ds():
    """Three vehicles, two runs, in the Fig. 5.2 sine/cosine flow (a = 0.35), 5 s."""
    return run(parse_scenario({
        "scenario": {"name": "tiny-ch5", "title": "synthetic chapter-5 test"},
        "fleet": {"n_vehicles": 3, "seed": 1, "runs": 2, "initial": {"spread": 5.0}},
        "flow": {"kind": "basis", "basis": {"kind": "sincos"}, "coefficients": [A] * 4},
        "control": {"law": "circular", "omega0": 0.2, "gain": 0.2},
        "simulation": {"t_final": 5.0, "dt": 0.01, "sample_dt": 0.1},
    })).dataset


@pytest.fixture(scope="module")
def sincos_ds(plain_ds):
    """The known-basis case of Figs. 5.2-5.5: a_hat -> a_true, true coefficients recorded."""
    a = np.full(4, A, complex)
    return _add_estimates(plain_ds, SinCosBasis(), a, a, REGION)


@pytest.fixture(scope="module")
def cosine_ds():
    """The Fig. 5.6 case: a random 4x4 cosine flow estimated on a 2x5 basis (not in span)."""
    ds = run(parse_scenario({
        "scenario": {"name": "tiny-ch5-cosine"},
        "fleet": {"n_vehicles": 4, "seed": 2, "initial": {"center": [25.0, 25.0],
                                                          "spread": 8.0}},
        "flow": {"kind": "basis", "basis": {"kind": "cosine", "X": 50, "Y": 50, "n_x": 4,
                                            "n_y": 4},
                 "random": {"seed": 5, "max_speed": 0.5}},
        "control": {"law": "circular", "omega0": 0.1, "gain": 0.1},
        "simulation": {"t_final": 5.0, "dt": 0.05, "sample_dt": 0.25},
    })).dataset
    basis = CosineBasis(50, 50, 2, 5)
    target = 0.1 * np.exp(1j * np.arange(basis.size))
    return _add_estimates(ds, basis, target, None, (0.0, 50.0, 0.0, 50.0))


def _grid(region, n):
    x0, x1, y0, y1 = region
    return np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))


def _rms(f):
    return np.sqrt(np.mean(np.abs(f) ** 2))


# --------------------------------------------------------------------------- flow field


def test_estimated_flow_field_grid_and_true_flow(sincos_ds):
    gx, gy, f, f_hat = metrics.estimated_flow_field(sincos_ds, grid=9)
    assert gx.shape == gy.shape == f.shape == f_hat.shape == (9, 9)
    assert np.iscomplexobj(f) and np.iscomplexobj(f_hat)
    np.testing.assert_allclose(gx[0], np.linspace(REGION[0], REGION[1], 9))
    np.testing.assert_allclose(gy[:, 0], np.linspace(REGION[2], REGION[3], 9))
    np.testing.assert_allclose(f, _true_sincos(gx, gy), atol=1e-14)


def test_estimated_flow_field_selects_vehicle_time_and_run(plain_ds):
    a = np.full(4, A, complex)
    a_hat = np.zeros((plain_ds.sizes["time"], 2, 3, 4), complex)
    a_hat[-1, 0, -1] = a  # only the last vehicle of run 0 knows the flow, at the end
    a_hat[0, 1, 0] = [A, 0, 0, 0]  # vehicle 0 of run 1 knows a1 at t = 0
    ds = _with_estimates(plain_ds, SinCosBasis(), a_hat, a, REGION)
    gx, gy, f, f_hat = metrics.estimated_flow_field(ds, grid=7)
    np.testing.assert_allclose(f_hat, f, atol=1e-14)
    _, _, _, f_hat = metrics.estimated_flow_field(ds, vehicle=0, grid=7)
    assert np.all(f_hat == 0)
    _, _, _, f_hat = metrics.estimated_flow_field(ds, time_index=-2, grid=7)
    assert np.all(f_hat == 0)
    _, _, _, f_hat = metrics.estimated_flow_field(ds, run=1, vehicle=0, time_index=0, grid=7)
    np.testing.assert_allclose(f_hat, A * np.sin(gx), atol=1e-14)


def test_percent_error_known_answers(plain_ds):
    basis, a = SinCosBasis(), np.full(4, A, complex)
    gx, gy = _grid(REGION, 41)
    f = _true_sincos(gx, gy)
    rms = _rms(f)

    exact = _with_estimates(plain_ds, basis, a, a, REGION)
    pct, mean = metrics.flow_percent_error(exact)
    assert pct.shape == (41, 41)
    assert np.max(pct) < 1e-10 and mean < 1e-10

    for wrong in (np.zeros(4), 2 * a):  # |f^ - f| = |f| in both cases
        pct, mean = metrics.flow_percent_error(_with_estimates(plain_ds, basis, wrong, a, REGION))
        np.testing.assert_allclose(pct, 100 * np.abs(f) / rms, rtol=1e-12)
        assert mean == pytest.approx(100 * np.mean(np.abs(f)) / rms, rel=1e-12)
        assert 0 < mean <= 100  # mean |f| <= rms |f|

    delta = 0.1  # error in a1 only: f^ - f = delta sin x
    pct, mean = metrics.flow_percent_error(
        _with_estimates(plain_ds, basis, a + [delta, 0, 0, 0], a, REGION), grid=41)
    np.testing.assert_allclose(pct, 100 * delta * np.abs(np.sin(gx)) / rms, rtol=1e-9,
                               atol=1e-12)
    assert mean == pytest.approx(100 * delta * np.mean(np.abs(np.sin(gx))) / rms, rel=1e-9)


def test_percent_error_of_a_zero_flow_is_undefined(sincos_ds):
    ds = sincos_ds.copy()
    scenario = json.loads(ds.attrs["scenario_json"])
    scenario["flow"] = {"kind": "uniform", "value": 0.0}
    ds.attrs["scenario_json"] = json.dumps(scenario)
    pct, mean = metrics.flow_percent_error(ds, grid=5)
    assert np.all(np.isnan(pct)) and np.isnan(mean)
    assert metrics.coefficient_metrics(ds)["flow_percent_error"] is None
    plotting.plot_flow_percent_error(ds, grid=5).clear()  # draws, with a note


# --------------------------------------------------------------------------- metrics


def test_coefficient_metrics_of_a_converging_estimate(sincos_ds):
    out = metrics.coefficient_metrics(sincos_ds)
    json.dumps(out, allow_nan=False)
    t_end = float(sincos_ds["time"].values[-1])
    # |a0 - a| = A for every coefficient; the slowest vehicle (k = 3) decays as e^(-t/3)
    assert out["final_coefficient_error"] == pytest.approx(A * np.exp(-t_end / 3), rel=1e-12)
    assert out["flow_percent_error"] == pytest.approx(metrics.flow_percent_error(sincos_ds)[1])
    assert out["flow_percent_error"] == pytest.approx(
        100 * np.exp(-t_end / 3) * np.mean(np.abs(_true_sincos(*_grid(REGION, 41))))
        / _rms(_true_sincos(*_grid(REGION, 41))), rel=1e-9)
    assert out["graph_connected_fraction"] == 1.0
    assert out["disconnections"] == [] and out["disconnection_count"] == 0


def test_coefficient_metrics_of_an_exact_estimate(plain_ds):
    a = np.full(4, A, complex)
    out = metrics.coefficient_metrics(_with_estimates(plain_ds, SinCosBasis(), a, a, REGION))
    assert out["final_coefficient_error"] == 0.0
    assert out["flow_percent_error"] == pytest.approx(0.0, abs=1e-10)


def test_true_coefficients_from_the_scenario_when_not_recorded(sincos_ds):
    ds = sincos_ds.drop_vars("coef_error")
    for key in ("a_true_re", "a_true_im"):
        del ds.attrs[key]
    assert (metrics.coefficient_metrics(ds)["final_coefficient_error"]
            == pytest.approx(metrics.coefficient_metrics(sincos_ds)["final_coefficient_error"]))


def test_flow_outside_the_basis(cosine_ds):
    out = metrics.coefficient_metrics(cosine_ds)
    json.dumps(out, allow_nan=False)
    assert out["final_coefficient_error"] is None
    # the region mean of 100 |f^ - f| / rms |f| with the random 4 x 4 field rebuilt from the
    # scenario and the last vehicle's final estimate a(1 - e^(-5/4)) on the 2 x 5 basis
    gx, gy = _grid((0.0, 50.0, 0.0, 50.0), 41)
    r = gx + 1j * gy
    t = float(cosine_ds["time"].values[-1])
    f = flow_from_config(json.loads(cosine_ds.attrs["scenario_json"])["flow"]).velocity(r, t)
    basis = CosineBasis(50, 50, 2, 5)
    a = 0.1 * np.exp(1j * np.arange(basis.size)) * (1.0 - np.exp(-t / 4.0))
    f_hat = np.sum(basis.evaluate(r)[0] * a, axis=-1)
    expected = 100.0 * np.mean(np.abs(f_hat - f)) / _rms(f)
    assert out["flow_percent_error"] == pytest.approx(expected, rel=1e-9)
    # not in the span: no estimate on this basis has an RMS error below the least-squares
    # fit's over the grid (about 23 % here), and this one's is above it
    psi = basis.evaluate(r)[0].reshape(-1, basis.size)
    best = np.linalg.lstsq(psi, f.ravel(), rcond=None)[0]
    floor = 100.0 * _rms(psi @ best - f.ravel()) / _rms(f)
    assert floor > 10.0
    assert _rms(metrics.flow_percent_error(cosine_ds)[0]) >= floor
    ax = plotting.plot_coefficient_errors(cosine_ds).axes[0]
    assert ax.get_yscale() == "linear"
    n_t = cosine_ds.sizes["time"]
    assert len([ln for ln in ax.get_lines() if len(ln.get_xdata()) == n_t]) == 2 * 10  # Re, Im


def test_graph_connectivity_on_handmade_components(sincos_ds):
    n_t = sincos_ds.sizes["time"]
    t = sincos_ds["time"].values
    comps = np.ones((n_t, 2), int)
    comps[10:15, 0] = 2
    comps[0:3, 1] = 3
    comps[-4:, 1] = 2  # ends disconnected
    ds = sincos_ds.assign(graph_components=(("time", "run"), comps))
    out = metrics.coefficient_metrics(ds)
    assert out["graph_connected_fraction"] == pytest.approx((2 * n_t - 12) / (2 * n_t))
    want = [(0, t[10], t[15]), (1, t[0], t[3]), (1, t[-4], t[-1])]
    assert out["disconnection_count"] == 3
    assert len(out["disconnections"]) == 3
    for got, (r, start, end) in zip(out["disconnections"], want, strict=True):
        assert set(got) == {"run", "start", "end", "duration"}
        assert got["run"] == r and isinstance(got["run"], int)
        assert got["start"] == pytest.approx(start) and got["end"] == pytest.approx(end)
        assert got["duration"] == pytest.approx(end - start)
    json.dumps(out, allow_nan=False)

    flicker = np.ones((n_t, 2), int)
    flicker[1:-1:2, 0] = 2  # 25 one-sample disconnections in run 0
    out = metrics.coefficient_metrics(ds.assign(graph_components=(("time", "run"), flicker)))
    assert out["disconnection_count"] == 25
    assert len(out["disconnections"]) == metrics.MAX_DISCONNECTIONS == 20
    assert out["disconnections"][0]["start"] == pytest.approx(t[1])

    assert metrics.coefficient_metrics(ds.drop_vars("graph_components"))[
        "graph_connected_fraction"] is None


def test_metrics_survive_a_netcdf_round_trip(sincos_ds, tmp_path):
    back = load_dataset(save_dataset(sincos_ds, tmp_path / "result.nc"))
    assert metrics.coefficient_metrics(back) == metrics.coefficient_metrics(sincos_ds)


# --------------------------------------------------------------------------- figures


def test_flow_comparison_arrows(sincos_ds):
    fig = Figure()
    ax = fig.add_subplot()
    assert plotting.plot_flow_comparison(sincos_ds, grid=6, ax=ax) is ax
    quivers = [c for c in ax.collections if isinstance(c, Quiver)]
    assert len(quivers) == 2
    assert all(q.N == 36 for q in quivers)
    gray, gold = (tuple(q.get_facecolor()[0]) for q in quivers)
    assert gray != gold


def test_coefficient_errors_log_axis(sincos_ds):
    fig = plotting.plot_coefficient_errors(sincos_ds, run=1, vehicle=0)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    n_t = sincos_ds.sizes["time"]
    assert len([ln for ln in ax.get_lines() if len(ln.get_xdata()) == n_t]) == 4
    assert "k = 1" in ax.get_title()


def test_percent_error_map_has_colorbar(sincos_ds):
    fig = plotting.plot_flow_percent_error(sincos_ds, grid=11)
    assert len(fig.axes) == 2  # the map and its colorbar
    mean = metrics.flow_percent_error(sincos_ds, grid=11)[1]
    assert f"region mean {mean:.3g} %" in fig.axes[0].get_title()


def test_scenario_figures_writes_the_chapter5_panels(sincos_ds, plain_ds, tmp_path):
    paths = plotting.scenario_figures(sincos_ds, tmp_path / "ch5", dpi=40)
    names = {p.name for p in paths}
    assert CH5_FIGURES <= names
    figures = dict(plotting.scenario_figure_jobs(sincos_ds))
    for p in paths:
        assert_png_drawn(p, figure_pixels(figures[p.name](), 40))
    assert not list((tmp_path / "ch5").glob(".partial-*"))
    plain = plotting.scenario_figures(plain_ds, tmp_path / "plain", dpi=40)
    assert not CH5_FIGURES & {p.name for p in plain}
    assert names - CH5_FIGURES == {p.name for p in plain}


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize("func", [
    metrics.estimated_flow_field, metrics.flow_percent_error, metrics.coefficient_metrics,
    plotting.plot_coefficient_errors, plotting.plot_flow_comparison,
    plotting.plot_flow_percent_error,
])
def test_needs_coefficient_estimates(func, plain_ds):
    with pytest.raises(ValueError, match="basis-function flow estimator.*a_hat_re"):
        func(plain_ds)


def test_bad_arguments(sincos_ds):
    with pytest.raises(IndexError, match="vehicle=3"):
        metrics.estimated_flow_field(sincos_ds, vehicle=3)
    with pytest.raises(IndexError, match="run=2"):
        plotting.plot_flow_comparison(sincos_ds, run=2)
    with pytest.raises(IndexError, match="time_index"):
        metrics.flow_percent_error(sincos_ds, time_index=10_000)
    with pytest.raises(ValueError, match="grid"):
        metrics.estimated_flow_field(sincos_ds, grid=1)
    with pytest.raises(TypeError):
        metrics.coefficient_metrics(xr.DataArray([1.0]))
    bad = sincos_ds.copy()
    bad.attrs["region"] = [1.0, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="region"):
        metrics.estimated_flow_field(bad)


def test_axes_passthrough(sincos_ds):
    fig = Figure()
    ax = fig.add_subplot()
    assert isinstance(plotting.plot_coefficient_errors(sincos_ds, ax=ax), Axes)
