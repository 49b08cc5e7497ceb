"""The sign of the wind's effect, and Dryden turbulence with a seed.

A straight eastward leg of 600 m:
- mission mode flies a fixed airspeed (16 m/s), so a tailwind (blowing east, +5 m/s) raises the
  ground speed to about 21 m/s, a headwind lowers it to about 11 m/s, and the leg costs less
  energy with the tailwind (less time in the air at the same power);
- tracking mode keeps the planned ground speed (16 m/s), so the airspeed is about 11 m/s with the
  tailwind and 21 m/s with the headwind.
Wind is given as north, east, down [m/s], the direction it blows towards.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.scenario import load_scenario
from planner.trajectory import Trajectory
from planner.waypoints import Waypoint, WaypointPlan
from flight_sim.fly import fly

SPEED = 16.0
LEG = 600.0
TAIL = (0.0, 5.0, 0.0)
HEAD = (0.0, -5.0, 0.0)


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
    assert tail.measured_energy_J["thrust_power"] < head.measured_energy_J["thrust_power"]
    assert tail.measured_energy_J["electrical"] < head.measured_energy_J["electrical"]


def test_tracking_mode_keeps_ground_speed_and_pays_in_airspeed(straight):
    tail = fly(straight, mode="tracking", wind_ned_mps=TAIL)
    head = fly(straight, mode="tracking", wind_ned_mps=HEAD)
    assert tail.ok and head.ok, (tail.status, head.status)
    for r in (tail, head):
        assert float(np.median(r.log.groundspeed_mps[_steady(r)])) == pytest.approx(SPEED, abs=0.5)
        assert r.track_error_rms_m < 3.0
    assert float(np.median(tail.log.airspeed_mps[_steady(tail)])) == pytest.approx(SPEED - 5.0, abs=1.0)
    assert float(np.median(head.log.airspeed_mps[_steady(head)])) == pytest.approx(SPEED + 5.0, abs=1.0)
    # The paper's model sees only the ground velocities: it predicts the same energy for both.
    assert tail.model_energy_J == pytest.approx(head.model_energy_J, rel=0.02)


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
