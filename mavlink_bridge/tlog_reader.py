"""Reading a MAVLink telemetry log (``.tlog``) back into typed arrays, with pymavlink's own reader.

A tlog is, for every message, an 8-byte big-endian count of microseconds since the Unix epoch and
then the MAVLink frame (v1 or v2), as QGroundControl, MAVProxy and :mod:`mavlink_bridge.tlog`
write it. :func:`read_tlog` opens it with ``pymavlink.mavutil.mavlink_connection(path)`` (its
``mavlogfile``), parses every frame with the MAVLink 2 parser (which also reads v1 frames;
pymavlink would otherwise switch its process-wide dialect on the first v2 frame, see
:mod:`mavlink_bridge.link`) and keeps, from the vehicle (the system that sends VFR_HUD), each
quantity the log fit needs as a :class:`TimeSeries` at the time stamps of its own messages
(``msg._timestamp``):

- airspeed [m/s], throttle [0..1] (from percent) and altitude [m] from VFR_HUD;
- roll, pitch, yaw [rad] from ATTITUDE;
- ground velocity north, east, down [m/s] from GLOBAL_POSITION_INT ``vx, vy, vz`` [cm/s], and
  its position: latitude, longitude [deg] (``lat, lon`` [1e-7 deg]), altitude above home [m]
  (``relative_alt`` [mm]) and above mean sea level [m] (``alt`` [mm]);
- battery voltage [V] and current [A] from BATTERY_STATUS (the first battery id seen; the sum
  of its valid cell voltages, ``voltages`` then ``voltages_ext``, UINT16_MAX meaning none;
  ``current_battery`` [cA], -1 meaning unknown), else from SYS_STATUS (``voltage_battery``
  [mV], ``current_battery`` [cA]).

and, from any system (an upload comes from the ground station, a download from the vehicle), the
last mission transferred: MISSION_COUNT starts a transfer, MISSION_ITEM_INT (or the older
MISSION_ITEM, degrees as floats) items of ``mission_type`` 0 fill it by ``seq``; the last
complete transfer wins, else the items of the last one seen. As
:class:`~mavlink_bridge.mission_items.MissionItem` (a non-finite parameter, PX4's "unchanged",
becomes 0).

:func:`tlog_series` resamples them onto the VFR_HUD time base (linear interpolation; a base time
farther than :data:`GAP_FACTOR` x a stream's median interval from that stream's samples is left
NaN, which the fit drops) as a :class:`flight_sim.log_fit.LogSeries`, with the electrical power
``V I`` [W]. A tlog has no thrust power: only the electrical fit applies.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path


import numpy as np
from pymavlink import mavutil

from flight_sim.log_fit import LogSeries

from .geodesy import deg_to_e7
from .link import mavlink2
from .mission_items import MissionError, MissionItem
from planner.errors import InputError

__all__ = ["TlogError", "TimeSeries", "TlogTelemetry", "read_tlog", "tlog_series", "log_series"]

GAP_FACTOR = 3.0
_UINT16_MAX = 65535
_WANTED = ("VFR_HUD", "ATTITUDE", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "SYS_STATUS")
_MISSION = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM")


class TlogError(InputError):
    """A tlog cannot be read, or lacks a message the caller needs; the message names it."""


@dataclass(frozen=True)
class TimeSeries:
    """One telemetry quantity: ``t_s`` Unix time [s] strictly increasing, ``values`` in SI units,
    both shape (n,); ``field`` names the message field(s) it came from."""

    field: str
    t_s: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t_s", "values"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """Linear interpolation at ``t_s`` [s]; NaN outside the series or across a gap (module docstring)."""
        t = np.asarray(t_s, dtype=float)
        if len(self) == 0:
            return np.full(t.shape, np.nan)
        if len(self) == 1:
            return np.where(t == self.t_s[0], self.values[0], np.nan)
        max_gap = GAP_FACTOR * float(np.median(np.diff(self.t_s)))
        out = np.interp(t, self.t_s, self.values)
        right = np.clip(np.searchsorted(self.t_s, t, side="left"), 1, len(self) - 1)
        bracket = self.t_s[right] - self.t_s[right - 1]
        outside = (t < self.t_s[0]) | (t > self.t_s[-1]) | (bracket > max_gap)
        return np.where(outside, np.nan, out)


@dataclass(frozen=True)
class TlogTelemetry:
    """What :func:`read_tlog` kept of a tlog (module docstring); a quantity is None when the log
    has no message carrying it. ``frames``: messages parsed (all systems), ``bad_frames``: byte
    runs pymavlink could not parse (BAD_DATA) and frames of unknown message ids (no CRC to check)."""

    file: str
    system_id: int | None
    frames: int
    bad_frames: int
    airspeed_mps: TimeSeries | None
    throttle: TimeSeries | None
    alt_m: TimeSeries | None
    roll_rad: TimeSeries | None
    vn_mps: TimeSeries | None
    ve_mps: TimeSeries | None
    vd_mps: TimeSeries | None
    voltage_V: TimeSeries | None
    current_A: TimeSeries | None
    pitch_rad: TimeSeries | None = None
    yaw_rad: TimeSeries | None = None
    lat_deg: TimeSeries | None = None
    lon_deg: TimeSeries | None = None
    rel_alt_m: TimeSeries | None = None
    amsl_alt_m: TimeSeries | None = None
    mission: tuple[MissionItem, ...] = ()


#: TlogTelemetry field -> (the message field it comes from, its row key in read_tlog); the battery's
#: voltage and current come from BATTERY_STATUS or SYS_STATUS, whichever the log has (read_tlog).
_SERIES: dict[str, tuple[str, str]] = {
    "airspeed_mps": ("VFR_HUD.airspeed", "airspeed"), "throttle": ("VFR_HUD.throttle", "throttle"),
    "alt_m": ("VFR_HUD.alt", "alt"), "roll_rad": ("ATTITUDE.roll", "roll"), "pitch_rad": ("ATTITUDE.pitch", "pitch"),
    "yaw_rad": ("ATTITUDE.yaw", "yaw"), "vn_mps": ("GLOBAL_POSITION_INT.vx", "vn"),
    "ve_mps": ("GLOBAL_POSITION_INT.vy", "ve"), "vd_mps": ("GLOBAL_POSITION_INT.vz", "vd"),
    "lat_deg": ("GLOBAL_POSITION_INT.lat", "lat"), "lon_deg": ("GLOBAL_POSITION_INT.lon", "lon"),
    "rel_alt_m": ("GLOBAL_POSITION_INT.relative_alt", "rel_alt"), "amsl_alt_m": ("GLOBAL_POSITION_INT.alt", "amsl_alt"),
}
_BATTERY_ROWS = ("bs_voltage", "bs_current", "ss_voltage", "ss_current")


def _series(field: str, rows: list[tuple[float, float]]) -> TimeSeries | None:
    """Rows (t, value) as a TimeSeries, sorted, repeated time stamps dropped (first kept)."""
    if not rows:
        return None
    arr = np.array(rows, dtype=float)
    arr = arr[np.argsort(arr[:, 0], kind="stable")]
    _, first = np.unique(arr[:, 0], return_index=True)
    arr = arr[first]
    return TimeSeries(field, arr[:, 0], arr[:, 1])


def _battery_voltage_mV(msg) -> float | None:
    cells = [v for v in list(msg.voltages) + list(getattr(msg, "voltages_ext", []) or []) if v not in (_UINT16_MAX, 0)]
    return float(sum(cells)) if cells else None


def read_tlog(path: str | Path) -> TlogTelemetry:
    """The telemetry of ``path`` (module docstring). Raises :class:`TlogError` for a file that is
    missing, not a MAVLink telemetry log, or holds no parsable MAVLink message."""
    p = Path(path)
    if not p.is_file():
        raise TlogError(f"telemetry log '{p}': not found")
    try:
        conn = mavutil.mavlink_connection(str(p))
    except (OSError, ValueError, RuntimeError) as exc:
        raise TlogError(f"telemetry log '{p}': cannot be opened ({exc})") from None
    if not isinstance(conn, mavutil.mavlogfile):
        conn.close()
        raise TlogError(f"telemetry log '{p}': not a MAVLink .tlog (pymavlink reads it as {type(conn).__name__})")
    conn.mav = mavlink2.MAVLink(conn)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    rows: dict[str, list[tuple[float, float]]] = {k: [] for k in (*(key for _, key in _SERIES.values()), *_BATTERY_ROWS)}
    missions = _Missions()
    frames = bad = 0
    vehicle: int | None = None
    battery_id: int | None = None
    pending: list = []   # messages seen before the first VFR_HUD names the vehicle
    try:
        while True:
            try:
                msg = conn.recv_match()
            except (mavlink2.MAVError, struct.error, ValueError, IndexError, TypeError, RuntimeError) as exc:
                raise TlogError(f"telemetry log '{p}': unreadable at byte {conn.f.tell()} ({exc})") from None
            if msg is None:
                break
            kind = msg.get_type()
            if kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):   # an unknown id has no CRC to check
                bad += 1
                continue
            frames += 1
            if kind in _MISSION:
                missions.add(msg)
                continue
            if kind not in _WANTED:
                continue
            if vehicle is None:
                if kind != "VFR_HUD":
                    pending.append(msg)
                    continue
                vehicle = msg.get_srcSystem()
                for old in pending:
                    battery_id = _keep(old, vehicle, battery_id, rows)
                pending = []
            battery_id = _keep(msg, vehicle, battery_id, rows)
    finally:
        conn.close()
    if frames == 0:
        raise TlogError(f"telemetry log '{p}': no MAVLink message could be parsed ({bad} runs of bad data): "
                        "not a .tlog, or corrupt")
    use_bs = bool(rows["bs_voltage"]) and bool(rows["bs_current"])
    v_key, i_key = ("bs_voltage", "bs_current") if use_bs else ("ss_voltage", "ss_current")
    v_field, i_field = (("BATTERY_STATUS.voltages", "BATTERY_STATUS.current_battery") if use_bs else
                        ("SYS_STATUS.voltage_battery", "SYS_STATUS.current_battery"))
    return TlogTelemetry(
        file=str(p), system_id=vehicle, frames=frames, bad_frames=bad,
        **{name: _series(field, rows[key]) for name, (field, key) in _SERIES.items()},
        voltage_V=_series(v_field, rows[v_key]), current_A=_series(i_field, rows[i_key]),
        mission=missions.items(),
    )


class _Missions:
    """The mission transfers of a log (module docstring): ``add`` each MISSION_* message in order."""

    def __init__(self) -> None:
        self.count: int | None = None
        self.current: dict[int, MissionItem] = {}
        self.complete: tuple[MissionItem, ...] | None = None

    def add(self, msg) -> None:
        if int(getattr(msg, "mission_type", 0) or 0) != 0:   # fences and rally points are other transfers
            return
        if msg.get_type() == "MISSION_COUNT":
            self.count, self.current = int(msg.count), {}
            return
        if msg.get_type() == "MISSION_ITEM_INT":
            lat_e7, lon_e7 = int(msg.x), int(msg.y)
        else:
            try:
                lat_e7, lon_e7 = deg_to_e7(float(msg.x)), deg_to_e7(float(msg.y))
            except ValueError:
                return
        finite = lambda v: float(v) if np.isfinite(v) else 0.0  # noqa: E731
        try:
            item = MissionItem(command=int(msg.command), frame=int(msg.frame), param1=finite(msg.param1),
                               param2=finite(msg.param2), param3=finite(msg.param3), param4=finite(msg.param4),
                               latitude_e7=lat_e7, longitude_e7=lon_e7, altitude_m=finite(msg.z),
                               autocontinue=bool(msg.autocontinue))
        except MissionError:
            return   # an item no autopilot would fly (e.g. latitude beyond 90 deg) is not drawn
        self.current[int(msg.seq)] = item
        if self.count is not None and set(self.current) >= set(range(self.count)):
            self.complete = tuple(self.current[k] for k in range(self.count))

    def items(self) -> tuple[MissionItem, ...]:
        if self.complete is not None:
            return self.complete
        return tuple(self.current[k] for k in sorted(self.current))


def _keep(msg, vehicle: int, battery_id: int | None, rows: dict[str, list[tuple[float, float]]]) -> int | None:
    """Append ``msg``'s quantities (SI) to ``rows`` if it comes from ``vehicle``; returns the battery id in use."""
    if msg.get_srcSystem() != vehicle:
        return battery_id
    t = float(msg._timestamp)
    kind = msg.get_type()
    if kind == "VFR_HUD":
        rows["airspeed"].append((t, float(msg.airspeed)))
        rows["throttle"].append((t, float(msg.throttle) / 100.0))
        rows["alt"].append((t, float(msg.alt)))
    elif kind == "ATTITUDE":
        rows["roll"].append((t, float(msg.roll)))
        rows["pitch"].append((t, float(msg.pitch)))
        rows["yaw"].append((t, float(msg.yaw)))
    elif kind == "GLOBAL_POSITION_INT":
        if msg.lat != 0 or msg.lon != 0:   # 0, 0: no fix yet
            rows["lat"].append((t, msg.lat / 1e7))
            rows["lon"].append((t, msg.lon / 1e7))
            rows["rel_alt"].append((t, msg.relative_alt / 1000.0))
            rows["amsl_alt"].append((t, msg.alt / 1000.0))
        rows["vn"].append((t, msg.vx / 100.0))
        rows["ve"].append((t, msg.vy / 100.0))
        rows["vd"].append((t, msg.vz / 100.0))
    elif kind == "BATTERY_STATUS":
        if battery_id is None:
            battery_id = int(msg.id)
        if int(msg.id) == battery_id:
            mv = _battery_voltage_mV(msg)
            if mv is not None and msg.current_battery != -1:
                rows["bs_voltage"].append((t, mv / 1000.0))
                rows["bs_current"].append((t, msg.current_battery / 100.0))
    elif kind == "SYS_STATUS":
        if msg.voltage_battery not in (_UINT16_MAX, 0) and msg.current_battery != -1:
            rows["ss_voltage"].append((t, msg.voltage_battery / 1000.0))
            rows["ss_current"].append((t, msg.current_battery / 100.0))
    return battery_id


def tlog_series(path: str | Path) -> LogSeries:
    """The log fit's :class:`~flight_sim.log_fit.LogSeries` of a tlog: every quantity on the
    VFR_HUD time base (module docstring), time from the first sample [s]; electrical power
    ``V I`` [W]; no thrust power. Raises :class:`TlogError` naming a missing field (VFR_HUD
    airspeed, ATTITUDE roll, battery voltage and current)."""
    tel = read_tlog(path)
    p = tel.file
    if tel.airspeed_mps is None or len(tel.airspeed_mps) < 2:
        raise TlogError(f"telemetry log '{p}': missing field VFR_HUD.airspeed (no VFR_HUD messages from a vehicle; "
                        f"{tel.frames} messages read)")
    if tel.roll_rad is None:
        raise TlogError(f"telemetry log '{p}': missing field ATTITUDE.roll (no ATTITUDE messages from system {tel.system_id})")
    if tel.voltage_V is None or tel.current_A is None:
        raise TlogError(f"telemetry log '{p}': missing field battery voltage and current (no valid BATTERY_STATUS or "
                        "SYS_STATUS voltage and current): a tlog has no thrust power, so the log fit needs the battery")
    base = tel.airspeed_mps
    t = base.t_s
    power = tel.voltage_V.at(t) * tel.current_A.at(t)
    has_velocity = tel.vn_mps is not None
    fields = [("airspeed", base.field), ("altitude", tel.alt_m.field), ("roll", tel.roll_rad.field)]
    if has_velocity:
        fields.append(("velocity", "GLOBAL_POSITION_INT.vx/vy/vz"))
    fields += [("throttle", tel.throttle.field), ("electrical_power", f"{tel.voltage_V.field} x {tel.current_A.field}")]
    return LogSeries(
        file=p, format="tlog", t_s=t - t[0], airspeed_mps=base.values, alt_m=tel.alt_m.values,
        roll_rad=tel.roll_rad.at(t),
        vn_mps=tel.vn_mps.at(t) if has_velocity else None,
        ve_mps=tel.ve_mps.at(t) if has_velocity else None,
        vd_mps=tel.vd_mps.at(t) if has_velocity else None,
        electrical_power_W=power, throttle=tel.throttle.values, fields=tuple(fields),
    )


def log_series(path: str | Path) -> LogSeries:
    """The log fit's series of a flight log: a Parquet flight log (``.parquet``, or a file that
    starts with Parquet's ``PAR1`` magic; :func:`flight_sim.log_fit.read_parquet_series`), else a
    MAVLink tlog (:func:`tlog_series`)."""
    from flight_sim.log_fit import read_parquet_series

    p = Path(path)
    if not p.is_file():
        raise TlogError(f"flight log '{p}': not found")
    with open(p, "rb") as fh:
        magic = fh.read(4)
    if p.suffix.lower() == ".parquet" or magic == b"PAR1":
        return read_parquet_series(p)
    return tlog_series(p)
