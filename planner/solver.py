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

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.constraints import PSD, SOC, ExpCone, NonNeg, PowCone3D, SvecPSD, Zero
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL, dims_to_solver_cones
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver
from cvxpy.reductions.solvers.solver import Solver

__all__ = ["CLARABEL_ATTEMPTS", "DEFAULT_FAST", "DPP_REUSE_MAX_SLOTS", "ConicForm", "NO_REFINEMENT", "SolveOutcome", "clarabel_iterations",
           "clarabel_seconds", "fast_attempts", "solve_clarabel"]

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


#: The fast path's first attempt: Clarabel's iterative refinement of each KKT solve off. The
#: interior-point iterations are as many (its termination checks the true residuals, so "optimal"
#: means the same tolerances) but each is cheaper: measured on P2 at the start of `paper`, 0.67 ->
#: 0.47 s at N = 200 and 2.6 -> 1.6 s at N = 800 (44 and 33 iterations both ways). If it does not
#: end "optimal" the reference attempts follow, and a problem where it fails more often than not
#: skips it from then on (P2 at N = 1600 ended "almost solved" at the start of `paper`: 3 s lost
#: before the 4 s attempt that works), as any other attempt (:func:`solve_clarabel`).
NO_REFINEMENT = {"iterative_refinement_enable": False}


def fast_attempts(attempts: tuple[dict[str, float], ...]) -> tuple[dict[str, float], ...]:
    """``attempts`` preceded by their first with :data:`NO_REFINEMENT` (the fast path's order)."""
    return ({**attempts[0], **NO_REFINEMENT}, *attempts)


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
#: slots every solve of the reference path is compiled afresh (``ignore_dpp=True``: linear in N).
#: Nearly all of that compile is cvxpy's last step, the re-ordering of the parameter tensor's rows
#: into the solver's cone layout (a sparse product over every (variable, parameter) column);
#: :class:`ConicForm` (the fast path) stops before it and re-orders the numbers instead.
DPP_REUSE_MAX_SLOTS = 100

#: Whether P1 and P2 (and so Algorithm 1, non_robust, zeng_ee and the geometric baselines' powers;
#: Algorithm 2 keeps the reference path, see its docstring) solve through their compiled
#: :class:`ConicForm` by default (the fast path) or compile through cvxpy at every solve (the
#: reference path, ``fast=False``, which planned tests/data/algorithm1_paper_small_reference.json
#: bit for bit). The fast path also selects P2's tolerance schedule and the extrapolated
#: linearisation points of the SCA (planner.algorithms.LOOSE_GAIN, EXTRAPOLATE_COS). Decision,
#: measured by ``python bench/plan.py`` (both paths side by side in one run, `paper`, a quiet
#: machine, four runs): Algorithm 1's wall time 0.43-0.47 x the reference's at N = 200 (4.6-4.9
#: against 9.7-11.3 s; 22 iterations, 7 of them extrapolated, against 21), 0.31-0.35 x at N = 800
#: (26.0-27.8 against 79.9-83.9 s; 21 against 37) and 0.25-0.27 x with eta = 0 (12.5-13.2 against
#: 49.4-50.5 s; 45 against 87), with 86-94 % of it inside Clarabel, and a higher exact EE: +2.4e-3,
#: +1.2e-3, +2.8e-3. On variants of `paper` at
#: N = 60-150 (wind, eta = 0.5, v_min = 15 m/s, an open mission, a longer horizon) and on
#: `zeng2017`: 0.12-0.62 x the wall time, EE -3.7e-5 (v_min = 15 m/s) to +5.3e-2 (the open
#: mission, both at the 100-iteration cap). Without the extrapolation the fast path's cheaper
#: steps (0.31-0.47 x per iteration) went on for more iterations to a higher EE: 0.53-0.80 x at
#: N = 200. non_robust: 0.47 x, +5.2e-4 (7.2 against 15.2 s); the geometric baselines' powers
#: (P1 only): circular +8e-7, out_and_back +5e-7.
DEFAULT_FAST = True


def solve_clarabel(problem: cp.Problem, attempts: tuple[dict[str, float], ...] = CLARABEL_ATTEMPTS,
                   reuse: bool = True, accept_inaccurate: bool = False, conic: ConicForm | None = None) -> SolveOutcome:
    """Solve ``problem`` with Clarabel, retrying with other tolerances until "optimal".

    Clarabel sometimes ends "almost solved" (cvxpy: "optimal_inaccurate") or with insufficient
    progress (cvxpy raises SolverError); MODEL.md "Numerics": retry with other tolerances. The
    first "optimal" attempt wins; otherwise the last usable ("optimal_inaccurate") attempt is
    re-solved and kept, and if none is usable the status says what failed. The caller decides
    whether to accept the point (planner.algorithms judges it by the exact evaluator).
    ``reuse=False`` compiles the problem afresh (cvxpy ``ignore_dpp``; see DPP_REUSE_MAX_SLOTS).
    ``accept_inaccurate=True`` stops at the first usable attempt ("optimal_inaccurate" included),
    for callers that repair and judge the point exactly themselves (P1).
    ``conic``: the problem's :class:`ConicForm` (the fast path: no cvxpy compile per solve;
    ``reuse`` is then not used). Either way the solution lands in ``problem``'s variables. On a
    conic form, an attempt (but the last) whose settings have failed there more often than they
    succeeded is skipped from then on (``ConicForm.skips``): measured on the flight-aware
    `aerosonde` plan of ``validate``, P2 took three attempts in a third of its iterations (no
    refinement and Clarabel's defaults both short of "optimal", 1e-10 tolerances "optimal"), 0.9-1.2 s
    where one attempt takes 0.3-0.4 s.
    Clarabel's time is also added to :func:`clarabel_seconds`'s running total.
    """
    t0 = time.perf_counter()
    solver_s = 0.0
    best: dict[str, float] | None = None
    status = "not_solved"
    n = 0
    for i, opts in enumerate(attempts):
        if conic is not None and i < len(attempts) - 1 and conic.skips(opts):
            continue
        n += 1
        status, seconds = _solve_once(problem, opts, reuse, conic)
        solver_s += seconds
        done = status == "optimal" or (accept_inaccurate and status == "optimal_inaccurate")
        if conic is not None:
            conic.count(opts, done)
        if done:
            _CLARABEL_SECONDS[0] += solver_s
            return SolveOutcome(status, solver_s, time.perf_counter() - t0, n)
        if status == "optimal_inaccurate":
            best = opts
    if best is not None and best is not attempts[-1]:
        n += 1
        status, seconds = _solve_once(problem, best, reuse, conic)
        solver_s += seconds
    _CLARABEL_SECONDS[0] += solver_s
    return SolveOutcome(status, solver_s, time.perf_counter() - t0, n)


def _solve_once(problem: cp.Problem, opts: dict[str, float], reuse: bool,
                conic: ConicForm | None = None) -> tuple[str, float]:
    """One Clarabel solve with settings ``opts``: (cvxpy status or "solver_error: ...", Clarabel's seconds)."""
    try:
        with warnings.catch_warnings():  # "solution may be inaccurate": handled by the caller
            warnings.simplefilter("ignore", UserWarning)
            if conic is not None:
                conic.solve(opts)
            else:
                problem.solve(solver=cp.CLARABEL, ignore_dpp=not reuse, warm_start=False, **opts)
        status = str(problem.status)
    except cp.error.SolverError as exc:  # e.g. Clarabel's InsufficientProgress without a point
        status = f"solver_error: {str(exc).splitlines()[0][:80]}"
    stats = problem.solver_stats
    seconds = float(stats.solve_time) if stats is not None and stats.solve_time is not None else 0.0
    if stats is not None and stats.num_iters is not None:
        _CLARABEL_ITERATIONS[0] += int(stats.num_iters)
    return status, seconds


_CLARABEL_SECONDS = [0.0]
_CLARABEL_ITERATIONS = [0]


def clarabel_seconds() -> float:
    """Running total of the time spent inside Clarabel by :func:`solve_clarabel` in this process [s]."""
    return _CLARABEL_SECONDS[0]


def clarabel_iterations() -> int:
    """Running total of Clarabel's interior-point iterations in :func:`solve_clarabel` in this
    process (a measure of solver work that the load of a shared machine does not disturb)."""
    return _CLARABEL_ITERATIONS[0]


class ConicForm:
    """A DPP cvxpy problem's conic form, compiled once; each :meth:`solve` only computes numbers.

    The fast path of P1 and P2 (issue 13). cvxpy's DPP compile turns ``problem`` into a
    parameter tensor ``T`` with ``[A | b] = T theta`` (``theta`` the parameters' values, the
    sparsity fixed by the problem's structure). Its expensive part is the last step, which
    re-orders ``T``'s rows into Clarabel's cone layout (each SOC's ``t`` next to its ``x``, each
    exponential cone's three rows together; ``R`` below) as a sparse product over every
    (variable, parameter) column of ``T``: most of the N^2.3 time and memory the reference path's
    DPP decision measured. Here the compile stops before that step, and every solve applies ``R``
    to the numbers instead:

        A_clarabel = -R A(theta),   b_clarabel = R b(theta),   q = c(theta),   P = triu(P(theta)),

    (Clarabel: ``A x + s = b``, ``s`` in the cones; cvxpy: ``A x + b`` in the cones), builds a
    fresh Clarabel solver with the attempt's settings (cvxpy ``warm_start=False``, as the
    reference path) and hands the result back through cvxpy's own inversion, so the solution
    lands in ``problem``'s variables, ``problem.value``, ``status`` and ``solver_stats``
    exactly as after ``problem.solve``. Explicit zeros are kept (``keep_zeros``): the pattern is
    the same every solve. Same problem, same solver: only the data path differs (the reference
    path folds the parameters in as constants, cvxpy ``ignore_dpp``, so its numbers are rounded
    in another order), and the optimum agrees with the reference path's to the solver's
    tolerance (tests/test_conic_step.py), not bit for bit.

    Measured (bench/plan.py, `paper`): 0.1 s and about 1 MB to build at N = 200, 1 s at N = 800,
    5 s and 0.1 GB at N = 1600, against the reference path's 0.1-0.4 s compile per solve (or the DPP
    re-use's 13 s and 1.8 GB once at N = 200); per solve, the numbers cost 3-7 ms at N = 200.
    Not used, and why: Clarabel's data update (``DefaultSolver.update``) would save only its
    setup (about 7 ms of a 0.3 s solve at N = 200), and an updated solver is what made cvxpy's
    ``warm_start`` end "almost solved" (see CLARABEL_ATTEMPTS); Clarabel 0.11 has no warm start
    (an interior-point method: no API to start from a point); its multithreaded factorisation
    (``direct_solve_method="faer"``, ``max_threads=2``) was slower than the default QDLDL here
    (P2 at the start, N = 200: 0.94 s against 0.63 s; N = 800: 3.0 s against 2.6-2.9 s), so both
    cores are used by planning independent plans at once (planner.parallel), as before.
    """

    def __init__(self, problem: cp.Problem) -> None:
        t0 = time.perf_counter()
        if not problem.is_dcp(dpp=True):
            raise ValueError("ConicForm: the problem is not DPP (its parameters must enter affinely)")
        self.problem = problem
        self.chain = problem._construct_chain(solver=cp.CLARABEL)
        prog = problem
        self._inverse: list = []
        with warnings.catch_warnings():  # "... don't support CPP backend ...": cvxpy picks SCIPY itself
            warnings.simplefilter("ignore", UserWarning)
            for reduction in self.chain.reductions[:-1]:  # all but Clarabel's own formatting
                prog, inverse = reduction.apply(prog)
                self._inverse.append(inverse)
        self.prog = prog
        self.quadratic = prog.P is not None
        self.restructure = _restructure_rows(prog)
        self.cones = dims_to_solver_cones(prog.cone_dims)
        cmap = prog.constr_map
        self._solver_inverse = {
            Solver.VAR_ID: prog.x.id, ConicSolver.DIMS: prog.cone_dims, Solver.EQ_CONSTR: cmap[Zero],
            Solver.NEQ_CONSTR: cmap[NonNeg] + cmap[SOC] + cmap.get(PSD, []) + cmap.get(SvecPSD, []) + cmap[ExpCone]
            + cmap[PowCone3D],
        }
        #: [failed, succeeded] counts of solve_clarabel's solves, per attempt's settings
        self.outcomes: dict[tuple, list[int]] = {}
        self.build_seconds = time.perf_counter() - t0

    def count(self, opts: dict[str, float], succeeded: bool) -> None:
        """Record how a solve with settings ``opts`` ended (for :meth:`skips`)."""
        self.outcomes.setdefault(tuple(sorted(opts.items())), [0, 0])[succeeded] += 1

    def skips(self, opts: dict[str, float]) -> bool:
        """Whether solves with settings ``opts`` have failed here more often than they succeeded."""
        failed, succeeded = self.outcomes.get(tuple(sorted(opts.items())), (0, 0))
        return failed > succeeded

    def data(self) -> tuple[sp.csc_matrix, np.ndarray, float, sp.csc_matrix, np.ndarray]:
        """Clarabel's ``(P, q, offset, A, b)`` at the parameters' current values."""
        if self.quadratic:
            p, c, d, a, b = self.prog.apply_parameters(quad_obj=True, keep_zeros=True)
            p = sp.triu(p, format="csc")
        else:
            c, d, a, b = self.prog.apply_parameters(keep_zeros=True)
            p = sp.csc_matrix((c.size, c.size))
        return p, c, float(d), -(self.restructure @ a).tocsc(), self.restructure @ b

    def solve(self, opts: dict[str, float]) -> None:
        """One Clarabel solve with settings ``opts`` (Clarabel setting names); the result is
        unpacked into the problem (cvxpy raises SolverError on a failed solve, as ``problem.solve``)."""
        p, c, d, a, b = self.data()
        settings = CLARABEL.parse_solver_opts(False, dict(opts))
        result = clarabel.DefaultSolver(p, c, a, b, self.cones, settings).solve()
        inverse = {**self._solver_inverse, "offset": d}
        self.problem.unpack_results(result, self.chain, [*self._inverse, inverse])


def _restructure_rows(prog) -> sp.csr_matrix:
    """The row operator ``R`` of cvxpy's ``ConicSolver.format_constraints`` as one sparse matrix:
    -I for equalities (cvxpy's sign convention for the zero cone), I for inequalities and PSD
    triangles, and the interleaving permutations of the SOC and exponential/power cone rows."""
    blocks = []
    for con in prog.constraints:
        height = sum(arg.size for arg in con.args)
        if type(con) is Zero:
            blocks.append(-sp.identity(con.size, format="csr"))
        elif type(con) is SOC:
            x_dim = con.args[1].shape[0] if con.args[1].shape else 1
            k = con.args[0].size
            blocks.append(sp.hstack([ConicSolver.get_spacing_matrix((height, k), x_dim, 1, k, 0),
                                     ConicSolver.get_spacing_matrix((height, con.args[1].size), 1, x_dim, k, 1)]))
        elif type(con) in (ExpCone, PowCone3D):
            order = CLARABEL.EXP_CONE_ORDER if type(con) is ExpCone else (0, 1, 2)
            blocks.append(sp.hstack([ConicSolver.get_spacing_matrix((height, arg.size), 2, 1, arg.size, order[i])
                                     for i, arg in enumerate(con.args)]))
        elif type(con) in (NonNeg, PSD, SvecPSD):
            blocks.append(sp.identity(con.size, format="csr"))
        else:
            raise ValueError(f"ConicForm: constraint type {type(con).__name__} is not supported")
    return sp.block_diag(blocks, format="csr")
