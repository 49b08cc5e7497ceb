"""P2, the trajectory step (planner.trajectory_step; MODEL.md items 2-4, 7).

Every SCA surrogate must be tight at its expansion point and a valid bound elsewhere (checked
with hypothesis against the exact functions); the S-procedure LMI and its rotated-cone Schur
complement must reach the same optimum; a solved step must keep its promises (feasible, its
surrogate secrecy below the exact one, its surrogate energy above the exact one).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize_scalar

from planner.channel import worst_case_squared_distance_m2
from planner.energy import mission_energy_J
from planner.evaluate import evaluate
from planner.initial import initial_trajectory
from planner.power_step import solve_power_step
from planner.scenario import load_scenario
from planner.trajectory_step import TrajectoryStepProblem, _end_linearisation_point, adversary_tangent_m2, rate_tangent

coord = st.floats(-500.0, 500.0)


@settings(max_examples=60, deadline=None)
@given(p=st.floats(1e-4, 4.0), d_k=st.floats(1e4, 1e6), d=st.floats(1e4, 1e6))
def test_rate_tangent_is_a_tight_lower_bound(p, d_k, d):
    gamma = 1e8
    a, b = rate_tangent(np.array(p), np.array(d_k), gamma)
    exact = math.log2(1 + gamma * p / d)
    assert a - b * d <= exact + 1e-9 * max(1.0, exact)  # valid: R(D) is convex in D
    assert a - b * d_k == pytest.approx(math.log2(1 + gamma * p / d_k), rel=1e-12)  # tight


@settings(max_examples=60, deadline=None)
@given(qx=coord, qy=coord, kx=coord, ky=coord, cx=coord, cy=coord)
def test_distance_tangent_is_a_tight_lower_bound(qx, qy, kx, ky, cx, cy):
    q, q_k, c = np.array([qx, qy]), np.array([kx, ky]), np.array([cx, cy])
    m = adversary_tangent_m2(q, q_k, c)
    assert m <= np.sum((q - c) ** 2) + 1e-6
    assert adversary_tangent_m2(q_k, q_k, c) == pytest.approx(np.sum((q_k - c) ** 2), rel=1e-12, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(vx=st.floats(-100, 100), vy=st.floats(-100, 100), kx=st.floats(-100, 100), ky=st.floats(-100, 100))
def test_zeng_speed_slack_bounds_the_speed(vx, vy, kx, ky):
    # tau^2 <= 2 v_k.v - |v_k|^2 implies tau <= |v| (so c2 / tau >= c2 / |v|), equality at v = v_k.
    v, v_k = np.array([vx, vy]), np.array([kx, ky])
    rhs = 2 * v_k @ v - v_k @ v_k
    assert rhs <= v @ v + 1e-9
    assert 2 * v_k @ v_k - v_k @ v_k == pytest.approx(v_k @ v_k)


@settings(max_examples=60, deadline=None)
@given(vx=st.floats(-100, 100), vy=st.floats(-100, 100), ex=st.floats(-100, 100), ey=st.floats(-100, 100),
       v_min=st.floats(1.0, 20.0))
def test_end_speed_half_plane_keeps_v_min(vx, vy, ex, ey, v_min):
    # 2 w.v - |w|^2 >= v_min^2 (the end's Zeng slack with tau eliminated) implies |v| >= v_min;
    # w is the iterate's end velocity when that is feasible, else scaled out to |w| = v_min.
    v, end = np.array([vx, vy]), np.array([ex, ey])
    w = _end_linearisation_point(end, np.array([1.0, 0.0]), v_min)
    speed = float(np.hypot(ex, ey))
    if speed >= v_min:
        np.testing.assert_array_equal(w, end)
    else:
        assert float(np.hypot(w[0], w[1])) == pytest.approx(v_min, rel=1e-12)
    if 2 * w @ v - w @ w >= v_min**2:
        assert float(np.hypot(vx, vy)) >= v_min * (1 - 1e-12)


def _z_max(q, q_k, c, radius, h):
    """Largest z the cone restriction allows: max_e>=0 [m(q) + H^2 - e R^2 - |q - c|^2 / (1 + e)]."""
    m = adversary_tangent_m2(q, q_k, c)
    dq = float(np.sum((q - c) ** 2))
    res = minimize_scalar(lambda e: -(m + h**2 - e * radius**2 - dq / (1 + e)), bounds=(0, 1e6), method="bounded",
                          options={"xatol": 1e-10})
    return max(-res.fun, m + h**2 - dq)  # e = 0 checked too


@settings(max_examples=60, deadline=None)
@given(qx=coord, qy=coord, kx=coord, ky=coord, radius=st.floats(1.0, 100.0))
def test_s_procedure_restriction_is_tight_and_safe(qx, qy, kx, ky, radius):
    # The restriction z <= ... (the LMI / cone with the tangent m(q)) never exceeds the exact worst
    # case D_a(q) = max(|q - c| - R, 0)^2 + H^2, and reaches it at the expansion point q_k.
    c, h = np.array([-200.0, 0.0]), 100.0
    q, q_k = np.array([qx, qy]), np.array([kx, ky])
    exact_q = float(worst_case_squared_distance_m2(q, c, radius, h))
    exact_k = float(worst_case_squared_distance_m2(q_k, c, radius, h))
    assert _z_max(q, q_k, c, radius, h) <= exact_q * (1 + 1e-7) + 1e-6
    assert _z_max(q_k, q_k, c, radius, h) == pytest.approx(exact_k, rel=1e-6)


def _iterate(scenario):
    traj = initial_trajectory(scenario)
    sol = solve_power_step(scenario, traj.q_m)
    return traj.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)


@pytest.fixture(scope="module")
def small():
    s = load_scenario("paper").with_changes(slots=24)
    return s, _iterate(s)


def test_lmi_and_cone_reach_the_same_optimum(small):
    s, it = small
    m = evaluate(it)
    lam = m.secrecy_bits / (s.bandwidth_Hz * s.dt_s) / m.energy_J
    cone = TrajectoryStepProblem(s, "secrecy", "cone").solve(it.q_m, it.v_mps, it.p_b_W, it.p_u_W, lam)
    lmi = TrajectoryStepProblem(s, "secrecy", "lmi").solve(it.q_m, it.v_mps, it.p_b_W, it.p_u_W, lam)
    assert cone.status == "optimal" and lmi.status in ("optimal", "optimal_inaccurate")
    # Schur complement: the same feasible set, so the same optimum up to Clarabel's tolerance.
    assert lmi.objective == pytest.approx(cone.objective, rel=1e-5, abs=1e-7)
    np.testing.assert_allclose(lmi.q_m, cone.q_m, atol=0.5)  # metres


def test_step_keeps_its_promises(small):
    s, it = small
    m0 = evaluate(it)
    lam = m0.secrecy_bits / (s.bandwidth_Hz * s.dt_s) / m0.energy_J
    prob = TrajectoryStepProblem(s)
    step = prob.solve(it.q_m, it.v_mps, it.p_b_W, it.p_u_W, lam)
    assert step.status == "optimal"
    new = it.replace(q_m=step.q_m, v_mps=step.v_mps, a_mps2=step.a_mps2)
    m = evaluate(new)
    assert m.flight_violation < 1e-6
    bdt = s.bandwidth_Hz * s.dt_s
    assert step.secrecy_lb * bdt <= m.secrecy_bits * (1 + 1e-7)  # lower bound of the exact secrecy
    assert step.energy_ub_J >= m.energy_bound_J * (1 - 1e-7)  # upper bound of the planner's energy
    # Tight at the iterate: the optimum is at least the surrogate's value at q_k, which equals
    # the exact objective there (secrecy exact, energy = the planner's bound).
    at_iterate = (m0.secrecy_bits / bdt - lam * m0.energy_bound_J) / prob.m
    assert step.objective >= at_iterate - 1e-6 * abs(at_iterate)


def test_zero_radius_and_user_rate_modes_solve(small):
    s, it = small
    nominal = s.non_robust()
    step = TrajectoryStepProblem(nominal).solve(it.q_m, it.v_mps, it.p_b_W, it.p_u_W, 0.0)
    assert step.status == "optimal"
    p_u = np.full(s.slots, s.uav_avg_W)
    user = TrajectoryStepProblem(s, "user_rate").solve(it.q_m, it.v_mps, it.p_b_W, p_u, 1e-3)
    assert user.status == "optimal" and user.secrecy_lb > 0
    e = mission_energy_J(user.v_mps, user.a_mps2, s.dt_s, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2, s.mass_kg,
                         v_end_mps=user.v_mps[0], bound=True)
    assert user.energy_ub_J >= e * (1 - 1e-7)


def test_open_mission_step_keeps_the_end_speed_within_limits():
    # Non-periodic: the kinetic term m (|v_end|^2 - |v_1|^2) / 2 rewards ending slow, and the last
    # slot may shed a_max dt = 25 m/s here; the step must still end within [v_min, v_max].
    s = load_scenario("paper").with_changes(slots=24, periodic=False, v_min_mps=15.0)
    it = _iterate(s)
    m0 = evaluate(it)
    lam = 3 * m0.secrecy_bits / (s.bandwidth_Hz * s.dt_s) / m0.energy_J  # weigh energy heavily
    end_k = it.v_mps[-1] + s.dt_s * it.a_mps2[-1]
    step = TrajectoryStepProblem(s).solve(it.q_m, it.v_mps, it.p_b_W, it.p_u_W, lam, end_mps=end_k)
    assert step.status == "optimal"
    v_end = step.v_mps[-1] + s.dt_s * step.a_mps2[-1]
    assert s.v_min_mps * (1 - 1e-6) <= float(np.hypot(v_end[0], v_end[1])) <= s.v_max_mps * (1 + 1e-6)
    assert evaluate(it.replace(q_m=step.q_m, v_mps=step.v_mps, a_mps2=step.a_mps2)).flight_violation < 1e-6
