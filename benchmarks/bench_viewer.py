"""Size and speed of the interactive page (``flowfleet view``) and cost of the live page.

Printed beside the targets:

* page file size at N = 10, 1 000 and 100 000 vehicles (101 samples), of fig6.5
  (ch. 6: both plane views, 515 samples) and of hil7.12 (ch. 7 on the JSBSim plant: the
  aircraft, their bank and wind, the link's events, 1 201 samples): <= 4 MB each, with what
  the page draws (at most 200 vehicles, stated on it);
* time to build and write the page, for reference (no target);
* in headless Chromium (when installed): milliseconds from moving the slider by one frame
  until the page has painted that frame (the animation frame after its data changed),
  median over frames: <= 50 ms (20 frames/s) at every N -- the page stays responsive at
  100 000 vehicles;
* the live page's cost on a run: wall time of fig3.2 (1 001 samples) and of the
  ground-station run hil7.12 (particle plant, 1 201 samples, through the loop's
  ``on_sample`` hook) with the live feed polled as the page does (all documents every
  0.5 s) over the same run without it, alternated, median of repeats: <= 1.10.

Run: ``python benchmarks/bench_viewer.py [--quick]``. Wall-clock; run it on an idle machine.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import threading
import time
from pathlib import Path

from flowfleet.config import parse_scenario
from flowfleet.config.scenarios import load_scenario
from flowfleet.figures.viewer import write_view
from flowfleet.runs.live import DATA_NAMES, LiveFeed
from flowfleet.runs.scenario import run

SIZE_TARGET_MB = 4.0
FRAME_TARGET_MS = 50.0
LIVE_TARGET = 1.10
POLL_S = 0.5
CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")

FRAME_JS = """
const done = arguments[arguments.length - 1];
const doc = Bokeh.documents[0];
const slider = doc.get_model_by_name("time_slider");
const span = doc.get_model_by_name("center_spread.cursor");
const times = doc.get_model_by_name("frames").data.t;
const n = arguments[0], out = [];
let i = 0;
function step() {
  if (i >= n) { done(out); return; }
  const target = (slider.value + 1) % times.length;
  const start = performance.now();
  slider.value = target;
  (function check() {
    if (span.location !== times[target]) { setTimeout(check, 0); return; }
    requestAnimationFrame(() => {  // runs after Bokeh's paint of that animation frame
      out.push(performance.now() - start); i += 1; step(); });
  })();
}
slider.value = 0;
setTimeout(step, 200);
"""


def _row(label: str, value: str, target: str = "", verdict: str = "") -> None:
    print(f"  {label:<44s} {value:>14s}   {target:>12s} {verdict}")


def _ok(flag: bool) -> str:
    return "MET" if flag else "NOT MET"


def fleet(n: int):
    """A circular formation of n vehicles in a steady flow, 101 samples."""
    table = {"scenario": {"name": f"bench-{n}", "title": f"{n} vehicles"},
             "fleet": {"n_vehicles": n, "seed": 5, "initial": {"spread": 40.0}},
             "flow": {"kind": "uniform", "value": 0.3},
             "control": {"law": "circular", "omega0": 0.05, "gain": 0.1},
             "simulation": {"t_final": 100.0, "dt": 0.5, "sample_dt": 1.0}}
    return run(parse_scenario(table)).dataset


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--window-size=1200,1400"):
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="flowfleet-bench-")
    options.add_argument(f"--user-data-dir={profile}")
    options.binary_location = str(CHROMIUM)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_script_timeout(300)
    return driver, profile


def frame_ms(driver, page: Path, frames: int) -> float:
    driver.get(page.as_uri())
    for _ in range(600):
        if driver.execute_script("return !!(window.Bokeh && Bokeh.documents.length &&"
                                 " Bokeh.documents[0].is_idle);"):
            break
        time.sleep(0.05)
    return statistics.median(driver.execute_async_script(FRAME_JS, frames))


def pages(sizes: list[int], frames: int, folder: Path) -> None:
    print(f"page of a result: size (target <= {SIZE_TARGET_MB:.0f} MB) and frame time in "
          f"Chromium (target <= {FRAME_TARGET_MS:.0f} ms)")
    driver = profile = None
    if CHROMIUM.exists() and CHROMEDRIVER.exists():
        driver, profile = browser()
    results = [(f"N = {n:,}", f"view-{n}", lambda n=n: fleet(n)) for n in sizes]
    results.append(("fig6.5 (ch. 6, two plane views)", "view-fig6.5",
                    lambda: run(load_scenario("fig6.5")).dataset))
    results.append(("hil7.12 (ch. 7, JSBSim plant)", "view-hil7.12",
                    lambda: run(load_scenario("hil7.12")).dataset))
    try:
        for label, stem, make in results:
            ds = make()
            start = time.perf_counter()
            report = write_view(ds, folder / f"{stem}.html")
            built = time.perf_counter() - start
            mb = report.size_bytes / 1e6
            _row(f"{label}: file size", f"{mb:.2f} MB", f"<= {SIZE_TARGET_MB:.0f} MB",
                 _ok(mb <= SIZE_TARGET_MB))
            _row("  drawn", report.statement.split(";")[0])
            _row("  build and write", f"{built:.2f} s")
            if driver is not None:
                ms = frame_ms(driver, report.path, frames)
                _row("  slider step to drawn frame (median)", f"{ms:.1f} ms",
                     f"<= {FRAME_TARGET_MS:.0f} ms", _ok(ms <= FRAME_TARGET_MS))
    finally:
        if driver is not None:
            driver.quit()
            shutil.rmtree(profile, ignore_errors=True)
    if driver is None:
        print("  (no headless Chromium: frame times not measured)")


def live_ratio(repeats: int, name: str = "fig3.2") -> None:
    cfg = load_scenario(name)
    if cfg.loop is not None:  # the loop's cost, not JSBSim's
        cfg = cfg.with_value("aircraft.plant", "particle")

    def plain() -> float:
        start = time.perf_counter()
        run(cfg)
        return time.perf_counter() - start

    def live() -> float:
        feed = LiveFeed.for_scenario(cfg)
        stop = threading.Event()

        def poll() -> None:  # what the page does: every document, every 0.5 s
            while not stop.wait(POLL_S):
                for name in DATA_NAMES:
                    feed.payload(name)

        poller = threading.Thread(target=poll)
        poller.start()
        start = time.perf_counter()
        try:
            run(cfg, on_sample=feed)
        finally:
            stop.set()
            poller.join()
        feed.finish()
        return time.perf_counter() - start

    ratios = []
    for _ in range(repeats):
        a = plain()
        b = live()
        ratios.append(b / a)
    ratio = statistics.median(ratios)
    print(f"live page: {name} run with the live feed polled every 0.5 s / without")
    _row(f"wall-time ratio (median of {repeats}, alternated)", f"{ratio:.3f}",
         f"<= {LIVE_TARGET:.2f}", _ok(ratio <= LIVE_TARGET))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer sizes, frames and repeats")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sizes = [10, 100_000] if args.quick else [10, 1_000, 100_000]
        pages(sizes, 20 if args.quick else 60, Path(tmp))
    live_ratio(3 if args.quick else 7)
    live_ratio(3 if args.quick else 7, "hil7.12")


if __name__ == "__main__":
    main()
