"""Panels of chapters 4-5: estimated and measured positions, the true and estimated flow
side by side (Fig. 5.6), estimator and coefficient errors, the flow error and the
communication graph against time.

Every number drawn is a Dataset variable or comes from :mod:`flowfleet.results.metrics`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from flowfleet.figures.viewer.context import ViewContext, positive_floor
from flowfleet.figures.viewer.panels_formation import (
    SERIES_COLORS,
    _legend,
    draw_arrows,
    flow_arrows,
)
from flowfleet.figures.viewer.registry import PanelUnavailable, register_panel
from flowfleet.results import estimation as _estimation
from flowfleet.results import formation as _formation

#: Grid points per axis of the true/estimated flow figures.
FLOW_GRID = 13


@register_panel("estimated_positions", "estimated positions r^ (4.2)", kind="layer",
                needs=("r_hat_x", "r_hat_y"), order=60,
                hint="a run with an [estimation] table (ch. 4-5)")
def _estimated_positions(ctx: ViewContext) -> None:
    src = ctx.frame_source("positions", {"x": ctx.vehicle_frames("r_hat_x"),
                                         "y": ctx.vehicle_frames("r_hat_y")},
                           constant={"color": ctx.colors})
    ctx.plane.scatter("x", "y", source=src, marker="circle", size=12, fill_alpha=0.0,
                      line_color="color", line_width=1.5,
                      legend_label="estimated positions r^ (4.2)")


@register_panel("measured_positions", "measured positions r + g (4.25)", kind="layer",
                needs=("r_measured_x", "r_measured_y"), needs_attrs=("noise_kind",),
                order=70, hint="a run with [estimation.noise] (4.25)")
def _measured_positions(ctx: ViewContext) -> None:
    src = ctx.frame_source("positions", {"x": ctx.vehicle_frames("r_measured_x"),
                                         "y": ctx.vehicle_frames("r_measured_y")})
    ctx.plane.scatter("x", "y", source=src, marker="dot", size=14, line_color="#d62728",
                      legend_label="measured r + g (4.25)")


def _field_frames(ctx: ViewContext, vehicle: int) -> tuple:
    """True and estimated flow over the region at every frame and run (via metrics)."""
    f_true, f_hat = [], []
    gx = gy = None
    for run in ctx.sel.runs:
        hat_run = []
        for i in ctx.sel.frames[ctx.field_frames()]:
            try:
                gx, gy, ft, fh = _estimation.estimated_flow_field(ctx.ds, int(run), vehicle,
                                                               int(i), FLOW_GRID)
            except (ValueError, IndexError, KeyError) as err:
                raise PanelUnavailable(f"the flow estimate cannot be evaluated ({err})") from None
            hat_run.append(fh.ravel())
            if run == ctx.sel.runs[0]:
                f_true.append(ft.ravel())
        f_hat.append(hat_run)
    return gx.ravel(), gy.ravel(), np.array(f_true), np.array(f_hat)


@register_panel("flow_estimate", "true and estimated flow side by side (Fig. 5.6(a))",
                kind="figure", needs=("a_hat_re", "a_hat_im"), needs_attrs=("scenario_json",),
                order=10, hint="a basis-function flow estimator (ch. 5)")
def _flow_estimate(ctx: ViewContext) -> None:
    from bokeh.plotting import figure

    vehicle = ctx.ds.sizes["vehicle"] - 1
    x, y, f_true, f_hat = _field_frames(ctx, -1)
    peak = float(np.nanmax(np.abs(f_true))) if np.isfinite(f_true).any() else 0.0
    if not (math.isfinite(peak) and peak > 0):
        raise PanelUnavailable("the true flow is zero over the region")
    spacing = (x.max() - x.min()) / (FLOW_GRID - 1)
    length = 0.85 * spacing / peak
    const = {"x0": x, "y0": y}
    at = ctx.field_frames()
    true_src = ctx.frame_source("true", flow_arrows(x[None], y[None], f_true, length),
                                per_run=False, constant=const, at=at)
    hat_src = ctx.frame_source("estimated", flow_arrows(x[None, None], y[None, None], f_hat,
                                                        length), constant=const, at=at)
    pad = 0.6 * spacing
    kw = {"frame_width": 300, "frame_height": 300, "tools": "pan,wheel_zoom,reset,save",
          "match_aspect": True}
    left = figure(title="true flow f (5.1)", name="flow_estimate.true_figure",
                  x_range=(x.min() - pad, x.max() + pad), y_range=(y.min() - pad, y.max() + pad),
                  **kw)
    right = figure(title=f"estimated flow f^ of vehicle {vehicle} (5.1)",
                   name="flow_estimate.estimated_figure", x_range=left.x_range,
                   y_range=left.y_range, **kw)
    draw_arrows(left, true_src, "#555555", None, alpha=0.8)
    draw_arrows(right, hat_src, "#c8961e", None, alpha=0.9)
    for fig in (left, right):
        fig.xaxis.axis_label = "x (east) [m]"
        fig.yaxis.axis_label = "y (north) [m]"
        ctx.add_figure(fig)
    ctx.note(f"True and estimated flow: arrows on a {FLOW_GRID} x {FLOW_GRID} grid over the "
             f"region, to one scale (longest true arrow {peak:.3g} m/s).")


@register_panel("estimator_errors", "estimator errors |z1| = |r^ − r|, |z2| = |f^ − f| (4.3)",
                kind="series", needs=("z1_x", "z1_y", "z2_x", "z2_y"), order=60,
                hint="a run with an [estimation] table (ch. 4-5)")
def _estimator_errors(ctx: ViewContext) -> None:
    from bokeh.models import Span

    z1 = ctx.series_metric(lambda s: _formation.position_estimate_error(s).max(axis=-1))
    z2 = ctx.series_metric(lambda s: _formation.flow_estimate_error(s).max(axis=-1))
    fig = ctx.series_figure("estimator errors, largest over the vehicles (4.3)", "m, m/s")
    src = ctx.series_source("errors", {"z1": positive_floor(z1)[0], "z2": positive_floor(z2)[0]})
    fig.line("t", "z1", source=src, line_color="black", line_width=1.3,
             legend_label="max_k |z1| = |r^ − r| [m]")
    fig.line("t", "z2", source=src, line_color=SERIES_COLORS[0], line_width=1.3,
             legend_label="max_k |z2| = |f^ − f| [m/s]")
    bound = ctx.ds.attrs.get("lemma8_ultimate_bound")
    if bound is not None and math.isfinite(float(bound)) and float(bound) > 0:
        fig.add_layout(Span(location=float(bound), dimension="width",
                            line_color=SERIES_COLORS[1], line_dash="dashed"))
        fig.line([], [], line_color=SERIES_COLORS[1], line_dash="dashed",
                 legend_label=f"ultimate bound (4.31) = {float(bound):.3g}")
    _legend(fig)


@register_panel("coefficient_errors", "coefficient error max_n |a^_k,n − a_n| (5.6)",
                kind="series", needs=("coef_error",), order=70,
                hint="a basis-function flow estimator whose true flow is in the basis (ch. 5)")
def _coefficient_errors(ctx: ViewContext) -> None:
    def largest(s):
        values = s["coef_error"].transpose("time", "run", "vehicle").values
        with warnings.catch_warnings():  # all NaN when the truth is not in the basis
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmax(values, axis=-1)

    v = ctx.series_metric(largest)
    if not np.isfinite(v).any():
        raise PanelUnavailable("the true flow is not in the estimator's basis "
                               "(the coefficient errors are undefined)")
    fig = ctx.series_figure("coefficient error, largest over the vehicles (5.6)", "1")
    src = ctx.series_source("errors", {"v": positive_floor(v)[0]})
    fig.line("t", "v", source=src, line_color=SERIES_COLORS[0], line_width=1.4,
             legend_label="max_k,n |a^_k,n − a_n|")
    _legend(fig)


@register_panel("flow_percent_error", "flow error over the region, % of rms |f| (Fig. 5.6(b))",
                kind="series", needs=("a_hat_re", "a_hat_im"), needs_attrs=("scenario_json",),
                order=75, hint="a basis-function flow estimator (ch. 5)")
def _flow_percent_error(ctx: ViewContext) -> None:
    at = ctx.field_frames()
    values = np.full((ctx.sel.runs.size, at.size), np.nan)
    for j, run in enumerate(ctx.sel.runs):
        for i, index in enumerate(ctx.sel.frames[at]):
            try:
                values[j, i] = _estimation.flow_percent_error(ctx.ds, int(run), -1, int(index),
                                                           41)[1]
            except (ValueError, IndexError, KeyError) as err:
                raise PanelUnavailable(f"the flow error cannot be evaluated ({err})") from None
    fig = ctx.series_figure("flow error of the last vehicle's estimate, region mean", "%",
                            log=False)
    src = ctx.series_source("percent", {"v": values}, times=ctx.frame_times[at])
    fig.line("t", "v", source=src, line_color=SERIES_COLORS[4], line_width=1.4,
             legend_label="mean 100 |f^ − f| / rms|f|")
    _legend(fig)


@register_panel("graph", "communication graph: connected components", kind="series",
                needs=("graph_components",), order=80,
                hint="a consensus filter (ch. 5)")
def _graph(ctx: ViewContext) -> None:
    fig = ctx.series_figure("communication graph (5.7): connected components", "components",
                            log=False)
    src = ctx.series_source("components", {"v": ctx.series_values("graph_components")})
    fig.step("t", "v", source=src, line_color=SERIES_COLORS[2], line_width=1.4, mode="after",
             legend_label="components (1 = connected)")
    _legend(fig)
