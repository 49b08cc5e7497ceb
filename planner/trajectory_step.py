"""P2: the trajectory step for fixed powers at iterate k (MODEL.md "Subproblems", items 2-4, 7).

Variables (per slot n): position ``q``, velocity ``v``, acceleration ``a`` (N x 2), Zeng's speed
slack ``tau`` and acceleration slack ``s``, the forwarded rate ``zeta``, the worst-case squared
distance ``z`` to the nearest adversary (``z <= z_a`` for every adversary a, with ``u <= log z``),
per adversary the S-procedure multiplier ``e_a``, and the worst-case eavesdropper rate ``r_e``. At iterate k (``q_k``, ``v_k``, powers
``p_b``, ``p_u`` and Dinkelbach ratio ``lambda_k``) P2 maximises

    sum_n [zeta[n] - r_e[n]] - lambda_k dt sum_n [c1 |v[n]|^3 + c2 / tau[n] + c2 s[n] / g^2]

subject to
  - kinematics ``q[n+1] = q[n] + v[n] dt + a[n] dt^2/2``, ``v[n+1] = v[n] + a[n] dt`` (linear,
    vector form), periodic closure ``q[N+1] = q[1]``, ``v[N+1] = v[1]`` when the mission is a loop,
    and ``q[1] = start``;
  - ``|v| <= v_max``, ``|a| <= a_max``; Zeng's slack ``v_min <= tau``,
    ``tau^2 <= 2 v_k.v - |v_k|^2`` (so ``tau <= |v|``), ``|a|^2 <= s tau`` (rotated cone): the
    energy term is an upper bound of the planner's energy bound, tight at the iterate;
  - for a non-periodic mission, the same limits on the end velocity ``v_end = v[N] + a[N] dt``
    (it sets the kinetic term ``m (|v_end|^2 - |v_1|^2) / 2`` of the energy, so left free it is
    rewarded for ending below ``v_min``): ``|v_end| <= v_max`` and
    ``2 w_k.v_end - |w_k|^2 >= v_min^2``, Zeng's slack at the iterate's end velocity ``w_k`` with
    its ``tau`` eliminated (it is not in the energy); the launch velocity ``v[1]`` is held;
  - ``zeta[n] <= R_u(D_u,k) + R_u'(D_u,k) (D_u(q) - D_u,k)``: the tangent of
    ``R(D) = log2(1 + gamma p / D)``, which is convex in D, so a lower bound of the user rate
    (concave in q because ``R' < 0`` and ``D_u(q)`` is convex);
  - causality: the cumulative buffer of the tangent BS rates (planner.power_step's banded form);
  - ``r_e[n] >= log2(1 + gamma p_u[n] / z[n])`` exactly, via ``u <= log z`` and
    ``r_e >= logistic(log(gamma p_u) - u) / ln 2`` (convex; the paper's tangent of this
    term is an upper bound and breaks monotonicity, MODEL.md item 7);
  - the robust adversary constraint ``z <= |q - e|^2 + H^2`` for every ``e`` in disk a, by the
    S-procedure (MODEL.md item 2, with its correct sign and bracket):

        [[(1 + e_a) I, c_a - q], [(c_a - q)^T, m_a(q) + H^2 - z - e_a R_a^2]] >= 0,  e_a >= 0,

    where ``m_a(q) = |q_k - c_a|^2 + 2 (q_k - c_a).(q - q_k) <= |q - c_a|^2`` is the tangent of the
    convex ``|q - c_a|^2``. The matrix is increasing in its corner, so the tangent makes a convex
    restriction of the exact (non-convex) LMI; at ``q = q_k`` it is the exact S-procedure, which is
    lossless for one disk (S-lemma), so ``z = min_a D_a(q_k)`` is reachable: the restriction is tight
    at the iterate. By a Schur complement the LMI is the rotated cone
    ``|q - c_a|^2 <= (1 + e_a) (m_a(q) + H^2 - z - e_a R_a^2)`` (``robust_form="cone"``, the
    default, much cheaper); ``robust_form="lmi"`` keeps the paper's 3x3 LMIs. With ``R_a = 0`` the
    multiplier is unbounded (the LMI degenerates), so that adversary gets its own path:
    ``z <= m_a(q) + H^2``.

Deviation (documented): MODEL.md lists ``z >= H^2``. With the tangent restriction and an
iterate over (or inside the shadow of) a disk, ``z >= H^2`` leaves exactly one feasible
``q`` (the iterate) and pins the trajectory; the step here uses ``z >= H^2 / 4`` instead, which
is still a valid restriction, tight at the iterate (``D_a(q_k) >= H^2``), and bounds ``r_e``.

Modes: ``mode="secrecy"`` (Algorithms 1 and 2; ``lambda = 0`` is Algorithm 2) or
``mode="user_rate"``: no adversaries, no causality, objective ``sum zeta - lambda E`` (Zeng & Zhang
2017's energy efficiency of the user's rate at fixed power, the ``zeng_ee`` baseline).

Numerics (MODEL.md "Numerics"): lengths in units of ``LENGTH_UNIT_M = 100 m`` inside the
problem, everything vectorised over slots (the only Python loop is over adversaries), and the
problem is built ONCE per (scenario, mode, form) with cvxpy Parameters for every
iterate-dependent number (it is DPP). The fast path (the default, planner.solver.DEFAULT_FAST)
compiles the problem's conic form once (planner.solver.ConicForm: 0.1 s and about 1 MB at
N = 200, 1 s at N = 800) and per solve only computes its numbers. The reference path
(``fast=False``), from bench/plan.py's measurements: cvxpy's DPP re-use (compile once, then a
sparse product per solve) only for N <= planner.solver.DPP_REUSE_MAX_SLOTS; its first compile
grows like N^2.3 in time and memory (P2 at N = 400: 51 s and 9.5 GB), while a fresh compile of
the same built problem (cvxpy ``ignore_dpp``) costs about 0.1-0.2 s per solve at N = 200-400 and
grows linearly. Slots in which the UAV does not transmit (``p_u = 0``) are masked out of
the rate and leakage terms rather than pinned to ``zeta = 0``: a box ``[0, 0]`` has no interior,
and Clarabel then ends "almost solved".
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Literal

import cvxpy as cp
import numpy as np

from .channel import squared_distance_m2
from .power_step import LN2, causality_constraints
from .solver import CLARABEL_ATTEMPTS, DEFAULT_FAST, DPP_REUSE_MAX_SLOTS, ConicForm, SolveOutcome, solve_clarabel
from .scenario import Scenario
from .errors import InputError

__all__ = [
    "LENGTH_UNIT_M",
    "TrajectoryStep",
    "TrajectoryStepProblem",
    "solve_trajectory_step",
    "trajectory_step_problem",
    "kinematics_constraints",
    "rate_tangent",
    "adversary_tangent_m2",
]

#: Lengths inside the convex problems are in units of 100 m (metres made Clarabel fail).
LENGTH_UNIT_M = 100.0
_RATE_CAP = 64.0  # bit/s/Hz: an inactive box on zeta and r_e (keeps masked slots bounded)
_Z_FLOOR_FRACTION = 0.25  # z >= H^2 / 4 (see the module docstring)

Mode = Literal["secrecy", "user_rate"]
RobustForm = Literal["cone", "lmi"]


def rate_tangent(power_W: np.ndarray, d_k: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """First-order lower bound of ``R(D) = log2(1 + gamma p / D)`` in D at ``D_k``.

    ``R`` is convex in D (MODEL.md item 7), so for every D > 0

        R(D) >= R(D_k) + R'(D_k) (D - D_k) = A - B D,   B = gamma p / (D_k (D_k + gamma p) ln 2) >= 0,

    with equality at ``D = D_k``. Returns ``(A, B)`` in the units of ``d_k`` (and ``gamma``).
    """
    p = np.asarray(power_W, dtype=float)
    d = np.asarray(d_k, dtype=float)
    gp = gamma * p
    slope = gp / (d * (d + gp) * LN2)
    return np.log2(1.0 + gp / d) + slope * d, slope


def adversary_tangent_m2(q: np.ndarray, q_k: np.ndarray, center: np.ndarray) -> np.ndarray:
    """The tangent ``m(q) = |q_k - c|^2 + 2 (q_k - c).(q - q_k)`` of ``|q - c|^2`` (a lower bound)."""
    dk = np.asarray(q_k, dtype=float) - center
    return np.sum(dk * dk, axis=-1) + 2.0 * np.sum(dk * (np.asarray(q, dtype=float) - q_k), axis=-1)


def kinematics_constraints(scenario: Scenario, q: cp.Expression, v: cp.Expression, a: cp.Expression,
                           start: np.ndarray) -> list[cp.Constraint]:
    """Linear vector kinematics with optional periodic closure and the start point (MODEL.md item 3).

    ``q``, ``v``, ``a`` are (N, 2) in one length unit (``start`` (2,) in the same unit); ``dt``
    in s. Speed and acceleration limits are the caller's (they depend on the unit).
    """
    dt = scenario.dt_s
    cons = [
        q[1:] == q[:-1] + dt * v[:-1] + (0.5 * dt**2) * a[:-1],
        v[1:] == v[:-1] + dt * a[:-1],
        q[0] == start,
    ]
    if scenario.periodic:
        cons += [q[0] == q[-1] + dt * v[-1] + (0.5 * dt**2) * a[-1], v[0] == v[-1] + dt * a[-1]]
    return cons


@dataclass(frozen=True)
class TrajectoryStep:
    """The solution of P2 (SI units).

    ``q_m`` (N, 2) [m], ``v_mps`` (N, 2) [m/s], ``a_mps2`` (N, 2) [m/s^2]; ``zeta`` (N,) the
    surrogate's forwarded rates [bit/s/Hz]; ``secrecy_lb`` the surrogate's ``sum(zeta - r_e)``
    (a lower bound of the exact worst-case secrecy of the new trajectory with the old powers,
    summed over slots [bit/s/Hz]); ``energy_ub_J`` the surrogate's energy (an upper bound of the
    exact energy) [J]; ``objective`` P2's optimum, ``(secrecy_lb - lambda E_ub) / m`` over the
    ``m`` forwarding slots; ``status`` cvxpy's status; ``solve_seconds`` inside Clarabel,
    ``wall_seconds`` the whole call; ``attempts`` the Clarabel solves it took. On a failed solve
    the iterate is returned unchanged, with zero accelerations and NaN bounds.
    """

    q_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    zeta: np.ndarray
    secrecy_lb: float
    energy_ub_J: float
    objective: float
    status: str
    solve_seconds: float
    wall_seconds: float
    attempts: int


class TrajectoryStepProblem:
    """P2 built once for a scenario, mode and robust form; :meth:`solve` per iterate."""

    def __init__(self, scenario: Scenario, mode: Mode = "secrecy", robust_form: RobustForm = "cone") -> None:
        if mode not in ("secrecy", "user_rate"):
            raise InputError(f"trajectory step: mode = {mode!r}, expected 'secrecy' or 'user_rate'")
        if robust_form not in ("cone", "lmi"):
            raise InputError(f"trajectory step: robust_form = {robust_form!r}, expected 'cone' or 'lmi'")
        t0 = time.perf_counter()
        s = scenario
        self.scenario, self.mode, self.robust_form = s, mode, robust_form
        L = LENGTH_UNIT_M
        n = s.slots
        self.fwd = s.forwarding_slots
        m = n - 1 if s.has_bs else n
        self.m = m
        h2 = (s.altitude_m / L) ** 2
        self.h2 = h2
        gamma = s.gamma_m2_per_W / L**2
        self.gamma = gamma

        q = self.q = cp.Variable((n, 2))
        v = self.v = cp.Variable((n, 2))
        a = self.a = cp.Variable((n, 2))
        tau = self.tau = cp.Variable(n)
        acc = self.s = cp.Variable(n)
        zeta = self.zeta = cp.Variable(m)

        self.q_k = cp.Parameter((n, 2))
        self.v_k = cp.Parameter((n, 2))
        self.v_k2 = cp.Parameter(n, nonneg=True)  # |v_k|^2
        self.lam = cp.Parameter(nonneg=True)
        self.mask = cp.Parameter(m, nonneg=True)  # 1 where the UAV transmits (p_u > 0)
        self.a_u = cp.Parameter(m)
        self.b_u = cp.Parameter(m, nonneg=True)

        start = np.asarray(s.start_m, dtype=float) / L
        v_min, v_max, a_max = s.v_min_mps / L, s.v_max_mps / L, s.a_max_mps2 / L
        # Speeds, drag power and the kinetic term are air-relative (MODEL.md "Steady wind"): an
        # affine substitution, so P2 stays convex; positions and rates use the ground track.
        self.wind = np.asarray(s.wind_en_mps, dtype=float) / L
        v_air = v - self.wind if s.has_wind else v
        cons = kinematics_constraints(s, q, v, a, start)
        cons += [
            cp.norm(v_air, 2, axis=1) <= v_max,
            cp.norm(a, 2, axis=1) <= a_max,
            tau >= v_min, tau <= v_max,
            cp.square(tau) <= 2 * cp.sum(cp.multiply(self.v_k, v_air), axis=1) - self.v_k2,
            cp.SOC(acc + tau, cp.hstack([2 * a, cp.reshape(acc - tau, (n, 1), order="C")]), axis=1),
            acc >= 0, acc <= a_max**2 / v_min,
            zeta >= 0, zeta <= _RATE_CAP,
        ]
        zeta_eff = cp.multiply(self.mask, zeta)
        d_u = cp.sum(cp.square(q[self.fwd] - np.asarray(s.user_m) / L), axis=1) + h2
        cons.append(zeta_eff <= self.a_u - cp.multiply(self.b_u, d_u))

        # Energy [J]: dt sum(c1 |v|^3 + c2 / tau + c2 s / g^2) in SI from the scaled variables.
        c1, c2, g = s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2
        self.model = s.energy_model
        if self.model.recovers_all:
            power = (c1 * L**3) * cp.sum(cp.power(cp.norm(v_air, 2, axis=1), 3)) + (c2 / L) * cp.sum(cp.inv_pos(tau)) \
                + (c2 * L / g**2) * cp.sum(acc)
            energy = s.dt_s * power
        else:
            energy = self._no_free_braking_energy(v_air, a, tau, acc, cons)
        weighted = self.lam * energy  # lambda E, kept DPP (parameter x parameter-free)
        if not s.periodic:
            # m (|v_end|^2 - |v_1|^2) / 2. Left free, the launch speed turns the kinetic term into
            # an energy source (start at v_max, end slow: E < 0), so the launch velocity is held at
            # the start trajectory's (a mission input) and the term is convex in v_end.
            self.v_launch = cp.Parameter(2)
            self.v_launch2 = cp.Parameter(nonneg=True)
            cons.append(v[0] == self.v_launch)
            v_end = v[-1] + s.dt_s * a[-1]
            if s.has_wind:
                v_end = v_end - self.wind  # air-relative, like the slots' velocities
            # The end velocity obeys the slot speed limits (else ending below v_min turns the
            # kinetic term into a reward): |v_end| <= v_max, and Zeng's slack linearised at the
            # iterate's end velocity w_k, tau_end >= v_min, tau_end^2 <= 2 w_k.v_end - |w_k|^2,
            # with tau_end (not in the energy) eliminated: 2 w_k.v_end - |w_k|^2 >= v_min^2.
            self.w_k = cp.Parameter(2)
            self.w_k2 = cp.Parameter(nonneg=True)  # |w_k|^2
            cons += [cp.norm(v_end, 2) <= v_max, 2 * (self.w_k @ v_end) - self.w_k2 >= v_min**2]
            half_m = 0.5 * s.mass_kg * L**2
            energy = energy + half_m * (cp.sum_squares(v_end) - self.v_launch2)
            self.lam_launch2 = cp.Parameter(nonneg=True)  # lambda |v_launch|^2
            weighted = weighted + half_m * (self.lam * cp.sum_squares(v_end) - self.lam_launch2)
        self.energy = energy

        secrecy = cp.sum(zeta_eff)
        if mode == "secrecy":
            if s.has_bs:
                self.a_b = cp.Parameter(n - 1)
                self.b_b = cp.Parameter(n - 1, nonneg=True)
                d_b = cp.sum(cp.square(q[:-1] - np.asarray(s.bs_m) / L), axis=1) + h2
                self.buffer = cp.Variable(n - 1)
                cons += causality_constraints(zeta_eff, self.a_b - cp.multiply(self.b_b, d_b), self.buffer)
            if s.adversaries:
                cons += self._adversary_constraints(q[self.fwd])
                secrecy = secrecy - cp.sum(cp.multiply(self.mask, self.r_e))
        self.secrecy = secrecy
        self.problem = cp.Problem(cp.Maximize((secrecy - weighted) / m), cons)
        self.dpp = self.problem.is_dcp(dpp=True)
        if not self.dpp:  # a programming error: re-solves would recompile every time
            raise AssertionError("trajectory step problem is not DPP")
        self.reuse = n <= DPP_REUSE_MAX_SLOTS
        self.build_seconds = time.perf_counter() - t0
        self.solves = 0
        self._conic: ConicForm | None = None

    def conic_form(self) -> ConicForm:
        """P2's conic form for the fast path (planner.solver.ConicForm), compiled on first use."""
        if self._conic is None:
            self._conic = ConicForm(self.problem)
        return self._conic

    def _no_free_braking_energy(self, v_air: cp.Expression, a: cp.Expression, tau: cp.Expression, acc: cp.Expression,
                                cons: list[cp.Constraint]) -> cp.Expression:
        """A convex upper bound of ``E_eta`` (planner.energy.EnergyModel, eta < 1), tight at the iterate [J].

        MODEL.md "Planning without free braking": with ``h = dt / k`` and the sub-slot velocities
        ``V_j = v + j h a`` (affine; ``V_k`` is the next slot's velocity), sub-slot j of slot n
        needs ``E_nj = h P_n + K_nj``, ``K_nj = m (|V_{j+1}|^2 - |V_j|^2) / 2``, and
        ``E_eta = sum_nj E_nj + (1 - eta) sum_nj max(-E_nj, 0)``. With ``u_n >= c1 |v|^3 + c2 / tau
        + c2 s / g^2 >= P_n`` (P's usual bound with Zeng's slacks):

        - ``sum_nj (h u_n + K_nj) = dt sum u + m (|v_end|^2 - |v_1|^2) / 2``: the kinetic terms
          telescope (0 for a loop), so the recovered part needs no approximation;
        - ``max(-h u_n - K_nj, 0) <= r_nj`` with ``r_nj >= 0`` and
          ``r_nj >= -h u_n + m (|V_j|^2 - |V^k_{j+1}|^2 - 2 V^k_{j+1}.(V_{j+1} - V^k_{j+1})) / 2``:
          the one concave term, ``-|V_{j+1}|^2``, is replaced by its tangent at the iterate
          (``V^k``), which lies above it and equals it there. (Raising ``u`` above its bound saves
          at most ``k h = dt`` of ``r`` for the ``dt`` it costs, so the bound cannot be gamed.)

        This is MODEL.md's epigraph construction, written so that the tangent enters only the
        braking sub-slots (``r > 0``): a thrusting sub-slot is priced exactly, and the iterate is
        not held back by a proximal term where nothing is floored. The bound
        ``dt sum u + (1 - eta) sum r`` (plus the telescoped kinetic term) is above ``E_eta``
        everywhere and equals its ``|a|^2``-bound at the iterate, so Algorithm 1 stays monotone in
        the exact EE. Appends its constraints to ``cons``.
        """
        s, L, n = self.scenario, LENGTH_UNIT_M, self.scenario.slots
        k, eta = self.model.substeps, self.model.eta
        h = s.dt_s / k
        c1, c2, g = s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2
        u = self.drag_power_W = cp.Variable(n)
        r = self.braking_J = cp.Variable((n, k), nonneg=True)
        self._u_bound = (c1 * L**3) * cp.power(cp.norm(v_air, 2, axis=1), 3) + (c2 / L) * cp.inv_pos(tau) \
            + (c2 * L / g**2) * acc
        cons.append(u >= self._u_bound)
        self._r_bounds = []
        half_m = 0.5 * s.mass_kg * L**2
        # The iterate's sub-slot end velocities V^k_{j+1}, j = 0..k-1, and their squared norms.
        self.sub_k = [cp.Parameter((n, 2)) for _ in range(k)]
        self.sub_k2 = [cp.Parameter(n, nonneg=True) for _ in range(k)]
        # |V_j|^2 <= w_j as one rotated cone per slot, ||(2 V_j, w_j - 1)|| <= w_j + 1: cp.square
        # makes one cone per component, twice as many; measured (paper, N = 200, alternating
        # solves) 1.50 -> 1.38 x the paper-model step at the start, 1.32 -> 1.21 x at its plan.
        w = self._sub_speed2 = cp.Variable((n, k))
        for j in range(k):
            v_j = v_air + (j * h) * a if j else v_air
            v_next = v_air + ((j + 1) * h) * a
            cons.append(cp.SOC(w[:, j] + 1, cp.hstack([2 * v_j, cp.reshape(w[:, j] - 1, (n, 1), order="C")]), axis=1))
            tangent = 2 * cp.sum(cp.multiply(self.sub_k[j], v_next), axis=1) - self.sub_k2[j]
            self._r_bounds.append(-h * u + half_m * (w[:, j] - tangent))
            cons.append(r[:, j] >= self._r_bounds[-1])
        return s.dt_s * cp.sum(u) + (1.0 - eta) * cp.sum(r)

    def energy_bound_J(self, v_mps: np.ndarray, a_mps2: np.ndarray) -> float:
        """P2's flight-aware energy bound at the point ``(v_mps, a_mps2)`` (N, 2) [m/s, m/s^2] for
        the iterate of the last :meth:`solve` [J], with every slack at its least feasible value
        (``tau`` from Zeng's linearised slack, ``s = |a|^2 / tau``, ``u`` and ``r`` at their bounds).

        What P2 minimises, so that tests can check the property the SCA needs: equal to the
        energy model's ``|a|^2``-bound at the iterate, above the exact energy elsewhere. Only for an
        energy model with ``eta < 1`` (the paper's is the plain expression).
        """
        if self.model.recovers_all:
            raise InputError("energy_bound_J: the paper's energy model (eta = 1) has no flight-aware bound")
        s, L = self.scenario, LENGTH_UNIT_M
        v = np.asarray(v_mps, dtype=float) / L
        a = np.asarray(a_mps2, dtype=float) / L
        v_air = v - self.wind if s.has_wind else v
        lin = 2.0 * np.sum(self.v_k.value * v_air, axis=1) - self.v_k2.value
        tau = np.sqrt(np.maximum(lin, 1e-30))
        self.v.value, self.a.value, self.tau.value = v, a, tau
        self.s.value = np.sum(a * a, axis=1) / tau
        self.drag_power_W.value = self._u_bound.value
        h = s.dt_s / self.model.substeps
        self._sub_speed2.value = np.column_stack([np.sum((v_air + (j * h) * a) ** 2, axis=1) for j in range(self.model.substeps)])
        self.braking_J.value = np.maximum(np.column_stack([r.value for r in self._r_bounds]), 0.0)
        return float(self.energy.value)

    def _adversary_constraints(self, q_f: cp.Expression) -> list[cp.Constraint]:
        """Exact leakage in z and the robust (S-procedure) constraint per adversary, vectorised over slots.

        ``R_e = max_a log2(1 + gamma p / D_a) = log2(1 + gamma p / min_a D_a)``, so one ``z`` per
        slot below every adversary's restriction (``z <= D_a`` for all a) is exact and needs one
        ``u <= log z`` and one logistic (three exponential cones) per slot, whatever the number
        of adversaries.
        """
        s, m, h2, L = self.scenario, self.m, self.h2, LENGTH_UNIT_M
        k = len(s.adversaries)
        self.z = cp.Variable(m)
        self.u = cp.Variable(m)
        self.r_e = cp.Variable(m)
        self.log_gp = cp.Parameter(m)  # log(gamma p_u) (0 where masked)
        self.dk2 = cp.Parameter((k, m), nonneg=True)  # |q_k - c_a|^2
        z_floor = _Z_FLOOR_FRACTION * h2
        cons = [self.z >= z_floor, self.u >= math.log(z_floor), self.u <= cp.log(self.z), self.r_e <= _RATE_CAP,
                self.r_e >= cp.logistic(self.log_gp - self.u) / LN2]
        q_kf = self.q_k[self.fwd]
        self.e = {}
        for i, disk in enumerate(s.adversaries):
            c = np.asarray(disk.center_m, dtype=float) / L
            r2 = (disk.radius_m / L) ** 2
            m_lin = 2 * cp.sum(cp.multiply(q_kf - c, q_f - c), axis=1) - self.dk2[i]
            if disk.radius_m == 0.0:  # R_a = 0: z <= |q - c|^2 + H^2, tangent restriction
                cons.append(self.z <= m_lin + h2)
                continue
            e = self.e[i] = cp.Variable(m, nonneg=True)
            corner = m_lin + h2 - self.z - r2 * e
            if self.robust_form == "cone":
                # |q - c|^2 <= (1 + e) corner  <=>  ||(2 (q - c), (1 + e) - corner)|| <= (1 + e) + corner
                x = cp.hstack([2 * (q_f - c), cp.reshape(1 + e - corner, (m, 1), order="C")])
                cons.append(cp.SOC(1 + e + corner, x, axis=1))
            else:
                cons.append(_lmi_3x3(1 + e, c - q_f, corner, m) >> 0)
        return cons

    # ------------------------------------------------------------------------------------------
    def solve(self, q_m: np.ndarray, v_mps: np.ndarray, p_b_W: np.ndarray, p_u_W: np.ndarray,
              lam: float, attempts: tuple[dict[str, float], ...] = CLARABEL_ATTEMPTS,
              launch_mps: np.ndarray | None = None, end_mps: np.ndarray | None = None,
              a_mps2: np.ndarray | None = None, fast: bool = DEFAULT_FAST) -> TrajectoryStep:
        """P2 at the iterate ``(q_m, v_mps)`` [m, m/s] with powers ``p_b_W``, ``p_u_W`` (N,) [W]
        and Dinkelbach ratio ``lam`` [(bit/s/Hz slot) per J] (0: secrecy or rate only);
        ``attempts``: the Clarabel settings tried in turn (planner.solver.solve_clarabel);
        ``launch_mps`` (2,): the launch velocity of a non-periodic mission (default ``v_mps[0]``);
        ``end_mps`` (2,): the iterate's end velocity ``v[N] + a[N] dt`` of a non-periodic mission
        [m/s] (default ``v_mps[-1]``), where the end's speed slack is linearised (see
        :func:`_end_linearisation_point`); ``a_mps2`` (N, 2): the iterate's accelerations
        [m/s^2], needed by the flight-aware energy bound (``eta < 1``) only. Velocities are
        ground velocities; the wind is taken off here. ``fast``: solve through the compiled conic
        form (planner.solver.ConicForm) instead of cvxpy's per-solve compile (the reference path);
        same optimum to the solver's tolerance (planner.solver.DEFAULT_FAST)."""
        t0 = time.perf_counter()
        s, L = self.scenario, LENGTH_UNIT_M
        q_k = np.asarray(q_m, dtype=float) / L
        v_k = np.asarray(v_mps, dtype=float) / L
        if s.has_wind:
            v_k = v_k - self.wind
        self.q_k.value = q_k
        self.v_k.value = v_k
        self.v_k2.value = np.sum(v_k * v_k, axis=1)
        self.lam.value = float(lam)
        if not self.model.recovers_all:
            if a_mps2 is None:
                raise InputError("trajectory step: a flight-aware energy model (eta < 1) needs the iterate's a_mps2")
            a_k = np.asarray(a_mps2, dtype=float) / L
            h = s.dt_s / self.model.substeps
            for j in range(self.model.substeps):
                sub = v_k + ((j + 1) * h) * a_k
                self.sub_k[j].value = sub
                self.sub_k2[j].value = np.sum(sub * sub, axis=1)
        if not s.periodic:
            v_launch = np.asarray(launch_mps if launch_mps is not None else v_mps[0], dtype=float) / L
            self.v_launch.value = v_launch
            v_launch_air = v_launch - self.wind if s.has_wind else v_launch
            self.v_launch2.value = float(v_launch_air @ v_launch_air)
            self.lam_launch2.value = float(lam) * float(v_launch_air @ v_launch_air)
            end = np.asarray(end_mps if end_mps is not None else v_mps[-1], dtype=float) / L
            w_k = _end_linearisation_point(end - self.wind if s.has_wind else end, v_k[-1], s.v_min_mps / L)
            self.w_k.value = w_k
            self.w_k2.value = float(w_k @ w_k)
        p_u = np.asarray(p_u_W, dtype=float)[self.fwd]
        mask = p_u > 0
        self.mask.value = mask.astype(float)
        q_f = q_k[self.fwd]
        h = s.altitude_m / L
        d_uk = squared_distance_m2(q_f, np.asarray(s.user_m) / L, h)
        a_u, b_u = rate_tangent(p_u, d_uk, self.gamma)
        self.a_u.value = np.where(mask, a_u, 0.0)
        self.b_u.value = np.where(mask, b_u, 0.0)
        if self.mode == "secrecy" and s.has_bs:
            d_bk = squared_distance_m2(q_k[:-1], np.asarray(s.bs_m) / L, h)
            a_b, b_b = rate_tangent(np.asarray(p_b_W, dtype=float)[:-1], d_bk, self.gamma)
            self.a_b.value, self.b_b.value = a_b, b_b
        if self.mode == "secrecy" and s.adversaries:
            with np.errstate(divide="ignore"):
                self.log_gp.value = np.where(mask, np.log(np.where(mask, self.gamma * p_u, 1.0)), 0.0)
            self.dk2.value = np.array([squared_distance_m2(q_f, np.asarray(d.center_m) / L, 0.0) for d in s.adversaries])
        outcome: SolveOutcome = solve_clarabel(self.problem, attempts, reuse=self.reuse,
                                               conic=self.conic_form() if fast else None)
        self.solves += 1
        n = s.slots
        if not outcome.usable or self.q.value is None:
            return TrajectoryStep(
                q_m=np.asarray(q_m, dtype=float), v_mps=np.asarray(v_mps, dtype=float), a_mps2=np.zeros((n, 2)),
                zeta=np.zeros(n), secrecy_lb=math.nan, energy_ub_J=math.nan, objective=math.nan,
                status=outcome.status, solve_seconds=outcome.solver_seconds,
                wall_seconds=time.perf_counter() - t0, attempts=outcome.attempts,
            )
        zeta = np.zeros(n)
        zeta[self.fwd] = np.asarray(self.zeta.value) * mask
        return TrajectoryStep(
            q_m=np.asarray(self.q.value) * L, v_mps=np.asarray(self.v.value) * L, a_mps2=np.asarray(self.a.value) * L,
            zeta=zeta, secrecy_lb=float(self.secrecy.value), energy_ub_J=float(self.energy.value),
            objective=float(self.problem.value), status=outcome.status, solve_seconds=outcome.solver_seconds,
            wall_seconds=time.perf_counter() - t0, attempts=outcome.attempts,
        )


def _end_linearisation_point(end: np.ndarray, last: np.ndarray, v_min: float) -> np.ndarray:
    """Where the end velocity's speed slack is linearised: the iterate's end velocity ``end``,
    scaled out radially to ``|w| = v_min`` when it is slower (then the constraint is
    ``w.v_end >= v_min |w|``, the half-plane tangent to the ``v_min`` circle: an iterate that
    ends too slow is pushed back to ``v_min`` instead of facing the far half-plane
    ``(|w|^2 + v_min^2) / (2 |w|)`` of a tiny ``w``), in the direction of the last slot's
    velocity ``last`` if ``end`` is ~0. Same length unit for all.

    For ``|end| >= v_min`` (a feasible iterate) ``w = end`` exactly: Zeng's linearisation.
    """
    w = end if np.hypot(end[0], end[1]) > 1e-9 else last
    norm = float(np.hypot(w[0], w[1]))
    return w * (v_min / norm) if norm < v_min else w


def _lmi_3x3(diag: cp.Expression, off: cp.Expression, corner: cp.Expression, m: int) -> cp.Expression:
    """The (m, 3, 3) stack ``[[diag, 0, off_x], [0, diag, off_y], [off_x, off_y, corner]]`` per slot."""

    def col(x: cp.Expression) -> cp.Expression:
        return cp.reshape(x, (m, 1, 1), order="C")

    zero = np.zeros((m, 1, 1))
    rows = [
        cp.concatenate([col(diag), zero, col(off[:, 0])], axis=2),
        cp.concatenate([zero, col(diag), col(off[:, 1])], axis=2),
        cp.concatenate([col(off[:, 0]), col(off[:, 1]), col(corner)], axis=2),
    ]
    return cp.concatenate(rows, axis=1)


@functools.lru_cache(maxsize=8)
def trajectory_step_problem(scenario: Scenario, mode: Mode = "secrecy", robust_form: RobustForm = "cone") -> TrajectoryStepProblem:
    """The P2 problem of a (scenario, mode, form), built once and cached (a few per process)."""
    return TrajectoryStepProblem(scenario, mode, robust_form)


def solve_trajectory_step(scenario: Scenario, q_m: np.ndarray, v_mps: np.ndarray, p_b_W: np.ndarray,
                          p_u_W: np.ndarray, lam: float, *, mode: Mode = "secrecy",
                          robust_form: RobustForm = "cone", a_mps2: np.ndarray | None = None,
                          fast: bool = DEFAULT_FAST) -> TrajectoryStep:
    """P2 at an iterate (the problem is built once per (scenario, mode, form) and cached)."""
    return trajectory_step_problem(scenario, mode, robust_form).solve(q_m, v_mps, p_b_W, p_u_W, lam, a_mps2=a_mps2,
                                                                     fast=fast)
