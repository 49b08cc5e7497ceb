"""Synthetic inputs for the recording, figure and report tests: exact, analytic, no optimiser.

- :func:`circle_plan`: a regular N-gon flown counter-clockwise, which satisfies the linear
  kinematics of MODEL.md exactly: with chord angle ``delta = 2 pi / N`` and slot length ``dt``,
  ``q[n+1] - q[n] = (v[n] + v[n+1]) dt / 2`` holds for ``|v| = 2 r tan(delta/2) / dt`` and ``v[n]``
  tangent at ``q[n]``; ``a[n] = (v[n+1] - v[n]) / dt``.
- :func:`flight_log`: a pyarrow table with every CONTRACT.md flight-log column, flying the same
  circle at 50 Hz in a coordinated left turn, with "measured" powers that are the model plus
  known offsets.
- :func:`summary_dict`: a summary with the contract's keys, built by the one evaluator.
"""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa

from planner.evaluate import slot_rates
from planner.scenario import load_scenario
from planner.trajectory import IterationRecord, Trajectory
from uavrelay.summary import plan_entry

FLIGHT_COLUMNS = ("t_s, east_m, north_m, up_m, lat_deg, lon_deg, alt_m, airspeed_mps, groundspeed_mps, "
                  "vn_mps, ve_mps, vd_mps, roll_rad, pitch_rad, yaw_rad, alpha_rad, thrust_N, thrust_power_W, "
                  "drag_power_W, shaft_power_W, electrical_power_W, brake_power_W, throttle, brake, "
                  "ref_east_m, ref_north_m, track_error_m").split(", ")


def paper_scenario(slots: int = 60):
    return load_scenario("paper").with_changes(slots=slots)


def circle_plan(scenario, center_m=(0.0, -70.0), radius_m=80.0, algorithm="algorithm1", iterations=4, p_u_W=0.02) -> Trajectory:
    """A closed circle with exact kinematics, the BS at its average power, the UAV at ``p_u_W``
    (low, so that the BS link, not the UAV's, limits greedy forwarding), greedy zeta."""
    n, dt = scenario.slots, scenario.dt_s
    delta = 2 * math.pi / n
    theta = np.arange(n) * delta
    q = np.column_stack([center_m[0] + radius_m * np.cos(theta), center_m[1] + radius_m * np.sin(theta)])
    speed = 2 * radius_m * math.tan(delta / 2) / dt
    v = speed * np.column_stack([-np.sin(theta), np.cos(theta)])
    a = (np.roll(v, -1, axis=0) - v) / dt
    p_b = np.full(n, scenario.bs_avg_W if scenario.has_bs else 0.0)
    p_b[-1] = 0.0
    p_u = np.full(n, p_u_W)
    p_u[0] = 0.0
    rates = slot_rates(scenario, q, p_b, p_u)
    history = tuple(
        IterationRecord(iteration=k, ee_bit_per_J=1000.0 * (2 - 0.5**k), lower_bound=1000.0 * (2 - 0.5**k) * 0.97,
                        seconds=0.1 * (k + 1), energy_J=15000.0 + 500.0 * 0.5**k, energy_bound_J=15500.0 + 600.0 * 0.5**k)
        for k in range(iterations)
    )
    return Trajectory(algorithm, scenario, q, v, a, p_b, p_u, rates.zeta, history=history, converged=True, seconds=1.5)


def flight_log(scenario, center_m=(0.0, -70.0), radius_m=150.0, speed_mps=20.0, rate_Hz=50.0, duration_s=30.0) -> pa.Table:
    """A coordinated counter-clockwise circle at the scenario's altitude, every contract column."""
    t = np.arange(0.0, duration_s, 1.0 / rate_Hz)
    omega = speed_mps / radius_m
    th = omega * t
    east = center_m[0] + radius_m * np.cos(th)
    north = center_m[1] + radius_m * np.sin(th)
    ve, vn = -speed_mps * np.sin(th), speed_mps * np.cos(th)
    g = scenario.g_mps2
    roll = np.full_like(t, -math.atan(speed_mps**2 / radius_m / g))  # left turn: left wing down
    yaw = np.mod(np.pi / 2 - np.arctan2(vn, ve), 2 * np.pi)          # heading clockwise from north
    c1, c2 = scenario.c1_kg_per_m, scenario.c2_kg_m3_per_s4
    model = c1 * speed_mps**3 + c2 / speed_mps * (1 + (speed_mps**2 / radius_m) ** 2 / g**2)
    thrust_power = np.full_like(t, model * 1.2)
    cols = {
        "t_s": t, "east_m": east, "north_m": north, "up_m": np.full_like(t, scenario.altitude_m),
        "lat_deg": np.full_like(t, scenario.home.lat_deg), "lon_deg": np.full_like(t, scenario.home.lon_deg),
        "alt_m": np.full_like(t, scenario.home.alt_m + scenario.altitude_m),
        "airspeed_mps": np.full_like(t, speed_mps), "groundspeed_mps": np.full_like(t, speed_mps),
        "vn_mps": vn, "ve_mps": ve, "vd_mps": np.zeros_like(t),
        "roll_rad": roll, "pitch_rad": np.full_like(t, 0.02), "yaw_rad": yaw, "alpha_rad": np.full_like(t, 0.05),
        "thrust_N": thrust_power / speed_mps, "thrust_power_W": thrust_power, "drag_power_W": thrust_power,
        "shaft_power_W": thrust_power / 0.7, "electrical_power_W": thrust_power / 0.6, "brake_power_W": np.zeros_like(t),
        "throttle": np.full_like(t, 0.6), "brake": np.zeros_like(t),
        "ref_east_m": east, "ref_north_m": north, "track_error_m": 0.5 + 0.1 * np.sin(3 * th),
    }
    assert list(cols) == FLIGHT_COLUMNS
    return pa.table(cols)


def flight_entry(plan="algorithm1", aircraft="paper_uav", mode="tracking", status="ok", scale=1.0) -> dict:
    return {
        "aircraft": aircraft, "plan": plan, "mode": mode, "status": status,
        "flight_seconds": 30.0, "sim_wall_seconds": 1.25, "track_error_rms_m": 0.51, "track_error_max_m": 0.6,
        "model_energy_J": 3210.5 * scale, "model_energy_floored_J": 3333.25 * scale, "model_energy_identified_J": 3600.125 * scale,
        "measured_energy_J": {"thrust_power": 3852.6 * scale, "drag_power": 3900.4 * scale, "shaft_power": 0.0,
                              "shaft": 5503.7 * scale, "electrical": 6421.0 * scale, "brake": 47.8 * scale},
        "energy_error_pct": -16.667, "energy_error_floored_pct": -13.48,
        "identified": {"c1": 1.1e-3, "c2": 2400.0, "fit_rms_W": 3.2, "stall_speed_mps": 11.5},
        "identified_thrust": {"c1": 1.3e-3, "c2": 2500.0, "fit_rms_W": 4.1},
    }


def summary_dict(plans: dict, ee_max=9876.5, with_flights=True) -> dict:
    s = {"format": "uavrelay.summary/1",
         "plans": {name: plan_entry(traj, ee_max_bit_per_J=ee_max) for name, traj in plans.items()},
         "bound": {"secrecy_se_max": 1.0123, "ee_max_bit_per_J": ee_max, "point_m": [0.0, -70.0]}}
    if with_flights:
        s["flight"] = flight_entry()
        s["flights"] = [flight_entry(), flight_entry(plan="circular", scale=1.1),
                        flight_entry(plan="zeng_ee", status="failed: stalled at t = 12.0 s", scale=0.5)]
    return s
