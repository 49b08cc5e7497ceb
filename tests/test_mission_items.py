"""Missions from waypoint plans: geodesy, rounding, item order, flavours, the loop.

Reference values: pymap3d's own geodetic2enu inverts enu2geodetic (so positions must come back
to well under the 1.1 cm of one 1e-7 degree step); the 1e-7 degree integers are checked against
exact decimal arithmetic.
"""

from __future__ import annotations

import math
from decimal import ROUND_HALF_UP, Decimal

import numpy as np
import pymap3d
import pytest

from planner.scenario import Home
from planner.waypoints import Waypoint, WaypointPlan
from mavlink_bridge.geodesy import deg_to_e7, e7_to_deg, enu_to_latlon, latlon_to_enu
from mavlink_bridge.mission_items import (
    Flavour, MavCmd, MavFrame, Mission, MissionError, MissionItem, mission_from_plan, mission_waypoints_enu,
    waypoint_item, waypoint_plan_from_mission,
)

HOME = Home(47.397742, 8.545594, 488.0)


def circle_plan(n=8, radius_m=300.0, up_m=100.0, speeds=(18.0, 19.0, 20.0), periodic=True, far_m=0.0) -> WaypointPlan:
    wps = tuple(Waypoint(far_m + radius_m * math.cos(2 * math.pi * k / n), radius_m * math.sin(2 * math.pi * k / n),
                         up_m, speeds[k % len(speeds)], 5.0 * k, k) for k in range(n))
    return WaypointPlan(wps, periodic, math.radians(30), 50.0, 10.0, 4.0, 25.0)


def test_deg_to_e7_rounds_half_away_from_zero_never_truncates():
    # 47.39774199 deg: truncation gives 473977419, rounding 473977420.
    assert deg_to_e7(47.39774199) == 473977420
    assert int(47.39774199 * 1e7) == 473977419
    assert deg_to_e7(-8.54559399) == -85455940
    rng = np.random.default_rng(1)
    for d in rng.uniform(-90, 90, 200):
        exact = int((Decimal(repr(float(d))) * 10**7).quantize(Decimal(1), rounding=ROUND_HALF_UP))
        assert deg_to_e7(float(d)) == exact
    assert e7_to_deg(473977420) == 47.397742
    with pytest.raises(ValueError, match="non-finite"):
        deg_to_e7(float("nan"))


def test_enu_latlon_inverse_within_a_millimetre():
    east, north = np.array([0.0, 1500.0, -3000.0]), np.array([0.0, -800.0, 2500.0])
    lat, lon = enu_to_latlon(east, north, np.full(3, 100.0), HOME)
    e, n = latlon_to_enu(lat, lon, np.full(3, 100.0), HOME)
    assert np.max(np.abs(e - east)) < 1e-3 and np.max(np.abs(n - north)) < 1e-3


def test_mission_altitude_is_the_planned_altitude_not_the_enu_height():
    plan = circle_plan(far_m=3000.0)          # waypoints about 3 km from home
    mission = mission_from_plan(plan, HOME, flavour="px4")
    wps = [it for it in mission.items if it.command == MavCmd.NAV_WAYPOINT]
    assert all(it.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT and it.relative_altitude_m == 100.0 for it in wps)
    # the ENU transform's own geodetic height drifts by d^2 / 2R (about 0.7 m at 3 km)
    _, _, h = pymap3d.enu2geodetic(3300.0, 0.0, 100.0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    assert h - HOME.alt_m - 100.0 > 0.5


def test_items_positions_round_to_e7_and_map_back_to_the_plan():
    plan = circle_plan()
    mission = mission_from_plan(plan, HOME, flavour="ardupilot")
    seqs, e, n, up = mission_waypoints_enu(mission)
    assert len(seqs) == len(plan.waypoints)
    for w, ee, nn in zip(plan.waypoints, e, n):
        assert math.hypot(ee - w.east_m, nn - w.north_m) < 0.012   # one 1e-7 deg step is <= 1.1 cm
    lat, lon = enu_to_latlon(plan.waypoints[0].east_m, plan.waypoints[0].north_m, 100.0, HOME)
    first = mission.items[seqs[0]]
    assert (first.latitude_e7, first.longitude_e7) == (deg_to_e7(lat), deg_to_e7(lon))


def test_change_speed_before_each_leg_whose_airspeed_changes():
    plan = circle_plan(speeds=(18.0, 18.2, 20.0, 20.0))
    mission = mission_from_plan(plan, HOME, flavour="px4", speed_step_mps=0.5)
    commanded, legs = None, []
    for it in mission.items:
        if it.command == MavCmd.DO_CHANGE_SPEED:
            assert it.param1 == 0.0 and it.param3 == -1.0       # airspeed, throttle unchanged
            commanded = it.airspeed_mps
        elif it.command == MavCmd.NAV_WAYPOINT:
            legs.append(commanded)
    wanted = [w.airspeed_mps for w in plan.waypoints]
    assert mission.items[0].command == MavCmd.DO_CHANGE_SPEED            # before the first leg
    assert all(abs(c - w) < 0.5 for c, w in zip(legs, wanted))
    assert sum(it.command == MavCmd.DO_CHANGE_SPEED for it in mission.items) == 4  # 18, 20, 18, 20 (not 18.2)


def test_flavours_home_item_takeoff_and_loop():
    plan = circle_plan()
    ap = mission_from_plan(plan, HOME, flavour="ardupilot", takeoff=True, loop=True)
    px = mission_from_plan(plan, HOME, flavour="px4", takeoff=True, loop=True)
    home = ap.items[0]
    assert home.command == MavCmd.NAV_WAYPOINT and home.frame == MavFrame.GLOBAL and home.altitude_m == HOME.alt_m
    assert ap.items[2:-1] == px.items[1:-1]          # same items between takeoff and DO_JUMP
    assert ap.items[1].command == px.items[0].command == MavCmd.NAV_TAKEOFF
    assert ap.items[1].relative_altitude_m == 100.0
    # DO_JUMP goes to the first item after the takeoff (the first DO_CHANGE_SPEED), in each numbering
    assert ap.items[-1].command == px.items[-1].command == MavCmd.DO_JUMP
    assert int(ap.items[-1].param1) == 2 and int(px.items[-1].param1) == 1
    assert ap.items[2].command == px.items[1].command == MavCmd.DO_CHANGE_SPEED
    assert ap.items[-1].param2 == -1.0
    assert ap.with_flavour("px4") == px and px.with_flavour("ardupilot") == ap


def test_loop_needs_a_periodic_plan_and_errors_name_the_rule():
    with pytest.raises(MissionError, match="periodic"):
        mission_from_plan(circle_plan(periodic=False), HOME, loop=True)
    with pytest.raises(MissionError, match="flavour"):
        mission_from_plan(circle_plan(), HOME, flavour="inav")
    with pytest.raises(MissionError, match="param2"):
        MissionItem(command=16, frame=6, param2=float("nan"))
    with pytest.raises(MissionError, match="DO_JUMP target"):
        Mission((waypoint_item(47.0, 8.0, 50.0), MissionItem(command=177, frame=2, param1=5.0)), Flavour.PX4)
    with pytest.raises(TypeError):
        MissionItem(16, 6)  # keyword-only: no positional constructor


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_waypoint_plan_from_mission_inverts_mission_from_plan(flavour):
    plan = circle_plan(speeds=(18.0, 19.0, 20.0, 19.0))
    mission = mission_from_plan(plan, HOME, flavour=flavour, takeoff=True, loop=True)
    back = waypoint_plan_from_mission(mission)
    assert back.periodic and len(back.waypoints) == len(plan.waypoints)
    for a, b in zip(back.waypoints, plan.waypoints):
        assert math.hypot(a.east_m - b.east_m, a.north_m - b.north_m) < 0.012
        assert a.up_m == b.up_m and a.airspeed_mps == b.airspeed_mps
    assert back.acceptance_radius_m == plan.acceptance_radius_m
    # legs of the 300 m octagon are 230 m, longer than the 20 m/s turn radius at 30 deg bank (70.6 m)
    assert back.spacing_met and back.min_spacing_m == pytest.approx(18.0**2 / (9.81 * math.tan(math.radians(30))))
    assert not waypoint_plan_from_mission(mission_from_plan(plan, HOME, flavour=flavour)).periodic
