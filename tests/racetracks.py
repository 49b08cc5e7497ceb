"""Racetracks: closed test plans with exact slot kinematics and known speed changes, for the
flight tests and bench/fly.py (test support, not the library: uavrelay never flies one itself)."""

from __future__ import annotations

import math

import numpy as np

from planner.out_and_back import closed_loop_kinematics
from planner.scenario import Scenario
from planner.trajectory import Trajectory

__all__ = ["racetrack_trajectory"]


def racetrack_trajectory(scenario: Scenario, straight_m: float = 200.0, radius_m: float = 40.0,
                         fast_mps: float = 20.0, slow_mps: float = 14.0, accel_mps2: float = 1.0,
                         centre_m: tuple[float, float] = (0.0, 0.0), algorithm: str = "racetrack") -> Trajectory:
    """A closed racetrack with speed changes, as a periodic plan with exact slot kinematics.

    Two straights of ``straight_m`` (east-west, centred on ``centre_m``) joined by semicircles of
    ``radius_m``, flown anticlockwise; speed ``slow_mps`` in the turns, speeding up to at most
    ``fast_mps`` on the straights with at most ``accel_mps2`` (and braking with it before the next
    turn). The scenario's horizon and slot count are replaced by one lap at its slot length
    (kinematics from :func:`planner.out_and_back.closed_loop_kinematics`).
    """
    L, R = straight_m, radius_m
    lap = 2 * L + 2 * math.pi * R
    s_grid = np.linspace(0.0, lap, 4001)

    def path(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.mod(s, lap)
        pos = np.empty((len(s), 2))
        tan = np.empty((len(s), 2))
        cx, cy = centre_m
        for i, si in enumerate(s):
            if si < L:                          # bottom straight, eastwards
                pos[i] = (cx - L / 2 + si, cy - R)
                tan[i] = (1.0, 0.0)
            elif si < L + math.pi * R:          # east turn, anticlockwise
                phi = (si - L) / R
                pos[i] = (cx + L / 2 + R * math.sin(phi), cy - R * math.cos(phi))
                tan[i] = (math.cos(phi), math.sin(phi))
            elif si < 2 * L + math.pi * R:      # top straight, westwards
                pos[i] = (cx + L / 2 - (si - L - math.pi * R), cy + R)
                tan[i] = (-1.0, 0.0)
            else:                               # west turn
                phi = (si - 2 * L - math.pi * R) / R
                pos[i] = (cx - L / 2 - R * math.sin(phi), cy + R * math.cos(phi))
                tan[i] = (-math.cos(phi), -math.sin(phi))
        return pos, tan

    # Speed profile along the arc: slow in turns, accelerate/brake at accel_mps2 on the straights.
    def speed(s: np.ndarray) -> np.ndarray:
        s = np.mod(s, lap)
        within = np.where(s < L, s, np.where((s >= L + math.pi * R) & (s < 2 * L + math.pi * R), s - L - math.pi * R, -1.0))
        v = np.full_like(s, slow_mps)
        on = within >= 0
        x = within[on]
        v_up = np.sqrt(slow_mps**2 + 2 * accel_mps2 * x)
        v_down = np.sqrt(slow_mps**2 + 2 * accel_mps2 * (L - x))
        v[on] = np.minimum(np.minimum(v_up, v_down), fast_mps)
        return v

    inv_v = 1.0 / speed(s_grid)
    t_grid = np.concatenate([[0.0], np.cumsum(0.5 * (inv_v[1:] + inv_v[:-1]) * np.diff(s_grid))])
    dt = scenario.dt_s
    n = int(round(t_grid[-1] / dt))
    scen = scenario.with_changes(horizon_s=n * dt, slots=n, periodic=True, start_m=tuple(path(np.array([0.0]))[0][0]))
    # Arc length at each slot start, scaled so that the lap closes in exactly n slots.
    t_slots = np.arange(n) * dt * (t_grid[-1] / (n * dt))
    s_slots = np.interp(t_slots, t_grid, s_grid)
    pos, tan = path(s_slots)
    vel = speed(s_slots)[:, None] * tan
    q, v, a = closed_loop_kinematics(pos[0], vel, dt)
    zeros = np.zeros(n)
    return Trajectory(algorithm=algorithm, scenario=scen, q_m=q, v_mps=v, a_mps2=a, p_b_W=zeros, p_u_W=zeros, zeta=zeros)
