"""The interactive page (``flowfleet view``), its panel registry, the simulator's sample
hook and the live page's feed and server, without a browser (see test_viewer_browser.py)."""

from __future__ import annotations

import contextlib
import html
import io
import json
import os
import re
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
import warnings

import numpy as np
import pytest
import xarray as xr

from flowfleet.cli.main import main
from flowfleet.config import parse_scenario
from flowfleet.config.scenarios import scenario_text
from flowfleet.core.errors import ConfigError
from flowfleet.figures import viewer
from flowfleet.figures.viewer import (
    PANELS,
    build_view,
    panel_availability,
    register_panel,
    select_view,
    write_view,
)
from flowfleet.figures.viewer.panels_targets import MANEUVER_COLOR
from flowfleet.figures.viewer.registry import PanelUnavailable
from flowfleet.results import flight as flight_metrics
from flowfleet.results import metrics
from flowfleet.results import targets as target_metrics
from flowfleet.runs.live import LiveFeed, LiveServer
from flowfleet.runs.scenario import run, run_scenario
from tests.helpers import REPO
from tests.helpers.viewer_scenarios import (
    GROUNDSTATION_SCENARIOS,
    TARGET_SCENARIOS,
    short_config,
    short_result,
    short_table,
)

SRC = REPO / "src"


def call(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def model(layout, name: str):
    (found,) = list(layout.select({"name": name}))
    return found


def stores_of(layout) -> dict:
    """The glue's arrays (flat float32), from the slider's callback."""
    slider = model(layout, "time_slider")
    (callback,) = slider.js_property_callbacks["change:value"]
    return callback.args


# --------------------------------------------------------------------------- registry


def test_every_panel_declares_its_needs_and_unmet_needs_say_why():
    ds = short_result("fig3.2")
    available, left_out = panel_availability(ds)
    names = [p.name for p in available]
    assert {"tracks", "vehicles", "centers", "circle", "flow", "center_spread",
            "radius_error", "splay_error", "lyapunov"} <= set(names)
    reasons = {p.name: why for p, why in left_out}
    assert "'z1_x'" in reasons["estimator_errors"] and "[estimation]" in reasons["estimator_errors"]
    assert "'a_hat_re'" in reasons["flow_estimate"]
    assert "center_x" in reasons["center_offset"]
    for panel in PANELS.values():  # every declared need is a name, every panel has a kind
        assert panel.kind in ("layer", "figure", "series")
        assert all(isinstance(v, str) and v for v in panel.needs + panel.needs_attrs)


def test_a_missing_variable_leaves_its_panel_out_and_the_page_says_why(tmp_path):
    ds = short_result("fig3.2").drop_vars(["psi", "lyapunov_V", "lyapunov_S"])
    report = write_view(ds, tmp_path / "view.html")
    assert "splay_error" in report.left_out and "'psi'" in report.left_out["splay_error"]
    assert "lyapunov" in report.left_out
    assert "tracks" in report.panels and "center_spread" in report.panels
    layout, _ = build_view(ds)
    notes = html.unescape(model(layout, "notes").text)
    assert "the result has no variable 'psi' (they come from a time-splay law" in notes
    assert "3 panel(s) left out" not in notes and "panel(s) left out" in notes


def test_a_new_panel_is_one_declaration():
    ds = short_result("fig3.1")
    seen = []

    @register_panel("test_target", "a target (test)", kind="series", needs=("target_x",),
                    hint="a moving-target run (ch. 6)")
    def _target(ctx):
        fig = ctx.series_figure("target east", "m", log=False)
        src = ctx.series_source("east", {"v": ctx.series_values("target_x")})
        fig.line("t", "v", source=src)
        seen.append(ctx.sel.series.size)

    try:
        with pytest.raises(ValueError, match="already registered"):
            register_panel("test_target", "again", kind="series")(_target)
        _, report = build_view(ds)
        assert "test_target" in report.left_out
        assert "moving-target run (ch. 6)" in report.left_out["test_target"]
        with_target = ds.assign(target_x=(("time", "run"), np.ones((ds.sizes["time"], 1))))
        layout, report = build_view(with_target)
        assert "test_target" in report.panels and seen == [ds.sizes["time"]]
        assert model(layout, "test_target.east").data["v"].tolist() == [1.0] * seen[0]
    finally:
        PANELS.pop("test_target")


def test_a_panel_can_add_a_plane_view_in_another_frame_with_a_toggle():
    ds = short_result("fig3.2")

    @register_panel("test_frame", "vehicles about the mean center", kind="layer",
                    needs=("x", "y"), order=99)
    def _frame(ctx):
        c = ctx.frame_metric(lambda s: metrics.centers(s).mean(axis=-1))[..., None]
        fig = ctx.add_plane("centered frame", "about the mean center", (-15, 15, -15, 15))
        src = ctx.frame_source("relative", {"x": ctx.vehicle_frames("x") - c.real,
                                            "y": ctx.vehicle_frames("y") - c.imag})
        fig.scatter("x", "y", source=src, legend_label="vehicles")

    try:
        layout, report = build_view(ds)
    finally:
        PANELS.pop("test_frame")
    toggle = model(layout, "plane_toggle")
    assert toggle.labels == ["inertial frame", "centered frame"] and toggle.active == 0
    assert model(layout, "test_frame.plane").visible is False
    assert model(layout, "plane").visible is True
    _, report = build_view(ds)
    assert not list(build_view(ds)[0].select({"name": "plane_toggle"}))


def test_the_docs_example_panel_runs_as_written():
    docs = (REPO / "docs" / "viewer.md").read_text()
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", docs, flags=re.S)
               if "@register_panel" in b]
    ds = short_result("fig3.1")
    try:
        exec(compile(code, "docs/viewer.md", "exec"), {})  # noqa: S102 - our own docs
        layout, report = build_view(ds)
    finally:
        PANELS.pop("first_vehicle", None)
    assert "first_vehicle" in report.panels
    shown = model(layout, "first_vehicle.position").data
    assert shown["x"].tolist() == [np.float32(ds["x"].values[-1, 0, 0])]
    for name in PANELS:  # the docs' panel table lists every panel
        assert f"`{name}`" in docs or name.startswith("test_"), name


def test_a_panel_that_finds_it_cannot_draw_is_rolled_back():
    ds = short_result("fig3.2").copy()
    ds.attrs["scenario_json"] = json.dumps({"flow": {"kind": "no-such-flow"}})
    layout, report = build_view(ds)
    assert "flow" in report.left_out and "cannot be rebuilt" in report.left_out["flow"]
    assert not list(layout.select({"name": "flow.arrows"}))
    assert "tracks" in report.panels


# --------------------------------------------------------------------------- the page


def test_the_page_is_self_contained(tmp_path):
    report = write_view(short_result("fig3.2"), tmp_path)
    assert report.path == tmp_path / "view.html"
    text = report.path.read_text()
    assert report.size_bytes == len(text.encode())
    assert not re.search(r"<script[^>]+src=", text), "a script is loaded from elsewhere"
    assert not re.search(r"<link[^>]+href=", text), "a stylesheet is loaded from elsewhere"
    assert "Bokeh" in text and report.size_bytes > 1_000_000  # BokehJS inlined
    assert report.size_bytes < 4_000_000
    assert not list(tmp_path.glob(".partial-*"))


def test_frames_hold_the_dataset_values_of_the_drawn_vehicles():
    ds = short_result("fig4.3")
    layout, _ = build_view(ds, max_frames=10)
    args = stores_of(layout)
    sel = select_view(ds, max_frames=10)
    frames = model(layout, "frames").data
    assert np.array_equal(frames["index"], sel.frames)
    assert np.allclose(frames["t"], ds["time"].values[sel.frames])
    x = args["stores"]["vehicles.positions.x"].reshape(1, sel.frames.size, -1)
    expected = ds["x"].values[sel.frames][:, :1].transpose(1, 0, 2).astype(np.float32)
    assert np.array_equal(x, expected)
    rhat = args["stores"]["estimated_positions.positions.y"].reshape(1, sel.frames.size, -1)
    assert np.array_equal(rhat[0], ds["r_hat_y"].values[sel.frames, 0].astype(np.float32))
    # the page opens at the last frame
    shown = model(layout, "vehicles.positions").data
    assert np.array_equal(shown["x"], ds["x"].values[-1, 0].astype(np.float32))


def test_time_series_are_the_metrics_functions_values():
    ds = short_result("fig3.2")
    layout, _ = build_view(ds)
    sel = select_view(ds)
    spread = model(layout, "center_spread.center_spread").data["v"]
    assert np.array_equal(spread, metrics.center_spread(ds)[sel.series, 0].astype(np.float32))
    splay = model(layout, "splay_error.splay_error").data["v"]
    assert np.array_equal(splay, metrics.splay_error(ds)[sel.series, 0].astype(np.float32))
    est = short_result("fig4.1")
    layout, _ = build_view(est)
    z1 = model(layout, "estimator_errors.errors").data["z1"]
    expected = metrics.position_estimate_error(est).max(axis=-1)[:, 0]
    assert np.allclose(z1, np.maximum(expected, 1e-12 * expected.max()), rtol=1e-6)


def test_position_and_flow_estimate_errors_are_the_norms_of_z():
    ds = short_result("fig4.1")
    z1 = metrics.position_estimate_error(ds)
    assert z1.shape == ds["z1_x"].shape
    assert np.allclose(z1, np.abs(ds["z1_x"].values + 1j * ds["z1_y"].values))
    z2 = metrics.flow_estimate_error(ds)
    assert np.isclose(z2[-1].max(), metrics.compute_metrics(ds)["final_flow_estimate_error"])


def test_true_and_estimated_flow_come_from_the_estimator():
    ds = short_result("fig5.6")
    layout, report = build_view(ds, max_frames=12)
    assert "flow_estimate" in report.panels
    args = stores_of(layout)
    sel = select_view(ds, max_frames=12)
    gx, gy, f_true, f_hat = metrics.estimated_flow_field(ds, 0, -1, int(sel.frames[5]), 13)
    hat = model(layout, "flow_estimate.estimated").data  # opens at the last frame
    _, _, _, f_last = metrics.estimated_flow_field(ds, 0, -1, int(sel.frames[-1]), 13)
    assert np.array_equal(hat["x0"], gx.ravel())
    tips = args["stores"]["flow_estimate.estimated.x1"].reshape(sel.frames.size, -1)
    scale = (tips[5] - gx.ravel()) / f_hat.real.ravel()
    finite = np.abs(f_hat.real.ravel()) > 1e-3
    assert np.allclose(scale[finite], scale[finite][0], rtol=1e-3)
    assert np.allclose(hat["x1"] - gx.ravel(), scale[finite][0] * f_last.real.ravel(),
                       atol=1e-4)
    # the true arrows: the true flow at the same scale, the longest 0.85 grid spacings long
    true = model(layout, "flow_estimate.true").data
    _, _, f_true, _ = metrics.estimated_flow_field(ds, 0, -1, int(sel.frames[-1]), 13)
    assert np.allclose(true["x1"] - gx.ravel(), scale[finite][0] * f_true.real.ravel(),
                       atol=1e-4)
    assert np.allclose(true["y1"] - gy.ravel(), scale[finite][0] * f_true.imag.ravel(),
                       atol=1e-4)
    longest = np.hypot(true["x1"] - gx.ravel(), true["y1"] - gy.ravel()).max()
    assert longest == pytest.approx(0.85 * np.ptp(gx) / 12, rel=1e-5)


def test_a_batch_gets_a_run_selector_with_each_runs_data():
    ds = short_result("fig3.2", runs=3)
    layout, report = build_view(ds, max_frames=8)
    select = model(layout, "run_select")
    assert [label for _, label in select.options] == ["run 0", "run 1", "run 2"]
    sel = select_view(ds, max_frames=8)
    x = stores_of(layout)["stores"]["vehicles.positions.x"].reshape(3, sel.frames.size, -1)
    assert np.array_equal(x[2], ds["x"].values[sel.frames, 2].astype(np.float32))
    assert "all 3 runs" in report.statement


def test_a_fleet_of_100000_is_sampled_the_metrics_use_all_and_the_file_stays_small(tmp_path):
    table = {"scenario": {"name": "big", "title": "10^5 vehicles"},
             "fleet": {"n_vehicles": 100_000, "seed": 4, "initial": {"spread": 50.0}},
             "flow": {"kind": "uniform", "value": 0.3},
             "control": {"law": "circular", "omega0": 0.05, "gain": 0.1},
             "simulation": {"t_final": 8.0, "dt": 0.5, "sample_dt": 2.0}}
    ds = run(parse_scenario(table)).dataset
    report = write_view(ds, tmp_path / "view.html")
    assert "drawing 200 of 100,000 vehicles" in report.statement
    assert report.size_bytes < 3_000_000
    layout, _ = build_view(ds)
    assert len(model(layout, "vehicles.positions").data["x"]) == 200
    spread = model(layout, "center_spread.center_spread").data["v"]
    assert np.array_equal(spread, metrics.center_spread(ds)[:, 0].astype(np.float32))


def test_a_one_sample_or_diverged_result_still_gets_a_page(tmp_path):
    ds = short_result("fig3.2")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        one = write_view(ds.isel(time=[0]), tmp_path / "one.html")
        bad = ds.copy(deep=True)
        for name in ("x", "center_x", "center_y"):
            bad[name][5:] = np.nan
        broken = write_view(bad, tmp_path / "nan.html")
    assert "tracks" in one.panels and "a single sample (no slider)" in one.statement
    assert "tracks" in broken.panels and "center_spread" in broken.panels


# --------------------------------------------------------------------------- chapter 6

#: Panels every run about a moving target gets, and those only some get.
TARGET_PANELS = {"target_frame", "equivalent_flow", "inertial_frame", "target_circle_distance",
                 "target_speed"}
TARGET_OPTIONAL = {"inertial_wind", "target_estimate", "target_velocity_error"}


@pytest.mark.parametrize("name", TARGET_SCENARIOS)
def test_every_target_scenario_gets_both_frames_a_toggle_and_the_target_panels(name):
    ds = short_result(name)
    layout, report = build_view(ds)
    assert TARGET_PANELS <= set(report.panels)
    tracker = "target_v_hat_x" in ds
    assert ("target_estimate" in report.panels) is tracker
    assert ("target_velocity_error" in report.panels) is tracker
    assert "there is no wind" in report.left_out["inertial_wind"]  # none of them has wind
    assert "frame B" in report.left_out["flow"] and "equivalent_flow" in report.left_out["flow"]
    toggle = model(layout, "plane_toggle")
    assert toggle.labels == ["target frame B", "inertial frame"] and toggle.active == 0
    assert model(layout, "plane").visible and not model(layout, "inertial_frame.plane").visible
    assert model(layout, "plane").title.text.startswith("target frame B")
    series = [n for n in report.panels if PANELS[n].kind == "series"]
    assert series[:2] == ["target_circle_distance", "target_speed"]  # first below the plane
    assert "target " + ds.attrs["target_kind"] in html.unescape(model(layout, "header").text)


def test_other_results_leave_the_target_panels_out_saying_what_produces_them():
    layout, report = build_view(short_result("fig3.2"))
    for name in TARGET_PANELS | TARGET_OPTIONAL:
        assert name in report.left_out, name
        assert ("moving-target run (ch. 6" in report.left_out[name]
                or "range-bearing tracker" in report.left_out[name]), name
    assert "flow" in report.panels
    assert not list(layout.select({"name": "plane_toggle"}))
    assert model(layout, "plane").title.text.startswith("plane: x east")


def test_the_inertial_plane_holds_the_dataset_positions_the_target_and_its_circle():
    ds = short_result("fig6.5", samples=120)  # the car starts at t = 53 s
    layout, report = build_view(ds, max_frames=40)
    sel = select_view(ds, max_frames=40)
    n_f = sel.frames.size
    stores = stores_of(layout)["stores"]
    for name in ("x", "y"):
        shown = stores[f"inertial_frame.positions.{name}"].reshape(1, n_f, -1)[0]
        assert np.array_equal(shown, ds[f"inertial_{name}"].values[sel.frames, 0]
                              .astype(np.float32))
        track = ds[f"target_{name}"].values[sel.frames].astype(np.float32)
        assert np.array_equal(stores[f"inertial_frame.target.{name}"], track)
        assert np.array_equal(stores[f"inertial_frame.target_trail.{name}"], track)
    center = target_metrics.target_circle_center(ds)[sel.frames]
    assert np.array_equal(stores["inertial_frame.circle.x"], center.real.astype(np.float32))
    assert np.array_equal(stores["inertial_frame.circle.y"], center.imag.astype(np.float32))
    assert np.array_equal(stores["inertial_frame.target.speed"],
                          target_metrics.target_speed(ds)[sel.frames].astype(np.float32))
    # the frame does not rotate: the heading is the same in both planes
    assert np.array_equal(stores["inertial_frame.positions.angle"],
                          stores["vehicles.positions.angle"])
    fixes = model(layout, "inertial_frame.fixes").data
    assert np.array_equal(fixes["x"], ds["fix_x"].values)
    # the page opens at the last frame, in both frames
    assert np.array_equal(model(layout, "inertial_frame.positions").data["y"],
                          ds["inertial_y"].values[-1, 0].astype(np.float32))
    assert np.array_equal(model(layout, "vehicles.positions").data["y"],
                          ds["y"].values[-1, 0].astype(np.float32))
    target = model(layout, "inertial_frame.target").data
    assert target["x"].tolist() == [np.float32(ds["target_x"].values[-1])]
    assert model(layout, "target_frame.target").data == {"x": [0.0], "y": [0.0]}
    radius = model(layout, "inertial_frame.circle").data["r"]
    assert radius == [ds.attrs["radius"]]
    x0, x1, y0, y1 = (model(layout, "inertial_frame.plane").x_range.start,
                      model(layout, "inertial_frame.plane").x_range.end,
                      model(layout, "inertial_frame.plane").y_range.start,
                      model(layout, "inertial_frame.plane").y_range.end)
    assert x0 < ds["inertial_x"].min() and x1 > ds["inertial_x"].max()  # everything in view
    assert y0 < center.imag.min() - radius[0] and y1 > center.imag.max() + radius[0]


def test_only_the_plane_view_shown_follows_the_slider_and_the_toggle_catches_up():
    layout, _ = build_view(short_result("fig6.2"))
    args = stores_of(layout)
    planes = {b["source"].name: b["plane"] for b in args["bindings"]}
    assert planes["vehicles.positions"] == 0 and planes["equivalent_flow.arrows"] == 0
    assert planes["inertial_frame.positions"] == 1 and planes["inertial_frame.target"] == 1
    assert planes["target_speed.speed"] == -1  # a time series: always updated
    toggle = model(layout, "plane_toggle")
    assert args["plane_toggle"] is toggle
    glue = model(layout, "time_slider").js_property_callbacks["change:value"][0]
    assert glue in toggle.js_property_callbacks["change:active"]  # a new plane: every source


def test_a_target_batch_holds_each_runs_inertial_positions_and_estimate():
    ds = short_result("urban_tracker", runs=3)
    layout, _ = build_view(ds, max_frames=10)
    sel = select_view(ds, max_frames=10)
    stores = stores_of(layout)["stores"]
    x = stores["inertial_frame.positions.x"].reshape(3, sel.frames.size, -1)
    p = stores["target_estimate.position.x"].reshape(3, sel.frames.size)
    for run_ in range(3):
        assert np.array_equal(x[run_], ds["inertial_x"].values[sel.frames, run_]
                              .astype(np.float32))
        assert np.array_equal(p[run_], ds["target_p_hat_x"].values[sel.frames, run_]
                              .astype(np.float32))
    assert not np.array_equal(x[0], x[2])  # the runs differ (their random starts)


def _arrow_scale(data: dict, tips: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Drawn length per unit of flow of each arrow component that is not ~0."""
    shafts = tips - data["x0"][None]
    big = np.abs(f.real) > 1e-3 * np.abs(f).max()
    return shafts[big] / f.real[big]


def test_equivalent_flow_arrows_are_f_prime_from_the_metrics():
    ds = short_result("fig6.2", samples=60)
    layout, report = build_view(ds, max_frames=30)
    sel = select_view(ds, max_frames=30)
    data = model(layout, "equivalent_flow.arrows").data
    r = np.asarray(data["x0"]) + 1j * np.asarray(data["y0"])
    assert r.size == 49  # a spatially uniform f': a 7 x 7 grid, as Figs. 6.2(b,c)
    f = np.stack([target_metrics.equivalent_flow_field(ds, int(i), r) for i in sel.frames])
    v_o = ds["target_vx"].values + 1j * ds["target_vy"].values
    assert np.allclose(f, -v_o[sel.frames, None])  # no wind: f' = -v_O everywhere
    tips = stores_of(layout)["stores"]["equivalent_flow.arrows.x1"].reshape(sel.frames.size, -1)
    scale = _arrow_scale(data, tips, f)
    assert scale.size > 0 and np.allclose(scale, scale[0], rtol=1e-4)
    assert np.allclose(data["x1"] - data["x0"], scale[0] * f[-1].real, atol=1e-4)


def test_with_wind_frame_b_shows_wind_minus_v_o_and_the_inertial_plane_the_wind():
    table = short_table("fig6.2", samples=40)
    table["flow"] = {"kind": "basis", "basis": {"kind": "sincos"},
                     "coefficients": [0.05, -0.04, 0.03, 0.06]}
    ds = run(parse_scenario(table)).dataset
    layout, report = build_view(ds)
    assert {"equivalent_flow", "inertial_wind"} <= set(report.panels)
    assert "frame B" in report.left_out["flow"]  # f_I is not drawn on the frame-B plane
    sel = select_view(ds)
    for panel, fn in (("equivalent_flow", target_metrics.equivalent_flow_field),
                      ("inertial_wind", target_metrics.wind_field)):
        data = model(layout, f"{panel}.arrows").data
        r = np.asarray(data["x0"]) + 1j * np.asarray(data["y0"])
        assert r.size == 225  # a spatially varying field: a 15 x 15 grid
        f = np.stack([fn(ds, int(i), r) for i in sel.frames])
        stores = stores_of(layout)["stores"]
        if panel == "inertial_wind":  # a steady wind: the same at every frame, stored once
            assert f"{panel}.arrows.x1" not in stores and np.allclose(f, f[:1])
            tips = np.broadcast_to(np.asarray(data["x1"]), f.shape)
        else:  # f' moves with the target's velocity
            tips = stores[f"{panel}.arrows.x1"].reshape(sel.frames.size, -1)
        scale = _arrow_scale(data, tips, f)
        assert scale.size > 100 and np.allclose(scale, scale[0], rtol=1e-3)
    wind = model(layout, "inertial_wind.arrows")
    plane = model(layout, "inertial_frame.plane")
    assert plane.renderers[0].data_source is wind  # beneath the tracks and the vehicles


def test_target_series_are_the_target_metrics_values():
    from bokeh.models import Span

    ds = short_result("urban_tracker", samples=120)
    layout, report = build_view(ds)
    sel = select_view(ds)
    dist = model(layout, "target_circle_distance.distance").data
    d = target_metrics.circle_distance(ds)[sel.series, 0]
    assert np.allclose(dist["max"], d.max(axis=-1), rtol=1e-6)
    assert np.allclose(dist["mean"], d.mean(axis=-1), rtol=1e-6)
    speed = model(layout, "target_speed.speed").data["v"]
    assert np.allclose(speed, target_metrics.target_speed(ds)[sel.series], rtol=1e-6)
    expected = target_metrics.reconvergence_times(ds)
    assert len(expected) >= 2  # the car starts at 53 s and turns at 93 s
    marks = model(layout, "target_speed.maneuvers").data
    assert marks["t"] == [m["time"] for m in expected]
    assert marks["kinds"] == ["/".join(m["kinds"]) for m in expected]
    for name in ("target_circle_distance", "target_speed", "target_velocity_error"):
        spans = [a for a in model(layout, f"{name}.figure").center
                 if isinstance(a, Span) and a.line_color == MANEUVER_COLOR]
        assert sorted(s.location for s in spans) == [m["time"] for m in expected]
    errors = model(layout, "target_velocity_error.errors").data
    v_hat = ds["target_v_hat_x"].values[:, 0] + 1j * ds["target_v_hat_y"].values[:, 0]
    v_o = ds["target_vx"].values + 1j * ds["target_vy"].values
    assert np.allclose(target_metrics.tracker_velocity_error(ds)[:, 0], np.abs(v_hat - v_o))
    assert np.allclose(errors["error"], np.abs(v_hat - v_o)[sel.series], rtol=1e-6)
    assert np.allclose(errors["sigma"], ds["target_v_sigma"].values[sel.series, 0], rtol=1e-6)
    estimate = stores_of(layout)["stores"]["target_estimate.position.x"]
    assert np.array_equal(estimate, ds["target_p_hat_x"].values[sel.frames, 0]
                          .astype(np.float32))


def test_target_panels_without_their_variables_are_left_out_and_say_why():
    ds = short_result("urban_tracker")
    layout, report = build_view(ds.drop_vars(["inertial_x"]))
    assert "'inertial_x'" in report.left_out["inertial_frame"]
    assert "moving-target run (ch. 6" in report.left_out["inertial_frame"]
    assert "no inertial plane" in report.left_out["target_estimate"]
    assert not list(layout.select({"name": "plane_toggle"}))
    assert "target_frame" in report.panels and "target_speed" in report.panels
    assert model(layout, "plane").title.text.startswith("target frame B")  # still frame B
    notes = html.unescape(model(layout, "notes").text)
    assert "the result has no variable 'inertial_x'" in notes

    # a target track that is not over time: its panels are left out, the page still made
    bad = ds.assign(target_x=(("time", "run"), ds["target_x"].values[:, None]))
    layout, report = build_view(bad)
    for name in ("target_frame", "inertial_frame", "equivalent_flow", "target_speed"):
        assert "'target_x' is over ('time', 'run'), not (time,)" in report.left_out[name], name
    assert "tracks" in report.panels and not list(layout.select({"name": "plane_toggle"}))
    assert model(layout, "plane").title.text.startswith("plane: x east")  # rolled back

    unknown = ds.copy()
    unknown.attrs = {k: v for k, v in ds.attrs.items() if k != "scenario_json"}
    _, report = build_view(unknown)
    assert "attribute 'scenario_json'" in report.left_out["equivalent_flow"]
    broken = ds.copy()
    broken.attrs["scenario_json"] = json.dumps({"flow": {"kind": "no-such-flow"}})
    layout, report = build_view(broken)
    assert "cannot be rebuilt" in report.left_out["equivalent_flow"]
    assert "cannot be rebuilt" in report.left_out["inertial_wind"]
    assert not list(layout.select({"name": "equivalent_flow.arrows"}))
    assert "inertial_frame" in report.panels


def test_a_panel_failing_on_the_inertial_plane_is_rolled_back_there_too():
    ds = short_result("fig6.2")
    clean, _ = build_view(ds)

    @register_panel("test_inertial", "half-drawn on the inertial plane", kind="layer",
                    needs=("inertial_x",), order=299)
    def _half(ctx):
        fig = ctx.plane_named("inertial frame")
        fig.scatter([0.0], [0.0], legend_label="half-drawn")
        fig.title.text = "renamed"
        ctx.plane.title.text = "renamed too"
        ctx.plane_label = "not this"
        raise PanelUnavailable("cannot after all")

    try:
        layout, report = build_view(ds)
    finally:
        PANELS.pop("test_inertial")
    assert report.left_out["test_inertial"] == "cannot after all"
    plane, before = model(layout, "inertial_frame.plane"), model(clean, "inertial_frame.plane")
    assert len(plane.renderers) == len(before.renderers)
    assert len(plane.legend[0].items) == len(before.legend[0].items)
    assert plane.title.text == before.title.text
    assert model(layout, "plane").title.text == model(clean, "plane").title.text
    assert model(layout, "plane_toggle").labels == ["target frame B", "inertial frame"]


def test_cli_view_of_a_target_run(tmp_path):
    (tmp_path / "s.toml").write_text(short_text("fig6.5", 60.0))
    rc, _, err = call("run", tmp_path / "s.toml", "--out", tmp_path / "run", "--no-figures",
                      "--quiet", "--view")
    assert rc == 0, err
    page = tmp_path / "run" / "view.html"
    text = page.read_text()
    assert "inertial_frame.plane" in text and "equivalent_flow.arrows" in text
    assert page.stat().st_size < 4_000_000
    rc, out, err = call("view", tmp_path / "run", "--out", tmp_path / "again.html")
    assert rc == 0, err
    assert "target_estimate" in out  # named among those left out (no tracker here)


# --------------------------------------------------------------------------- CLI


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A shortened fig3.2 run saved with the CLI."""
    folder = tmp_path_factory.mktemp("saved")
    (folder / "s.toml").write_text(short_text("fig3.2", 60.0))
    rc, _, err = call("run", folder / "s.toml", "--out", folder / "run", "--no-figures",
                      "--quiet")
    assert rc == 0, err
    return folder / "run"


def short_text(name: str, t_final: float) -> str:
    """The scenario's TOML as ``flowfleet show`` prints it, with ``t_final`` replaced."""
    text, count = re.subn(r"(?m)^t_final = .*$", f"t_final = {t_final!r}", scenario_text(name))
    assert count == 1
    return text


def test_cli_view_writes_the_page_beside_the_result_and_prints_its_path(saved):
    rc, out, err = call("view", saved)
    assert rc == 0, err
    assert out.splitlines()[0] == str(saved / "view.html")
    assert "MB, self-contained" in out and "left out for want of data" in out
    assert (saved / "view.html").stat().st_size > 1_000_000
    rc, out, _ = call("view", saved / "result.nc", "--out", saved / "other.html",
                      "--max-vehicles", "2")
    assert rc == 0 and "drawing 2 of 5 vehicles" in out


def test_cli_view_refuses_what_is_not_a_result(tmp_path, saved):
    rc, _, err = call("view", tmp_path / "missing.nc")
    assert rc == 2 and "no result file" in err
    (tmp_path / "junk.nc").write_bytes(b"not netcdf at all")
    rc, _, err = call("view", tmp_path / "junk.nc")
    assert rc == 2 and "is not a flowfleet result" in err
    xr.Dataset({"a": ("t", np.arange(3.0))}).to_netcdf(tmp_path / "other.nc")
    rc, _, err = call("view", tmp_path / "other.nc")
    assert rc == 2 and "is not a flowfleet result" in err and "time, run, vehicle" in err
    rc, _, err = call("view", saved, "--out", tmp_path / "page.txt")
    assert rc == 2 and ".html" in err
    with pytest.raises(SystemExit) as exit_:
        with contextlib.redirect_stderr(io.StringIO()):
            main(["view", str(saved), "--max-vehicles", "0"])
    assert exit_.value.code == 2
    assert not list(tmp_path.glob("*.html")) and not list(tmp_path.glob(".partial-*"))


def test_cli_view_refuses_an_unwritable_folder_and_leaves_nothing(tmp_path, saved):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    rc, _, err = call("view", saved, "--out", blocker / "view.html")
    assert rc == 2 and "cannot write the page into" in err and "--out" in err
    assert blocker.read_text() == "x"


def test_a_failed_page_leaves_no_partial_file(tmp_path, monkeypatch):
    from flowfleet.figures.viewer import page

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(page, "build_view", broken)
    with pytest.raises(RuntimeError):
        write_view(short_result("fig3.2"), tmp_path / "view.html")
    assert list(tmp_path.iterdir()) == []


def test_run_view_publishes_the_page_with_the_result_and_force_removes_a_stale_one(tmp_path):
    cfg = parse_scenario(short_table("fig3.3"))
    result = run_scenario(cfg, tmp_path / "r", figures=False, view=True)
    assert tmp_path / "r" / "view.html" in result.files
    listed = json.loads((tmp_path / "r" / "metrics.json").read_text())["files"]
    assert "view.html" in listed
    run_scenario(cfg, tmp_path / "s", figures=False)
    assert call("view", tmp_path / "s")[0] == 0
    run_scenario(cfg, tmp_path / "s", figures=False, force=True)
    assert not (tmp_path / "s" / "view.html").exists()  # it showed the replaced result


# --------------------------------------------------------------------------- the sample hook


def test_the_simulator_hands_each_sample_to_on_sample():
    cfg = parse_scenario(short_table("fig4.2", samples=12))
    seen = []
    copies = []

    def hook(traj):
        seen.append(traj.time.size)
        copies.append((traj.r[-1].copy(), {k: v[-1].copy() for k, v in traj.lyapunov.items()}))

    ds = run(cfg, on_sample=hook).dataset
    assert seen == list(range(1, ds.sizes["time"] + 1))
    for i, (r, lyap) in enumerate(copies):  # each sample was final when handed over
        assert np.array_equal(r.real, ds["x"].values[i])
        assert np.array_equal(lyap["S_hat"], ds["lyapunov_S_hat"].values[i])


# --------------------------------------------------------------------------- live


def test_the_live_feed_draws_the_metrics_of_the_samples_so_far():
    cfg = parse_scenario(short_table("fig3.2", samples=20))
    feed = LiveFeed.for_scenario(cfg)
    assert json.loads(feed.payload("status"))["state"] == ["waiting"]
    checked = []

    def hook(traj):
        feed(traj)
        if traj.time.size == 7:  # mid-run: the page sees exactly 7 samples
            status = json.loads(feed.payload("status"))
            series = json.loads(feed.payload("series"))
            checked.append((status, series))

    ds = run(cfg, on_sample=hook).dataset
    feed.finish()
    (status, series), = checked
    assert status["state"] == ["running"] and status["samples"] == [7]
    assert status["t"] == [float(ds["time"][6])]
    assert np.allclose(series["center_spread"], metrics.center_spread(ds)[:7, 0], rtol=1e-12)
    final = json.loads(feed.payload("series"))
    assert np.allclose(final["splay_error"], metrics.splay_error(ds)[:, 0], rtol=1e-12)
    assert np.allclose(final["lyapunov"], ds["lyapunov_V"].values[:, 0], rtol=1e-12)
    vehicles = json.loads(feed.payload("vehicles"))
    assert np.allclose(vehicles["x"], ds["x"].values[-1, 0])
    assert np.allclose(vehicles["cy"], ds["center_y"].values[-1, 0])
    trails = json.loads(feed.payload("trails"))
    assert np.allclose([xs[-1] for xs in trails["xs"]], ds["x"].values[-1, 0])
    assert np.allclose(trails["ys"][1], ds["y"].values[-len(trails["ys"][1]):, 0, 1])
    assert json.loads(feed.payload("status"))["state"] == ["finished"]


def test_the_live_feed_waits_after_a_conversion_but_not_after_its_first(monkeypatch):
    import types

    from flowfleet.runs import live

    cfg = parse_scenario(short_table("fig3.2", samples=20))
    feed = LiveFeed.for_scenario(cfg)
    clock = [100.0]  # the feed's clock: advanced only by the conversions, 1 s each
    monkeypatch.setattr(live, "time", types.SimpleNamespace(monotonic=lambda: clock[0]))
    convert, converted = feed._to_dataset, []

    def slow(samples, lo, hi):
        converted.append((lo, hi))
        clock[0] += 1.0
        return convert(samples, lo, hi)

    feed._to_dataset = slow

    def hook(traj):
        feed(traj)
        if traj.time.size in (3, 5, 7):
            feed.payload("status")

    run(cfg, on_sample=hook)
    # the first conversion (one-off costs) sets no wait, so 5 is converted at once; after
    # that one (1 s) the next waits 1 s / MAX_DUTY - 1 s = 19 s: 7 is not; finish is forced
    assert converted == [(0, 3), (3, 5)]
    feed.finish()
    assert converted[-1] == (5, 21) and json.loads(feed.payload("status"))["samples"] == [21]


def _get(url: str, method: str = "GET") -> tuple[int, bytes]:
    request = urllib.request.Request(url, method=method)
    try:
        with urllib.request.urlopen(request, timeout=10) as answer:  # noqa: S310 - loopback
            return answer.status, answer.read()
    except urllib.error.HTTPError as err:
        return err.code, b""


def test_the_live_server_is_read_only_on_loopback():
    feed = LiveFeed.for_scenario(parse_scenario(short_table("fig3.3")))
    with LiveServer(feed, b"<html>page</html>", port=0) as server:
        host, port = server.address
        assert host == "127.0.0.1" and server.url == f"http://127.0.0.1:{port}/"
        assert _get(server.url) == (200, b"<html>page</html>")
        status, body = _get(server.url + "data/status.json")
        assert status == 200 and json.loads(body)["state"] == ["waiting"]
        for method in ("POST", "PUT", "DELETE", "PATCH"):
            assert _get(server.url + "data/status.json", method)[0] == 405
        assert _get(server.url + "data/../../etc/passwd")[0] == 404
        assert _get(server.url + "command")[0] == 404
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=1).close()


def test_a_port_in_use_is_refused_before_any_work(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        feed = LiveFeed.for_scenario(parse_scenario(short_table("fig3.3")))
        with pytest.raises(ConfigError, match=f"port {port} on 127.0.0.1 is in use"):
            LiveServer(feed, b"", port=port)
        rc, out, err = call("run", "fig3.3", "--out", tmp_path / "r", "--live",
                            "--live-port", port, "--quiet")
    assert rc == 2 and "--live-port" in err and "in use" in err
    assert "live page" not in out
    assert not (tmp_path / "r").exists() or not list((tmp_path / "r").iterdir())


def test_run_live_serves_the_run_and_publishes_it(tmp_path):
    (tmp_path / "s.toml").write_text(short_text("fig3.2", 80.0))
    cmd = [sys.executable, "-m", "flowfleet.cli", "run", str(tmp_path / "s.toml"), "--out",
           str(tmp_path / "r"), "--quiet", "--no-figures", "--live", "--live-port", "0",
           "--live-linger", "1"]
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    try:
        first = proc.stdout.readline()
        match = re.match(r"live page: (http://127\.0\.0\.1:\d+/)$", first.strip())
        assert match, first + proc.stderr.read()
        url = match.group(1)
        states = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            status = json.loads(_get(url + "data/status.json")[1])
            states.append(status["state"][0])
            if states[-1] == "finished":
                break
            time.sleep(0.05)
        assert states[-1] == "finished" and status["samples"] == [41]
        assert set(states) <= {"waiting", "running", "finished"}
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert (tmp_path / "r" / "result.nc").exists()
    assert out.startswith("fig3.2: ")


def test_viewer_api_is_exported():
    for name in viewer.__all__:
        assert hasattr(viewer, name)


# --------------------------------------------------------------------------- chapter 7

#: The chapter 7 panels of a ground-station formation run (``wind_at_aircraft`` and
#: ``phase_gaps`` depend on the run).
AIRCRAFT_PANELS = ("aircraft_bank", "center_error", "bank", "turn_rates", "link_events",
                   "link_counters", "data_age", "airspeed", "altitude")


@pytest.mark.parametrize("name", GROUNDSTATION_SCENARIOS)
def test_every_ground_station_scenario_gets_the_aircraft_panels(name):
    ds = short_result(name)
    layout, report = build_view(ds)
    assert set(AIRCRAFT_PANELS) <= set(report.panels), report.left_out
    assert ("phase_gaps" in report.panels) == ("psi" in ds)
    windy = np.abs(ds["flow_x"].values + 1j * ds["flow_y"].values).max() > 0
    assert ("wind_at_aircraft" in report.panels) == bool(windy)
    if not windy:
        assert "there is no wind" in report.left_out["wind_at_aircraft"]
    assert "'bank_commanded'" in report.left_out["bank_sweep"]
    assert "hil7.6" in report.left_out["bank_sweep"]  # what produces it
    header = html.unescape(model(layout, "header").text)
    assert "plant particle" in header and "ground station 3 Hz" in header
    notes = html.unescape(model(layout, "notes").text)
    assert "Chapter 7 metrics (flowfleet.results.flight" in notes
    assert flight_metrics.flight_metrics(ds)["summary"] in notes


def test_other_results_leave_the_aircraft_panels_out_saying_what_produces_them():
    _, report = build_view(short_result("fig3.2"))
    for name in AIRCRAFT_PANELS + ("wind_at_aircraft", "bank_sweep"):
        assert name in report.left_out, name
    assert "'bank'" in report.left_out["aircraft_bank"]
    assert "a ground-station run (ch. 7" in report.left_out["bank"]
    assert "attribute 'metrics_after'" in report.left_out["center_error"]
    assert "attribute 'metrics_after'" in report.left_out["phase_gaps"]  # fig3.2 has psi
    assert "splay_error" in report.panels


def test_the_aircraft_on_the_plane_carry_their_dataset_bank_and_wind():
    ds = short_result("fly7.19")          # two aircraft, wind, an outage
    layout, _ = build_view(ds, max_frames=12)
    sel = select_view(ds, max_frames=12)
    stores = stores_of(layout)["stores"]
    f = sel.frames.size

    def frames(name):
        return ds[name].values[sel.frames, 0].astype(np.float32)

    def held(key):
        return stores[key].reshape(1, f, -1)[0]

    assert np.array_equal(held("aircraft_bank.aircraft.x"), frames("x"))
    assert np.array_equal(held("aircraft_bank.aircraft.bank"),
                          np.degrees(ds["bank"].values[sel.frames, 0]).astype(np.float32))
    assert np.array_equal(held("aircraft_bank.aircraft.command"),
                          np.degrees(ds["bank_command"].values[sel.frames, 0]).astype(np.float32),
                          equal_nan=True)  # NaN: no command sent yet
    # the bar points to the left of the heading for a counter-clockwise bank (7.6)
    theta = ds["theta"].values[sel.frames, 0]
    lim = float(ds.attrs["bank_max_deg"])
    bar = held("aircraft_bank.aircraft.y1") - frames("y")
    left = np.cos(theta) * np.clip(np.degrees(ds["bank"].values[sel.frames, 0]) / lim, -1, 1)
    assert np.allclose(bar / np.abs(bar).max(), left / np.abs(left).max(), atol=1e-4)
    shown = model(layout, "aircraft_bank.aircraft").data
    assert np.array_equal(shown["bank"], np.degrees(ds["bank"].values[-1, 0]).astype(np.float32))
    # wind arrows: from each aircraft along the true wind and along the autopilot's estimate
    for key, (wx, wy) in (("true", ("flow_x", "flow_y")),
                          ("estimate", ("wind_estimate_x", "wind_estimate_y"))):
        x0, x1 = held(f"wind_at_aircraft.{key}.x0"), held(f"wind_at_aircraft.{key}.x1")
        y0, y1 = held(f"wind_at_aircraft.{key}.y0"), held(f"wind_at_aircraft.{key}.y1")
        assert np.array_equal(x0, frames("x")) and np.array_equal(y0, frames("y"))
        w = ds[wx].values[sel.frames, 0] + 1j * ds[wy].values[sel.frames, 0]
        ok = np.isfinite(w) & (np.abs(w) > 1e-3)
        scale = (x1 - x0 + 1j * (y1 - y0))[ok] / w[ok]
        assert np.allclose(scale.imag, 0, atol=1e-2) and np.allclose(scale.real, scale.real[0],
                                                                     rtol=1e-3)
    legend = [item.label.value for item in model(layout, "plane").legend[0].items]
    assert any(label.startswith("autopilot's wind estimate") for label in legend)


def test_the_aircraft_series_are_the_flight_metrics_and_dataset_values():
    ds = short_result("hil7.13", samples=60)
    layout, _ = build_view(ds)
    sel = select_view(ds)
    radius = float(ds.attrs["radius"])
    err = flight_metrics.center_errors(ds)[sel.series, 0]
    shown = model(layout, "center_error.errors").data
    for k in range(2):
        assert np.allclose(shown[f"a{k}"], np.maximum(err[:, k], 1e-12 * err.max()), rtol=1e-6)
    mean = flight_metrics.mean_after(ds, flight_metrics.center_errors(ds))[0]
    for k in range(2):
        seg = model(layout, f"center_error.mean{k}").data
        assert np.allclose(seg["m"], mean[k], rtol=1e-6)
        assert np.allclose(seg["p"], 100 * mean[k] / radius, rtol=1e-6)
    fig = model(layout, "center_error.figure")  # the second axis: % of the radius
    assert fig.extra_y_ranges["percent"].start == pytest.approx(100 * fig.y_range.start / radius)
    assert fig.extra_y_ranges["percent"].end == pytest.approx(100 * fig.y_range.end / radius)
    verdict = flight_metrics.center_error_verdict(ds)   # the window the verdict holds over
    box = model(layout, "center_error.verdict_window")
    t_end = float(ds["time"].values[-1])
    assert box.right == pytest.approx(t_end)
    assert box.left == pytest.approx(max(t_end - verdict["window_s"], 0.0))
    word = "converged" if verdict["converged"] else "NOT converged"
    assert f"over the last {verdict['window_s']:.4g} s: {word}" in html.unescape(
        model(layout, "notes").text)
    bank = model(layout, "bank.bank").data
    assert np.allclose(bank["b1"], np.degrees(ds["bank"].values[sel.series, 0, 1]), rtol=1e-6)
    assert np.allclose(bank["c0"], np.degrees(ds["bank_command"].values[sel.series, 0, 0]),
                       rtol=1e-6, equal_nan=True)
    rates = model(layout, "turn_rates.rates").data
    assert np.allclose(rates["d1"], ds["turn_rate_desired"].values[sel.series, 0, 1],
                       rtol=1e-6, equal_nan=True)
    gaps = model(layout, "phase_gaps.gaps").data["g0"]
    assert np.allclose(gaps, flight_metrics.phase_gaps(ds)[sel.series, 0, 0], rtol=1e-6)
    notes = html.unescape(model(layout, "notes").text)
    phase = flight_metrics.mean_after(ds, flight_metrics.phase_errors(ds))[0]
    assert f"run 0 {100 * phase:.3g} %" in notes
    for name, panel in (("airspeed", "airspeed.values"), ("altitude", "altitude.values")):
        values = model(layout, panel).data["a1"]
        assert np.allclose(values, ds[name].values[sel.series, 0, 1], rtol=1e-6)
    counts = model(layout, "link_counters.counts").data
    assert np.array_equal(counts["c0"], ds["packets_lost"].values[sel.series, 0].sum(axis=-1))


def test_the_link_events_are_the_flag_spans_and_counted_packets():
    ds = short_result("fly7.16", samples=400)       # 200 s: the 150-161 s outage
    layout, report = build_view(ds)
    assert "link_events" in report.panels
    down = flight_metrics.flag_intervals(ds, "link_down")
    assert down and {(s["start"], s["end"]) for s in down} >= {(150.0, 161.0)}
    spans = model(layout, "link_events.link_down").data
    shown = sorted(zip(spans["left"], spans["right"], spans["bottom"], strict=True))
    assert shown == sorted((s["start"], s["end"], s["vehicle"] - 0.42) for s in down)
    stale = model(layout, "link_events.stale").data
    expected = flight_metrics.flag_intervals(ds, "stale")
    assert sorted(stale["left"]) == sorted(s["start"] for s in expected)
    assert len(expected) > len(flight_metrics.stale_intervals(ds))  # and the start-up
    lost = model(layout, "link_events.packets_lost").data
    inc = flight_metrics.counter_increments(ds, "packets_lost")[:, 0]
    t, k = np.nonzero(inc)
    assert sorted(zip(lost["time"], lost["row"], lost["n"], strict=True)) == sorted(
        zip(ds["time"].values[t], k.astype(float), inc[t, k].astype(float), strict=True))
    assert np.array_equal(np.cumsum(inc, axis=0), ds["packets_lost"].values[:, 0])
    ticks = model(layout, "link_events.figure").yaxis[0]
    assert ticks.major_label_overrides == {0: "aircraft 0"}
    released = flight_metrics.flag_intervals(ds, "released")  # the autopilot's loiter
    assert released and released[0]["start"] > 150.0
    assert model(layout, "link_events.released").data["left"][0] == released[0]["start"]


def test_many_link_events_are_thinned_and_the_page_says_so(monkeypatch):
    from flowfleet.figures.viewer import panels_aircraft

    ds = short_result("fly7.16", samples=400)
    inc = flight_metrics.counter_increments(ds, "packets_late")[:, 0, 0]
    hits = np.flatnonzero(inc)
    assert hits.size > 10
    monkeypatch.setattr(panels_aircraft, "MAX_EVENTS", 10)
    layout, _ = build_view(ds)
    late = model(layout, "link_events.packets_late").data["time"]
    assert late.size == 10
    assert set(late) <= set(ds["time"].values[hits])
    assert late[0] == ds["time"].values[hits[0]] and late[-1] == ds["time"].values[hits[-1]]
    notes = html.unescape(model(layout, "notes").text)
    assert "draws at most 10 of each kind per run" in notes and "packets late" in notes
    assert f"{int(inc.sum()):,} packets late" in notes  # the count is of all


def test_a_clean_link_says_so_on_its_panel():
    ds = short_result("hil7.9").copy()
    for name in ("stale", "link_down", "released", "packets_lost", "packets_late",
                 "packets_out_of_order"):
        ds[name] = ds[name] * 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no empty legend, nothing else either
        layout, report = build_view(ds)
    assert "link_events" in report.panels
    title = model(layout, "link_events.figure").title.text
    assert title.startswith("link events: none (no outage, no stale data")
    notes = html.unescape(model(layout, "notes").text)
    assert "0 link down, 0 stale, 0 released, 0 packets lost" in notes


def test_a_batch_of_ground_station_runs_holds_each_runs_link_events():
    ds = short_result("fly7.16", samples=400, runs=2)
    layout, _ = build_view(ds)
    stores = stores_of(layout)["stores"]
    for name in ("link_down", "stale"):
        spans = flight_metrics.flag_intervals(ds, name)
        left = stores[f"link_events.{name}.left"].reshape(2, -1)
        for run_ in range(2):
            mine = sorted(s["start"] for s in spans if s["run"] == run_)
            held = left[run_][np.isfinite(left[run_])]
            assert sorted(held) == pytest.approx(mine), (name, run_)


def test_the_bank_sweep_page_draws_turn_rate_against_bank_beside_7_6():
    ds = short_result("hil7.6")
    layout, report = build_view(ds)
    assert {"bank_sweep", "aircraft_bank", "airspeed", "altitude"} <= set(report.panels)
    for name in ("bank", "center_error", "link_events", "turn_rates"):
        assert name in report.left_out
    banks = np.degrees(ds["bank_commanded"].values)
    summary = flight_metrics.bank_sweep_metrics(ds)
    for j in range(ds.sizes["run"]):
        data = model(layout, f"bank_sweep.wind{j}").data
        assert np.array_equal(data["bank"], banks)
        assert np.array_equal(data["measured"], ds["measured_turn_rate"].values[j])
        assert np.array_equal(data["predicted"], ds["predicted_turn_rate"].values[j])
    legend = [i.label.value for i in model(layout, "bank_sweep.figure").legend[0].items]
    wind = summary["per_wind"][2]
    assert (f"measured, wind {wind['wind']:g} m/s (largest |Δ| {wind['max_abs_error']:.2g} "
            "rad/s)") in legend
    notes = html.unescape(model(layout, "notes").text)
    assert summary["summary"] in notes
    assert "bank sweep (7.6)" in html.unescape(model(layout, "header").text)


def test_aircraft_panels_without_their_variables_are_left_out_and_say_why():
    ds = short_result("hil7.12")
    _, report = build_view(ds.drop_vars(["bank_command", "stale", "wind_estimate_x"]))
    assert "'bank_command'" in report.left_out["bank"]
    assert "'stale'" in report.left_out["link_events"]
    assert "'wind_estimate_x'" in report.left_out["wind_at_aircraft"]
    assert "aircraft_bank" in report.panels and "center_error" in report.panels
    calm = ds.copy()
    for name in ("flow_x", "flow_y", "wind_estimate_x", "wind_estimate_y"):
        calm[name] = calm[name] * 0.0
    _, report = build_view(calm)
    assert "there is no wind" in report.left_out["wind_at_aircraft"]
    assert "flow" in report.panels  # the scenario's field is still drawn
    sweep = short_result("hil7.6")
    bad = sweep.assign(measured_turn_rate=(("vehicle",),
                                           sweep["measured_turn_rate"].values[0]))
    layout, report = build_view(bad)
    assert "not over (run, vehicle)" in report.left_out["bank_sweep"]
    assert not list(layout.select({"name": "bank_sweep.figure"}))
    assert not list(layout.select({"name": "bank_sweep.wind0"}))


def test_the_new_flight_metrics_are_consistent_with_the_reported_ones():
    ds = short_result("fly7.20", samples=80)
    gaps = flight_metrics.phase_gaps(ds)
    assert np.allclose(gaps.sum(axis=-1), 2 * np.pi)
    ideal = 2 * np.pi / ds.sizes["vehicle"]
    assert np.allclose(flight_metrics.phase_errors(ds),
                       np.mean(np.abs(gaps - ideal), axis=-1) / ideal)
    spans = flight_metrics.flag_intervals(ds, "stale")
    later = flight_metrics.stale_intervals(ds)
    assert later == [s for s in spans if s["start"] > float(ds["time"][0])]
    for name in ("packets_lost", "packets_late", "stale_ticks"):
        inc = flight_metrics.counter_increments(ds, name)
        assert (inc >= 0).all() and np.array_equal(np.cumsum(inc, axis=0), ds[name].values)


# --------------------------------------------------------------------------- ch. 7 live


def test_the_loop_hands_each_sample_to_on_sample():
    from flowfleet.runs.groundstation import LoopSamples, run_groundstation

    cfg = short_config("hil7.13", samples=16)
    seen, parts = [], {}

    def hook(samples):
        assert isinstance(samples, LoopSamples)
        n = samples.time.size
        seen.append(n)
        if n in (5, 11):  # each sample was final when handed over
            parts[n] = samples.dataset(0 if n == 5 else 5, n)

    ds = run_groundstation(cfg, on_sample=hook)
    assert seen == list(range(1, ds.sizes["time"] + 1))
    whole = xr.concat([parts[5], parts[11]], dim="time", data_vars="all")
    head = ds.isel(time=slice(0, 11))
    for name in ("x", "bank", "bank_command", "packets_lost", "stale", "center_x",
                 "wind_estimate_y", "lyapunov_V", "psi"):
        assert np.array_equal(whole[name].values, head[name].values, equal_nan=True), name


def test_the_live_feed_of_a_ground_station_run_shows_its_aircraft():
    cfg = short_config("fly7.19", samples=40)
    feed = LiveFeed.for_scenario(cfg)
    checked = []

    def hook(samples):
        feed(samples)
        if samples.time.size == 9:
            checked.append(json.loads(feed.payload("aircraft")))

    ds = run(cfg, on_sample=hook).dataset
    feed.finish()
    (mid,) = checked
    assert np.allclose(mid["bank"], np.degrees(ds["bank"].values[8, 0]))
    at = ds.isel(time=8, run=0)
    assert mid["state"] == np.where(at["link_down"] > 0.5, "link down",
                                    np.where(at["released"] > 0.5, "autopilot loiter",
                                             np.where(at["stale"] > 0.5, "stale", "ok"))).tolist()
    series = json.loads(feed.payload("series"))
    err = flight_metrics.center_errors(ds)[:, 0].max(axis=-1)
    assert np.allclose(series["center_error"], err, rtol=1e-12)
    command = np.asarray(series["bank_command_1"], dtype=float)  # null: nothing sent yet
    assert np.allclose(command, np.degrees(ds["bank_command"].values[:, 0, 1]), equal_nan=True)
    assert series["stale_count"] == (ds["stale"].values[:, 0] > 0.5).sum(axis=-1).tolist()
    now = json.loads(feed.payload("aircraft"))
    last = flight_metrics.center_errors(ds)[-1, 0]
    assert np.allclose(now["center_error"], last)
    assert np.allclose(now["center_error_percent"], 100 * last / float(ds.attrs["radius"]))
    assert now["packets_lost"] == ds["packets_lost"].values[-1, 0].tolist()
    assert json.loads(feed.payload("status"))["samples"] == [ds.sizes["time"]]


def test_a_bank_sweep_has_no_live_page(tmp_path):
    rc, out, err = call("run", "hil7.6", "--out", tmp_path / "r", "--live", "--live-port", 0,
                        "--quiet")
    assert rc == 2 and "bank sweep" in err and "no live page" in err
    assert "live page:" not in out and not (tmp_path / "r").exists()


def test_run_live_serves_a_ground_station_run_and_publishes_it(tmp_path):
    (tmp_path / "s.toml").write_text(short_text("hil7.12", 30.0))
    cmd = [sys.executable, "-m", "flowfleet.cli", "run", str(tmp_path / "s.toml"), "--out",
           str(tmp_path / "r"), "--plant", "particle", "--quiet", "--no-figures", "--live",
           "--live-port", "0", "--live-linger", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(SRC)})
    try:
        first = proc.stdout.readline()
        match = re.match(r"live page: (http://127\.0\.0\.1:\d+/)$", first.strip())
        assert match, first + proc.stderr.read()
        url = match.group(1)
        assert b"live.aircraft_table" in _get(url)[1]
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            status = json.loads(_get(url + "data/status.json")[1])
            if status["state"][0] == "finished":
                break
            time.sleep(0.05)
        assert status["state"] == ["finished"] and status["samples"] == [61]
        aircraft = json.loads(_get(url + "data/aircraft.json")[1])
        assert aircraft["vehicle"] == [0, 1]
        assert _get(url + "data/aircraft.json", "POST")[0] == 405
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    ds = xr.open_dataset(tmp_path / "r" / "result.nc")
    assert np.allclose(aircraft["bank"], np.degrees(ds["bank"].values[-1, 0]))
    ds.close()
    assert out.startswith("hil7.12: mean center error")


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_fly_live_serves_the_flight_read_only_while_the_aircraft_fly(tmp_path):
    import threading

    from tests.helpers.mavlink import free_udp_port, vehicles_in_threads

    ports = [free_udp_port(), free_udp_port()]
    web = _free_tcp_port()
    argv = ["fly", "hil7.9", "--out", str(tmp_path / "out"), "--no-keys", "--status", "off",
            "--no-figures", "--speedup", "5", "--stream-rate", "4", "--discover-timeout", "6",
            "--t-final", "40", "--live", "--live-port", str(web), "--live-linger", "0"]
    for p in ports:
        argv += ["--connect", f"udp:127.0.0.1:{p}"]
    url = f"http://127.0.0.1:{web}/"
    outcome, seen, refused = {}, [], []
    with vehicles_in_threads([{"port": p, "sysid": k + 1, "index": k, "speedup": 5,
                               "start_on_command": True} for k, p in enumerate(ports)]):
        flight = threading.Thread(target=lambda: outcome.update(rc=call(*argv)))
        flight.start()
        try:
            deadline = time.monotonic() + 120
            while flight.is_alive() and time.monotonic() < deadline:
                try:  # (the page is served from before the flight until just after it)
                    status = json.loads(_get(url + "data/status.json")[1])
                    if status["state"] == ["running"] and status["samples"][0] > 0:
                        aircraft = json.loads(_get(url + "data/aircraft.json")[1])
                        seen.append((status["samples"][0], aircraft))
                        refused.append((_get(url + "data/status.json", "POST")[0],
                                        _get(url + "command")[0]))
                except (OSError, ValueError):
                    pass
                time.sleep(0.05)
        finally:
            flight.join(120)
    rc, out, err = outcome["rc"]
    assert rc == 0, err
    assert out.startswith(f"live page: {url}")
    ds = xr.open_dataset(tmp_path / "out" / "result.nc")
    n = ds.sizes["time"]
    assert ds.attrs["plant"] == "mavlink" and n == 81
    counts = [c for c, _ in seen]
    assert counts and counts == sorted(counts) and counts[0] < n  # it updated while flying
    assert len(set(counts)) > 1
    assert refused and set(refused) == {(405, 404)}  # read-only: no method, no other path
    for _, aircraft in seen:  # each the aircraft at a sample of the flight
        assert aircraft["vehicle"] == [0, 1]
        (i,) = np.flatnonzero(ds["time"].values == aircraft["t"][0])
        assert np.allclose(aircraft["bank"], np.degrees(ds["bank"].values[i, 0]))
        assert np.allclose(aircraft["x"], ds["x"].values[i, 0])
    ds.close()


def test_fly_live_refuses_a_port_in_use_before_connecting(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        rc, out, err = call("fly", "hil7.9", "--out", tmp_path / "out", "--connect",
                            "udp:127.0.0.1:14999", "--live", "--live-port", port)
    assert rc == 2 and "--live-port" in err and "in use" in err
    assert "live page" not in out and "Traceback" not in err
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
