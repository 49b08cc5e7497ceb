"""`uavrelay view FILE.tlog`: a tlog that uavrelay did not write, converted to a Rerun recording.

The log is encoded with pymavlink's own MAVLink 2 encoder (``pymavlink.dialects.v20.common``, as
a PX4 vehicle and its ground station would send it; not uavrelay's telemetry encoder): a vehicle
(system 1) on the ground at home for 2 s, then a circle of radius 200 m at 20 m/s and 80 m above
home, at 10 Hz (ATTITUDE, VFR_HUD, GLOBAL_POSITION_INT) and 5 Hz (BATTERY_STATUS), after a
mission upload from the ground station (system 255): MISSION_COUNT and MISSION_ITEM_INT with
PX4's NaN "unchanged" yaw. Read back with mavlink_bridge.recording.read_column.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav2

from mavlink_bridge.geodesy import deg_to_e7, enu_to_latlon
from mavlink_bridge.recording import SIM_TIME, read_column, read_recording
from mavlink_bridge.tlog_reader import TlogError
from mavlink_bridge.tlog_recording import tlog_recording_path, write_tlog_recording
from planner.scenario import Home
from tlog_builder import TlogBuilder

HOME = Home(47.3977420, 8.5455940, 488.0)
R_M, V_MPS, ALT_M, PITCH_RAD = 200.0, 20.0, 80.0, 0.05
GROUND_S, FLY_S, RATE_HZ = 2.0, 30.0, 10.0
VOLTAGE_V, CURRENT_A = 16.2, 12.5
MISSION_ENU = [(0.0, 0.0, 0.0), (200.0, 0.0, 80.0), (0.0, 200.0, 80.0), (-200.0, 0.0, 80.0)]


def truth(t_s: np.ndarray) -> dict[str, np.ndarray]:
    """The flight at ``t_s`` [s]: east, north, up [m], roll, pitch, yaw [rad], speed [m/s]."""
    fly = np.clip(t_s - GROUND_S, 0.0, None)
    airborne = t_s >= GROUND_S
    w = V_MPS / R_M
    ang = w * fly                                             # counter-clockwise from east
    east = np.where(airborne, R_M * np.cos(ang) - R_M, 0.0)   # starts at home, circle centre at (-R, 0)
    north = np.where(airborne, R_M * np.sin(ang), 0.0)
    up = np.where(airborne, ALT_M, 0.0)
    heading = np.pi / 2 - (ang + np.pi / 2)                   # velocity direction, clockwise from north
    roll = np.where(airborne, -np.arctan(V_MPS * w / 9.81), 0.0)
    return {"east": east, "north": north, "up": up, "roll": roll, "pitch": np.where(airborne, PITCH_RAD, 0.0),
            "yaw": np.where(airborne, np.arctan2(np.sin(heading), np.cos(heading)), 0.0),
            "v": np.where(airborne, V_MPS, 0.0), "vn": np.where(airborne, V_MPS * np.cos(ang), 0.0),
            "ve": np.where(airborne, -V_MPS * np.sin(ang), 0.0)}


def write_px4_tlog(path: Path) -> None:
    vehicle = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    log = TlogBuilder(1_760_000_000_000_000, vehicle)
    put = log.put

    put(0.0, mav2.MAVLink_mission_count_message(1, 1, len(MISSION_ENU), 0), gcs)
    for seq, (e, n, u) in enumerate(MISSION_ENU):
        lat, lon = enu_to_latlon(e, n, u, HOME)
        cmd = mav2.MAV_CMD_NAV_TAKEOFF if seq == 0 else mav2.MAV_CMD_NAV_WAYPOINT
        put(0.01 * (seq + 1), mav2.MAVLink_mission_item_int_message(
            1, 1, seq, mav2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, 0.0, 10.0, 0.0, float("nan"),
            deg_to_e7(lat), deg_to_e7(lon), u, 0), gcs)
    t_all = np.arange(0.1, GROUND_S + FLY_S, 1.0 / RATE_HZ)
    tr = truth(t_all)
    for k, t in enumerate(t_all):
        boot = int(t * 1000)
        if k % 10 == 0:
            put(t, mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_PX4, 0, 0, mav2.MAV_STATE_ACTIVE, 3))
        put(t, mav2.MAVLink_vfr_hud_message(tr["v"][k], tr["v"][k], 0, 60, HOME.alt_m + tr["up"][k], 0.0))
        put(t, mav2.MAVLink_attitude_message(boot, tr["roll"][k], tr["pitch"][k], tr["yaw"][k], 0.0, 0.0, 0.0))
        lat, lon = enu_to_latlon(tr["east"][k], tr["north"][k], tr["up"][k], HOME)
        put(t, mav2.MAVLink_global_position_int_message(
            boot, deg_to_e7(lat), deg_to_e7(lon), int(round((HOME.alt_m + tr["up"][k]) * 1000)), int(round(tr["up"][k] * 1000)),
            int(round(tr["vn"][k] * 100)), int(round(tr["ve"][k] * 100)), 0, 0))
        if k % 2 == 0:
            cells = [int(VOLTAGE_V * 1000 / 4)] * 4 + [65535] * 6
            put(t, mav2.MAVLink_battery_status_message(0, 0, 0, 2500, cells, int(CURRENT_A * 100), -1, -1, 80))
    log.write(path)


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    tlog = tmp_path_factory.mktemp("px4") / "px4_flight.tlog"
    write_px4_tlog(tlog)
    return tlog, write_tlog_recording(tlog)


def test_conversion_writes_the_rrd_next_to_the_tlog(converted):
    tlog, rrd = converted
    assert rrd == tlog.with_suffix(".rrd") == tlog_recording_path(tlog) and rrd.is_file()
    assert not list(tlog.parent.glob(".*.tmp"))
    c = read_recording(rrd)
    assert c.has_blueprint and {k for k, _, _ in c.views} >= {"3D", "2D", "TimeSeries"}
    from mavlink_bridge.viewer import rerun_executable   # the bundled viewer's own loader accepts it

    res = subprocess.run([str(rerun_executable()), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "verified without error" in (res.stdout + res.stderr), res.stdout + res.stderr


def test_track_attitude_airspeed_battery_and_mission_read_back(converted):
    _, rrd = converted
    t_all = np.arange(0.1, GROUND_S + FLY_S, 1.0 / RATE_HZ)
    tr = truth(t_all)
    # Track: east, north, up of the first fix (home); 1e-7 deg is 1.1 cm, positions float32.
    _, path = read_column(rrd, "/world/flights/tlog/path", "LineStrips3D:strips")
    assert path.shape == (len(t_all), 3)
    np.testing.assert_allclose(path[:, 0], tr["east"], atol=0.03)
    np.testing.assert_allclose(path[:, 1], tr["north"], atol=0.03)
    np.testing.assert_allclose(path[:, 2], tr["up"], atol=1e-3)
    # Attitude [deg], on sim_time from the first sample.
    for sub in ("roll", "pitch", "yaw"):
        t, vals = read_column(rrd, f"/attitude/flights/tlog/{sub}", "Scalars:scalars", SIM_TIME)
        np.testing.assert_allclose(t, t_all - t_all[0], atol=1e-6)
        np.testing.assert_allclose(vals, np.degrees(tr[sub]), atol=1e-4)   # ATTITUDE's fields are float32
    _, quat = read_column(rrd, "/world/flights/tlog/uav", "Transform3D:quaternion")
    assert quat.shape == (len(t_all), 4)
    # Airspeed, groundspeed [m/s].
    _, v = read_column(rrd, "/speed/flights/tlog/airspeed", "Scalars:scalars", SIM_TIME)
    np.testing.assert_allclose(v, tr["v"], atol=1e-5)
    _, gs = read_column(rrd, "/speed/flights/tlog/groundspeed", "Scalars:scalars", SIM_TIME)
    np.testing.assert_allclose(gs, tr["v"], atol=0.01)
    # Battery: four cells of 4.05 V at 5 Hz, 12.5 A, and V I [W].
    t, volt = read_column(rrd, "/battery/tlog/voltage", "Scalars:scalars", SIM_TIME)
    assert len(volt) == len(t_all[::2])
    np.testing.assert_allclose(volt, 4 * int(VOLTAGE_V * 1000 / 4) / 1000.0)
    _, amp = read_column(rrd, "/battery/tlog/current", "Scalars:scalars", SIM_TIME)
    np.testing.assert_allclose(amp, CURRENT_A)
    _, watt = read_column(rrd, "/power/flights/tlog/electrical", "Scalars:scalars", SIM_TIME)
    np.testing.assert_allclose(watt, volt * amp)
    # Mission: every item, in the same frame as the track, labelled seq: command.
    _, pts = read_column(rrd, "/world/mission/items", "Points3D:positions")
    np.testing.assert_allclose(pts, np.array(MISSION_ENU), atol=0.03)
    _, labels = read_column(rrd, "/world/mission/items", "Points3D:labels")
    assert list(labels) == ["0: NAV_TAKEOFF", "1: NAV_WAYPOINT", "2: NAV_WAYPOINT", "3: NAV_WAYPOINT"]


def test_cli_converts_then_asks_for_a_display(converted, tmp_path, monkeypatch, capsys):
    """The CLI path without a viewer: no display, so it converts, then refuses in one line (exit 2)."""
    from uavrelay.cli import main

    tlog = tmp_path / "copy.tlog"
    tlog.write_bytes(converted[0].read_bytes())
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(tlog)]) == 2
    err = capsys.readouterr().err
    assert f"wrote {tlog.with_suffix('.rrd')}" in err and "use --web" in err and "Traceback" not in err
    assert read_recording(tlog.with_suffix(".rrd")).under("/world/mission")


def test_corrupt_tlog_is_one_line_and_exit_2(tmp_path, capsys):
    from uavrelay.cli import main

    bad = tmp_path / "corrupt.tlog"
    bad.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(TlogError):
        write_tlog_recording(bad)
    assert main(["view", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "corrupt.tlog" in err and "Traceback" not in err
    assert not bad.with_suffix(".rrd").exists()
