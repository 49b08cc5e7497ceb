"""planner.waypoints.thin_trajectory: spacing rule, tolerance, per-leg airspeed, periodic closure.

Reference values are computed here independently: the path is resampled 20 times per slot from
the plan's kinematics (the thinning uses 8), so measured deviations agree to a fraction of a metre.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.circular import circle_samples, circular_plan
from planner.out_and_back import closed_loop_kinematics, out_and_back_plan
from planner.scenario import load_scenario
from planner.trajectory import Trajectory
from planner.waypoints import WaypointError, thin_trajectory

SAMPLES = 20


def dense(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    tau = np.arange(SAMPLES) * traj.dt_s / SAMPLES
    q, v, a = traj.q_m, traj.v_mps, traj.a_mps2
    pos = q[:, None] + v[:, None] * tau[None, :, None] + 0.5 * a[:, None] * tau[None, :, None] ** 2
    vel = v[:, None] + a[:, None] * tau[None, :, None]
    return pos, np.hypot(vel[..., 0], vel[..., 1])


def legs(plan, traj):
    """(slot i, slot j, start point, end point) of every leg, the closing one included."""
    wps = plan.waypoints
    out = [(wps[k].slot, wps[k + 1].slot, wps[k], wps[k + 1]) for k in range(len(wps) - 1)]
    if plan.periodic:
        out.append((wps[-1].slot, traj.scenario.slots, wps[-1], wps[0]))
    return out


def check_plan(traj: Trajectory, plan, bank_deg: float = 30.0) -> float:
    """Check the spacing rule and per-leg airspeeds independently; return the max cross-track."""
    pos, speed = dense(traj)
    g = traj.scenario.g_mps2
    worst = 0.0
    for i, j, w0, w1 in legs(plan, traj):
        p0, p1 = np.array([w0.east_m, w0.north_m]), np.array([w1.east_m, w1.north_m])
        radius = float(speed[i:j].min()) ** 2 / (g * math.tan(math.radians(bank_deg)))
        assert np.hypot(*(p1 - p0)) >= w1.turn_radius_m > 0, (i, j)          # spacing rule
        assert w1.airspeed_mps == pytest.approx(float(speed[i:j].mean()), rel=2e-3)  # leg airspeed
        # The thinning uses the exact least speed; 20 samples per slot can only find a faster one.
        assert w1.turn_radius_m <= radius * (1 + 1e-9)
        assert w1.turn_radius_m == pytest.approx(radius, rel=1e-2)
        pts = pos[i:j].reshape(-1, 2)
        d = p1 - p0
        t = np.clip(((pts - p0) @ d) / float(d @ d), 0.0, 1.0)
        worst = max(worst, float(np.max(np.hypot(*(pts - (p0 + t[:, None] * d)).T))))
    assert plan.max_cross_track_m == pytest.approx(worst, abs=0.5)
    assert plan.tolerance_met == (plan.max_cross_track_m <= plan.tolerance_m)
    assert plan.spacing_met
    slots = [w.slot for w in plan.waypoints]
    assert slots == sorted(set(slots)) and slots[0] == 0
    np.testing.assert_allclose([w.t_s for w in plan.waypoints], np.array(slots) * traj.dt_s)
    assert all(w.up_m == traj.scenario.altitude_m for w in plan.waypoints)
    return worst


def circle_traj(radius_m: float, laps: int = 1) -> Trajectory:
    s = load_scenario("zeng2017")
    q, v, a = circle_samples(s, radius_m, 2 * math.pi * laps / s.slots)
    n = s.slots
    return Trajectory("test", s, q, v, a, np.zeros(n), np.full(n, 0.01), np.zeros(n))


def figure_eight_traj() -> Trajectory:
    """Lemniscate of Gerono, x = A sin th, y = (B/2) sin 2 th, one loop in T: speed 16 to 26 m/s."""
    s = load_scenario("zeng2017")
    n, dt = s.slots, s.dt_s
    w = 2 * math.pi / s.horizon_s
    th = w * np.arange(n) * dt
    a_x, b_y = 400.0, 300.0
    vel = np.column_stack([a_x * w * np.cos(th), b_y * w * np.cos(2 * th)])
    q, v, a = closed_loop_kinematics(np.zeros(2), vel, dt)
    return Trajectory("test", s, q, v, a, np.zeros(n), np.full(n, 0.01), np.zeros(n))


def test_wide_circle_meets_the_tolerance():
    # r = 600 m at about 31 m/s: the turn radius at 30 deg bank (about 175 m) allows chords short
    # enough for a 10 m sagitta (chord 2 sqrt(2 r 10 - 100) = 218 m).
    traj = circle_traj(600.0)
    plan = thin_trajectory(traj, tolerance_m=10.0)
    worst = check_plan(traj, plan)
    assert plan.tolerance_met and worst <= 10.0 + 0.5
    # Chords of at most 218 m on a 3770 m circle: at least 18 legs; the DP keeps it near that.
    assert 18 <= len(plan.waypoints) <= 22


def test_tight_circle_reports_an_impossible_tolerance():
    # The paper's circular plan: r about 165 m at about 26 m/s; legs of at least the 118 m turn
    # radius have a sagitta of at least r - sqrt(r^2 - (R/2)^2), about 11 m > 10 m.
    s = load_scenario("paper")
    traj = circular_plan(s)
    plan = thin_trajectory(traj, tolerance_m=10.0)
    worst = check_plan(traj, plan)
    r = float(np.hypot(*(traj.q_m[0] - np.asarray(s.user_m))))
    sagitta = r - math.sqrt(r * r - (plan.min_spacing_m / 2) ** 2)
    assert not plan.tolerance_met
    assert worst >= sagitta - 0.5
    assert plan.max_cross_track_m < sagitta + 2.0  # the shortest legal chords, not something worse


def test_figure_eight():
    traj = figure_eight_traj()
    plan = thin_trajectory(traj, tolerance_m=10.0)
    check_plan(traj, plan)
    speeds = [w.airspeed_mps for w in plan.waypoints]
    assert max(speeds) - min(speeds) > 5.0  # per-leg airspeed follows the plan's varying speed
    # The crossing at the origin is flown twice: waypoints in both lobes (east and west).
    east = [w.east_m for w in plan.waypoints]
    assert min(east) < -300.0 and max(east) > 300.0


def test_periodic_closure_and_first_waypoint():
    traj = figure_eight_traj()
    plan = thin_trajectory(traj)
    first, last = plan.waypoints[0], plan.waypoints[-1]
    assert plan.periodic and first.slot == 0 and first.t_s == 0.0
    _, speed = dense(traj)
    # The first waypoint is reached by the closing leg from the last one.
    assert first.airspeed_mps == pytest.approx(float(speed[last.slot:].mean()), rel=2e-3)
    assert last.slot < traj.scenario.slots


def test_non_periodic_plan_ends_at_the_last_slot():
    s = load_scenario("zeng2017").with_changes(periodic=False)
    q, v, a = circle_samples(s, 600.0, 2 * math.pi * 0.7 / s.slots)
    n = s.slots
    traj = Trajectory("test", s, q, v, a, np.zeros(n), np.full(n, 0.01), np.zeros(n))
    plan = thin_trajectory(traj)
    check_plan(traj, plan)
    assert not plan.periodic
    assert plan.waypoints[-1].slot == n - 1
    assert plan.waypoints[0].airspeed_mps == pytest.approx(float(np.hypot(*v[0])))


def test_bank_limit_and_tolerance_trade_offs():
    traj = out_and_back_plan(load_scenario("paper"))
    base = thin_trajectory(traj, tolerance_m=10.0)
    steep = thin_trajectory(traj, bank_limit_deg=45.0, tolerance_m=10.0)
    shallow = thin_trajectory(traj, bank_limit_deg=15.0, tolerance_m=10.0)
    assert shallow.min_spacing_m > base.min_spacing_m > steep.min_spacing_m
    assert base.bank_limit_rad == pytest.approx(math.radians(30.0))
    check_plan(traj, steep, bank_deg=45.0)
    check_plan(traj, shallow, bank_deg=15.0)
    loose = thin_trajectory(traj, tolerance_m=30.0)
    assert len(loose.waypoints) < len(base.waypoints)
    assert loose.tolerance_met and loose.max_cross_track_m <= 30.0


def test_acceptance_radius():
    traj = circle_traj(600.0)
    plan = thin_trajectory(traj)
    assert 0 < plan.acceptance_radius_m <= 0.5 * plan.min_leg_m + 1e-9
    assert plan.acceptance_radius_m <= plan.min_spacing_m + 1e-9
    assert thin_trajectory(traj, acceptance_radius_m=25.0).acceptance_radius_m == 25.0


@pytest.mark.parametrize("kwargs", [{"bank_limit_deg": 0.0}, {"bank_limit_deg": 90.0}, {"tolerance_m": 0.0},
                                    {"tolerance_m": math.nan}, {"acceptance_radius_m": -1.0}])
def test_bad_parameters(kwargs):
    with pytest.raises(WaypointError) as exc:
        thin_trajectory(circle_traj(600.0), **kwargs)
    assert next(iter(kwargs)) in str(exc.value)
    assert isinstance(exc.value, ValueError)
