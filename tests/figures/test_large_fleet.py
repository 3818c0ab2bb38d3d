"""Large fleets stay readable: figures draw a subset (count stated) and a density or the
range of all vehicles, with a bounded number of artists whatever N is."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from flowfleet.config import parse_scenario  # noqa: E402
from flowfleet.figures import (  # noqa: E402
    plot_phase_differences,
    plot_tracks,
    plot_turn_rate,
    scenario_figure_jobs,
    scenario_figures,
)
from flowfleet.figures.common import MAX_DRAWN_VEHICLES, _drawn_vehicles  # noqa: E402
from flowfleet.runs.scenario import run  # noqa: E402
from tests.helpers.images import assert_png_drawn, figure_pixels  # noqa: E402
from tests.helpers.scenarios import short  # noqa: E402

N = 3000
pytestmark = pytest.mark.filterwarnings("ignore::flowfleet.core.errors.IntegrationErrorWarning")


@pytest.fixture(scope="module")
def big():
    src = short("fig3.2", t_final=20.0, sample_dt=2.0, **{"fleet.n_vehicles": N,
                                                          "control.harmonics": 2,
                                                          "fleet.initial.spread": 100.0})
    return run(parse_scenario(src)).dataset


def _legend(ax) -> str:
    return "\n".join(t.get_text() for t in ax.get_legend().get_texts())


def test_subset_is_evenly_spaced_and_keeps_the_named_vehicle():
    idx = _drawn_vehicles(N, keep=(N - 1, 7))
    assert idx[0] == 0 and idx[-1] == N - 1 and 7 in idx
    assert MAX_DRAWN_VEHICLES <= idx.size <= MAX_DRAWN_VEHICLES + 2
    assert list(_drawn_vehicles(5)) == [0, 1, 2, 3, 4]


def test_tracks_draw_a_subset_and_the_density_of_all(big):
    ax = plot_tracks(big).axes[0]
    assert len(ax.lines) <= 2 * MAX_DRAWN_VEHICLES + 4  # track + start marker per vehicle
    assert f"{MAX_DRAWN_VEHICLES} of {N} vehicles drawn" in _legend(ax)
    assert f"final positions of all {N} vehicles\n(density" in _legend(ax)
    assert any(isinstance(c, PolyCollection) for c in ax.collections)  # the hexbin


def test_series_draw_a_subset_and_the_range_of_all(big):
    ax = plot_turn_rate(big).axes[0]
    assert len(ax.lines) <= MAX_DRAWN_VEHICLES + 3
    assert f"range over all {N} vehicles" in _legend(ax)
    ax = plot_phase_differences(big).axes[0]
    assert len(ax.lines) <= MAX_DRAWN_VEHICLES + 3
    assert f"range of all {N} gaps" in _legend(ax) and "2π/N" in ax.get_ylabel()


def test_all_figures_of_a_large_fleet_with_progress(big, tmp_path, capsys):
    paths = scenario_figures(big, tmp_path, dpi=40, progress=True)
    assert {p.name for p in paths} >= {"tracks.png", "phase_differences.png", "turn_rate.png"}
    figures = dict(scenario_figure_jobs(big))
    assert [p.name for p in paths] == list(figures)
    for p in paths:
        assert_png_drawn(p, figure_pixels(figures[p.name](), 40))
