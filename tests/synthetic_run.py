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

import json

import math

import numpy as np
import pyarrow as pa

from planner.evaluate import slot_rates
from planner.scenario import load_scenario
from planner.trajectory import IterationRecord, Trajectory
from mavlink_bridge.run_summary import RunSummary
from planner.records import to_json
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
         "plans": {name: to_json(plan_entry(traj, ee_max_bit_per_J=ee_max)) for name, traj in plans.items()},
         "bound": {"secrecy_se_max": 1.0123, "ee_max_bit_per_J": ee_max, "point_m": [0.0, -70.0]}}
    if with_flights:
        s["flight"] = flight_entry()
        s["flights"] = [flight_entry(), flight_entry(plan="circular", scale=1.1),
                        flight_entry(plan="zeng_ee", status="failed: stalled at t = 12.0 s", scale=0.5)]
    return s


# --------------------------------------------------------------------------------------------
# A validate-like summary: energy breakdowns, stall checks, timing, airframes, re-plan, rankings.
# The numbers are invented but consistent with flight_sim.validation's definitions:
# floored = model + credited, gap = measured thrust - model, total = sum of the segments,
# shares = credited / gap and brake / gap, residual = measured thrust - floored.

_MEASURED = ("thrust_power", "drag_power", "shaft", "electrical", "brake")


def segment_entry(name: str, time_s: float, total_s: float, thrust_J: float, brake_J: float, model_J: float,
                  credited_J: float, identified_J: float | None) -> dict:
    measured = {"thrust_power": thrust_J, "drag_power": thrust_J * 0.97 + brake_J, "shaft": thrust_J / 0.7,
                "electrical": thrust_J / 0.6, "brake": brake_J}
    return {"segment": name, "steps": round(time_s / 0.05), "time_s": time_s, "time_share": time_s / total_s,
            "measured_J": measured, "model_J": model_J, "floored_J": model_J + credited_J, "identified_J": identified_J,
            "credited_J": credited_J, "gap_J": thrust_J - model_J}


def _sum_segments(name: str, segs: list[dict], total_s: float) -> dict:
    time_s = sum(s["time_s"] for s in segs)
    out = segment_entry(name, time_s, total_s, sum(s["measured_J"]["thrust_power"] for s in segs),
                        sum(s["measured_J"]["brake"] for s in segs), sum(s["model_J"] for s in segs),
                        sum(s["credited_J"] for s in segs), sum(s["identified_J"] for s in segs))
    out["measured_J"] = {k: sum(s["measured_J"][k] for s in segs) for k in _MEASURED}
    return out


def breakdown_entry(scale: float = 1.0, credited_scale: float = 1.0, total_s: float = 120.0, brake_scale: float = 1.0) -> dict:
    """A breakdown as summary.json holds it (flight_sim.validation.EnergyBreakdown, written by planner.records)
    (``brake_scale``: the brake's energy relative to a paper-model plan's, e.g. 0.003 for a
    flight-aware plan that hardly brakes)."""
    k, c, kb = scale, credited_scale, scale * brake_scale
    detail = [segment_entry("turn_accelerating", 56.55, total_s, 24662.4 * k, 0.0, 23385.6 * k, 0.0, 23380.8 * k),
              segment_entry("turn_decelerating", 48.05, total_s, 2185.8 * k, 7812.0 * kb, -3743.9 * k, 5886.6 * c * k, -3749.1 * k),
              segment_entry("turn_steady", 10.25, total_s, 2023.6 * k, 0.0, 1670.8 * k, 0.0, 1669.8 * k)]
    segs = [segment_entry("straight", 0.5, total_s, 61.25 * k, 0.0, 60.5 * k, 0.0, 60.4 * k),
            _sum_segments("turn", detail, total_s),
            segment_entry("accelerating", 0.25, total_s, 124.7 * k, 0.0, 125.2 * k, 0.0, 125.1 * k),
            segment_entry("decelerating", 4.4, total_s, 43.3 * k, 3026.3 * kb, -2934.6 * k, 2934.6 * c * k, -2934.8 * k)]
    total = _sum_segments("total", segs, total_s)
    gap, credited, brake = total["gap_J"], total["credited_J"], total["measured_J"]["brake"]
    return {"dt_s": 0.05, "thresholds": {"turn_mps2": 0.5, "accel_mps2": 0.2, "smooth_s": 0.5},
            "segments": {s["segment"]: s for s in segs}, "total": total, "turn_detail": {s["segment"]: s for s in detail},
            "meter_J": dict(total["measured_J"]), "log_vs_meter_pct": 0.0109, "gap_J": gap, "credited_J": credited,
            "credited_share": credited / gap if gap > 0 else None, "brake_J": brake,
            "brake_share": brake / gap if gap > 0 else None, "regenerated_J": 0.0,
            "residual_J": total["measured_J"]["thrust_power"] - total["floored_J"]}


def stall_check_entry(plan: str, stall_speed_mps: float, min_speed_mps: float, fraction_below: float,
                      fraction_below_turning: float | None = None, margin: float = 1.3, slots: int = 200, dt_s: float = 0.6) -> dict:
    """A stall check as summary.json holds it (flight_sim.validation.StallCheck, written by planner.records)."""
    turning = fraction_below if fraction_below_turning is None else fraction_below_turning
    below = list(range(round(fraction_below * slots)))
    below_turning = list(range(round(turning * slots)))
    return {"plan": plan, "stall_speed_mps": stall_speed_mps, "margin": margin, "limit_mps": margin * stall_speed_mps,
            "min_speed_mps": min_speed_mps, "min_speed_slot": 0, "slots_below": below, "fraction_below": fraction_below,
            "time_below_s": len(below) * dt_s, "slots_below_turning": below_turning, "fraction_below_turning": turning,
            "speed_limit_high_mps": None, "max_speed_mps": None, "slots_above": [], "ok": not below and not below_turning}


IDENTIFIED = {
    "paper_uav": ({"c1": 9.2599e-4, "c2": 2248.49, "fit_rms_W": 5.8555e-12, "stall_speed_mps": 8.186},
                  {"c1": 1.01914e-3, "c2": 2133.03, "fit_rms_W": 5.0762}, 10.0),
    "aerosonde": ({"c1": 1.39084e-2, "c2": 1277.63, "fit_rms_W": 1.1462e-11, "stall_speed_mps": 15.965},
                  {"c1": 1.39446e-2, "c2": 1239.44, "fit_rms_W": 0.15897}, 13.5),
}


def validation_flight(plan: str, aircraft: str, mode: str = "tracking", *, scale: float = 1.0, track_rms_m: float = 0.92,
                      min_speed_mps: float = 12.47, fraction_below: float = 0.0, timing_s: float | None = 0.0255,
                      model_scale: float = 1.0, brake_scale: float = 1.0) -> dict:
    """One flight entry with every key :func:`flight_sim.validation.flight_entry` writes."""
    ident, ident_thrust, _ = IDENTIFIED[aircraft]
    e = flight_entry(plan=plan, aircraft=aircraft, mode=mode, scale=scale)
    b = breakdown_entry(scale, brake_scale=brake_scale)
    thrust = b["total"]["measured_J"]["thrust_power"]
    e["measured_energy_J"] = {k: b["meter_J"][k] for k in _MEASURED}
    e["model_energy_J"] = b["total"]["model_J"] * model_scale
    e["model_energy_floored_J"] = b["total"]["floored_J"] * model_scale
    e["model_energy_identified_J"] = b["total"]["identified_J"]
    e["energy_error_pct"] = 100 * (e["model_energy_J"] - thrust) / thrust
    e["energy_error_floored_pct"] = 100 * (e["model_energy_floored_J"] - thrust) / thrust
    e.update(identified=dict(ident), identified_thrust=dict(ident_thrust), name=f"{plan}-{aircraft}-{mode}",
             track_error_rms_m=track_rms_m, track_error_max_m=2.5 * track_rms_m, timing_error_s=timing_s,
             breakdown=b, stall_check=stall_check_entry(plan, ident["stall_speed_mps"], min_speed_mps, fraction_below),
             braking="speed_brake", laps=1, stall_speed_mps=ident["stall_speed_mps"], regenerated_J=0.0)
    if timing_s is not None:
        e["timing_error"] = {"along_rms_m": 0.43, "lag_rms_s": timing_s, "lag_mean_s": 0.011, "lag_max_abs_s": 3 * timing_s,
                             "lag_final_s": 0.003}
    return e


def failed_flight(plan: str, aircraft: str, mode: str = "tracking", status: str = "failed: stalled at t = 12.0 s") -> dict:
    """A flight that never got going: its figures are None and it has no breakdown (a partial entry)."""
    ident, ident_thrust, _ = IDENTIFIED[aircraft]
    return {"aircraft": aircraft, "plan": plan, "mode": mode, "status": status, "name": f"{plan}-{aircraft}-{mode}",
            "flight_seconds": 12.0, "sim_wall_seconds": 0.02, "track_error_rms_m": None, "track_error_max_m": None,
            "model_energy_J": None, "model_energy_floored_J": None, "model_energy_identified_J": None,
            "measured_energy_J": {k: None for k in _MEASURED}, "energy_error_pct": None, "energy_error_floored_pct": None,
            "identified": dict(ident), "identified_thrust": dict(ident_thrust), "timing_error_s": None,
            "stall_check": stall_check_entry(plan, ident["stall_speed_mps"], 16.11, 0.565)}


def _ranking(plans: dict, flights: list[dict], aircraft: str, mode: str) -> dict:
    from flight_sim.validation import kendall_tau

    rows = {}
    for name, entry in plans.items():
        f = next((e for e in flights if e["name"] == f"{name}-{aircraft}-{mode}"), None)
        if f is None:
            continue
        ok = f["status"] == "ok"
        energy = f["measured_energy_J"]["thrust_power"] if ok else None
        secrecy = entry["secrecy_bits"]
        rows[name] = {"status": f["status"], "track_error_rms_m": f["track_error_rms_m"], "model_ee_bit_per_J": entry["ee_bit_per_J"],
                      "model_energy_J": entry["energy_J"], "planned_secrecy_bits": secrecy,
                      "flown_secrecy_bits": 0.9 * secrecy if ok else None, "measured_energy_J": energy,
                      "flown_ee_bit_per_J": 0.9 * secrecy / energy if ok else None,
                      "planned_secrecy_flown_ee_bit_per_J": secrecy / energy if ok else None}
    ranked = [n for n, r in rows.items() if r["flown_ee_bit_per_J"] is not None]
    model_order = sorted(ranked, key=lambda n: -rows[n]["model_ee_bit_per_J"])
    flown_order = sorted(ranked, key=lambda n: -rows[n]["flown_ee_bit_per_J"])
    planned_order = sorted(ranked, key=lambda n: -rows[n]["planned_secrecy_flown_ee_bit_per_J"])
    return {"plans": rows, "model_order": model_order, "flown_order": flown_order, "planned_secrecy_order": planned_order,
            "kendall_tau": kendall_tau(model_order, flown_order), "kendall_tau_planned_secrecy": kendall_tau(model_order, planned_order),
            "agree": model_order == flown_order}


def validation_summary(plans: dict, ee_max=9876.5) -> dict:
    """A summary as ``uavrelay validate`` writes it (two airframes, a re-plan for the realistic one,
    rankings, one failed flight). ``plans`` needs "algorithm1", "circular", "zeng_ee" and either
    "algorithm1_aerosonde" (the re-plan of before the flight-aware planning issue) or
    "flight_aware_paper_uav" and "flight_aware_aerosonde": then the summary is this version's
    (:func:`add_flight_aware`): each airframe's flight-aware plan flown in both modes, the paper
    plan on the Aerosonde "not tracked", own-model keys on every flight, deceleration profiles."""
    aware = "flight_aware_aerosonde" in plans
    replan = "flight_aware_aerosonde" if aware else "algorithm1_aerosonde"
    s = summary_dict(plans, ee_max=ee_max, with_flights=False)
    flights = [
        validation_flight("algorithm1", "paper_uav"),
        validation_flight("circular", "paper_uav", scale=0.6, track_rms_m=0.23, min_speed_mps=25.9),
        validation_flight("zeng_ee", "paper_uav", scale=0.8, track_rms_m=0.33, min_speed_mps=16.1),
        validation_flight("algorithm1", "paper_uav", "mission", scale=1.05, track_rms_m=6.17, timing_s=None),
        validation_flight("algorithm1", "aerosonde", scale=1.4, track_rms_m=66.1, fraction_below=0.585, timing_s=2.686,
                          model_scale=0.5),
        validation_flight("circular", "aerosonde", scale=1.2, track_rms_m=0.34, min_speed_mps=25.9),
        failed_flight("zeng_ee", "aerosonde"),
        validation_flight(replan, "aerosonde", scale=0.8, track_rms_m=0.59, min_speed_mps=20.75,
                          fraction_below=0.0, timing_s=0.0128, brake_scale=0.0 if aware else 1.0),
    ]
    flights[-1]["stall_check"] = stall_check_entry(replan, 15.965, 20.75, 0.0, 0.995)
    s["flight"], s["flights"] = flights[0], flights
    s["airframes"] = {name: {"identified": dict(i), "identified_thrust": dict(t), "mass_kg": m} for name, (i, t, m) in IDENTIFIED.items()}
    s["replanned"] = {"aerosonde": {"plan": replan, "scenario": "paper-aerosonde", "c1_kg_per_m": 1.39084e-2,
                                    "c2_kg_m3_per_s4": 1277.63, "v_min_mps": 1.3 * 15.965, "v_max_mps": 31.26}}
    if aware:
        add_flight_aware(s)
    paper_plans = {k: v for k, v in s["plans"].items() if k not in (replan, "flight_aware_paper_uav")}
    s["rankings"] = {"paper_uav-tracking": _ranking(paper_plans, s["flights"], "paper_uav", "tracking"),
                     "aerosonde-tracking": _ranking({k: v for k, v in s["plans"].items() if k != "flight_aware_paper_uav"},
                                                    s["flights"], "aerosonde", "tracking")}
    if aware:
        for ac in IDENTIFIED:
            own = {k: v for k, v in s["plans"].items() if not k.startswith("flight_aware_") or k == f"flight_aware_{ac}"}
            for mode in ("tracking", "mission"):
                s["rankings"][f"{ac}-{mode}"] = _ranking(own, s["flights"], ac, mode)
    return s


#: Deceleration profiles (flight_sim.validation.deceleration_profile's keys): the paper-model plan
#: brakes far beyond drag, the flight-aware plan coasts at the drag limit.
DECELERATION = {
    "algorithm1": {"max_decel_mps2": 4.93, "drag_decel_at_mean_speed_mps2": 0.62, "fraction_beyond_drag": 0.315,
                   "coasting_fraction": 0.12, "braking_J": 9120.5},
    "flight_aware": {"max_decel_mps2": 0.71, "drag_decel_at_mean_speed_mps2": 0.55, "fraction_beyond_drag": 0.0,
                     "coasting_fraction": 0.485, "braking_J": 12.25},
}


def add_flight_aware(s: dict) -> None:
    """This version's validate keys on a :func:`validation_summary` (in place): ``replanned`` for both
    airframes with eta 0, a_max, mass, wind and ``deceleration``; each airframe's flight-aware plan
    flown in both modes (the paper plan too, on the Aerosonde "not tracked"); own-model energy,
    error and eta, wind and turbulence seed on every flight."""
    flights = s["flights"]
    on_aero = next(e for e in flights if e["name"] == "algorithm1-aerosonde-tracking")
    on_aero["status"] = f"not tracked: track error {on_aero['track_error_rms_m']:.1f} m RMS > 15 m"
    aero_mission = validation_flight("algorithm1", "aerosonde", "mission", scale=1.3, track_rms_m=31.1, fraction_below=0.585,
                                     timing_s=None, model_scale=0.5)
    aero_mission["status"] = "not tracked: path error 31.1 m RMS > 30 m"
    flights += [
        validation_flight("flight_aware_paper_uav", "paper_uav", scale=0.62, track_rms_m=0.69, min_speed_mps=12.49,
                          brake_scale=0.003),
        validation_flight("flight_aware_paper_uav", "paper_uav", "mission", scale=0.7, track_rms_m=9.12, timing_s=None,
                          brake_scale=0.22),
        aero_mission,
        validation_flight("flight_aware_aerosonde", "aerosonde", "mission", scale=0.8, track_rms_m=5.52, timing_s=None,
                          min_speed_mps=20.75, brake_scale=0.0),
    ]
    own_error = {"flight_aware_paper_uav-paper_uav-tracking": 1.69, "flight_aware_paper_uav-paper_uav-mission": 1.78,
                 "flight_aware_aerosonde-aerosonde-tracking": 0.81, "flight_aware_aerosonde-aerosonde-mission": 2.81}
    for e in flights:
        e["wind_ned_mps"], e["turbulence_seed"] = [0.0, 0.0, 0.0], None
        thrust = e["measured_energy_J"]["thrust_power"]
        if e["name"] in own_error:
            e["own_model_eta"], e["own_model_error_pct"] = 0.0, own_error[e["name"]]
            e["own_model_energy_J"] = thrust * (1 + own_error[e["name"]] / 100)
        else:
            e["own_model_eta"], e["own_model_error_pct"], e["own_model_energy_J"] = 1.0, e["energy_error_pct"], e["model_energy_J"]
    s["replanned"] = {}  # in the airframes' order, as validate writes it
    for ac, (ident, _, mass_kg) in IDENTIFIED.items():
        stall = ident["stall_speed_mps"]
        s["replanned"][ac] = {"plan": f"flight_aware_{ac}", "scenario": f"paper-{ac}", "c1_kg_per_m": ident["c1"],
                              "c2_kg_m3_per_s4": ident["c2"], "v_min_mps": 1.3 * stall, "v_max_mps": 31.26 if ac == "aerosonde" else 39.7,
                              "a_max_mps2": 5.0, "mass_kg": mass_kg, "eta": 0.0, "wind_en_mps": [0.0, 0.0],
                              "deceleration": {"algorithm1": dict(DECELERATION["algorithm1"]),
                                               f"flight_aware_{ac}": dict(DECELERATION["flight_aware"])}}


def calibration_summary(iterations: int = 3, converged: bool = True) -> dict:
    """A ``uavrelay calibrate`` summary (uavrelay.pipeline.run_calibrate's keys): the Aerosonde from the
    paper's coefficients; the first round's own model is the paper's (far off), the later ones within 0.2 %."""
    c = [(9.26e-4, 2250.0), (1.39548e-2, 1236.05), (1.41128e-2, 1211.13), (1.41196e-2, 1210.0), (1.41201e-2, 1209.9)]
    plan_ee, flown_ee, err = [2475.0, 1552.35, 1552.24, 1552.2], [1141.17, 1532.91, 1531.83, 1531.8], [-53.13, -0.137, -0.118, -0.11]
    records = []
    for k in range(iterations):
        c1, c2 = c[k]
        f1, f2 = c[k + 1]
        records.append({"iteration": k, "c1_kg_per_m": c1, "c2_kg_m3_per_s4": c2, "plan_ee_bit_per_J": plan_ee[k],
                        "plan_iterations": 40 - 10 * k, "plan_seconds": 60.0 - 20 * k, "status": "ok",
                        "track_error_rms_m": 0.6 + 0.05 * k, "flown_ee_bit_per_J": flown_ee[k], "own_model_error_pct": err[k],
                        "fitted": {"c1_kg_per_m": f1, "c2_kg_m3_per_s4": f2, "c1_ci95": [0.995 * f1, 1.004 * f1],
                                   "c2_ci95": [0.99 * f2, 1.013 * f2], "fit_rms_W": 0.25, "samples_used": 2401}})
    return {"format": "uavrelay.summary/1", "scenario": "paper", "aircraft": "aerosonde", "mode": "tracking", "plans": {},
            "flights": [], "calibration": records, "calibration_converged": converged, "wall_seconds": 282.8}


# --------------------------------------------------------------------------------------------
# The synthetic summaries above hold what their tests look at; the typed summary needs every key.
_FLIGHT_DEFAULTS = {"wind_ned_mps": [0.0, 0.0, 0.0], "turbulence_seed": None, "timing_error_s": None,
                    "energy_balance_residual_J": 0.0, "balance_start_s": 0.0, "regenerated_J": 0.0,
                    "braking": "speed_brake", "laps": 1, "own_model_energy_J": None, "own_model_measured_J": None,
                    "own_model_error_pct": None, "own_model_eta": None}
_ELECTRICAL = {"p0_W": 40.0, "c1": 2e-3, "c2": 3000.0, "fit_rms_W": 7.5}


def complete_summary(summary: dict) -> dict:
    """``summary`` (a synthetic summary dict, not changed) with the keys it leaves out filled with
    neutral values (None, 0, the flight's own stall speed), so that it reads as a
    :class:`mavlink_bridge.run_summary.RunSummary`."""
    s = json.loads(json.dumps(summary))

    def flight(e: dict) -> dict:
        return {**_FLIGHT_DEFAULTS, "stall_speed_mps": (e.get("identified") or {}).get("stall_speed_mps"), **e}

    if s.get("bound") is not None:
        s["bound"] = {"min_power_W": None, "min_power_speed_mps": None, **s["bound"]}
    if s.get("flight") is not None:
        s["flight"] = flight(s["flight"])
    if s.get("flights") is not None:
        s["flights"] = [flight(e) for e in s["flights"]]
    for a in (s.get("airframes") or {}).values():
        a.setdefault("identified_electrical", dict(_ELECTRICAL))
    return s


def typed_summary(summary: dict) -> RunSummary:
    """The typed form of a synthetic summary dict (:func:`complete_summary`)."""
    return RunSummary.from_json(complete_summary(summary), "synthetic summary")
