"""A live JSBSim flight, stepped by its caller one guidance tick at a time (the MAVLink vehicle of
``uavrelay serve``), with the same set-up, trim, inner loops, failure checks and energy meter as
:func:`flight_sim.fly.fly` (:func:`flight_sim.fly.trimmed_model`, :func:`~flight_sim.fly.inner_loops`,
:class:`~flight_sim.fly.FlightLoop`, :func:`~flight_sim.fly.log_from_rows`,
:func:`~flight_sim.fly.measured_energy`).

:class:`LiveFlight` starts trimmed straight and level above home; its guidance is whatever the
caller sets (:attr:`LiveFlight.guidance`): :class:`LegGuidance` to fly one leg to a waypoint
(flight_sim.guidance.MissionGuidance's L1 law, acceptance radius and "passed the waypoint" test)
or :class:`LoiterGuidance` to circle a point. :meth:`LiveFlight.advance_to` steps until a
simulated time; the caller paces it against its clock. Every tick is logged as fly() logs it, so
:meth:`LiveFlight.log` is a flight.parquet and :meth:`LiveFlight.energy` the measured energies.

The electrical energy drawn from the battery, :attr:`LiveFlight.electrical_J`, is the running
trapezoid of the logged electrical power (net: a windmilling propeller's regeneration counts
negative), the same sum the flight log's ``electrical`` energy is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.waypoints import Waypoint, WaypointPlan

from .energy_meter import MeasuredEnergy, electrical_power_W
from .fly import WIND_RAMP_S, FlightLoop, TrimFailure, inner_loops, log_from_rows, measured_energy, trimmed_model
from .flight_log import FlightLog
from .guidance import (
    AIRSPEED_FLOOR_MARGIN,
    BANK_HARD_LIMIT_RAD,
    AircraftState,
    GuidanceCommand,
    MissionGuidance,
    bank_limit_rad,
    drag_and_alpha,
)
from .jsbsim_boundary import DEFAULT_DT_S, StateSample, state_columns

__all__ = ["LiveFlight", "LiveFlightError", "LegGuidance", "LoiterGuidance", "LiveSnapshot", "TrimFailure"]

class LiveFlightError(InputError):
    """A live flight cannot start with these options (the message names the option and the rule)."""


class LegGuidance:
    """Fly the leg from ``start`` to ``target`` (east, north, up [m]) at ``airspeed_mps``.

    flight_sim.guidance.MissionGuidance on a two-waypoint plan: L1 lateral guidance, bank limited
    to ``bank_limit_rad`` and the stall-aware limit; :attr:`done` once within
    ``acceptance_radius_m`` of the target or past the plane through it normal to the leg (as
    ArduPlane's waypoint test). ``distance_m(state)`` is the distance to the target [m].
    """

    def __init__(self, start: tuple[float, float, float], target: tuple[float, float, float], airspeed_mps: float,
                 acceptance_radius_m: float, bank_limit: float, params: Any, g_mps2: float,
                 stall_speed_1g_mps: float | None) -> None:
        sx, sy, _ = start
        tx, ty, tz = target
        if math.hypot(tx - sx, ty - sy) < 1.0:   # a leg needs a direction: start 1 m behind the target
            sx, sy = tx - 1.0, ty
        wps = (Waypoint(sx, sy, tz, airspeed_mps, 0.0, 0), Waypoint(tx, ty, tz, airspeed_mps, 0.0, 1))
        # MissionGuidance limits the bank to 1.5 x the plan's bank limit (its turn-spacing limit)
        plan = WaypointPlan(wps, False, bank_limit / 1.5, 0.0, 0.0, 0.0, acceptance_radius_m)
        self._g = MissionGuidance(plan, params, g_mps2, stall_speed_1g_mps=stall_speed_1g_mps)
        self.target = target
        self.airspeed_mps = airspeed_mps
        self.acceptance_radius_m = acceptance_radius_m

    @property
    def done(self) -> bool:
        return self._g.done

    def distance_m(self, s: AircraftState) -> float:
        return math.hypot(s.east_m - self.target[0], s.north_m - self.target[1])

    def update(self, s: AircraftState) -> GuidanceCommand:
        if self._g.done:   # reached: hold the leg's heading until the caller sets the next guidance
            return self._g.update(s)._replace(roll_rad=0.0)
        return self._g.update(s)


class LoiterGuidance:
    """Circle ``centre`` (east, north [m]) at ``radius_m``, altitude ``up_m`` above home, airspeed
    ``airspeed_mps``; ``clockwise`` as ArduPilot's positive loiter radius.

    Vector-field orbit guidance (Nelson, Barber, McLain & Beard 2007): the desired course is the
    circle's tangent turned towards it by ``atan(k (d - R) / R)`` (``d`` the distance from the
    centre), so from far away the aircraft flies towards the circle and joins it tangentially;
    lateral acceleration ``+-V^2 / R`` (turn direction, once within 2 R) plus
    ``k_course V (chi_d - chi)``; bank ``-atan(a_left / g)``, limited as in MissionGuidance.
    :meth:`swept_rad` is the angle travelled around the centre since :meth:`on_circle` first held.
    """

    def __init__(self, centre: tuple[float, float], radius_m: float, up_m: float, airspeed_mps: float,
                 bank_limit: float, params: Any, g_mps2: float, stall_speed_1g_mps: float | None,
                 clockwise: bool = True, k: float = 2.0, k_course: float = 0.8) -> None:
        if not radius_m > 0:
            raise LiveFlightError(f"loiter: radius_m = {radius_m}, expected > 0")
        self.centre = centre
        self.radius_m = radius_m
        self.up_m = up_m
        self.airspeed_mps = airspeed_mps
        self.bank_limit = bank_limit
        self.p, self.g, self.v_stall = params, g_mps2, stall_speed_1g_mps
        self.turn = -1.0 if clockwise else 1.0   # +1: counter-clockwise (left turns)
        self.k, self.k_course = k, k_course
        self._angle: float | None = None
        self.swept = 0.0

    def distance_m(self, s: AircraftState) -> float:
        return math.hypot(s.east_m - self.centre[0], s.north_m - self.centre[1])

    def on_circle(self, s: AircraftState) -> bool:
        """Within 20 % (at least 10 m) of the circle."""
        return abs(self.distance_m(s) - self.radius_m) <= max(0.2 * self.radius_m, 10.0)

    def update(self, s: AircraftState) -> GuidanceCommand:
        dx, dy = s.east_m - self.centre[0], s.north_m - self.centre[1]
        d = math.hypot(dx, dy)
        gamma = math.atan2(dy, dx)
        if self._angle is not None:
            step = math.atan2(math.sin(gamma - self._angle), math.cos(gamma - self._angle))
            self.swept += abs(step)
            self._angle = gamma
        elif self.on_circle(s):
            self._angle = gamma
        r = self.radius_m
        chi_d = gamma + self.turn * (math.pi / 2 + math.atan(self.k * (d - r) / r))
        vg = math.hypot(s.ve_mps, s.vn_mps)
        chi = math.atan2(s.vn_mps, s.ve_mps) if vg > 0.5 else chi_d
        err = math.atan2(math.sin(chi_d - chi), math.cos(chi_d - chi))
        a_left = self.k_course * max(vg, 1.0) * err
        if d < 2.0 * r:
            a_left += self.turn * vg * vg / r
        limit = bank_limit_rad(s.airspeed_mps, self.v_stall) if self.v_stall else BANK_HARD_LIMIT_RAD
        limit = min(limit, self.bank_limit)
        roll = min(max(-math.atan2(a_left, self.g), -limit), limit)
        airspeed = self.airspeed_mps
        if self.v_stall:
            airspeed = max(airspeed, AIRSPEED_FLOOR_MARGIN * self.v_stall)
        thrust, alpha = drag_and_alpha(self.p, s.airspeed_mps, s.rho_kg_m3, 1.0 / max(math.cos(s.roll_rad), 0.5), self.g)
        scale = r / d if d > 1e-6 else 0.0
        return GuidanceCommand(airspeed, thrust, roll, alpha, self.up_m, 0.0,
                               self.centre[0] + dx * scale, self.centre[1] + dy * scale)

    def swept_rad(self) -> float:
        return self.swept


@dataclass(frozen=True)
class LiveSnapshot:
    """The flight at its last logged tick, SI: time since the start [s], geodetic position
    (deg, deg, m above mean sea level), east/north/up of home [m], velocity north/east/down
    [m/s], attitude [rad] and body rates from the last two ticks [rad/s], airspeed and
    groundspeed [m/s], throttle [0, 1], electrical power [W] and the electrical energy drawn
    since the start [J] (net)."""

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    east_m: float
    north_m: float
    up_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple[float, float, float]
    airspeed_mps: float
    groundspeed_mps: float
    throttle: float
    electrical_power_W: float
    electrical_J: float


class LiveFlight:
    """One JSBSim flight stepped live (module docstring).

    Starts trimmed at (``east_m``, ``north_m``, ``up_m``) of ``home`` [m], flying towards
    ``heading_rad`` (from north, clockwise) at ``airspeed_mps``, loitering about its start
    (radius ``loiter_radius_m``) until :attr:`guidance` is replaced. ``wind_ned_mps`` is ramped in
    over flight_sim.fly.WIND_RAMP_S; ``root`` holds ``aircraft/`` (None: this repository's). Raises :class:`LiveFlightError` for bad options,
    :class:`TrimFailure` when the airframe cannot be trimmed, flight_sim.jsbsim_boundary's
    FlightModelError for a model that does not load.
    """

    def __init__(self, aircraft: str, home: Any, *, up_m: float = 100.0, airspeed_mps: float = 18.0,
                 heading_rad: float = 0.0, east_m: float = 0.0, north_m: float = 0.0,
                 wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0), loiter_radius_m: float = 80.0,
                 root: str | Path | None = None, dt_s: float = DEFAULT_DT_S, steps_per_guidance: int = 6,
                 stall_protection: bool = True) -> None:
        if not up_m > 0:
            raise LiveFlightError(f"live flight: up_m = {up_m}, expected > 0 (the flight starts in the air)")
        if not airspeed_mps > 0:
            raise LiveFlightError(f"live flight: airspeed_mps = {airspeed_mps}, expected > 0")
        if len(wind_ned_mps) != 3 or not all(math.isfinite(w) for w in wind_ned_mps):
            raise LiveFlightError(f"live flight: wind_ned_mps = {wind_ned_mps!r}, expected three finite numbers [m/s]")
        self.home = home
        self.aircraft = aircraft
        self.wind_ned_mps = tuple(float(w) for w in wind_ned_mps)
        ve, vn = airspeed_mps * math.sin(heading_rad), airspeed_mps * math.cos(heading_rad)
        model, params, _ = trimmed_model(aircraft, root, dt_s, "speed_brake", home, up_m, east_m, north_m, ve, vn)
        self.model, self.params = model, params
        self.g_mps2 = model.effective_gravity_mps2()
        self.stall_speed_mps = params.stall_speed_mps(model.density_kg_m3(), self.g_mps2)
        self._protect = self.stall_speed_mps if stall_protection else None
        self.tick_s = dt_s * steps_per_guidance
        loops = inner_loops(model, home.alt_m, self.stall_speed_mps, stall_protection)
        first = self.loiter((east_m, north_m), loiter_radius_m, up_m, airspeed_mps, BANK_HARD_LIMIT_RAD)
        wind_on = any(w != 0.0 for w in self.wind_ned_mps)
        ramp_ticks = int(round(WIND_RAMP_S / self.tick_s)) if wind_on else 0
        self._loop = FlightLoop(model, params, loops, first, home, up_m, steps_per_guidance, self.stall_speed_mps,
                                self.wind_ned_mps, ramp_ticks, start_en_m=(east_m, north_m))
        self._elec_J = 0.0
        self._last: tuple[float, float] | None = None   # (t_s, electrical power W) of the last logged tick
        self._snapshot: LiveSnapshot | None = None
        self._finished = False

    # -- guidance factories (this airframe's parameters, gravity and stall protection) -----------
    def leg(self, start, target, airspeed_mps: float, acceptance_radius_m: float, bank_limit: float) -> LegGuidance:
        return LegGuidance(start, target, airspeed_mps, acceptance_radius_m, bank_limit, self.params, self.g_mps2, self._protect)

    def loiter(self, centre, radius_m: float, up_m: float, airspeed_mps: float, bank_limit: float,
               clockwise: bool = True) -> LoiterGuidance:
        return LoiterGuidance(centre, radius_m, up_m, airspeed_mps, bank_limit, self.params, self.g_mps2, self._protect,
                              clockwise=clockwise)

    @property
    def guidance(self):
        return self._loop.guidance

    @guidance.setter
    def guidance(self, value) -> None:
        self._loop.guidance = value

    @property
    def status(self) -> str:
        """"ok" while it flies; "failed: REASON" once it failed (it then no longer steps)."""
        return self._loop.status

    @property
    def ok(self) -> bool:
        return self._loop.status == "ok"

    @property
    def t_s(self) -> float:
        """Simulated time of the next tick's state since the start [s]."""
        return self._loop.tick * self.tick_s

    @property
    def electrical_J(self) -> float:
        """Electrical energy drawn since the start [J] (trapezoid of the logged power, net)."""
        return self._elec_J

    @property
    def state(self) -> AircraftState:
        """The guidance state of the last logged tick (before the first, of the trimmed start)."""
        return self._loop.state(self._loop.rows[-1] if self._loop.rows else self._loop.loops.read_state())

    @property
    def stall_protected(self) -> bool:
        """Whether the envelope protection (airspeed floor, stall-aware bank limit) is on."""
        return self._protect is not None

    def step(self) -> bool:
        """One guidance tick (observe, then simulate ``tick_s``); False once the flight failed."""
        loop = self._loop
        if loop.status != "ok" or self._finished:
            return False
        try:
            cmd = loop.observe()
            self._account(loop.rows[-1])
            if cmd is None:
                return False
            return loop.act(cmd)
        except Exception as exc:  # a run-time error inside the model
            loop.status = loop.error_status(exc)
            return False

    def advance_to(self, t_s: float, max_ticks: int | None = None) -> int:
        """Step while the next tick's time is at or before ``t_s`` [s] (at most ``max_ticks``);
        the number of ticks run."""
        n = 0
        while self.t_s <= t_s + 1e-9 and (max_ticks is None or n < max_ticks):
            if not self.step():
                break
            n += 1
        return n

    def _account(self, sample: StateSample) -> None:
        t = sample.t_s - self._loop.t_start
        p = float(electrical_power_W(sample.shaft_power_W, sample.propeller_rpm, self.params))
        if self._last is not None:
            t0, p0 = self._last
            self._elec_J += 0.5 * (p + p0) * (t - t0)
        self._last = (t, p)
        self._snapshot = None

    def snapshot(self) -> LiveSnapshot:
        """The flight at its last logged tick (:class:`LiveSnapshot`; before the first, the trimmed start)."""
        if self._snapshot is not None:
            return self._snapshot
        rows = self._loop.rows or [self._loop.loops.read_state()]
        s = rows[-1]
        st = self._loop.state(s)
        angles = (s.roll_rad, s.pitch_rad, s.yaw_rad)
        if len(rows) > 1:
            prev = rows[-2]
            dt = s.t_s - prev.t_s
            rates = tuple(math.atan2(math.sin(now - before), math.cos(now - before)) / dt if dt > 0 else 0.0
                          for now, before in zip(angles, (prev.roll_rad, prev.pitch_rad, prev.yaw_rad)))
        else:
            rates = (0.0, 0.0, 0.0)
        self._snapshot = LiveSnapshot(
            t_s=s.t_s - self._loop.t_start, lat_deg=s.lat_deg, lon_deg=s.lon_deg, alt_m=s.alt_m,
            east_m=st.east_m, north_m=st.north_m, up_m=st.up_m, vn_mps=s.vn_mps, ve_mps=s.ve_mps, vd_mps=s.vd_mps,
            roll_rad=s.roll_rad, pitch_rad=s.pitch_rad, yaw_rad=s.yaw_rad, rates_rad_s=rates,   # type: ignore[arg-type]
            airspeed_mps=st.airspeed_mps, groundspeed_mps=math.hypot(s.vn_mps, s.ve_mps), throttle=s.throttle,
            electrical_power_W=self._last[1] if self._last else 0.0, electrical_J=self._elec_J)
        return self._snapshot

    # -- the flight as fly() reports it ----------------------------------------------------------
    def finish(self) -> None:
        """Log the state the simulation has reached (one last observation, no further step), so
        the log's last row and the energy integrators agree; the flight does not step after it."""
        loop = self._loop
        if loop.status == "ok" and not self._finished:
            try:
                loop.observe()
                self._account(loop.rows[-1])
            except Exception as exc:
                loop.status = loop.error_status(exc)
        self._finished = True

    def log(self) -> FlightLog:
        """Every logged tick as a flight log (CONTRACT.md's columns); the reference point is the
        one guidance used (the active leg's nearest point, the loiter circle's)."""
        loop = self._loop
        r = state_columns(loop.rows)
        c = np.array(loop.cmds, dtype=float).reshape(-1, len(GuidanceCommand._fields))
        fields = GuidanceCommand._fields
        return log_from_rows(r, loop.t_start, self.home, self.params,
                             c[:, fields.index("ref_east_m")], c[:, fields.index("ref_north_m")])

    def energy(self, log: FlightLog | None = None) -> MeasuredEnergy:
        """The energies measured from the start to the last logged tick [J] (flight_sim.fly.measured_energy)."""
        log = self.log() if log is None else log
        loop = self._loop
        return measured_energy(loop.e_start, loop.energies(), log, np.ones(len(log), bool), self.params.mass_kg,
                               self.g_mps2, loop.v_air_start, loop.h_start)
