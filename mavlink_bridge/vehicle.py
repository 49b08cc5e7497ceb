"""A simulated MAVLink vehicle that serves a run's mission and replays its flight as telemetry.

``serve(run_dir, listen_url, speed=..., duration_s=...)`` is what ``uavrelay serve`` runs. The
vehicle is system 1, component 1 (MAV_COMP_ID_AUTOPILOT1), MAV_TYPE_FIXED_WING, autopilot
ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA, missions with home at sequence 0) or ``px4``. It

- sends HEARTBEAT at 1 Hz and answers AUTOPILOT_VERSION requests (MAV_CMD_REQUEST_MESSAGE 148
  and MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES), advertising MAV_PROTOCOL_CAPABILITY_MISSION_INT
  and MAVLINK2; HOME_POSITION on request; TIMESYNC replies;
- honours MAV_CMD_SET_MESSAGE_INTERVAL for the messages it streams; every other COMMAND_LONG or
  COMMAND_INT gets COMMAND_ACK MAV_RESULT_UNSUPPORTED;
- serves and accepts missions with the full protocol (mavlink_bridge.mission_protocol.MissionServer),
  starting from ``run_dir/mission.plan`` (or ``mission.waypoints``) if present;
- streams ``run_dir/flight.parquet`` (telemetry.TelemetryEncoder) at ``speed`` times real
  time, looping the flight; without a flight log it reports itself parked at home;
- with a signing key, signs everything and drops unsigned or wrongly signed frames; a mission
  upload or clear refused that way is answered with MISSION_ACK MAV_MISSION_DENIED;
- stops after ``duration_s`` seconds, on :meth:`SimulatedVehicle.stop`, or on SIGINT/SIGTERM
  (when run in the main thread).

The loop is one thread: it waits in select() until the next packet or the next scheduled send.
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from flight_sim.flight_log import FlightLog
from planner.scenario import Home, ScenarioError, load_scenario

from .link import local_port, mavlink2, open_link
from .mission_file import MissionFileError, read_mission
from .mission_items import Flavour, Mission, home_for
from .mission_protocol import MissionServer, TransferSettings, mission_from_items
from .signing import enable_signing
from .telemetry import STREAM_IDS, STREAMS, BatteryModel, TelemetryEncoder, flight_duration_s, load_flight

__all__ = ["SimulatedVehicle", "VehicleReport", "serve", "load_run", "VehicleError", "DEFAULT_LISTEN_URL"]

DEFAULT_LISTEN_URL = "udpout:127.0.0.1:14550"
"""Send to a ground station listening on the standard GCS port, as ArduPilot/PX4 SITL do."""

VEHICLE_SYSTEM_ID = 1
VEHICLE_COMPONENT_ID = mavlink2.MAV_COMP_ID_AUTOPILOT1
_MISSION_WRITES = {44, 45, 73, 39}   # MISSION_COUNT, MISSION_CLEAR_ALL, MISSION_ITEM_INT, MISSION_ITEM
_STREAM_BY_ID = {msg_id: name for name, msg_id in STREAM_IDS.items()}
_CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                 | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)


class VehicleError(ValueError):
    """The vehicle cannot start: bad run directory, files or options (the message says which)."""


@dataclass(frozen=True)
class VehicleReport:
    """What a vehicle run did: wall seconds, simulated flight seconds, messages sent/received,
    uploads accepted/failed, frames refused for their signature, why it stopped."""

    wall_s: float
    flight_s: float
    sent: int
    received: int
    uploads_accepted: int
    uploads_failed: int
    refused_frames: int
    stopped_by: str


def load_run(run_dir: str | Path, *, flavour: Flavour | str = Flavour.ARDUPILOT):
    """(FlightLog or None, Mission or None, Home) of a run directory.

    Reads ``flight.parquet``, ``mission.plan`` (else ``mission.waypoints``) and the home from
    ``scenario.toml`` (else the mission's planned home, else Home()).
    """
    d = Path(run_dir)
    if not d.is_dir():
        raise VehicleError(f"run directory '{d}': not a directory")
    track = load_flight(d / "flight.parquet") if (d / "flight.parquet").exists() else None
    mission = None
    for name in ("mission.plan", "mission.waypoints"):
        if (d / name).exists():
            try:
                mission = read_mission(d / name, flavour=flavour)
            except MissionFileError as exc:
                raise VehicleError(str(exc)) from None
            mission = mission.with_flavour(flavour)
            break
    home = None
    if (d / "scenario.toml").exists():
        try:
            home = load_scenario(d / "scenario.toml").home
        except ScenarioError as exc:
            raise VehicleError(f"run directory '{d}': {exc}") from None
    return track, mission, home_for(mission, home)


class SimulatedVehicle:
    """The simulated vehicle on one link (module docstring). Use :meth:`run` in the calling
    thread, or :meth:`start` / :meth:`stop` (or ``with``) for a background thread."""

    def __init__(self, listen_url: str, *, flight: FlightLog | None = None, mission: Mission | None = None,
                 home: Home | None = None, speed: float = 1.0, signing_key: bytes | None = None,
                 flavour: Flavour | str = Flavour.ARDUPILOT, system_id: int = VEHICLE_SYSTEM_ID,
                 component_id: int = VEHICLE_COMPONENT_ID, battery: BatteryModel = BatteryModel(),
                 loop_flight: bool = True, mission_settings: TransferSettings = TransferSettings()):
        if not speed > 0:
            raise VehicleError(f"vehicle speed = {speed}, expected > 0 (1 = real time)")
        self.flavour = Flavour.parse(flavour)
        self.home = home_for(mission, home)
        self.speed = float(speed)
        self.loop_flight = loop_flight
        self.system_id, self.component_id = system_id, component_id
        self.refused_frames = 0
        self._denied_pending = False
        autopilot = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA if self.flavour is Flavour.ARDUPILOT else mavlink2.MAV_AUTOPILOT_PX4
        if mission is not None:
            mission = mission.with_flavour(self.flavour)
        self.encoder = TelemetryEncoder(flight, self.home, mission=mission, battery=battery, autopilot=autopilot)
        self.server = MissionServer(self._send, mission.items if mission is not None else (), settings=mission_settings,
                                    on_accepted=self._on_mission)
        self.intervals = dict(STREAMS)
        self.sent = 0
        self.received = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._report: VehicleReport | None = None
        self._ran = False
        # the link last: everything above can refuse its input, and then no socket is left open
        self.conn = open_link(listen_url, source_system=system_id, source_component=component_id)
        if signing_key is not None:
            try:
                enable_signing(self.conn, signing_key, on_rejected=self._on_refused)
            except BaseException:
                self.conn.close()
                raise

    # -- public --------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The local UDP/TCP port (useful with ``udpin:127.0.0.1:0``)."""
        return local_port(self.conn)

    @property
    def mission(self) -> Mission:
        """The mission the vehicle holds now (only ever a complete upload)."""
        return mission_from_items(self.server.items, self.flavour, self.home)

    @property
    def report(self) -> VehicleReport | None:
        return self._report

    def start(self, duration_s: float | None = None) -> "SimulatedVehicle":
        self._thread = threading.Thread(target=self.run, kwargs={"duration_s": duration_s, "handle_signals": False},
                                        name="uavrelay-vehicle", daemon=True)
        self._ran = True   # the thread owns the link from here (run closes it)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> VehicleReport | None:
        """Stop the loop (waiting up to ``timeout_s`` for its thread); closes the link even if
        the vehicle never ran."""
        self._stop.set()
        if not self._ran:
            self.conn.close()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                raise RuntimeError(f"simulated vehicle thread did not stop within {timeout_s} s")
        return self._report

    def __enter__(self) -> "SimulatedVehicle":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def run(self, *, duration_s: float | None = None, handle_signals: bool = True) -> VehicleReport:
        """Run until ``duration_s`` [wall s], :meth:`stop`, or SIGINT/SIGTERM; closes the link."""
        self._ran = True
        stopped_by = "stop()"
        previous = {}
        if handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self._on_signal)
        start = time.monotonic()
        self._start = start
        next_heartbeat = start
        next_send = {name: start for name in self.intervals}
        try:
            while True:
                now = time.monotonic()
                if self._stop.is_set():
                    stopped_by = getattr(self, "_signal_name", "stop()")
                    break
                if duration_s is not None and now - start >= duration_s:
                    stopped_by = "duration"
                    break
                while True:
                    msg = self.conn.recv_msg()
                    if msg is None:
                        break
                    self._handle(msg, time.monotonic())
                now = time.monotonic()
                if self._denied_pending:
                    self._denied_pending = False
                    self._send(mavlink2.MAVLink_mission_ack_message(0, 0, mavlink2.MAV_MISSION_DENIED, 0))
                wake = [now + 0.05]
                deadline = self.server.poll(now)
                if deadline is not None:
                    wake.append(deadline)
                if now >= next_heartbeat:
                    self._send(self.encoder.heartbeat(active=self.encoder.track is not None))
                    next_heartbeat = max(next_heartbeat + 1.0, now)
                wake.append(next_heartbeat)
                t_flight = self._flight_time(now)
                boot_ms = self._boot_ms(now)
                for name, interval in self.intervals.items():
                    if interval <= 0:
                        continue
                    if now >= next_send[name]:
                        self._send(self.encoder.message(name, t_flight, time_boot_ms=boot_ms))
                        next_send[name] = max(next_send[name] + interval, now)
                    wake.append(next_send[name])
                if duration_s is not None:
                    wake.append(start + duration_s)
                timeout = min(wake) - time.monotonic()
                if timeout > 0:
                    self.conn.select(timeout)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            self.conn.close()
        wall = time.monotonic() - start
        self._report = VehicleReport(wall, wall * self.speed, self.sent, self.received, self.server.uploads_accepted,
                                     self.server.uploads_failed, self.refused_frames, stopped_by)
        return self._report

    # -- internals ------------------------------------------------------------------------------
    def _on_signal(self, signum, _frame) -> None:
        self._signal_name = signal.Signals(signum).name
        self._stop.set()

    def _on_refused(self, msg_id: int) -> None:
        self.refused_frames += 1
        if msg_id in _MISSION_WRITES:
            self._denied_pending = True   # answered from the loop, not from inside the parser

    def _on_mission(self, items) -> None:
        self.encoder.set_mission(mission_from_items(items, self.flavour, self.home) if items else None)

    def _sim_s(self, now: float) -> float:
        """Simulated seconds since the loop started (wall seconds times ``speed``)."""
        return (now - self._start) * self.speed

    def _boot_ms(self, now: float) -> int:
        """time_boot_ms of every message: simulated milliseconds since the loop started."""
        return int(self._sim_s(now) * 1000)

    def _flight_time(self, now: float) -> float:
        track = self.encoder.track
        t = self._sim_s(now)
        if track is None:
            return 0.0
        duration_s = flight_duration_s(track)
        if self.loop_flight and duration_s > 0:
            return t % duration_s
        return min(t, duration_s)

    def _send(self, msg) -> None:
        self.conn.mav.send(msg)
        self.sent += 1

    def _ack(self, msg, command: int, result: int) -> None:
        self._send(mavlink2.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def _autopilot_version(self):
        return mavlink2.MAVLink_autopilot_version_message(
            _CAPABILITIES, (4 << 24) | (5 << 16) | (0 << 8) | 255, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5541565245)

    def _handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        self.received += 1
        target = getattr(msg, "target_system", None)
        if target not in (None, 0, self.system_id):
            return
        tcomp = getattr(msg, "target_component", None)
        if tcomp not in (None, 0, self.component_id):
            return
        if self.server.handle(msg, now):
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            self._send(mavlink2.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1))
        elif kind == "PARAM_REQUEST_LIST":
            self._send(mavlink2.MAVLink_param_value_message(b"SYSID_THISMAV", float(self.system_id),
                                                            mavlink2.MAV_PARAM_TYPE_INT32, 1, 0))

    def _command(self, msg) -> None:
        cmd = int(msg.command)
        accepted, unsupported = mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_UNSUPPORTED
        if cmd == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(msg, cmd, accepted)
            self._send(self._autopilot_version())
        elif cmd == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(msg.param1)
            if msg_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                self._ack(msg, cmd, accepted)
                self._send(self._autopilot_version())
            elif msg_id == mavlink2.MAVLINK_MSG_ID_HOME_POSITION:
                self._ack(msg, cmd, accepted)
                self._send(self.encoder.home_position())
            elif msg_id in _STREAM_BY_ID:
                self._ack(msg, cmd, accepted)
                now = time.monotonic()
                self._send(self.encoder.message(_STREAM_BY_ID[msg_id], self._flight_time(now), time_boot_ms=self._boot_ms(now)))
            else:
                self._ack(msg, cmd, unsupported)
        elif cmd == mavlink2.MAV_CMD_GET_HOME_POSITION:
            self._ack(msg, cmd, accepted)
            self._send(self.encoder.home_position())
        elif cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(msg.param1), float(msg.param2)
            name = _STREAM_BY_ID.get(msg_id)
            if name is None:
                self._ack(msg, cmd, unsupported)
                return
            if interval_us == 0:
                self.intervals[name] = STREAMS[name]
            elif interval_us < 0:
                self.intervals[name] = 0.0
            else:
                self.intervals[name] = max(interval_us * 1e-6, 0.01)
            self._ack(msg, cmd, accepted)
        else:
            self._ack(msg, cmd, unsupported)


def serve(run_dir: str | Path, listen_url: str, *, speed: float = 1.0, duration_s: float | None = None,
          signing_key: bytes | None = None, flavour: Flavour | str = Flavour.ARDUPILOT,
          ready=None) -> VehicleReport:
    """Run the simulated vehicle for a run directory until ``duration_s`` or SIGINT/SIGTERM.

    ``listen_url``: a pymavlink URL, e.g. ``udpout:127.0.0.1:14550`` (send to a ground station
    listening there) or ``udpin:127.0.0.1:14540``. ``speed``: flight seconds per wall second.
    ``signing_key``: 32 bytes (mavlink_bridge.signing.load_signing_key); with it, unsigned or
    wrongly signed uploads are refused. ``ready(vehicle)`` is called once the link is open.
    Raises :class:`VehicleError` for a bad run directory or option,
    mavlink_bridge.link.LinkError for a URL that cannot be opened.
    """
    if duration_s is not None and not duration_s > 0:
        raise VehicleError(f"duration = {duration_s} s, expected > 0")
    track, mission, home = load_run(run_dir, flavour=flavour)
    vehicle = SimulatedVehicle(listen_url, flight=track, mission=mission, home=home, speed=speed,
                               signing_key=signing_key, flavour=flavour)
    if ready is not None:
        try:
            ready(vehicle)
        except BaseException:
            vehicle.stop()
            raise
    return vehicle.run(duration_s=duration_s, handle_signals=True)
