"""Algorithm 1, Algorithm 2 and the SCA baselines on the `paper` preset (planner.algorithms).

Each plan is computed once (module fixture) and judged by planner.evaluate, the one evaluator.
Reference values: MODEL.md item 11 caps the paper geometry's EE near 10 kbit/J
(planner.bound.ee_upper_bound), so a plan above the bound would be a bug, and the paper's
74.55 kbit/J is out of reach by construction.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.algorithms import algorithm1, algorithm2, non_robust, zeng_ee
from planner.bound import ee_upper_bound
from planner.evaluate import evaluate
from planner.scenario import load_scenario
from planner.trajectory import Trajectory

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def plans(paper, paper_algorithm1):
    a1, records = paper_algorithm1  # conftest: computed once per test run
    return {
        "algorithm1": a1,
        "progress": list(records),
        "algorithm2": algorithm2(paper),
        "non_robust": non_robust(paper),
        "zeng_ee": zeng_ee(paper),
    }


def test_algorithm1_converges_monotonically(plans):
    a1 = plans["algorithm1"]
    assert a1.algorithm == "algorithm1"
    # converged: the gain over the stop window fell below tol, or P2 found no exact improvement
    # (a stationary point within the solver's accuracy)
    assert a1.converged and (a1.status == "optimal" or "no exact improvement" in a1.status), a1.status
    ee = np.array([h.ee_bit_per_J for h in a1.history])
    assert len(ee) >= 3
    assert np.all(np.diff(ee) >= -1e-9 * ee[:-1])  # never accepts a worse iterate
    assert ee[-1] > ee[0]  # and it does improve on the start
    # every convex lower bound is below the exact EE it was computed for
    # (a final rejected proposal has no bound: it records the kept iterate)
    solved = [i for i, h in enumerate(a1.history) if i > 0 and not h.status.startswith("rejected")]
    lower = np.array([a1.history[i].lower_bound for i in solved])
    assert np.all(lower <= ee[solved] * (1 + 1e-7))
    assert [r.iteration for r in plans["progress"]] == [h.iteration for h in a1.history]


def test_algorithm1_satisfies_every_constraint(plans, paper):
    m = evaluate(plans["algorithm1"])
    assert m.speed_violation_mps < 1e-6
    assert m.accel_violation_mps2 < 1e-6
    assert m.kinematics_residual < 1e-6
    assert m.icc_max_violation_bits <= 1e-6
    assert m.power_violation_W <= 1e-9
    assert np.allclose(plans["algorithm1"].q_m[0], paper.start_m, atol=1e-6)
    # MODEL.md item 11: below the geometry's bound (about 9.9 kbit/J), far below the paper's 74.55
    assert 0 < m.ee_bit_per_J <= ee_upper_bound(paper).ee_max_bit_per_J


def test_algorithm1_beats_the_baselines(plans, paper):
    ee1 = evaluate(plans["algorithm1"]).ee_bit_per_J
    nr = plans["non_robust"]
    assert nr.scenario == paper  # judged under the TRUE worst case
    assert ee1 >= evaluate(nr).ee_bit_per_J
    assert ee1 >= evaluate(plans["zeng_ee"]).ee_bit_per_J
    assert ee1 >= evaluate(plans["algorithm2"]).ee_bit_per_J


def test_algorithm2_maximises_secrecy(plans):
    a2 = plans["algorithm2"]
    assert a2.algorithm == "algorithm2" and a2.converged
    assert evaluate(a2).secrecy_bits >= evaluate(plans["algorithm1"]).secrecy_bits
    sec = np.array([h.secrecy_bits for h in a2.history])
    assert np.all(np.diff(sec) >= -1e-9 * sec[:-1])


def test_baselines_are_named_and_feasible(plans, paper):
    for name in ("non_robust", "zeng_ee"):
        plan = plans[name]
        assert plan.algorithm == name and plan.history
        m = evaluate(plan)
        assert m.flight_violation < 1e-6
        assert m.power_violation_W <= 1e-9 and m.icc_max_violation_bits <= 1e-6
    z = plans["zeng_ee"]
    assert np.allclose(z.p_u_W[1:], paper.uav_avg_W) and np.allclose(z.p_b_W[:-1], paper.bs_avg_W)


def test_saved_plan_is_a_valid_start(plans, paper, tmp_path):
    # Starting from a saved converged plan, Algorithm 1 stops at once without losing EE.
    path = tmp_path / "a1.json"
    plans["algorithm1"].save(path)
    again = algorithm1(paper, Trajectory.load(path), max_iterations=3)
    assert evaluate(again).ee_bit_per_J >= evaluate(plans["algorithm1"]).ee_bit_per_J * (1 - 1e-9)


def test_open_mission_holds_the_launch_velocity():
    # A non-periodic mission: the kinetic term m (|v_end|^2 - |v_1|^2) / 2 counts, and the launch
    # velocity is the start's (else a fast launch would be an energy source and E could go < 0).
    s = load_scenario("paper").with_changes(periodic=False, slots=60)
    plan = algorithm1(s, max_iterations=15)
    m = evaluate(plan)
    first = plan.history[0]
    assert m.energy_J > 0 and m.ee_bit_per_J > first.ee_bit_per_J
    assert m.flight_violation < 1e-6
    from planner.initial import initial_trajectory

    np.testing.assert_allclose(plan.v_mps[0], initial_trajectory(s).v_mps[0], atol=1e-6)


def test_open_mission_ends_within_the_speed_limits():
    # With v_min = 10 m/s the kinetic term pulls the end speed down (unconstrained, the plan ended
    # at 3.8 m/s and the evaluator did not notice); planned and judged, it ends at >= v_min.
    s = load_scenario("paper").with_changes(periodic=False, slots=60, v_min_mps=10.0)
    plan = algorithm1(s, max_iterations=15)
    v_end = plan.v_mps[-1] + s.dt_s * plan.a_mps2[-1]
    speed = float(np.hypot(v_end[0], v_end[1]))
    assert s.v_min_mps - 1e-5 <= speed <= s.v_max_mps + 1e-5
    m = evaluate(plan)
    assert m.speed_violation_mps < 1e-5 and m.flight_violation < 1e-5
    assert m.ee_bit_per_J > plan.history[0].ee_bit_per_J


def _two_steps(paper):
    """The iterate one P2 step on from the start, and that step (consistent with the kinematics)."""
    from planner.algorithms import _steps
    from planner.initial import initial_trajectory

    start = initial_trajectory(paper)
    one = algorithm1(paper, start, max_iterations=1)
    return one, _steps(start, one)


def test_extrapolated_point_follows_a_shrinking_aligned_step(paper):
    # The point ahead is x_k + beta d_k with beta a share of the geometric series' remaining sum,
    # and it obeys the linear kinematics (so P2 can be linearised there); misaligned or growing
    # steps, or no previous step, give no point ahead.
    from planner.algorithms import EXTRAPOLATE_MAX, EXTRAPOLATE_SHARE, _extrapolated

    cur, step = _two_steps(paper)
    longer = tuple(d / 0.8 for d in step)  # the previous step, 1.25 x as long, same direction
    ahead, beta = _extrapolated(cur, step, longer)
    assert beta == pytest.approx(min(EXTRAPOLATE_SHARE * 0.8 / 0.2, EXTRAPOLATE_MAX))
    np.testing.assert_allclose(ahead.q_m, cur.q_m + beta * step[0])
    np.testing.assert_allclose(ahead.a_mps2, cur.a_mps2 + beta * step[2])
    assert evaluate(ahead).kinematics_residual < 1e-9 and evaluate(cur).kinematics_residual < 1e-9
    assert np.allclose(ahead.q_m[0], paper.start_m)  # the start is held by both steps
    assert _extrapolated(cur, step, None) is None
    assert _extrapolated(cur, step, tuple(d * 0.8 for d in step)) is None  # growing steps
    assert _extrapolated(cur, step, tuple(-d / 0.8 for d in step)) is None  # reversing steps
    turned = (np.stack([-step[0][:, 1], step[0][:, 0]], axis=1) / 0.8, np.stack([-step[1][:, 1], step[1][:, 0]], axis=1) / 0.8,
              step[2])
    assert _extrapolated(cur, step, turned) is None  # a step at right angles to the last one


def test_extrapolation_needs_less_solver_work_for_no_less_ee(monkeypatch):
    # The fast path's extrapolated linearisation points against the same path without them on
    # `paper` at N = 100: no lower exact EE (1e-6), fewer Clarabel interior-point iterations in all
    # (solver work, not wall time), and the accepted extrapolated iterates say so in their status.
    import planner.algorithms as algorithms
    from planner.solver import clarabel_iterations

    s = load_scenario("paper").with_changes(slots=100)
    runs = {}
    for name, cos in (("plain", 1.0), ("extrapolated", algorithms.EXTRAPOLATE_COS)):
        monkeypatch.setattr(algorithms, "EXTRAPOLATE_COS", cos)  # cosine 1.0: never aligned enough
        before = clarabel_iterations()
        plan = algorithm1(s, fast=True)
        runs[name] = (plan, clarabel_iterations() - before)
    (plain, plain_work), (fast, fast_work) = runs["plain"], runs["extrapolated"]
    assert not any("extrapolated" in h.status for h in plain.history)
    assert sum("extrapolated" in h.status for h in fast.history) >= 2
    assert evaluate(fast).ee_bit_per_J >= evaluate(plain).ee_bit_per_J * (1 - 1e-6)
    assert fast_work < plain_work
    m = evaluate(fast)
    assert m.flight_violation < 1e-6 and m.power_violation_W <= 1e-9 and m.icc_max_violation_bits <= 1e-6
