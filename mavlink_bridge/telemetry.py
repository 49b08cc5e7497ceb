"""The simulated flight as MAVLink telemetry: one encoder for the live vehicle and the tlog.

:func:`load_flight` reads a flight log (Parquet with CONTRACT.md's columns, or a pyarrow Table)
as a flight_sim.flight_log.FlightLog and checks what replaying it needs (:func:`check_flight`).
:class:`TelemetryEncoder` turns the log at a flight time into the messages a ground station
expects:

- GLOBAL_POSITION_INT: lat/lon [1e-7 deg] from ``lat_deg``/``lon_deg`` (geodesy.deg_to_e7, as
  missions), ``alt`` [mm] AMSL from ``alt_m``, ``relative_alt`` [mm] above home from ``up_m``,
  velocities NED [cm/s], ``hdg`` course over ground [cdeg];
- ATTITUDE: roll, pitch, yaw [rad] and their rates [rad/s] (central differences of the log);
- VFR_HUD: airspeed, groundspeed [m/s], heading [deg], throttle [%], alt AMSL [m], climb [m/s];
- GPS_RAW_INT: a 3D fix at the same position, ``cog`` the course over ground [cdeg];
- SYS_STATUS and BATTERY_STATUS from the *measured* electrical power ``electrical_power_W`` of a
  constant-voltage battery (:class:`BatteryModel`): current ``I = P / V`` [cA], consumed charge
  and energy integrated over the flight (BATTERY_STATUS ``energy_consumed`` is in hJ = 100 J);
  ``V * I`` gives the logged power back to within ``V * 0.01 A``;
- MISSION_CURRENT: the mission item the flight is heading for (:func:`mission_progress`);
- HEARTBEAT: fixed wing, AUTO mode, armed while the flight lasts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from flight_sim.flight_log import FlightLog, FlightLogError

from .geodesy import deg_to_e7
from .link import mavlink2
from .mission_items import MavCmd, Mission, mission_waypoints_enu
from planner.errors import InputError

__all__ = ["FlightLogError", "BatteryModel", "load_flight", "check_flight", "flight_duration_s", "TelemetryEncoder",
           "TelemetryState", "parked_state", "mission_progress", "STREAMS"]

_USED = ("t_s", "east_m", "north_m", "up_m", "lat_deg", "lon_deg", "alt_m", "airspeed_mps", "groundspeed_mps",
         "vn_mps", "ve_mps", "vd_mps", "roll_rad", "pitch_rad", "yaw_rad", "throttle", "electrical_power_W")
"""The flight-log columns telemetry encodes (each must be finite)."""

# Default stream intervals [s]; SET_MESSAGE_INTERVAL may change them on the live vehicle.
STREAMS = {
    "GLOBAL_POSITION_INT": 0.1,
    "ATTITUDE": 0.1,
    "VFR_HUD": 0.1,
    "GPS_RAW_INT": 0.2,
    "SYS_STATUS": 0.5,
    "BATTERY_STATUS": 0.5,
    "MISSION_CURRENT": 1.0,
}
STREAM_IDS = {"GLOBAL_POSITION_INT": 33, "ATTITUDE": 30, "VFR_HUD": 74, "GPS_RAW_INT": 24, "SYS_STATUS": 1,
              "BATTERY_STATUS": 147, "MISSION_CURRENT": 42}


def check_flight(log: FlightLog, where: str = "flight log") -> FlightLog:
    """``log`` itself if telemetry can replay it: at least one row, the encoded columns
    (:data:`_USED`) finite, ``t_s`` strictly increasing [s]; else :class:`FlightLogError`."""
    if len(log) == 0:
        raise FlightLogError(f"{where}: flight log has no rows")
    bad = [c for c in _USED if not np.all(np.isfinite(getattr(log, c)))]
    if bad:
        raise FlightLogError(f"{where}: columns {bad} hold NaN or infinite values")
    if len(log) > 1 and not np.all(np.diff(log.t_s) > 0):
        raise FlightLogError(f"{where}: flight column 't_s' is not strictly increasing")
    return log


def load_flight(source) -> FlightLog:
    """The flight log of ``source`` (a Parquet path, a pyarrow Table with CONTRACT.md's columns,
    or a FlightLog), read by flight_sim.flight_log and checked for telemetry (:func:`check_flight`)."""
    if isinstance(source, FlightLog):
        return check_flight(source)
    if isinstance(source, (str, Path)):
        return check_flight(FlightLog.load(source), f"flight log '{Path(source)}'")
    return check_flight(FlightLog.from_table(source, source="flight table"), "flight table")


def flight_duration_s(log: FlightLog) -> float:
    """Flight time from the first to the last row [s]."""
    return float(log.t_s[-1] - log.t_s[0])


def _index_at(log: FlightLog, t_s: float) -> int:
    """Row of the last sample at or before flight time ``t_s`` (1 us tolerance, clamped to the log)."""
    i = int(np.searchsorted(log.t_s, log.t_s[0] + t_s + 1e-6, side="right")) - 1
    return min(max(i, 0), len(log.t_s) - 1)


@dataclass(frozen=True)
class BatteryModel:
    """A constant-voltage battery [V, Wh] that reports the measured electrical power as current."""

    voltage_V: float = 22.2        # 6S lithium-polymer, nominal
    capacity_Wh: float = 400.0

    def current_A(self, power_W: float) -> float:
        return max(power_W, 0.0) / self.voltage_V

    def remaining_pct(self, energy_J: float) -> int:
        """Charge left [%] after drawing ``energy_J``: ``100 (1 - E / (3600 capacity_Wh))``, in 0..100."""
        return int(max(0.0, min(100.0, 100.0 * (1.0 - energy_J / 3600.0 / self.capacity_Wh))))


def mission_progress(track: FlightLog, mission: Mission | None, default_radius_m: float = 30.0) -> np.ndarray:
    """For each log row, the sequence number of the mission item the flight is heading for.

    Walks the mission's positional items in order: item k counts as reached when the flight is
    within its acceptance radius (``default_radius_m`` if 0) or has crossed the line through
    it perpendicular to the leg from item k-1 (ArduPlane's "passed the waypoint" test). After
    the last item the walk wraps to the first if the mission ends with a DO_JUMP. Returns an
    int array (n,), all 0 without a mission.
    """
    n = len(track.t_s)
    out = np.zeros(n, dtype=np.int64)
    if mission is None or not mission.items:
        return out
    seqs, e, nn, _up = mission_waypoints_enu(mission)
    if not seqs:
        return out
    radius = []
    for s in seqs:
        it = mission.items[s]
        r = it.param2 if it.command == MavCmd.NAV_WAYPOINT else 0.0
        radius.append(r if r > 0 else default_radius_m)
    loops = mission.items[-1].command == MavCmd.DO_JUMP
    k = 0
    done = False
    px, py = track.east_m, track.north_m
    for i in range(n):
        for _ in range(len(seqs)):   # at most one lap of advances per row
            if done:
                break
            dx, dy = px[i] - e[k], py[i] - nn[k]
            prev = k - 1 if k > 0 else (len(seqs) - 1 if loops else None)
            passed = False
            if prev is not None and prev != k:
                lx, ly = e[k] - e[prev], nn[k] - nn[prev]
                passed = dx * lx + dy * ly > 0
            if math.hypot(dx, dy) <= radius[k] or passed:
                if k + 1 < len(seqs):
                    k += 1
                elif loops:
                    k = 0
                else:
                    done = True
            else:
                break
        out[i] = seqs[k]
    return out


class TelemetryEncoder:
    """Builds MAVLink telemetry messages for a flight log (module docstring).

    ``track``: a FlightLog, checked with :func:`check_flight`, or None (a vehicle parked at ``home``). ``home`` is a planner Home
    (lat_deg, lon_deg, alt_m) used for HOME_POSITION and the parked position.
    """

    def __init__(self, track: FlightLog | None, home, *, mission: Mission | None = None,
                 battery: BatteryModel = BatteryModel(), autopilot: int = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA):
        self.track = check_flight(track) if track is not None else None
        self.home = home
        self.battery = battery
        self.autopilot = autopilot
        if track is not None:
            t = track.t_s
            self._rates = [np.gradient(np.unwrap(a), t) if len(t) > 1 else np.zeros_like(t)
                           for a in (track.roll_rad, track.pitch_rad, track.yaw_rad)]
            p = np.maximum(track.electrical_power_W, 0.0)
            dt = np.diff(t)
            self._energy_J = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * dt)])
            self._lat_e7, self._lon_e7 = deg_to_e7(track.lat_deg), deg_to_e7(track.lon_deg)   # once, not per message
        self.set_mission(mission)

    def set_mission(self, mission: Mission | None) -> None:
        self.mission = mission
        self._progress = mission_progress(self.track, mission) if self.track is not None else None

    def heartbeat(self, active: bool = True, custom_mode: int = 10):
        """HEARTBEAT: armed and MAV_STATE_ACTIVE while ``active``; ``custom_mode`` the ArduPlane
        mode number (ArduPlane/mode.h: 10 AUTO, 11 RTL, 12 LOITER)."""
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
        if active:
            base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink2.MAV_STATE_ACTIVE if active else mavlink2.MAV_STATE_STANDBY
        return mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_FIXED_WING, self.autopilot, base, custom_mode, status, 3)

    def home_position(self):
        h = self.home
        return mavlink2.MAVLink_home_position_message(
            deg_to_e7(h.lat_deg), deg_to_e7(h.lon_deg), int(round(h.alt_m * 1000)),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0)

    def state_at(self, t_s: float) -> "TelemetryState":
        """The logged flight at flight time ``t_s`` [s] (parked at home without a log)."""
        tr = self.track
        if tr is None:
            return parked_state(self.home)
        i = _index_at(tr, t_s)
        return TelemetryState(
            int(self._lat_e7[i]), int(self._lon_e7[i]), float(tr.alt_m[i]), float(tr.up_m[i]),
            float(tr.vn_mps[i]), float(tr.ve_mps[i]), float(tr.vd_mps[i]),
            float(tr.roll_rad[i]), float(tr.pitch_rad[i]), float(tr.yaw_rad[i]), tuple(float(r[i]) for r in self._rates),
            float(tr.airspeed_mps[i]), float(tr.groundspeed_mps[i]), float(tr.throttle[i]),
            float(tr.electrical_power_W[i]), float(self._energy_J[i]))

    def message(self, name: str, t_s: float, *, time_boot_ms: int):
        """The message ``name`` (a key of STREAMS) at flight time ``t_s`` [s] of the log."""
        seq = 0
        if name == "MISSION_CURRENT" and self._progress is not None:
            seq = int(self._progress[_index_at(self.track, t_s)])
        total = len(self.mission.items) if self.mission is not None else 0
        state = mavlink2.MISSION_STATE_ACTIVE if total else mavlink2.MISSION_STATE_NO_MISSION
        return self.encode(name, self.state_at(t_s), time_boot_ms=time_boot_ms, mission=(seq, total, state))

    def encode(self, name: str, st: "TelemetryState", *, time_boot_ms: int, mission: tuple[int, int, int] = (0, 0, 0)):
        """The message ``name`` (a key of STREAMS) of the state ``st``; ``mission`` is
        MISSION_CURRENT's (seq, total, mission_state)."""
        boot = int(time_boot_ms) & 0xFFFFFFFF
        lat_e7, lon_e7, alt, rel = st.lat_e7, st.lon_e7, st.alt_m, st.rel_alt_m
        vn, ve, vd, roll, pitch, yaw = st.vn_mps, st.ve_mps, st.vd_mps, st.roll_rad, st.pitch_rad, st.yaw_rad
        airspeed, groundspeed, throttle, power, energy = (st.airspeed_mps, st.groundspeed_mps, st.throttle,
                                                          st.electrical_power_W, st.electrical_J)
        course_deg = math.degrees(math.atan2(ve, vn)) % 360.0
        if name == "GLOBAL_POSITION_INT":
            return mavlink2.MAVLink_global_position_int_message(
                boot, lat_e7, lon_e7, int(round(alt * 1000)), int(round(rel * 1000)),
                _i16(vn * 100), _i16(ve * 100), _i16(vd * 100), int(round(math.degrees(yaw) % 360.0 * 100)) % 36000)
        if name == "ATTITUDE":
            yaw_pi = math.atan2(math.sin(yaw), math.cos(yaw))
            return mavlink2.MAVLink_attitude_message(boot, float(roll), float(pitch), yaw_pi, *st.rates_rad_s)
        if name == "VFR_HUD":
            heading = int(round(math.degrees(yaw))) % 360
            return mavlink2.MAVLink_vfr_hud_message(float(airspeed), float(groundspeed), heading,
                                                    int(round(min(max(throttle, 0.0), 1.0) * 100)), float(alt), float(-vd))
        if name == "GPS_RAW_INT":
            return mavlink2.MAVLink_gps_raw_int_message(
                boot * 1000, mavlink2.GPS_FIX_TYPE_3D_FIX, lat_e7, lon_e7, int(round(alt * 1000)), 80, 120,
                int(round(groundspeed * 100)) & 0xFFFF, int(round(course_deg * 100)) % 36000, 14)
        current_cA = int(round(self.battery.current_A(power) * 100))
        remaining = self.battery.remaining_pct(energy)
        voltage_mV = int(round(self.battery.voltage_V * 1000))
        if name == "SYS_STATUS":
            sensors = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                       | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                       | mavlink2.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | mavlink2.MAV_SYS_STATUS_SENSOR_GPS)
            return mavlink2.MAVLink_sys_status_message(sensors, sensors, sensors, 200, voltage_mV, min(current_cA, 32767),
                                                       remaining, 0, 0, 0, 0, 0, 0)
        if name == "BATTERY_STATUS":
            voltages = [min(voltage_mV, 65534)] + [65535] * 9
            consumed_mAh = int(round(energy / self.battery.voltage_V / 3.6))
            return mavlink2.MAVLink_battery_status_message(
                0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO, 32767, voltages,
                min(current_cA, 32767), consumed_mAh, int(round(energy / 100.0)), remaining)
        if name == "MISSION_CURRENT":
            seq, total, state = mission
            return mavlink2.MAVLink_mission_current_message(seq, total, state, 0)
        raise InputError(f"telemetry message {name!r}: not one of {sorted(STREAMS)}")


class TelemetryState(NamedTuple):
    """What telemetry encodes of a flight at one instant: position ``lat_e7, lon_e7`` [1e-7 deg],
    ``alt_m`` above mean sea level and ``rel_alt_m`` above home [m], velocity north/east/down
    [m/s], roll/pitch/yaw [rad] and their rates [rad/s], airspeed, groundspeed [m/s], throttle
    [0, 1], electrical power [W] and the electrical energy drawn so far [J]."""

    lat_e7: int
    lon_e7: int
    alt_m: float
    rel_alt_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple
    airspeed_mps: float
    groundspeed_mps: float
    throttle: float
    electrical_power_W: float
    electrical_J: float


def parked_state(home) -> TelemetryState:
    """A vehicle at rest at ``home`` (no flight)."""
    return TelemetryState(deg_to_e7(home.lat_deg), deg_to_e7(home.lon_deg), float(home.alt_m), 0.0,
                          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0)


def _i16(v: float) -> int:
    return int(max(-32768, min(32767, round(v))))
