"""The sign of the wind's effect, and Dryden turbulence with a seed.

A straight eastward leg of 600 m:
- mission mode flies a fixed airspeed (16 m/s), so a tailwind (blowing east, +5 m/s) raises the
  ground speed to about 21 m/s, a headwind lowers it to about 11 m/s, and the leg costs less
  energy with the tailwind (less time in the air at the same power);
- tracking mode keeps the planned ground speed (16 m/s), so the airspeed is about 11 m/s with the
  tailwind and 21 m/s with the headwind.
Wind is given as north, east, down [m/s], the direction it blows towards. The model energies of a
flight in wind are evaluated on its air-relative velocities (MODEL.md "Steady wind"): checked on
the straight leg and on a racetrack in 5 m/s wind, and the kinetic term's form through the wind's
ramp-in (an accelerating air mass; a flight in wind flies that ramp in a lead-in before its
plan starts, unless asked not to). A flight-aware plan made for a 5 m/s wind and flown in it meets
its own model within 3 % (issue 8).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.errors import InputError
from planner.algorithms import algorithm1
from planner.scenario import load_scenario
from planner.trajectory import Trajectory
from planner.waypoints import Waypoint, WaypointPlan
from flight_sim.energy_meter import model_energy_on_track_J, predict_energies, trapezoid_J
from flight_sim.flown_track import FlownTrack
from flight_sim.fly import fly
from racetracks import racetrack_trajectory
from flight_sim.validation import airframe_scenario, flight_entry

SPEED = 16.0
LEG = 600.0
TAIL = (0.0, 5.0, 0.0)
HEAD = (0.0, -5.0, 0.0)


def to_json_entry(*args, **kwargs) -> dict:
    """flight_entry's summary.json form (its keys and JSON values)."""
    from planner.records import to_json

    return to_json(flight_entry(*args, **kwargs))


@pytest.fixture(scope="module")
def straight():
    scen = load_scenario("paper")
    dt = scen.dt_s
    n = int(round(LEG / SPEED / dt))
    sc = scen.with_changes(horizon_s=n * dt, slots=n, periodic=False, start_m=(0.0, 0.0))
    t = np.arange(n) * dt
    q = np.column_stack([SPEED * t, np.zeros(n)])
    v = np.tile([SPEED, 0.0], (n, 1))
    z = np.zeros(n)
    return Trajectory("straight", sc, q, v, np.zeros((n, 2)), z, z, z)


@pytest.fixture(scope="module")
def leg_plan():
    wps = (Waypoint(0.0, 0.0, 100.0, SPEED, 0.0, 0), Waypoint(LEG, 0.0, 100.0, SPEED, LEG / SPEED, 1))
    return WaypointPlan(wps, periodic=False, bank_limit_rad=0.5, min_spacing_m=30.0, tolerance_m=1.0,
                        max_cross_track_m=0.0, acceptance_radius_m=15.0)


def ground_track(log):
    """The log's track with its wind left out: the model on the ground velocities."""
    return FlownTrack.from_log({"t_s": log.t_s, "ve_mps": log.ve_mps, "vn_mps": log.vn_mps})


def _steady(result, skip_s=8.0):
    return result.log.t_s > skip_s


def test_mission_mode_tailwind_raises_ground_speed_and_saves_energy(straight, leg_plan):
    tail = fly(straight, mode="mission", waypoints=leg_plan, wind_ned_mps=TAIL)
    head = fly(straight, mode="mission", waypoints=leg_plan, wind_ned_mps=HEAD)
    assert tail.ok and head.ok, (tail.status, head.status)
    gs_tail = float(np.median(tail.log.groundspeed_mps[_steady(tail)]))
    gs_head = float(np.median(head.log.groundspeed_mps[_steady(head)]))
    assert gs_tail == pytest.approx(SPEED + 5.0, abs=1.0)
    assert gs_head == pytest.approx(SPEED - 5.0, abs=1.0)
    assert tail.flight_seconds < head.flight_seconds
    # The lead-in (the wind's ramp, before the mission starts) ends at the first waypoint
    # (measured: within 1.6 m), at the steady ground speed.
    for r in (tail, head):
        assert abs(r.log.east_m[0]) < 5.0 and abs(r.log.north_m[0]) < 5.0
    assert tail.log.groundspeed_mps[0] == pytest.approx(SPEED + 5.0, abs=1.0)
    assert head.log.groundspeed_mps[0] == pytest.approx(SPEED - 5.0, abs=1.0)
    assert tail.measured_energy_J["thrust_power"] < head.measured_energy_J["thrust_power"]
    assert tail.measured_energy_J["electrical"] < head.measured_energy_J["electrical"]
    # At a fixed airspeed the air-relative model meets the thrust work (measured: +0.7 % with the
    # tailwind, -0.8 % with the headwind, +0.7 % in calm air); on the ground velocities it would
    # miss by -11 % and +47 %, since the ground speed is not what the drag depends on.
    for r in (tail, head):
        log = r.log
        thrust = r.measured_energy_J["thrust_power"]
        assert r.model_energy_J == pytest.approx(thrust, rel=0.03)
        ground = predict_energies(ground_track(log), straight.scenario)
        assert abs(ground.model_J - thrust) > 0.1 * thrust


def test_tracking_mode_keeps_ground_speed_and_pays_in_airspeed(straight):
    tail = fly(straight, mode="tracking", wind_ned_mps=TAIL)
    head = fly(straight, mode="tracking", wind_ned_mps=HEAD)
    assert tail.ok and head.ok, (tail.status, head.status)
    for r in (tail, head):
        assert float(np.median(r.log.groundspeed_mps[_steady(r)])) == pytest.approx(SPEED, abs=0.5)
        assert r.track_error_rms_m < 3.0
    assert float(np.median(tail.log.airspeed_mps[_steady(tail)])) == pytest.approx(SPEED - 5.0, abs=1.0)
    assert float(np.median(head.log.airspeed_mps[_steady(head)])) == pytest.approx(SPEED + 5.0, abs=1.0)
    # The model is evaluated on the air-relative velocities (MODEL.md "Steady wind"): paper_uav's
    # least-power speed is about 30 m/s, so at 11 m/s of airspeed (tailwind) the leg costs more
    # than at 21 m/s (headwind), in the model as in the airframe (on the ground velocities the
    # model would see the same 16 m/s for both).
    assert tail.model_energy_J > 1.3 * head.model_energy_J
    assert tail.measured_energy_J["thrust_power"] > 1.3 * head.measured_energy_J["thrust_power"]


def test_turbulence_is_seeded(straight):
    a = fly(straight, turbulence_seed=7, wind_ned_mps=(0.0, 3.0, 0.0))
    b = fly(straight, turbulence_seed=7, wind_ned_mps=(0.0, 3.0, 0.0))
    c = fly(straight, turbulence_seed=8, wind_ned_mps=(0.0, 3.0, 0.0))
    calm = fly(straight, wind_ned_mps=(0.0, 3.0, 0.0))
    assert a.ok and b.ok and c.ok and calm.ok
    np.testing.assert_array_equal(a.log.airspeed_mps, b.log.airspeed_mps)
    assert not np.array_equal(a.log.airspeed_mps, c.log.airspeed_mps)
    # Gusts show in the airspeed: its spread is larger than in calm air.
    steady = _steady(a)
    assert np.std(a.log.airspeed_mps[steady]) > 2 * np.std(calm.log.airspeed_mps[_steady(calm)])
    # Severity 3 gusts push a 10 kg airframe around: it still completes the leg near its schedule.
    assert a.track_error_rms_m < 15.0
    # The flight's summary entry (flight.json, summary.json) says what it was flown in.
    entry = to_json_entry(a, "straight", "paper_uav", "tracking")
    assert entry["wind_ned_mps"] == [0.0, 3.0, 0.0] and entry["turbulence_seed"] == 7
    calm_entry = json.loads(json.dumps(to_json_entry(calm, "straight", "paper_uav", "tracking"), allow_nan=False))
    assert calm_entry["wind_ned_mps"] == [0.0, 3.0, 0.0] and calm_entry["turbulence_seed"] is None


@pytest.fixture(scope="module")
def gentle_racetrack():
    """A gentle racetrack (20 to 22 m/s, 80 m turns, 0.2 m/s^2: no braking in calm air)."""
    return racetrack_trajectory(load_scenario("paper"), slow_mps=20.0, fast_mps=22.0, radius_m=80.0, accel_mps2=0.2)


@pytest.fixture(scope="module")
def windy_racetrack(gentle_racetrack):
    """The gentle racetrack flown in tracking mode in a 5 m/s wind blowing west (about 0.3 s of
    wall time), after the lead-in in which the wind ramps in."""
    return gentle_racetrack, fly(gentle_racetrack, mode="tracking", wind_ned_mps=HEAD)


@pytest.fixture(scope="module")
def ramped_racetrack(gentle_racetrack):
    """The same without a lead-in: the wind ramps in over the plan's first 5 s."""
    return fly(gentle_racetrack, mode="tracking", wind_ned_mps=HEAD, wind_lead_in_s=0.0)


def test_model_energy_in_wind_uses_the_air_relative_velocities(windy_racetrack):
    """At a constant ground speed in wind the airspeed swings by +-5 m/s around each turn, so the
    airframe brakes with the wind and the paper's model (free braking) misses; its floored form
    on the air-relative velocities meets the positive thrust work, the work it predicts (measured
    +1.1 %; +2.5 % against the net thrust work, which counts the windmilling propeller's braking;
    -0.3 % in calm air), on the ground velocities it misses by -11 % (the drag follows the
    airspeed)."""
    plan, r = windy_racetrack
    assert r.ok, r.status
    log = r.log
    # The log's wind is the wind that acted: steady from the plan's start (it ramped in during
    # the lead-in; no turbulence), and the logged airspeed is |v_ground - wind| (vertical speed
    # included).
    np.testing.assert_allclose(log.wind_east_mps, -5.0, atol=1e-9)
    np.testing.assert_allclose(log.wind_north_mps, 0.0, atol=1e-9)
    air = np.sqrt((log.ve_mps - log.wind_east_mps) ** 2 + (log.vn_mps - log.wind_north_mps) ** 2 + log.vd_mps**2)
    np.testing.assert_allclose(air, log.airspeed_mps, atol=1e-6)
    positive = r.measured_energy_J["thrust_positive"]
    assert r.model_energy_floored_J == pytest.approx(positive, rel=0.03)
    ground = predict_energies(ground_track(log), plan.scenario)
    assert abs(ground.floored_J - positive) > 0.08 * positive
    assert r.model_energy_J != pytest.approx(ground.model_J, rel=0.01)


def test_the_model_counts_the_work_of_an_accelerating_air_mass(ramped_racetrack):
    """While the wind ramps in the air mass accelerates: the thrust work is ``D V + m a.v_air``
    with ``a`` the ground velocity's acceleration (flight_sim.energy_meter's docstring), not the
    change of the air-relative kinetic energy. Step by step over the ramp (a flight without a
    lead-in, so that its log holds the ramp; the logged thrust and drag power, trapezoids): the
    first closes within a few joules, the second misses by the kinetic energy the wind itself
    gave (measured: 4 J against 1195 J)."""
    r = ramped_racetrack
    log = r.log
    # the wind that acted: ramped in over the first 5 s, then steady
    ramp_end = log.t_s > 5.0 + 1e-6  # the row at 5 s still shows the wind of the step before it
    np.testing.assert_allclose(log.wind_east_mps[ramp_end], -5.0, atol=1e-9)
    assert log.wind_east_mps[0] == pytest.approx(0.0, abs=1e-9)
    dt = float(log.t_s[1] - log.t_s[0])
    ramp = slice(0, int(round(5.0 / dt)))
    m, g = 10.0, r.gravity_mps2
    v_ground = np.column_stack([log.ve_mps, log.vn_mps, -log.vd_mps])
    v_air = v_ground - np.column_stack([log.wind_east_mps, log.wind_north_mps, np.zeros(len(log))])
    a = np.diff(v_ground, axis=0) / dt
    thrust_minus_drag = 0.5 * np.diff(log.t_s) * ((log.thrust_power_W - log.drag_power_W)[1:] + (log.thrust_power_W - log.drag_power_W)[:-1])
    potential = m * g * np.diff(log.up_m)
    inertial = m * np.sum(a * (v_air[:-1] + 0.5 * a * dt), axis=1) * dt + potential
    air_kinetic = 0.5 * m * np.diff(np.sum(v_air**2, axis=1)) + potential
    work = thrust_minus_drag[ramp].sum()
    assert inertial[ramp].sum() == pytest.approx(work, abs=20.0)
    assert abs(air_kinetic[ramp].sum() - work) > 200.0


def _whole_flight_balance_J(r) -> float:
    """thrust - drag - dK - dU over the whole logged flight [J] (air-mass frame)."""
    log, e = r.log, r.measured_energy_J
    m, g = 10.0, r.gravity_mps2
    return (e["thrust_power"] - e["drag_power"] - 0.5 * m * (log.airspeed_mps[-1] ** 2 - log.airspeed_mps[0] ** 2)
            - m * g * (log.alt_m[-1] - log.alt_m[0]))


def test_energy_balance_in_wind_holds_from_the_plans_start_after_the_lead_in(windy_racetrack, ramped_racetrack):
    """The work-energy balance (thrust - drag - dK - dU, air-mass frame) holds only while the air
    mass is inertial. After the lead-in (fly's module docstring) the wind is steady from the plan's
    start, so it holds over the whole logged flight (measured: 0.0002 % of the thrust work).
    Without one it starts one tick after the end of the wind's 5 s ramp-in (measured 0.0001 %
    from there, against -16.1 % over the whole flight: the ramp's air-relative kinetic energy,
    which the thrust never supplied); the measured energies stay the whole flight's."""
    _, r = windy_racetrack
    thrust = r.measured_energy_J["thrust_power"]
    assert r.balance_start_s == 0.0
    assert abs(r.energy_balance_residual_J) < 1e-3 * thrust
    assert abs(_whole_flight_balance_J(r)) < 1e-3 * thrust
    ramped = ramped_racetrack
    log = ramped.log
    thrust = ramped.measured_energy_J["thrust_power"]
    assert ramped.balance_start_s == pytest.approx(5.0 + log.t_s[1], abs=1e-6)   # one tick after the ramp's last
    assert abs(ramped.energy_balance_residual_J) < 1e-3 * thrust
    assert abs(_whole_flight_balance_J(ramped)) > 0.01 * thrust
    # The whole-flight thrust work is the log's (trapezoid at 20 Hz, within 1 % of the 120 Hz meter).
    assert thrust == pytest.approx(float(np.sum(0.5 * np.diff(log.t_s) * (log.thrust_power_W[1:] + log.thrust_power_W[:-1]))), rel=0.01)


@pytest.fixture(scope="module")
def flight_aware_in_wind(paper_uav_identification):
    """A flight-aware plan for a 5 m/s wind blowing east (Algorithm 1 with eta = 0 and paper_uav's
    identified c1, c2, mass and limits, as ``uavrelay validate`` plans it; the paper preset at
    N = 100, 15 iterations: about 10 s of planning), flown in that wind on paper_uav, tracking."""
    ident = paper_uav_identification
    own = airframe_scenario(load_scenario("paper").with_changes(slots=100, wind_en_mps=(5.0, 0.0)), ident,
                            recovery_efficiency=0.0)
    plan = algorithm1(own, max_iterations=15)
    return own, ident, plan, fly(plan, aircraft="paper_uav", mode="tracking", wind_ned_mps=TAIL)


def test_a_plan_made_for_the_wind_flown_in_it_meets_its_model_within_3_percent(flight_aware_in_wind):
    """Issue 8's goal: a plan in 5 m/s wind flown in that wind meets its own model within 3 %:
    the eta = 0 model on the flown air-relative track against the positive thrust work, the work
    such a model predicts (flight_sim.validation.matched_thrust_work_J). Measured: -1.5 %, track
    1.5 m RMS (the same in calm air: +0.6 %, 0.6 m; at 30 iterations, winds from the four compass
    points: -1.1 to +1.5 %). The plan flies its slow turns at 1.3 times the stall speed
    air-relative (12 % of its slots). There the alpha limiter used to hold the wing at 9.6 deg and
    the guidance fed the plan's acceleration forward along the ground track, 27 deg off the
    air-relative velocity: the aircraft sank 16 m, was tracked at 4.6 m RMS and traded height for
    thrust work between the flight's halves, where the model missed by +19 % and -8 % (the total,
    +0.8 %, hid it); now the halves are within +0.3 and -2.5 % and the height within -4.0..+5.0 m.
    """
    own, ident, plan, r = flight_aware_in_wind
    assert r.ok, r.status
    air_speed = np.hypot(*own.air_velocity_mps(plan.v_mps).T)
    assert np.mean(air_speed < own.v_min_mps + 0.05) > 0.05   # it does fly at v_min in the wind
    entry = to_json_entry(r, "flight_aware_paper_uav", "paper_uav", "tracking", identification=ident, scenario=own)
    assert entry["own_model_eta"] == 0.0
    assert entry["own_model_measured_J"] == r.measured_energy_J["thrust_positive"]
    assert abs(entry["own_model_error_pct"]) < 3.0, entry["own_model_error_pct"]
    assert r.track_error_rms_m < 3.0
    assert float(r.log.up_m.min()) > own.altitude_m - 6.0
    # Each half of the flight meets the model too: no energy traded with height in between.
    n = len(r.log)
    for half in (r.log.slice(0, n // 2 + 1), r.log.slice(n // 2, n)):
        positive = trapezoid_J(half.t_s, np.maximum(half.thrust_power_W, 0.0))
        assert model_energy_on_track_J(FlownTrack.from_log(half), own.energy_model) == pytest.approx(positive, rel=0.06)


def test_a_lead_in_shorter_than_the_winds_ramp_is_refused(gentle_racetrack):
    with pytest.raises(InputError, match="wind_lead_in_s = 2.0, expected 0 or at least"):
        fly(gentle_racetrack, wind_ned_mps=HEAD, wind_lead_in_s=2.0)
