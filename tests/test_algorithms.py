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
