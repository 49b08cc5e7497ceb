"""mission_energy.csv: the predicted electrical energy per leg and in total, and the battery share,
from an identified electrical power model (eq. (2) of flight_sim.identify)."""

from __future__ import annotations

import csv
import math

import pyarrow.parquet as pq
import pytest

from flight_sim.identify import ElectricalPowerModel
from mavlink_bridge.mission_energy import MissionEnergyError, capacity_Wh_from_params, mission_energy
from mavlink_bridge.mission_export import mission_params, write_run_outputs
from mavlink_bridge.mission_items import mission_from_plan
from planner.scenario import Home
from planner.waypoints import Waypoint, WaypointPlan

HOME = Home(47.397742, 8.545594, 488.0)
MODEL = ElectricalPowerModel(p0_W=40.0, c1=2.0e-3, c2=3000.0, fit_rms_W=0.0)


def square(speeds=(18.0, 20.0, 22.0, 24.0), side_m=400.0):
    pts = [(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]
    wps = tuple(Waypoint(e, n, 100.0, v, 0.0, k) for k, ((e, n), v) in enumerate(zip(pts, speeds)))
    return mission_from_plan(WaypointPlan(wps, False, math.radians(30), 40.0, 10.0, 3.0, 30.0), HOME)


def test_square_budget_by_hand():
    """Three 400 m legs at the commanded airspeeds, 90 deg turns at the two inner corners at 30 deg bank."""
    mission = square()
    budget = mission_energy(mission, MODEL, capacity_Wh=400.0, bank_limit_deg=30.0)
    assert [g.leg for g in budget.legs] == [1, 2, 3] and not budget.per_lap
    g, tan = 9.80665, math.tan(math.radians(30))
    expected = []
    for k, v in enumerate((20.0, 22.0, 24.0)):
        p1 = 40 + 2e-3 * v**3 + 3000 / v
        pn = 40 + 2e-3 * v**3 + 3000 * (1 + tan**2) / v
        turn_s = (math.pi / 2) * v / (g * tan) if k < 2 else 0.0
        expected.append((p1 * 400 / v + (pn - p1) * turn_s) / 3600)
    for leg, wh in zip(budget.legs, expected):
        assert leg.length_m == pytest.approx(400.0, abs=0.01)
        assert leg.energy_Wh == pytest.approx(wh, rel=1e-4)   # positions through 1e-7 deg: lengths to mm
        assert leg.battery_pct == pytest.approx(100 * wh / 400.0, rel=1e-4)
    assert [x.turn_deg for x in budget.legs] == pytest.approx([90.0, 90.0, 0.0], abs=0.01)
    assert budget.energy_Wh == pytest.approx(sum(expected), rel=1e-4)
    assert all(x.kinetic_change_J == 0.0 for x in budget.legs)   # no mass in MODEL: speed changes left out
    with pytest.raises(MissionEnergyError, match="capacity_Wh = 0"):
        mission_energy(mission, MODEL, capacity_Wh=0.0)


def test_run_outputs_write_mission_energy_csv(tmp_path):
    """validate's export writes mission_energy.csv against the mission.param battery capacity."""
    from synthetic_run import circle_plan, flight_log, paper_scenario

    scenario = paper_scenario(slots=40)
    circle_plan(scenario, radius_m=150.0).save(tmp_path / "trajectory.json")
    pq.write_table(flight_log(scenario, radius_m=150.0, duration_s=10.0), tmp_path / "flight.parquet")
    exp = write_run_outputs(tmp_path, energy_model=MODEL)
    assert tmp_path / "mission_energy.csv" in exp.paths
    rows = list(csv.DictReader(open(tmp_path / "mission_energy.csv")))
    legs, total = rows[:-1], rows[-1]
    assert total["leg"] == "total" and len(legs) >= 3
    assert float(total["energy_Wh"]) == pytest.approx(sum(float(r["energy_Wh"]) for r in legs), abs=1e-3)
    capacity = capacity_Wh_from_params(mission_params(exp.mission)[0])
    assert float(total["battery_pct"]) == pytest.approx(100 * float(total["energy_Wh"]) / capacity, rel=1e-3)
    # a looped circle: one lap, the closing leg back to the first waypoint included
    assert int(legs[-1]["to_seq"]) == int(legs[0]["from_seq"])
    assert sum(float(r["length_m"]) for r in legs) == pytest.approx(2 * math.pi * 150.0, rel=0.05)


def test_speed_changes_pay_kinetic_energy_with_no_free_braking():
    """Speeding up costs m dv^2/2 of thrust work at P_el/P_T; slowing down saves thrust work, but
    a leg's thrust work never goes below zero."""
    model = ElectricalPowerModel(40.0, 2.0e-3, 3000.0, 0.0, mass_kg=30.0, thrust_c1=1.0e-3, thrust_c2=1500.0)
    steady = mission_energy(square((12.0, 12.0, 30.0, 12.0)), MODEL, capacity_Wh=400.0)
    budget = mission_energy(square((12.0, 12.0, 30.0, 12.0)), model, capacity_Wh=400.0)
    g, tan = 9.80665, math.tan(math.radians(30))
    for leg, base, (va, v) in zip(budget.legs, steady.legs, [(12.0, 12.0), (12.0, 30.0), (30.0, 12.0)]):
        dk = 0.5 * 30.0 * (v**2 - va**2)
        assert leg.kinetic_change_J == pytest.approx(dk, rel=1e-4)
        turn_s = math.radians(leg.turn_deg) * v / (g * tan)
        pt = 1e-3 * v**3 + 1500 / v
        thrust = pt * leg.length_m / v + 1500 * tan**2 / v * turn_s
        ratio = (40 + 2e-3 * v**3 + 3000 / v) / pt
        assert leg.energy_Wh == pytest.approx(base.energy_Wh + (max(0.0, thrust + dk) - thrust) * ratio / 3600, rel=1e-6)
    assert budget.legs[0].energy_Wh == pytest.approx(steady.legs[0].energy_Wh, rel=1e-9)   # no speed change
    assert budget.legs[1].energy_Wh > steady.legs[1].energy_Wh
    # 30 -> 12 m/s with 30 kg: 11.3 kJ of kinetic energy exceeds the leg's straight thrust work
    # (4.2 kJ): floored at none; costed at P_el/P_T, a leg without thrust work draws nothing
    assert budget.legs[2].kinetic_change_J < -2 * 126.7 * 400 / 12
    assert budget.legs[2].energy_Wh == pytest.approx(0.0, abs=1e-9)
