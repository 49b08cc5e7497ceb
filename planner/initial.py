"""The default initial trajectory of the SCA algorithms (MODEL.md "Initial trajectory matters").

SCA only finds the stationary point nearest its start, so the start is derived from the geometry:

1. The loiter point ``P``: the point of the plane with the best per-slot worst-case secrecy
   (planner.bound.best_secrecy_point, at the UAV's peak power; for the paper's nodes about
   (0, -70) m, about 1 bit/s/Hz), or any point the caller gives (``zeng_ee`` loiters over the
   user).
2. A family of closed reference loops through the mission start ``S`` (over the BS in the
   presets): a turn circle at S and a loiter circle of radius ``r`` around P joined by their
   outer tangents, with ``k`` extra full turns around P: fly out, loiter, return
   (:func:`reference_loop`). The turn and the legs are flown at a transit speed ``v_t``, the
   loiter at the speed that fills the horizon. Of the (r, k, v_t) candidates within the speed
   limits and ``0.9 a_max`` of centripetal acceleration, the one with the best proxy energy
   efficiency is chosen: the mean per-point worst-case secrecy (planner.bound.secrecy_se_map at
   the UAV's average power) over the mean exact propulsion power of the loop (planner.energy).
   (SCA changes speeds slowly, through Zeng's linearised slack, so a start that already flies
   fast between the nodes and slowly at P saves many iterations.) The proxy ignores the speed
   changes, so the two best candidates (always including the best constant-speed loop) are
   projected (step 3) and judged by the exact EE with P1's powers; the better is the start.
3. The reference is projected onto the kinematics by a small convex problem (Clarabel):
   minimise ``sum |q - q_ref|^2`` subject to the linear kinematics, periodic closure, start
   point, ``|v| <= v_max``, ``|a| <= a_max`` and ``v . t_ref >= v_min`` (``t_ref`` the reference
   direction; this implies ``|v| >= v_min`` and keeps the problem convex). The result satisfies
   every trajectory constraint, so Zeng's speed slack is feasible at it.

Any saved :class:`~planner.trajectory.Trajectory` of the same scenario shape can be the start
instead (:func:`initial_trajectory` with ``start=``); it is used as is when it satisfies the
kinematics and limits, and projected as in step 3 otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from .bound import best_secrecy_point, secrecy_se_map
from .circular import constant_powers
from .energy import propulsion_power_W
from .evaluate import evaluate
from .power_step import solve_power_step
from .solver import solve_clarabel
from .scenario import Scenario
from .trajectory import Trajectory
from .trajectory_step import LENGTH_UNIT_M, kinematics_constraints
from .errors import InputError, RunFailure

__all__ = ["LoopDesign", "loiter_point", "design_loops", "reference_loop", "project_onto_kinematics", "initial_trajectory"]

_LOOPS = range(0, 8)
_RADII_M = np.geomspace(20.0, 600.0, 16)
_TRANSIT_SPEEDS = np.linspace(0.05, 0.5, 7)  # fractions of the speed range above v_min
_ACCEL_MARGIN = 0.9  # V^2 / r <= 0.9 a_max leaves the projection room
_FEASIBILITY_TOL = 1e-6  # [m, m/s, m/s^2]: a saved start within this is used as is


@dataclass(frozen=True)
class LoopDesign:
    """The chosen reference loop: loiter centre ``P`` [m], loiter radius [m], extra loops, loiter
    speed [m/s], its proxy EE [bit/J], transit speed [m/s] and the radius of the turn at S [m]."""

    loiter_m: np.ndarray
    radius_m: float
    loops: int
    speed_mps: float
    proxy_ee_bit_per_J: float
    transit_speed_mps: float
    turn_radius_m: float


def loiter_point(scenario: Scenario) -> np.ndarray:
    """The point of best per-slot worst-case secrecy (planner.bound.best_secrecy_point) [m]."""
    point, _ = best_secrecy_point(scenario)
    return np.asarray(point, dtype=float)


def _frame(scenario: Scenario, loiter_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Start S, unit vector u along S -> P, its left normal w, and the distance |P - S|."""
    start = np.asarray(scenario.start_m, dtype=float)
    d = np.asarray(loiter_m, dtype=float) - start
    dist = float(np.hypot(*d))
    u = d / dist if dist > 1e-9 else np.array([1.0, 0.0])
    return start, u, np.array([-u[1], u[0]]), dist


def reference_loop(scenario: Scenario, loiter_m: np.ndarray, radius_m: float, loops: int,
                   transit_speed_mps: float | None = None, turn_radius_m: float | None = None
                   ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The out-loiter-return loop sampled at the slot times: positions (N, 2) [m], unit tangents
    (N, 2), its length [m] and the loiter speed [m/s] (``nan`` if the horizon is too short).

    In the frame with S at the origin and ``u`` along S -> P: a turn circle of radius ``r_s``
    (``turn_radius_m``, default ``radius_m``) centred at ``C_S = (r_s, 0)`` (S on it, farthest
    from P) and the loiter circle of radius ``r = radius_m`` centred at P, joined by their two
    outer tangents (a "belt"). Counter-clockwise: from S around ``C_S`` to the lower tangent, out
    along it, ``loops`` full turns (plus the part between the tangents) around P, back along the
    upper tangent, around ``C_S`` into S. With ``theta = arccos((r_s - r) / l)`` (``l`` the distance
    of the centres) the tangents touch both circles at the angles ``-theta`` and ``+theta``.
    The turn and the legs are flown at ``transit_speed_mps`` and the loiter circle at the speed that
    fills the rest of the horizon; without a transit speed the whole loop is flown at one speed.
    """
    start, u, w, dist = _frame(scenario, loiter_m)
    r = float(radius_m)
    r_s = r if turn_radius_m is None else float(turn_radius_m)
    ell = dist - r_s
    if ell <= abs(r_s - r) + 1e-9:  # P too close: loops around one circle through S
        ell, r_s = 0.0, r
        theta = math.pi / 2
        leg = 0.0
    else:
        theta = math.acos((r_s - r) / ell)
        leg = math.sqrt(ell**2 - (r_s - r) ** 2)
    seg = np.array([r_s * (math.pi - theta), leg, r * (2 * theta + 2 * math.pi * loops), leg, r_s * (math.pi - theta)])
    length = float(seg.sum())
    transit = float(seg[[0, 1, 3, 4]].sum())
    if transit_speed_mps is None:
        speeds = np.full(5, length / scenario.horizon_s)
    else:
        t_loiter = scenario.horizon_s - transit / transit_speed_mps
        v_l = seg[2] / t_loiter if t_loiter > 0 else math.nan
        if not (t_loiter > 0 and v_l > 0):
            return np.zeros((scenario.slots, 2)), np.zeros((scenario.slots, 2)), length, math.nan
        speeds = np.array([transit_speed_mps, transit_speed_mps, v_l, transit_speed_mps, transit_speed_mps])
    seg_t = seg / speeds
    t_ends = np.cumsum(seg_t)
    t = np.arange(scenario.slots) * scenario.dt_s
    idx = np.minimum(np.searchsorted(t_ends, t, side="right"), 4)
    t0 = np.concatenate([[0.0], t_ends[:-1]])[idx]
    arc = (t - t0) * speeds[idx]  # distance flown within the current segment
    c_s, c_p = np.array([r_s, 0.0]), np.array([r_s + ell, 0.0])
    pos = np.empty((scenario.slots, 2))
    tan = np.empty((scenario.slots, 2))

    def on_circle(mask: np.ndarray, centre: np.ndarray, radius: float, th: np.ndarray) -> None:
        pos[mask] = centre + radius * np.column_stack([np.cos(th), np.sin(th)])
        tan[mask] = np.column_stack([-np.sin(th), np.cos(th)])

    def on_line(mask: np.ndarray, a: np.ndarray, b: np.ndarray, along: np.ndarray) -> None:
        d = (b - a) / max(float(np.hypot(*(b - a))), 1e-12)
        pos[mask] = a + np.outer(along, d)
        tan[mask] = d

    n_lo = np.array([math.cos(-theta), math.sin(-theta)])
    n_up = np.array([math.cos(theta), math.sin(theta)])
    i = idx == 0
    on_circle(i, c_s, r_s, math.pi + arc[i] / r_s)
    i = idx == 1
    on_line(i, c_s + r_s * n_lo, c_p + r * n_lo, arc[i])
    i = idx == 2
    on_circle(i, c_p, r, -theta + arc[i] / r)
    i = idx == 3
    on_line(i, c_p + r * n_up, c_s + r_s * n_up, arc[i])
    i = idx == 4
    on_circle(i, c_s, r_s, theta + arc[i] / r_s)
    q = start + np.outer(pos[:, 0], u) + np.outer(pos[:, 1], w)
    tangent = np.outer(tan[:, 0], u) + np.outer(tan[:, 1], w)
    return q, tangent, length, float(speeds[2])


def design_loops(scenario: Scenario, loiter_m: np.ndarray | None = None, keep: int = 2) -> list[LoopDesign]:
    """The ``keep`` loops (module docstring) with the best proxy EE over a small grid, best first.

    Grid: loiter radius ``r`` (``_RADII_M``), extra loops ``k`` (``_LOOPS``), transit speed
    (``_TRANSIT_SPEEDS`` of the speed range); the turn at S has radius
    ``max(r, v_t^2 / (0.9 a_max))`` and the loiter speed fills the horizon. A candidate must keep
    every speed in ``[v_min, v_max]`` and every centripetal acceleration below ``0.9 a_max``.
    The best constant-speed loop (transit speed = loiter speed) is always among those returned.
    """
    s = scenario
    p = loiter_point(s) if loiter_m is None else np.asarray(loiter_m, dtype=float)
    found: list[LoopDesign] = []
    constant: LoopDesign | None = None
    a_lim = _ACCEL_MARGIN * s.a_max_mps2
    v_transits = [None, *(s.v_min_mps + _TRANSIT_SPEEDS * (s.v_max_mps - s.v_min_mps))]
    for loops in _LOOPS:
        for r in _RADII_M:
            for v_t in v_transits:
                r_s = float(r) if v_t is None else max(float(r), v_t**2 / a_lim)
                q, t, length, v_l = reference_loop(s, p, float(r), loops, v_t, r_s)
                v_t = v_l if v_t is None else float(v_t)
                if not (s.v_min_mps <= v_l <= s.v_max_mps) or v_l**2 / r > a_lim:
                    continue
                vel = t * np.where(np.isclose(np.hypot(*(q - p).T), r, rtol=1e-6), v_l, v_t)[:, None]
                acc = (np.roll(vel, -1, axis=0) - vel) / s.dt_s
                power = propulsion_power_W(vel, acc, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
                sec = secrecy_se_map(s, q[:, 0], q[:, 1], s.uav_avg_W)[s.forwarding_slots]
                proxy = s.bandwidth_Hz * float(np.mean(sec)) / float(np.mean(power))
                design = LoopDesign(p, float(r), loops, float(v_l), proxy, float(v_t), r_s)
                found.append(design)
                if v_t == v_l and (constant is None or proxy > constant.proxy_ee_bit_per_J):
                    constant = design
    if not found:
        raise InputError(
            f"initial trajectory for scenario '{s.name}': no loop through the start {s.start_m} and the loiter point "
            f"{p.tolist()} fits v in [{s.v_min_mps}, {s.v_max_mps}] m/s and a <= {s.a_max_mps2} m/s^2 within "
            f"T = {s.horizon_s} s; pass a feasible start trajectory instead"
        )
    found.sort(key=lambda d: -d.proxy_ee_bit_per_J)
    chosen = found[:keep]
    if constant is not None and constant not in chosen:
        chosen[-1] = constant
    return chosen


def project_onto_kinematics(scenario: Scenario, q_ref_m: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trajectory closest to ``q_ref_m`` (N, 2) [m] that satisfies every kinematic constraint.

    ``direction`` (N, 2): the intended direction of flight per slot (normalised here); the speed
    lower bound is imposed as ``v . direction >= v_min`` (convex, and implies ``|v| >= v_min``).
    Returns ``(q_m, v_mps, a_mps2)``. Raises RuntimeError if Clarabel finds no such trajectory.
    """
    s, L = scenario, LENGTH_UNIT_M
    n = s.slots
    t = np.asarray(direction, dtype=float)
    t = t / np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-12)[:, None]
    q, v, a = cp.Variable((n, 2)), cp.Variable((n, 2)), cp.Variable((n, 2))
    cons = kinematics_constraints(s, q, v, a, np.asarray(s.start_m, dtype=float) / L)
    # The speed limits are on the air-relative velocity (MODEL.md "Steady wind").
    v_air = v - np.asarray(s.wind_en_mps, dtype=float) / L if s.has_wind else v
    cons += [
        cp.norm(v_air, 2, axis=1) <= s.v_max_mps / L * (1 - 1e-6),
        cp.norm(a, 2, axis=1) <= s.a_max_mps2 / L * (1 - 1e-6),
        cp.sum(cp.multiply(t, v_air), axis=1) >= s.v_min_mps / L * (1 + 1e-6),
    ]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(q - np.asarray(q_ref_m) / L) / n), cons)
    outcome = solve_clarabel(prob)
    if not outcome.usable or q.value is None:
        raise RunFailure(
            f"initial trajectory for scenario '{s.name}': projection onto the kinematics ended '{outcome.status}' "
            "(expected 'optimal'); the reference loop cannot be flown within the speed and acceleration limits"
        )
    return np.asarray(q.value) * L, np.asarray(v.value) * L, np.asarray(a.value) * L


def _feasible(traj: Trajectory) -> bool:
    return evaluate(traj).flight_violation <= _FEASIBILITY_TOL and bool(
        np.allclose(traj.q_m[0], traj.scenario.start_m, atol=_FEASIBILITY_TOL))


def initial_trajectory(scenario: Scenario, start: Trajectory | None = None, *, loiter_m: np.ndarray | None = None,
                       algorithm: str = "initial") -> Trajectory:
    """A feasible start for the SCA algorithms (zero powers; the power step sets them).

    ``start``: a saved trajectory to start from (same slot count; used as is when feasible,
    otherwise projected onto the kinematics). Without it, the stadium-and-loiter loop of the
    module docstring around ``loiter_m`` (default: the best worst-case secrecy point).
    """
    s = scenario
    zeros = np.zeros(s.slots)
    if start is not None:
        if start.scenario.slots != s.slots:
            raise InputError(
                f"initial trajectory: the start has N = {start.scenario.slots} slots, the scenario '{s.name}' has "
                f"N = {s.slots}; plan with the same slot count or resample the start"
            )
        cand = Trajectory(algorithm, s, start.q_m, start.v_mps, start.a_mps2, zeros, zeros, zeros)
        if _feasible(cand):
            return cand
        q, v, a = project_onto_kinematics(s, start.q_m, start.v_mps)
        return Trajectory(algorithm, s, q, v, a, zeros, zeros, zeros)
    best: tuple[float, Trajectory] | None = None
    for design in design_loops(s, loiter_m):
        v_t = None if design.transit_speed_mps == design.speed_mps else design.transit_speed_mps
        q_ref, t_ref, _, _ = reference_loop(s, design.loiter_m, design.radius_m, design.loops, v_t, design.turn_radius_m)
        q, v, a = project_onto_kinematics(s, q_ref, t_ref)
        cand = Trajectory(algorithm, s, q, v, a, zeros, zeros, zeros)
        if s.adversaries or s.has_bs:  # judge by the exact worst-case EE with P1's powers
            sol = solve_power_step(s, q)
            score = evaluate(cand.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)).ee_bit_per_J
        else:  # nothing to optimise in the powers: the baselines' constant average
            p_b, p_u = constant_powers(s)
            score = evaluate(cand.replace(p_b_W=p_b, p_u_W=p_u)).ee_bit_per_J
        if best is None or score > best[0]:
            best = (score, cand)
    return best[1]
