"""uavrelay's own fixed-wing autopilot on a live JSBSim flight, as ArduPlane behaves on MAVLink.

:class:`LiveAutopilot` owns a :class:`flight_sim.live.LiveFlight` and decides its guidance from
the mode, the mission and the parameters (:mod:`mavlink_bridge.params`):

- Armed state: the vehicle starts disarmed, held at its launch point above home (the simulation
  does not advance; like a catapult hold). Arming starts (or resumes) the flight. Disarming in
  flight is refused (MAV_RESULT_FAILED) unless forced with param2 = 21196, as ArduPlane does;
  a forced disarm holds the simulation again.
- Modes, ArduPlane's custom mode numbers (ArduPlane/mode.h ``Mode::Number``): AUTO 10 flies
  the mission; RTL 11 returns to home at RTL_ALTITUDE and loiters there (WP_LOITER_RAD);
  LOITER 12 circles where it was at the switch, at its altitude. Other modes fail
  (MAV_RESULT_FAILED, as ArduPilot's ``set_mode`` refusing). AUTO without a mission fails.
- Mission execution as ArduPilot's AP_Mission: the do-commands between two navigation commands
  run when the next navigation command starts (DO_CHANGE_SPEED sets the airspeed, DO_JUMP jumps
  ``param2`` times, -1 for ever); NAV_WAYPOINT is reached within its acceptance radius (param2,
  else WP_RADIUS) or once past the plane through it normal to the leg; NAV_LOITER_UNLIM circles
  for ever, NAV_LOITER_TURNS for param1 turns, NAV_LOITER_TIME for param1 s (radius param3,
  else WP_LOITER_RAD; negative counter-clockwise) from joining the circle; NAV_RETURN_TO_LAUNCH
  switches to RTL; NAV_TAKEOFF counts as reached at once (the flight starts in the air);
  NAV_LAND loiters at the landing point (no landing is simulated). Other commands are skipped
  with a STATUSTEXT. After the last item: "Mission complete, changing mode to RTL".
  A position of 0, 0 means "here". Sequence numbers are the wire's (ArduPilot: home is 0 and
  never current). MISSION_ITEM_REACHED is sent for each navigation item completed.
- A mission uploaded in flight replaces the old one as ArduPilot does (:meth:`LiveAutopilot.set_mission`):
  in AUTO the active navigation command keeps flying its old target under its sequence number,
  and once it is reached the mission goes on from the next sequence number of the new mission
  (complete, RTL, if none is left); outside AUTO, entering AUTO resumes at the current sequence
  number of the new mission, or starts it from the first item if the new one is shorter.
  DO_JUMP counts survive an upload (they are reset only by a restart).
- The commanded airspeed is always within [AIRSPEED_MIN, AIRSPEED_MAX] (ArduPlane's limits);
  a DO_CHANGE_SPEED above AIRSPEED_MAX is ignored with a STATUSTEXT (stock ArduPlane ignores
  mission speeds above its limit, hence mission.param). A parameter set takes effect at the next
  guidance tick (airspeeds) or the next leg or loiter (radii, bank limit).

:meth:`LiveAutopilot.tick` runs one guidance tick; messages for the ground station (STATUSTEXT,
MISSION_CURRENT, MISSION_ITEM_REACHED) collect in :attr:`LiveAutopilot.outbox`.
"""

from __future__ import annotations

import math
from enum import IntEnum

from flight_sim.guidance import AIRSPEED_FLOOR_MARGIN
from flight_sim.live import LiveFlight
from planner.scenario import Home

from .geodesy import latlon_to_enu
from .link import mavlink2
from .mission_items import MavCmd, MavFrame, MissionItem
from .params import ParamStore

__all__ = ["PlaneMode", "LiveAutopilot", "FORCE_DISARM_MAGIC"]

FORCE_DISARM_MAGIC = 21196
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm in flight (common.xml)."""

_AMSL_FRAMES = {MavFrame.GLOBAL, MavFrame.GLOBAL_INT}
_RELATIVE_FRAMES = {MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT}
_LOITERS = {MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TURNS, MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LAND}


class PlaneMode(IntEnum):
    """ArduPlane's custom modes this vehicle flies (ArduPlane/mode.h)."""

    AUTO = 10
    RTL = 11
    LOITER = 12


class _Airspeed:
    """Guidance with the autopilot's current airspeed target (within the parameter limits and above
    the stall-protection floor) put into every command."""

    def __init__(self, inner, autopilot: "LiveAutopilot") -> None:
        self.inner = inner
        self.ap = autopilot

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def update(self, s):
        cmd = self.inner.update(s)
        return cmd._replace(airspeed_mps=max(self.ap.target_airspeed_mps(), self.ap.airspeed_floor_mps))


class LiveAutopilot:
    """Modes, arming, mission execution and parameters on a live flight (module docstring).

    ``items``: the mission in wire order (ArduPilot: home first). ``ardupilot``: the flavour's
    numbering (home item at 0, MISSION_CURRENT's total without it).
    """

    def __init__(self, flight: LiveFlight, home: Home, params: ParamStore, items=(), *, ardupilot: bool = True):
        self.flight = flight
        self.home = home
        self.params = params
        self.ardupilot = ardupilot
        self.armed = False
        self.mode = PlaneMode.LOITER
        self.outbox: list = []
        self.items: tuple[MissionItem, ...] = tuple(items)
        self.current = self._first_seq()
        self.mission_state = mavlink2.MISSION_STATE_NOT_STARTED if self._has_nav() else mavlink2.MISSION_STATE_NO_MISSION
        self.speed_mps: float | None = None   # DO_CHANGE_SPEED's, None: AIRSPEED_CRUISE
        self.reached: list[tuple[int, float, float, float]] = []   # (seq, t_s, east_m, north_m) of each item reached
        self._jumps: dict[int, int] = {}
        self._prev_target: tuple[float, float, float] | None = None
        self._nav: MissionItem | None = None
        self._loiter_started_s: float | None = None
        self._rtl_home = False
        self.airspeed_floor_mps = AIRSPEED_FLOOR_MARGIN * flight.stall_speed_mps if flight.stall_protected else 0.0
        self._set_guidance(self._loiter_here())

    # -- numbers ---------------------------------------------------------------------------------
    def _first_seq(self) -> int:
        return 1 if self.ardupilot else 0

    def _has_nav(self) -> bool:
        return any(it.is_nav or it.command == MavCmd.NAV_RETURN_TO_LAUNCH for it in self.items[self._first_seq():])

    @property
    def mission_total(self) -> int:
        """MISSION_CURRENT's total: the items without ArduPilot's home."""
        return max(len(self.items) - self._first_seq(), 0)

    def target_airspeed_mps(self) -> float:
        """DO_CHANGE_SPEED's airspeed (else AIRSPEED_CRUISE) within [AIRSPEED_MIN, AIRSPEED_MAX] [m/s]."""
        p = self.params
        v = self.speed_mps if self.speed_mps is not None else p["AIRSPEED_CRUISE"]
        return min(max(v, p["AIRSPEED_MIN"]), p["AIRSPEED_MAX"])

    def _bank(self) -> float:
        return math.radians(self.params["ROLL_LIMIT_DEG"])

    def _loiter_radius(self, item_radius_m: float = 0.0) -> tuple[float, bool]:
        r = item_radius_m if item_radius_m != 0 else self.params["WP_LOITER_RAD"]
        return max(abs(r), 10.0), r >= 0

    # -- messages --------------------------------------------------------------------------------
    def text(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        self.outbox.append(mavlink2.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50]))

    def mission_current_message(self):
        return mavlink2.MAVLink_mission_current_message(self.current, self.mission_total, self.mission_state, 0)

    # -- guidance --------------------------------------------------------------------------------
    def _set_guidance(self, inner) -> None:
        self.flight.guidance = _Airspeed(inner, self)

    def _here(self) -> tuple[float, float, float]:
        s = self.flight.state
        return s.east_m, s.north_m, s.up_m

    def _loiter_here(self):
        e, n, u = self._here()
        radius, cw = self._loiter_radius()
        return self.flight.loiter((e, n), radius, u, self.target_airspeed_mps(), self._bank(), clockwise=cw)

    def _item_position(self, item: MissionItem) -> tuple[float, float, float]:
        here = self._here()
        if item.latitude_e7 == 0 and item.longitude_e7 == 0:
            e, n = here[0], here[1]
        else:
            up_for_geo = item.altitude_m - self.home.alt_m if item.frame in _AMSL_FRAMES else item.altitude_m
            e, n = latlon_to_enu(item.latitude_deg, item.longitude_deg, up_for_geo, self.home)
        if item.frame in _AMSL_FRAMES:
            up = item.altitude_m - self.home.alt_m
        elif item.frame in _RELATIVE_FRAMES:
            up = item.altitude_m
        else:
            up = here[2]
        if up <= 0:
            up = here[2]
        return float(e), float(n), float(up)

    # -- commands from the ground ----------------------------------------------------------------
    def arm(self, arm: bool, force: bool = False) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM: its MAV_RESULT."""
        if arm:
            if not self.flight.ok:
                self.text(f"Arm: flight ended ({self.flight.status})", mavlink2.MAV_SEVERITY_CRITICAL)
                return mavlink2.MAV_RESULT_FAILED
            if not self.armed:
                self.armed = True
                self.text("Arming motors")
            return mavlink2.MAV_RESULT_ACCEPTED
        if self.armed and not force:
            self.text("Disarm: not allowed in flight (force with 21196)", mavlink2.MAV_SEVERITY_WARNING)
            return mavlink2.MAV_RESULT_FAILED
        if self.armed:
            self.armed = False
            self.text("Disarming motors (forced): simulation held")
        return mavlink2.MAV_RESULT_ACCEPTED

    def set_mode(self, custom_mode: int) -> int:
        """DO_SET_MODE / SET_MODE with an ArduPlane custom mode: its MAV_RESULT."""
        try:
            mode = PlaneMode(int(custom_mode))
        except ValueError:
            self.text(f"Mode {custom_mode} not available here (AUTO, RTL, LOITER)", mavlink2.MAV_SEVERITY_WARNING)
            return mavlink2.MAV_RESULT_FAILED
        if mode is PlaneMode.AUTO:
            if not self._has_nav():
                self.text("Mission: no navigation items, AUTO refused", mavlink2.MAV_SEVERITY_WARNING)
                return mavlink2.MAV_RESULT_FAILED
            if mode is not self.mode:
                self.mode = mode
                self._prev_target = self._here()
                if self.mission_state == mavlink2.MISSION_STATE_COMPLETE:
                    self.current = self._first_seq()
                    self._jumps.clear()
                self._start(self.current)
        elif mode is PlaneMode.RTL:
            self.mode = mode
            self._rtl()
        else:
            self.mode = mode
            self._set_guidance(self._loiter_here())
        self.text(f"Mode {self.mode.name}")
        self.outbox.append(self.mission_current_message())
        return mavlink2.MAV_RESULT_ACCEPTED

    def mission_start(self, first_seq: int = 0) -> int:
        """MAV_CMD_MISSION_START: AUTO from ``first_seq`` (0: the current item)."""
        if first_seq > 0:
            if not self._valid_seq(first_seq):
                return mavlink2.MAV_RESULT_DENIED
            self.current = first_seq
        if self.mode is PlaneMode.AUTO:
            self._prev_target = self._here()
            self._start(self.current)
            return mavlink2.MAV_RESULT_ACCEPTED
        return self.set_mode(PlaneMode.AUTO)

    def _valid_seq(self, seq: int) -> bool:
        return self._first_seq() <= seq < len(self.items)

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: True if ``seq`` exists."""
        if not self._valid_seq(seq):
            return False
        self.current = seq
        self._jumps.clear()
        if self.mission_state == mavlink2.MISSION_STATE_COMPLETE:
            self.mission_state = mavlink2.MISSION_STATE_NOT_STARTED
        if self.mode is PlaneMode.AUTO:
            self._prev_target = self._here()
            self._start(seq)
        self.outbox.append(self.mission_current_message())
        return True

    def change_speed(self, airspeed_mps: float) -> bool:
        """DO_CHANGE_SPEED (airspeed): False (ignored, STATUSTEXT) above AIRSPEED_MAX or not > 0;
        -1 or 0 returns to AIRSPEED_CRUISE."""
        if airspeed_mps in (-1.0, -2.0, 0.0):   # -1: "no change"/default (ArduPlane reverts to cruise)
            self.speed_mps = None
            return True
        if not airspeed_mps > 0 or airspeed_mps > self.params["AIRSPEED_MAX"]:
            self.text(f"Airspeed {airspeed_mps:.1f} m/s above AIRSPEED_MAX {self.params['AIRSPEED_MAX']:.1f}: ignored",
                      mavlink2.MAV_SEVERITY_WARNING)
            return False
        self.speed_mps = float(airspeed_mps)
        return True

    def set_mission(self, items) -> None:
        """A completed upload (or clear): replaces the mission as ArduPilot does.

        ArduPilot (read in ArduPilot/ardupilot: libraries/AP_Mission/AP_Mission.cpp at 000acc46,
        libraries/GCS_MAVLink/MissionItemProtocol.cpp at 018d33dc and
        MissionItemProtocol_Waypoints.cpp at 08b63b03): MissionItemProtocol::handle_mission_count
        truncates the stored mission to the new count and handle_mission_item replaces
        (``replace_cmd``) or appends (``add_cmd``) each item in place; nothing resets the
        running mission. AP_Mission::replace_cmd: "replacing the current active command will
        have no effect until the command is restarted" (the active ``_nav_cmd`` is a copy), and
        AP_Mission::update, once ``verify_command(_nav_cmd)`` holds, calls
        ``advance_current_nav_cmd()``, which reads on from ``_nav_cmd.index + 1`` of the stored
        (new) mission and calls ``complete()`` if no navigation command is left (ArduPlane:
        "Mission complete, changing mode to RTL"). AP_Mission::resume (entering AUTO) re-reads
        ``_nav_cmd.index`` from storage ("ensure cache coherence") and, if that index is beyond
        the new mission, ``start()``s from the first command (resetting the jump counts).
        MissionItemProtocol_Waypoints::complete sends "Flight plan received".
        """
        self.items = tuple(items)
        flying = self.mode is PlaneMode.AUTO and self.mission_state == mavlink2.MISSION_STATE_ACTIVE and self._nav is not None
        if flying:
            # the active command flies on (its cached copy, self._nav); tick() advances into the new items
            self.text("Flight plan received")
            return
        if not self._has_nav():
            self.mission_state = mavlink2.MISSION_STATE_NO_MISSION
            self.current = 0
            if self.mode is PlaneMode.AUTO:
                self.mode = PlaneMode.LOITER
                self._set_guidance(self._loiter_here())
                self.text("Mission cleared: LOITER")
            return
        if not self._valid_seq(self.current):   # resume() cannot read the index: start() from the first
            self.current = self._first_seq()
            self._jumps.clear()
        if self.mode is PlaneMode.AUTO:
            self._start(self.current)
        elif self.mission_state == mavlink2.MISSION_STATE_NO_MISSION:
            self.mission_state = mavlink2.MISSION_STATE_NOT_STARTED
        # a stopped (ACTIVE outside AUTO) or completed mission keeps its state: AUTO resumes or restarts it
        self.text("Flight plan received")

    # -- mission execution -----------------------------------------------------------------------
    def _start(self, seq: int) -> None:
        """Run the do-commands from ``seq`` up to the next navigation command and start it."""
        guard = 0
        i = seq
        while i < len(self.items):
            guard += 1
            if guard > 4 * len(self.items) + 10:
                self.text("Mission: DO_JUMP loop without navigation items", mavlink2.MAV_SEVERITY_WARNING)
                break
            item = self.items[i]
            if item.command == MavCmd.DO_JUMP:
                target, repeat = int(item.param1), int(item.param2)
                done = self._jumps.get(i, 0)
                if (repeat < 0 or done < repeat) and self._valid_seq(target):
                    self._jumps[i] = done + 1
                    i = target
                else:
                    i += 1
                continue
            if item.command == MavCmd.DO_CHANGE_SPEED:
                if int(item.param1) in (0, 1):   # airspeed (1: ground speed, flown as airspeed)
                    self.change_speed(item.param2)
                i += 1
                continue
            if item.command == MavCmd.NAV_RETURN_TO_LAUNCH:
                self.current = i
                self._reach(i)
                self.mode = PlaneMode.RTL
                self.mission_state = mavlink2.MISSION_STATE_COMPLETE
                self._rtl()
                self.text("Mode RTL")
                return
            if item.is_nav:
                self.current = i
                self._nav = item
                self.mission_state = mavlink2.MISSION_STATE_ACTIVE
                self._begin_nav(item)
                self.outbox.append(self.mission_current_message())
                return
            self.text(f"Mission item {i}: command {item.command} not supported, skipped", mavlink2.MAV_SEVERITY_WARNING)
            i += 1
        self._complete()

    def _begin_nav(self, item: MissionItem) -> None:
        target = self._item_position(item)
        self._loiter_started_s = None
        if item.command == MavCmd.NAV_TAKEOFF:
            self._set_guidance(self._loiter_here())
            return
        if item.command in _LOITERS:
            radius, cw = self._loiter_radius(item.param3 if item.command != MavCmd.NAV_LAND else 0.0)
            self._set_guidance(self.flight.loiter(target[:2], radius, target[2], self.target_airspeed_mps(), self._bank(),
                                                  clockwise=cw))
            if item.command == MavCmd.NAV_LAND:
                self.text("Land: not simulated, loitering at the landing point", mavlink2.MAV_SEVERITY_WARNING)
            return
        start = self._prev_target or self._here()
        radius = item.param2 if item.command == MavCmd.NAV_WAYPOINT and item.param2 > 0 else self.params["WP_RADIUS"]
        self._set_guidance(self.flight.leg(start, target, self.target_airspeed_mps(), radius, self._bank()))
        self._target = target

    def _reach(self, seq: int) -> None:
        snap = self.flight.snapshot()
        self.reached.append((seq, snap.t_s, snap.east_m, snap.north_m))
        self.outbox.append(("position",))   # the vehicle sends a fresh position just before the reached message
        self.outbox.append(mavlink2.MAVLink_mission_item_reached_message(seq))

    def _complete(self) -> None:
        self.mission_state = mavlink2.MISSION_STATE_COMPLETE
        self.mode = PlaneMode.RTL
        self.text("Mission complete, changing mode to RTL")
        self._rtl()
        self.outbox.append(self.mission_current_message())

    def _rtl(self) -> None:
        here = self._here()
        alt = self.params["RTL_ALTITUDE"]
        radius, cw = self._loiter_radius()
        self._set_guidance(self.flight.loiter((0.0, 0.0), radius, alt if alt > 0 else here[2], self.target_airspeed_mps(),
                                              self._bank(), clockwise=cw))

    def _nav_done(self) -> bool:
        item, g = self._nav, self.flight.guidance.inner
        if item is None:
            return False
        if item.command == MavCmd.NAV_TAKEOFF:
            return True
        if item.command in (MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LAND):
            return False
        s = self.flight.state
        if item.command in (MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LOITER_TURNS):
            if self._loiter_started_s is None:
                if s is not None and g.on_circle(s):
                    self._loiter_started_s = s.t_s
                return False
            if item.command == MavCmd.NAV_LOITER_TIME:
                return s.t_s - self._loiter_started_s >= item.param1
            return g.swept_rad() >= 2 * math.pi * max(item.param1, 0.0)
        return g.done

    def tick(self) -> bool:
        """One guidance tick of the flight (armed only) and the mission logic after it; False once
        the flight has failed (then disarmed, with a critical STATUSTEXT)."""
        if not self.armed:
            return self.flight.ok
        if not self.flight.step():
            self.armed = False
            self.text(f"Flight {self.flight.status}"[:50], mavlink2.MAV_SEVERITY_CRITICAL)
            return False
        if self.mode is PlaneMode.AUTO and self.mission_state == mavlink2.MISSION_STATE_ACTIVE and self._nav_done():
            seq = self.current
            nav = self._nav
            if nav is not None and nav.command == MavCmd.NAV_WAYPOINT:
                s = self.flight.state
                self.text(f"Reached waypoint #{seq} dist {math.hypot(s.east_m - self._target[0], s.north_m - self._target[1]):.0f}m")
            self._reach(seq)
            self._prev_target = self._item_position(nav) if nav is not None and nav.command == MavCmd.NAV_WAYPOINT else None
            self._nav = None
            self._start(seq + 1)
        return True
