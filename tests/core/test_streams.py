"""Per-run random streams: run j of a batch is the same whatever the batch size."""

from __future__ import annotations

import numpy as np

from flowfleet.config.scenarios import load_scenario
from flowfleet.core.streams import LINK, RunStreams, run_seeds
from flowfleet.runs.groundstation import run_groundstation


def test_run_streams_draw_per_run_and_only_when_asked():
    a = RunStreams.from_seed(7, 2, 3, LINK)
    b = RunStreams.from_seed(7, 5, 3, LINK)
    np.testing.assert_array_equal(a.uniform(), b.uniform()[:6])
    # run 1 draws nothing this time: its stream does not move, run 0's does
    where = np.array([True, False, False, False, False, False] + [True] * 9)
    x, y = a.uniform(where=where[:6]), b.uniform(where=where)
    np.testing.assert_array_equal(x[:3], y[:3])
    assert np.all(x[3:] == 0.0)
    np.testing.assert_array_equal(a.standard_normal(), b.standard_normal()[:6])
    # run j's seed is SeedSequence(seed).spawn(runs)[j], split by purpose
    s = run_seeds(7, 4, LINK)[2]
    assert s.spawn_key == (2, LINK) and s.entropy == 7


def _fly(runs: int):
    cfg = load_scenario("fly7.18").with_values({
        "aircraft.plant": "particle", "fleet.runs": runs, "simulation.t_final": 40.0})
    return run_groundstation(cfg)


def test_loop_run_j_is_the_same_whatever_the_batch_size():
    # fly7.18 on the particle plant: channel loss, jitter, missing stamps, uplink loss,
    # GPS and turn-rate noise, all random; every run starts from the same point
    one, two, three = _fly(1), _fly(2), _fly(3)
    for name in ("x", "y", "bank_command", "packets_lost", "stamps_missing"):
        a = two[name].values[:, :2]
        b = three[name].values[:, :2]
        np.testing.assert_array_equal(a, b, err_msg=name)
        # and run 0 of a batch is the run flown alone
        np.testing.assert_array_equal(one[name].values[:, 0], three[name].values[:, 0],
                                      err_msg=name)
    # and the runs differ from each other (independent streams)
    assert not np.allclose(three["x"].values[:, 0], three["x"].values[:, 2])
