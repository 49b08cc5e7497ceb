"""A simulated MAVLink vehicle: a live JSBSim flight of the uploaded mission, or a replayed flight log.

``serve(run_dir, listen_url, aircraft=..., speed=..., duration_s=..., out_dir=...)`` is what
``uavrelay serve`` runs: a fixed-wing vehicle flying live in JSBSim (flight_sim.live.LiveFlight)
under uavrelay's own autopilot (mavlink_bridge.autopilot.LiveAutopilot: arming, the ArduPlane
modes AUTO, RTL, LOITER, mission execution, parameters), stepped in pace with the wall clock
times ``speed``: the simulated time is scheduled against one monotonic start time (the tick
that is due at wall time ``start + t_sim / speed`` runs then), so it does not drift over a long
run. It starts disarmed, held at its launch point above home (mavlink_bridge.autopilot).

The vehicle is system 1, component 1 (MAV_COMP_ID_AUTOPILOT1), MAV_TYPE_FIXED_WING, autopilot
ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA, missions with home at sequence 0) or ``px4``. It

- sends HEARTBEAT at 1 Hz (wall clock) with the real mode and armed state, and answers
  AUTOPILOT_VERSION requests (MAV_CMD_REQUEST_MESSAGE 148 and
  MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES), advertising MAV_PROTOCOL_CAPABILITY_MISSION_INT and
  MAVLINK2; HOME_POSITION on request; TIMESYNC replies;
- streams :data:`mavlink_bridge.telemetry.STREAMS` at their intervals of *simulated* time (as
  SITL with a speed-up does), changed by MAV_CMD_SET_MESSAGE_INTERVAL; ``time_boot_ms`` is
  simulated milliseconds since the start; BATTERY_STATUS and SYS_STATUS from a battery drained
  by the measured electrical energy (BATT_CAPACITY);
- live: COMPONENT_ARM_DISARM, DO_SET_MODE and SET_MODE (COMMAND_ACK with command 11, as
  ArduPilot), MISSION_START, DO_SET_MISSION_CURRENT and MISSION_SET_CURRENT, DO_CHANGE_SPEED,
  NAV_RETURN_TO_LAUNCH, NAV_LOITER_UNLIM; MISSION_CURRENT and MISSION_ITEM_REACHED (each
  preceded by a fresh GLOBAL_POSITION_INT) and STATUSTEXT as it flies;
- every other COMMAND_LONG or COMMAND_INT gets COMMAND_ACK MAV_RESULT_UNSUPPORTED;
- every received field is untrusted: a command parameter that is NaN, infinite, not a whole
  number where one is meant (message ids, modes, sequence numbers, speed types) or out of its
  range gets COMMAND_ACK MAV_RESULT_DENIED (common.xml: "supported but has invalid parameters");
  a mission item is checked before it is stored (mavlink_bridge.mission_protocol.received_item_result:
  MISSION_ACK MAV_MISSION_INVALID_PARAMn, e.g. a NaN altitude INVALID_PARAM7, a DO_JUMP to an item
  the mission does not have INVALID_PARAM1), an upload above MAX_MISSION_ITEMS is NO_SPACE, a
  PARAM_SET outside the parameter's range (NaN, inf) is not stored and answered with the value held;
  each pass of the loop reads at most :data:`MAX_RECEIVE_PER_PASS` messages or
  :data:`MAX_RECEIVE_WALL_S` of handling, so a flood cannot stop heartbeats, telemetry or the flight;
  truncated and garbage frames are dropped by the parser; an exception while handling a message
  (a bug: none is known) is counted in ``VehicleReport.handler_faults`` with a STATUSTEXT, and the
  vehicle goes on;
- the parameter protocol (PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE)
  over mavlink_bridge.params.PARAMETERS, in the flavour's names;
- serves and accepts missions with the full protocol (mavlink_bridge.mission_protocol.MissionServer);
  downloads return the items as uploaded (frame included); an upload in flight replaces the mission;
- replay (``flight=`` a FlightLog, no ``aircraft``): streams the log at ``speed`` times real
  time, looping; without either it reports itself parked at home;
- with a signing key, signs everything and drops unsigned or wrongly signed frames; a mission
  upload or clear refused that way is answered with MISSION_ACK MAV_MISSION_DENIED; correctly
  signed replays (duplicated or reordered datagrams) are dropped silently, and no frame whose
  signature fails changes the link's timestamps (mavlink_bridge.signing.check_signature);
- stops after ``duration_s`` wall seconds, on :meth:`SimulatedVehicle.stop`, or on
  SIGINT/SIGTERM (when run in the main thread); with ``out_dir`` it then writes the live
  flight's ``flight.parquet``, ``flight.tlog`` (every frame it sent, the mission it held and its
  parameters, stamped with simulated time) and ``flight.json`` (the energy summary).

The loop is one thread: it waits in select() until the next packet, tick or scheduled send.
"""

from __future__ import annotations

import json
import math
import signal
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from flight_sim.flight_log import FlightLog
from planner.errors import InputError, RunFailure
from planner.files import atomic_write_bytes, atomic_write_text
from planner.scenario import Home, ScenarioError, load_scenario

from .geodesy import deg_to_e7
from .link import local_port, mavlink2, open_link
from .mission_file import MissionFileError, read_mission
from .mission_items import Flavour, Mission, MissionError, home_for, mission_waypoints_enu
from .mission_protocol import MissionServer, MissionTransferError, TransferSettings, item_to_message, mission_from_items
from .params import ParamError, ParamStore, read_params_file
from .run_directory import RunDirectory
from .signing import enable_signing
from .telemetry import STREAM_IDS, STREAMS, BatteryModel, TelemetryEncoder, TelemetryState, flight_duration_s, load_flight
from .tlog import DEFAULT_START_UNIX_S

__all__ = ["SimulatedVehicle", "VehicleReport", "serve", "vehicle_inputs", "VehicleError", "DEFAULT_LISTEN_URL",
           "DEFAULT_AIRCRAFT", "live_autopilot"]

DEFAULT_LISTEN_URL = "udpout:127.0.0.1:14550"
"""Send to a ground station listening on the standard GCS port, as ArduPilot/PX4 SITL do."""

DEFAULT_AIRCRAFT = "paper_uav"
DEFAULT_START_UP_M = 100.0   # start altitude above home without a mission [m]
VEHICLE_SYSTEM_ID = 1
VEHICLE_COMPONENT_ID = mavlink2.MAV_COMP_ID_AUTOPILOT1
MAX_CATCH_UP_WALL_S = 0.05   # stepping the flight yields to the link after this much wall time
MAX_RECEIVE_PER_PASS = 256
"""Messages read per pass of the loop at most, before heartbeat, telemetry and flight get their turn."""
MAX_RECEIVE_WALL_S = 0.02
"""Wall seconds of receiving per pass at most (a flood of cheap messages or of expensive ones alike)."""
_MSG_ID_MAX = 2**24 - 1      # MAVLink 2 message ids are 24 bits
_MISSION_WRITES = {44, 45, 73, 39}   # MISSION_COUNT, MISSION_CLEAR_ALL, MISSION_ITEM_INT, MISSION_ITEM
_STREAM_BY_ID = {msg_id: name for name, msg_id in STREAM_IDS.items()}
_CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                 | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT)
_SET_MODE_MSG_ID = 11


class VehicleError(InputError):
    """The vehicle cannot start: bad run directory, files or options (the message says which)."""


@dataclass(frozen=True)
class VehicleReport:
    """What a vehicle run did: wall seconds, simulated flight seconds (live: the flight's own
    clock, which stands still while disarmed), messages sent/received, uploads accepted/failed,
    frames refused for their signature, why it stopped, the live flight's status ("" for a
    replay), the files written with ``out_dir`` and how many received messages raised an
    exception in their handler (``handler_faults``: a bug; the vehicle went on)."""

    wall_s: float
    flight_s: float
    sent: int
    received: int
    uploads_accepted: int
    uploads_failed: int
    refused_frames: int
    stopped_by: str
    flight_status: str = ""
    paths: tuple[Path, ...] = ()
    handler_faults: int = 0


def _whole(value, low: int, high: int) -> int | None:
    """A float command parameter as an int if it is a whole number in [low, high], else None
    (NaN, inf, 2.5 and out-of-range values are invalid, never truncated)."""
    v = float(value)
    if not math.isfinite(v) or v != math.floor(v) or not low <= v <= high:
        return None
    return int(v)


def vehicle_inputs(run_dir: str | Path, *, flavour: Flavour | str = Flavour.ARDUPILOT):
    """(FlightLog or None, Mission or None, Home) of a run directory (its layout:
    :class:`~mavlink_bridge.run_directory.RunDirectory`).

    Reads ``flight.parquet``, ``mission.plan`` (else ``mission.waypoints``) and the home from
    ``scenario.toml`` (else the mission's planned home, else Home()).
    """
    run = RunDirectory(Path(run_dir))
    if not run.root.is_dir():
        raise VehicleError(f"run directory '{run.root}': not a directory")
    track = load_flight(run.flight_log_path) if run.flight_log_path.exists() else None
    mission = None
    if (path := run.mission_file()) is not None:
        try:
            mission = read_mission(path, flavour=flavour)
        except MissionFileError as exc:
            raise VehicleError(str(exc)) from None
        mission = mission.with_flavour(flavour)
    home = None
    if run.scenario_path.exists():
        try:
            home = load_scenario(run.scenario_path).home
        except ScenarioError as exc:
            raise VehicleError(f"run directory '{run.root}': {exc}") from None
    return track, mission, home_for(mission, home)


def live_autopilot(aircraft: str, home: Home, *, mission: Mission | None = None, params: ParamStore | None = None,
                   flavour: Flavour | str = Flavour.ARDUPILOT, wind_ned_mps=(0.0, 0.0, 0.0), root=None):
    """A :class:`mavlink_bridge.autopilot.LiveAutopilot` on a new live flight of ``aircraft``:
    trimmed above home at the mission's first altitude (else 100 m), at AIRSPEED_CRUISE within the
    airspeed limits, heading for the mission's first waypoint (else north). Raises
    :class:`VehicleError` when the airframe does not load or trim."""
    from flight_sim.jsbsim_boundary import FlightModelError
    from flight_sim.live import LiveFlight, LiveFlightError, TrimFailure

    from .autopilot import LiveAutopilot

    flavour = Flavour.parse(flavour)
    params = params if params is not None else ParamStore(flavour)
    up, heading = DEFAULT_START_UP_M, 0.0
    if mission is not None:
        seqs, east, north, alts = mission_waypoints_enu(mission, home)
        if seqs:
            up = float(alts[0]) if alts[0] > 0 else up
            heading = math.atan2(east[0], north[0]) if math.hypot(east[0], north[0]) > 1.0 else 0.0
    airspeed = min(max(params["AIRSPEED_CRUISE"], params["AIRSPEED_MIN"]), params["AIRSPEED_MAX"])
    radius = max(abs(params["WP_LOITER_RAD"]), 10.0)
    try:
        flight = LiveFlight(aircraft, home, up_m=up, airspeed_mps=airspeed, heading_rad=heading,
                            wind_ned_mps=tuple(wind_ned_mps), loiter_radius_m=radius, root=root)
    except (FlightModelError, TrimFailure, LiveFlightError) as exc:
        raise VehicleError(f"aircraft '{aircraft}': {exc}") from None
    return LiveAutopilot(flight, home, params, mission.items if mission is not None else (),
                         ardupilot=flavour is Flavour.ARDUPILOT)


class SimulatedVehicle:
    """The simulated vehicle on one link (module docstring). Use :meth:`run` in the calling
    thread, or :meth:`start` / :meth:`stop` (or ``with``) for a background thread.

    ``autopilot`` (:func:`live_autopilot`) makes it a live vehicle; else it replays ``flight``
    (a FlightLog) or sits parked at ``home``. ``out_dir``: where a live vehicle writes its flight
    when it stops.
    """

    def __init__(self, listen_url: str, *, flight: FlightLog | None = None, mission: Mission | None = None,
                 home: Home | None = None, speed: float = 1.0, signing_key: bytes | None = None,
                 flavour: Flavour | str = Flavour.ARDUPILOT, system_id: int = VEHICLE_SYSTEM_ID,
                 component_id: int = VEHICLE_COMPONENT_ID, battery: BatteryModel | None = None,
                 loop_flight: bool = True, mission_settings: TransferSettings = TransferSettings(),
                 autopilot=None, params: ParamStore | None = None, out_dir: str | Path | None = None):
        if not speed > 0:
            raise VehicleError(f"vehicle speed = {speed}, expected > 0 (1 = real time)")
        self.flavour = Flavour.parse(flavour)
        self.home = home_for(mission, home) if autopilot is None else autopilot.home
        self.speed = float(speed)
        self.loop_flight = loop_flight
        self.system_id, self.component_id = system_id, component_id
        self.refused_frames = 0
        self._denied_pending = False
        self.autopilot = autopilot
        self.params = autopilot.params if autopilot is not None else (params if params is not None else ParamStore(self.flavour))
        self.out_dir = Path(out_dir) if out_dir is not None else None
        if battery is None:
            battery = BatteryModel(capacity_Wh=self.params["BATT_CAPACITY"] * BatteryModel().voltage_V / 1000.0)
        autopilot_id = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA if self.flavour is Flavour.ARDUPILOT else mavlink2.MAV_AUTOPILOT_PX4
        if mission is not None:
            mission = mission.with_flavour(self.flavour)
        items = autopilot.items if autopilot is not None else (mission.items if mission is not None else ())
        self.encoder = TelemetryEncoder(flight if autopilot is None else None, self.home, mission=mission,
                                        battery=battery, autopilot=autopilot_id)
        self.server = MissionServer(self._send, items, settings=mission_settings, on_accepted=self._on_mission,
                                    first_user_seq=1 if self.flavour is Flavour.ARDUPILOT else 0,
                                    check=self._check_mission)
        self.handler_faults = 0
        self.last_fault = ""   # the last of them, "MESSAGE_TYPE: Exception: text" (for tests and debugging)
        self.intervals = dict(STREAMS)
        self.sent = 0
        self.received = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._report: VehicleReport | None = None
        self._ran = False
        self._start = time.monotonic()
        self._record: list[tuple[float, bytes]] | None = [] if self.out_dir is not None else None
        self._boot_at_arm = 0.0
        self._flight_at_arm = 0.0
        self._was_armed = False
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

    def stop(self, timeout_s: float = 10.0) -> VehicleReport | None:
        """Stop the loop (waiting up to ``timeout_s`` for its thread); closes the link even if
        the vehicle never ran."""
        self._stop.set()
        if not self._ran:
            self.conn.close()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                raise RunFailure(f"simulated vehicle thread did not stop within {timeout_s} s")
        return self._report

    def __enter__(self) -> "SimulatedVehicle":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def run(self, *, duration_s: float | None = None, handle_signals: bool = True) -> VehicleReport:
        """Run until ``duration_s`` [wall s], :meth:`stop`, or SIGINT/SIGTERM; closes the link
        (and writes the flight to ``out_dir`` for a live vehicle)."""
        self._ran = True
        stopped_by = "stop()"
        previous = {}
        if handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self._on_signal)
        start = time.monotonic()
        self._start = start
        next_heartbeat = start
        next_send = {name: 0.0 for name in self.intervals}   # simulated seconds since the start
        if self._record is not None:
            self._record_initial()
        try:
            while True:
                now = time.monotonic()
                if self._stop.is_set():
                    stopped_by = getattr(self, "_signal_name", "stop()")
                    break
                if duration_s is not None and now - start >= duration_s:
                    stopped_by = "duration"
                    break
                self._receive()
                wake = []
                if self.autopilot is not None:
                    due = self._fly(time.monotonic())
                    if due is not None:
                        wake.append(due)
                now = time.monotonic()
                if self._denied_pending:
                    self._denied_pending = False
                    self._send(mavlink2.MAVLink_mission_ack_message(0, 0, mavlink2.MAV_MISSION_DENIED, 0))
                wake.append(now + 0.05)
                deadline = self.server.poll(now)
                if deadline is not None:
                    wake.append(deadline)
                if now >= next_heartbeat:
                    self._send(self._heartbeat())
                    next_heartbeat = max(next_heartbeat + 1.0, now)
                wake.append(next_heartbeat)
                boot_s = self._sim_s(now)
                state = None
                for name, interval in self.intervals.items():
                    if interval <= 0:
                        continue
                    if boot_s >= next_send[name]:
                        state = state or self._telemetry_state(now)
                        self._send(self._telemetry(name, state, now))
                        # scheduled on the simulated clock from the start: no drift (a late send is
                        # made up at once); after a stall of over a second the missed sends are skipped
                        next_send[name] += interval
                        if next_send[name] < boot_s - max(10.0 * interval, 1.0):
                            next_send[name] = boot_s
                    wake.append(start + next_send[name] / self.speed)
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
        paths: tuple[Path, ...] = ()
        flight_s, status = wall * self.speed, ""
        if self.autopilot is not None:
            flight = self.autopilot.flight
            flight.finish()
            flight_s, status = flight.t_s, flight.status
            if self.out_dir is not None:
                paths = self._write_out()
        self._report = VehicleReport(wall, flight_s, self.sent, self.received, self.server.uploads_accepted,
                                     self.server.uploads_failed, self.refused_frames, stopped_by, status, paths,
                                     handler_faults=self.handler_faults)
        return self._report

    def _receive(self) -> None:
        """Read and handle what has arrived, at most MAX_RECEIVE_PER_PASS messages or
        MAX_RECEIVE_WALL_S; the rest waits for the next pass (the socket keeps it)."""
        end = time.monotonic() + MAX_RECEIVE_WALL_S
        for _ in range(MAX_RECEIVE_PER_PASS):
            try:
                msg = self.conn.recv_msg()
            except Exception as exc:  # noqa: BLE001 - pymavlink's own parsing of hostile bytes
                self._fault("frame", exc)
                continue
            if msg is None:
                return
            now = time.monotonic()
            try:
                self._handle(msg, now)
            except Exception as exc:  # noqa: BLE001 - no packet may stop the vehicle (counted: a bug)
                self._fault(msg.get_type(), exc)
            if now > end:
                return

    def _fault(self, what: str, exc: Exception) -> None:
        self.handler_faults += 1
        self.last_fault = f"{what}: {type(exc).__name__}: {exc}"
        text = f"Internal error on {what}: {type(exc).__name__}"
        try:
            self._send(mavlink2.MAVLink_statustext_message(mavlink2.MAV_SEVERITY_ERROR, text.encode("ascii", "replace")[:50]))
        except Exception:  # noqa: BLE001 - the link itself failed; the count is the record
            pass

    # -- the live flight -------------------------------------------------------------------------
    def _fly(self, now: float) -> float | None:
        """Step the live flight up to the simulated time due now; the wall time of the next tick
        (None while disarmed)."""
        ap = self.autopilot
        flight = ap.flight
        if not ap.armed:
            self._was_armed = False
            self._flush_outbox(now)
            return None
        if not self._was_armed:   # (re)armed: the flight clock runs from here, at speed x the wall clock
            self._was_armed = True
            self._boot_at_arm, self._flight_at_arm = self._sim_s(now), flight.t_s
        target = self._flight_at_arm + (self._sim_s(now) - self._boot_at_arm)
        budget_end = now + MAX_CATCH_UP_WALL_S
        while ap.armed and flight.t_s <= target + 1e-9:
            ap.tick()
            self._flush_outbox(time.monotonic())
            if time.monotonic() > budget_end:
                break
        self._flush_outbox(time.monotonic())
        if not ap.armed:
            return None
        return self._start + (self._boot_at_arm + flight.t_s - self._flight_at_arm) / self.speed

    def _flush_outbox(self, now: float) -> None:
        box = self.autopilot.outbox
        while box:
            msg = box.pop(0)
            if isinstance(msg, tuple):   # ("position",): a fresh GLOBAL_POSITION_INT
                self._send(self._telemetry("GLOBAL_POSITION_INT", self._telemetry_state(now), now))
            else:
                self._send(msg)

    def _telemetry_state(self, now: float) -> TelemetryState:
        if self.autopilot is None:
            return self.encoder.state_at(self._flight_time(now))
        flight = self.autopilot.flight
        snap = flight.snapshot()
        return TelemetryState(deg_to_e7(snap.lat_deg), deg_to_e7(snap.lon_deg), snap.alt_m, snap.up_m,
                              snap.vn_mps, snap.ve_mps, snap.vd_mps, snap.roll_rad, snap.pitch_rad, snap.yaw_rad,
                              snap.rates_rad_s, snap.airspeed_mps, snap.groundspeed_mps, snap.throttle,
                              snap.electrical_power_W if self.autopilot.armed else 0.0, snap.electrical_J)

    def _telemetry(self, name: str, state: TelemetryState, now: float):
        boot_ms = self._boot_ms(now)
        if self.autopilot is not None and name == "MISSION_CURRENT":
            return self.autopilot.mission_current_message()
        if self.autopilot is None and name == "MISSION_CURRENT":
            return self.encoder.message(name, self._flight_time(now), time_boot_ms=boot_ms)
        return self.encoder.encode(name, state, time_boot_ms=boot_ms)

    def _heartbeat(self):
        ap = self.autopilot
        if ap is None:
            return self.encoder.heartbeat(active=self.encoder.track is not None)
        return self.encoder.heartbeat(active=ap.armed, custom_mode=int(ap.mode))

    # -- internals ------------------------------------------------------------------------------
    def _on_signal(self, signum, _frame) -> None:
        self._signal_name = signal.Signals(signum).name
        self._stop.set()

    def _on_refused(self, msg_id: int) -> None:
        self.refused_frames += 1
        if msg_id in _MISSION_WRITES:
            self._denied_pending = True   # answered from the loop, not from inside the parser

    def _check_mission(self, items) -> int:
        """MAV_MISSION_INVALID for a complete upload that is no Mission of this flavour (it could not
        be served or flown), else MAV_MISSION_ACCEPTED; the items themselves were checked on arrival."""
        try:
            mission_from_items(items, self.flavour, self.home)
        except (MissionError, MissionTransferError):
            return mavlink2.MAV_MISSION_INVALID
        return mavlink2.MAV_MISSION_ACCEPTED

    def _on_mission(self, items) -> None:
        if self.autopilot is not None:
            self.autopilot.set_mission(items)
            self._record_mission(items)
        else:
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
        if self._record is not None:
            self._record.append((self._sim_s(time.monotonic()), bytes(msg.get_msgbuf())))

    def _record_only(self, msg) -> None:
        """Into the tlog, not onto the link (the mission and parameters it held)."""
        if self._record is not None:
            self._record.append((self._sim_s(time.monotonic()), bytes(msg.pack(self.conn.mav))))

    def _record_initial(self) -> None:
        for i in range(len(self.params.specs)):
            self._record_only(self.params.value_message(i))
        self._record_mission(self.server.items)

    def _record_mission(self, items) -> None:
        """MISSION_COUNT and every MISSION_ITEM_INT, as a download would show them (mavmission.py reads them)."""
        self._record_only(mavlink2.MAVLink_mission_count_message(0, 0, len(items), 0))
        for seq, item in enumerate(items):
            self._record_only(item_to_message(item, seq, 0, 0))

    def _write_out(self) -> tuple[Path, ...]:
        from flight_sim.energy_meter import trapezoid_J

        run = RunDirectory(self.out_dir)
        run.root.mkdir(parents=True, exist_ok=True)
        flight = self.autopilot.flight
        log = flight.log()
        energy = flight.energy(log)
        log.save(run.flight_log_path)
        start_us = int(round(DEFAULT_START_UNIX_S * 1e6))
        pack = struct.Struct(">Q").pack
        data = b"".join(pack(start_us + int(round(t * 1e6))) + frame for t, frame in sorted(self._record, key=lambda r: r[0]))
        atomic_write_bytes(run.tlog_path, data)
        battery = self.encoder.battery
        summary = {
            "format": "uavrelay.live_flight/1", "aircraft": flight.aircraft, "mode": "live", "status": flight.status,
            "flight_seconds": float(log.t_s[-1]) if len(log) else 0.0, "speed": self.speed,
            "wind_ned_mps": list(flight.wind_ned_mps),
            "measured_energy_J": energy.contract_dict(),
            "energy_balance_residual_J": energy.balance_residual_J,
            "battery": {"voltage_V": battery.voltage_V, "capacity_Wh": battery.capacity_Wh,
                        "consumed_Wh": flight.electrical_J / 3600.0,
                        "remaining_pct": 100.0 * (1.0 - flight.electrical_J / 3600.0 / battery.capacity_Wh)},
            "log_electrical_J": trapezoid_J(log.t_s, log.electrical_power_W),
            "mission_items_reached": [{"seq": s, "t_s": t, "east_m": e, "north_m": n} for s, t, e, n in self.autopilot.reached],
            "parameters": {name: value for name, value, _ in self.params.items()},
        }
        atomic_write_text(run.flight_entry_path, json.dumps(summary, indent=1))
        return (run.flight_log_path, run.tlog_path, run.flight_entry_path)

    def _ack(self, msg, command: int, result: int) -> None:
        self._send(mavlink2.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def _autopilot_version(self):
        return mavlink2.MAVLink_autopilot_version_message(
            _CAPABILITIES, (4 << 24) | (5 << 16) | (0 << 8) | 255, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5541565245)

    def _handle(self, msg, now: float) -> None:
        """One received message (module docstring); its fields are checked where they are used."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        self.received += 1
        target = getattr(msg, "target_system", None)
        if target not in (None, 0, self.system_id):
            return
        tcomp = getattr(msg, "target_component", None)
        if tcomp not in (None, 0, self.component_id) and kind != "SET_MODE":
            return
        if self.server.handle(msg, now):
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            self._send(mavlink2.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1))
        elif kind == "PARAM_REQUEST_LIST":
            for i in range(len(self.params.specs)):
                self._send(self.params.value_message(i))
        elif kind == "PARAM_REQUEST_READ":
            self._param_read(msg)
        elif kind == "PARAM_SET":
            self._param_set(msg)
        elif kind == "SET_MODE" and self.autopilot is not None:
            self._ack(msg, _SET_MODE_MSG_ID, self.autopilot.set_mode(int(msg.custom_mode)))
        elif kind == "MISSION_SET_CURRENT" and self.autopilot is not None:
            if not self.autopilot.set_current(int(msg.seq)):
                self._send(self.autopilot.mission_current_message())
        if self.autopilot is not None:
            self._flush_outbox(now)

    def _param_read(self, msg) -> None:
        index = int(msg.param_index)
        if 0 <= index < len(self.params.specs):
            self._send(self.params.value_message(index))
            return
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
        name = name.rstrip("\x00")
        if name in self.params:
            self._send(self.params.value_message(name))

    def _param_set(self, msg) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
        name = name.rstrip("\x00")
        if name not in self.params:
            self._send(mavlink2.MAVLink_statustext_message(mavlink2.MAV_SEVERITY_WARNING, f"Unknown parameter {name}".encode()[:50]))
            return
        try:
            self.params.set(name, float(msg.param_value))
        except ParamError as exc:
            self._send(mavlink2.MAVLink_statustext_message(mavlink2.MAV_SEVERITY_WARNING, str(exc).encode()[:50]))
        if self.params.spec(name).ardupilot == "BATT_CAPACITY":
            b = self.encoder.battery
            self.encoder.battery = BatteryModel(b.voltage_V, self.params["BATT_CAPACITY"] * b.voltage_V / 1000.0)
        self._send(self.params.value_message(name))   # the value now held (the old one when refused)

    def _command(self, msg) -> None:
        """COMMAND_LONG / COMMAND_INT (both carry param1..param4 as floats; COMMAND_INT's x, y, z
        are not read). Every parameter used is checked first: a NaN, inf, fractional or
        out-of-range value where a whole number is meant gets MAV_RESULT_DENIED."""
        cmd = int(msg.command)
        accepted, unsupported, denied = mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_UNSUPPORTED, mavlink2.MAV_RESULT_DENIED
        ap = self.autopilot
        p1, p2 = float(msg.param1), float(msg.param2)
        if cmd == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(msg, cmd, accepted)
            self._send(self._autopilot_version())
        elif cmd == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            msg_id = _whole(p1, 0, _MSG_ID_MAX)
            if msg_id is None:
                self._ack(msg, cmd, denied)
            elif msg_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                self._ack(msg, cmd, accepted)
                self._send(self._autopilot_version())
            elif msg_id == mavlink2.MAVLINK_MSG_ID_HOME_POSITION:
                self._ack(msg, cmd, accepted)
                self._send(self.encoder.home_position())
            elif msg_id in _STREAM_BY_ID:
                self._ack(msg, cmd, accepted)
                now = time.monotonic()
                self._send(self._telemetry(_STREAM_BY_ID[msg_id], self._telemetry_state(now), now))
            else:
                self._ack(msg, cmd, unsupported)
        elif cmd == mavlink2.MAV_CMD_GET_HOME_POSITION:
            self._ack(msg, cmd, accepted)
            self._send(self.encoder.home_position())
        elif cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = _whole(p1, 0, _MSG_ID_MAX), p2
            if msg_id is None or not math.isfinite(interval_us):
                self._ack(msg, cmd, denied)
                return
            name = _STREAM_BY_ID.get(msg_id)
            if name is None:
                self._ack(msg, cmd, unsupported)
                return
            if interval_us == 0:
                self.intervals[name] = STREAMS[name]
            elif interval_us < 0:
                self.intervals[name] = 0.0
            else:
                self.intervals[name] = max(interval_us * 1e-6, 0.001)
            self._ack(msg, cmd, accepted)
        elif ap is None:
            self._ack(msg, cmd, unsupported)
        elif cmd == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            from .autopilot import FORCE_DISARM_MAGIC   # loaded with the autopilot (flight_sim), not before

            arm = _whole(p1, 0, 1)   # common.xml: 0 disarm, 1 arm
            self._ack(msg, cmd, denied if arm is None else ap.arm(arm == 1, force=p2 == FORCE_DISARM_MAGIC))
        elif cmd == mavlink2.MAV_CMD_DO_SET_MODE:
            base_mode, custom_mode = _whole(p1, 0, 255), _whole(p2, 0, 2**32 - 1)
            if base_mode is None or custom_mode is None or not base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._ack(msg, cmd, denied)
            else:
                self._ack(msg, cmd, ap.set_mode(custom_mode))
        elif cmd == mavlink2.MAV_CMD_MISSION_START:
            first = _whole(p1, 0, 65535)
            self._ack(msg, cmd, denied if first is None else ap.mission_start(first))
        elif cmd == mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = _whole(p1, 0, 65535)
            self._ack(msg, cmd, accepted if seq is not None and ap.set_current(seq) else denied)
        elif cmd == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            if _whole(p1, 0, 1) is None or not math.isfinite(p2):   # 0 airspeed, 1 ground speed (flown as airspeed)
                self._ack(msg, cmd, denied)
            else:
                self._ack(msg, cmd, accepted if ap.change_speed(p2) else mavlink2.MAV_RESULT_FAILED)
        elif cmd == mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._ack(msg, cmd, ap.set_mode(11))
        elif cmd == mavlink2.MAV_CMD_NAV_LOITER_UNLIM:
            self._ack(msg, cmd, ap.set_mode(12))
        else:
            self._ack(msg, cmd, unsupported)

def serve(run_dir: str | Path | None, listen_url: str, *, aircraft: str = DEFAULT_AIRCRAFT, speed: float = 1.0,
          duration_s: float | None = None, signing_key: bytes | None = None,
          flavour: Flavour | str = Flavour.ARDUPILOT, out_dir: str | Path | None = None,
          wind_ned_mps=(0.0, 0.0, 0.0), params: dict[str, float] | None = None, replay: bool = False,
          ready=None) -> VehicleReport:
    """Run the simulated vehicle until ``duration_s`` or SIGINT/SIGTERM.

    Live (default): ``aircraft`` flies in JSBSim whatever mission it is given; ``run_dir``
    (optional) preloads that run's mission, home (scenario.toml) and, if present,
    ``mission.param`` / ``mission.params`` (the parameter file ``uavrelay mission`` writes);
    ``params`` overrides parameters by name. ``replay`` True streams ``run_dir/flight.parquet``
    instead (the vehicle of earlier versions). ``listen_url``: a pymavlink URL, e.g.
    ``udpout:127.0.0.1:14550`` (send to a ground station listening there) or
    ``udpin:127.0.0.1:14540``. ``speed``: simulated seconds per wall second. ``signing_key``: 32
    bytes (mavlink_bridge.signing.load_signing_key). ``out_dir``: write the flown flight there
    when it stops. ``ready(vehicle)`` is called once the link is open.
    Raises :class:`VehicleError` for a bad run directory, option or airframe,
    mavlink_bridge.link.LinkError for a URL that cannot be opened.
    """
    if duration_s is not None and not duration_s > 0:
        raise VehicleError(f"duration = {duration_s} s, expected > 0")
    if not speed > 0:
        raise VehicleError(f"vehicle speed = {speed}, expected > 0 (1 = real time)")
    flavour = Flavour.parse(flavour)
    track, mission, home = vehicle_inputs(run_dir, flavour=flavour) if run_dir is not None else (None, None, Home())
    if replay:
        if run_dir is None:
            raise VehicleError("replay needs a run directory with a flight.parquet")
        vehicle = SimulatedVehicle(listen_url, flight=track, mission=mission, home=home, speed=speed,
                                   signing_key=signing_key, flavour=flavour)
    else:
        overrides: dict[str, float] = {}
        if run_dir is not None:
            for path in RunDirectory(Path(run_dir)).param_files():
                try:
                    overrides.update(read_params_file(path))
                except ParamError as exc:
                    raise VehicleError(str(exc)) from None
        overrides.update(params or {})
        try:
            store = ParamStore(flavour, {k: v for k, v in overrides.items() if k in ParamStore(flavour)})
        except ParamError as exc:
            raise VehicleError(str(exc)) from None
        ap = live_autopilot(aircraft, home, mission=mission, params=store, flavour=flavour, wind_ned_mps=wind_ned_mps)
        vehicle = SimulatedVehicle(listen_url, mission=mission, speed=speed, signing_key=signing_key, flavour=flavour,
                                   autopilot=ap, out_dir=out_dir)
    if ready is not None:
        try:
            ready(vehicle)
        except BaseException:
            vehicle.stop()
            raise
    return vehicle.run(duration_s=duration_s, handle_signals=True)
