"""The default initial trajectory of the SCA algorithms (MODEL.md "Initial trajectory matters").

SCA only finds the stationary point nearest its start, so the start is derived from the geometry:

1. The loiter point ``P``: the point of the plane with the best per-slot worst-case secrecy
   (planner.bound.best_secrecy_point, at the UAV's peak power; for the paper's nodes about
   (0, -70) m, about 1 bit/s/Hz), or any point the caller gives (``zeng_ee`` loiters over the
   user).
2. A family of closed reference loops through the mission start ``S`` (over the BS in the
   presets): a "stadium" of two turns of radius ``r`` joined by two straight legs along
   ``S -> P``, with ``k`` extra full circles of radius ``r`` around ``P``: fly out, loiter ``k``
   times around P, return. The loop is flown at the constant speed ``V = length / T`` (the
   mission's periodic closure needs no speed change). Of the (r, k) candidates with
   ``v_min <= V <= v_max`` and ``V^2 / r <= 0.9 a_max``, the one with the best proxy energy
   efficiency is chosen: the mean per-point worst-case secrecy (planner.bound.secrecy_se_map at
   the UAV's average power) over the exact propulsion power of the loop (planner.energy).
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

from .energy import propulsion_power_W
from .evaluate import evaluate
from .power_step import solve_clarabel
from .scenario import Scenario
from .trajectory import Trajectory
from .trajectory_step import LENGTH_UNIT_M, kinematics_constraints

__all__ = ["LoopDesign", "loiter_point", "design_loop", "reference_loop", "project_onto_kinematics", "initial_trajectory"]

_LOOPS = range(0, 10)
_RADII_M = np.geomspace(20.0, 600.0, 36)
_ACCEL_MARGIN = 0.9  # V^2 / r <= 0.9 a_max leaves the projection room
_FEASIBILITY_TOL = 1e-6  # [m, m/s, m/s^2]: a saved start within this is used as is


@dataclass(frozen=True)
class LoopDesign:
    """The chosen reference loop: loiter centre ``P`` [m], radius [m], extra loops, speed [m/s]."""

    loiter_m: np.ndarray
    radius_m: float
    loops: int
    speed_mps: float
    proxy_ee_bit_per_J: float


def loiter_point(scenario: Scenario) -> np.ndarray:
    """The point of best per-slot worst-case secrecy (planner.bound.best_secrecy_point) [m]."""
    from .bound import best_secrecy_point

    point, _ = best_secrecy_point(scenario)
    return np.asarray(point, dtype=float)


def _frame(scenario: Scenario, loiter_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Start S, unit vector u along S -> P, its left normal w, and the distance |P - S|."""
    start = np.asarray(scenario.start_m, dtype=float)
    d = np.asarray(loiter_m, dtype=float) - start
    dist = float(np.hypot(*d))
    u = d / dist if dist > 1e-9 else np.array([1.0, 0.0])
    return start, u, np.array([-u[1], u[0]]), dist


def reference_loop(scenario: Scenario, loiter_m: np.ndarray, radius_m: float, loops: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Positions (N, 2) [m], unit tangents (N, 2) and length [m] of the stadium-and-loiter loop.

    In the frame with S at the origin and ``u`` along S -> P: a quarter turn around
    ``C_S = (r, 0)`` from S, the lower leg to ``C_P = (d, 0)``, a half turn plus ``loops`` full
    turns around ``C_P`` (counter-clockwise), the upper leg back, and a quarter turn into S. When
    P is closer to S than ``r`` the legs vanish and the loop is ``loops + 1`` circles through S
    centred on the way to P. Sampled at constant speed at the slot times ``n dt``.
    """
    start, u, w, dist = _frame(scenario, loiter_m)
    r = float(radius_m)
    leg = max(dist - r, 0.0)  # straight length between the two turn centres
    c_s, c_p = r, r + leg  # turn centres on the u axis
    seg = np.array([math.pi * r / 2, leg, math.pi * r * (1 + 2 * loops), leg, math.pi * r / 2])
    length = float(seg.sum())
    ends = np.cumsum(seg)
    arc = np.arange(scenario.slots) * length / scenario.slots
    x = np.empty_like(arc)
    y = np.empty_like(arc)
    tx = np.empty_like(arc)
    ty = np.empty_like(arc)
    # 1: quarter turn around C_S, angle pi -> 3 pi / 2
    i = arc < ends[0]
    th = math.pi + arc[i] / r
    x[i], y[i], tx[i], ty[i] = c_s + r * np.cos(th), r * np.sin(th), -np.sin(th), np.cos(th)
    # 2: lower leg
    i = (arc >= ends[0]) & (arc < ends[1])
    x[i], y[i], tx[i], ty[i] = c_s + (arc[i] - ends[0]), -r, 1.0, 0.0
    # 3: around C_P, angle -pi/2 -> pi/2 + 2 pi loops
    i = (arc >= ends[1]) & (arc < ends[2])
    th = -math.pi / 2 + (arc[i] - ends[1]) / r
    x[i], y[i], tx[i], ty[i] = c_p + r * np.cos(th), r * np.sin(th), -np.sin(th), np.cos(th)
    # 4: upper leg back
    i = (arc >= ends[2]) & (arc < ends[3])
    x[i], y[i], tx[i], ty[i] = c_p - (arc[i] - ends[2]), r, -1.0, 0.0
    # 5: quarter turn into S, angle pi/2 -> pi
    i = arc >= ends[3]
    th = math.pi / 2 + (arc[i] - ends[3]) / r
    x[i], y[i], tx[i], ty[i] = c_s + r * np.cos(th), r * np.sin(th), -np.sin(th), np.cos(th)
    q = start + np.outer(x, u) + np.outer(y, w)
    t = np.outer(tx, u) + np.outer(ty, w)
    return q, t, length


def design_loop(scenario: Scenario, loiter_m: np.ndarray | None = None) -> LoopDesign:
    """Choose the radius and loop count of the reference loop by its proxy EE (module docstring)."""
    from .bound import secrecy_se_map

    s = scenario
    p = loiter_point(s) if loiter_m is None else np.asarray(loiter_m, dtype=float)
    best: LoopDesign | None = None
    for loops in _LOOPS:
        for r in _RADII_M:
            q, t, length = reference_loop(s, p, float(r), loops)
            speed = length / s.horizon_s
            if not (s.v_min_mps <= speed <= s.v_max_mps) or speed**2 / r > _ACCEL_MARGIN * s.a_max_mps2:
                continue
            vel = speed * t
            # centripetal acceleration of the constant-speed loop (zero on the legs)
            acc = np.roll(vel, -1, axis=0) - vel
            acc /= s.dt_s
            power = propulsion_power_W(vel, acc, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
            sec = secrecy_se_map(s, q[:, 0], q[:, 1], s.uav_avg_W)
            if s.has_bs:
                sec = sec[1:]
            proxy = s.bandwidth_Hz * float(np.mean(sec)) / float(np.mean(power))
            if best is None or proxy > best.proxy_ee_bit_per_J:
                best = LoopDesign(p, float(r), loops, float(speed), proxy)
    if best is None:
        raise ValueError(
            f"initial trajectory for scenario '{s.name}': no loop through the start {s.start_m} and the loiter point "
            f"{p.tolist()} fits v in [{s.v_min_mps}, {s.v_max_mps}] m/s and a <= {s.a_max_mps2} m/s^2 within "
            f"T = {s.horizon_s} s; pass a feasible start trajectory instead"
        )
    return best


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
    cons += [
        cp.norm(v, 2, axis=1) <= s.v_max_mps / L * (1 - 1e-6),
        cp.norm(a, 2, axis=1) <= s.a_max_mps2 / L * (1 - 1e-6),
        cp.sum(cp.multiply(t, v), axis=1) >= s.v_min_mps / L * (1 + 1e-6),
    ]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(q - np.asarray(q_ref_m) / L) / n), cons)
    outcome = solve_clarabel(prob)
    if not outcome.usable or q.value is None:
        raise RuntimeError(
            f"initial trajectory for scenario '{s.name}': projection onto the kinematics ended '{outcome.status}' "
            "(expected 'optimal'); the reference loop cannot be flown within the speed and acceleration limits"
        )
    return np.asarray(q.value) * L, np.asarray(v.value) * L, np.asarray(a.value) * L


def _feasible(traj: Trajectory) -> bool:
    m = evaluate(traj)
    return max(m.kinematics_residual, m.speed_violation_mps, m.accel_violation_mps2) <= _FEASIBILITY_TOL and bool(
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
            raise ValueError(
                f"initial trajectory: the start has N = {start.scenario.slots} slots, the scenario '{s.name}' has "
                f"N = {s.slots}; plan with the same slot count or resample the start"
            )
        cand = Trajectory(algorithm, s, start.q_m, start.v_mps, start.a_mps2, zeros, zeros, zeros)
        if _feasible(cand):
            return cand
        q, v, a = project_onto_kinematics(s, start.q_m, start.v_mps)
        return Trajectory(algorithm, s, q, v, a, zeros, zeros, zeros)
    design = design_loop(s, loiter_m)
    q_ref, t_ref, _ = reference_loop(s, design.loiter_m, design.radius_m, design.loops)
    q, v, a = project_onto_kinematics(s, q_ref, t_ref)
    return Trajectory(algorithm, s, q, v, a, zeros, zeros, zeros)
