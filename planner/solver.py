"""The solver plumbing of the planner's convex steps: Clarabel through cvxpy, retried with other
tolerances (MODEL.md "Numerics"), the DPP re-use decision, and the running total of the time
spent inside Clarabel (what bench/plan.py reports as the share inside the solver).

P1 (planner.power_step), P2 (planner.trajectory_step) and the start's projection
(planner.initial) solve through :func:`solve_clarabel`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import cvxpy as cp

__all__ = ["CLARABEL_ATTEMPTS", "DPP_REUSE_MAX_SLOTS", "SolveOutcome", "clarabel_seconds", "solve_clarabel"]

#: Clarabel's defaults for the settings the attempts change. Every attempt sets all of them, and
#: every solve builds a fresh Clarabel solver (cvxpy ``warm_start=False``): with cvxpy's default
#: it updates the cached solver object in place, inheriting the previous attempt's settings, and
#: measured (bench/plan.py) re-solves at N >= 400 then ended "almost solved" and needed three
#: attempts where a fresh solver ends "optimal" in one (P2 at N = 1600: 6.3 s -> 2.1 s).
_CLARABEL_DEFAULTS = {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8, "max_iter": 200,
                      "static_regularization_constant": 1e-8}

#: Clarabel settings tried in turn until one ends "optimal" (cvxpy keyword names).
CLARABEL_ATTEMPTS: tuple[dict[str, float], ...] = (
    dict(_CLARABEL_DEFAULTS),
    {**_CLARABEL_DEFAULTS, "tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 400},
    {**_CLARABEL_DEFAULTS, "tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7, "max_iter": 400,
     "static_regularization_constant": 1e-7},
)


@dataclass(frozen=True)
class SolveOutcome:
    """What one (possibly retried) Clarabel solve ended with.

    ``status`` is cvxpy's status of the attempt kept ("optimal", "optimal_inaccurate", or a
    failure such as "solver_error"); ``solver_seconds`` is the time spent inside Clarabel over
    every attempt (cvxpy's ``solver_stats.solve_time``), ``wall_seconds`` the whole call's time
    (cvxpy's parameter substitution and result unpacking included), ``attempts`` how many solves.
    """

    status: str
    solver_seconds: float
    wall_seconds: float
    attempts: int

    @property
    def usable(self) -> bool:
        return self.status in ("optimal", "optimal_inaccurate")


#: cvxpy's DPP re-use (compile once, then only substitute parameters) pays at small N, but its
#: first compile grows like N^2.3 in time and memory (measured by bench/plan.py: P2 at N = 400 took
#: 51 s and 9.5 GB to compile once, against about 0.2 s per solve without re-use). Above this many
#: slots every solve is compiled afresh (``ignore_dpp=True``: linear in N).
DPP_REUSE_MAX_SLOTS = 100


def solve_clarabel(problem: cp.Problem, attempts: tuple[dict[str, float], ...] = CLARABEL_ATTEMPTS,
                   reuse: bool = True, accept_inaccurate: bool = False) -> SolveOutcome:
    """Solve ``problem`` with Clarabel, retrying with other tolerances until "optimal".

    Clarabel sometimes ends "almost solved" (cvxpy: "optimal_inaccurate") or with insufficient
    progress (cvxpy raises SolverError); MODEL.md "Numerics": retry with other tolerances. The
    first "optimal" attempt wins; otherwise the last usable ("optimal_inaccurate") attempt is
    re-solved and kept, and if none is usable the status says what failed. The caller decides
    whether to accept the point (planner.algorithms judges it by the exact evaluator).
    ``reuse=False`` compiles the problem afresh (cvxpy ``ignore_dpp``; see DPP_REUSE_MAX_SLOTS).
    ``accept_inaccurate=True`` stops at the first usable attempt ("optimal_inaccurate" included),
    for callers that repair and judge the point exactly themselves (P1).
    Clarabel's time is also added to :func:`clarabel_seconds`'s running total.
    """
    t0 = time.perf_counter()
    solver_s = 0.0
    best: dict[str, float] | None = None
    status = "not_solved"
    n = 0
    for opts in attempts:
        n += 1
        status, seconds = _solve_once(problem, opts, reuse)
        solver_s += seconds
        if status == "optimal" or (accept_inaccurate and status == "optimal_inaccurate"):
            _CLARABEL_SECONDS[0] += solver_s
            return SolveOutcome(status, solver_s, time.perf_counter() - t0, n)
        if status == "optimal_inaccurate":
            best = opts
    if best is not None and best is not attempts[-1]:
        n += 1
        status, seconds = _solve_once(problem, best, reuse)
        solver_s += seconds
    _CLARABEL_SECONDS[0] += solver_s
    return SolveOutcome(status, solver_s, time.perf_counter() - t0, n)


def _solve_once(problem: cp.Problem, opts: dict[str, float], reuse: bool) -> tuple[str, float]:
    """One Clarabel solve with settings ``opts``: (cvxpy status or "solver_error: ...", Clarabel's seconds)."""
    try:
        with warnings.catch_warnings():  # "solution may be inaccurate": handled by the caller
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.CLARABEL, ignore_dpp=not reuse, warm_start=False, **opts)
        status = str(problem.status)
    except cp.error.SolverError as exc:  # e.g. Clarabel's InsufficientProgress without a point
        status = f"solver_error: {str(exc).splitlines()[0][:80]}"
    stats = problem.solver_stats
    seconds = float(stats.solve_time) if stats is not None and stats.solve_time is not None else 0.0
    return status, seconds


_CLARABEL_SECONDS = [0.0]


def clarabel_seconds() -> float:
    """Running total of the time spent inside Clarabel by :func:`solve_clarabel` in this process [s]."""
    return _CLARABEL_SECONDS[0]
