"""The viewer in a real browser: headless Chromium driven by selenium.

The page of every bundled scenario (shortened; the chapter 7 ones on the particle plant)
loads with no console error; moving the slider moves the vehicles to their positions in
the Dataset at that time, read back from the page's own data; play advances the slider;
the run selector switches runs; the live page updates while a run goes on; for chapter 6
the toggle switches between the target's frame B and the inertial frame, and the slider
moves the target and the vehicles in both; for chapter 7 the slider moves the aircraft,
their bank and their wind arrows, the run selector each run's link events, and the live
page of a ground-station run updates while the loop runs.

CI installs Debian's ``chromium`` and ``chromium-driver`` (``.ci/run``); without them
these tests are skipped, saying so.
"""

from __future__ import annotations

import shutil
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest

from flowfleet.config import parse_scenario
from flowfleet.figures.viewer import build_view, select_view, write_view
from flowfleet.results import flight as flight_metrics
from flowfleet.results import metrics
from flowfleet.results import targets as target_metrics
from tests.helpers.viewer_scenarios import (
    SAMPLES,
    SCENARIOS,
    TARGET_SCENARIOS,
    short_config,
    short_result,
    short_table,
)

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
#: Flags that work on a closed network (no component updates, sync or QUIC probes).
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1200,1400")
WAIT_S = 60  # generous: the machine may be busy; nothing here is a timing assertion

selenium = pytest.importorskip("selenium", reason="selenium is not installed (test extra)")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()),
                       reason="headless Chromium is not installed (CI installs Debian's "
                              "chromium and chromium-driver; apt-get install -y chromium "
                              "chromium-driver)"),
]

# Depth-first search through Bokeh's shadow DOM for the first element matching a selector.
FIND_JS = """
const selector = arguments[0];
function find(root) {
  const hit = root.querySelector(selector);
  if (hit) return hit;
  for (const el of root.querySelectorAll("*")) {
    if (el.shadowRoot) { const h = find(el.shadowRoot); if (h) return h; }
  }
  return null;
}
return find(document);
"""
FIND_ALL_JS = """
const selector = arguments[0], out = [];
function walk(root) {
  out.push(...root.querySelectorAll(selector));
  for (const el of root.querySelectorAll("*")) if (el.shadowRoot) walk(el.shadowRoot);
}
walk(document);
return out;
"""
READY_JS = """
return !!(window.Bokeh && Bokeh.documents.length > 0 && Bokeh.documents[0].is_idle);
"""
MODEL_JS = "return Bokeh.documents[0].get_model_by_name(arguments[0]);"
COLUMNS_JS = """
const m = Bokeh.documents[0].get_model_by_name(arguments[0]);
const out = {};
for (const c of arguments[1]) out[c] = Array.from(m.data[c]);
return out;
"""


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="flowfleet-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    options.binary_location = CHROMIUM
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_script_timeout(WAIT_S)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def wait(driver, script: str, *args):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, WAIT_S, poll_frequency=0.05).until(
        lambda d: d.execute_script(script, *args))


def open_page(driver, url: str, levels: tuple[str, ...] = ("SEVERE", "ERROR")) -> list[dict]:
    """Load a page, wait until Bokeh has drawn it, and return the console's errors."""
    # Leave the previous page first (a live page still polls its stopped server and would
    # keep logging fetch errors), then drop what earlier pages logged.
    driver.get("about:blank")
    driver.get_log("browser")
    driver.get(url)
    wait(driver, READY_JS)
    return [e for e in driver.get_log("browser") if e["level"] in levels]


def columns(driver, name: str, cols: tuple[str, ...]) -> dict[str, np.ndarray]:
    return {k: np.asarray(v, dtype=float)
            for k, v in driver.execute_script(COLUMNS_JS, name, list(cols)).items()}


def click(driver, selector: str) -> None:
    """Click the first element matching ``selector`` (found again if Bokeh redraws it)."""
    from selenium.common.exceptions import StaleElementReferenceException

    for _ in range(20):
        try:
            driver.execute_script(FIND_JS, selector).click()
            return
        except StaleElementReferenceException:
            continue
    raise AssertionError(f"{selector} kept being redrawn")


def set_slider(driver, value: int) -> None:
    driver.execute_script("Bokeh.documents[0].get_model_by_name('time_slider').value = "
                          "arguments[0];", int(value))


def wait_for_frame(driver, index: int) -> None:
    """Until the glue has moved the cursor to frame ``index`` (the callback is async)."""
    wait(driver, """
        const doc = Bokeh.documents[0];
        const t = doc.get_model_by_name("frames").data.t[arguments[0]];
        const span = doc.get_model_by_name("center_spread.cursor");
        return span.location === t;""", int(index))


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pages")
    made = {}

    def page(name: str, runs: int = 1, samples: int = SAMPLES):
        key = (name, runs, samples)
        if key not in made:
            ds = short_result(name, samples, runs=runs)
            report = write_view(ds, folder / f"{name}-{runs}-{samples}.html")
            made[key] = (ds, report)
        return made[key]

    return page


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_bundled_scenario_page_loads_without_console_errors_or_warnings(browser, pages,
                                                                              name):
    ds, report = pages(name)
    problems = open_page(browser, report.path.as_uri(), ("SEVERE", "ERROR", "WARNING"))
    assert problems == [], problems
    assert browser.execute_script(MODEL_JS, "vehicles.positions") is not None
    shown = columns(browser, "vehicles.positions", ("x",))["x"]
    assert np.array_equal(shown, ds["x"].values[-1, 0].astype(np.float32))  # the last frame
    summary = browser.execute_script(FIND_JS, "details summary")
    if report.left_out:  # the page says what it left out, and why when opened
        assert f"{len(report.left_out)} panel(s) left out" in summary.text
        summary.click()
        reasons = browser.execute_script(FIND_JS, "details").text
        assert all(why in reasons for why in report.left_out.values())
    else:
        assert summary is None


@pytest.mark.parametrize("name", ["fig3.2", "fig4.3", "fig5.6"])
def test_moving_the_slider_moves_the_vehicles_to_their_dataset_positions(browser, pages, name):
    ds, report = pages(name)
    assert open_page(browser, report.path.as_uri()) == []
    sel = select_view(ds)
    frames = columns(browser, "frames", ("t", "index"))
    assert np.array_equal(frames["index"], sel.frames)
    for i in (0, sel.frames.size // 3, sel.frames.size - 2):
        set_slider(browser, i)
        wait_for_frame(browser, i)
        shown = columns(browser, "vehicles.positions", ("x", "y", "vehicle"))
        k = int(frames["index"][i])
        vehicles = shown["vehicle"].astype(int)
        assert np.array_equal(shown["x"], ds["x"].values[k, 0, vehicles].astype(np.float32))
        assert np.array_equal(shown["y"], ds["y"].values[k, 0, vehicles].astype(np.float32))
        centers = columns(browser, "centers.centers", ("x", "y"))
        assert np.array_equal(centers["y"], ds["center_y"].values[k, 0].astype(np.float32))
        circle = columns(browser, "circle.circle", ("x", "y"))
        if "center_x" in ds.attrs:
            expected = complex(ds.attrs["center_x"], ds.attrs["center_y"])
        else:
            expected = metrics.centers(ds)[k, 0].mean()
        assert np.isclose(circle["x"][0], expected.real, rtol=1e-6, atol=1e-5)
        title = browser.execute_script(
            "return Bokeh.documents[0].get_model_by_name('time_slider').title;")
        assert title.startswith(f"t = {float(ds['time'][k]):g} s")


def test_the_slider_answers_the_keyboard_and_play_advances_it(browser, pages):
    from selenium.webdriver.common.keys import Keys

    ds, report = pages("fig3.2")
    assert open_page(browser, report.path.as_uri()) == []
    last = select_view(ds).frames.size - 1
    handle = browser.execute_script(FIND_JS, ".noUi-handle")
    handle.send_keys(Keys.ARROW_LEFT)  # a person's key press, on the slider's handle
    handle.send_keys(Keys.ARROW_LEFT)
    wait_for_frame(browser, last - 2)
    x = columns(browser, "vehicles.positions", ("x",))["x"]
    k = int(select_view(ds).frames[last - 2])
    assert np.array_equal(x, ds["x"].values[k, 0].astype(np.float32))
    set_slider(browser, 0)
    wait_for_frame(browser, 0)
    click(browser, ".bk-btn")  # play
    wait(browser, "return Bokeh.documents[0].get_model_by_name('time_slider').value >= 3;")
    click(browser, ".bk-btn")  # pause
    wait(browser, "return Bokeh.documents[0].get_model_by_name('play').active === false;")
    label = browser.execute_script("return Bokeh.documents[0].get_model_by_name('play').label;")
    assert "play" in label
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert errors == [], errors


def test_the_run_selector_shows_each_run_of_a_batch(browser, pages):
    ds, report = pages("fig3.2", runs=3)
    assert open_page(browser, report.path.as_uri()) == []
    sel = select_view(ds)
    i = sel.frames.size // 2
    set_slider(browser, i)
    wait_for_frame(browser, i)
    for run in (2, 0, 1):
        browser.execute_script(
            "Bokeh.documents[0].get_model_by_name('run_select').value = arguments[0];", str(run))
        wait(browser, """
            const doc = Bokeh.documents[0];
            return Math.fround(doc.get_model_by_name("vehicles.positions").data.x[0])
                === Math.fround(arguments[0]);""", float(ds["x"].values[sel.frames[i], run, 0]))
        shown = columns(browser, "vehicles.positions", ("x", "y"))
        assert np.array_equal(shown["y"], ds["y"].values[sel.frames[i], run].astype(np.float32))
        spread = columns(browser, "center_spread.center_spread", ("v",))["v"]
        assert np.allclose(spread, metrics.center_spread(ds)[sel.series, run], rtol=1e-6)


def test_the_live_page_updates_while_the_run_goes_on(browser):
    from flowfleet.runs.live import LiveFeed, LiveServer, scenario_page
    from flowfleet.runs.scenario import run

    cfg = parse_scenario(short_table("fig3.2", samples=30))
    feed = LiveFeed.for_scenario(cfg)
    gates = {8: threading.Event(), 20: threading.Event()}
    reached = {k: threading.Event() for k in gates}
    snapshots = {}

    def hook(traj):  # the run pauses at samples 8 and 20 until the test has looked
        feed(traj)
        n = traj.time.size
        if n in gates:
            snapshots[n] = traj.r[n - 1, 0].copy()
            reached[n].set()
            gates[n].wait(WAIT_S)

    result = {}
    worker = threading.Thread(target=lambda: result.update(ds=run(cfg, on_sample=hook).dataset))
    with LiveServer(feed, scenario_page(cfg), port=0) as server:
        worker.start()
        try:
            assert reached[8].wait(WAIT_S)
            problems = open_page(browser, server.url, ("SEVERE", "ERROR", "WARNING"))
            assert problems == [], problems
            for n in (8, 20):
                reached[n].wait(WAIT_S)
                wait(browser, """
                    const d = Bokeh.documents[0].get_model_by_name("live.status").data;
                    return d.samples && d.samples[0] === arguments[0];""", n)
                wait(browser, """
                    const d = Bokeh.documents[0].get_model_by_name("live.vehicles").data;
                    return d.x && d.x.length > 0 && d.x[0] === arguments[0];""",
                     float(snapshots[n][0].real))
                shown = columns(browser, "live.vehicles", ("x", "y"))
                assert np.allclose(shown["x"], snapshots[n].real, rtol=0, atol=1e-12)
                series = columns(browser, "live.series", ("t",))
                assert series["t"].size == n
                text = browser.execute_script(
                    "return Bokeh.documents[0].get_model_by_name('live.status_text').text;")
                assert "running" in text
                gates[n].set()
        finally:
            for gate in gates.values():
                gate.set()
            worker.join(WAIT_S)
        feed.finish()
        wait(browser, """
            const d = Bokeh.documents[0].get_model_by_name("live.status").data;
            return d.state && d.state[0] === "finished";""")
        errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == [], errors
    ds = result["ds"]
    series = columns(browser, "live.series", ("center_spread",))
    assert np.allclose(series["center_spread"], metrics.center_spread(ds)[:, 0], rtol=1e-12)


def test_the_plane_toggle_switches_to_a_view_a_panel_added(browser, tmp_path):
    from flowfleet.figures.viewer import PANELS, register_panel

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
        report = write_view(ds, tmp_path / "view.html")
    finally:
        PANELS.pop("test_frame")
    assert open_page(browser, report.path.as_uri()) == []
    visible = "return [Bokeh.documents[0].get_model_by_name('plane').visible, " \
              "Bokeh.documents[0].get_model_by_name('test_frame.plane').visible];"
    assert browser.execute_script(visible) == [True, False]
    (button,) = [b for b in browser.execute_script(FIND_ALL_JS, ".bk-btn")
                 if b.text == "centered frame"]
    button.click()
    wait(browser, "return Bokeh.documents[0].get_model_by_name('test_frame.plane').visible;")
    assert browser.execute_script(visible) == [False, True]
    sel = select_view(ds)
    set_slider(browser, 4)
    wait_for_frame(browser, 4)
    shown = columns(browser, "test_frame.relative", ("x",))["x"]
    k = sel.frames[4]
    c = metrics.centers(ds)[k, 0].mean()
    assert np.allclose(shown, (ds["x"].values[k, 0] - c.real).astype(np.float32))


# --------------------------------------------------------------------------- chapter 6

VISIBLE_PLANES_JS = """
const doc = Bokeh.documents[0];
return [doc.get_model_by_name("plane").visible,
        doc.get_model_by_name("inertial_frame.plane").visible];
"""

#: Whether the figure named arguments[0] takes room on the page (a hidden one has none).
SHOWN_JS = """
const view = Bokeh.index.find_one(Bokeh.documents[0].get_model_by_name(arguments[0]));
return view !== null && view.el.offsetWidth > 300 && view.el.offsetHeight > 300;
"""


def choose_plane(driver, label: str) -> None:
    """Click the plane toggle's button ``label`` and wait until that plane shows."""
    (button,) = [b for b in driver.execute_script(FIND_ALL_JS, ".bk-btn") if b.text == label]
    button.click()
    index = 0 if label == "target frame B" else 1
    wait(driver, f"return Bokeh.documents[0].get_model_by_name('plane_toggle').active "
                 f"=== {index};")


@pytest.mark.parametrize("name", TARGET_SCENARIOS)
def test_every_target_scenario_page_toggles_between_frame_b_and_the_inertial_frame(
        browser, pages, name):
    ds, report = pages(name)
    problems = open_page(browser, report.path.as_uri(), ("SEVERE", "ERROR", "WARNING"))
    assert problems == [], problems
    assert browser.execute_script(VISIBLE_PLANES_JS) == [True, False]
    choose_plane(browser, "inertial frame")
    wait(browser, "return Bokeh.documents[0].get_model_by_name('inertial_frame.plane')"
                  ".visible;")
    assert browser.execute_script(VISIBLE_PLANES_JS) == [False, True]
    shown = columns(browser, "inertial_frame.positions", ("x", "y"))
    assert np.array_equal(shown["x"], ds["inertial_x"].values[-1, 0].astype(np.float32))
    wait(browser, SHOWN_JS, "inertial_frame.plane")  # laid out on the page, ...
    assert browser.execute_script(SHOWN_JS, "plane") is False  # ... in place of frame B
    choose_plane(browser, "target frame B")
    wait(browser, SHOWN_JS, "plane")
    assert browser.execute_script(VISIBLE_PLANES_JS) == [True, False]
    assert browser.execute_script(SHOWN_JS, "inertial_frame.plane") is False
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR",
                                                                    "WARNING")]
    assert errors == [], errors


def check_frame_b(driver, ds, k: int, scales: list) -> None:
    """Frame B at sample k: the vehicles at x, y and the arrows along f' = -v_O (no wind)."""
    b = columns(driver, "vehicles.positions", ("x", "y", "vehicle"))
    vehicles = b["vehicle"].astype(int)
    assert np.array_equal(b["x"], ds["x"].values[k, 0, vehicles].astype(np.float32))
    assert np.array_equal(b["y"], ds["y"].values[k, 0, vehicles].astype(np.float32))
    v_o = complex(ds["target_vx"].values[k], ds["target_vy"].values[k])
    arrows = columns(driver, "equivalent_flow.arrows", ("x0", "x1", "y0", "y1"))
    shaft = (arrows["x1"] - arrows["x0"]) + 1j * (arrows["y1"] - arrows["y0"])
    if abs(v_o) > 1e-3:  # every arrow along -v_O, one scale for all frames
        assert np.allclose(shaft / -v_o, abs(shaft[0]) / abs(v_o), rtol=1e-3)
        scales.append(abs(shaft[0]) / abs(v_o))


def check_inertial(driver, ds, k: int, i: int) -> None:
    """The inertial plane at sample k (slider frame i): vehicles, target, circle, trail."""
    inertial = columns(driver, "inertial_frame.positions", ("x", "y"))
    assert np.array_equal(inertial["x"], ds["inertial_x"].values[k, 0].astype(np.float32))
    assert np.array_equal(inertial["y"], ds["inertial_y"].values[k, 0].astype(np.float32))
    target = columns(driver, "inertial_frame.target", ("x", "y"))
    assert target["x"].tolist() == [np.float32(ds["target_x"].values[k])]
    assert target["y"].tolist() == [np.float32(ds["target_y"].values[k])]
    assert np.allclose(inertial["x"] - target["x"], ds["x"].values[k, 0], atol=1e-4)  # r' + r_O
    circle = columns(driver, "inertial_frame.circle", ("x", "y"))
    assert circle["y"].tolist() == [np.float32(target_metrics.target_circle_center(ds)[k].imag)]
    trail = driver.execute_script(
        "return Array.from(Bokeh.documents[0].get_model_by_name("
        "'inertial_frame.target_trail').data.xs[0]);")
    assert len(trail) == i + 1 and np.float32(trail[-1]) == target["x"][0]
    if "target_p_hat_x" in ds:
        estimate = columns(driver, "target_estimate.position", ("x",))["x"]
        assert estimate.tolist() == [np.float32(ds["target_p_hat_x"].values[k, 0])]


@pytest.mark.parametrize("name", ["fig6.2", "fig6.5", "urban_tracker"])
def test_the_slider_moves_the_target_and_the_vehicles_in_both_frames(browser, pages, name):
    ds, report = pages(name, samples=120)
    assert open_page(browser, report.path.as_uri()) == []
    sel = select_view(ds)
    frames = columns(browser, "frames", ("index",))["index"].astype(int)
    assert np.array_equal(frames, sel.frames)
    scales = []
    shown = "target frame B"
    for i in (sel.frames.size // 4, 2 * sel.frames.size // 3, 1, 90):
        set_slider(browser, i)  # in the plane shown ...
        wait_for_frame(browser, i)
        k = int(frames[i])
        if shown == "target frame B":
            check_frame_b(browser, ds, k, scales)
        else:
            check_inertial(browser, ds, k, i)
        shown = "inertial frame" if shown == "target frame B" else "target frame B"
        choose_plane(browser, shown)  # ... and in the other once the toggle shows it
        wait(browser, SHOWN_JS, "plane" if shown == "target frame B" else
             "inertial_frame.plane")
        if shown == "target frame B":
            check_frame_b(browser, ds, k, scales)
        else:
            check_inertial(browser, ds, k, i)
    assert len(scales) >= 2 and np.allclose(scales, scales[0], rtol=1e-3)
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert errors == [], errors


def test_a_hidden_plane_view_is_not_redrawn_until_the_toggle_shows_it(browser, pages):
    ds, report = pages("fig6.5", samples=120)
    assert open_page(browser, report.path.as_uri()) == []
    sel = select_view(ds)
    set_slider(browser, 60)
    wait_for_frame(browser, 60)
    last = ds["inertial_x"].values[sel.frames[-1], 0].astype(np.float32)
    hidden = columns(browser, "inertial_frame.positions", ("x",))["x"]
    assert np.array_equal(hidden, last)  # still the opening frame: no repaint while hidden
    choose_plane(browser, "inertial frame")
    wait(browser, """
        return Math.fround(Bokeh.documents[0].get_model_by_name("inertial_frame.positions")
            .data.x[0]) === Math.fround(arguments[0]);""",
         float(ds["inertial_x"].values[sel.frames[60], 0, 0]))
    check_inertial(browser, ds, int(sel.frames[60]), 60)


# --------------------------------------------------------------------------- chapter 7


@pytest.mark.parametrize("name", ["hil7.12", "hil7.13", "fly7.19"])
def test_the_slider_moves_the_aircraft_their_bank_and_wind_to_their_dataset_values(
        browser, pages, name):
    ds, report = pages(name, samples=120)
    assert open_page(browser, report.path.as_uri(), ("SEVERE", "ERROR", "WARNING")) == []
    layout, _ = build_view(ds)  # what the page holds, to read back the glue's slices
    stores = layout.select_one({"name": "time_slider"}).js_property_callbacks[
        "change:value"][0].args["stores"]
    sel = select_view(ds)
    frames = columns(browser, "frames", ("index",))["index"].astype(int)
    assert np.array_equal(frames, sel.frames)
    for i in (0, sel.frames.size // 3, sel.frames.size - 2):
        set_slider(browser, i)
        wait_for_frame(browser, i)
        k = int(frames[i])
        shown = columns(browser, "aircraft_bank.aircraft", ("x", "y", "bank", "vehicle"))
        aircraft = shown["vehicle"].astype(int)
        assert np.array_equal(shown["x"], ds["x"].values[k, 0, aircraft].astype(np.float32))
        assert np.array_equal(shown["y"], ds["y"].values[k, 0, aircraft].astype(np.float32))
        bank = np.degrees(ds["bank"].values[k, 0, aircraft]).astype(np.float32)
        assert np.array_equal(shown["bank"], bank)
        arrows = columns(browser, "wind_at_aircraft.estimate", ("x0", "x1", "y1"))
        assert np.array_equal(arrows["x0"], shown["x"])
        held = stores["wind_at_aircraft.estimate.x1"].reshape(sel.frames.size, -1)
        assert np.array_equal(arrows["x1"], held[i], equal_nan=True)
        cursor = browser.execute_script(
            "return Bokeh.documents[0].get_model_by_name('bank.cursor').location;")
        assert cursor == pytest.approx(float(ds["time"][k]))
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert errors == [], errors


def test_the_run_selector_shows_each_runs_link_events(browser, pages):
    ds, report = pages("fly7.16", runs=2, samples=400)
    assert open_page(browser, report.path.as_uri()) == []
    for run_ in (1, 0):
        browser.execute_script(
            "Bokeh.documents[0].get_model_by_name('run_select').value = arguments[0];", str(run_))
        expected = sorted(s["start"] for s in flight_metrics.flag_intervals(ds, "stale")
                          if s["run"] == run_)
        wait(browser, """
            const d = Bokeh.documents[0].get_model_by_name("link_events.stale").data;
            return Math.fround(d.left[0]) === Math.fround(arguments[0]);""", expected[0])
        left = columns(browser, "link_events.stale", ("left",))["left"]
        assert sorted(left[np.isfinite(left)]) == pytest.approx(expected)
        spread = columns(browser, "center_error.errors", ("a0",))["a0"]
        err = flight_metrics.center_errors(ds)[select_view(ds).series, run_, 0]
        assert np.allclose(spread, np.maximum(err, 1e-12 * err.max()), rtol=1e-6)


def test_the_bank_sweep_page_holds_each_winds_turn_rates(browser, pages):
    ds, report = pages("hil7.6")
    assert open_page(browser, report.path.as_uri(), ("SEVERE", "ERROR", "WARNING")) == []
    for j in range(ds.sizes["run"]):
        data = columns(browser, f"bank_sweep.wind{j}", ("bank", "measured", "predicted"))
        assert np.allclose(data["bank"], np.degrees(ds["bank_commanded"].values))
        assert np.allclose(data["measured"], ds["measured_turn_rate"].values[j], rtol=1e-12)
        assert np.allclose(data["predicted"], ds["predicted_turn_rate"].values[j], rtol=1e-12)


def test_the_live_page_of_a_ground_station_run_updates_while_it_runs(browser):
    from flowfleet.runs.live import LiveFeed, LiveServer, scenario_page
    from flowfleet.runs.scenario import run

    cfg = short_config("hil7.13", samples=30)
    feed = LiveFeed.for_scenario(cfg)
    gates = {8: threading.Event(), 20: threading.Event()}
    reached = {k: threading.Event() for k in gates}
    snapshots = {}

    def hook(samples):  # the loop pauses at samples 8 and 20 until the test has looked
        feed(samples)
        n = samples.time.size
        if n in gates:
            values = samples.record.values
            snapshots[n] = {key: values[key][n - 1].copy() for key in ("x", "bank")}
            reached[n].set()
            gates[n].wait(WAIT_S)

    result = {}
    worker = threading.Thread(target=lambda: result.update(ds=run(cfg, on_sample=hook).dataset))
    with LiveServer(feed, scenario_page(cfg), port=0) as server:
        worker.start()
        try:
            assert reached[8].wait(WAIT_S)
            problems = open_page(browser, server.url, ("SEVERE", "ERROR", "WARNING"))
            assert problems == [], problems
            for n in (8, 20):
                reached[n].wait(WAIT_S)
                wait(browser, """
                    const d = Bokeh.documents[0].get_model_by_name("live.status").data;
                    return d.samples && d.samples[0] === arguments[0];""", n)
                wait(browser, """
                    const d = Bokeh.documents[0].get_model_by_name("live.aircraft").data;
                    return d.x && d.x.length > 0 && d.x[0] === arguments[0];""",
                     float(snapshots[n]["x"][0]))
                shown = columns(browser, "live.aircraft", ("x", "bank"))
                assert np.allclose(shown["x"], snapshots[n]["x"], rtol=0, atol=1e-12)
                assert np.allclose(shown["bank"], np.degrees(snapshots[n]["bank"]), atol=1e-12)
                series = columns(browser, "live.series", ("t", "bank_0"))
                assert series["t"].size == n
                text = browser.execute_script(
                    "return Bokeh.documents[0].get_model_by_name('live.status_text').text;")
                assert "running" in text
                gates[n].set()
        finally:
            for gate in gates.values():
                gate.set()
            worker.join(WAIT_S)
        feed.finish()
        wait(browser, """
            const d = Bokeh.documents[0].get_model_by_name("live.status").data;
            return d.state && d.state[0] === "finished";""")
        wait(browser, """
            const d = Bokeh.documents[0].get_model_by_name("live.series").data;
            return d.t && d.t.length === arguments[0];""", result["ds"].sizes["time"])
        fields = browser.execute_script(
            "return Bokeh.documents[0].get_model_by_name('live.aircraft_table').columns"
            ".map(c => c.field);")
        assert fields[:3] == ["vehicle", "state", "bank"]
        rows = browser.execute_script(FIND_ALL_JS, ".slick-row")  # the table drawn, one row
        assert len(rows) == cfg.fleet.n_vehicles                   # per aircraft
        errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == [], errors
        series = columns(browser, "live.series", ("center_error",))
    ds = result["ds"]
    err = flight_metrics.center_errors(ds)[:, 0].max(axis=-1)
    assert np.allclose(series["center_error"], err, rtol=1e-12)
