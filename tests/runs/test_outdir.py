"""Safe output folders: checked before simulating, locked, staged, cleaned after a kill."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

import flowfleet.runs.scenario
import flowfleet.runs.single
from flowfleet.runs.outdir import LOCK_NAME, OutputFolder
from tests.helpers.scenarios import call, spawn, toml_text, wait_for_lock


def small(tmp_path: Path, t_final: str = "100.0") -> Path:
    """fig3.2 with 3 vehicles on the NumPy path: a long t_final is a run that lasts
    (the compiled loop would finish 20 000 s before a second run starts)."""
    path = tmp_path / "small.toml"
    path.write_text(toml_text("fig3.2", n_vehicles="3", t_final=t_final,
                              method='"rk4"\npath = "numpy"'))
    return path


def listing(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()} if folder.exists() else set()


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail if anything is simulated: the refusal must come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("simulated before the output folder was checked")

    monkeypatch.setattr(flowfleet.runs.single, "simulate", refuse)


# --------------------------------------------------------------------------- checks first


def test_unwritable_out_is_refused_before_simulating(tmp_path, no_simulation):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    rc, out, err = call("run", small(tmp_path), "--out", blocker / "sub", "--quiet")
    assert rc == 2 and out == ""
    assert err.startswith("flowfleet: error: --out: cannot create the output folder")
    assert "Traceback" not in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out_is_refused_before_simulating(tmp_path, no_simulation):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o500)
    try:
        rc, _, err = call("run", small(tmp_path), "--out", out, "--quiet")
    finally:
        out.chmod(0o700)
    assert rc == 2 and "not writable" in err


def test_folder_holding_a_result_is_refused_before_simulating(tmp_path, no_simulation):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    rc, _, err = call("run", small(tmp_path), "--out", out, "--quiet")
    assert rc == 2 and "already holds a result" in err


def test_locked_folder_is_refused_with_the_holder_pid(tmp_path, no_simulation):
    out = tmp_path / "out"
    with OutputFolder(out) as held:
        assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
        rc, stdout, err = call("run", small(tmp_path), "--out", out, "--quiet")
        assert rc == 2 and stdout == ""
        assert f"{out} is in use by another flowfleet run (pid {os.getpid()}" in err
        assert held.staging is not None and held.staging.is_dir()
    # released: lock file and staging folder are gone, the folder it created too
    assert not out.exists()


def test_a_failed_run_leaves_the_folder_as_it_found_it(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    bad = tmp_path / "bad.toml"
    bad.write_text(toml_text("fig4.1", K2="1000.0", t_final="20.0"))
    rc, _, _ = call("run", bad, "--out", out, "--quiet")
    assert rc == 4
    assert listing(out) == {"notes.txt"}


def test_stale_staging_and_lock_of_a_killed_run_are_cleaned(tmp_path):
    out = tmp_path / "out"
    (out / ".partial-deadbeef").mkdir(parents=True)
    (out / ".partial-deadbeef" / "metrics.json").write_text("{half")
    (out / ".partial-x.nc").write_text("half a file")
    (out / LOCK_NAME).write_text("999999\n")  # its process is gone: the lock is free
    rc, stdout, err = call("run", small(tmp_path), "--out", out, "--quiet", "--no-figures")
    assert rc == 0, err
    assert listing(out) == {"result.nc", "metrics.json"}
    assert f"wrote {out / 'result.nc'}" in stdout


# --------------------------------------------------------------------------- processes


@pytest.mark.slow
def test_two_concurrent_runs_into_one_folder(tmp_path):
    scenario = small(tmp_path, t_final="20000.0")
    out = tmp_path / "out"
    first = spawn("run", scenario, "--out", out, "--quiet", "--no-figures")
    try:
        pid = wait_for_lock(out, first)
        second = spawn("run", scenario, "--out", out, "--quiet", "--no-figures")
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2, err
        assert f"{out} is in use by another flowfleet run (pid {pid}" in err
        assert "Traceback" not in err
    finally:
        first.terminate()
        first.communicate(timeout=120)
    assert first.returncode == 130


@pytest.mark.slow
def test_sigterm_cleans_up_like_ctrl_c_and_a_kill_is_cleaned_by_the_next_run(tmp_path):
    scenario = small(tmp_path, t_final="20000.0")
    out = tmp_path / "out"
    for sig, words in ((signal.SIGTERM, "terminated (SIGTERM)"), (signal.SIGINT, "interrupted")):
        proc = spawn("run", scenario, "--out", out, "--quiet", "--no-figures")
        try:
            wait_for_lock(out, proc)
            proc.send_signal(sig)
            stdout, err = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        assert proc.returncode == 130
        assert err == f"flowfleet: {words}; nothing was published\n"
        assert "wrote" not in stdout
        assert not out.exists()  # staging, lock and the folder it created are gone
    # SIGKILL: no cleanup at all; the next run into the folder removes the leftovers
    proc = spawn("run", scenario, "--out", out, "--quiet", "--no-figures")
    try:
        wait_for_lock(out, proc)
        proc.kill()
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    left = listing(out)
    assert LOCK_NAME in left and any(n.startswith(".partial-") for n in left)
    rc, _, err = call("run", small(tmp_path), "--out", out, "--quiet", "--no-figures")
    assert rc == 0, err
    assert listing(out) == {"result.nc", "metrics.json"}
