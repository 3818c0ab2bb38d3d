"""GPS tracks of a target: the shipped track, GPX/CSV readers, the local frame, bad inputs."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pymap3d
import pytest

from flowfleet.core.errors import ConfigError
from flowfleet.targets.tracks import (
    BUNDLED_TRACKS,
    bundled_track_path,
    load_track_motion,
    read_csv,
    read_gpx,
    read_track,
    to_local,
)

GPX_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n<gpx version="1.1" creator="test" '
            'xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>\n')
GPX_TAIL = "</trkseg></trk></gpx>\n"


def gpx(tmp_path: Path, points: list[tuple], name: str = "t.gpx") -> Path:
    """A GPX file with track points (lat, lon[, time])."""
    body = ""
    for p in points:
        time = f"<time>{p[2]}</time>" if len(p) > 2 and p[2] else ""
        body += f'<trkpt lat="{p[0]}" lon="{p[1]}">{time}</trkpt>\n'
    path = tmp_path / name
    path.write_text(GPX_HEAD + body + GPX_TAIL)
    return path


def stamps(n: int, step: int = 5) -> list[str]:
    return [f"2021-05-01T10:{(i * step) // 60:02d}:{(i * step) % 60:02d}Z" for i in range(n)]


# --------------------------------------------------------------------------- shipped track


def test_shipped_track_parses_and_converts():
    path = bundled_track_path("visnjan")
    assert path.name == BUNDLED_TRACKS["visnjan"] and path.is_file()
    g = read_gpx(path)
    assert g.time.size == 104 and g.time[-1] == 514.0 and g.timed
    assert g.start.startswith("2020-12-18T06:15:50")
    assert np.all(np.diff(g.time) >= 1.0) and np.diff(g.time).max() == 49.0
    local = to_local(g)
    assert local.dropped == [] and local.east[0] == 0.0 and local.north[0] == 0.0
    # the local East-North frame about the first fix goes back to the same lat/lon
    lat, lon, _ = pymap3d.enu2geodetic(local.east, local.north, 0.0 * local.east,
                                       g.latitude[0], g.longitude[0], 0.0)
    h = g.elevation - g.elevation[0]  # the fixes' heights were used for the conversion
    assert np.max(np.abs(h)) < 60
    np.testing.assert_allclose(lat, g.latitude, atol=2e-7)
    np.testing.assert_allclose(lon, g.longitude, atol=2e-7)
    assert local.speeds().max() == pytest.approx(26.011, abs=1e-3)  # m/s, 94 km/h
    motion, _ = load_track_motion("visnjan", 35.0)
    assert motion.peak_speed() == pytest.approx(26.011 / 35.0, abs=1e-4)
    assert motion.peak_speed_time() == 129.0


def test_shipped_track_has_its_licence():
    root = resources.files("flowfleet") / "data" / "tracks"
    notice = (root / "NOTICE").read_text()
    assert "Apache License, Version 2.0" in notice and "Tomo Krajina" in notice
    assert "gpxpy 1.6.2" in notice
    assert "Apache License" in (root / "LICENSE-gpxpy.txt").read_text()
    assert "Tomo Krajina" in (root / "NOTICE-gpxpy.txt").read_text()


# --------------------------------------------------------------------------- readers


def test_gpx_and_csv_readers_agree(tmp_path):
    pts = [(45.27 + 1e-4 * i, 13.71 + 2e-4 * i, s) for i, s in enumerate(stamps(6))]
    a = read_gpx(gpx(tmp_path, pts))
    csv = tmp_path / "t.csv"
    csv.write_text("Latitude,Longitude,Time\n" + "".join(f"{p[0]},{p[1]},{p[2]}\n" for p in pts))
    b = read_csv(csv)
    np.testing.assert_allclose(a.time, b.time)
    np.testing.assert_allclose(a.latitude, b.latitude)
    assert a.time.tolist() == [0.0, 5.0, 10.0, 15.0, 20.0, 25.0]
    secs = tmp_path / "s.csv"  # times as seconds and an elevation column
    secs.write_text("t,lat,lng,alt\n" + "".join(f"{3 * i + 100},{p[0]},{p[1]},{200 + i}\n"
                                                for i, p in enumerate(pts)))
    c = read_track(secs)
    assert c.time.tolist() == [0.0, 3.0, 6.0, 9.0, 12.0, 15.0] and c.elevation[2] == 202.0


def test_untimed_track_needs_a_fix_rate(tmp_path):
    pts = [(45.0 + 1e-4 * i, 13.0) for i in range(4)]
    path = gpx(tmp_path, pts)
    with pytest.raises(ConfigError, match="no timestamps.*fix_rate") as info:
        read_gpx(path)
    assert info.value.field == "path"  # the reader's parameter; [target] says target.track
    g = read_gpx(path, fix_rate=2.0)
    assert g.time.tolist() == [0.0, 0.5, 1.0, 1.5] and not g.timed
    timed = gpx(tmp_path, [(45.0, 13.0, s) for s in stamps(3)], "timed.gpx")
    with pytest.raises(ConfigError) as info:
        read_gpx(timed, fix_rate=1.0)
    assert info.value.field == "fix_rate"
    with pytest.raises(ConfigError, match="rate > 0"):
        read_gpx(path, fix_rate=0.0)


def test_outliers_are_dropped_by_the_speed_bound(tmp_path):
    pts = [(45.0 + 1e-4 * i, 13.0, s) for i, s in enumerate(stamps(8))]  # 11 m per 5 s
    pts[4] = (45.05, 13.0, pts[4][2])  # a 5.5 km jump
    local = to_local(read_gpx(gpx(tmp_path, pts)), max_speed=70.0)
    assert local.dropped == [4]
    assert local.speeds().max() < 5.0
    with pytest.raises(ConfigError, match="max_speed = 0.001"):
        to_local(read_gpx(gpx(tmp_path, pts)), max_speed=0.001)
    with pytest.raises(ConfigError) as info:
        to_local(read_gpx(gpx(tmp_path, pts)), max_speed=-1.0)
    assert info.value.field == "max_speed"


BAD_GPX = {
    "no fixes": ([], "no track points"),
    "one fix": ([(45.0, 13.0, "2021-05-01T10:00:00Z")], "single fix"),
    "non-increasing times": ([(45.0, 13.0, "2021-05-01T10:00:05Z"),
                              (45.001, 13.0, "2021-05-01T10:00:05Z")], "increase strictly"),
    "backwards in time": ([(45.0, 13.0, "2021-05-01T10:00:05Z"),
                           (45.001, 13.0, "2021-05-01T10:00:01Z")], "increase strictly"),
    "latitude out of range": ([(45.0, 13.0, "2021-05-01T10:00:00Z"),
                               (95.0, 13.0, "2021-05-01T10:00:05Z")], "latitude 95.0"),
    "longitude out of range": ([(45.0, 13.0, "2021-05-01T10:00:00Z"),
                                (45.0, -181.0, "2021-05-01T10:00:05Z")], "longitude -181.0"),
    "mixed timestamps": ([(45.0, 13.0, "2021-05-01T10:00:00Z"), (45.0, 13.001, "")],
                         "fix 1 has no timestamp"),
}


@pytest.mark.parametrize("case", sorted(BAD_GPX))
def test_bad_gpx_tracks_are_refused(tmp_path, case):
    points, message = BAD_GPX[case]
    with pytest.raises(ConfigError, match=message) as info:
        read_gpx(gpx(tmp_path, points))
    assert info.value.field == "path"


def test_bad_files_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="no such track file"):
        read_track(tmp_path / "missing.gpx")
    with pytest.raises(ConfigError, match="not a file"):
        read_gpx(tmp_path)
    (tmp_path / "x.gpx").write_text("this is not xml")
    with pytest.raises(ConfigError, match="not a valid GPX file"):
        read_track(tmp_path / "x.gpx")
    (tmp_path / "b.gpx").write_bytes(b"\xff\xfe\x00\x81binary")
    with pytest.raises(ConfigError, match="not a UTF-8 text file"):
        read_track(tmp_path / "b.gpx")
    (tmp_path / "t.kml").write_text("<kml/>")
    with pytest.raises(ConfigError, match=r"\.gpx or \.csv"):
        read_track(tmp_path / "t.kml")
    with pytest.raises(ConfigError, match="unknown bundled track"):
        bundled_track_path("nowhere")
    wpt = tmp_path / "w.gpx"
    wpt.write_text(GPX_HEAD.replace("<trk><trkseg>\n", "") + '<wpt lat="1" lon="2"/></gpx>')
    with pytest.raises(ConfigError, match="no track points.*1 waypoint"):
        read_gpx(wpt)


def test_bad_csv_tracks_are_refused(tmp_path):
    path = tmp_path / "t.csv"
    for text, message in [
        ("", "is empty"),
        ("time,lon\n0,13\n1,13\n", "no lat column"),
        ("lat,lon,time\n45,13,0\nx,13,1\n", "row 3: latitude/longitude must be numbers"),
        ("lat,lon,time\n45,13,0\n45.1,13,yesterday\n", "row 3: time 'yesterday'"),
        ("lat,lon,time\n45,13,0\n45.1,13,0\n", "increase strictly"),
        ("lat,lon\n45,13\n45.1,13\n", "no timestamps"),
        ("lat,lon,time\n-91,13,0\n45.1,13,1\n", "latitude -91.0"),
    ]:
        path.write_text(text)
        with pytest.raises(ConfigError, match=message):
            read_csv(path)


# --------------------------------------------------------------------------- [target] builder

SCENARIO = {"scenario": {"name": "track"}, "fleet": {"n_vehicles": 3},
            "control": {"law": "prescribed_center", "omega0": 0.1, "gain": 0.1,
                        "center": [0.0, 0.0], "informed": "all"},
            "simulation": {"t_final": 10.0, "dt": 0.1}}


def track_scenario(track: Path | str, **keys):
    from flowfleet.config import parse_scenario

    return parse_scenario({**SCENARIO, "target": {"kind": "track", "track": str(track),
                                                  "vehicle_speed": 35.0, **keys}})


def test_the_builder_reports_the_readers_refusals_under_the_toml_keys(tmp_path):
    """The reader names its parameter (path, fix_rate, max_speed, velocity); the scenario's
    message names the key of [target], with the same text."""
    untimed = gpx(tmp_path, [(45.0 + 1e-4 * i, 13.0) for i in range(4)], "u.gpx")
    timed = gpx(tmp_path, [(45.0 + 1e-4 * i, 13.0, s) for i, s in enumerate(stamps(3))], "t.gpx")
    for keys, field, domain in [
        ({"track": untimed}, "target.track", "path"),
        ({"track": timed, "fix_rate": 1.0}, "target.fix_rate", "fix_rate"),
        ({"track": timed, "max_speed": 0.001}, "target.track", "track"),
        ({"track": timed, "velocity": "smoothed"}, "target.velocity", "velocity"),
        ({"track": tmp_path / "nowhere.gpx"}, "target.track", "path"),
    ]:
        with pytest.raises(ConfigError) as domain_error:
            load_track_motion(keys["track"], 35.0, velocity=keys.get("velocity", "piecewise"),
                              max_speed=keys.get("max_speed", 70.0),
                              fix_rate=keys.get("fix_rate"))
        assert domain_error.value.field == ("path" if domain == "track" else domain)
        with pytest.raises(ConfigError) as scenario_error:
            track_scenario(**keys)
        assert scenario_error.value.field == field
        assert str(scenario_error.value) == f"{field}: {domain_error.value.message}"


def test_relabelled_keeps_the_class_and_message_and_passes_other_fields():
    from flowfleet.config.targets import relabelled
    from flowfleet.core.errors import FeasibilityError

    with pytest.raises(FeasibilityError) as info:
        with relabelled({"omega0": "control.omega0"}):
            raise FeasibilityError("omega0", "breaks (3.38)")
    assert str(info.value) == "control.omega0: breaks (3.38)"
    with pytest.raises(ConfigError) as info:
        with relabelled({"omega0": "control.omega0"}):
            raise ConfigError("gain", "must be > 0")
    assert info.value.field == "gain"


def test_the_track_cache_is_immutable_and_follows_the_file(tmp_path):
    from flowfleet.config.targets import clear_track_cache, local_track, motion_from_config

    clear_track_cache()
    path = gpx(tmp_path, [(45.0 + 1e-4 * i, 13.0, s) for i, s in enumerate(stamps(6))])
    cfg = track_scenario(path)
    local = local_track(cfg.target)
    assert local is local_track(cfg.target)  # read once, shared ...
    with pytest.raises(ValueError, match="read-only"):
        local.east[1] = 0.0  # ... and immutable
    with pytest.raises(ValueError, match="read-only"):
        local.gps.latitude[0] = 0.0
    a, _ = motion_from_config(cfg.target, cfg.fleet.speed)
    b, _ = motion_from_config(cfg.target, cfg.fleet.speed)
    assert a is not b and a.positions is not b.positions  # each caller has its own motion
    a.positions[1] = 99.0
    assert b.positions[1] != 99.0 and motion_from_config(cfg.target)[0].positions[1] != 99.0
    # an edited file is read again; a scenario recording the old SHA-256 refuses it
    gpx(tmp_path, [(45.0 + 2e-4 * i, 13.0, s) for i, s in enumerate(stamps(6))])
    edited = track_scenario(path)
    assert edited.target.sha256 != cfg.target.sha256
    assert local_track(edited.target).north[1] == pytest.approx(2 * local.north[1], rel=1e-3)
    with pytest.raises(ConfigError, match="SHA-256 is .*not the recorded") as info:
        local_track(cfg.target)
    assert info.value.field == "target.sha256"
    clear_track_cache()
