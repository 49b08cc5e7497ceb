"""MAVLink mission items and missions built from the planner's thinned waypoints.

A :class:`MissionItem` is one MISSION_ITEM_INT as it travels on the wire (latitude and longitude
in integers of 1e-7 degree, rounded), with keyword-only construction and named constructors
that carry units and frames (:func:`waypoint_item`, :func:`takeoff_item`,
:func:`change_speed_item`, :func:`do_jump_item`, :func:`home_item`). A :class:`Mission` is the
item list in wire order (``seq`` = index) plus its flavour:

- ``ardupilot``: sequence 0 is the home position (NAV_WAYPOINT in MAV_FRAME_GLOBAL, altitude
  above mean sea level), as ArduPilot stores and reports it; uploads overwrite it, ArduPilot
  then uses its own home.
- ``px4``: no home item; sequence 0 is the first real item.

:func:`mission_from_plan` turns a :class:`planner.waypoints.WaypointPlan` into a mission:
positional items in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT with the altitude relative to home taken
directly from the planned ``up_m`` (mavlink_bridge.geodesy explains why not from the ENU
transform), a DO_CHANGE_SPEED (airspeed) before every leg whose airspeed differs from the one
last commanded, an optional NAV_TAKEOFF, and for periodic plans an optional DO_JUMP back to the
start of the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum, IntEnum

from planner.errors import InputError
from planner.scenario import MAX_POSITION_M, MAX_SPEED_MPS, Home
from planner.waypoints import Waypoint, WaypointPlan

from .geodesy import deg_to_e7, e7_to_deg, enu_to_latlon, latlon_to_enu

__all__ = [
    "MavCmd",
    "MavFrame",
    "Flavour",
    "MissionItem",
    "Mission",
    "MissionError",
    "waypoint_item",
    "takeoff_item",
    "change_speed_item",
    "do_jump_item",
    "home_item",
    "mission_from_plan",
    "mission_waypoints_enu",
    "build_mission",
    "waypoint_plan_from_mission",
    "DEFAULT_CRUISE_AIRSPEED_MPS",
    "first_commanded_airspeed_mps",
    "home_for",
    "MISSION_ITEMS_MAX",
]

MISSION_ITEMS_MAX = 65535
"""The most items a mission may have (ArduPilot's home included): MISSION_COUNT's ``count`` is a
uint16 (common.xml), so no longer mission can travel; a file or a plan with more is refused."""

DEFAULT_CRUISE_AIRSPEED_MPS = 15.0
"""Cruise airspeed [m/s] of a mission that commands none (QGC's cruiseSpeed when unknown)."""


class MissionError(InputError):
    """A mission or a mission item breaks a rule; the message says which item and why."""


class MavCmd(IntEnum):
    """The MAV_CMD values this package writes or reads (MAVLink common.xml)."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178


class MavFrame(IntEnum):
    """MAV_FRAME values used by mission items."""

    GLOBAL = 0                    # altitude above mean sea level (ArduPilot's home item)
    MISSION = 2                   # no position (DO_* commands)
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6   # altitude relative to home: every positional item we write


NAV_COMMANDS = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TURNS,
                          MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LAND, MavCmd.NAV_TAKEOFF})
RELATIVE_FRAMES = frozenset({MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})


class Flavour(str, Enum):
    """Which autopilot's mission conventions to follow."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"

    @staticmethod
    def parse(value: "Flavour | str") -> "Flavour":
        try:
            return Flavour(value)
        except ValueError:
            raise MissionError(f"mission flavour {value!r}: expected 'ardupilot' or 'px4'") from None


@dataclass(frozen=True, kw_only=True)
class MissionItem:
    """One mission item exactly as MISSION_ITEM_INT carries it (without seq and targets).

    ``latitude_e7``/``longitude_e7`` are MISSION_ITEM_INT ``x``/``y`` [1e-7 deg];
    ``altitude_m`` is ``z`` [m] in the item's ``frame`` (relative to home for
    GLOBAL_RELATIVE_ALT(_INT), above mean sea level for GLOBAL(_INT)); ``param1..param4``
    are the command's parameters (MAV_CMD in common.xml; the named constructors say which is
    which). Items without a position have x = y = z = 0.
    """

    command: int
    frame: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    latitude_e7: int = 0
    longitude_e7: int = 0
    altitude_m: float = 0.0
    autocontinue: bool = True

    def __post_init__(self) -> None:
        for name in ("command", "frame"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
                raise MissionError(f"mission item: {name} = {value!r}, expected an integer in 0..65535")
            object.__setattr__(self, name, int(value))
        object.__setattr__(self, "autocontinue", bool(self.autocontinue))
        for name in ("param1", "param2", "param3", "param4", "altitude_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise MissionError(f"mission item (command {self.command}): {name} = {value!r}, expected a finite number")
            object.__setattr__(self, name, float(value))
        for name in ("latitude_e7", "longitude_e7"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or abs(value) > 2**31 - 1:
                raise MissionError(f"mission item (command {self.command}): {name} = {value!r}, expected an int32")
        if abs(self.latitude_e7) > 90 * 10**7:
            raise MissionError(f"mission item (command {self.command}): latitude {self.latitude_deg} deg outside [-90, 90]")
        if abs(self.longitude_e7) > 180 * 10**7:
            raise MissionError(f"mission item (command {self.command}): longitude {self.longitude_deg} deg outside [-180, 180]")

    @property
    def latitude_deg(self) -> float:
        return e7_to_deg(self.latitude_e7)

    @property
    def longitude_deg(self) -> float:
        return e7_to_deg(self.longitude_e7)

    @property
    def is_nav(self) -> bool:
        """True for commands with a position the vehicle flies to."""
        return self.command in NAV_COMMANDS

    @property
    def relative_altitude_m(self) -> float:
        """Altitude above home [m]; only for items in a relative-altitude frame."""
        if self.frame not in RELATIVE_FRAMES:
            raise MissionError(f"mission item (command {self.command}) is in frame {self.frame}, not relative to home")
        return self.altitude_m

    @property
    def acceptance_radius_m(self) -> float:
        """NAV_WAYPOINT param2 [m]: the vehicle counts the waypoint reached within this distance."""
        if self.command != MavCmd.NAV_WAYPOINT:
            raise MissionError(f"mission item (command {self.command}) is not a NAV_WAYPOINT")
        return self.param2

    @property
    def airspeed_mps(self) -> float:
        """DO_CHANGE_SPEED param2 [m/s] (param1 = 0: airspeed)."""
        if self.command != MavCmd.DO_CHANGE_SPEED:
            raise MissionError(f"mission item (command {self.command}) is not a DO_CHANGE_SPEED")
        return self.param2

    def same_on_wire(self, other: "MissionItem") -> bool:
        """Equal after MISSION_ITEM_INT's float32 fields (params, z) are rounded to float32."""
        import numpy as np

        f32 = lambda v: float(np.float32(v))  # noqa: E731
        return (
            self.command == other.command and self.frame == other.frame
            and self.latitude_e7 == other.latitude_e7 and self.longitude_e7 == other.longitude_e7
            and bool(self.autocontinue) == bool(other.autocontinue)
            and all(f32(getattr(self, p)) == f32(getattr(other, p)) for p in ("param1", "param2", "param3", "param4", "altitude_m"))
        )


def waypoint_item(latitude_deg: float, longitude_deg: float, relative_altitude_m: float, *,
                  acceptance_radius_m: float = 0.0, pass_radius_m: float = 0.0, hold_s: float = 0.0) -> MissionItem:
    """NAV_WAYPOINT in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT.

    param1 hold time [s], param2 acceptance radius [m], param3 pass radius [m] (0: fly through),
    param4 yaw [deg] (0; fixed-wings ignore it). Latitude/longitude rounded to 1e-7 degree.
    """
    if acceptance_radius_m < 0 or hold_s < 0:
        raise MissionError(f"waypoint: acceptance_radius_m = {acceptance_radius_m}, hold_s = {hold_s}; expected >= 0")
    return MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
                       param1=hold_s, param2=acceptance_radius_m, param3=pass_radius_m, param4=0.0,
                       latitude_e7=deg_to_e7(latitude_deg), longitude_e7=deg_to_e7(longitude_deg),
                       altitude_m=relative_altitude_m)


def takeoff_item(latitude_deg: float, longitude_deg: float, relative_altitude_m: float, *,
                 pitch_deg: float = 15.0) -> MissionItem:
    """NAV_TAKEOFF (fixed-wing: param1 minimum pitch [deg]) climbing to ``relative_altitude_m``."""
    return MissionItem(command=MavCmd.NAV_TAKEOFF, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, param1=pitch_deg,
                       latitude_e7=deg_to_e7(latitude_deg), longitude_e7=deg_to_e7(longitude_deg),
                       altitude_m=relative_altitude_m)


def change_speed_item(airspeed_mps: float) -> MissionItem:
    """DO_CHANGE_SPEED: param1 = 0 (airspeed), param2 speed [m/s], param3 = -1 (throttle unchanged)."""
    if not airspeed_mps > 0:
        raise MissionError(f"change speed: airspeed_mps = {airspeed_mps}, expected > 0")
    return MissionItem(command=MavCmd.DO_CHANGE_SPEED, frame=MavFrame.MISSION, param1=0.0, param2=airspeed_mps, param3=-1.0)


def do_jump_item(target_seq: int, repeat_count: int) -> MissionItem:
    """DO_JUMP: param1 target sequence number (in the flavour's numbering), param2 repeats
    (-1: for ever, ArduPilot)."""
    if target_seq < 0 or repeat_count < -1:
        raise MissionError(f"do jump: target_seq = {target_seq}, repeat_count = {repeat_count}; expected >= 0 and >= -1")
    return MissionItem(command=MavCmd.DO_JUMP, frame=MavFrame.MISSION, param1=float(target_seq), param2=float(repeat_count))


def home_item(home: Home) -> MissionItem:
    """ArduPilot's sequence 0: NAV_WAYPOINT at home, MAV_FRAME_GLOBAL, altitude AMSL [m]."""
    return MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL,
                       latitude_e7=deg_to_e7(home.lat_deg), longitude_e7=deg_to_e7(home.lon_deg), altitude_m=home.alt_m)


@dataclass(frozen=True)
class Mission:
    """A mission in wire order (``items[i]`` has seq i) for one flavour.

    ``planned_home`` is the home the positions were computed around (QGC's
    plannedHomePosition); ``cruise_airspeed_mps`` is the first commanded airspeed (QGC's
    cruiseSpeed) [m/s].
    """

    items: tuple[MissionItem, ...]
    flavour: Flavour
    planned_home: Home = field(default_factory=Home)
    cruise_airspeed_mps: float = DEFAULT_CRUISE_AIRSPEED_MPS

    def __post_init__(self) -> None:
        object.__setattr__(self, "items", tuple(self.items))
        object.__setattr__(self, "flavour", Flavour.parse(self.flavour))
        if len(self.items) > MISSION_ITEMS_MAX:
            raise MissionError(f"mission: {len(self.items)} items, at most {MISSION_ITEMS_MAX} (MISSION_COUNT's count is a uint16)")
        cruise = self.cruise_airspeed_mps
        if isinstance(cruise, bool) or not isinstance(cruise, (int, float)) or not 0 < cruise <= MAX_SPEED_MPS:
            raise MissionError(f"mission: cruise airspeed {cruise!r} m/s, expected a number in (0, {MAX_SPEED_MPS:g}] "
                               "(planner.scenario.MAX_SPEED_MPS)")
        for i, item in enumerate(self.items):
            if not isinstance(item, MissionItem):
                raise MissionError(f"mission item {i}: {type(item).__name__}, expected MissionItem")
            if item.command == MavCmd.DO_JUMP and not 0 <= item.param1 < len(self.items):
                raise MissionError(f"mission item {i}: DO_JUMP target {item.param1:g} outside 0..{len(self.items) - 1}")

    @property
    def first_user_seq(self) -> int:
        """Sequence number of the first item after ArduPilot's home item (0 for PX4)."""
        return 1 if self.flavour is Flavour.ARDUPILOT and self.items else 0

    @property
    def user_items(self) -> tuple[MissionItem, ...]:
        """The items without ArduPilot's home item (what a .plan file lists)."""
        return self.items[self.first_user_seq:]

    def with_flavour(self, flavour: Flavour | str) -> "Mission":
        """The same mission in another flavour (home item added or removed, DO_JUMP targets moved)."""
        flavour = Flavour.parse(flavour)
        if flavour is self.flavour:
            return self
        return build_mission(self.user_items, flavour, self.planned_home, self.cruise_airspeed_mps, user_jump_targets=False,
                             source_first_user_seq=self.first_user_seq)


def first_commanded_airspeed_mps(items, default_mps: float = DEFAULT_CRUISE_AIRSPEED_MPS) -> float:
    """param2 [m/s] of the first DO_CHANGE_SPEED with a positive speed in ``items``, else
    ``default_mps``: the cruise airspeed of a mission read from items alone (WPL 110, a download)."""
    return next((it.param2 for it in items if it.command == MavCmd.DO_CHANGE_SPEED and it.param2 > 0), default_mps)


def home_for(mission: "Mission | None", home: Home | None = None) -> Home:
    """``home`` if given, else the mission's planned home, else planner.scenario.Home(): the
    origin telemetry and the vehicle report positions around."""
    if home is not None:
        return home
    return mission.planned_home if mission is not None else Home()


def build_mission(user_items, flavour: Flavour | str, planned_home: Home, cruise_airspeed_mps: float, *,
                  user_jump_targets: bool, source_first_user_seq: int = 0) -> Mission:
    """Assemble a mission from the items after home, renumbering DO_JUMP targets.

    With ``user_jump_targets`` True, DO_JUMP param1 is an index into ``user_items`` (0-based);
    otherwise it is a sequence number in a mission whose first user item had
    ``source_first_user_seq``.
    """
    flavour = Flavour.parse(flavour)
    offset = 1 if flavour is Flavour.ARDUPILOT else 0
    out = [home_item(planned_home)] if flavour is Flavour.ARDUPILOT else []
    for i, item in enumerate(user_items):
        if item.command == MavCmd.DO_JUMP:
            user_index = int(item.param1) - (0 if user_jump_targets else source_first_user_seq)
            if not 0 <= user_index < len(user_items):
                raise MissionError(f"mission item {i + offset}: DO_JUMP target {item.param1:g} is not an item of the mission")
            item = do_jump_item(user_index + offset, int(item.param2))
        out.append(item)
    return Mission(tuple(out), flavour, planned_home, cruise_airspeed_mps)


def mission_from_plan(plan: WaypointPlan, home: Home, *, flavour: Flavour | str = Flavour.ARDUPILOT,
                      takeoff: bool = False, takeoff_pitch_deg: float = 15.0, loop: bool = False,
                      loop_repeats: int = -1, speed_step_mps: float = 0.5) -> Mission:
    """The mission a fixed-wing flies for a thinned plan.

    Items (after ArduPilot's home item): optionally NAV_TAKEOFF above home to the first
    waypoint's altitude; then for each waypoint k a DO_CHANGE_SPEED(airspeed_mps of k) when it
    differs by at least ``speed_step_mps`` [m/s] from the airspeed last commanded (always
    before the first waypoint), and NAV_WAYPOINT k at
    ``enu_to_latlon(east_m, north_m, up_m, home)`` with relative altitude ``up_m`` and the
    plan's acceptance radius; with ``loop`` (periodic plans only) a DO_JUMP back to the first
    item after the takeoff, repeated ``loop_repeats`` times (-1: for ever).
    """
    flavour = Flavour.parse(flavour)
    wps = plan.waypoints
    if not wps:
        raise MissionError("mission from plan: the waypoint plan has no waypoints")
    if loop and not plan.periodic:
        raise MissionError("mission from plan: loop = True needs a periodic plan (plan.periodic is False)")
    if speed_step_mps < 0:
        raise MissionError(f"mission from plan: speed_step_mps = {speed_step_mps}, expected >= 0")
    east = [w.east_m for w in wps]
    north = [w.north_m for w in wps]
    up = [w.up_m for w in wps]
    for k, w in enumerate(wps):
        _check_local(k, w.east_m, w.north_m, "mission from plan")
    lat, lon = enu_to_latlon(east, north, up, home)
    items: list[MissionItem] = []
    if takeoff:
        items.append(takeoff_item(home.lat_deg, home.lon_deg, wps[0].up_m, pitch_deg=takeoff_pitch_deg))
    loop_start = len(items)
    commanded = None
    for k, w in enumerate(wps):
        if commanded is None or abs(w.airspeed_mps - commanded) >= max(speed_step_mps, 1e-9):
            items.append(change_speed_item(w.airspeed_mps))
            commanded = w.airspeed_mps
        items.append(waypoint_item(float(lat[k]), float(lon[k]), w.up_m, acceptance_radius_m=plan.acceptance_radius_m))
    if loop:
        items.append(do_jump_item(loop_start, loop_repeats))
    return build_mission(items, flavour, home, float(wps[0].airspeed_mps), user_jump_targets=True)


def _check_local(k: int, east_m: float, north_m: float, what: str) -> None:
    """Refuse a waypoint outside the local frame (:data:`planner.scenario.MAX_POSITION_M`)."""
    if not (math.isfinite(east_m) and math.isfinite(north_m)) or max(abs(east_m), abs(north_m)) > MAX_POSITION_M:
        raise MissionError(f"{what}: waypoint {k} at east {east_m:.6g} m, north {north_m:.6g} m is farther than "
                           f"{MAX_POSITION_M:g} m from home in east or north (planner.scenario.MAX_POSITION_M)")


def mission_waypoints_enu(mission: Mission, home: Home | None = None):
    """East, north [m] and relative altitude [m] of the positions the mission flies to.

    Returns ``(seq, east_m, north_m, up_m)`` lists for NAV items with a position in a relative
    frame, without ArduPilot's home and without NAV_TAKEOFF (a fixed-wing climbs out on its
    launch heading; its position is not a waypoint). Used by the simulated vehicle to tell which
    item the flight is heading for, and by :func:`waypoint_plan_from_mission`.
    """
    home = home_for(mission, home)
    seqs, lats, lons, alts = [], [], [], []
    for seq, item in enumerate(mission.items):
        if (seq < mission.first_user_seq or not item.is_nav or item.command == MavCmd.NAV_TAKEOFF
                or item.frame not in RELATIVE_FRAMES):
            continue
        seqs.append(seq)
        lats.append(item.latitude_deg)
        lons.append(item.longitude_deg)
        alts.append(item.altitude_m)
    if not seqs:
        return [], [], [], []
    e, n = latlon_to_enu(lats, lons, alts, home)
    return seqs, [float(x) for x in e], [float(x) for x in n], alts


def waypoint_plan_from_mission(mission: Mission, *, bank_limit_deg: float = 30.0, g_mps2: float = 9.81,
                               home: Home | None = None) -> WaypointPlan:
    """The waypoints a mission flies, as the planner's WaypointPlan (for flight_sim's mission
    mode, which cannot import this package): the inverse of :func:`mission_from_plan`.

    Positions come from the positional items in relative frames (mission_waypoints_enu, around
    ``home`` or the mission's planned home); each waypoint's airspeed is the last DO_CHANGE_SPEED
    before it (the mission's cruise airspeed before any); ``periodic`` is whether the mission
    ends with a DO_JUMP; ``t_s`` accumulates leg length / airspeed. The polyline is the plan
    itself, so ``tolerance_m`` and ``max_cross_track_m`` are 0; ``turn_radius_m`` of a leg is
    ``V^2 / (g tan(bank))`` at its airspeed and ``spacing_met`` says whether every leg is longer.
    """
    seqs, east, north, up = mission_waypoints_enu(mission, home)
    if not seqs:
        raise MissionError("mission has no positional items in a relative-altitude frame to fly")
    for k, seq in enumerate(seqs):
        _check_local(seq, east[k], north[k], "mission to fly")
    speeds, accept = [], []
    current = mission.cruise_airspeed_mps
    wanted = set(seqs)
    for seq, item in enumerate(mission.items):
        if item.command == MavCmd.DO_CHANGE_SPEED and item.param2 > 0:
            if item.param2 > MAX_SPEED_MPS:
                raise MissionError(f"mission to fly: item {seq} DO_CHANGE_SPEED {item.param2:g} m/s, at most {MAX_SPEED_MPS:g} m/s "
                                   "(planner.scenario.MAX_SPEED_MPS)")
            current = item.param2
        if seq in wanted:
            speeds.append(current)
            accept.append(item.param2 if item.command == MavCmd.NAV_WAYPOINT else 0.0)
    periodic = bool(mission.items) and mission.items[-1].command == MavCmd.DO_JUMP
    tan_bank = math.tan(math.radians(bank_limit_deg))
    waypoints, t, legs = [], 0.0, []
    for k in range(len(seqs)):
        radius = speeds[k] ** 2 / (g_mps2 * tan_bank)
        if k > 0:
            leg = math.hypot(east[k] - east[k - 1], north[k] - north[k - 1])
            legs.append((leg, radius))
            t += leg / speeds[k]
        waypoints.append(Waypoint(east[k], north[k], up[k], speeds[k], t, k, radius if (k > 0 or periodic) else 0.0, 0.0))
    if periodic and len(seqs) > 1:
        legs.append((math.hypot(east[0] - east[-1], north[0] - north[-1]), speeds[0] ** 2 / (g_mps2 * tan_bank)))
    radii = [w.turn_radius_m for w in waypoints if w.turn_radius_m > 0] or [0.0]
    positive = [a for a in accept if a > 0]
    return WaypointPlan(
        waypoints=tuple(waypoints), periodic=periodic, bank_limit_rad=math.radians(bank_limit_deg),
        min_spacing_m=min(radii), tolerance_m=0.0, max_cross_track_m=0.0,
        acceptance_radius_m=min(positive) if positive else 0.0, tolerance_met=True,
        spacing_met=all(leg >= r for leg, r in legs), min_leg_m=min((leg for leg, _ in legs), default=0.0),
    )
