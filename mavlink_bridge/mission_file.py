"""Mission files: QGroundControl ``.plan`` JSON and QGC WPL 110 text, written and read back.

Both are written atomically (planner.files). A round trip is exact: latitudes and longitudes are
written so that ``round(value * 1e7)`` gives back the same 1e-7 degree integers, other numbers
with Python's shortest round-trip repr. A file that cannot be read raises
:class:`MissionFileError` naming the file and the line or JSON field.

Frames: files use the frame numbers QGroundControl and Mission Planner write
(MAV_FRAME_GLOBAL_RELATIVE_ALT = 3 for altitude above home); on the wire the same items travel
in MISSION_ITEM_INT with MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6. Reading maps 3 back to 6.

``.plan`` (QGC dev guide "Plan File Format"): ``fileType`` "Plan", ``version`` 1,
``mission`` {``version`` 2, ``firmwareType`` (3 ArduPilot, 12 PX4), ``vehicleType`` 1 (fixed
wing), ``cruiseSpeed``, ``hoverSpeed``, ``globalPlanAltitudeMode`` 1, ``plannedHomePosition``
[lat, lon, alt AMSL], ``items`` of ``SimpleItem`` with ``command``, ``frame``, ``params`` (7
numbers: param1..4, lat, lon, alt), ``autoContinue``, ``doJumpId``, and for positional items
``Altitude``, ``AltitudeMode`` 1 (relative), ``AMSLAltAboveTerrain`` null}, ``geoFence`` and
``rallyPoints`` (empty). The home is not an item: ArduPilot's sequence 0 is rebuilt from
``plannedHomePosition``. DO_JUMP param1 holds the target's ``doJumpId`` (as QGC does).

WPL 110 (mavlink.io "File Formats"): first line ``QGC WPL 110``, then one tab-separated line
per item: index, current, frame, command, param1..4, latitude, longitude, altitude,
autocontinue. Line 1 (index 0) is the home position in both flavours; DO_JUMP param1 is an
index in the file's numbering. WPL keeps the home to 1e-7 degree.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from planner.errors import InputError
from planner.files import atomic_write_text, parse_json_limited, read_text_limited
from planner.scenario import Home, check_home

from .geodesy import deg_to_e7, e7_to_deg
from .mission_items import (
    DEFAULT_CRUISE_AIRSPEED_MPS,
    MISSION_ITEMS_MAX,
    Flavour,
    MavCmd,
    MavFrame,
    Mission,
    MissionError,
    MissionItem,
    build_mission,
    first_commanded_airspeed_mps,
    home_item,
)

__all__ = [
    "MissionFileError",
    "plan_to_dict",
    "plan_from_dict",
    "write_plan",
    "read_plan",
    "waypoints_to_text",
    "waypoints_from_text",
    "write_waypoints",
    "read_waypoints",
    "write_mission",
    "read_mission",
    "FIRMWARE_TYPE",
]

FIRMWARE_TYPE = {Flavour.ARDUPILOT: 3, Flavour.PX4: 12}   # MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4
VEHICLE_TYPE_FIXED_WING = 1                                # MAV_TYPE_FIXED_WING
ALTITUDE_MODE_RELATIVE = 1                                 # QGC's AltitudeMode: relative to home
_TO_FILE_FRAME = {MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT}
_FROM_FILE_FRAME = {MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT_INT}
_HAS_POSITION = {MavFrame.GLOBAL, MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_INT, MavFrame.GLOBAL_RELATIVE_ALT_INT}


class MissionFileError(InputError):
    """A mission file is malformed; the message names the file and the line or field."""


def _e7_text(e7: int) -> str:
    """1e-7 degree integer -> exact decimal degrees with 7 decimals (e.g. -0.0000001)."""
    sign = "-" if e7 < 0 else ""
    whole, frac = divmod(abs(int(e7)), 10**7)
    return f"{sign}{whole}.{frac:07d}"


def _num_text(value: float) -> str:
    return repr(float(value)) if value != int(value) or abs(value) >= 1e15 else str(int(value))


# -- QGroundControl .plan --------------------------------------------------------------------
def plan_to_dict(mission: Mission) -> dict[str, Any]:
    """The ``.plan`` JSON object of a mission (module docstring)."""
    items = []
    first = mission.first_user_seq
    for i, item in enumerate(mission.user_items):
        param1 = item.param1
        if item.command == MavCmd.DO_JUMP:
            param1 = float(int(item.param1) - first + 1)     # seq -> doJumpId of the target
        positional = item.frame in _HAS_POSITION
        lat = item.latitude_deg if positional else 0.0     # the nearest double to e7 / 1e7: round(lat * 1e7) gives e7 back
        lon = item.longitude_deg if positional else 0.0
        entry: dict[str, Any] = {
            "type": "SimpleItem",
            "autoContinue": bool(item.autocontinue),
            "command": int(item.command),
            "doJumpId": i + 1,
            "frame": int(_TO_FILE_FRAME.get(item.frame, item.frame)),
            "params": [param1, item.param2, item.param3, item.param4, lat, lon, item.altitude_m],
        }
        if positional:
            entry.update({"AMSLAltAboveTerrain": None, "Altitude": item.altitude_m, "AltitudeMode": ALTITUDE_MODE_RELATIVE})
        items.append(entry)
    home = mission.planned_home
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavrelay",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_TYPE[mission.flavour],
            "vehicleType": VEHICLE_TYPE_FIXED_WING,
            "cruiseSpeed": mission.cruise_airspeed_mps,
            "hoverSpeed": 5,
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_m],
            "items": items,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


def _field(d: Any, key: str, path: str, source: str, kinds: tuple[type, ...], *, allow_bool: bool = False) -> Any:
    if not isinstance(d, dict):
        raise MissionFileError(f"{source}: field '{path}' should be a JSON object, found {type(d).__name__}")
    if key not in d:
        raise MissionFileError(f"{source}: field '{path}.{key}' is missing" if path else f"{source}: field '{key}' is missing")
    value = d[key]
    name = f"{path}.{key}" if path else key
    if (isinstance(value, bool) and not allow_bool) or not isinstance(value, kinds):
        raise MissionFileError(f"{source}: field '{name}' = {value!r}, expected {' or '.join(k.__name__ for k in kinds)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise MissionFileError(f"{source}: field '{name}' = {value!r}, expected a finite number")
    return value


def plan_from_dict(d: Any, source: str = "plan") -> Mission:
    """A mission from a ``.plan`` JSON object; :class:`MissionFileError` names the bad field."""
    if not isinstance(d, dict):
        raise MissionFileError(f"{source}: top level is {type(d).__name__}, expected a JSON object")
    if d.get("fileType") != "Plan":
        raise MissionFileError(f"{source}: field 'fileType' = {d.get('fileType')!r}, expected 'Plan'")
    version = _field(d, "version", "", source, (int,))
    if version != 1:
        raise MissionFileError(f"{source}: field 'version' = {version}, expected 1")
    m = _field(d, "mission", "", source, (dict,))
    firmware = _field(m, "firmwareType", "mission", source, (int,))
    flavours = {v: k for k, v in FIRMWARE_TYPE.items()}
    # other firmware types (e.g. 0 generic) follow the PX4 convention: no home item.
    flavour = flavours.get(firmware, Flavour.PX4)
    home_list = _field(m, "plannedHomePosition", "mission", source, (list,))
    if len(home_list) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in home_list):
        raise MissionFileError(f"{source}: field 'mission.plannedHomePosition' = {home_list!r}, expected [lat_deg, lon_deg, alt_m]")
    home = check_home(Home(float(home_list[0]), float(home_list[1]), float(home_list[2])), "mission.plannedHomePosition",
                      MissionFileError, what=f"{source}: field")
    cruise = float(_field(m, "cruiseSpeed", "mission", source, (int, float))) if "cruiseSpeed" in m else DEFAULT_CRUISE_AIRSPEED_MPS
    raw_items = _field(m, "items", "mission", source, (list,))
    if len(raw_items) + (flavour is Flavour.ARDUPILOT) > MISSION_ITEMS_MAX:
        raise MissionFileError(f"{source}: field 'mission.items' has {len(raw_items)} items, a mission at most "
                               f"{MISSION_ITEMS_MAX} (MISSION_COUNT's count is a uint16; ArduPilot's home is one of them)")
    items: list[MissionItem] = []
    jump_ids: dict[int, int] = {}
    jumps: list[tuple[int, str]] = []
    for i, entry in enumerate(raw_items):
        path = f"mission.items[{i}]"
        kind = _field(entry, "type", path, source, (str,))
        if kind != "SimpleItem":
            raise MissionFileError(f"{source}: field '{path}.type' = {kind!r}: only 'SimpleItem' is supported (expand complex items in QGC first)")
        command = _field(entry, "command", path, source, (int,))
        frame = _field(entry, "frame", path, source, (int,))
        auto = _field(entry, "autoContinue", path, source, (bool,), allow_bool=True)
        params = _field(entry, "params", path, source, (list,))
        if len(params) != 7:
            raise MissionFileError(f"{source}: field '{path}.params' has {len(params)} entries, expected 7")
        values = []
        for j, v in enumerate(params):
            if v is None and (j < 4 or frame not in _HAS_POSITION):
                v = 0.0      # QGC writes NaN ("not set") as null
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MissionFileError(f"{source}: field '{path}.params[{j}]' = {v!r}, expected a finite number")
            values.append(float(v))
        jump_id = entry.get("doJumpId", i + 1)
        if isinstance(jump_id, int) and not isinstance(jump_id, bool):
            jump_ids[jump_id] = i
        positional = frame in _HAS_POSITION
        try:
            item = MissionItem(
                command=command, frame=int(_FROM_FILE_FRAME.get(frame, frame)),
                param1=values[0], param2=values[1], param3=values[2], param4=values[3],
                latitude_e7=deg_to_e7(values[4]) if positional else 0,
                longitude_e7=deg_to_e7(values[5]) if positional else 0,
                altitude_m=values[6], autocontinue=auto,
            )
        except (MissionError, ValueError) as exc:
            raise MissionFileError(f"{source}: field '{path}': {exc}") from None
        if command == MavCmd.DO_JUMP:
            jumps.append((i, path))
        items.append(item)
    for i, path in jumps:
        target_id = int(items[i].param1)
        if target_id not in jump_ids:
            raise MissionFileError(f"{source}: field '{path}.params[0]' = {target_id}: no item has doJumpId {target_id}")
        items[i] = dataclasses.replace(items[i], param1=float(jump_ids[target_id]))
    try:
        return build_mission(items, flavour, home, cruise, user_jump_targets=True)
    except MissionError as exc:
        raise MissionFileError(f"{source}: {exc}") from None


def _read_text(path: Path, source: str) -> str:
    """The UTF-8 text of a mission file (planner.files.read_text_limited: a regular file of at
    most 64 MiB); :class:`MissionFileError` (prefixed ``source``) otherwise."""
    return read_text_limited(path, source, MissionFileError)


def write_plan(mission: Mission, path: str | Path) -> None:
    """Write a QGroundControl ``.plan`` file atomically."""
    atomic_write_text(path, json.dumps(plan_to_dict(mission), indent=4) + "\n")


def read_plan(path: str | Path) -> Mission:
    """Read a QGroundControl ``.plan`` file; :class:`MissionFileError` names what is wrong."""
    p = Path(path)
    source = f"plan file '{p}'"
    return plan_from_dict(parse_json_limited(_read_text(p, source), source, MissionFileError), source)


# -- QGC WPL 110 -------------------------------------------------------------------------------
_WPL_HEADER = "QGC WPL 110"
_WPL_FIELDS = ("index", "current", "frame", "command", "param1", "param2", "param3", "param4",
               "latitude", "longitude", "altitude", "autocontinue")


def waypoints_to_text(mission: Mission) -> str:
    """QGC WPL 110 text of a mission (index 0 is home in both flavours)."""
    file_items = list(mission.items) if mission.flavour is Flavour.ARDUPILOT else [home_item(mission.planned_home), *mission.items]
    shift = 0 if mission.flavour is Flavour.ARDUPILOT else 1
    lines = [_WPL_HEADER]
    for seq, item in enumerate(file_items):
        param1 = item.param1
        if item.command == MavCmd.DO_JUMP and seq > 0:
            param1 = item.param1 + shift
        frame = int(_TO_FILE_FRAME.get(item.frame, item.frame))
        fields = [str(seq), "1" if seq == 0 else "0", str(frame), str(int(item.command)),
                  _num_text(param1), _num_text(item.param2), _num_text(item.param3), _num_text(item.param4),
                  _e7_text(item.latitude_e7), _e7_text(item.longitude_e7), _num_text(item.altitude_m),
                  "1" if item.autocontinue else "0"]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def waypoints_from_text(text: str, *, flavour: Flavour | str = Flavour.ARDUPILOT, source: str = "waypoints",
                        cruise_airspeed_mps: float | None = None) -> Mission:
    """A mission from QGC WPL 110 text. Line 2 (index 0) is read as the home position; for
    ``px4`` it is dropped from the items. Errors name the line (1-based) and the field."""
    flavour = Flavour.parse(flavour)
    lines = text.splitlines()
    if not lines or lines[0].strip() != _WPL_HEADER:
        got = lines[0].strip() if lines else ""
        raise MissionFileError(f"{source} line 1: header {got!r}, expected {_WPL_HEADER!r}")
    count = sum(1 for line in lines[1:] if line.strip())
    if count - (flavour is Flavour.PX4) > MISSION_ITEMS_MAX:
        raise MissionFileError(f"{source}: {count} item lines, a mission at most {MISSION_ITEMS_MAX} items "
                               "(MISSION_COUNT's count is a uint16; line 2 is the home)")
    items: list[MissionItem] = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.strip().split("\t") if "\t" in line else line.split()
        if len(parts) != len(_WPL_FIELDS):
            raise MissionFileError(f"{source} line {lineno}: {len(parts)} fields, expected {len(_WPL_FIELDS)} ({', '.join(_WPL_FIELDS)})")
        vals: list[float] = []
        for name, part in zip(_WPL_FIELDS, parts):
            try:
                v = float(part)
            except ValueError:
                raise MissionFileError(f"{source} line {lineno}: field '{name}' = {part!r} is not a number") from None
            if not math.isfinite(v):
                raise MissionFileError(f"{source} line {lineno}: field '{name}' = {part!r} is not finite")
            vals.append(v)
        for name in ("index", "current", "frame", "command", "autocontinue"):
            v = vals[_WPL_FIELDS.index(name)]
            if v != int(v) or v < 0:
                raise MissionFileError(f"{source} line {lineno}: field '{name}' = {v!r}, expected a non-negative integer")
        if int(vals[0]) != len(items):
            raise MissionFileError(f"{source} line {lineno}: field 'index' = {int(vals[0])}, expected {len(items)} (indices count up from 0)")
        frame = int(vals[2])
        try:
            items.append(MissionItem(
                command=int(vals[3]), frame=int(_FROM_FILE_FRAME.get(frame, frame)),
                param1=vals[4], param2=vals[5], param3=vals[6], param4=vals[7],
                latitude_e7=deg_to_e7(vals[8]), longitude_e7=deg_to_e7(vals[9]), altitude_m=vals[10],
                autocontinue=bool(int(vals[11])),
            ))
        except (MissionError, ValueError) as exc:
            raise MissionFileError(f"{source} line {lineno}: {exc}") from None
    if not items:
        raise MissionFileError(f"{source}: no items after the header (index 0, the home position, is required)")
    home_line = items[0]
    home = check_home(Home(e7_to_deg(home_line.latitude_e7), e7_to_deg(home_line.longitude_e7), home_line.altitude_m),
                      "home", MissionFileError, what=f"{source} line 2 (index 0):")
    user = items[1:]
    if cruise_airspeed_mps is None:
        cruise_airspeed_mps = first_commanded_airspeed_mps(user)
    try:
        return build_mission(user, flavour, home, cruise_airspeed_mps, user_jump_targets=False, source_first_user_seq=1)
    except MissionError as exc:
        raise MissionFileError(f"{source}: {exc}") from None


def write_waypoints(mission: Mission, path: str | Path) -> None:
    """Write a QGC WPL 110 file atomically."""
    atomic_write_text(path, waypoints_to_text(mission))


def read_waypoints(path: str | Path, *, flavour: Flavour | str = Flavour.ARDUPILOT) -> Mission:
    """Read a QGC WPL 110 file (see :func:`waypoints_from_text`)."""
    p = Path(path)
    source = f"waypoints file '{p}'"
    return waypoints_from_text(_read_text(p, source), flavour=flavour, source=source)


def write_mission(mission: Mission, path: str | Path, *, format: str | None = None) -> Path:
    """Write ``mission`` as ``format`` ('plan' or 'waypoints'; default from the suffix)."""
    p = Path(path)
    fmt = format or ("waypoints" if p.suffix in (".waypoints", ".txt") else "plan")
    if fmt == "plan":
        write_plan(mission, p)
    elif fmt == "waypoints":
        write_waypoints(mission, p)
    else:
        raise MissionFileError(f"mission format {fmt!r}: expected 'plan' or 'waypoints'")
    return p


def read_mission(path: str | Path, *, flavour: Flavour | str = Flavour.ARDUPILOT) -> Mission:
    """Read a ``.plan`` (flavour from its firmwareType) or WPL 110 file (``flavour`` given),
    told apart by content."""
    p = Path(path)
    try:
        if not p.is_file():
            raise MissionFileError(f"mission file '{p}': {'not a regular file' if p.exists() else 'not found'}")
        with p.open("rb") as f:
            head = f.read(64).lstrip()    # enough to tell the formats apart; the reader reads the file
    except (OSError, ValueError) as exc:
        raise MissionFileError(f"mission file '{p}': cannot be read ({exc})") from None
    if head.startswith(b"QGC WPL"):
        return read_waypoints(p, flavour=flavour)
    return read_plan(p)
