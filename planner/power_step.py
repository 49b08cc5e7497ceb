"""P1: the exact convex power step for a fixed trajectory (MODEL.md "Subproblems", item 8).

For a fixed trajectory the squared distances ``D_u[n]``, ``D_b[n]`` and the worst-case
``D_e[n] = min_a D_a[n]`` are numbers. The least UAV power that forwards ``zeta[n]`` bit/s/Hz is

    p_u[n] = (2^zeta[n] - 1) D_u[n] / gamma,                                           (P1.1)

and with it the worst-case secrecy of the slot is

    h(zeta) = zeta - log2(1 - rho + rho 2^zeta),   rho[n] = D_u[n] / D_e[n],            (P1.2)

concave for ``rho < 1`` (slots with ``rho >= 1`` can have no positive secrecy: zeta = 0 there).
P1 maximises ``sum_n h(zeta[n])`` over zeta (UAV slots 2..N) and ``p_b`` (BS slots 1..N-1) s.t.

    0 <= zeta[n] <= log2(1 + gamma P_u,peak / D_u[n])                       (UAV peak power)
    sum_{n=2..N} (2^zeta[n] - 1) D_u[n] / gamma <= (N - 1) P_u,avg          (UAV average)
    0 <= p_b[n] <= P_b,peak,   sum_{n=1..N-1} p_b[n] <= (N - 1) P_b,avg     (BS limits)
    s[n] = s[n-1] + R_b[n] - zeta[n+1] >= 0,  R_b[n] = log2(1 + gamma p_b[n] / D_b[n])
                                                                            (causality, banded)

which is exactly the worst-case secrecy maximisation over powers for this trajectory (every
slot's optimal UAV power is the least one for its forwarded rate). The averages run over the
slots in which each node transmits, as planner.evaluate judges them. In cvxpy atoms:
``log2(1 - rho + rho 2^zeta) = [log(1 - rho) + logistic(logit(rho) + zeta ln 2)] / ln 2`` and
``2^zeta = exp(zeta ln 2)``: exponential cones, solved by Clarabel.

Without a base station (``scenario.bs_m is None``) the UAV is the source: every slot 1..N
forwards, there is no ``p_b`` and no causality. The problem is built once per scenario (cvxpy
Parameters for the trajectory-dependent numbers; it is DPP) and re-solved for each trajectory,
by default through its conic form compiled once (planner.solver.ConicForm; ``fast=False``: cvxpy's
compile per solve, the reference path).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from .channel import squared_distance_m2
from .evaluate import min_adversary_distance_m2, slot_rates
from .scenario import Scenario
from .solver import CLARABEL_ATTEMPTS, DEFAULT_FAST, DPP_REUSE_MAX_SLOTS, ConicForm, solve_clarabel
from .errors import InputError, RunFailure

__all__ = [
    "PowerStep",
    "PowerStepProblem",
    "solve_power_step",
    "causality_constraints",
    "P1_ATTEMPTS",
    "P1_FAST_ATTEMPTS",
]

LN2 = math.log(2.0)
#: logit floor for slots whose eavesdropper is far (rho -> 0): logistic(-30 + x) ~ 1e-13 e^x.
_LOGIT_FLOOR = -30.0

#: P1's attempts. With both the UAV's average power and causality binding, Clarabel often stalls
#: just short of its 1e-8 gap ("almost solved", gap about 1e-6 relative; measured: removing
#: either constraint makes it converge, rescaling the buffer does not). Retries cost more than
#: they gain: P1 takes the first usable point (1e-7 tolerances, stronger static
#: regularisation), and its powers are then made exactly feasible and judged exactly.
P1_ATTEMPTS: tuple[dict[str, float], ...] = (CLARABEL_ATTEMPTS[2], CLARABEL_ATTEMPTS[0], CLARABEL_ATTEMPTS[1])

#: The fast path's P1 attempts: Clarabel's defaults (1e-8 tolerances and static regularisation)
#: first. The stronger regularisation of P1_ATTEMPTS[0] biases the point: measured on `paper`
#: (N = 200, the start, a plan and three perturbed plans, eta = 1 and 0) the defaults' powers
#: have 3e-4 to 5e-4 more exact secrecy, in half the Clarabel time (39-120 iterations against
#: 42-224); "almost solved" is accepted as before. The reference path keeps P1_ATTEMPTS.
P1_FAST_ATTEMPTS: tuple[dict[str, float], ...] = (CLARABEL_ATTEMPTS[0], *P1_ATTEMPTS)


def causality_constraints(zeta: cp.Expression, r_b: cp.Expression, buffer: cp.Variable) -> list[cp.Constraint]:
    """Information causality as a banded buffer recursion (MODEL.md "Subproblems", P1).

    ``zeta`` holds the UAV's forwarded rates of slots 2..N and ``r_b`` the BS rates of slots
    1..N-1 (both length N-1, index i: UAV slot i+2, BS slot i+1); ``buffer[i]`` is the data the
    UAV still holds after forwarding in slot i+2. The recursion

        buffer[0] <= r_b[0] - zeta[0],  buffer[i] <= buffer[i-1] + r_b[i] - zeta[i],  buffer >= 0

    (an inequality: data may be discarded, so it is equivalent to the equality and keeps ``r_b``
    concave expressions DCP) says ``sum_{j=2..n} zeta[j] <= sum_{j=1..n-1} R_b[j]`` for every n,
    with O(N) nonzeros instead of the O(N^2) of the cumulative sums.
    """
    return [
        buffer >= 0,
        buffer[0] <= r_b[0] - zeta[0],
        buffer[1:] <= buffer[:-1] + r_b[1:] - zeta[1:],
    ]


@dataclass(frozen=True)
class PowerStep:
    """The solution of P1 for one trajectory.

    ``p_b_W``, ``p_u_W`` [W] and ``zeta`` [bit/s/Hz] are (N,) arrays in the trajectory's slot
    layout (``p_b[N] = 0`` and ``p_u[1] = zeta[1] = 0`` when there is a BS). The returned powers
    are exactly feasible (clipped to the peak limits, scaled onto the averages if the solver
    overshot them) and ``zeta`` is the greedy forwarding of those powers, so planner.evaluate
    finds no causality violation. ``objective`` is the exact worst-case secrecy
    ``sum_n max(zeta[n] - R_e[n], 0)`` of the returned powers [bit/s/Hz summed over slots];
    ``solver_objective`` P1's optimum as Clarabel reported it (the same up to its tolerance).
    """

    p_b_W: np.ndarray
    p_u_W: np.ndarray
    zeta: np.ndarray
    objective: float
    solver_objective: float
    status: str
    solve_seconds: float
    wall_seconds: float


class PowerStepProblem:
    """P1 built once for a scenario (cvxpy Parameters for the geometry), solved per trajectory."""

    def __init__(self, scenario: Scenario) -> None:
        s = scenario
        self.scenario = s
        n = s.slots
        self.n_fwd = n - 1 if s.has_bs else n  # forwarding slots: 2..N with a BS, 1..N without
        m = self.n_fwd
        self.zeta = cp.Variable(m, nonneg=True)
        # Slots with rho >= 1 are masked out (open = 0) rather than pinned to zeta = 0: a box
        # [0, 0] has no interior, and Clarabel then ends "almost solved".
        self.open = cp.Parameter(m, nonneg=True)
        zeta = cp.multiply(self.open, self.zeta)
        self.zeta_max = cp.Parameter(m, nonneg=True)  # log2(1 + gamma P_peak / D_u); 1 where closed
        self.log_k_u = cp.Parameter(m)  # log(k_u / 1 W), k_u = D_u / gamma (see solve for closed slots)
        self.avg_budget = cp.Parameter(nonneg=True)  # m P_avg + sum(k_u) [W]
        self.logit = cp.Parameter(m)  # log(rho / (1 - rho))
        self.log1m = cp.Parameter(m)  # log(1 - rho)  (a constant of the objective)
        cons = [
            self.zeta <= self.zeta_max,
            # sum k_u 2^zeta as sum exp(zeta ln 2 + log k_u): the cone sees values near 1, not
            # 2^13 x 1e-4 (better conditioned); the unmasked variable keeps the problem DPP.
            cp.sum(cp.exp(LN2 * self.zeta + self.log_k_u)) <= self.avg_budget,
        ]
        if s.adversaries:
            leak = cp.sum(self.log1m + cp.logistic(self.logit + LN2 * zeta)) / LN2
        else:  # rho = 0: h(zeta) = zeta (no exponential cone with a vanishing term)
            leak = 0.0
        self.secrecy = cp.sum(zeta) - leak
        if s.has_bs:
            self.p_b = cp.Variable(n - 1, nonneg=True)
            self.g_b = cp.Parameter(n - 1, nonneg=True)  # gamma / D_b [1/W]
            self.buffer = cp.Variable(n - 1)
            r_b = cp.log1p(cp.multiply(self.g_b, self.p_b)) / LN2
            cons += [self.p_b <= s.bs_peak_W, cp.sum(self.p_b) <= (n - 1) * s.bs_avg_W]
            cons += causality_constraints(zeta, r_b, self.buffer)
        self.problem = cp.Problem(cp.Maximize(self.secrecy / m), cons)
        self.dpp = self.problem.is_dcp(dpp=True)
        if not self.dpp:  # a programming error: re-solves would recompile every time
            raise AssertionError("power step problem is not DPP")
        self.reuse = n <= DPP_REUSE_MAX_SLOTS
        self._conic: ConicForm | None = None

    def conic_form(self) -> ConicForm:
        """P1's conic form for the fast path (planner.solver.ConicForm), compiled on first use."""
        if self._conic is None:
            self._conic = ConicForm(self.problem)
        return self._conic

    def solve(self, q_m: np.ndarray, *, fast: bool = DEFAULT_FAST) -> PowerStep:
        """P1 for the trajectory ``q_m`` (N, 2) [m]; see the module docstring for the problem.

        ``fast``: solve through the problem's compiled conic form (planner.solver.ConicForm)
        instead of cvxpy's per-solve compile (the reference path); same optimum to the solver's
        tolerance (planner.solver.DEFAULT_FAST says which is the default and why)."""
        s = self.scenario
        t0 = time.perf_counter()
        q = np.asarray(q_m, dtype=float)
        if q.shape != (s.slots, 2):
            raise InputError(f"power step: q_m has shape {q.shape}, expected ({s.slots}, 2)")
        gamma = s.gamma_m2_per_W
        fwd = s.forwarding_slots
        d_u = squared_distance_m2(q, s.user_m, s.altitude_m)[fwd]
        d_e = min_adversary_distance_m2(s, q)
        rho = np.zeros_like(d_u) if d_e is None else d_u / d_e[fwd]
        open_ = rho < 1.0
        # Closed slots (rho >= 1) are masked out of the objective and causality. Their numbers are
        # kept moderate (tiny exponentials make Clarabel end "almost solved"): logit 0 and
        # log(1 - rho) = -log 2 make their (constant) leak term 0; their power term
        # k 2^zeta >= k with k the mean open k_u is paid for in the budget, so zeta = 0 there
        # whenever the average limit binds, and the budget stays exact.
        rho_c = np.where(open_, rho, 0.0)
        with np.errstate(divide="ignore"):
            logit = np.where(rho_c > 0, np.log(rho_c) - np.log1p(-rho_c), _LOGIT_FLOOR)
        logit = np.maximum(logit, _LOGIT_FLOOR)
        k_u = d_u / gamma
        k_closed = float(np.mean(k_u[open_])) if open_.any() else float(np.mean(k_u))
        k_u = np.where(open_, k_u, k_closed)
        self.open.value = open_.astype(float)
        self.logit.value = np.where(open_, logit, 0.0)
        self.log1m.value = np.where(open_, np.log1p(-rho_c), -LN2)
        self.log_k_u.value = np.log(k_u)
        self.zeta_max.value = np.where(open_, np.log2(1.0 + gamma * s.uav_peak_W / d_u), 1.0)
        self.avg_budget.value = self.n_fwd * s.uav_avg_W + float(np.sum(k_u))
        if s.has_bs:
            self.g_b.value = gamma / squared_distance_m2(q, s.bs_m, s.altitude_m)[:-1]
        outcome = solve_clarabel(self.problem, P1_FAST_ATTEMPTS if fast else P1_ATTEMPTS, reuse=self.reuse,
                                 accept_inaccurate=True, conic=self.conic_form() if fast else None)
        if not outcome.usable or self.zeta.value is None:
            raise RunFailure(
                f"power step (P1) failed for scenario '{s.name}': Clarabel status '{outcome.status}' after "
                f"{outcome.attempts} attempts (expected 'optimal'); the problem is always feasible (zero powers), "
                "so this is a numerical failure: check the scenario's scales"
            )
        p_b, p_u = self._feasible_powers(q, np.asarray(self.zeta.value) * self.open.value, d_u)
        zeta, objective = _greedy_secrecy(s, q, p_b, p_u)
        # With the least power for each greedy rate, re-derive p_u: it can only fall (R_e with it).
        p_u = np.zeros(s.slots)
        p_u[fwd] = np.where(zeta[fwd] > 0, (np.exp2(zeta[fwd]) - 1.0) * d_u / gamma, 0.0)
        zeta, objective = _greedy_secrecy(s, q, p_b, p_u)
        return PowerStep(
            p_b_W=p_b, p_u_W=p_u, zeta=zeta, objective=objective,
            solver_objective=float(self.secrecy.value), status=outcome.status,
            solve_seconds=outcome.solver_seconds, wall_seconds=time.perf_counter() - t0,
        )

    def _feasible_powers(self, q: np.ndarray, zeta_fwd: np.ndarray, d_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P1.1) and the solver's p_b, made exactly feasible: peaks clipped, averages scaled."""
        s = self.scenario
        n = s.slots
        zeta_fwd = np.clip(zeta_fwd, 0.0, self.zeta_max.value * self.open.value)
        p_fwd = np.minimum((np.exp2(zeta_fwd) - 1.0) * d_u / s.gamma_m2_per_W, s.uav_peak_W)
        p_fwd = np.maximum(p_fwd, 0.0)
        if p_fwd.sum() > self.n_fwd * s.uav_avg_W:
            p_fwd *= self.n_fwd * s.uav_avg_W / p_fwd.sum()
        p_u = np.zeros(n)
        p_b = np.zeros(n)
        if s.has_bs:
            p_u[1:] = p_fwd
            pb = np.clip(np.asarray(self.p_b.value, dtype=float), 0.0, s.bs_peak_W)
            if pb.sum() > (n - 1) * s.bs_avg_W:
                pb *= (n - 1) * s.bs_avg_W / pb.sum()
            p_b[:-1] = pb
        else:
            p_u[:] = p_fwd
        return p_b, p_u


def _greedy_secrecy(s: Scenario, q: np.ndarray, p_b: np.ndarray, p_u: np.ndarray) -> tuple[np.ndarray, float]:
    """Greedy forwarding of the powers and its exact worst-case secrecy (planner.evaluate's)."""
    rates = slot_rates(s, q, p_b, p_u)
    return rates.zeta, float(rates.secrecy.sum())


@functools.lru_cache(maxsize=8)
def _problem_for(scenario: Scenario) -> PowerStepProblem:
    return PowerStepProblem(scenario)


def solve_power_step(scenario: Scenario, q_m: np.ndarray, *, fast: bool = DEFAULT_FAST) -> PowerStep:
    """P1 for the trajectory ``q_m`` (N, 2) [m] of ``scenario`` (the problem is cached per scenario;
    ``fast``: see :meth:`PowerStepProblem.solve`)."""
    return _problem_for(scenario).solve(q_m, fast=fast)
