"""Flights of a racetrack with speed changes on paper_uav, in tracking and mission mode.

The racetrack (flight_sim.fly.racetrack_trajectory: 200 m straights, 40 m turns at 14 m/s,
20 m/s on the straights, 1 m/s^2 of acceleration and braking) asks for more deceleration than
the clean airframe sheds (0.3 to 0.55 m/s^2 with the throttle closed), so the speed brake must
work; the turns need about 27 deg of bank.

Bounds: the prototype autopilot reached 1.3 m RMS, 2.5 m max on an optimised lap; this lap is
gentler, so tracking mode must stay within 2 m RMS and 4 m max. Mission mode does not keep a
schedule and flies straight legs between thinned waypoints (5 m tolerance): within 5 m RMS and
10 m max of the planned path.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.scenario import load_scenario
from planner.waypoints import Waypoint, WaypointPlan, thin_trajectory
from flight_sim.flight_log import COLUMNS, FlightLog
from flight_sim.fly import fly
from racetracks import racetrack_trajectory
from flight_sim.validation import energy_breakdown


@pytest.fixture(scope="module")
def racetrack():
    return racetrack_trajectory(load_scenario("paper"))


@pytest.fixture(scope="module")
def tracked(racetrack):
    return fly(racetrack, mode="tracking", laps=2)


def test_tracking_mode_keeps_to_the_schedule(tracked, racetrack):
    assert tracked.status == "ok"
    assert tracked.flight_seconds == pytest.approx(2 * racetrack.scenario.horizon_s, abs=0.1)
    assert tracked.track_error_rms_m <= 2.0
    assert tracked.track_error_max_m <= 4.0
    assert tracked.timing_slip_max_s == 0.0           # the schedule was never out of reach
    assert tracked.path_error_rms_m <= tracked.track_error_rms_m
    # Altitude held within a few metres of the plan's 100 m.
    assert np.abs(tracked.log.up_m - 100.0).max() < 5.0


def test_tracking_uses_the_brake_to_decelerate(tracked):
    log = tracked.log
    assert log.brake.max() > 0.05
    assert tracked.measured_energy_J["brake"] > 0.0
    # The brake's dissipated power is part of the drag power.
    assert np.all(log.brake_power_W <= log.drag_power_W + 1e-6)


def test_throttle_and_brake_never_act_at_once(tracked):
    """The airspeed loop's one signed thrust command goes to the throttle down to the idle
    propeller's thrust, and only then to the speed brake (aircraft/systems/uav_autopilot.xml;
    MODEL.md "Planning without free braking", effect 2). The autopilot before held the throttle
    near 0.28 to cancel the windmilling drag while the brake opened: 782 of the 2401 samples of
    the Algorithm 1 flight had both (measured). Tolerance: the brake counts as closed below 0.002
    of its travel (the autopilot's own threshold), the throttle as idle at 0.001."""
    log = tracked.log
    assert not np.any((log.throttle > 1e-3) & (log.brake > 2e-3))
    braking = log.brake > 0.05
    assert braking.sum() > 20                      # it does brake: the racetrack's 1 m/s^2 needs it
    assert np.all(log.throttle[braking] <= 1e-3)
    # While the brake is open the idle propeller windmills: no thrust work is done against the
    # brake (measured: thrust power at most 0 W, down to -46 W of windmilling drag power).
    assert float(np.max(log.thrust_power_W[braking])) < 1.0


def test_energy_meter_balances(tracked):
    """Thrust work = drag work + change of kinetic and potential energy (work-energy theorem).

    No wind, no turbulence: the air-mass frame is the Earth frame. Tolerance 0.5 % of the thrust
    work (integration at 120 Hz by JSBSim's trapezoidal integrators).
    """
    e = tracked.measured_energy_J
    residual = e["thrust_power"] - e["drag_power"] - tracked.kinetic_change_J - tracked.potential_change_J
    assert residual == pytest.approx(tracked.energy_balance_residual_J, abs=1e-6)
    assert abs(residual) < 0.005 * e["thrust_power"]
    # Energies against the log's powers (20 Hz trapezoid): the meter integrates what is logged.
    t = tracked.log.t_s
    logged = float(np.sum(0.5 * (tracked.log.thrust_power_W[1:] + tracked.log.thrust_power_W[:-1]) * np.diff(t)))
    assert logged == pytest.approx(e["thrust_power"], rel=0.02)
    # The positive thrust work (integrated apart, uav_energy_meter.xml) is the log's max(P_T, 0);
    # the net is less by the windmilling propeller's braking at closed throttle (measured: 62 J
    # of 7.9 kJ on this racetrack), which the log's negative thrust power shows.
    p = tracked.log.thrust_power_W
    positive = float(np.sum(0.5 * (np.maximum(p[1:], 0.0) + np.maximum(p[:-1], 0.0)) * np.diff(t)))
    assert e["thrust_positive"] == pytest.approx(positive, rel=0.02)
    assert e["thrust_positive"] - e["thrust_power"] == pytest.approx(positive - logged, rel=0.1)
    assert e["thrust_positive"] > e["thrust_power"] + 20.0
    # A propeller and motor lose power: shaft > thrust work, electrical > shaft.
    assert e["electrical"] > e["shaft"] > e["thrust_power"] > 0.0


def test_model_predictions_sit_beside_the_measurement(tracked):
    # The paper's model on the flown velocities: same order as the measured thrust work; the
    # floored prediction (no energy recovery) is never below the model on a closed loop.
    assert tracked.model_energy_J == pytest.approx(tracked.measured_energy_J["thrust_power"], rel=0.25)
    assert tracked.model_energy_floored_J >= tracked.model_energy_J - 1.0
    assert tracked.model_energy_identified_J is None
    assert tracked.energy_error_pct == pytest.approx(
        100 * (tracked.model_energy_J / tracked.measured_energy_J["thrust_power"] - 1), rel=1e-9)


def test_flight_log_has_the_contract_columns_and_round_trips(tracked, tmp_path):
    log = tracked.log
    assert tuple(f for f in log.__dataclass_fields__) == COLUMNS
    assert len(log) > 100
    path = tmp_path / "flight.parquet"
    log.save(path)
    back = FlightLog.load(path)
    for c in COLUMNS:
        np.testing.assert_array_equal(getattr(back, c), getattr(log, c))
    # Geodesy: east/north from lat/lon about home agree with the guidance's reference frame.
    assert np.hypot(log.east_m - log.ref_east_m, log.north_m - log.ref_north_m) == pytest.approx(log.track_error_m)
    assert 480.0 < float(log.alt_m.min()) and float(log.alt_m.max()) < 600.0


def test_mission_mode_flies_thinned_waypoints(racetrack):
    plan = thin_trajectory(racetrack, bank_limit_deg=30.0, tolerance_m=5.0)
    result = fly(racetrack, mode="mission", waypoints=plan, laps=2)
    assert result.status == "ok"
    assert result.waypoints_reached == 2 * len(plan.waypoints)
    assert result.track_error_rms_m <= 5.0
    assert result.track_error_max_m <= 10.0


def test_mission_mode_flies_a_hand_built_square():
    """Four waypoints of a 300 m square at 16 m/s, two laps: each corner reached, path within 10 m."""
    scen = load_scenario("paper")
    side = 300.0
    corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
    wps = tuple(Waypoint(e, n, 100.0, 16.0, 0.0, i) for i, (e, n) in enumerate(corners))
    plan = WaypointPlan(wps, periodic=True, bank_limit_rad=math.radians(35.0), min_spacing_m=40.0,
                        tolerance_m=5.0, max_cross_track_m=0.0, acceptance_radius_m=25.0)
    # The reference path for the track error: the square itself, flown at 16 m/s.
    ref = _square_plan(scen, corners, 16.0)
    result = fly(ref, mode="mission", waypoints=plan, laps=2)
    assert result.status == "ok"
    assert result.waypoints_reached == 8
    # Corners are cut by the turn (radius about 16^2 / (9.81 tan 35) = 37 m): bound the error
    # by the corner cut of a 37 m arc, r (sqrt 2 - 1) = 15 m.
    assert result.track_error_max_m <= 16.0
    assert result.track_error_rms_m <= 6.0
    assert abs(float(np.median(result.log.airspeed_mps)) - 16.0) < 0.5


def _square_plan(scen, corners, speed):
    from planner.out_and_back import closed_loop_kinematics
    from planner.trajectory import Trajectory

    perimeter = 4 * 300.0
    dt = scen.dt_s
    n = int(round(perimeter / speed / dt))
    s = np.arange(n) * perimeter / n
    pos, vel = [], []
    for si in s:
        k = int(si // 300.0)
        f = si - 300.0 * k
        a, b = np.array(corners[k]), np.array(corners[(k + 1) % 4])
        u = (b - a) / 300.0
        pos.append(a + f * u)
        vel.append(speed * u)
    sc = scen.with_changes(horizon_s=n * dt, slots=n, start_m=tuple(pos[0]))
    q, v, a = closed_loop_kinematics(pos[0], np.array(vel), dt)
    z = np.zeros(n)
    return Trajectory("square", sc, q, v, a, z, z, z)


def test_propeller_braking_alone_cannot_follow_the_racetrack(racetrack, tracked):
    """Without the speed brake only the windmilling propeller brakes (closed throttle).

    Finding (jsbsim 1.3.3): the freewheeling propeller gives about 1 N of drag, far from the
    10 N that 1 m/s^2 needs, and JSBSim's brushless_dc_motor cannot load the propeller to
    regenerate (it takes the absolute value of the propeller torque), so the lap falls behind
    its schedule and no energy comes back.
    """
    prop = fly(racetrack, braking="propeller", laps=2)
    assert prop.status == "ok"
    assert prop.measured_energy_J["brake"] == 0.0
    assert float(prop.log.brake_power_W.max()) == 0.0
    assert float(prop.log.thrust_N.min()) < 0.0            # the windmilling region is reached
    assert prop.track_error_rms_m > 3.0 * tracked.track_error_rms_m
    assert prop.regenerated_J >= 0.0


def test_energy_split_by_segment_adds_up(tracked, racetrack):
    # The one segment split (flight_sim.validation.energy_breakdown) on a real flight: its
    # segments add up to the flight's own totals (the log-integrated thrust work to the meter's
    # within 1 %, the model's per-step energies to predict_energies' to rounding).
    b = energy_breakdown(tracked, racetrack.scenario)
    segs = {s.segment: s for s in b.segments}
    assert set(segs) == {"straight", "turn", "accelerating", "decelerating"}
    assert sum(s.measured_J["thrust_power"] for s in segs.values()) == pytest.approx(tracked.measured_energy_J["thrust_power"], rel=0.01)
    assert sum(s.model_J for s in segs.values()) == pytest.approx(tracked.model_energy_J, rel=1e-9)
    assert sum(s.floored_J for s in segs.values()) == pytest.approx(tracked.model_energy_floored_J, rel=1e-9)
    assert sum(s.time_s for s in segs.values()) == pytest.approx(tracked.flight_seconds, rel=1e-9)
    # The racetrack brakes before each turn: that is where the brake works and the model's
    # required power goes negative (energy it assumes comes back).
    assert segs["decelerating"].measured_J["brake"] > 0.5 * tracked.measured_energy_J["brake"]
    assert segs["decelerating"].model_J < segs["decelerating"].floored_J
