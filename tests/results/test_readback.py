"""Reading results back: a file that is not a flowfleet result, or lacks what a metric or
figure needs, is refused naming the missing variable (exit 2), never a traceback."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from flowfleet.config import parse_scenario
from flowfleet.core.errors import ConfigError
from flowfleet.figures import scenario_figures
from flowfleet.results.dataset import load_dataset, save_dataset
from flowfleet.results.metrics import compute_metrics
from flowfleet.results.requirements import (
    REQUIREMENTS,
    Requirement,
    check_result,
    missing_requirements,
    register_requirement,
)
from flowfleet.runs.scenario import run
from tests.helpers.scenarios import call, short


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A short fig3.2 (time-splay) and fig4.1 (observer) result, saved as NetCDF."""
    tmp = tmp_path_factory.mktemp("readback")
    out = {}
    for name, t_final in (("fig3.2", 100.0), ("fig4.1", 50.0)):
        res = run(parse_scenario(short(name, t_final=t_final)))
        out[name] = save_dataset(res.dataset, tmp / f"{name}.nc")
    return out


def without(path, tmp_path, *, variables=(), attrs=()):
    ds = load_dataset(path).drop_vars(list(variables))
    for key in attrs:
        del ds.attrs[key]
    return save_dataset(ds, tmp_path / "edited.nc")


@pytest.mark.parametrize("command", ["metrics", "plot"])
def test_a_netcdf_that_is_not_a_result(tmp_path, command):
    path = tmp_path / "other.nc"
    xr.Dataset({"temperature": ("x", np.arange(3.0))}).to_netcdf(path)
    rc, out, err = call(command, path)
    assert rc == 2 and out == ""
    assert err.startswith(f"flowfleet: error: result: {path} is not a flowfleet result: ")
    assert "'flowfleet_version'" in err and "Traceback" not in err


@pytest.mark.parametrize("command", ["metrics", "plot"])
def test_a_text_file_is_not_a_result(tmp_path, command):
    path = tmp_path / "notes.nc"
    path.write_text("just text\n")
    rc, _, err = call(command, path)
    assert rc == 2 and "is not a flowfleet result" in err


@pytest.mark.parametrize("command", ["metrics", "plot"])
def test_missing_time_phase_is_named(saved, tmp_path, command):
    path = without(saved["fig3.2"], tmp_path, variables=["psi"])
    rc, _, err = call(command, path, *(["--out", tmp_path / "figs"] if command == "plot"
                                       else []))
    assert rc == 2
    assert f"{path} lacks the variable 'psi' needed by splay_error of the time phases" in err
    assert not (tmp_path / "figs").exists() or not any((tmp_path / "figs").iterdir())


def test_missing_variable_of_the_metrics_only(saved, tmp_path):
    path = without(saved["fig3.2"], tmp_path, variables=["peak_turn_rate"])
    rc, _, err = call("metrics", path)
    assert rc == 2 and "'peak_turn_rate' needed by max_turn_rate" in err
    rc, out, err = call("plot", path, "--out", tmp_path / "figs", "--quiet")
    assert rc == 0, err  # the figures do not use it
    assert "wrote" in out


@pytest.mark.parametrize(("variables", "attrs", "name"), [
    (["z1_x"], [], "'z1_x' needed by the estimator errors"),
    (["lyapunov_S_tilde_hat"], [], "'lyapunov_S_tilde_hat' needed by the Lyapunov function"),
    ([], ["metrics_offset_tolerance"], "attribute 'metrics_offset_tolerance'"),
    (["speed", "u"], [], "(and 1 more)"),
])
def test_missing_observer_variables_are_named(saved, tmp_path, variables, attrs, name):
    path = without(saved["fig4.1"], tmp_path, variables=variables, attrs=attrs)
    rc, _, err = call("metrics", path)
    assert rc == 2 and name in err


def test_python_api_refuses_too(saved):
    ds = load_dataset(saved["fig3.2"]).drop_vars("psi")
    with pytest.raises(ConfigError) as info:
        compute_metrics(ds)
    assert info.value.field == "result" and "'psi'" in str(info.value)
    with pytest.raises(ConfigError, match="'psi'"):
        scenario_figures(ds, "unused")
    with pytest.raises(ConfigError, match="not an xarray Dataset"):
        check_result([1, 2], "metrics")


def test_intact_results_pass_and_print_the_same_metrics(saved):
    for path in saved.values():
        ds = load_dataset(path)
        assert missing_requirements(ds, "metrics") == []
        assert missing_requirements(ds, "figures") == []
        rc, out, _ = call("metrics", path)
        assert rc == 0 and '"converged"' in out


def test_later_chapters_register_their_own_requirements(saved):
    req = Requirement("target tracking error (ch. 6)", variables=("target_x",),
                      applies=lambda a: a.get("law") == "timesplay")
    register_requirement(req)
    try:
        rc, _, err = call("metrics", saved["fig3.2"])
        assert rc == 2 and "'target_x' needed by target tracking error (ch. 6)" in err
        assert call("metrics", saved["fig4.1"])[0] == 0  # does not apply to that law
    finally:
        REQUIREMENTS.remove(req)
    assert call("metrics", saved["fig3.2"])[0] == 0
