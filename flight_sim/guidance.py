"""Outer-loop guidance in Python (20 to 50 Hz): what the inner loops (aircraft/systems/uav_autopilot.xml) fly.

Two guidance laws, both producing a :class:`GuidanceCommand` (airspeed, feed-forward thrust,
bank, the angle of attack the lift needs) from the aircraft's state in the scenario's
east/north/up frame (SI units):

- :class:`TrackingGuidance` follows a time-parameterised plan (:class:`ReferencePath`) and keeps
  to its schedule: feed-forward of the planned acceleration (thrust and brake from the drag
  polar, bank from the lateral acceleration), along-track feedback into the airspeed command,
  cross-track feedback into the bank, and a bank limit that keeps a stall margin at the current
  speed (:func:`bank_limit_rad`).
- :class:`MissionGuidance` flies a :class:`planner.waypoints.WaypointPlan` as a fixed-wing
  autopilot flies a MAVLink mission: L1 lateral guidance towards each leg, acceptance radius,
  the same bank limit, per-leg airspeed; it does not keep to a schedule.

The hot path runs once per guidance step, so it uses plain floats and ``math`` (numpy scalars
cost several times more) and returns NamedTuples.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from planner.errors import InputError
from planner.trajectory import Trajectory
from planner.waypoints import WaypointPlan

from .jsbsim_boundary import AirframeParams

__all__ = [
    "AircraftState",
    "GuidanceCommand",
    "ReferencePath",
    "LeadInPath",
    "bank_limit_rad",
    "drag_and_alpha",
    "TrackingGuidance",
    "MissionGuidance",
    "BANK_HARD_LIMIT_RAD",
    "STALL_SPEED_MARGIN",
    "ALONG_TRACK_SPEED_LIMIT_MPS",
    "AIRSPEED_FLOOR_MARGIN",
    "ROLL_COMMAND_RATE_LIMIT_RAD_S",
]

BANK_HARD_LIMIT_RAD = math.radians(50.0)
STALL_SPEED_MARGIN = 1.10  # bank limit: stay 10 % above the stall speed at the current load factor
AIRSPEED_FLOOR_MARGIN = 1.20  # airspeed commands never below 1.2 times the 1 g stall speed
ROLL_COMMAND_RATE_LIMIT_RAD_S = math.radians(90.0)  # bank commands slew no faster than this
ALONG_TRACK_SPEED_LIMIT_MPS = 3.0  # largest airspeed correction for being ahead of or behind schedule


class AircraftState(NamedTuple):
    """The state guidance sees, SI, east/north/up of the scenario origin (``up_m`` above home)."""

    t_s: float
    east_m: float
    north_m: float
    up_m: float
    ve_mps: float
    vn_mps: float
    vd_mps: float
    airspeed_mps: float
    roll_rad: float
    rho_kg_m3: float


class GuidanceCommand(NamedTuple):
    """What guidance asks of the inner loops, plus the reference point it used (for the log).

    ``thrust_ff_N`` may be negative (the inner loop brakes); ``roll_rad`` positive banks right;
    ``up_m`` is the altitude command above home; ``ref_east_m, ref_north_m`` the reference point
    (tracking: the scheduled point; mission: the nearest point of the active leg). The track
    error is not computed here: :mod:`flight_sim.fly` takes it from the logged positions.
    """

    airspeed_mps: float
    thrust_ff_N: float
    roll_rad: float
    alpha_ff_rad: float
    up_m: float
    climb_ff_mps: float
    ref_east_m: float
    ref_north_m: float


class ReferencePath:
    """A plan's continuous reference, consistent with its slot kinematics (MODEL.md).

    Inside slot n (``t = t_n + tau``, ``0 <= tau < dt``): ``q = q[n] + v[n] tau + a[n] tau^2/2``,
    ``v = v[n] + a[n] tau``, ``a = a[n]``; a periodic plan repeats for ``laps`` laps, a
    non-periodic one is flown once (``laps`` must be 1) and holds its last slot's kinematics.
    """

    def __init__(self, traj: Trajectory, laps: int = 1) -> None:
        if laps < 1:
            raise InputError(f"ReferencePath: laps = {laps}, expected >= 1")
        if laps > 1 and not traj.scenario.periodic:
            raise InputError(f"ReferencePath: laps = {laps} needs a periodic plan (scenario '{traj.scenario.name}' is not)")
        self.dt_s = traj.dt_s
        self.slots = traj.scenario.slots
        self.lap_s = self.slots * self.dt_s
        self.laps = laps
        self.periodic = traj.scenario.periodic
        self.duration_s = self.lap_s * laps
        self._q = traj.q_m.tolist()
        self._v = traj.v_mps.tolist()
        self._a = traj.a_mps2.tolist()

    def sample(self, t_s: float) -> tuple[float, float, float, float, float, float]:
        """``(east, north, ve, vn, ae, an)`` of the reference at time ``t_s`` [m, m/s, m/s^2]."""
        tt = t_s % self.lap_s if self.periodic else min(max(t_s, 0.0), self.lap_s)
        n = min(int(tt / self.dt_s), self.slots - 1)
        tau = tt - n * self.dt_s
        q, v, a = self._q[n], self._v[n], self._a[n]
        h = 0.5 * tau * tau
        return (q[0] + v[0] * tau + a[0] * h, q[1] + v[1] * tau + a[1] * h,
                v[0] + a[0] * tau, v[1] + a[1] * tau, a[0], a[1])

    def dense(self, step_s: float = 0.05) -> np.ndarray:
        """One lap of reference positions every ``step_s`` seconds, (M, 2) [m]."""
        ts = np.arange(0.0, self.lap_s, step_s)
        return np.array([self.sample(t)[:2] for t in ts])


class LeadInPath:
    """A :class:`ReferencePath` flown after a straight lead-in of ``lead_s`` seconds.

    For ``t < lead_s`` the reference runs at the plan's start velocity ``v[0]`` on the straight
    line that reaches the plan's start point at ``lead_s`` (``q = q[0] + v[0] (t - lead_s)``,
    no acceleration); from ``lead_s`` on it is the plan at ``t - lead_s``. :func:`flight_sim.fly.fly`
    flies a flight in wind on it, so the wind has ramped in and settled before the plan's t = 0.
    """

    def __init__(self, ref: ReferencePath, lead_s: float) -> None:
        self.ref = ref
        self.lead_s = lead_s
        self._start = ref.sample(0.0)[:4]

    def sample(self, t_s: float) -> tuple[float, float, float, float, float, float]:
        """``(east, north, ve, vn, ae, an)`` at time ``t_s`` [m, m/s, m/s^2] (the class docstring)."""
        t = t_s - self.lead_s
        if t >= 0.0:
            return self.ref.sample(t)
        qe, qn, ve, vn = self._start
        return (qe + ve * t, qn + vn * t, ve, vn, 0.0, 0.0)


def bank_limit_rad(airspeed_mps: float, stall_speed_1g_mps: float, margin: float = STALL_SPEED_MARGIN,
                   hard_limit_rad: float = BANK_HARD_LIMIT_RAD) -> float:
    """Largest bank that keeps ``V >= margin * V_stall(n)`` at the current airspeed [rad].

    In a level turn the load factor is ``n = 1 / cos(phi)`` and the stall speed ``V_s sqrt(n)``,
    so ``n_max = (V / (margin V_s))^2`` and ``phi_max = acos(1 / n_max)`` (0 when even wings-level
    flight has no margin), capped at ``hard_limit_rad``.
    """
    n_max = (airspeed_mps / (margin * stall_speed_1g_mps)) ** 2
    if n_max <= 1.0:
        return 0.0
    return min(math.acos(1.0 / n_max), hard_limit_rad)


def drag_and_alpha(p: AirframeParams, airspeed_mps: float, rho_kg_m3: float, load_factor: float,
                   g_mps2: float) -> tuple[float, float]:
    """Drag polar and angle of attack at lift ``n W``, from one ``CL = n m g / (q S)`` (the hot path).

    ``D = q S (CD0 + K CL^2)`` [N]; ``alpha = (CL - CL0) / CLalpha`` [rad], clipped below the stall
    angle (by 0.03 rad) and above -0.2 rad. ``q = rho max(V, 1)^2 / 2``.
    """
    v = airspeed_mps if airspeed_mps > 1.0 else 1.0
    qs = 0.5 * rho_kg_m3 * v * v * p.wing_area_m2
    cl = load_factor * p.mass_kg * g_mps2 / qs
    alpha = (cl - p.cl0) / p.cl_alpha_per_rad
    top = p.alpha_stall_rad - 0.03
    alpha = top if alpha > top else (-0.2 if alpha < -0.2 else alpha)
    return qs * (p.cd0 + p.k_induced * cl * cl), alpha


class TrackingGuidance:
    """Follow the plan's scheduled position (tracking mode).

    Along track: airspeed command ``|v_ref - w| + k_along e_along`` (``e_along`` > 0 when behind
    the scheduled point), feed-forward thrust ``D(V, n) + m a_ref . u_air`` (``u_air`` the unit
    flown air-relative velocity ``v - w``). Across track: lateral acceleration ``a_ref . n_air +
    k_cross e_cross + k_cross_rate de_cross/dt`` (``n_air`` the left normal of the reference's
    air-relative velocity ``v_ref - w``; the errors are measured across the ground track, normal
    ``n_ref``), bank ``-atan(a_left / g)`` limited by :func:`bank_limit_rad`. Under a steady wind
    the ground and air-relative accelerations are one (MODEL.md "Steady wind"), but the thrust
    changes the airspeed and the bank turns the air-relative velocity, so the plan's acceleration
    is split on ``v - w``, not on the ground track: they differ by the crab angle, up to
    ``asin(|w| / V)`` (27 deg at 11 m/s in a 5 m/s wind). ``wind_en_mps`` is the steady wind
    (east, north) [m/s]; ``stall_speed_1g_mps`` None turns the stall protection off.

    An airframe that cannot keep to the schedule (slower or faster than the plan for long) would
    chase a point it cannot reach; beyond ``max_along_m`` of along-track error the reference is
    re-timed instead (``slip_s``, the timing error; ``max_slip_s`` its largest magnitude), so the
    aircraft follows the planned path late or early. The command's reference point and track
    error are always the *scheduled* point's (the plan at the flight time).
    """

    def __init__(self, ref: ReferencePath | LeadInPath, params: AirframeParams, g_mps2: float, up_m: float,
                 wind_en_mps: tuple[float, float] = (0.0, 0.0), k_along: float = 0.35,
                 k_cross: float = 0.6, k_cross_rate: float = 1.2, stall_speed_1g_mps: float | None = None,
                 max_along_m: float = 25.0, max_roll_rate_rad_s: float = ROLL_COMMAND_RATE_LIMIT_RAD_S) -> None:
        self.ref = ref
        self.max_roll_rate_rad_s = max_roll_rate_rad_s
        self._roll_prev: float | None = None
        self._t_prev = 0.0
        self.max_along_m = max_along_m
        self.slip_s = 0.0       # reference time lag: t_ref = t - slip_s
        self.max_slip_s = 0.0
        self.p = params
        self.g = g_mps2
        self.up_m = up_m
        self.we, self.wn = wind_en_mps
        self.k_along, self.k_cross, self.k_cross_rate = k_along, k_cross, k_cross_rate
        self.v_stall = stall_speed_1g_mps

    def update(self, s: AircraftState) -> GuidanceCommand:
        sample = self.ref.sample
        t = s.t_s
        ref = sample(t - self.slip_s) if self.slip_s else sample(t)
        sched_e, sched_n = sample(t)[:2] if self.slip_s else ref[:2]
        qe, qn, vre, vrn, are, arn = ref
        ex, ey = qe - s.east_m, qn - s.north_m
        vr = math.hypot(vre, vrn)
        if vr > 0.5:
            tx, ty = vre / vr, vrn / vr
        else:
            tx, ty = 1.0, 0.0
        nx, ny = -ty, tx
        e_along = ex * tx + ey * ty
        if abs(e_along) > self.max_along_m:
            # Out of reach of the schedule (an airframe that cannot fly the plan's speeds):
            # follow the path with the reference re-timed to max_along_m; the slip is the timing
            # error, and the log keeps the distance to the scheduled point.
            excess = e_along - math.copysign(self.max_along_m, e_along)
            self.slip_s += excess / max(vr, 1.0)
            self.max_slip_s = max(self.max_slip_s, abs(self.slip_s))
            qe, qn, vre, vrn, are, arn = sample(t - self.slip_s)
            ex, ey = qe - s.east_m, qn - s.north_m
            vr = math.hypot(vre, vrn)
            if vr > 0.5:
                tx, ty = vre / vr, vrn / vr
            nx, ny = -ty, tx
            e_along = ex * tx + ey * ty
        e_cross = ex * nx + ey * ny
        de_cross = (vre - s.ve_mps) * nx + (vrn - s.vn_mps) * ny
        wx, wy = vre - self.we, vrn - self.wn  # the reference's air-relative velocity
        wr = math.hypot(wx, wy)
        anx, any_ = (-wy / wr, wx / wr) if wr > 0.5 else (nx, ny)
        a_left = are * anx + arn * any_ + self.k_cross * e_cross + self.k_cross_rate * de_cross
        v_air = s.airspeed_mps
        limit = bank_limit_rad(v_air, self.v_stall) if self.v_stall else BANK_HARD_LIMIT_RAD
        roll = -math.atan2(a_left, self.g)
        roll = limit if roll > limit else (-limit if roll < -limit else roll)
        if self._roll_prev is not None:
            step = self.max_roll_rate_rad_s * (t - self._t_prev)
            lo, hi = self._roll_prev - step, self._roll_prev + step
            roll = hi if roll > hi else (lo if roll < lo else roll)
        self._roll_prev, self._t_prev = roll, t
        ve, vn = s.ve_mps - self.we, s.vn_mps - self.wn  # the flown air-relative velocity
        va = math.hypot(ve, vn)
        if va > 0.5:
            a_along = (are * ve + arn * vn) / va
        else:
            a_along = are * tx + arn * ty
        airspeed_cmd = math.hypot(vre - self.we, vrn - self.wn) + min(max(self.k_along * e_along, -ALONG_TRACK_SPEED_LIMIT_MPS), ALONG_TRACK_SPEED_LIMIT_MPS)
        if self.v_stall:
            floor = AIRSPEED_FLOOR_MARGIN * self.v_stall
            if airspeed_cmd <= floor:
                # Held at the floor: the plan's deceleration must not be fed forward below it.
                airspeed_cmd = floor
                if a_along < 0.0:
                    a_along = 0.0
        c = math.cos(s.roll_rad)
        drag, alpha = drag_and_alpha(self.p, v_air, s.rho_kg_m3, 1.0 / (c if c > 0.5 else 0.5), self.g)
        return GuidanceCommand(airspeed_cmd, drag + self.p.mass_kg * a_along, roll, alpha, self.up_m, 0.0, sched_e, sched_n)


class MissionGuidance:
    """Fly a waypoint list (mission mode): L1 lateral guidance, acceptance radius, per-leg airspeed.

    Leg k runs from waypoint k-1 to waypoint k (a periodic plan's first leg starts at its last
    waypoint). The L1 point is where a circle of radius ``L1 = max(l1_per_speed_s V, l1_min_m)``
    about the aircraft meets the leg ahead (the leg's nearest point when the circle misses it);
    lateral acceleration ``2 V^2 sin(eta) / L1`` with ``eta`` the angle from the ground velocity
    to the L1 point (Park, Deyst & How 2004). A waypoint is reached within the acceptance radius
    or when the aircraft passes the plane through it normal to the leg; the next leg then starts.
    ``done`` becomes True after ``laps`` laps (periodic) or at the last waypoint.
    """

    def __init__(self, plan: WaypointPlan, params: AirframeParams, g_mps2: float, laps: int = 1,
                 l1_per_speed_s: float = 1.6, l1_min_m: float = 12.0, stall_speed_1g_mps: float | None = None) -> None:
        if len(plan.waypoints) < 2:
            raise InputError(f"MissionGuidance: {len(plan.waypoints)} waypoints, expected at least 2")
        self.plan = plan
        self.wps = [(w.east_m, w.north_m, w.up_m, w.airspeed_mps) for w in plan.waypoints]
        self.p = params
        self.g = g_mps2
        self.laps = laps
        self.l1_per_speed_s, self.l1_min_m = l1_per_speed_s, l1_min_m
        self.v_stall = stall_speed_1g_mps
        self.accept_m = plan.acceptance_radius_m
        self.target = 1  # index of the waypoint the active leg ends at
        self.lap = 0
        self.done = False
        self.reached = 0

    def _leg(self) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float]]:
        return self.wps[self.target - 1], self.wps[self.target]

    def _advance(self) -> None:
        self.reached += 1
        n = len(self.wps)
        if self.target == n - 1:
            if not self.plan.periodic:
                self.done = True
                return
            self.target = 0  # closing leg: last -> first
            return
        if self.target == 0:
            self.lap += 1
            if self.lap >= self.laps:
                self.done = True
                return
        self.target += 1

    def _leg_frame(self, s: AircraftState):
        """The current leg (from a to b), its length [m], unit direction, and the aircraft's
        offset from a and distance along the leg [m]."""
        a, b = self._leg()
        lx, ly = b[0] - a[0], b[1] - a[1]
        length = math.hypot(lx, ly) or 1.0
        ux, uy = lx / length, ly / length
        px, py = s.east_m - a[0], s.north_m - a[1]
        return a, b, length, ux, uy, px, py, px * ux + py * uy

    def update(self, s: AircraftState) -> GuidanceCommand:
        a, b, length, ux, uy, px, py, along = self._leg_frame(s)
        if math.hypot(s.east_m - b[0], s.north_m - b[1]) < self.accept_m or along >= length:
            self._advance()
            if not self.done:
                a, b, length, ux, uy, px, py, along = self._leg_frame(s)
        cross = px * uy - py * ux  # > 0: right of the leg
        v_air = s.airspeed_mps
        vg = math.hypot(s.ve_mps, s.vn_mps)
        l1 = max(self.l1_per_speed_s * vg, self.l1_min_m)
        if abs(cross) < l1:
            ahead = along + math.sqrt(l1 * l1 - cross * cross)
        else:
            ahead = along
        tx, ty = a[0] + ux * ahead - s.east_m, a[1] + uy * ahead - s.north_m
        if vg > 0.5:
            cross_z = s.ve_mps * ty - s.vn_mps * tx  # > 0: L1 point to the left
            dot = s.ve_mps * tx + s.vn_mps * ty
            eta = math.atan2(cross_z, dot)
        else:
            eta = 0.0
        eta = min(max(eta, -math.pi / 2), math.pi / 2)
        a_left = 2.0 * vg * vg * math.sin(eta) / math.hypot(tx, ty) if (tx or ty) else 0.0
        limit = bank_limit_rad(v_air, self.v_stall) if self.v_stall else BANK_HARD_LIMIT_RAD
        limit = min(limit, self.plan.bank_limit_rad * 1.5)
        roll = min(max(-math.atan2(a_left, self.g), -limit), limit)
        airspeed_cmd = b[3]
        if self.v_stall:
            airspeed_cmd = max(airspeed_cmd, AIRSPEED_FLOOR_MARGIN * self.v_stall)
        n_load = 1.0 / max(math.cos(s.roll_rad), 0.5)
        thrust, alpha = drag_and_alpha(self.p, v_air, s.rho_kg_m3, n_load, self.g)
        clamp = min(max(along, 0.0), length)
        rx, ry = a[0] + ux * clamp, a[1] + uy * clamp
        return GuidanceCommand(airspeed_cmd, thrust, roll, alpha, b[2], 0.0, rx, ry)
