"""planner.out_and_back: the racetrack from the start to the best secrecy point and back."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planner.bound import best_secrecy_point, ee_upper_bound, secrecy_se_map
from planner.evaluate import evaluate
from planner.out_and_back import out_and_back_plan, racetrack_design, racetrack_samples
from planner.scenario import load_scenario


def spine_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points q (M, 2) from the segment a-b."""
    d = b - a
    t = np.clip(((q - a) @ d) / float(d @ d), 0.0, 1.0)
    return np.hypot(*(q - (a + t[:, None] * d)).T)


@pytest.fixture(scope="module", params=["paper", "zeng2017"])
def case(request):
    s = load_scenario(request.param)
    return s, racetrack_design(s), out_and_back_plan(s)


def test_starts_over_the_start_and_reaches_the_best_point(case):
    s, track, traj = case
    np.testing.assert_allclose(traj.q_m[0], s.start_m, atol=1e-9)
    far, _ = best_secrecy_point(s)
    np.testing.assert_allclose(track.far_m, far)
    # Slots are V dt apart along the path, so some slot lies within V dt / 2 (+ the trapezoid's offset).
    closest = float(np.min(np.hypot(*(traj.q_m - far).T)))
    assert closest <= track.speed_mps * s.dt_s / 2 + 1.0


def test_kinematics_limits_and_closure(case):
    s, track, traj = case
    m = evaluate(traj)
    assert m.kinematics_residual < 1e-9
    assert m.speed_violation_mps == 0.0 and m.accel_violation_mps2 == 0.0 and m.power_violation_W == 0.0
    speeds = np.hypot(*traj.v_mps.T)
    np.testing.assert_allclose(speeds, track.speed_mps, rtol=5e-3)
    # Turnarounds respect a_max; whole laps in T.
    assert track.speed_mps**2 / track.radius_m <= s.a_max_mps2 * (1 + 1e-9)
    assert track.laps * track.lap_length_m == pytest.approx(track.speed_mps * s.horizon_s, rel=1e-9)


def test_slots_lie_on_the_stadium(case):
    # A stadium is the set of points at distance R from the segment joining its turn centres.
    s, track, traj = case
    u = (track.far_m - track.start_m) / track.leg_length_m
    n = track.side * np.array([-u[1], u[0]])
    d = spine_distance(traj.q_m, track.start_m + track.radius_m * n, track.far_m + track.radius_m * n)
    assert np.max(np.abs(d - track.radius_m)) < 1.0


def test_least_power_among_closing_racetracks(case):
    # Brute force over speeds and lap counts: no feasible closing racetrack needs less power.
    s, track, _ = case
    leg = track.leg_length_m
    best = math.inf
    for k in range(1, 6):
        for v in np.linspace(s.v_min_mps, s.v_max_mps, 4000):
            r = (v * s.horizon_s / k - 2 * leg) / (2 * math.pi)
            if r <= 0 or v * v / r > s.a_max_mps2:
                continue
            straight = s.c1_kg_per_m * v**3 + s.c2_kg_m3_per_s4 / v
            turn = straight + s.c2_kg_m3_per_s4 * v**3 / (s.g_mps2 * r) ** 2
            best = min(best, (2 * leg * straight + 2 * math.pi * r * turn) / (2 * leg + 2 * math.pi * r))
    assert track.avg_power_W <= best * (1 + 1e-9)
    assert track.avg_power_W == pytest.approx(best, rel=1e-3)


def test_back_leg_on_the_better_side(case):
    s, track, _ = case
    other = dataclasses.replace(track, side=-track.side)
    mean_h = [float(secrecy_se_map(s, *racetrack_samples(s, t)[0].T).mean()) for t in (track, other)]
    assert mean_h[0] >= mean_h[1] - 1e-3  # the design compares denser samples; allow sampling noise


def test_paper_plan_below_the_bound():
    s = load_scenario("paper")
    ee = evaluate(out_and_back_plan(s)).ee_bit_per_J
    assert 0.0 < ee < ee_upper_bound(s).ee_max_bit_per_J


def test_too_short_a_horizon_is_an_error():
    # The paper's 693 m leg needs T >= 2 sqrt(4 pi L / a_max), about 83 s, to close one lap.
    s = load_scenario("paper").with_changes(horizon_s=60.0)
    with pytest.raises(ValueError, match="cannot close"):
        out_and_back_plan(s)


def test_custom_power_step_is_used():
    s = load_scenario("paper")

    def step(scn, q):
        n = scn.slots
        return np.zeros(n), np.full(n, 0.3), np.zeros(n)

    traj = out_and_back_plan(s, power_step=step)
    assert traj.algorithm == "out_and_back" and np.all(traj.p_u_W == 0.3) and np.all(traj.p_b_W == 0.0)
