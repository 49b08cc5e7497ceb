"""P1, the exact convex power step (planner.power_step; MODEL.md item 8).

Reference values: (1) water-filling, the closed-form optimum of sum log2(1 + gamma p / D) under
peak and average limits (no BS, no adversary: P1 reduces to it); (2) brute force on a tiny N:
no feasible power allocation found by a multi-start local search, judged by planner.evaluate,
beats P1 (P1 is the exact optimum, so any search can only tie it).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import brentq, minimize

from planner.channel import squared_distance_m2
from planner.evaluate import evaluate, slot_rates
from planner.power_step import PowerStepProblem, solve_power_step
from planner.scenario import load_scenario
from planner.trajectory import Trajectory


def _trajectory(scenario, q, p_b, p_u, zeta):
    n = scenario.slots
    return Trajectory("test", scenario, q, np.full((n, 2), 10.0), np.zeros((n, 2)), p_b, p_u, zeta)


def _water_filling(d, gamma, peak, avg):
    """max sum log2(1 + gamma p / d) s.t. 0 <= p <= peak, mean(p) <= avg: p = clip(mu - d / gamma, 0, peak)."""
    floor = d / gamma
    if peak <= avg:
        p = np.full_like(d, peak)
    else:
        mu = brentq(lambda mu: np.clip(mu - floor, 0, peak).mean() - avg, 0.0, floor.max() + peak + 1.0)
        p = np.clip(mu - floor, 0, peak)
    return float(np.log2(1 + gamma * p / d).sum())


def test_no_bs_no_adversary_is_water_filling():
    # zeng2017: the UAV is the source, no eavesdropper: h(zeta) = zeta, P1 = water-filling.
    s = load_scenario("zeng2017").with_changes(slots=40, uav_peak_W=0.04, uav_avg_W=0.01)
    t = np.linspace(0, 2 * np.pi, s.slots, endpoint=False)
    q = np.column_stack([300 * np.cos(t) + 100, 200 * np.sin(t)])
    sol = solve_power_step(s, q)
    d = squared_distance_m2(q, s.user_m, s.altitude_m)
    expected = _water_filling(d, s.gamma_m2_per_W, s.uav_peak_W, s.uav_avg_W)
    assert sol.status in ("optimal", "optimal_inaccurate")
    # Clarabel's default tolerances are 1e-8 relative; 1e-6 leaves room for the feasibility scaling.
    assert sol.objective == pytest.approx(expected, rel=1e-6)
    assert np.all(sol.p_u_W <= s.uav_peak_W + 1e-12)
    assert sol.p_u_W.mean() <= s.uav_avg_W * (1 + 1e-12)


def _brute_force(s, q, starts=40, seed=0):
    """Best exact secrecy (planner.evaluate's greedy forwarding) found by multi-start SLSQP."""
    n = s.slots
    rng = np.random.default_rng(seed)

    def unpack(x):
        p_b = np.zeros(n)
        p_u = np.zeros(n)
        p_b[:-1] = x[: n - 1]
        p_u[1:] = x[n - 1:]
        return p_b, p_u

    def secrecy(x):
        p_b, p_u = unpack(np.maximum(x, 0))
        return float(slot_rates(s, q, p_b, p_u).secrecy.sum())

    bounds = [(0, s.bs_peak_W)] * (n - 1) + [(0, s.uav_peak_W)] * (n - 1)
    cons = [
        {"type": "ineq", "fun": lambda x: (n - 1) * s.bs_avg_W - x[: n - 1].sum()},
        {"type": "ineq", "fun": lambda x: (n - 1) * s.uav_avg_W - x[n - 1:].sum()},
    ]
    best = 0.0
    for _ in range(starts):
        x0 = np.concatenate([rng.uniform(0, 2 * s.bs_avg_W, n - 1), rng.uniform(0, 2 * s.uav_avg_W, n - 1)])
        res = minimize(lambda x: -secrecy(x), x0, method="SLSQP", bounds=bounds, constraints=cons,
                       options={"maxiter": 200, "ftol": 1e-12})
        x = np.clip(res.x, [b[0] for b in bounds], [b[1] for b in bounds])
        p_b, p_u = unpack(x)
        if p_b[:-1].mean() <= s.bs_avg_W + 1e-9 and p_u[1:].mean() <= s.uav_avg_W + 1e-9:
            best = max(best, secrecy(x))
    return best


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_p1_beats_brute_force_on_tiny_n(seed):
    # N = 4: the BS sends in slots 1..3, the UAV forwards in 2..4; points near the user, one slot
    # near an adversary disk (rho >= 1 there: no secrecy possible), BS far enough to bind causality.
    s = load_scenario("paper").with_changes(slots=4)
    rng = np.random.default_rng(seed)
    q = np.array([[60.0, -40.0], [0.0, -70.0], [-150.0, 0.0], [20.0, -90.0]]) + rng.normal(0, 15, (4, 2))
    sol = solve_power_step(s, q)
    brute = _brute_force(s, q, seed=seed)
    assert brute > 0  # the test means something: positive secrecy is possible
    assert sol.objective >= brute - 1e-6 * max(1.0, brute)
    # and P1 is not an over-claim: its objective is the evaluator's exact secrecy of its powers
    m = evaluate(_trajectory(s, q, sol.p_b_W, sol.p_u_W, sol.zeta))
    assert m.secrecy_bits == pytest.approx(sol.objective * s.bandwidth_Hz * s.dt_s, rel=1e-12)
    assert m.power_violation_W == 0.0
    assert m.icc_max_violation_bits == 0.0
    assert sol.p_b_W[-1] == 0.0 and sol.p_u_W[0] == 0.0 and sol.zeta[0] == 0.0


def test_causality_binds_when_the_bs_is_far():
    # Forwarding all it can would exceed what the BS delivered: P1 must respect the buffer.
    s = load_scenario("paper").with_changes(slots=8, bs_avg_W=0.001, bs_peak_W=0.002)
    q = np.tile([[0.0, -70.0]], (8, 1))
    sol = solve_power_step(s, q)
    r = slot_rates(s, q, sol.p_b_W, sol.p_u_W)
    delivered = np.concatenate([[0.0], np.cumsum(r.r_b)[:-1]])
    assert np.all(np.cumsum(sol.zeta) <= delivered + 1e-9)
    assert sol.zeta.sum() == pytest.approx(r.r_b[:-1].sum(), rel=1e-3)  # the buffer is emptied


@settings(max_examples=25, deadline=None)
@given(rho=st.floats(0.0, 0.999), zeta=st.floats(0.0, 14.0), other=st.floats(0.0, 14.0), w=st.floats(0.0, 1.0))
def test_h_is_the_worst_case_secrecy_and_concave(rho, zeta, other, w):
    # h(zeta) = zeta - log2(1 - rho + rho 2^zeta) equals R_u - R_e at the least power for zeta
    # (MODEL.md item 8), and is concave for rho < 1.
    def h(z):
        return z - np.log2(1 - rho + rho * 2.0**z)

    gamma, d_u = 1e8, 1e4
    p = (2.0**zeta - 1) * d_u / gamma
    d_e = d_u / rho if rho > 0 else np.inf
    direct = np.log2(1 + gamma * p / d_u) - (np.log2(1 + gamma * p / d_e) if rho > 0 else 0.0)
    assert h(zeta) == pytest.approx(direct, abs=1e-9)
    mid = w * zeta + (1 - w) * other
    assert h(mid) >= w * h(zeta) + (1 - w) * h(other) - 1e-9


def test_problem_is_built_once_and_dpp():
    s = load_scenario("paper").with_changes(slots=20)
    prob = PowerStepProblem(s)
    assert prob.dpp
    t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    a = prob.solve(np.column_stack([80 * np.cos(t), -70 + 80 * np.sin(t)]))
    b = prob.solve(np.column_stack([80 * np.cos(t) + 30, -70 + 80 * np.sin(t)]))
    assert a.objective > 0 and b.objective > 0 and a.objective != b.objective
