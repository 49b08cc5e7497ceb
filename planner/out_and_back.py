"""Out-and-back baseline: straight from the start to the best secrecy point and back, as a racetrack.

Design. A fixed-wing aircraft cannot stop and reverse, so "out and back" is a racetrack (stadium):

1. the out leg runs straight from the start ``S`` (over the BS in the paper preset) to the point
   ``P*`` of best worst-case secrecy (:func:`planner.bound.best_secrecy_point`, at peak power);
2. at ``P*`` a semicircle of radius ``R`` turns the aircraft around; the back leg runs parallel to
   the out leg, offset by ``2 R``; a second semicircle at ``S`` closes the lap over the start;
3. the offset goes to whichever side of the line S-P* has the higher mean secrecy map along
   the lap (so the back leg does not cut through an adversary disk when the other side is clear);
4. the speed ``V`` is constant. A periodic mission flies ``K`` whole laps in ``T``:
   ``K (2 L + 2 pi R) = V T`` with ``L = |P* - S|``. Feasibility needs ``V`` in
   ``[v_min, v_max]`` and ``V^2 / R <= a_max`` (the turnarounds' centripetal acceleration).
   Among the feasible ``(K, V, R)`` the one of least lap-average propulsion power is flown
   (Zeng & Zhang 2017 eq. (7): ``c1 V^3 + c2 / V`` on the legs, plus ``c2 V^3 / (g^2 R^2)`` in
   the turns). The lap time is then fixed by ``T``; wide turnarounds are the price of flying near
   the most economical speed instead of slowly with tight ones. A non-periodic mission flies the
   same closed loop (it also starts and ends over ``S``).

Kinematics. Slot velocities are the path's tangent velocity ``V t(s_n)`` at the arc lengths
``s_n = V n dt``, less their mean (for a closed curve the mean is ~0 and removing it makes the
position loop close exactly); accelerations ``a[n] = (v[n+1] - v[n]) / dt`` (cyclic) and positions
``q[n+1] = q[n] + (v[n] + v[n+1]) dt / 2`` from ``q[1] = S``, so MODEL.md's linear kinematics and
the periodic closure hold to rounding. ``|a[n]| = 2 V sin(delta/2) / dt <= V^2 / R``, so the
acceleration limit holds whenever the continuous turn respects it; the positions are the
trapezoidal integral of the path's velocity, within a fraction of a metre of the drawn stadium.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from .bound import best_secrecy_point, secrecy_se_map
from .circular import PowerStep, plan_with_powers
from .scenario import Scenario
from .trajectory import Trajectory
from .errors import InputError

__all__ = ["Racetrack", "racetrack_design", "racetrack_samples", "closed_loop_kinematics", "out_and_back_plan"]


@dataclass(frozen=True, eq=False)
class Racetrack:
    """A stadium-shaped loop: out leg ``start_m -> far_m`` [m], turn radius ``radius_m`` [m],
    back leg on the side ``side`` (+1 left of the out leg, -1 right), flown ``laps`` times at
    ``speed_mps`` [m/s]; ``avg_power_W`` its lap-average propulsion power [W]."""

    start_m: np.ndarray
    far_m: np.ndarray
    radius_m: float
    side: int
    laps: int
    speed_mps: float
    avg_power_W: float

    @property
    def leg_length_m(self) -> float:
        return float(np.hypot(*(self.far_m - self.start_m)))

    @property
    def lap_length_m(self) -> float:
        return 2.0 * self.leg_length_m + 2.0 * math.pi * self.radius_m


def _lap_power_W(s: Scenario, leg_m: float, speed: float, radius: float) -> float:
    """Lap-average propulsion power of a stadium at constant speed (time-weighted legs and turns)."""
    straight = s.c1_kg_per_m * speed**3 + s.c2_kg_m3_per_s4 / speed
    turn = straight + s.c2_kg_m3_per_s4 * speed**3 / (s.g_mps2**2 * radius**2)
    arc = 2.0 * math.pi * radius
    return (2.0 * leg_m * straight + arc * turn) / (2.0 * leg_m + arc)


def _best_speed_radius(s: Scenario, leg_m: float) -> tuple[int, float, float, float]:
    """``(laps, V, R, power)`` of least lap power with ``K (2 L + 2 pi R) = V T``, ``R >= V^2/a_max``."""
    t, a = s.horizon_s, s.a_max_mps2
    best: tuple[int, float, float, float] | None = None
    k = 1
    while True:
        # R(V) = (V T / K - 2 L) / (2 pi) >= V^2 / a  <=>  (2 pi K / a) V^2 - T V + 2 K L <= 0.
        qa, qb, qc = 2.0 * math.pi * k / a, -t, 2.0 * k * leg_m
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0:
            break  # more laps only shrink the feasible speeds further
        v_lo = max((-qb - math.sqrt(disc)) / (2 * qa), s.v_min_mps, 1e-9)
        v_hi = min((-qb + math.sqrt(disc)) / (2 * qa), s.v_max_mps)
        if v_lo <= v_hi:
            def radius(v: float) -> float:
                return max((v * t / k - 2.0 * leg_m) / (2.0 * math.pi), v * v / a)

            def power(v: float) -> float:
                return _lap_power_W(s, leg_m, v, radius(v))

            res = minimize_scalar(power, bounds=(v_lo, v_hi), method="bounded", options={"xatol": 1e-9})
            cands = [(float(res.x), float(res.fun)), (v_lo, power(v_lo)), (v_hi, power(v_hi))]
            v, p = min(cands, key=lambda c: c[1])
            if best is None or p < best[3]:
                best = (k, v, radius(v), p)
        k += 1
        if k > s.slots // 4:
            break
    if best is None:
        raise InputError(
            f"out-and-back baseline: a racetrack with {leg_m:.0f} m legs cannot close in T = {t} s within "
            f"v in [{s.v_min_mps}, {s.v_max_mps}] m/s and a <= {a} m/s^2 (needs T >= 2 sqrt(4 pi L / a_max) "
            f"= {2 * math.sqrt(4 * math.pi * leg_m / a):.0f} s)"
        )
    return best


def _path_point(track: Racetrack, arc_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (M, 2) [m] and unit tangent (M, 2) at arc lengths ``arc_m`` (M,) along one lap."""
    s0, p = track.start_m, track.far_m
    leg, r = track.leg_length_m, track.radius_m
    u = (p - s0) / leg if leg > 0 else np.array([1.0, 0.0])
    n = track.side * np.array([-u[1], u[0]])  # towards the back leg
    s = np.mod(arc_m, track.lap_length_m)[:, None]
    half = math.pi * r
    pos = np.empty((len(s), 2))
    tan = np.empty((len(s), 2))
    # Out leg.
    m = (s < leg)[:, 0]
    pos[m] = s0 + s[m] * u
    tan[m] = u
    # Far turn: centre far + r n, from far (angle of -n) sweeping pi towards the back leg.
    def turn(mask: np.ndarray, centre: np.ndarray, along: np.ndarray, heading: np.ndarray, inward: np.ndarray) -> None:
        """Semicircle about ``centre`` entered heading ``heading`` at ``centre - r inward``."""
        phi = along[mask] / r
        radial = -inward * np.cos(phi) + heading * np.sin(phi)
        pos[mask] = centre + r * radial
        tan[mask] = heading * np.cos(phi) + inward * np.sin(phi)

    m = ((s >= leg) & (s < leg + half))[:, 0]
    turn(m, p + r * n, s - leg, u, n)
    # Back leg: from far + 2 r n to start + 2 r n.
    m = ((s >= leg + half) & (s < 2 * leg + half))[:, 0]
    pos[m] = p + 2 * r * n - (s[m] - leg - half) * u
    tan[m] = -u
    # Near turn: centre start + r n, from start + 2 r n back to start.
    m = (s >= 2 * leg + half)[:, 0]
    turn(m, s0 + r * n, s - 2 * leg - half, -u, -n)
    return pos, tan


def closed_loop_kinematics(start_m: np.ndarray, velocity_mps: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact periodic slot kinematics from sampled path velocities (N, 2) [m/s].

    The mean velocity is removed (so the loop closes), ``a[n] = (v[n+1] - v[n]) / dt`` cyclically
    and ``q[n+1] = q[n] + (v[n] + v[n+1]) dt / 2`` from ``q[1] = start_m``. Returns ``(q, v, a)``.
    """
    v = np.asarray(velocity_mps, dtype=float)
    v = v - v.mean(axis=0)
    v_next = np.roll(v, -1, axis=0)
    a = (v_next - v) / dt_s
    steps = 0.5 * (v + v_next) * dt_s
    q = np.asarray(start_m, dtype=float) + np.vstack([np.zeros(2), np.cumsum(steps[:-1], axis=0)])
    return q, v, a


def racetrack_design(scenario: Scenario) -> Racetrack:
    """The racetrack of the module docstring for ``scenario`` (points, radius, side, laps, speed)."""
    s = scenario
    far, _ = best_secrecy_point(s)
    start = np.asarray(s.start_m, dtype=float)
    leg = float(np.hypot(*(far - start)))
    laps, speed, radius, power = _best_speed_radius(s, leg)
    best: Racetrack | None = None
    best_h = -math.inf
    for side in (1, -1):
        track = Racetrack(start, far, radius, side, laps, speed, power)
        pos, _ = _path_point(track, np.linspace(0.0, track.lap_length_m, 2000, endpoint=False))
        h = float(secrecy_se_map(s, pos[:, 0], pos[:, 1]).mean())
        if h > best_h:
            best, best_h = track, h
    assert best is not None
    return best


def racetrack_samples(scenario: Scenario, track: Racetrack) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The racetrack sampled into the N slots with exact periodic kinematics: ``(q, v, a)`` (N, 2)."""
    s = scenario
    arc = track.speed_mps * s.dt_s * np.arange(s.slots)
    _, tangent = _path_point(track, arc)
    return closed_loop_kinematics(track.start_m, track.speed_mps * tangent, s.dt_s)


def out_and_back_plan(scenario: Scenario, power_step: PowerStep | None = None) -> Trajectory:
    """The out-and-back baseline as a plan (algorithm ``"out_and_back"``).

    ``power_step`` is a :data:`planner.circular.PowerStep`; the default is constant average
    powers with greedy forwarding (:func:`planner.circular.constant_power_step`).
    """
    q, v, a = racetrack_samples(scenario, racetrack_design(scenario))
    return plan_with_powers("out_and_back", scenario, q, v, a, power_step)
