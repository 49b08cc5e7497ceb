"""What ships with a mission so that an autopilot can fly it (issue 11): the parameter file with
airspeed limits covering the plan, `mission` exiting 1 when the thinned path breaks its tolerance,
GeoJSON of plan, mission and flown track, and flight.tlog carrying the mission and parameters."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from mavlink_bridge.mission_export import export_mission, mission_from_trajectory, mission_params
from mavlink_bridge.mission_items import MavCmd
from mavlink_bridge.params import ParamStore, read_params_file
from synthetic_flight import circle_flight
from test_mission_export import ellipse_trajectory
from uavrelay.cli import main


def test_parameter_file_covers_the_plans_airspeeds(tmp_path):
    traj = ellipse_trajectory(slots=50, a_m=900.0, b_m=400.0)   # a fast lap: above 22 m/s on its long sides
    exp = export_mission(traj, tmp_path / "mission.plan")
    speeds = [it.param2 for it in exp.mission.items if it.command == MavCmd.DO_CHANGE_SPEED]
    assert max(speeds) > 22.0   # this plan needs more than stock ArduPlane's AIRSPEED_MAX
    assert [p.name for p in exp.paths] == ["mission.plan", "mission.param"]
    values = read_params_file(tmp_path / "mission.param")
    assert values["AIRSPEED_MAX"] >= max(speeds) + 1.0 and values["AIRSPEED_MIN"] <= min(speeds) - 1.0
    assert values["AIRSPEED_MIN"] <= values["AIRSPEED_CRUISE"] <= values["AIRSPEED_MAX"]
    assert values["WP_RADIUS"] == pytest.approx(exp.plan.acceptance_radius_m)
    _, notes = mission_params(exp.mission)
    assert any("AIRSPEED_MAX" in n and "load the parameter file" in n for n in notes)
    ParamStore(overrides=values)   # every value within the vehicle's ranges
    # PX4: QGroundControl's .params with PX4's names, tab separated, MAV_PARAM_TYPE last
    px4 = export_mission(traj, tmp_path / "px4" / "m.plan", flavour="px4")
    text = (tmp_path / "px4" / "mission.params").read_text()
    row = next(line for line in text.splitlines() if "\tFW_AIRSPD_MAX\t" in line).split("\t")
    assert row[0] == "1" and row[1] == "1" and float(row[3]) == values["AIRSPEED_MAX"] and row[4] == "9"
    assert read_params_file(tmp_path / "px4" / "mission.params")["FW_AIRSPD_MAX"] == values["AIRSPEED_MAX"]
    assert px4.paths[-1].name == "mission.params"


def test_mission_exits_1_after_writing_when_the_path_deviates(tmp_path, capsys):
    traj_path = tmp_path / "trajectory.json"
    ellipse_trajectory().save(traj_path)
    loose = mission_from_trajectory(traj_path, tolerance_m=0.5).plan
    assert not loose.tolerance_met
    assert main(["mission", str(traj_path), "--tolerance-m", "0.5"]) == 1
    err = capsys.readouterr().err
    assert f"deviates {loose.max_cross_track_m:.1f} m" in err and "--allow-deviation" in err
    assert (tmp_path / "mission.plan").exists() and (tmp_path / "mission.param").exists()
    assert main(["mission", str(traj_path), "--tolerance-m", "0.5", "--allow-deviation"]) == 0
    assert main(["mission", str(traj_path)]) == 0   # the default tolerance holds on this plan
    # and beside it the energy budget, predicted by paper_uav's identified electrical power (JSBSim trims)
    import csv

    from flight_sim.identify import identify
    from mavlink_bridge.mission_energy import capacity_Wh_from_params, mission_energy
    from mavlink_bridge.mission_export import mission_params

    rows = list(csv.DictReader(open(tmp_path / "mission_energy.csv")))
    mission = mission_from_trajectory(traj_path).mission
    budget = mission_energy(mission, identify("paper_uav").electrical,
                            capacity_Wh=capacity_Wh_from_params(mission_params(mission)[0]))
    assert rows[-1]["leg"] == "total" and float(rows[-1]["energy_Wh"]) == pytest.approx(budget.energy_Wh, abs=1e-4)
    assert 0 < budget.battery_pct < 100 and len(rows) == len(budget.legs) + 1


def test_geojson_has_plan_mission_waypoints_and_flight(tmp_path):
    traj = ellipse_trajectory()
    traj_path = tmp_path / "trajectory.json"
    traj.save(traj_path)
    home = traj.scenario.home
    pq.write_table(circle_flight(home, radius_m=150.0, airspeed_mps=18.0, up_m=100.0, duration_s=30.0), tmp_path / "flight.parquet")
    assert main(["mission", str(traj_path), "--format", "geojson"]) == 0
    doc = json.loads((tmp_path / "mission.geojson").read_text())
    assert doc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("plan") == 1 and kinds.count("mission") == 1 and kinds.count("flight") == 1
    exp = mission_from_trajectory(traj)
    points = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    assert len(points) == len(exp.plan.waypoints)
    for f in doc["features"]:
        coords = np.array(f["geometry"]["coordinates"], dtype=float).reshape(-1, 3)
        # RFC 7946 order: longitude, latitude (here near the home at 8.5 E, 47.4 N)
        assert np.all(np.abs(coords[:, 0] - home.lon_deg) < 0.05) and np.all(np.abs(coords[:, 1] - home.lat_deg) < 0.05)
    flight = next(f for f in doc["features"] if f["properties"]["kind"] == "flight")
    assert 25 <= len(flight["geometry"]["coordinates"]) <= 35   # one point per second
