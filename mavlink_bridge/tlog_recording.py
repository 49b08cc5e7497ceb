"""Any MAVLink telemetry log (uavrelay's, ArduPilot's, PX4's ``.tlog``) as a Rerun recording
(``uavrelay view FILE.tlog``).

:func:`write_tlog_recording` reads the log with :func:`mavlink_bridge.tlog_reader.read_tlog` and
writes, with the entity paths and helpers of :mod:`mavlink_bridge.recording` (the flight is
named ``tlog``; world frame east, north, up [m] of the first position fix, its home being that
fix's latitude, longitude and ``alt - relative_alt``; the ``sim_time`` timeline in seconds from
the log's first kept sample):

=====================================  ==========================================================
``/world/flights/tlog/path``           the track (GLOBAL_POSITION_INT, up = ``relative_alt``),
                                       ``/map/flights/tlog`` the same in the 2D map
``/world/flights/tlog/uav``            the pose: position at each ATTITUDE sample, attitude from
                                       its roll, pitch, yaw (recording.body_attitude_enu)
``/attitude/flights/tlog/{roll,pitch,yaw}``  the attitude [deg]; ``/bank/flights/tlog`` the roll
``/speed/flights/tlog/airspeed``       VFR_HUD airspeed [m/s] (and ``groundspeed``, the horizontal
                                       GLOBAL_POSITION_INT speed)
``/battery/tlog/{voltage,current}``    battery voltage [V], current [A]; ``/power/flights/tlog/
                                       electrical`` their product ``V I`` [W]
``/world/mission``, ``/map/mission``   the mission's positioned items as a line strip, each item
                                       a point labelled ``seq: command`` (altitude above home:
                                       ``z`` in a relative frame, ``z - home alt`` in an AMSL one)
=====================================  ==========================================================

The ``.rrd`` is written next to the tlog (``FILE.rrd``), or into a temporary directory when that
directory is not writable (:func:`tlog_recording_path`), atomically (planner.files.atomic_path).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from planner.files import atomic_path
from planner.scenario import Home

from .geodesy import latlon_to_enu
from .mission_items import MavCmd, MavFrame
from .recording import (APPLICATION_ID, SIM_TIME, _color, _log_pose, _map_xy, _rr, _series, body_attitude_enu)
from .tlog_reader import TimeSeries, TlogError, TlogTelemetry, read_tlog

__all__ = ["FLIGHT_NAME", "tlog_recording_path", "write_tlog_recording"]

FLIGHT_NAME = "tlog"
_AMSL_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})


def tlog_recording_path(tlog: str | Path) -> Path:
    """``FILE.rrd`` beside ``FILE.tlog`` when its directory is writable, else in the temporary directory."""
    p = Path(tlog)
    if os.access(p.parent if str(p.parent) else ".", os.W_OK):
        return p.with_suffix(".rrd")
    return Path(tempfile.gettempdir()) / "uavrelay-view" / (p.stem + ".rrd")


def _home(tel: TlogTelemetry) -> Home | None:
    """The first position fix as the origin, else the first positioned mission item, else None."""
    if tel.lat_deg is not None and len(tel.lat_deg):
        return Home(float(tel.lat_deg.values[0]), float(tel.lon_deg.values[0]),
                    float(tel.amsl_alt_m.values[0] - tel.rel_alt_m.values[0]))
    for it in tel.mission:
        if it.latitude_e7 or it.longitude_e7:
            return Home(it.latitude_deg, it.longitude_deg, it.altitude_m if it.frame in _AMSL_FRAMES else 0.0)
    return None


def _command_name(command: int) -> str:
    try:
        return MavCmd(command).name
    except ValueError:
        return f"MAV_CMD {command}"


def _blueprint(has_battery: bool) -> Any:
    import rerun.blueprint as rrb

    def pane(origin: str, name: str) -> Any:
        return rrb.TimeSeriesView(origin=origin, name=name, plot_legend=rrb.PlotLegend(corner="RightBottom", visible=True))

    panes = [pane("/speed/flights", "air- and groundspeed [m/s]"), pane("/attitude/flights", "attitude [deg]")]
    if has_battery:
        panes += [pane("/battery", "battery voltage [V] and current [A]"), pane("/power/flights", "electrical power [W]")]
    scene = rrb.Vertical(rrb.Spatial3DView(origin="/world", name="track (east, north, up; m)"),
                         rrb.Spatial2DView(origin="/map", name="map (east right, north up; m)"), row_shares=[3, 2])
    return rrb.Blueprint(rrb.Horizontal(scene, rrb.Vertical(*panes), column_shares=[3, 2]),
                         rrb.TimePanel(timeline=SIM_TIME), collapse_panels=False)


def write_tlog_recording(tlog: str | Path, rrd_path: str | Path | None = None) -> Path:
    """Convert ``tlog`` to a Rerun recording at ``rrd_path`` (default :func:`tlog_recording_path`),
    written atomically; returns its path. Raises :class:`TlogError` for a log that cannot be read
    or holds none of track, attitude, airspeed, battery or mission (module docstring)."""
    tel = read_tlog(tlog)
    present = [s for s in (tel.airspeed_mps, tel.roll_rad, tel.lat_deg, tel.voltage_V) if s is not None and len(s)]
    if not present and not tel.mission:
        raise TlogError(f"telemetry log '{tel.file}': no track, attitude, airspeed, battery or mission to show "
                        f"({tel.frames} messages read, none VFR_HUD-identified vehicle telemetry)")
    t0 = min(float(s.t_s[0]) for s in present) if present else 0.0
    home = _home(tel)
    rr = _rr()
    target = Path(rrd_path) if rrd_path is not None else tlog_recording_path(tlog)
    rec = rr.RecordingStream(APPLICATION_ID, send_properties=False)
    e, color = FLIGHT_NAME, _color(5)
    with atomic_path(target) as tmp:
        rec.save(str(tmp), default_blueprint=_blueprint(tel.voltage_V is not None))
        try:
            rec.send_recording_name(f"tlog {Path(tlog).name}")
            rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            xyz = None
            if home is not None and tel.lat_deg is not None:
                east, north = latlon_to_enu(tel.lat_deg.values, tel.lon_deg.values, tel.rel_alt_m.values, home)
                xyz = np.column_stack([east, north, tel.rel_alt_m.values])
                label = f"flown: {Path(tlog).name}"
                rec.log(f"/world/flights/{e}/path", rr.LineStrips3D([xyz], radii=0.7, colors=[color], labels=[label]), static=True)
                rec.log(f"/map/flights/{e}", rr.LineStrips2D([_map_xy(xyz)], radii=0.7, colors=[color], labels=[label]), static=True)
            if tel.roll_rad is not None and tel.pitch_rad is not None and tel.yaw_rad is not None:
                t = tel.roll_rad.t_s
                for k, (sub, s) in enumerate((("roll", tel.roll_rad), ("pitch", tel.pitch_rad), ("yaw", tel.yaw_rad))):
                    _series(rec, f"/attitude/flights/{e}/{sub}", s.t_s - t0, np.degrees(s.values), sub, _color(k))
                _series(rec, f"/bank/flights/{e}", t - t0, np.degrees(tel.roll_rad.values), "flown roll", color)
                if xyz is not None:
                    pos = np.column_stack([TimeSeries("", tel.lat_deg.t_s, xyz[:, c]).at(t) for c in range(3)])
                    ok = np.all(np.isfinite(pos), axis=1)
                    if np.any(ok):
                        _log_pose(rec, f"/world/flights/{e}/uav", t[ok] - t0, pos[ok], body_attitude_enu(
                            tel.roll_rad.values[ok], tel.pitch_rad.at(t[ok]), tel.yaw_rad.at(t[ok])), color)
            if tel.airspeed_mps is not None:
                _series(rec, f"/speed/flights/{e}/airspeed", tel.airspeed_mps.t_s - t0, tel.airspeed_mps.values, "airspeed", color)
            if tel.vn_mps is not None:
                _series(rec, f"/speed/flights/{e}/groundspeed", tel.vn_mps.t_s - t0, np.hypot(tel.vn_mps.values, tel.ve_mps.values),
                        "groundspeed", _color(6), width=0.8)
            if tel.voltage_V is not None and tel.current_A is not None:
                v, i = tel.voltage_V, tel.current_A
                _series(rec, f"/battery/{e}/voltage", v.t_s - t0, v.values, f"voltage ({v.field})", _color(2))
                _series(rec, f"/battery/{e}/current", i.t_s - t0, i.values, f"current ({i.field})", _color(3))
                _series(rec, f"/power/flights/{e}/electrical", v.t_s - t0, v.values * i.at(v.t_s), "electrical V I", _color(4))
            _log_mission(rec, tel, home)
            rec.flush()
        finally:
            rec.disconnect()
    return target


def _log_mission(rec: Any, tel: TlogTelemetry, home: Home | None) -> None:
    """The positioned mission items as a strip and labelled points (module docstring)."""
    rr = _rr()
    if home is None:
        return
    pts = [(seq, it) for seq, it in enumerate(tel.mission) if it.latitude_e7 or it.longitude_e7]
    if not pts:
        return
    up = np.array([it.altitude_m - home.alt_m if it.frame in _AMSL_FRAMES else it.altitude_m for _, it in pts])
    east, north = latlon_to_enu(np.array([it.latitude_deg for _, it in pts]), np.array([it.longitude_deg for _, it in pts]), up, home)
    xyz = np.column_stack([np.atleast_1d(east), np.atleast_1d(north), up])
    labels = [f"{seq}: {_command_name(it.command)}" for seq, it in pts]
    color = (214, 39, 40)
    rec.log("/world/mission", rr.LineStrips3D([xyz], radii=0.5, colors=[color]), static=True)
    rec.log("/world/mission/items", rr.Points3D(xyz, radii=3.0, colors=[color], labels=labels), static=True)
    rec.log("/map/mission", rr.LineStrips2D([_map_xy(xyz)], radii=0.5, colors=[color]), static=True)
    rec.log("/map/mission/items", rr.Points2D(_map_xy(xyz), radii=3.0, colors=[color], labels=labels), static=True)
