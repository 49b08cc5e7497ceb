"""Zeng & Zhang 2017's circular baseline: a circle centred above the user, flown at constant speed.

Zeng & Zhang, "Energy-efficient communication with a fixed-wing UAV", IEEE Trans. Wireless
Commun. 16(6), 2017, Section IV. On a circle of radius ``r`` at speed ``V`` the acceleration is
purely centripetal, ``|a| = V^2 / r``, so the exact propulsion power (their eq. (7)) is

    P(V, r) = c1 V^3 + (c2 / V) (1 + V^4 / (g^2 r^2)) = (c1 + c2 / (g^2 r^2)) V^3 + c2 / V.   (1)

(1) is convex in V > 0 (both coefficients positive); ``dP/dV = 3 (c1 + c2/(g^2 r^2)) V^2 - c2/V^2``
vanishes at

    V*(r) = (c2 / (3 (c1 + c2 / (g^2 r^2))))^(1/4),                                          (2)

which is clipped to ``[v_min, min(v_max, sqrt(a_max r))]`` (speed limits and ``V^2 / r <= a_max``).
The distance to the user is constant, ``sqrt(H^2 + r^2)``, so Zeng's single-user energy efficiency

    EE(r) = B log2(1 + gamma P_tx / (H^2 + r^2)) / P(V*(r), r)   [bit/J]                     (3)

is a 1-D function of ``r``, maximised on a log-spaced grid and refined with a bounded scalar
search. ``P_tx`` is the UAV's average transmit power ``uav_avg_W`` (Zeng's constant power; the
zeng2017 preset's 10 dBm gives 30 dB SNR straight above the user). This objective is Zeng's
non-secure one even for a scenario with adversaries: MODEL.md item 11 notes the paper's
"circular" row of Table I is this number, not a secrecy result.

The plan (:func:`circular_plan`) samples the circle into the N slots so that MODEL.md's linear
kinematics hold exactly: with angle step ``delta`` per slot, ``v[n]`` tangent of magnitude
``2 r tan(delta / 2) / dt`` and ``a[n] = (v[n+1] - v[n]) / dt`` give
``q[n+1] = q[n] + v[n] dt + a[n] dt^2 / 2`` to rounding. A periodic mission must close after N
slots, so ``N delta = 2 pi L`` with an integer number of laps ``L``: for each ``L`` the radius is
re-optimised with the speed tied to it, and the best closed circle is flown (the plan is the
constrained optimum, a little off the continuous one of :func:`circular_optimum`). The circle
starts at the point nearest ``start_m`` and does not pass over the BS unless that point lies on it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from .energy import propulsion_power_W
from .evaluate import slot_rates
from .scenario import Scenario
from .trajectory import Trajectory
from .errors import InputError

__all__ = [
    "PowerStep",
    "CircleOptimum",
    "circle_power_W",
    "circle_speed_mps",
    "circle_ee_bit_per_J",
    "circular_optimum",
    "circle_samples",
    "circular_plan",
    "constant_powers",
    "constant_power_step",
    "plan_with_powers",
]

PowerStep = Callable[[Scenario, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``(scenario, q_m (N, 2) [m]) -> (p_b_W (N,), p_u_W (N,), zeta (N,) [bit/s/Hz])``."""

_R_MAX_M = 1e5  # beyond 100 km the rate of (3) is negligible for any sensible scenario


@dataclass(frozen=True)
class CircleOptimum:
    """Zeng's optimal circle: ``radius_m`` [m], ``speed_mps`` [m/s], its energy efficiency (3)
    ``ee_bit_per_J`` [bit/J] and propulsion power (1) ``power_W`` [W]; ``rate_se`` the constant
    user spectral efficiency [bit/s/Hz] at ``transmit_power_W`` [W]; ``laps`` the number of laps
    in the horizon (an integer for a periodic plan, fractional for the continuous optimum)."""

    radius_m: float
    speed_mps: float
    ee_bit_per_J: float
    power_W: float
    rate_se: float
    transmit_power_W: float
    laps: float


def circle_power_W(scenario: Scenario, radius_m: float | np.ndarray, speed_mps: float | np.ndarray) -> np.ndarray:
    """Propulsion power on a circle, eq. (1): ``(c1 + c2/(g^2 r^2)) V^3 + c2/V`` [W]."""
    s = scenario
    r = np.asarray(radius_m, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    return (s.c1_kg_per_m + s.c2_kg_m3_per_s4 / (s.g_mps2**2 * r**2)) * v**3 + s.c2_kg_m3_per_s4 / v


def circle_speed_mps(scenario: Scenario, radius_m: float | np.ndarray) -> np.ndarray:
    """Power-minimising speed on a circle, eq. (2), clipped to ``[v_min, min(v_max, sqrt(a_max r))]``.

    Where ``sqrt(a_max r) < v_min`` no speed is feasible; the result is then ``v_min`` and
    :func:`circle_ee_bit_per_J` reports 0 for it.
    """
    s = scenario
    r = np.asarray(radius_m, dtype=float)
    v = (s.c2_kg_m3_per_s4 / (3.0 * (s.c1_kg_per_m + s.c2_kg_m3_per_s4 / (s.g_mps2**2 * r**2)))) ** 0.25
    v_hi = np.minimum(s.v_max_mps, np.sqrt(s.a_max_mps2 * r))
    return np.maximum(np.minimum(v, v_hi), s.v_min_mps)


def _rate_se(scenario: Scenario, radius_m: float | np.ndarray) -> np.ndarray:
    """User spectral efficiency on a circle above the user, ``log2(1 + gamma P_tx / (H^2 + r^2))``."""
    r = np.asarray(radius_m, dtype=float)
    return np.log2(1.0 + scenario.gamma_m2_per_W * scenario.uav_avg_W / (scenario.altitude_m**2 + r**2))


def circle_ee_bit_per_J(scenario: Scenario, radius_m: float | np.ndarray, speed_mps: float | np.ndarray | None = None) -> np.ndarray:
    """Zeng's single-user energy efficiency of a circle, eq. (3) [bit/J]; 0 where infeasible.

    ``speed_mps`` defaults to the optimal :func:`circle_speed_mps`.
    """
    s = scenario
    r = np.asarray(radius_m, dtype=float)
    v = circle_speed_mps(s, r) if speed_mps is None else np.asarray(speed_mps, dtype=float)
    ee = s.bandwidth_Hz * _rate_se(s, r) / circle_power_W(s, r, v)
    tol = 1e-9
    feasible = (v >= s.v_min_mps * (1 - tol)) & (v <= s.v_max_mps * (1 + tol)) & (v**2 <= s.a_max_mps2 * r * (1 + tol))
    return np.where(feasible, ee, 0.0)


def _maximise_1d(f: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, points: int = 400) -> tuple[float, float]:
    """Maximise ``f`` on ``[lo, hi]``: a log-spaced grid, then a bounded scalar search around its best."""
    grid = np.geomspace(lo, hi, points) if lo > 0 else np.linspace(lo, hi, points)
    values = f(grid)
    i = int(np.argmax(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, points - 1)]
    if b > a:
        res = minimize_scalar(lambda x: -float(f(np.asarray(x))), bounds=(a, b), method="bounded", options={"xatol": 1e-9 * b})
        if -res.fun >= values[i]:
            return float(res.x), float(-res.fun)
    return float(grid[i]), float(values[i])


def circular_optimum(scenario: Scenario) -> CircleOptimum:
    """The continuous optimum of eq. (3) over the radius (speed from eq. (2)).

    The radius ranges over ``[v_min^2 / a_max, 100 km]`` (below it no speed is feasible).
    """
    s = scenario
    r_lo = s.v_min_mps**2 / s.a_max_mps2
    r, ee = _maximise_1d(lambda r: circle_ee_bit_per_J(s, r), r_lo, _R_MAX_M)
    v = float(circle_speed_mps(s, r))
    return CircleOptimum(
        radius_m=r,
        speed_mps=v,
        ee_bit_per_J=ee,
        power_W=float(circle_power_W(s, r, v)),
        rate_se=float(_rate_se(s, r)),
        transmit_power_W=s.uav_avg_W,
        laps=v * s.horizon_s / (2 * math.pi * r),
    )


def _discrete_speed_accel(step_rad: float, radius_m: float | np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Slot speed and acceleration magnitude of a sampled circle (see the module docstring)."""
    speed = 2.0 * radius_m * math.tan(step_rad / 2.0) / dt_s
    return speed, speed * 2.0 * math.sin(step_rad / 2.0) / dt_s


def _closed_circle(scenario: Scenario) -> tuple[float, float, float]:
    """Best periodic circle: ``(radius [m], angle step per slot [rad], ee [bit/J])``.

    For each integer lap count L (angle step ``2 pi L / N``) the sampled circle's speed and
    acceleration are linear in ``r``; the feasible ``r`` interval follows from the speed and
    acceleration limits, and (3) with the sampled circle's exact power is maximised over it.
    """
    s = scenario
    n, dt = s.slots, s.dt_s
    c = (s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
    best = (math.nan, math.nan, -1.0)
    for laps in range(1, n // 4 + 1):
        step = 2.0 * math.pi * laps / n
        unit_v, unit_a = _discrete_speed_accel(step, np.asarray(1.0), dt)
        r_lo = s.v_min_mps / float(unit_v)
        r_hi = min(s.v_max_mps / float(unit_v), s.a_max_mps2 / float(unit_a), _R_MAX_M)
        if r_hi < r_lo:
            continue
        # At q = (r, 0) the slot velocity is (0, unit_v r); (v[n+1] - v[n]) / dt points at angle
        # pi + step / 2 (inwards, tilted half a step ahead: a small along-track part).
        angle = math.pi + step / 2

        def ee(r: np.ndarray, unit_v: float = float(unit_v), unit_a: float = float(unit_a), angle: float = angle) -> np.ndarray:
            r = np.asarray(r, dtype=float)
            v = np.stack([np.zeros_like(r), unit_v * r], axis=-1)
            a = np.stack([unit_a * r * math.cos(angle), unit_a * r * math.sin(angle)], axis=-1)
            return s.bandwidth_Hz * _rate_se(s, r) / propulsion_power_W(v, a, *c)

        r, value = _maximise_1d(ee, r_lo, r_hi, points=200)
        if value > best[2]:
            best = (r, step, value)
    if not best[2] > 0:
        raise InputError(
            f"circular baseline: no closed circle fits N = {n} slots of {dt:.3g} s within v in "
            f"[{s.v_min_mps}, {s.v_max_mps}] m/s and a <= {s.a_max_mps2} m/s^2"
        )
    return best


def circle_samples(
    scenario: Scenario, radius_m: float, step_rad: float, start_angle_rad: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A circle above the user sampled into N slots, counter-clockwise, exact linear kinematics.

    Returns ``(q_m, v_mps, a_mps2)``, each (N, 2): ``q[n] = user + r (cos th_n, sin th_n)`` with
    ``th_n = th_0 + n step``; ``v[n]`` tangent with magnitude ``2 r tan(step/2) / dt``;
    ``a[n] = (v[n+1] - v[n]) / dt``. Then ``(v[n] + v[n+1]) dt / 2 = q[n+1] - q[n]``, which is
    MODEL.md's ``q[n+1] = q[n] + v[n] dt + a[n] dt^2 / 2`` with ``v[n+1] = v[n] + a[n] dt``.
    """
    s = scenario
    n, dt = s.slots, s.dt_s
    theta = start_angle_rad + step_rad * np.arange(n + 1)
    speed, _ = _discrete_speed_accel(step_rad, radius_m, dt)
    q = np.asarray(s.user_m) + radius_m * np.column_stack([np.cos(theta), np.sin(theta)])
    v = speed * np.column_stack([-np.sin(theta), np.cos(theta)])
    a = (v[1:] - v[:-1]) / dt
    return q[:-1], v[:-1], a


def constant_powers(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Constant average powers ``(p_b_W, p_u_W)`` (N,) [W] in the slots each node transmits.

    ``p_u = uav_avg_W`` in the slots the UAV forwards (2..N with a BS, all without),
    ``p_b = bs_avg_W`` in slots 1..N-1 (0 without a BS).
    """
    n = scenario.slots
    p_u = np.full(n, scenario.uav_avg_W)
    p_b = np.zeros(n)
    if scenario.has_bs:
        p_u[0] = 0.0
        p_b[:-1] = scenario.bs_avg_W
    return p_b, p_u


def constant_power_step(scenario: Scenario, q_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The baselines' default powers: :func:`constant_powers` with greedy forwarding (a :data:`PowerStep`).

    ``zeta`` from :func:`planner.evaluate.slot_rates` (greedy information causality).
    """
    p_b, p_u = constant_powers(scenario)
    return p_b, p_u, slot_rates(scenario, q_m, p_b, p_u).zeta


def plan_with_powers(
    algorithm: str, scenario: Scenario, q_m: np.ndarray, v_mps: np.ndarray, a_mps2: np.ndarray, power_step: PowerStep | None
) -> Trajectory:
    """A :class:`Trajectory` of a fixed flight path with powers from ``power_step`` (default constant)."""
    step = constant_power_step if power_step is None else power_step
    p_b, p_u, zeta = step(scenario, q_m)
    return Trajectory(algorithm=algorithm, scenario=scenario, q_m=q_m, v_mps=v_mps, a_mps2=a_mps2, p_b_W=p_b, p_u_W=p_u, zeta=zeta)


def circular_plan(scenario: Scenario, power_step: PowerStep | None = None) -> Trajectory:
    """Zeng's circular baseline as a plan (algorithm ``"circular"``).

    Periodic scenario: the best closed circle (integer laps in T, see :func:`_closed_circle`);
    otherwise the continuous optimum of :func:`circular_optimum` flown for T. The circle starts at
    the point nearest ``scenario.start_m``. ``power_step`` is a :data:`PowerStep`; the default is
    :func:`constant_power_step`.
    """
    s = scenario
    if s.periodic:
        radius, step, _ = _closed_circle(s)
    else:
        opt = circular_optimum(s)
        radius = opt.radius_m
        step = 2.0 * math.atan(opt.speed_mps * s.dt_s / (2.0 * radius))
    dx, dy = s.start_m[0] - s.user_m[0], s.start_m[1] - s.user_m[1]
    start_angle = math.atan2(dy, dx) if (dx, dy) != (0.0, 0.0) else 0.0
    q, v, a = circle_samples(s, radius, step, start_angle)
    return plan_with_powers("circular", s, q, v, a, power_step)
