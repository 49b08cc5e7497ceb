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
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from planner.files import atomic_write_bytes
from planner.scenario import Home

from .link import mavlink2
from .mission_items import Mission, home_for
from .telemetry import STREAMS, BatteryModel, TelemetryEncoder, load_flight

__all__ = ["write_tlog", "tlog_bytes", "DEFAULT_START_UNIX_S"]

DEFAULT_START_UNIX_S = 1_767_225_600.0
"""2026-01-01T00:00:00Z: the simulated take-off time (fixed, so a tlog is reproducible)."""


def tlog_bytes(flight, *, home: Home | None = None, mission: Mission | None = None,
               start_unix_s: float = DEFAULT_START_UNIX_S, streams: dict[str, float] | None = None,
               battery: BatteryModel = BatteryModel(), system_id: int = 1, component_id: int = 1) -> tuple[bytes, int]:
    """The tlog content for ``flight`` (a FlightLog, Parquet path or pyarrow Table) and its
    message count. ``streams`` maps message names to intervals [s] (default STREAMS)."""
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
    for t, _order, name in events:
        if name == "HEARTBEAT":
            put(t, enc.heartbeat(active=True))
        else:
            put(t, enc.message(name, t, time_boot_ms=int(round(t * 1000))))
    return bytes(out), len(events) + 1


def write_tlog(flight, tlog_path: str | Path, *, home: Home | None = None, mission: Mission | None = None,
               start_unix_s: float = DEFAULT_START_UNIX_S, streams: dict[str, float] | None = None,
               battery: BatteryModel = BatteryModel(), system_id: int = 1, component_id: int = 1) -> int:
    """Write the simulated flight as a ``.tlog`` (atomically); returns the number of messages.

    ``flight``: a Parquet flight log path, a pyarrow Table or a FlightLog (CONTRACT.md columns).
    ``mission`` (optional) drives MISSION_CURRENT; ``home`` defaults to the mission's planned
    home, else planner.scenario.Home().
    """
    data, count = tlog_bytes(flight, home=home, mission=mission, start_unix_s=start_unix_s, streams=streams,
                             battery=battery, system_id=system_id, component_id=component_id)
    atomic_write_bytes(tlog_path, data)
    return count
