"""uavrelay's MAVLink side: missions a real autopilot accepts, uploads that survive a bad link,
a simulated vehicle ground stations can watch, and telemetry logs.

Imports planner (Home, Trajectory, WaypointPlan, thin_trajectory) and flight_sim.flight_log
(FlightLog, FlightLogError); nothing imports it but ``uavrelay``. Modules, each named after its concept:

- ``geodesy``: ENU <-> WGS-84 around the scenario's Home (pymap3d), 1e-7 degree integers (rounded).
- ``mission_items``: ``MissionItem`` (one MISSION_ITEM_INT), ``Mission`` (ArduPilot: seq 0 is
  home; PX4), ``mission_from_plan`` (DO_CHANGE_SPEED before legs, optional takeoff and DO_JUMP).
- ``mission_file``: QGroundControl ``.plan`` and QGC WPL 110, atomic writes, exact round trip,
  ``MissionFileError`` naming the line or field.
- ``mission_protocol``: ``upload_mission`` / ``download_mission`` over any pymavlink URL or link
  (MISSION_COUNT / MISSION_REQUEST_INT / MISSION_ITEM_INT / MISSION_ACK, adaptive per-item
  timeouts and retries), ``MissionTransferError``; ``MissionServer`` (the vehicle's end).
- ``link``: ``open_link(url, signing_key=...)``, always MAVLink 2.
- ``signing``: 32-byte keys from a file or ``$UAVRELAY_SIGNING_KEY`` (hex), passphrases.
- ``telemetry``: the flight log (flight_sim.flight_log.FlightLog) as GLOBAL_POSITION_INT, ATTITUDE,
  VFR_HUD, GPS_RAW_INT, SYS_STATUS, BATTERY_STATUS (measured electrical power), MISSION_CURRENT.
- ``vehicle``: ``SimulatedVehicle`` and ``serve(run_dir, listen_url, ...)``.
- ``tlog``: ``write_tlog(flight, path)``, simulated time stamps; the mission, parameters and
  STATUSTEXTs after HOME_POSITION.
- ``mission_energy``: a mission's predicted electrical energy and battery share per leg
  (``mission_energy.csv``) from an identified ``ElectricalPowerModel`` the caller passes in.
- ``tlog_reader``: any ``.tlog`` back into typed time series (pymavlink's reader) and the log
  fit's series (``tlog_series``, ``log_series``: Parquet or tlog), for ``identify --log``.
- ``tlog_recording``: any ``.tlog`` (uavrelay's, ArduPilot's, PX4's) as a Rerun recording
  beside it (``write_tlog_recording``; track, attitude, airspeed, battery, mission), for
  ``uavrelay view FILE.tlog``.
- ``mission_export``: trajectory -> mission -> files (what the CLI calls).
- ``run_summary``: ``RunSummary``, the typed ``summary.json`` (plans, bound, flights, airframes,
  re-plans, rankings, calibration) and its one JSON codec (``to_json_text`` / ``from_json_text``,
  format ``uavrelay.summary/1`` checked); what the report, figures, recording and bench read.

Quick use::

    from mavlink_bridge import export_mission, upload_mission, serve
    exp = export_mission("runs/paper/trajectory.json", "mission.plan", flavour="ardupilot")
    upload_mission("udpout:127.0.0.1:14540", exp.mission, progress=lambda done, total: ...)
    serve("runs/paper", "udpout:127.0.0.1:14550", speed=4.0)   # QGroundControl listens on 14550
"""

from flight_sim.flight_log import FlightLogError  # re-exported: flight logs are read by flight_sim.flight_log

from .link import LinkError, open_link
from .mission_export import MissionExport, export_mission, mission_from_trajectory, write_run_outputs
from .mission_file import MissionFileError, read_mission, read_plan, read_waypoints, write_mission, write_plan, write_waypoints
from .mission_items import Flavour, Mission, MissionError, MissionItem, mission_from_plan
from .mission_protocol import MissionTransferError, TransferReport, TransferSettings, download_mission, upload_mission
from .signing import SIGNING_KEY_ENV, SigningKeyError, key_from_passphrase, load_signing_key
from .tlog import write_tlog
from .vehicle import DEFAULT_LISTEN_URL, SimulatedVehicle, VehicleError, VehicleReport, serve

__all__ = [
    "LinkError", "open_link",
    "MissionExport", "export_mission", "mission_from_trajectory", "write_run_outputs",
    "MissionFileError", "read_mission", "read_plan", "read_waypoints", "write_mission", "write_plan", "write_waypoints",
    "Flavour", "Mission", "MissionError", "MissionItem", "mission_from_plan",
    "MissionTransferError", "TransferReport", "TransferSettings", "download_mission", "upload_mission",
    "SIGNING_KEY_ENV", "SigningKeyError", "key_from_passphrase", "load_signing_key",
    "FlightLogError", "write_tlog",
    "DEFAULT_LISTEN_URL", "SimulatedVehicle", "VehicleError", "VehicleReport", "serve",
]
