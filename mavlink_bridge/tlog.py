"""Telemetry logs (``.tlog``): the simulated flight as timestamped MAVLink 2 frames.

Format (as QGroundControl and MAVProxy write it): for every message an 8-byte big-endian
unsigned count of microseconds since the Unix epoch, then the packed MAVLink frame. The time
stamps are simulated: ``start_unix_s + t_s`` of the flight log, not the wall clock at writing.
pymavlink's ``mavutil.mavlink_connection(path)`` reads the result (its own ``setup_logfile``
records nothing on UDP links, so the frames are written here).

Streams follow :data:`mavlink_bridge.telemetry.STREAMS` (position, attitude and VFR_HUD at
10 Hz, GPS 5 Hz, SYS_STATUS and BATTERY_STATUS 2 Hz, MISSION_CURRENT 1 Hz) plus HEARTBEAT at
1 Hz and HOME_POSITION at the start, all from :class:`~mavlink_bridge.telemetry.TelemetryEncoder`
(the same messages the live simulated vehicle sends).

After HOME_POSITION (at t = 0) the log carries what a ground station's own tlog holds after an
upload and a parameter download, so pymavlink's ``mavmission.py`` and MAVExplorer extract them:
the mission as MISSION_COUNT then one MISSION_ITEM_INT per item (wire order, as the vehicle
would upload it: ArduPilot's home at 0), the parameters (``params``: the run's ``mission.param``
values) as PARAM_VALUE with their index and count, and STATUSTEXT lines: "Mission: started" at
t = 0, "Reached waypoint #k" when the flight's progress (telemetry.mission_progress) moves past
item k, and "Mission complete" at the end when the last navigation item was reached (a looped
mission never completes).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Sequence

import numpy as np

from planner.files import atomic_write_bytes
from planner.scenario import Home

from .link import mavlink2
from .mission_items import MavCmd, Mission, home_for, mission_waypoints_enu
from .mission_protocol import item_to_message
from .telemetry import STREAMS, BatteryModel, TelemetryEncoder, load_flight, mission_progress

__all__ = ["write_tlog", "tlog_bytes", "DEFAULT_START_UNIX_S"]

DEFAULT_START_UNIX_S = 1_767_225_600.0
"""2026-01-01T00:00:00Z: the simulated take-off time (fixed, so a tlog is reproducible)."""


def tlog_bytes(flight, *, home: Home | None = None, mission: Mission | None = None,
               start_unix_s: float = DEFAULT_START_UNIX_S, streams: dict[str, float] | None = None,
               battery: BatteryModel = BatteryModel(), system_id: int = 1, component_id: int = 1,
               params: Sequence[tuple[str, float, int]] = ()) -> tuple[bytes, int]:
    """The tlog content for ``flight`` (a FlightLog, Parquet path or pyarrow Table) and its
    message count. ``streams`` maps message names to intervals [s] (default STREAMS);
    ``params``: (name, value, MAV_PARAM_TYPE) recorded as PARAM_VALUE (module docstring)."""
    track = load_flight(flight)
    enc = TelemetryEncoder(track, home_for(mission, home), mission=mission, battery=battery)
    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    streams = dict(STREAMS if streams is None else streams)
    streams["HEARTBEAT"] = 1.0
    t_rel = track.t_s - track.t_s[0]
    end = float(t_rel[-1])
    events: list[tuple[float, int, str]] = []
    for order, (name, interval) in enumerate(sorted(streams.items())):
        if interval <= 0:
            continue
        for t in np.arange(0.0, end + 1e-9, interval):
            events.append((float(t), order, name))
    events.sort()
    out = bytearray()
    pack_ts = struct.Struct(">Q").pack
    start_us = int(round(start_unix_s * 1e6))

    def put(t: float, msg) -> None:
        out.extend(pack_ts(start_us + int(round(t * 1e6))))
        out.extend(msg.pack(mav))

    put(0.0, enc.home_position())
    header = _mission_and_params(mission, params, system_id, component_id)
    for msg in header:
        put(0.0, msg)
    texts = _status_texts(track, t_rel, mission, enc)
    events.extend((t, -1, msg) for t, msg in texts)
    events.sort(key=lambda e: (e[0], e[1]))
    for t, _order, name in events:
        if not isinstance(name, str):
            put(t, name)
            continue
        if name == "HEARTBEAT":
            put(t, enc.heartbeat(active=True))
        else:
            put(t, enc.message(name, t, time_boot_ms=int(round(t * 1000))))
    return bytes(out), len(events) + 1 + len(header)


def _mission_and_params(mission: Mission | None, params, system_id: int, component_id: int) -> list:
    """MISSION_COUNT, MISSION_ITEM_INT per item (to the ground station: target 255/190, as the
    vehicle answers a download) and PARAM_VALUE per parameter."""
    out = []
    if mission is not None and mission.items:
        out.append(mavlink2.MAVLink_mission_count_message(255, 190, len(mission.items), mavlink2.MAV_MISSION_TYPE_MISSION))
        out.extend(item_to_message(it, seq, 255, 190) for seq, it in enumerate(mission.items))
    params = list(params)
    for index, (name, value, kind) in enumerate(params):
        out.append(mavlink2.MAVLink_param_value_message(name.encode("ascii"), float(value), int(kind), len(params), index))
    return out


def _status_texts(track, t_rel: np.ndarray, mission: Mission | None, enc: TelemetryEncoder) -> list[tuple[float, object]]:
    """(t [s], STATUSTEXT) for the mission's start, each item reached and its completion."""
    if mission is None or not mission.items:
        return []
    progress = enc._progress if enc._progress is not None else mission_progress(track, mission)
    seqs, *_ = mission_waypoints_enu(mission)
    if not seqs:
        return []

    def text(s: str):
        return mavlink2.MAVLink_statustext_message(mavlink2.MAV_SEVERITY_INFO, s.encode("ascii")[:50], 0, 0)

    out = [(0.0, text(f"Mission: started at item {int(progress[0])}"))]
    changes = np.flatnonzero(progress[1:] != progress[:-1]) + 1
    for i in changes:
        out.append((float(t_rel[i]), text(f"Reached waypoint #{int(progress[i - 1])}")))
    last_nav = seqs[-1]
    loops = mission.items[-1].command == MavCmd.DO_JUMP
    if not loops and int(progress[-1]) == last_nav and _reached_last(track, mission, last_nav):
        out.append((float(t_rel[-1]), text(f"Reached waypoint #{last_nav}")))
        out.append((float(t_rel[-1]), text("Mission complete")))
    return out


def _reached_last(track, mission: Mission, seq: int, default_radius_m: float = 30.0) -> bool:
    """Whether the flight came within the last item's acceptance radius."""
    _seqs, e, n, _ = mission_waypoints_enu(mission)
    it = mission.items[seq]
    r = it.param2 if it.command == MavCmd.NAV_WAYPOINT and it.param2 > 0 else default_radius_m
    return bool(np.min(np.hypot(track.east_m - e[-1], track.north_m - n[-1])) <= r)


def write_tlog(flight, tlog_path: str | Path, *, home: Home | None = None, mission: Mission | None = None,
               start_unix_s: float = DEFAULT_START_UNIX_S, streams: dict[str, float] | None = None,
               battery: BatteryModel = BatteryModel(), system_id: int = 1, component_id: int = 1,
               params: Sequence[tuple[str, float, int]] = ()) -> int:
    """Write the simulated flight as a ``.tlog`` (atomically); returns the number of messages.

    ``flight``: a Parquet flight log path, a pyarrow Table or a FlightLog (CONTRACT.md columns).
    ``mission`` (optional) drives MISSION_CURRENT and is recorded with ``params`` and
    STATUSTEXTs (module docstring); ``home`` defaults to the mission's planned
    home, else planner.scenario.Home().
    """
    data, count = tlog_bytes(flight, home=home, mission=mission, start_unix_s=start_unix_s, streams=streams,
                             battery=battery, system_id=system_id, component_id=component_id, params=params)
    atomic_write_bytes(tlog_path, data)
    return count
