"""The fast path (planner.solver.ConicForm) solves the same P1 and P2 as the reference path.

The reference path compiles each problem through cvxpy at every solve; the fast path compiles
its conic form once and per solve only computes the numbers (issue 13). Both hand the same
problem to Clarabel with the same settings (the tests pass the reference attempts to both), so
they must agree to the solver's tolerance: Clarabel stops at a relative gap of 1e-8 (1e-7 for
P1's first attempt), and an optimum that flat moves the iterate more than the value, hence
1e-6 relative on the optimum and on the iterates (relative to their largest entry). Cases: the
paper's energy model, the flight-aware one (eta = 0: MODEL.md "Planning without free braking"),
a steady wind ("Steady wind"), the LMI form, and an open mission (a quadratic objective: the
kinetic term).
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.evaluate import evaluate
from planner.initial import initial_trajectory
from planner.power_step import P1_ATTEMPTS, PowerStepProblem
from planner.scenario import load_scenario
from planner.solver import CLARABEL_ATTEMPTS, ConicForm
from planner.trajectory_step import TrajectoryStepProblem

REL = 1e-6

CASES = {
    "paper": {},
    "flight_aware": {"recovery_efficiency": 0.0},
    "wind": {"wind_en_mps": (4.0, -2.0)},
}


def _scenario(**changes):
    """The paper preset at N = 40 slots over 48 s (dt = 1.2 s, as tests/test_energy_models.py)."""
    return load_scenario("paper").with_changes(name="paper-conic", slots=40, horizon_s=48.0, **changes)


def _close(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference relative to the largest entry."""
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))


def _start(s):
    """The default start with the reference P1's powers, and the Dinkelbach ratio there."""
    traj = initial_trajectory(s)
    p1 = PowerStepProblem(s)
    p1.reuse = False
    sol = p1.solve(traj.q_m, fast=False)
    traj = traj.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)
    m = evaluate(traj)
    return traj, m.secrecy_bits / (s.bandwidth_Hz * s.dt_s) / m.energy_J


@pytest.mark.parametrize("case", list(CASES))
def test_power_step_fast_equals_reference(case):
    s = _scenario(**CASES[case])
    traj = initial_trajectory(s)
    prob = PowerStepProblem(s)
    prob.reuse = False  # the reference compiles afresh (the DPP compile would cost seconds here)
    ref = prob.solve(traj.q_m, fast=False)
    ref_zeta = np.asarray(prob.zeta.value).copy()
    # the same attempts on both paths (the fast path's own P1 attempts start elsewhere)
    fast_status = _solve_fast(prob, P1_ATTEMPTS[0])
    assert ref.status in ("optimal", "optimal_inaccurate") and fast_status in ("optimal", "optimal_inaccurate")
    assert prob.secrecy.value == pytest.approx(ref.solver_objective, rel=REL)
    assert _close(np.asarray(prob.zeta.value), ref_zeta) < 1e-5  # P1's optimum is flat in zeta (see docstring)


def _solve_fast(prob, opts) -> str:
    """One Clarabel solve of ``prob.problem`` through its ConicForm (the numbers already set)."""
    prob.conic_form().solve(opts)
    return str(prob.problem.status)


@pytest.mark.parametrize("case,form", [(c, "cone") for c in CASES] + [("paper", "lmi")])
def test_trajectory_step_fast_equals_reference(case, form):
    s = _scenario(**CASES[case])
    traj, lam = _start(s)
    prob = TrajectoryStepProblem(s, robust_form=form)
    prob.reuse = False
    args = (traj.q_m, traj.v_mps, traj.p_b_W, traj.p_u_W, lam)
    ref = prob.solve(*args, a_mps2=traj.a_mps2, attempts=CLARABEL_ATTEMPTS, fast=False)
    fast = prob.solve(*args, a_mps2=traj.a_mps2, attempts=CLARABEL_ATTEMPTS, fast=True)
    assert ref.status == "optimal" and fast.status == "optimal"
    assert fast.objective == pytest.approx(ref.objective, rel=REL)
    assert fast.energy_ub_J == pytest.approx(ref.energy_ub_J, rel=REL)
    for name in ("q_m", "v_mps", "a_mps2"):
        assert _close(getattr(fast, name), getattr(ref, name)) < REL * 10, name


def test_open_mission_fast_equals_reference():
    # Non-periodic: the kinetic term m |v_end|^2 / 2 makes P2's objective quadratic (Clarabel's P).
    s = _scenario(periodic=False, v_min_mps=15.0)
    traj, lam = _start(s)
    prob = TrajectoryStepProblem(s)
    prob.reuse = False
    end = traj.v_mps[-1] + s.dt_s * traj.a_mps2[-1]
    args = (traj.q_m, traj.v_mps, traj.p_b_W, traj.p_u_W, lam)
    ref = prob.solve(*args, end_mps=end, fast=False)
    fast = prob.solve(*args, end_mps=end, fast=True, attempts=CLARABEL_ATTEMPTS)
    assert prob.conic_form().quadratic
    assert ref.status == "optimal" and fast.status == "optimal"
    assert fast.objective == pytest.approx(ref.objective, rel=REL)
    assert _close(fast.q_m, ref.q_m) < REL * 10


def test_conic_form_refuses_a_problem_that_is_not_dpp():
    import cvxpy as cp

    x, p = cp.Variable(), cp.Parameter()
    with pytest.raises(ValueError, match="not DPP"):
        ConicForm(cp.Problem(cp.Minimize(p * p * x), [x >= 0]))


def test_plan_cache_keys_say_which_path_planned():
    # planner.plan_cache keys by the function with its options and by the planner's code (every
    # planner/*.py, solver.py's DEFAULT_FAST included): a plan of either path is never served for the other.
    from functools import partial

    from planner.algorithms import algorithm1
    from planner.plan_cache import plan_key

    s = _scenario()
    reference, fast = plan_key("algorithm1", partial(algorithm1, fast=False), s), plan_key("algorithm1", partial(algorithm1, fast=True), s)
    assert reference != fast
    assert plan_key("algorithm1", algorithm1, s) != reference  # the default (fast) is not the reference's entry


def test_conic_form_skips_an_attempt_that_fails_more_often_than_not():
    # solve_clarabel on a conic form: an attempt whose settings failed there more often than they
    # ended "optimal" is skipped from then on, but the last attempt always runs. Two interior-point
    # iterations cannot reach Clarabel's tolerances: that attempt fails every time it is tried.
    s = _scenario()
    traj, lam = _start(s)
    prob = TrajectoryStepProblem(s)
    args = (traj.q_m, traj.v_mps, traj.p_b_W, traj.p_u_W, lam)
    starved = {**CLARABEL_ATTEMPTS[0], "max_iter": 2}
    first = prob.solve(*args, attempts=(starved, CLARABEL_ATTEMPTS[0]), fast=True)
    assert first.status == "optimal" and first.attempts == 2  # tried, failed, then the default
    again = prob.solve(*args, attempts=(starved, CLARABEL_ATTEMPTS[0]), fast=True)
    assert again.status == "optimal" and again.attempts == 1  # skipped
    assert again.objective == pytest.approx(first.objective, rel=REL)
    alone = prob.solve(*args, attempts=(starved,), fast=True)
    assert alone.attempts == 1 and alone.status != "optimal"  # the last attempt is never skipped
    # the reference path (no conic form) keeps trying every attempt
    ref = prob.solve(*args, attempts=(starved, CLARABEL_ATTEMPTS[0]), fast=False)
    assert ref.status == "optimal" and ref.attempts == 2
