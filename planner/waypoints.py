"""Thinning a trajectory into fixed-wing waypoints (shared by flight_sim's mission mode and
mavlink_bridge's export), in local metres, without MAVLink.

Rules: consecutive waypoints no closer than the turn radius at the bank limit, the polyline's
cross-track deviation from the planned path within a tolerance (reported), and an airspeed per
leg (the speed to fly on the leg that ends at the waypoint).

:func:`thin_trajectory` is Ramer-Douglas-Peucker with a spacing constraint:

- The planned path is the continuous flight of the plan's kinematics,
  ``q(t_n + tau) = q[n] + v[n] tau + a[n] tau^2 / 2``, sampled 8 times per slot; a periodic plan
  closes from slot N back to slot 1.
- A leg from the waypoint at slot i to the one at slot j covers the path from t_i to t_j; its
  cross-track deviation is the largest distance of that part of the path from the segment.
- The turn radius of a leg is ``R = V^2 / (g tan(bank))`` at the slowest planned speed ``V``
  along the leg (a coordinated level turn at the bank limit); a leg must be at least ``R`` long.
- A greedy sweep from slot 1 (Ramer-Douglas-Peucker's binary splitting was tried first: with the
  spacing rule it leaves arcs it cannot split, 30 m off on the paper's circle against 11 m here):
  from each waypoint the leg ends at the last slot up to which the deviation stays within the
  tolerance, among the ends that respect the spacing rule and from which a chain of legal legs reaches the end; when even the
  shortest legal leg deviates more, that shortest legal leg is taken. Where the tolerance cannot
  be met the plan says so (``tolerance_met`` False, ``max_cross_track_m`` the achieved value),
  it is not hidden.
- Periodic plans: the waypoints do not repeat the first one at the end; the last waypoint leads
  back to the first (the closing leg's airspeed and turn radius are the first waypoint's).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .scenario import Scenario
from .trajectory import Trajectory
from .errors import InputError

__all__ = ["Waypoint", "WaypointPlan", "WaypointError", "thin_trajectory", "turn_radius_m", "reference_trajectory"]

_SUBSTEPS = 8  # path samples per slot used to measure cross-track deviation and leg speeds


class WaypointError(InputError):
    """A thinning parameter is out of range; the message names it, the value and the rule."""


@dataclass(frozen=True)
class Waypoint:
    """One fixed-wing waypoint in the scenario's east/north/up frame.

    ``up_m`` is relative to home (the scenario origin). ``airspeed_mps`` is the commanded
    airspeed on the leg that ends at this waypoint; ``t_s`` the planned time of arrival.
    ``slot`` is the trajectory slot index (0-based) the waypoint was taken from.
    ``turn_radius_m`` is the spacing the leg ending here had to respect (0 for the first waypoint
    of a non-periodic plan, which no leg ends at); ``cross_track_m`` that leg's largest deviation
    from the planned path.
    """

    east_m: float
    north_m: float
    up_m: float
    airspeed_mps: float
    t_s: float
    slot: int
    turn_radius_m: float = 0.0
    cross_track_m: float = 0.0


@dataclass(frozen=True)
class WaypointPlan:
    """A thinned mission: waypoints plus the rules they satisfy and how well they fit the plan."""

    waypoints: tuple[Waypoint, ...]
    periodic: bool
    bank_limit_rad: float
    min_spacing_m: float            # the turn radius at the bank limit and the slowest leg speed
    tolerance_m: float              # requested cross-track tolerance
    max_cross_track_m: float        # achieved: largest distance of the plan from the polyline
    acceptance_radius_m: float
    tolerance_met: bool = True      # max_cross_track_m <= tolerance_m
    spacing_met: bool = True        # every leg at least its turn radius long
    min_leg_m: float = 0.0          # the shortest leg


def turn_radius_m(speed_mps: float | np.ndarray, bank_limit_rad: float, g_mps2: float) -> np.ndarray:
    """Radius of a coordinated level turn at the bank limit, ``R = V^2 / (g tan(bank))`` [m]."""
    return np.asarray(speed_mps, dtype=float) ** 2 / (g_mps2 * math.tan(bank_limit_rad))


class _Path:
    """The plan's continuous path, sampled ``_SUBSTEPS`` times per slot (see the module docstring)."""

    def __init__(self, traj: Trajectory) -> None:
        s = traj.scenario
        n, dt = s.slots, s.dt_s
        tau = np.arange(_SUBSTEPS) * dt / _SUBSTEPS
        q, v, a = traj.q_m, traj.v_mps, traj.a_mps2
        self.periodic = s.periodic
        self.n = n
        self.dt = dt
        # Dense samples [slot, substep, xy]; slot n's samples run from t_n up to t_n + dt.
        self.pos = q[:, None, :] + v[:, None, :] * tau[None, :, None] + 0.5 * a[:, None, :] * tau[None, :, None] ** 2
        vel = v[:, None, :] + a[:, None, :] * tau[None, :, None]
        self.speed = np.hypot(vel[..., 0], vel[..., 1])
        # Exact least speed within each slot: |v + a tau| is least at tau* = -v.a / |a|^2, clipped.
        a_sq = np.sum(a * a, axis=1)
        t_star = np.clip(-np.sum(v * a, axis=1) / np.where(a_sq > 0, a_sq, 1.0), 0.0, dt)
        self.slot_min_speed = np.hypot(*(v + a * t_star[:, None]).T)
        self.q = q

    def point(self, slot: int) -> np.ndarray:
        """Waypoint position of slot index ``slot`` (``n`` wraps to slot 0 for a periodic plan)."""
        return self.q[slot % self.n]

    def deviation(self, i: int, j: int) -> np.ndarray:
        """Largest distance of each slot's path samples in [i, j) from the segment q_i q_j, (j - i,)."""
        p0, p1 = self.point(i), self.point(j)
        pts = self.pos[i:j]
        d = p1 - p0
        length_sq = float(d @ d)
        if length_sq == 0.0:
            dist = np.hypot(pts[..., 0] - p0[0], pts[..., 1] - p0[1])
        else:
            t = np.clip(((pts - p0) @ d) / length_sq, 0.0, 1.0)
            foot = p0 + t[..., None] * d
            dist = np.hypot(pts[..., 0] - foot[..., 0], pts[..., 1] - foot[..., 1])
        return dist.max(axis=1)

    def slowest(self, i: int, j: int) -> float:
        """Least planned speed from slot i to the end of slot j - 1 [m/s] (exact)."""
        return float(self.slot_min_speed[i:j].min())

    def mean_speed(self, i: int, j: int) -> float:
        return float(self.speed[i:j].mean())



Fits = Callable[[int, int], bool]


def _greedy_legs(path: _Path, end: int, tolerance_m: float, fits: Fits) -> list[tuple[int, int]]:
    """Greedy sweep: from each waypoint the longest legal leg within the tolerance, else the shortest.

    A leg may only end at a slot from which a chain of legal legs reaches ``end``. Gives the
    upper bound on the deviation that prunes :func:`_optimal_legs`, and its fallback.
    """
    reach = np.zeros(end + 1, dtype=bool)
    reach[end] = True
    for j in range(end - 1, -1, -1):
        reach[j] = any(reach[k] and fits(j, k) for k in range(j + 1, end + 1))
    legs: list[tuple[int, int]] = []
    i = 0
    while i < end:
        chosen = None
        for j in range(i + 1, end + 1):
            if not (reach[j] and fits(i, j)):
                continue
            within = float(path.deviation(i, j).max()) <= tolerance_m
            if chosen is None or within:
                chosen = j
            if not within:
                break
        if chosen is None:  # nothing legal (a path shorter than its turn radius): one leg to the end
            chosen = end
        legs.append((i, chosen))
        i = chosen
    return legs


def _optimal_legs(path: _Path, end: int, tolerance_m: float, fits: Fits, greedy: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Legs of least bottleneck ``max(deviation, tolerance)``, then fewest, over legal legs.

    Two dynamic programmes over the slots (a DAG): the first finds the least achievable largest
    deviation ``B`` (clipped below at the tolerance), the second the fewest legs with every leg's
    deviation within ``B``. Candidate legs from slot i run over the legal ends until the deviation
    first exceeds the greedy sweep's (so the greedy solution is always a candidate path).
    """
    bound = max(tolerance_m, max(float(path.deviation(i, j).max()) for i, j in greedy))
    edges: list[list[tuple[int, float]]] = [[] for _ in range(end + 1)]
    for i in range(end):
        for j in range(i + 1, end + 1):
            if not fits(i, j):
                continue
            dev = max(float(path.deviation(i, j).max()), tolerance_m)
            if dev > bound:
                break
            edges[i].append((j, dev))
    worst = np.full(end + 1, np.inf)
    worst[0] = tolerance_m
    for i in range(end):
        if np.isfinite(worst[i]):
            for j, dev in edges[i]:
                worst[j] = min(worst[j], max(worst[i], dev))
    if not np.isfinite(worst[end]):
        return greedy
    limit = worst[end]
    count = np.full(end + 1, np.iinfo(np.int64).max)
    prev = np.full(end + 1, -1)
    count[0] = 0
    for i in range(end):
        if count[i] < np.iinfo(np.int64).max:
            for j, dev in edges[i]:
                if dev <= limit and count[i] + 1 < count[j]:
                    count[j], prev[j] = count[i] + 1, i
    legs: list[tuple[int, int]] = []
    j = end
    while j > 0:
        legs.append((int(prev[j]), j))
        j = int(prev[j])
    return legs[::-1]


def thin_trajectory(
    traj: Trajectory,
    *,
    bank_limit_deg: float = 30.0,
    tolerance_m: float = 10.0,
    acceptance_radius_m: float | None = None,
) -> WaypointPlan:
    """Thin a plan into waypoints a fixed-wing can fly (the module docstring gives the rules).

    ``bank_limit_deg`` in (0, 90) sets the turn radius of each leg; ``tolerance_m`` > 0 [m] the
    wanted cross-track deviation; ``acceptance_radius_m`` [m] defaults to the smaller of half the
    shortest leg and the turn radius at the slowest leg speed (so a waypoint is never accepted
    from beyond the middle of its leg). Raises :class:`WaypointError` on bad parameters.
    """
    if not (0.0 < bank_limit_deg < 90.0):
        raise WaypointError(f"thin_trajectory: bank_limit_deg = {bank_limit_deg!r}, expected in (0, 90)")
    if not (tolerance_m > 0.0 and math.isfinite(tolerance_m)):
        raise WaypointError(f"thin_trajectory: tolerance_m = {tolerance_m!r}, expected a finite value > 0")
    if acceptance_radius_m is not None and not (acceptance_radius_m > 0.0 and math.isfinite(acceptance_radius_m)):
        raise WaypointError(f"thin_trajectory: acceptance_radius_m = {acceptance_radius_m!r}, expected a finite value > 0 or None")
    s = traj.scenario
    bank = math.radians(bank_limit_deg)
    path = _Path(traj)
    n = s.slots

    def radius(i: int, j: int) -> float:
        return float(turn_radius_m(path.slowest(i, j), bank, s.g_mps2))

    def length(i: int, j: int) -> float:
        return float(np.hypot(*(path.point(j) - path.point(i))))

    def fits(i: int, j: int) -> bool:
        return length(i, j) >= radius(i, j)

    end = n if s.periodic else n - 1
    greedy = _greedy_legs(path, end, tolerance_m, fits)
    legs = _optimal_legs(path, end, tolerance_m, fits, greedy)

    # Waypoints: the start of every leg, plus the end of the last leg for a non-periodic plan.
    wps: list[Waypoint] = []
    leg_info = [(radius(i, j), float(path.deviation(i, j).max()), path.mean_speed(i, j), length(i, j)) for i, j in legs]
    up = s.altitude_m
    for k, (i, j) in enumerate(legs):
        if k == 0:
            if s.periodic:  # reached by the closing leg
                r, dev, v, _ = leg_info[-1]
            else:
                r, dev, v = 0.0, 0.0, float(path.speed[0, 0])
        else:
            r, dev, v, _ = leg_info[k - 1]
        q = path.point(i)
        wps.append(Waypoint(float(q[0]), float(q[1]), up, v, i * path.dt, i, r, dev))
    if not s.periodic:
        i_end = legs[-1][1]
        r, dev, v, _ = leg_info[-1]
        q = path.point(i_end)
        wps.append(Waypoint(float(q[0]), float(q[1]), up, v, i_end * path.dt, i_end, r, dev))

    radii = [info[0] for info in leg_info]
    lengths = [info[3] for info in leg_info]
    max_dev = max(info[1] for info in leg_info)
    min_spacing = min(radii)
    min_leg = min(lengths)
    acceptance = min(0.5 * min_leg, min_spacing) if acceptance_radius_m is None else float(acceptance_radius_m)
    if not acceptance > 0:  # a degenerate plan (no motion): fall back to the tolerance
        acceptance = tolerance_m
    return WaypointPlan(
        waypoints=tuple(wps),
        periodic=s.periodic,
        bank_limit_rad=bank,
        min_spacing_m=min_spacing,
        tolerance_m=tolerance_m,
        max_cross_track_m=max_dev,
        acceptance_radius_m=acceptance,
        tolerance_met=bool(max_dev <= tolerance_m),
        spacing_met=bool(all(ln >= r for ln, r in zip(lengths, radii))),
        min_leg_m=min_leg,
    )


def reference_trajectory(plan: WaypointPlan, scenario: Scenario, *, algorithm: str = "mission") -> Trajectory:
    """The schedule a waypoint mission implies: its polyline flown at each leg's airspeed.

    For flying a mission file that has no planned trajectory behind it: the horizon becomes one
    pass over the legs (closing back to the first waypoint when ``plan.periodic``), sampled at the
    scenario's slot length; the velocity is the polyline's finite difference per slot and the
    acceleration its change, so corners show as the accelerations a point mass would need (a
    reference for track error and the energy model, not a flyable plan). A mission carries no
    radio plan: powers and forwarding rates are zero, so its secrecy and EE are zero.
    """
    wps = plan.waypoints
    if len(wps) < 2:
        raise WaypointError(f"reference_trajectory: {len(wps)} waypoint(s), expected at least 2")
    points = [(w.east_m, w.north_m) for w in wps]
    speeds = [w.airspeed_mps for w in wps[1:]]
    if plan.periodic:
        points.append(points[0])
        speeds.append(wps[0].airspeed_mps)
    xy = np.asarray(points, dtype=float)
    leg_m = np.hypot(*np.diff(xy, axis=0).T)
    if not np.all(np.asarray(speeds) > 0):
        raise WaypointError(f"reference_trajectory: leg airspeeds {speeds} must all be > 0")
    leg_s = leg_m / np.asarray(speeds)
    t_knots = np.concatenate([[0.0], np.cumsum(leg_s)])
    horizon_s = float(t_knots[-1])
    slots = max(3, int(round(horizon_s / scenario.dt_s)))
    s = scenario.with_changes(horizon_s=horizon_s, slots=slots, periodic=plan.periodic,
                              start_m=(float(xy[0, 0]), float(xy[0, 1])), name=f"{scenario.name}-{algorithm}")
    t = np.arange(slots + 2) * s.dt_s
    if plan.periodic:  # the loop goes on past the horizon: slot N's velocity leads back into slot 1
        t = np.mod(t, horizon_s)
    q_ext = np.column_stack([np.interp(t, t_knots, xy[:, 0]), np.interp(t, t_knots, xy[:, 1])])
    v_ext = np.diff(q_ext, axis=0) / s.dt_s
    a = np.diff(v_ext, axis=0) / s.dt_s
    zeros = np.zeros(slots)
    return Trajectory(algorithm=algorithm, scenario=s, q_m=q_ext[:slots], v_mps=v_ext[:slots], a_mps2=a[:slots],
                      p_b_W=zeros, p_u_W=zeros, zeta=zeros, converged=True, status="from a waypoint mission")
