"""Figures agree with the metrics: for every bundled scenario (shortened; ch. 7 on the
particle plant), each number in a legend or title is one that ``metrics.json`` or the
scenario holds, and the key ones (convergence time and window, Lemma 2 and 8 values,
coefficient and flow errors, the target frame's flow, the ch. 7 center-error verdict and
means) equal the metrics exactly as printed."""

from __future__ import annotations

import math
import re
import textwrap
import warnings

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from flowfleet.config import parse_scenario  # noqa: E402
from flowfleet.config.scenarios import list_scenarios, load_scenario  # noqa: E402
from flowfleet.core.errors import IntegrationErrorWarning  # noqa: E402
from flowfleet.figures import scenario_figure_jobs  # noqa: E402
from flowfleet.results.dataset import scenario_of  # noqa: E402
from flowfleet.results.requirements import result_kind  # noqa: E402
from flowfleet.runs.scenario import run  # noqa: E402
from tests.helpers.scenarios import short  # noqa: E402

#: Shortened run lengths (s); other scenarios run 10 % of their length.
SHORT = {"fig3.1": 3.0, "fig3.2": 200.0, "fig3.3": 60.0, "fig3.4a": 150.0, "fig3.4b": 300.0,
         "fig4.1": 100.0, "fig4.2": 300.0, "fig4.3": 50.0, "fig5.2": 30.0, "fig5.3": 30.0,
         "fig5.5": 30.0, "fig5.6": 30.0, "fig5.6_sparse": 70.0, "drift": 60.0,
         "drift_constant": 60.0,
         # ch. 7: long enough for the metrics window after 100 s and for fly7.16's outage
         "hil7.9": 150.0, "hil7.10": 150.0, "hil7.11": 150.0, "hil7.12": 150.0,
         "hil7.13": 150.0, "fly7.16": 200.0, "fly7.17": 150.0, "fly7.18": 150.0,
         "fly7.19": 150.0, "fly7.20": 150.0}

#: Equation, figure and chapter references, which are not numbers of the result.
_REFERENCES = re.compile(r"\(\d+\.\d+\)|Figs?\. \d+\.\d+[a-z]?(\([a-z]\))?|ch\. \d+|"
                         r"(Lemma|Theorem|Corollary) \d+|1/\|ω0\||2π/N|e\^\(−ζt\)|"
                         r"k=\d+|j=\d+|a\d+|â\d+|c\d|S0|ω0|v0|δ")
_NUMBER = re.compile(r"[-+−±]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _run(name: str):
    src = load_scenario(name).to_document()
    t_final = SHORT.get(name, 0.1 * float(src["simulation"]["t_final"]))
    plant = "particle" if "loop" in src else None  # ch. 7 on the particle plant
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationErrorWarning)
        return run(parse_scenario(short(name, t_final=t_final,
                                        sample_dt=src["simulation"].get("sample_dt"),
                                        plant=plant)))


def _numbers_in(value, out: list[float]) -> list[float]:
    """Every number inside a nested metrics/scenario structure."""
    if isinstance(value, bool) or value is None:
        return out
    if isinstance(value, int | float | np.integer | np.floating):
        if math.isfinite(float(value)):
            out.append(float(value))
    elif isinstance(value, dict):
        for v in value.values():
            _numbers_in(v, out)
    elif isinstance(value, list | tuple | np.ndarray):
        for v in value:
            _numbers_in(v, out)
    return out


def _texts(fig, title: str) -> list[str]:
    """Titles (without the scenario title) and legend entries of a figure."""
    skip = set(textwrap.wrap(title, 90))
    out = []
    for ax in fig.axes:
        out += [line for line in ax.get_title().splitlines() if line not in skip]
        legend = ax.get_legend()
        if legend is not None:
            out += [t.get_text() for t in legend.get_texts()]
    return out


def _printed_ok(token: str, allowed: np.ndarray) -> bool:
    """Whether the printed number matches an allowed value to its printed precision."""
    text = token.replace("−", "-").lstrip("±+")
    x = float(text)
    mantissa, _, exp = text.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    step = 10.0 ** (-decimals) * (10.0 ** int(exp) if exp else 1.0)
    # %g drops trailing digits: accept a value within half a printed unit, or 0.5 %
    tol = np.maximum(0.51 * step, 5e-3 * np.abs(allowed)) + 1e-12
    return bool(np.any(np.abs(np.abs(allowed) - abs(x)) <= tol))


@pytest.fixture(scope="module", params=sorted(list_scenarios()))
def drawn(request):
    name = request.param
    res = _run(name)
    figures = {}
    for file, make in scenario_figure_jobs(res.dataset):
        fig = make()
        figures[file] = _texts(fig, str(res.dataset.attrs["title"]))
        fig.clear()
    return name, res, figures


def test_every_number_in_a_legend_or_title_is_a_metric_or_a_parameter(drawn):
    name, res, figures = drawn
    ds, m = res.dataset, res.metrics
    n = int(ds.sizes["vehicle"])
    allowed = _numbers_in(m, [])
    allowed = _numbers_in({k: v for k, v in ds.attrs.items() if k != "scenario_json"}, allowed)
    allowed = _numbers_in(scenario_of(ds), allowed)
    allowed += list(ds["time"].values) + [2 * math.pi / n] + list(range(max(n, 100) + 1))
    allowed = np.asarray(allowed, dtype=float)
    for file, texts in figures.items():
        for text in texts:
            for token in _NUMBER.findall(_REFERENCES.sub(" ", text)):
                assert _printed_ok(token, allowed), (
                    f"{name} {file}: {token!r} in {text!r} is neither a metric nor a parameter")


def test_the_key_numbers_equal_the_metrics(drawn):
    name, res, figures = drawn
    m = res.metrics
    kind = result_kind(res.dataset.attrs)
    if kind == "groundstation":
        _ground_station_numbers(m, figures)
        return
    if kind == "bank_sweep":
        sweep = "\n".join(figures["turn_rate_vs_bank.png"])
        for entry in m["per_wind"]:
            assert f"measured, wind {entry['wind']:g} m/s" in sweep
        return
    if kind == "target":
        _target_numbers(m, figures)
    conv = "\n".join(figures["convergence.png"])
    assert f"window of the verdict: last {m['convergence']['window_s']:.4g} s" in conv
    entered = m["convergence"]["ladder"][0]["within_tolerance_from"]
    if m["converged"]:
        assert f"converged: within tolerance from t = {m['time_to_converge']:.4g} s" in conv
    elif entered is not None:
        assert f"NOT converged: within tolerance only from t = {entered:.4g} s" in conv
    else:
        assert "NOT converged: outside tolerance at the end" in conv
    lyap = "\n".join(figures["lyapunov.png"])
    assert f"non-increasing: {m['lyapunov_nonincreasing']}" in lyap
    assert f"circle radius 1/|ω0| = {m['radius']:.4g}" in "\n".join(figures["tracks.png"])
    turn = "\n".join(figures["turn_rate.png"])
    if m.get("u_max") is not None:
        assert f"±u_max = ±{m['u_max']:.4g} rad/s" in turn
    if "lemma2_max_turn_rate" in m:
        assert f"{m['lemma2_max_turn_rate']:.4g} rad/s" in turn
        radius_fig = "\n".join(figures["max_turn_rate_vs_radius.png"])
        if "smallest_feasible_radius" in m:
            assert f"> {m['smallest_feasible_radius']:.5g}" in radius_fig
    if "lemma8" in m:
        errors = "\n".join(figures["estimator_errors.png"])
        assert f"ultimate bound (4.31) = {m['lemma8']['ultimate_bound']:.4g}" in errors
        assert f"ζ = {m['lemma8']['envelope_rate']:.3g}" in errors
    if "final_coefficient_error" in m:
        coef = "\n".join(figures["coefficient_errors.png"])
        if m["final_coefficient_error"] is not None:
            assert (f"final_coefficient_error (all vehicles): "
                    f"{m['final_coefficient_error']:.3g}") in coef
        else:
            assert "final_coefficient_error" not in coef
        if m["flow_percent_error"] is not None:
            assert (f"region mean {m['flow_percent_error']:.3g} %"
                    in "\n".join(figures["flow_percent_error.png"]))


def test_drift_figure_compares_with_the_drifting_coefficients():
    """The drift figure and metrics.json both use a(t), not the t = 0 coefficients."""
    from flowfleet.results import metrics

    res = _run("drift")
    ds = res.dataset
    errors = metrics.coefficient_errors(ds)
    np.testing.assert_allclose(errors.max(axis=-1), ds["coef_error"].values, rtol=1e-12)
    assert res.metrics["final_coefficient_error"] == pytest.approx(
        float(ds["coef_error"].values[-1].max()), rel=1e-12)
    a_t = metrics.true_coefficients_over_time(ds)
    assert np.ptp(a_t.real, axis=0).max() > 0.1  # they drift by +-0.1


def _ground_station_numbers(m, figures):
    """ch. 7: the center-error panel states metrics.json's verdict, tolerance and means."""
    center = "\n".join(figures["center_error.png"])
    verdict = m["center_error_verdict"]
    window = f"{verdict['window_s']:.4g} s"
    if verdict["converged"]:
        assert f"converged: held over the last {window}" in center
    else:
        assert f"NOT converged over the last {window}" in center
    assert f"tolerance {100 * verdict['tolerance']:g} % of the radius" in center
    means = ", ".join(f"{v:.3g}" for v in m["center_error_mean_m"] if v is not None)
    assert f"(mean {means} m, worst run)" in center
    assert f"metrics after {m['metrics_after']:g} s" in center


def _target_numbers(m, figures):
    """ch. 6: the frame-B panels' equivalent flow and the track's fixes as in metrics.json."""
    target = m["target"]
    for frame in target["frames"]:
        name = ("target_frame.png" if f"target_frame_t{frame['time']:g}.png" not in figures
                else f"target_frame_t{frame['time']:g}.png")
        text = "\n".join(figures[name])
        if frame["equivalent_flow_speed"] > 0:
            assert (f"|f'| = {frame['equivalent_flow_speed']:.3g}, "
                    f"|v_O| = {frame['target_speed']:.3g}") in text
    if "track" in target:
        fixes = "\n".join(figures["track_fixes.png"])
        assert f"{target['track']['fixes_kept']} fixes kept" in fixes
        origin = target["track"].get("first_fix_deg")
        if origin is not None:
            assert f"first fix {origin['lat']:.5f}°N {origin['lon']:.5f}°E" in fixes
