"""A flight that runs to its end far from its plan says "not tracked", is measured, and is not ranked.

The racetrack of flight_sim.fly.racetrack_trajectory turns at 14 m/s on 40 m radii. The Aerosonde
stalls at 16 m/s, so its autopilot (airspeed floor 1.2 x stall, stall-aware bank limit) flies it
wide and ahead of schedule: measured 44.7 m RMS from the schedule in tracking mode, three times
flight_sim.fly.TRACKING_LIMIT_RMS_M (15 m). On a tighter racetrack (25 m turns, 60 m straights) it
strays 39.1 m RMS from the path in mission mode, above MISSION_LIMIT_RMS_M (30 m). paper_uav
(stall 8.2 m/s) tracks the racetrack to about 1.2 m. Each flight takes well under a second.
"""

from __future__ import annotations

import json

import pytest

from planner.scenario import load_scenario
from flight_sim.fly import MISSION_LIMIT_RMS_M, NOT_TRACKED, TRACKING_LIMIT_RMS_M, fly
from racetracks import racetrack_trajectory
from flight_sim.validation import ee_ranking, energy_breakdown, flight_entry
from planner.records import to_json


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def racetrack(scenario):
    return racetrack_trajectory(scenario)


@pytest.fixture(scope="module")
def aerosonde_flight(racetrack):
    return fly(racetrack, "aerosonde", "tracking")


def test_a_plan_below_the_stall_speed_is_flown_but_not_tracked(aerosonde_flight, racetrack):
    r = aerosonde_flight
    assert r.track_error_rms_m > 2 * TRACKING_LIMIT_RMS_M
    assert r.status == f"{NOT_TRACKED}: track error {r.track_error_rms_m:.1f} m RMS > {TRACKING_LIMIT_RMS_M:.0f} m"
    assert not r.ok and r.finished
    # It flew the whole schedule, and its energies are real measurements with their predictions.
    assert r.flight_seconds == pytest.approx(racetrack.scenario.horizon_s, abs=0.1)
    assert r.measured_energy_J["thrust_power"] > 1000.0 and r.model_energy_J > 0 and r.model_energy_floored_J > 0
    assert r.energy_error_pct is not None and r.energy_error_floored_pct is not None
    b = energy_breakdown(r, racetrack.scenario)
    assert b.total.measured_J["thrust_power"] == pytest.approx(r.measured_energy_J["thrust_power"], rel=0.01)
    entry = json.loads(json.dumps(to_json(flight_entry(r, "racetrack", "aerosonde", "tracking", breakdown=b)), allow_nan=False))
    assert entry["status"] == r.status and "breakdown" in entry


def test_a_not_tracked_flight_is_listed_but_not_ranked(aerosonde_flight, racetrack, scenario):
    far = racetrack_trajectory(scenario, centre_m=(-250.0, 250.0), algorithm="racetrack_far")
    tracked = fly(far, "paper_uav", "tracking")
    assert tracked.ok and tracked.finished and tracked.track_error_rms_m < TRACKING_LIMIT_RMS_M
    r = ee_ranking({"racetrack": racetrack, "racetrack_far": far}, {"racetrack": aerosonde_flight, "racetrack_far": tracked})
    assert r.model_order == r.flown_order == ("racetrack_far",)
    listed = {p.plan: p for p in r.plans}
    assert listed["racetrack"].status.startswith(NOT_TRACKED)
    assert listed["racetrack"].flown_ee_bit_per_J is None and listed["racetrack"].track_error_rms_m == aerosonde_flight.track_error_rms_m


def test_mission_mode_judges_the_path_error(scenario):
    tight = racetrack_trajectory(scenario, radius_m=25.0, straight_m=60.0)
    r = fly(tight, "aerosonde", "mission")
    assert r.path_error_rms_m > MISSION_LIMIT_RMS_M
    assert r.status == f"{NOT_TRACKED}: path error {r.path_error_rms_m:.1f} m RMS > {MISSION_LIMIT_RMS_M:.0f} m"
    assert r.finished and not r.ok
    # Without the stall protection (a plain autopilot) the same flight stalls (measured at 4.9 s):
    # a failed flight is neither ok nor finished.
    broken = fly(tight, "aerosonde", "mission", stall_protection=False)
    assert broken.status.startswith("failed: stall") or broken.status.startswith("failed: spin"), broken.status
    assert not broken.finished and not broken.ok
