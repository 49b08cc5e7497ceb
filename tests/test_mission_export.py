"""Trajectory -> thinned waypoints -> mission -> run files, checked in the mission's own
coordinates (decoded from its 1e-7 degree integers): the fixed-wing spacing rule and the
cross-track tolerance the thinning reports still hold after geodesy and rounding."""

from __future__ import annotations

import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from planner.scenario import load_scenario
from planner.trajectory import Trajectory
from mavlink_bridge.mission_export import export_mission, mission_from_trajectory, write_run_outputs
from mavlink_bridge.mission_file import read_plan, read_waypoints
from mavlink_bridge.mission_items import MavCmd, mission_waypoints_enu
from synthetic_flight import circle_flight

ROUNDING_M = 0.02   # two 1e-7 degree steps (1.1 cm each) of slack for the integer positions


def ellipse_trajectory(slots=80, a_m=420.0, b_m=180.0) -> Trajectory:
    """A closed ellipse at the paper's altitude with exact linear kinematics: positions sampled
    at equal angle, velocities solving q[n+1] - q[n] = (v[n] + v[n+1]) dt / 2 around the loop."""
    sc = load_scenario("paper").with_changes(slots=slots)
    dt = sc.dt_s
    th = 2 * math.pi * np.arange(slots) / slots
    q = np.column_stack([200.0 + a_m * np.cos(th), 50.0 + b_m * np.sin(th)])
    dq = np.roll(q, -1, axis=0) - q
    # solve v[n] + v[n+1] = 2 dq[n] / dt on the cycle (slots even: least squares, then exact on this shape)
    A = np.eye(slots) + np.roll(np.eye(slots), 1, axis=1)
    v = np.linalg.lstsq(A, 2 * dq / dt, rcond=None)[0]
    a = (np.roll(v, -1, axis=0) - v) / dt
    n = slots
    return Trajectory("algorithm1", sc, q, v, a, np.full(n, sc.bs_avg_W), np.full(n, 0.1), np.full(n, 0.5))


def planned_path(traj: Trajectory, per_slot=16) -> np.ndarray:
    tau = np.linspace(0.0, traj.dt_s, per_slot, endpoint=False)
    q, v, a = traj.q_m, traj.v_mps, traj.a_mps2
    return (q[:, None, :] + v[:, None, :] * tau[None, :, None] + a[:, None, :] * tau[None, :, None] ** 2 / 2).reshape(-1, 2)


def distance_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    p0, p1 = poly, np.roll(poly, -1, axis=0)          # closed polyline
    d = p1 - p0
    t = np.clip(np.einsum("pkj,kj->pk", points[:, None, :] - p0[None], d) / np.einsum("kj,kj->k", d, d), 0, 1)
    nearest = p0[None] + t[..., None] * d[None]
    return np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_mission_keeps_spacing_and_cross_track(flavour):
    traj = ellipse_trajectory()
    exp = mission_from_trajectory(traj, flavour=flavour, tolerance_m=10.0, bank_limit_deg=30.0)
    plan, mission = exp.plan, exp.mission
    seqs, e, n, up = mission_waypoints_enu(mission)
    assert len(seqs) == len(plan.waypoints) >= 3
    assert all(u == traj.scenario.altitude_m for u in up)
    pts = np.column_stack([e, n])
    legs = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)       # leg k ends at waypoint k+1
    radii = np.array([w.turn_radius_m for w in plan.waypoints])
    assert np.all(legs >= np.roll(radii, -1) - ROUNDING_M)
    assert np.min(legs) >= plan.min_spacing_m - ROUNDING_M
    dev = distance_to_polyline(planned_path(traj), pts)
    assert dev.max() <= plan.max_cross_track_m + 0.5                   # the reported deviation (8 vs 16 samples/slot)
    if plan.tolerance_met:
        assert dev.max() <= plan.tolerance_m + 0.5
    # the loop: ends with DO_JUMP to the first DO_CHANGE_SPEED, repeated for ever
    assert mission.items[-1].command == MavCmd.DO_JUMP and mission.items[-1].param2 == -1
    assert mission.items[int(mission.items[-1].param1)].command == MavCmd.DO_CHANGE_SPEED


def test_export_and_run_outputs(tmp_path):
    traj = ellipse_trajectory()
    traj.save(tmp_path / "trajectory.json")
    exp = export_mission(tmp_path / "trajectory.json", tmp_path / "out.waypoints", format="waypoints", flavour="px4")
    assert read_waypoints(tmp_path / "out.waypoints", flavour="px4") == exp.mission
    pq.write_table(circle_flight(traj.scenario.home, duration_s=10.0), tmp_path / "flight.parquet")
    run = write_run_outputs(tmp_path)
    assert [p.name for p in run.paths] == ["mission.plan", "mission.waypoints", "mission.param", "flight.tlog"]
    assert read_plan(tmp_path / "mission.plan") == run.mission == read_waypoints(tmp_path / "mission.waypoints")
    assert (tmp_path / "flight.tlog").stat().st_size > 1000
