"""Panels of chapter 7 (aircraft flown by the ground-station loop): the aircraft with their
bank and the wind on the plane; bank, turn rates, center error, time-phase gaps, airspeed,
altitude and the link's events and counters against time; the bank sweep (hil7.6) beside
(7.6). Every number drawn is a Dataset variable of a ground-station run or comes from
:mod:`flowfleet.results.flight`; ``docs/viewer.md`` lists each panel and what it needs.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from flowfleet.figures.viewer.context import ViewContext, even_indices, positive_floor
from flowfleet.figures.viewer.panels_formation import SERIES_COLORS, _legend, flow_arrows
from flowfleet.figures.viewer.registry import PanelUnavailable, register_panel
from flowfleet.results import flight as _fm

#: Most aircraft drawn as lines on a time series (evenly spaced among those drawn).
MAX_LINES = 10
#: Longest wind arrow at an aircraft, as a fraction of the plane view's width.
WIND_ARROW = 0.12
#: Length of the bank bar at the bank limit, as a fraction of the plane view's width.
BANK_BAR = 0.15
#: Most spans or marks of one kind drawn per run on the link events panel (evenly spaced
#: beyond it, said in the notes; the counts are over all of them).
MAX_EVENTS = 2000
#: Colors of the link's states and events.
LINK_COLORS = {"link_down": "#d62728", "stale": "#ff7f0e", "released": "#9467bd",
               "packets_lost": "black", "packets_late": "#1f77b4",
               "packets_out_of_order": "#2ca02c"}

_HINT = "a ground-station run (ch. 7: a scenario with a [loop] table, or flowfleet fly)"
_SWEEP_HINT = "the bank sweep (ch. 7, hil7.6: loop.experiment = \"bank_sweep\")"
_WIND_LABELS = {"autopilot": "autopilot's wind estimate",
                "observer": "observer's wind estimate f^ (4.2)",
                "known": "wind used by the station (the known field)"}


# --------------------------------------------------------------------------- helpers


def _line_positions(ctx: ViewContext) -> np.ndarray:
    """Positions into the drawn vehicles of the aircraft drawn as lines (at most
    :data:`MAX_LINES`), said once in the notes when fewer than those drawn."""
    pos = even_indices(ctx.sel.vehicles.size, MAX_LINES)
    if pos.size < ctx.sel.vehicles.size and "aircraft_lines" not in ctx.cache:
        ctx.cache["aircraft_lines"] = True
        ctx.note(f"The chapter 7 time series draw {pos.size} of the {ctx.sel.vehicles.size} "
                 "aircraft drawn (evenly spaced); the center error is over all of them.")
    return pos


def _aircraft(ctx: ViewContext, pos: np.ndarray) -> np.ndarray:
    """Dataset vehicle indices of the aircraft at ``pos``."""
    return ctx.sel.vehicles[pos]


def _per_aircraft(ctx: ViewContext, name: str, pos: np.ndarray) -> np.ndarray:
    """A (time, run, vehicle) variable of the aircraft at ``pos``, at the series times,
    shape (R, S, L)."""
    idx = _aircraft(ctx, pos)
    values = ctx.series_metric(
        lambda s: s[name].transpose("time", "run", "vehicle").values[..., idx])
    return np.asarray(values, dtype=float)


def _span(fig, location: float, color: str, dash: str, label: str | None,
          dimension: str = "width") -> None:
    from bokeh.models import Span

    fig.add_layout(Span(location=float(location), dimension=dimension, line_color=color,
                        line_dash=dash, line_width=1.2))
    if label:
        fig.line([], [], line_color=color, line_dash=dash, legend_label=label)


def _lines(ctx: ViewContext, fig, src, pos: np.ndarray, prefix: str, dash: str = "solid",
           width: float = 1.3, alpha: float = 1.0, legend: bool = True) -> None:
    """One line per aircraft at ``pos`` from the columns ``<prefix><j>`` of ``src``, in the
    aircraft's color (as on the plane)."""
    for j, p in enumerate(pos):
        kw = {"legend_label": f"aircraft {int(ctx.sel.vehicles[p])}"} if legend else {}
        fig.line("t", f"{prefix}{j}", source=src, line_color=ctx.colors[p], line_dash=dash,
                 line_width=width, line_alpha=alpha, **kw)


def _degrees(values: np.ndarray) -> np.ndarray:
    return np.degrees(np.asarray(values, dtype=float))


def _bank_limit_deg(ds) -> float | None:
    """The loop's bank limit (deg), else the aircraft's, else None."""
    for key in ("bank_max_deg", "bank_limit_deg"):
        value = ds.attrs.get(key)
        if value is not None and math.isfinite(float(value)) and float(value) > 0:
            return float(value)
    return None


def _thinned(items: list[dict], n_runs: int, limit: int | None = None) -> tuple[list, bool]:
    """At most ``limit`` (default :data:`MAX_EVENTS`) items of each run (evenly spaced),
    and whether any were dropped."""
    limit = MAX_EVENTS if limit is None else limit
    by_run: list[list[dict]] = [[] for _ in range(n_runs)]
    for item in items:
        by_run[item["run"]].append(item)
    kept, dropped = [], False
    for group in by_run:
        if len(group) > limit:
            dropped = True
            group = [group[i] for i in even_indices(len(group), limit)]
        kept.extend(group)
    return kept, dropped


def _padded(items: list[dict], n_runs: int, columns) -> dict[str, np.ndarray]:
    """Per-run lists of items as (R, M) columns padded with NaN (M the longest list, >= 1).

    ``columns`` maps a column to a function of an item. Bokeh draws nothing at NaN, and
    the glue copies the selected run's row (a series source over M points).
    """
    count = [0] * n_runs
    for item in items:
        count[item["run"]] += 1
    m = max([1, *count])
    out = {col: np.full((n_runs, m), np.nan) for col in columns}
    fill = [0] * n_runs
    for item in items:
        j = item["run"]
        for col, get in columns.items():
            out[col][j, fill[j]] = get(item)
        fill[j] += 1
    return out


# --------------------------------------------------------------------------- the plane


@register_panel("aircraft_bank", "aircraft at the slider's time colored by their bank φ, with "
                "a bar toward the turn (length φ over the bank limit); bank in the hover",
                kind="layer", needs=("x", "y", "theta", "bank"), order=25, hint=_HINT)
def _aircraft_bank(ctx: ViewContext) -> None:
    from bokeh.models import ColorBar, HoverTool
    from bokeh.palettes import RdBu11
    from bokeh.transform import linear_cmap

    bank = _degrees(ctx.vehicle_frames("bank"))                     # (R, F, V)
    lim = _bank_limit_deg(ctx.ds)
    if lim is None:
        finite = np.abs(bank[np.isfinite(bank)])
        lim = float(finite.max()) if finite.size and finite.max() > 0 else 30.0
    x, y = ctx.vehicle_frames("x"), ctx.vehicle_frames("y")
    theta = ctx.vehicle_frames("theta")
    bar = BANK_BAR * (ctx.bounds[1] - ctx.bounds[0]) * np.clip(bank / lim, -1.0, 1.0)
    # (7.6): a bank phi > 0 turns counter-clockwise, toward the left of the heading theta
    columns = {"x": x, "y": y, "bank": bank, "x1": x - bar * np.sin(theta),
               "y1": y + bar * np.cos(theta)}
    tips = [("aircraft", "@vehicle"), ("bank φ", "@bank{0.0}°")]
    for name, col, label, fmt in (("bank_command", "command", "command φ_C (7.9)", "{0.0}°"),
                                  ("airspeed", "airspeed", "airspeed", "{0.00} m/s"),
                                  ("altitude", "altitude", "altitude", "{0.0} m"),
                                  ("data_age", "age", "data age", "{0.00} s")):
        if name in ctx.ds:
            values = ctx.vehicle_frames(name)
            columns[col] = _degrees(values) if name == "bank_command" else values
            tips.append((label, f"@{col}{fmt}"))
    src = ctx.frame_source("aircraft", columns,
                           constant={"vehicle": ctx.sel.vehicles.astype(np.int32)})
    palette = tuple(reversed(RdBu11))  # blue: counter-clockwise (phi > 0), red: clockwise
    color = linear_cmap("bank", palette, -lim, lim, nan_color="#bbbbbb")
    ctx.plane.segment("x", "y", "x1", "y1", source=src, line_color="black", line_width=2.2,
                      legend_label="bank bar: toward the turn, φ / φ_max")
    dots = ctx.plane.scatter("x", "y", source=src, marker="circle", size=18, fill_color=color,
                             line_color=None, fill_alpha=0.7,
                             legend_label=f"bank φ (color, ±{lim:.3g}°)")
    ctx.plane.add_tools(HoverTool(renderers=[dots], tooltips=tips))
    ctx.plane.add_layout(ColorBar(color_mapper=color["transform"], orientation="horizontal",
                                  title="bank φ [deg], > 0 counter-clockwise (7.6)",
                                  height=8, width=300, name="aircraft_bank.colorbar"), "below")


@register_panel("wind_at_aircraft", "the true wind and each aircraft's wind estimate at the "
                "slider's time, as arrows at the aircraft", kind="layer",
                needs=("x", "y", "flow_x", "flow_y", "wind_estimate_x", "wind_estimate_y"),
                order=15, hint=_HINT)
def _wind_at_aircraft(ctx: ViewContext) -> None:
    x, y = ctx.vehicle_frames("x"), ctx.vehicle_frames("y")
    f = ctx.vehicle_frames("flow_x") + 1j * ctx.vehicle_frames("flow_y")
    w = ctx.vehicle_frames("wind_estimate_x") + 1j * ctx.vehicle_frames("wind_estimate_y")
    speeds = np.abs(np.concatenate([f.ravel(), w.ravel()]))
    speeds = speeds[np.isfinite(speeds)]
    peak = float(speeds.max()) if speeds.size else 0.0
    if not (math.isfinite(peak) and peak > 0):
        raise PanelUnavailable("there is no wind: the true wind and the station's wind are "
                               "zero at every aircraft")
    length = WIND_ARROW * (ctx.bounds[1] - ctx.bounds[0]) / peak
    source = str(ctx.ds.attrs.get("wind_source", ""))
    # the true wind broad and pale beneath, the estimate thin on top: both show where equal
    for key, field, color, width, alpha, label in (
            ("true", f, "#555555", 4.0, 0.4, "true wind f at the aircraft"),
            ("estimate", w, "#e377c2", 1.6, 1.0,
             _WIND_LABELS.get(source, "wind used by the station"))):
        src = ctx.frame_source(key, {"x0": x, "y0": y, **flow_arrows(x, y, field, length)})
        kw = {"source": src, "legend_label": f"{label} (longest {peak:.3g} m/s)"}
        ctx.plane.segment("x0", "y0", "x1", "y1", line_color=color, line_width=width,
                          line_alpha=alpha, **kw)
        ctx.plane.scatter("x1", "y1", marker="triangle", angle="angle", size=4 + 2 * width,
                          fill_color=color, line_color=None, fill_alpha=alpha, **kw)


# --------------------------------------------------------------------------- bank sweep


@register_panel("bank_sweep", "hil7.6: measured turn rate against the commanded bank, per "
                "wind, beside (7.6) g tan φ / v0 (Fig. 7.6)", kind="figure",
                needs=("bank_commanded", "measured_turn_rate", "predicted_turn_rate"),
                needs_attrs=("sweep_wind_x", "sweep_wind_y"), order=20, hint=_SWEEP_HINT)
def _bank_sweep(ctx: ViewContext) -> None:
    from bokeh.models import ColumnDataSource, HoverTool
    from bokeh.plotting import figure

    ds = ctx.ds
    try:
        summary = _fm.bank_sweep_metrics(ds)
        banks = _degrees(ds["bank_commanded"].values)
        measured = ds["measured_turn_rate"].transpose("run", "vehicle").values
        predicted = ds["predicted_turn_rate"].transpose("run", "vehicle").values
    except (KeyError, ValueError, IndexError) as err:
        raise PanelUnavailable(f"the sweep's variables are not over (run, vehicle) ({err})"
                               ) from None
    fig = figure(title="turn rate against commanded bank (Fig. 7.6), "
                       f"{ds.attrs.get('plant', '')} plant", name="bank_sweep.figure",
                 width=620, height=420, tools="pan,wheel_zoom,box_zoom,reset,save")
    fig.xaxis.axis_label = "commanded bank φ [deg]"
    fig.yaxis.axis_label = "turn rate [rad/s]"
    markers = ("circle", "square", "triangle", "diamond", "inverted_triangle")
    dots = []
    for j, item in enumerate(summary["per_wind"]):
        color = SERIES_COLORS[j % len(SERIES_COLORS)]
        src = ColumnDataSource({"bank": banks, "measured": measured[j],
                                "predicted": predicted[j]}, name=f"bank_sweep.wind{j}")
        fig.line("bank", "predicted", source=src, line_color=color, line_dash="dashed",
                 line_width=1.2, legend_label="(7.6) g tan φ / v0 at the measured airspeed")
        dots.append(fig.scatter("bank", "measured", source=src, marker=markers[j % 5], size=7,
                                fill_alpha=0.0, line_color=color, line_width=1.4,
                                legend_label=f"measured, wind {item['wind']:g} m/s (largest "
                                             f"|Δ| {item['max_abs_error']:.2g} rad/s)"))
    fig.add_tools(HoverTool(renderers=dots, tooltips=[
        ("bank", "@bank{0.0}°"), ("measured", "@measured{0.0000} rad/s"),
        ("(7.6)", "@predicted{0.0000} rad/s")]))
    _legend(fig)
    fig.legend.location = "top_left"
    ctx.add_figure(fig)
    ctx.note(f"Bank sweep (flight_metrics.bank_sweep_metrics): {summary['summary']}.")


# --------------------------------------------------------------------------- time series


@register_panel("center_error", "center error per aircraft (flight_metrics.center_errors), in m "
                "and in % of the radius, and its mean after metrics_after", kind="series",
                needs=("center_x", "center_y"), needs_attrs=("radius", "metrics_after"),
                order=4, hint=_HINT)
def _center_error(ctx: ViewContext) -> None:
    from bokeh.models import HoverTool, LogAxis, LogScale, Range1d

    ds = ctx.ds
    radius = float(ds.attrs["radius"])
    if not (math.isfinite(radius) and radius > 0):
        raise PanelUnavailable(f"the radius attribute is {radius!r}")
    pos = _line_positions(ctx)
    idx = _aircraft(ctx, pos)
    err = ctx.series_metric(lambda s: _fm.center_errors(s)[..., idx])     # (R, S, L), m
    after = float(ds.attrs["metrics_after"])
    runs = ctx.sel.runs
    mean = _fm.mean_after(ds, _fm.center_errors(ds), after)[runs][:, idx]  # (R, L)
    tol = float(ds.attrs.get("reconverge_tolerance", 0.05)) * radius
    floored, floor = positive_floor(err, radius)
    prescribed = "center_x" in ds.attrs
    what = "distance to c0" if prescribed else "distance to the others' mean center (3.1)"
    fig = ctx.series_figure(f"center error: {what}", "m (log scale)")
    src = ctx.series_source("errors", {f"a{j}": floored[..., j] for j in range(pos.size)})
    _lines(ctx, fig, src, pos, "a")
    t_end = float(ctx.series_times[-1])
    start = min(after, t_end)
    means = []
    for j, p in enumerate(pos):
        seg = ctx.series_source(f"mean{j}", {"m": np.repeat(mean[:, j:j + 1], 2, axis=1),
                                             "p": np.repeat(100 * mean[:, j:j + 1] / radius,
                                                            2, axis=1)},
                                times=np.array([start, t_end]))
        means.append(fig.line("t", "m", source=seg, line_color=ctx.colors[p], line_width=2.6,
                              line_dash="dashed", line_alpha=0.8,
                              legend_label=f"mean after {after:g} s (the metric)"))
    fig.add_tools(HoverTool(renderers=means, tooltips=[
        ("mean center error", "@m{0.00} m = @p{0.0} % of R")]))
    _span(fig, tol, SERIES_COLORS[1], "dotted",
          f"re-convergence tolerance {100 * tol / radius:g} % of R = {tol:.3g} m")
    _span(fig, after, "#777777", "dotted", None, dimension="height")
    _verdict_window(ctx, fig, t_end)
    values = np.concatenate([floored[np.isfinite(floored)], mean[np.isfinite(mean)], [tol]])
    values = values[values > floor]
    lo, hi = (float(values.min()), float(values.max())) if values.size else (floor, radius)
    lo, hi = lo / 1.5, hi * 1.5
    # a second axis in % of the radius: the same log scale, so pan and zoom keep them aligned
    fig.y_range = Range1d(lo, hi)
    fig.extra_y_ranges = {"percent": Range1d(100 * lo / radius, 100 * hi / radius)}
    fig.extra_y_scales = {"percent": LogScale()}
    fig.add_layout(LogAxis(y_range_name="percent", axis_label=f"% of the radius R = "
                                                              f"{radius:g} m"), "right")
    _legend(fig)
    try:
        summary = _fm.flight_metrics(ds)["summary"]
    except (KeyError, ValueError, IndexError):
        summary = None  # a result without the loop's counters: the panel, not the summary
    if summary:
        ctx.note(f"Chapter 7 metrics (flowfleet.results.flight, worst run): {summary}.")


def _verdict_window(ctx: ViewContext, fig, t_end: float) -> None:
    """Shade the trailing window over which flight_metrics.center_error_verdict holds the
    center error within tolerance, and state its verdict (a result with the radius and the
    samples the verdict needs; else nothing)."""
    from bokeh.models import BoxAnnotation

    try:
        verdict = _fm.center_error_verdict(ctx.ds)
    except (KeyError, ValueError, IndexError):
        return
    window = float(verdict["window_s"])
    if not (math.isfinite(window) and window > 0):
        return
    start = max(t_end - window, float(ctx.series_times[0]))
    fig.add_layout(BoxAnnotation(left=start, right=t_end, fill_color="#2ca02c",
                                 fill_alpha=0.08, line_color=None,
                                 name="center_error.verdict_window"))
    word = "converged" if verdict["converged"] else "NOT converged"
    fig.quad([], [], [], [], fill_color="#2ca02c", fill_alpha=0.15, line_color=None,
             legend_label=f"verdict window {window:.4g} s: {word}")
    within = verdict["within_tolerance_from"]
    ctx.note(f"Center-error verdict (flight_metrics.center_error_verdict, all runs): within "
             f"{100 * verdict['tolerance']:g} % of R over the last {window:.4g} s: {word}"
             + (f" (within from t = {within:g} s in the worst run)" if within is not None
                else " (outside tolerance at the end)") + ".")


@register_panel("bank", "bank commanded φ_C (7.9) and measured φ per aircraft, with the bank "
                "limit", kind="series", needs=("bank", "bank_command"), order=5, hint=_HINT)
def _bank(ctx: ViewContext) -> None:
    pos = _line_positions(ctx)
    cmd = _degrees(_per_aircraft(ctx, "bank_command", pos))
    bank = _degrees(_per_aircraft(ctx, "bank", pos))
    fig = ctx.series_figure("bank: commanded φ_C (7.9) dashed, measured φ solid",
                            "deg (> 0 counter-clockwise)", log=False)
    columns = {f"b{j}": bank[..., j] for j in range(pos.size)}
    columns.update({f"c{j}": cmd[..., j] for j in range(pos.size)})
    src = ctx.series_source("bank", columns)
    _lines(ctx, fig, src, pos, "b", alpha=0.75)
    _lines(ctx, fig, src, pos, "c", dash="dashed", width=1.5, legend=False)
    lim = ctx.ds.attrs.get("bank_max_deg")
    if lim is not None and math.isfinite(float(lim)):
        for sign in (1, -1):
            _span(fig, sign * float(lim), SERIES_COLORS[1], "dotted",
                  f"bank limit ±{float(lim):.3g}° (loop.bank_max)" if sign > 0 else None)
    _legend(fig)


@register_panel("turn_rates", "desired turn rate u (2.11) and measured turn rate per aircraft",
                kind="series", needs=("turn_rate_desired", "turn_rate"), order=6, hint=_HINT)
def _turn_rates(ctx: ViewContext) -> None:
    pos = _line_positions(ctx)
    desired = _per_aircraft(ctx, "turn_rate_desired", pos)
    measured = _per_aircraft(ctx, "turn_rate", pos)
    fig = ctx.series_figure("turn rate: desired u (2.11) dashed, measured solid", "rad/s",
                            log=False)
    columns = {f"m{j}": measured[..., j] for j in range(pos.size)}
    columns.update({f"d{j}": desired[..., j] for j in range(pos.size)})
    src = ctx.series_source("rates", columns)
    _lines(ctx, fig, src, pos, "m", alpha=0.75)
    _lines(ctx, fig, src, pos, "d", dash="dashed", width=1.5, legend=False)
    _legend(fig)


@register_panel("phase_gaps", "time-splay: the consecutive time-phase gaps (3.19) against "
                "2π/N (Fig. 7.13(d)) and the mean phase error after metrics_after",
                kind="series", needs=("psi",), needs_attrs=("metrics_after",), order=7,
                hint="a time-splay law flown by the ground station (ch. 7, e.g. hil7.13)")
def _phase_gaps(ctx: ViewContext) -> None:
    n = ctx.ds.sizes["vehicle"]
    if n < 2:
        raise PanelUnavailable("a single aircraft has no phase gap")
    gaps = even_indices(n, MAX_LINES) if n > 2 else np.array([0])
    values = ctx.series_metric(lambda s: _fm.phase_gaps(s)[..., gaps])         # (R, S, G)
    fig = ctx.series_figure("time-phase gaps (3.19)" if n > 2
                            else "time-phase difference of the two aircraft (3.19)",
                            "rad", log=False)
    src = ctx.series_source("gaps", {f"g{j}": values[..., j] for j in range(gaps.size)})
    for j, g in enumerate(gaps):
        fig.line("t", f"g{j}", source=src, line_color=SERIES_COLORS[j % len(SERIES_COLORS)],
                 line_width=1.3, legend_label=f"gap {int(g)}" if n > 2 else "phase difference")
    _span(fig, 2 * np.pi / n, "black", "dashed", f"2π/N = {2 * np.pi / n:.4g}")
    after = float(ctx.ds.attrs["metrics_after"])
    err = _fm.mean_after(ctx.ds, _fm.phase_errors(ctx.ds), after)[ctx.sel.runs]
    shown = ", ".join(f"run {int(r)} {100 * float(e):.3g} %"
                      for r, e in zip(ctx.sel.runs, err, strict=True))
    ctx.note(f"Mean time-phase error after {after:g} s (flight_metrics.phase_errors, % of "
             f"2π/N): {shown}.")
    _legend(fig)


def _aircraft_series(ctx: ViewContext, name: str, title: str, unit: str):
    """A series figure of the variable ``name`` per aircraft (source ``values``)."""
    pos = _line_positions(ctx)
    values = _per_aircraft(ctx, name, pos)
    fig = ctx.series_figure(title, unit, log=False)
    src = ctx.series_source("values", {f"a{j}": values[..., j] for j in range(pos.size)})
    _lines(ctx, fig, src, pos, "a")
    return fig


@register_panel("airspeed", "airspeed per aircraft", kind="series", needs=("airspeed",),
                order=97, hint=_HINT)
def _airspeed(ctx: ViewContext) -> None:
    fig = _aircraft_series(ctx, "airspeed", "airspeed", "m/s")
    nominal = np.unique(np.atleast_1d(np.asarray(ctx.ds.attrs.get("airspeeds", []),
                                                 dtype=float)))
    nominal = nominal[np.isfinite(nominal)]
    if 0 < nominal.size <= 3:
        for j, v in enumerate(nominal):
            _span(fig, v, "#777777", "dotted",
                  "nominal airspeed" + ("s" if nominal.size > 1 else "") if j == 0 else None)
    _legend(fig)


@register_panel("altitude", "altitude per aircraft", kind="series", needs=("altitude",),
                order=98, hint=_HINT)
def _altitude(ctx: ViewContext) -> None:
    fig = _aircraft_series(ctx, "altitude", "altitude", "m")
    _legend(fig)


@register_panel("link_events", "link events per aircraft on a time axis: outages (link down), "
                "stale data, the autopilot's loiter (shaded); packets lost, late and out of "
                "order (marks)", kind="series", needs=("stale", "link_down"), order=8,
                hint=_HINT)
def _link_events(ctx: ViewContext) -> None:
    from bokeh.models import FixedTicker, HoverTool, Range1d

    ds = ctx.ds
    pos = _line_positions(ctx)
    idx = _aircraft(ctx, pos)
    sub = ds.isel(run=ctx.sel.runs, vehicle=idx)
    n_runs = ctx.sel.runs.size
    fig = ctx.series_figure("link events: shaded spans, marks at each sample that counted "
                            "packets", "aircraft", log=False)
    counts: dict[str, int] = {}
    thinned: list[str] = []
    for name, half, label in (("link_down", 0.42, "link down (outage)"),
                              ("stale", 0.3, "stale data at the station"),
                              ("released", 0.18, "handed to the autopilot's loiter")):
        if name not in sub:
            continue
        spans = _fm.flag_intervals(sub, name)
        counts[name] = len(spans)
        if not spans:
            continue
        spans, dropped = _thinned(spans, n_runs)
        if dropped:
            thinned.append(label)
        cols = _padded(spans, n_runs, {"left": lambda s: s["start"],
                                       "right": lambda s: s["end"],
                                       "bottom": lambda s, h=half: s["vehicle"] - h,
                                       "top": lambda s, h=half: s["vehicle"] + h})
        src = ctx.series_source(name, cols, times=np.arange(cols["left"].shape[1]))
        fig.quad(left="left", right="right", bottom="bottom", top="top", source=src,
                 fill_color=LINK_COLORS[name], fill_alpha=0.35, line_color=None,
                 legend_label=label)
    t = np.asarray(sub["time"].values, dtype=float)
    marks = []
    for name, marker, offset, label in (("packets_lost", "x", 0.0, "packets lost"),
                                        ("packets_late", "triangle", 0.15, "packets late"),
                                        ("packets_out_of_order", "inverted_triangle", -0.15,
                                         "packets out of order")):
        if name not in sub:
            continue
        inc = _fm.counter_increments(sub, name)                   # (time, run, aircraft)
        hits = np.argwhere(inc > 0)
        counts[name] = int(inc.sum())
        if hits.size == 0:
            continue
        events = [{"run": int(j), "time": float(t[i]), "row": int(k) + offset,
                   "n": int(inc[i, j, k])} for i, j, k in hits]
        events, dropped = _thinned(events, n_runs)
        if dropped:
            thinned.append(label)
        cols = _padded(events, n_runs, {"time": lambda e: e["time"], "row": lambda e: e["row"],
                                        "n": lambda e: e["n"]})
        src = ctx.series_source(name, cols, times=np.arange(cols["time"].shape[1]))
        marks.append(fig.scatter("time", "row", source=src, marker=marker, size=7,
                                 line_color=LINK_COLORS[name], fill_color=LINK_COLORS[name],
                                 line_width=1.2, legend_label=label))
    if not counts:
        raise PanelUnavailable("the result has none of the link's flags or counters")
    if marks:
        fig.add_tools(HoverTool(renderers=marks, tooltips=[("t", "@time{0.0} s"),
                                                           ("packets", "@n")]))
    fig.y_range = Range1d(-0.6, pos.size - 0.4)
    fig.yaxis.ticker = FixedTicker(ticks=list(range(pos.size)))
    fig.yaxis.major_label_overrides = {j: f"aircraft {int(k)}" for j, k in enumerate(idx)}
    fig.ygrid.grid_line_color = None
    if fig.legend:
        _legend(fig)
    else:  # a clean link: the panel says so rather than stand empty
        fig.title.text = ("link events: none (no outage, no stale data, no packet lost, "
                          "late or out of order)")
    total = ", ".join(f"{v:,} {k.replace('_', ' ')}" for k, v in counts.items())
    ctx.note(f"Link events of the aircraft drawn, runs shown: {total} (spans, and "
             "packets counted by flight_metrics.counter_increments).")
    if thinned:
        ctx.note(f"The link events panel draws at most {MAX_EVENTS:,} of each kind per run "
                 f"(evenly spaced): {', '.join(thinned)} thinned; the counts are of all.")


#: Counters drawn by the link_counters panel, and their labels.
LINK_COUNTERS = {"packets_lost": "packets lost", "packets_late": "packets late",
                 "packets_out_of_order": "packets out of order",
                 "commands_lost": "commands lost", "stale_ticks": "stale ticks",
                 "stamp_fallbacks": "stamp fallbacks"}


@register_panel("link_counters", "the link's cumulative counters over the fleet: packets lost, "
                "late, out of order, commands lost, stale ticks", kind="series",
                needs=("packets_lost", "stale_ticks"), order=95, hint=_HINT)
def _link_counters(ctx: ViewContext) -> None:
    names = [k for k in LINK_COUNTERS if k in ctx.ds]

    def totals(s):
        return np.stack([s[k].transpose("time", "run", "vehicle").values.sum(axis=-1)
                         for k in names], axis=-1)

    values = ctx.series_metric(totals)                                     # (R, S, K)
    fig = ctx.series_figure("link counters, cumulative, summed over the aircraft", "count",
                            log=False)
    src = ctx.series_source("counts", {f"c{j}": values[..., j] for j in range(len(names))})
    for j, k in enumerate(names):
        fig.step("t", f"c{j}", source=src, mode="after", line_width=1.4,
                 line_color=LINK_COLORS.get(k, SERIES_COLORS[j % len(SERIES_COLORS)]),
                 legend_label=LINK_COUNTERS[k])
    _legend(fig)
    fig.legend.location = "top_left"


@register_panel("data_age", "age of the newest packet at the ground station (largest over the "
                "aircraft) against stale_after and loiter_after", kind="series",
                needs=("data_age",), needs_attrs=("stale_after",), order=96, hint=_HINT)
def _data_age(ctx: ViewContext) -> None:
    def largest(s):
        age = s["data_age"].transpose("time", "run", "vehicle").values
        with warnings.catch_warnings():  # all NaN before the first packet
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmax(age, axis=-1)

    fig = ctx.series_figure("age of the newest packet, largest over the aircraft", "s",
                            log=False)
    src = ctx.series_source("age", {"v": ctx.series_metric(largest)})
    fig.line("t", "v", source=src, line_color=SERIES_COLORS[0], line_width=1.3,
             legend_label="max_k data age")
    stale = float(ctx.ds.attrs["stale_after"])
    _span(fig, stale, LINK_COLORS["stale"], "dashed", f"stale after {stale:g} s")
    loiter = float(ctx.ds.attrs.get("loiter_after", -1.0))
    if math.isfinite(loiter) and loiter > 0:
        _span(fig, loiter, LINK_COLORS["released"], "dashed", f"loiter after {loiter:g} s")
    _legend(fig)
