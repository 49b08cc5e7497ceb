"""Algorithm 1 (robust energy efficiency), Algorithm 2 (robust secrecy) and the SCA baselines.

Algorithm 1 (MODEL.md "Subproblems", items 6 and 9): from a feasible start, alternate

    P1  powers for the fixed trajectory (planner.power_step, exact and convex), and
    P2  trajectory (q, v, a jointly) for the fixed powers (planner.trajectory_step), with one
        Dinkelbach step per SCA iteration: lambda_k = S_k / E_k, the exact worst-case secrecy
        and exact energy of the current iterate (planner.evaluate), in the units of P2's
        objective (bit/s/Hz summed over slots, per J),

until the exact energy efficiency has gained less than ``tol`` (relative) over the last
``stop_window`` accepted iterations, or ``max_iterations`` is reached. (One iteration's change is
not enough: SCA's gains are uneven, and on the paper preset a single change below 1e-4 was
followed by gains that added 0.3 % more; a window of 3 waits them out at the cost of a few
iterations. ``stop_window = 1`` is the plain rule.) Every bound in P2 is tight at the current iterate and P1 is exact, so the exact EE
cannot fall except by solver inaccuracy (or the gap between the planner's energy bound and the
exact energy); an iterate that lowers the exact EE (as judged by planner.evaluate) is never
accepted: P2 is re-solved with tighter Clarabel tolerances, and if that does not help the
algorithm stops at the best iterate (a stationary point within the solver's accuracy: not the
global optimum, MODEL.md item 9). Every iterate is recorded (planner.trajectory.IterationRecord).

The fast path (``fast=True``, the default but for Algorithm 2) accelerates the SCA: where its
last two steps point the same way and shrink, the next P2 is linearised at a point ahead of the
iterate along the last step (EXTRAPOLATE_COS), the candidate is judged exactly as any other, and
the usual step follows if it does not improve. Its tail otherwise creeps: the same step, a little
shorter, iteration after iteration.

Algorithm 2 is the same with ``lambda = 0`` (worst-case secrecy only; energy does not count).

Baselines:
  - ``non_robust``: Algorithm 1 planned with every uncertainty radius 0 (scenario.non_robust());
    the plan carries the TRUE scenario, so planner.evaluate judges it under the true worst case
    (MODEL.md item 10: what robust planning buys);
  - ``zeng_ee``: Zeng & Zhang 2017's energy-efficient trajectory for the user's rate alone:
    fixed powers ``p_u = P_u,avg`` (slots 2..N), ``p_b = P_b,avg`` (slots 1..N-1), no secrecy,
    no causality in the planning; judged (greedy forwarding, worst case) under the true scenario.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np

from .channel import spectral_efficiency, squared_distance_m2
from .circular import constant_powers
from .evaluate import PlanMetrics, evaluate, slot_rates
from .initial import initial_trajectory
from .power_step import solve_power_step
from .solver import CLARABEL_ATTEMPTS, DEFAULT_FAST, fast_attempts
from .scenario import Scenario
from .trajectory import IterationRecord, Trajectory
from .trajectory_step import RobustForm, TrajectoryStepProblem, trajectory_step_problem
from .errors import InputError

__all__ = ["algorithm1", "algorithm2", "non_robust", "zeng_ee", "DEFAULT_MAX_ITERATIONS", "DEFAULT_STOP_WINDOW",
           "FEASIBILITY_TOL"]

DEFAULT_MAX_ITERATIONS = 100
#: Accepted iterations over which the relative gain must stay below ``tol`` to stop (module docstring).
DEFAULT_STOP_WINDOW = 3
#: An iterate whose kinematics residual or speed/acceleration violation exceeds this [m, m/s,
#: m/s^2] is rejected (Clarabel's feasibility tolerance in 100 m units is far below it).
FEASIBILITY_TOL = 1e-5
#: The fast path's tolerance schedule: while the last accepted iteration gained more than
#: LOOSE_GAIN (relative), P2 is first solved to Clarabel gaps of LOOSE_GAP (looser early, the
#: usual 1e-8 at the end); a candidate it rejects is re-solved with the usual attempts.
LOOSE_GAIN: float | None = 1e-3
LOOSE_GAP = {"tol_gap_abs": 1e-6, "tol_gap_rel": 1e-6}
#: The fast path's extrapolation (an accelerated SCA). In its tail the SCA creeps: on `paper`
#: (N = 200) successive accepted steps of (q, v) had cosines of 0.95-0.999 and length ratios
#: r = 0.8-0.99, a geometric series whose sum lies far ahead of the iterate. After two standard
#: steps d_{k-1}, d_k (x_k = x_{k-1} + d_k) with cosine above EXTRAPOLATE_COS and r < 1, the next
#: P2 is linearised at the point ahead y = x_k + beta d_k (q, v and a alike, so y obeys the
#: linear kinematics), beta = min(EXTRAPOLATE_SHARE r / (1 - r), EXTRAPOLATE_MAX): a share of
#: the series' remaining sum. Every bound in P2 is a global bound, valid at any linearisation
#: point (tangents of convex functions, Zeng's slack by Cauchy-Schwarz), so the step from y is
#: a feasible trajectory whose exact EE is at least its surrogate's; it is judged exactly like
#: any candidate, and if it does not improve on x_k (P2's bounds are tight at y, not at x_k) the
#: usual step at x_k follows in the same iteration. Measured by bench/plan.py, see DEFAULT_FAST.
#: Aligned steps that grow (r >= 1; the flight-aware `aerosonde` plan, creeping along v_min) are
#: not extrapolated: beta = 1 or 2 there cut that plan's time by up to 34 % but cost `paper`
#: with eta = 0 35-70 % more (more iterations to a higher EE: the stop rule's trade, not a gain).
EXTRAPOLATE_COS = 0.9
EXTRAPOLATE_SHARE = 0.5
EXTRAPOLATE_MAX = 16.0
#: Relative slack when comparing exact objectives (below Clarabel's accuracy).
_ACCEPT_SLACK = 1e-9

Progress = Callable[[IterationRecord], None]
Objective = Literal["ee", "secrecy", "user_ee"]


@dataclass(frozen=True)
class _Judged:
    """An iterate with its exact metrics and the value the algorithm maximises."""

    traj: Trajectory
    metrics: PlanMetrics
    value: float  # EE [bit/J] ("ee", "user_ee") or secrecy [bit] ("secrecy")
    slot_sum: float  # the P2 objective's numerator at this iterate [bit/s/Hz summed over slots]


def _user_rate_sum(s: Scenario, traj: Trajectory) -> float:
    """``sum_n R_u[n]`` at the plan's powers [bit/s/Hz summed over slots] (zeng_ee's numerator)."""
    return float(spectral_efficiency(traj.p_u_W, squared_distance_m2(traj.q_m, s.user_m, s.altitude_m), s.gamma_m2_per_W).sum())


def _judge(traj: Trajectory, objective: Objective) -> _Judged:
    s = traj.scenario
    m = evaluate(traj)
    if objective == "user_ee":
        total = _user_rate_sum(s, traj)
        return _Judged(traj, m, s.bandwidth_Hz * s.dt_s * total / m.energy_J, total)
    total = m.secrecy_bits / (s.bandwidth_Hz * s.dt_s)
    return _Judged(traj, m, m.ee_bit_per_J if objective == "ee" else m.secrecy_bits, total)


def _feasible(m: PlanMetrics) -> bool:
    return m.flight_violation <= FEASIBILITY_TOL


def _with_powers(traj: Trajectory, fixed: tuple[np.ndarray, np.ndarray] | None, fast: bool = DEFAULT_FAST) -> Trajectory:
    """The trajectory with P1's powers (or the fixed ones) and their greedy forwarding."""
    s = traj.scenario
    if fixed is None:
        sol = solve_power_step(s, traj.q_m, fast=fast)
        return traj.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)
    p_b, p_u = fixed
    return traj.replace(p_b_W=p_b, p_u_W=p_u, zeta=slot_rates(s, traj.q_m, p_b, p_u).zeta)


def _propose(problem: TrajectoryStepProblem, cur: Trajectory, lam: float, attempts: tuple[dict[str, float], ...],
             objective: Objective, fixed_powers: tuple[np.ndarray, np.ndarray] | None, fast: bool = DEFAULT_FAST,
             at: Trajectory | None = None) -> tuple[_Judged | None, float, str]:
    """One P2 solve with ``cur``'s powers, linearised at ``at`` (default ``cur``'s kinematics), then
    P1: (judged candidate or None, surrogate EE lower bound, status)."""
    at = cur if at is None else at
    end = at.v_mps[-1] + cur.scenario.dt_s * at.a_mps2[-1]  # used by non-periodic missions only
    step = problem.solve(at.q_m, at.v_mps, cur.p_b_W, cur.p_u_W, lam, attempts=attempts, end_mps=end, a_mps2=at.a_mps2,
                         fast=fast)
    if step.status not in ("optimal", "optimal_inaccurate"):
        return None, math.nan, step.status
    s = cur.scenario
    moved = cur.replace(q_m=step.q_m, v_mps=step.v_mps, a_mps2=step.a_mps2)
    lower = s.bandwidth_Hz * s.dt_s * step.secrecy_lb / step.energy_ub_J
    return _judge(_with_powers(moved, fixed_powers, fast), objective), lower, step.status


def _steps(before: Trajectory, after: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The step ``after - before`` in (q [m], v [m/s], a [m/s^2])."""
    return after.q_m - before.q_m, after.v_mps - before.v_mps, after.a_mps2 - before.a_mps2


def _extrapolated(cur: Trajectory, step: tuple[np.ndarray, ...], previous: tuple[np.ndarray, ...] | None
                  ) -> tuple[Trajectory, float] | None:
    """The point ahead of ``cur`` at which the next P2 is linearised, and its beta, or None.

    ``step`` is the standard step that reached ``cur``, ``previous`` the standard step before it
    (each ``(dq [m], dv [m/s], da [m/s^2])``); the rule is EXTRAPOLATE_COS's: their directions and
    lengths are compared in (q, v), and the point ahead is ``cur + beta step``, q, v and a alike."""
    if previous is None:
        return None
    d1, d0 = (np.concatenate([step[0].ravel(), step[1].ravel()]), np.concatenate([previous[0].ravel(), previous[1].ravel()]))
    n1, n0 = float(np.linalg.norm(d1)), float(np.linalg.norm(d0))
    if not (n1 > 0 and n0 > 0 and n1 < n0) or float(d1 @ d0) <= EXTRAPOLATE_COS * n1 * n0:
        return None
    r = n1 / n0
    beta = min(EXTRAPOLATE_SHARE * r / (1.0 - r), EXTRAPOLATE_MAX)
    dq, dv, da = step
    return cur.replace(q_m=cur.q_m + beta * dq, v_mps=cur.v_mps + beta * dv, a_mps2=cur.a_mps2 + beta * da), beta


def _sca(scenario: Scenario, start: Trajectory, *, name: str, objective: Objective, tol: float, max_iterations: int,
         robust_form: RobustForm, progress: Progress | None, fixed_powers: tuple[np.ndarray, np.ndarray] | None = None,
         t_start: float | None = None, stop_window: int = DEFAULT_STOP_WINDOW, fast: bool = DEFAULT_FAST) -> Trajectory:
    """The shared SCA loop of every algorithm here (see the module docstring).

    ``t_start``: ``time.perf_counter()`` when the caller began (so that the plan's ``seconds``
    include building the start trajectory). History ``seconds`` are per iteration; iteration 0
    (the start with P1's powers) includes building the start. ``fast``: P1 and P2 through their
    compiled conic forms (planner.solver.ConicForm), P2's tolerance schedule (LOOSE_GAIN) and the
    extrapolated linearisation points (EXTRAPOLATE_COS; such an iterate's status says
    "extrapolated"), or, if False, cvxpy's compile per solve at the iterate (the reference path).
    """
    if not tol > 0:
        raise InputError(f"{name}: tol = {tol!r}, expected > 0 (a relative change of the objective)")
    if max_iterations < 1:
        raise InputError(f"{name}: max_iterations = {max_iterations!r}, expected >= 1")
    if stop_window < 1:
        raise InputError(f"{name}: stop_window = {stop_window!r}, expected >= 1")
    s = scenario
    t_start = time.perf_counter() if t_start is None else t_start
    mode = "user_rate" if objective == "user_ee" else "secrecy"
    problem: TrajectoryStepProblem = trajectory_step_problem(s, mode, robust_form)

    def record(k: int, j: _Judged, lower: float, seconds: float, status: str) -> IterationRecord:
        rec = IterationRecord(
            iteration=k, ee_bit_per_J=j.metrics.ee_bit_per_J if objective != "user_ee" else j.value,
            lower_bound=lower, seconds=seconds, secrecy_bits=j.metrics.secrecy_bits,
            energy_J=j.metrics.energy_J, energy_bound_J=j.metrics.energy_bound_J, status=status,
        )
        if progress is not None:
            progress(rec)
        return rec

    # P2's attempts per iteration; the fast path first tries without iterative refinement, and
    # on a rejected candidate with the reference path's settings before the tighter ones.
    tight = (fast_attempts(CLARABEL_ATTEMPTS), CLARABEL_ATTEMPTS, CLARABEL_ATTEMPTS[1:2]) if fast \
        else (CLARABEL_ATTEMPTS, CLARABEL_ATTEMPTS[1:2])
    loose = ((dict(tight[0][0], **LOOSE_GAP),) + tight[0], *tight[1:])
    best = _judge(_with_powers(start.replace(algorithm=name, scenario=s), fixed_powers, fast), objective)
    history = [record(0, best, math.nan, time.perf_counter() - t_start, "initial")]
    accepted = [best.value]  # the objective of every accepted iterate, for the stop rule
    converged, status = False, f"max_iterations ({max_iterations}) reached"

    def improves(got: _Judged | None) -> bool:
        return got is not None and _feasible(got.metrics) and got.value >= best.value * (1 - _ACCEPT_SLACK)

    ahead: tuple[Trajectory, float] | None = None  # the next P2's extrapolated linearisation point
    last_step: tuple[np.ndarray, ...] | None = None  # the last standard step (q, v, a)
    for k in range(1, max_iterations + 1):
        t_it = time.perf_counter()
        lam = best.slot_sum / best.metrics.energy_J if objective in ("ee", "user_ee") else 0.0
        cand, lower, step_status = None, math.nan, "not solved"
        gain = (accepted[-1] - accepted[-2]) / max(abs(accepted[-2]), 1e-300) if len(accepted) > 1 else math.inf
        schedule = loose if fast and LOOSE_GAIN is not None and gain > LOOSE_GAIN else tight
        if ahead is not None:
            got, lower, step_status = _propose(problem, best.traj, lam, schedule[0], objective, fixed_powers, fast, at=ahead[0])
            if improves(got):
                cand, step_status = got, f"{step_status}, extrapolated (beta {ahead[1]:.2f})"
            ahead = None
        if cand is None:
            for attempts in schedule:  # then once more, tighter
                got, lower, step_status = _propose(problem, best.traj, lam, attempts, objective, fixed_powers, fast)
                if improves(got):
                    cand = got
                    break
            if cand is None:
                usable = step_status in ("optimal", "optimal_inaccurate")
                why = "no exact improvement" if usable else step_status
                status = f"stopped at iteration {k}: {why}; kept the best iterate"
                converged = usable  # a stationary point within the solver's accuracy
                history.append(record(k, best, math.nan, time.perf_counter() - t_it, f"rejected: {why}"))
                break
            if fast:
                step = _steps(best.traj, cand.traj)
                ahead, last_step = _extrapolated(cand.traj, step, last_step), step
        best = cand
        accepted.append(best.value)
        history.append(record(k, best, lower, time.perf_counter() - t_it, step_status))
        ref = accepted[max(len(accepted) - 1 - stop_window, 0)]
        change = abs(best.value - ref) / max(abs(ref), 1e-300)
        if len(accepted) > stop_window and change < tol:
            converged, status = True, "optimal"
            break
    return best.traj.replace(history=tuple(history), converged=converged, status=status,
                             seconds=time.perf_counter() - t_start)


def algorithm1(scenario: Scenario, initial: Trajectory | None = None, *, tol: float = 1e-4,
               max_iterations: int = DEFAULT_MAX_ITERATIONS, stop_window: int = DEFAULT_STOP_WINDOW, robust_form: RobustForm = "cone",
               progress: Progress | None = None, fast: bool = DEFAULT_FAST) -> Trajectory:
    """Algorithm 1: maximise the exact worst-case energy efficiency ``S / E`` [bit/J].

    ``initial``: a start trajectory (default planner.initial's loop); ``tol``, ``stop_window``:
    stop when the exact EE has gained less than ``tol`` (relative) over the last ``stop_window``
    accepted iterations; ``robust_form``: "cone" (default) or "lmi"
    (the paper's S-procedure LMIs; same optimum, slower); ``progress``: called with each
    IterationRecord; ``fast``: solve P1 and P2 through their compiled conic forms (default
    planner.solver.DEFAULT_FAST) or through cvxpy's compile per solve (the reference path,
    ``fast=False``). Returns a Trajectory named "algorithm1" with its history.
    """
    t0 = time.perf_counter()
    return _sca(scenario, initial_trajectory(scenario, initial), name="algorithm1", objective="ee", tol=tol,
                max_iterations=max_iterations, stop_window=stop_window, robust_form=robust_form, progress=progress, t_start=t0,
                fast=fast)


def algorithm2(scenario: Scenario, initial: Trajectory | None = None, *, tol: float = 1e-4,
               max_iterations: int = DEFAULT_MAX_ITERATIONS, stop_window: int = DEFAULT_STOP_WINDOW, robust_form: RobustForm = "cone",
               progress: Progress | None = None, fast: bool = False) -> Trajectory:
    """Algorithm 2: maximise the exact worst-case secrecy [bit] (energy does not count).

    ``fast`` as algorithm1's, but off by default: on `paper` (N = 200) the fast path without
    extrapolation ended at 1.4e-3 less secrecy than the reference path (47 iterations against 35;
    its variants ended between -3.8e-3 and +1.1e-3: the SCA's end point depends on the path at
    that level); with it, +3.1e-4 in 36 iterations and the same wall time (15.9 s both), and with
    the skipping of attempts that fail (planner.solver.solve_clarabel) -2.3e-3 in 51 iterations
    (22.7 s against 17.5 s): within that spread and no faster, so this algorithm keeps today's path
    unless asked (bench/plan.py measures Algorithm 1 only).
    """
    t0 = time.perf_counter()
    return _sca(scenario, initial_trajectory(scenario, initial), name="algorithm2", objective="secrecy", tol=tol,
                max_iterations=max_iterations, stop_window=stop_window, robust_form=robust_form, progress=progress, t_start=t0,
                fast=fast)


def non_robust(scenario: Scenario, initial: Trajectory | None = None, *, tol: float = 1e-4,
               max_iterations: int = DEFAULT_MAX_ITERATIONS, stop_window: int = DEFAULT_STOP_WINDOW, robust_form: RobustForm = "cone",
               progress: Progress | None = None, fast: bool = DEFAULT_FAST) -> Trajectory:
    """Algorithm 1 planned as if every adversary sat at its disk's centre (R_a = 0).

    The returned plan carries the TRUE ``scenario``: planner.evaluate judges it under the true
    worst case. Its history records the planner's own (non-robust) view.
    """
    t0 = time.perf_counter()
    nominal = scenario.non_robust()
    start = None if initial is None else initial.replace(scenario=nominal)
    plan = _sca(nominal, initial_trajectory(nominal, start), name="non_robust", objective="ee", tol=tol,
                max_iterations=max_iterations, stop_window=stop_window, robust_form=robust_form, progress=progress, t_start=t0,
                fast=fast)
    return plan.replace(scenario=scenario)


def zeng_ee(scenario: Scenario, initial: Trajectory | None = None, *, tol: float = 1e-4,
            max_iterations: int = DEFAULT_MAX_ITERATIONS, stop_window: int = DEFAULT_STOP_WINDOW, progress: Progress | None = None,
            fast: bool = DEFAULT_FAST) -> Trajectory:
    """Zeng & Zhang 2017's EE trajectory for the user's rate at fixed average powers.

    The planner maximises ``B dt sum R_u / E`` (no secrecy, no causality) with ``p_u = P_u,avg``
    and ``p_b = P_b,avg`` in every slot each node transmits; the default start loiters over the
    user. The plan is judged under the true worst case (greedy forwarding; planner.evaluate).
    Its history's ``ee_bit_per_J`` is the planner's user-rate EE.
    """
    t0 = time.perf_counter()
    start = initial_trajectory(scenario, initial, loiter_m=np.asarray(scenario.user_m, dtype=float))
    return _sca(scenario, start, name="zeng_ee", objective="user_ee", tol=tol, max_iterations=max_iterations, stop_window=stop_window,
                robust_form="cone", progress=progress, fixed_powers=constant_powers(scenario), t_start=t0, fast=fast)
