"""planner.circular: Zeng & Zhang 2017's circular baseline, closed form against numerics, and the plan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import differential_evolution, minimize, minimize_scalar

from planner.circular import (
    circle_power_W,
    circle_speed_mps,
    circular_optimum,
    circular_plan,
    constant_power_step,
)
from planner.energy import propulsion_power_W
from planner.evaluate import evaluate
from planner.scenario import load_scenario


def numeric_ee(s, r: float, v: float) -> float:
    """Eq. (3) written out independently: B log2(1 + gamma P / (H^2 + r^2)) / P_prop, 0 if infeasible."""
    if not (s.v_min_mps <= v <= s.v_max_mps) or v * v > s.a_max_mps2 * r:
        return 0.0
    rate = math.log2(1 + s.gamma_m2_per_W * s.uav_avg_W / (s.altitude_m**2 + r * r))
    # The exact power of a steady turn: speed v, centripetal acceleration v^2 / r.
    power = float(propulsion_power_W(np.array([v, 0.0]), np.array([0.0, v * v / r]), s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2))
    return s.bandwidth_Hz * rate / power


def numeric_optimum(s) -> tuple[float, float, float]:
    """Global 2-D search over (log10 r, V), then Nelder-Mead polish: (r, V, EE)."""
    r_lo = math.log10(s.v_min_mps**2 / s.a_max_mps2)

    def f(x):
        return -numeric_ee(s, 10 ** x[0], x[1])

    res = differential_evolution(f, [(r_lo, 4.0), (s.v_min_mps, s.v_max_mps)], seed=1, tol=1e-12, maxiter=300, polish=False)
    res = minimize(f, res.x, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
    return 10 ** res.x[0], res.x[1], -res.fun


@pytest.mark.parametrize(
    "name, changes",
    [
        ("zeng2017", {}),
        ("paper", {}),
        ("zeng2017", {"a_max_mps2": 0.5}),   # the turn's acceleration limit binds
        ("zeng2017", {"v_max_mps": 15.0}),   # the speed limit binds
    ],
)
def test_closed_form_matches_numerical_2d_optimum(name, changes):
    s = load_scenario(name).with_changes(**changes) if changes else load_scenario(name)
    opt = circular_optimum(s)
    r, v, ee = numeric_optimum(s)
    assert opt.ee_bit_per_J == pytest.approx(ee, rel=1e-6)
    assert opt.ee_bit_per_J >= ee * (1 - 1e-9)  # the closed form is never worse than the search
    assert opt.radius_m == pytest.approx(r, rel=2e-3)
    assert opt.speed_mps == pytest.approx(v, rel=2e-3)
    assert opt.power_W == pytest.approx(float(circle_power_W(s, opt.radius_m, opt.speed_mps)), rel=1e-12)


def test_zeng_preset_values():
    # Measured and cross-checked against the 2-D search above; Zeng's objective with 30 dB SNR
    # straight above the user: r about 158 m at about 25.2 m/s, about 68.6 kbit/J.
    opt = circular_optimum(load_scenario("zeng2017"))
    assert opt.radius_m == pytest.approx(158.0, abs=1.0)
    assert opt.speed_mps == pytest.approx(25.19, abs=0.05)
    assert opt.ee_bit_per_J == pytest.approx(68560.0, rel=1e-3)


@pytest.mark.parametrize("radius", [5.0, 40.0, 158.0, 1000.0])
def test_optimal_speed_formula_minimises_turn_power(radius):
    # dP/dV = 0 of P = (c1 + c2/(g^2 r^2)) V^3 + c2/V, clipped to the speed and turn limits.
    s = load_scenario("zeng2017")
    v_hi = min(s.v_max_mps, math.sqrt(s.a_max_mps2 * radius))
    res = minimize_scalar(lambda v: float(circle_power_W(s, radius, v)), bounds=(s.v_min_mps, v_hi), method="bounded",
                          options={"xatol": 1e-10})
    assert float(circle_speed_mps(s, radius)) == pytest.approx(res.x, abs=1e-5)


@pytest.mark.parametrize("name", ["zeng2017", "paper"])
def test_plan_is_a_closed_feasible_circle(name):
    s = load_scenario(name)
    traj = circular_plan(s)
    m = evaluate(traj)
    assert traj.algorithm == "circular"
    assert m.kinematics_residual < 1e-9  # includes the wrap from slot N back to slot 1
    assert m.speed_violation_mps == 0.0 and m.accel_violation_mps2 == 0.0 and m.power_violation_W == 0.0
    radii = np.hypot(*(traj.q_m - np.asarray(s.user_m)).T)
    assert np.ptp(radii) < 1e-9
    # An integer number of laps: the unwrapped angle after N slots is a multiple of 2 pi.
    ang = np.unwrap(np.arctan2(*(traj.q_m - np.asarray(s.user_m)).T[::-1]))
    step = ang[1] - ang[0]
    laps = step * s.slots / (2 * math.pi)
    assert laps == pytest.approx(round(laps), abs=1e-9) and round(laps) >= 1
    # The constrained (closed) circle is close to the continuous optimum.
    opt = circular_optimum(s)
    assert radii[0] == pytest.approx(opt.radius_m, rel=0.1)


def test_zeng_plan_ee_close_to_closed_form():
    # The evaluator's exact EE of the sampled closed circle within 1 % of the continuous optimum
    # (integer laps move the radius by about 1.5 %; sampling tilts a slightly off the normal).
    s = load_scenario("zeng2017")
    assert evaluate(circular_plan(s)).ee_bit_per_J == pytest.approx(circular_optimum(s).ee_bit_per_J, rel=0.01)


def test_non_periodic_plan_flies_the_continuous_optimum():
    s = load_scenario("zeng2017").with_changes(periodic=False)
    traj = circular_plan(s)
    opt = circular_optimum(s)
    speeds = np.hypot(*traj.v_mps.T)
    np.testing.assert_allclose(speeds, opt.speed_mps, rtol=1e-9)
    assert np.hypot(*(traj.q_m[0] - np.asarray(s.user_m))) == pytest.approx(opt.radius_m, rel=1e-9)
    assert evaluate(traj).kinematics_residual < 1e-9


def test_default_and_custom_power_steps():
    s = load_scenario("paper")
    traj = circular_plan(s)
    assert traj.p_u_W[0] == 0.0 and np.all(traj.p_u_W[1:] == s.uav_avg_W)
    assert traj.p_b_W[-1] == 0.0 and np.all(traj.p_b_W[:-1] == s.bs_avg_W)
    p_b, p_u, zeta = constant_power_step(s, traj.q_m)
    np.testing.assert_array_equal(zeta, traj.zeta)
    assert evaluate(traj).icc_max_violation_bits == 0.0

    seen = {}

    def step(scn, q):
        seen["q"] = q
        n = scn.slots
        return np.full(n, 0.25), np.full(n, 0.125), np.zeros(n)

    custom = circular_plan(s, power_step=step)
    np.testing.assert_array_equal(seen["q"], custom.q_m)
    assert np.all(custom.p_u_W == 0.125) and np.all(custom.p_b_W == 0.25)
