"""The one evaluator: every figure uavrelay reports about a plan is computed here.

Exact rates under the true worst case over each adversary disk, greedy information causality,
exact propulsion energy (and the planner's bound, and the floored no-recovery prediction),
worst-case secrecy and energy efficiency, plus every constraint residual. MODEL.md "Conventions".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .channel import (
    adversary_spectral_efficiency,
    min_worst_case_squared_distance_m2,
    spectral_efficiency,
    squared_distance_m2,
)
from .energy import propulsion_power_W
from .scenario import Scenario
from .trajectory import Trajectory, kinematics_residual_m

__all__ = ["SlotRates", "PlanMetrics", "slot_rates", "greedy_forwarding", "evaluate", "worst_case_disks",
           "min_adversary_distance_m2"]


def worst_case_disks(scenario: Scenario) -> list[tuple[tuple[float, float], float]]:
    """The adversary disks as (centre, radius) pairs, as the channel functions take them."""
    return [(d.center_m, d.radius_m) for d in scenario.adversaries]


def min_adversary_distance_m2(scenario: Scenario, q_m: np.ndarray) -> np.ndarray | None:
    """``D_e[n] = min_a D_a[n]``, the worst case over every disk of ``scenario`` [m^2] at the
    UAV positions ``q_m`` (..., 2) [m]; None without adversaries."""
    disks = worst_case_disks(scenario)
    if not disks:
        return None
    return min_worst_case_squared_distance_m2(q_m, disks, scenario.altitude_m)


@dataclass(frozen=True)
class SlotRates:
    """Per-slot spectral efficiencies [bit/s/Hz], each an (N,) array.

    ``zeta`` is the greedy forwarded rate, ``buffer`` the data the UAV holds before each slot
    (in bit/Hz per second of slot, i.e. the same unit times slots), ``secrecy`` the per-slot
    worst-case secrecy ``max(zeta - R_e, 0)``.
    """

    r_b: np.ndarray
    r_u: np.ndarray
    r_e: np.ndarray
    zeta: np.ndarray
    buffer: np.ndarray
    secrecy: np.ndarray


def greedy_forwarding(r_b: np.ndarray, r_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Greedy information causality: ``zeta[n] = min(R_u[n], buffer before slot n)``.

    The buffer before slot n is ``sum_{j<n} (R_b[j] - zeta[j])``; returns (zeta, buffer).
    The recursion is sequential by nature and O(N).
    """
    zeta = np.zeros_like(r_u)
    buffer = np.zeros_like(r_u)
    held = 0.0
    for n in range(len(r_u)):
        buffer[n] = held
        zeta[n] = min(r_u[n], held)
        held += r_b[n] - zeta[n]
    return zeta, buffer


def slot_rates(scenario: Scenario, q_m: np.ndarray, p_b_W: np.ndarray, p_u_W: np.ndarray) -> SlotRates:
    """Exact per-slot rates of a plan; the BS sends in slots 1..N-1, the UAV forwards in 2..N."""
    s = scenario
    gamma = s.gamma_m2_per_W
    p_u = np.array(p_u_W, dtype=float)
    r_e = adversary_spectral_efficiency(q_m, p_u, worst_case_disks(s), s.altitude_m, gamma)
    r_u = spectral_efficiency(p_u, squared_distance_m2(q_m, s.user_m, s.altitude_m), gamma)
    if s.bs_m is None:  # the UAV is the source: it always has data
        r_b = np.zeros_like(r_u)
        zeta, buffer = r_u.copy(), np.full_like(r_u, np.inf)
    else:
        p_b = np.array(p_b_W, dtype=float)
        p_b[-1] = 0.0
        r_u[0] = 0.0
        r_e[0] = 0.0
        r_b = spectral_efficiency(p_b, squared_distance_m2(q_m, s.bs_m, s.altitude_m), gamma)
        zeta, buffer = greedy_forwarding(r_b, r_u)
    return SlotRates(r_b, r_u, r_e, zeta, buffer, np.maximum(zeta - r_e, 0.0))


@dataclass(frozen=True)
class PlanMetrics:
    """What a plan achieves under the true worst case, and how far it breaks each constraint.

    Rates are averages over the N slots in bit/s (bandwidth included). Violations are >= 0;
    0 means the constraint holds. ``speed_violation_mps`` checks ``v_min <= |v - wind| <= v_max``
    (air speeds) for the N slot velocities and the end velocity ``v[N] + a[N] dt`` (``= v[1]`` for
    a periodic mission).

    Energies [J], all on the air-relative velocities: ``energy_J`` under the scenario's own
    energy model (:attr:`planner.scenario.Scenario.energy_model`: ``ee_bit_per_J`` is secrecy over
    it), ``energy_bound_J`` the planner's bound of it (``|a|^2`` for the centripetal part),
    ``energy_paper_J`` the paper's model (``eta = 1``, free braking) and ``energy_floored_J`` no
    recovery (``eta = 0``, floored per sub-slot: :func:`planner.energy.substep_energies_J`).
    ``avg_speed_mps`` is the mean ground speed.
    """

    ee_bit_per_J: float
    secrecy_bits: float
    energy_J: float
    energy_bound_J: float
    energy_floored_J: float
    energy_paper_J: float
    avg_speed_mps: float
    avg_accel_mps2: float
    avg_power_W: float
    user_rate_bps: float
    adversary_rate_bps: float
    secrecy_rate_bps: float
    icc_max_violation_bits: float
    speed_violation_mps: float
    accel_violation_mps2: float
    kinematics_residual: float
    power_violation_W: float

    @property
    def flight_violation(self) -> float:
        """The largest violation of the flight constraints: kinematics residual [m or m/s], speed
        [m/s] and acceleration [m/s^2] limits (0 when the plan can be flown as planned)."""
        return max(self.kinematics_residual, self.speed_violation_mps, self.accel_violation_mps2)

    @property
    def energy_by_model_J(self) -> dict[str, float]:
        """The plan's energy under each reference model [J]: ``paper`` (eta = 1), ``floored`` (eta = 0)."""
        return {"paper": self.energy_paper_J, "floored": self.energy_floored_J}

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _power_violation_W(s: Scenario, traj: Trajectory) -> float:
    """Peak and average limits; averages over the slots in which each node transmits."""
    p_u = traj.p_u_W[s.forwarding_slots]
    worst = max(0.0, float(p_u.max()) - s.uav_peak_W, float(p_u.mean()) - s.uav_avg_W, -float(traj.p_u_W.min()))
    if s.has_bs:
        p_b = traj.p_b_W[:-1]
        worst = max(worst, float(p_b.max()) - s.bs_peak_W, float(p_b.mean()) - s.bs_avg_W, -float(traj.p_b_W.min()))
    return worst


def evaluate(traj: Trajectory, scenario: Scenario | None = None) -> PlanMetrics:
    """Judge a plan under ``scenario`` (default: its own) with exact rates and energy.

    Passing another scenario is how a non-robust plan is judged under the true worst case.
    """
    s = traj.scenario if scenario is None else scenario
    dt, bw = s.dt_s, s.bandwidth_Hz
    rates = slot_rates(s, traj.q_m, traj.p_b_W, traj.p_u_W)
    secrecy_bits = float(bw * dt * rates.secrecy.sum())
    model = s.energy_model
    # The velocity after the last slot: v[N+1] = v[1] closes a loop, else v[N] + a[N] dt.
    v_end = traj.v_mps[0] if s.periodic else traj.v_mps[-1] + dt * traj.a_mps2[-1]
    # Drag power, the kinetic term and the speed limits are air-relative (MODEL.md "Steady wind").
    v_air, v_end_air = s.air_velocity_mps(traj.v_mps), s.air_velocity_mps(v_end)
    energy = model.energy_J(v_air, traj.a_mps2, dt, v_end_air)
    energy_bound = model.energy_J(v_air, traj.a_mps2, dt, v_end_air, bound=True)
    speed = np.hypot(traj.v_mps[:, 0], traj.v_mps[:, 1])
    air_speed = np.hypot(v_air[:, 0], v_air[:, 1])
    # The speed limits hold for the end velocity too (it sets the kinetic term of E: unchecked, a
    # plan could end below v_min and count the kinetic energy it sheds as a gain).
    limited = np.append(air_speed, np.hypot(v_end_air[0], v_end_air[1]))
    accel = np.hypot(traj.a_mps2[:, 0], traj.a_mps2[:, 1])
    if s.has_bs:
        # The plan's own forwarding schedule against what the BS has delivered by then.
        delivered = np.concatenate([[0.0], np.cumsum(rates.r_b)[:-1]])
        icc = float(max(0.0, np.max(np.cumsum(traj.zeta) - delivered)) * bw * dt)
    else:
        icc = 0.0
    return PlanMetrics(
        ee_bit_per_J=secrecy_bits / energy if energy > 0 else float("nan"),
        secrecy_bits=secrecy_bits,
        energy_J=energy,
        energy_bound_J=energy_bound,
        energy_floored_J=model.with_eta(0.0).energy_J(v_air, traj.a_mps2, dt, v_end_air),
        energy_paper_J=energy if model.recovers_all else model.with_eta(1.0).energy_J(v_air, traj.a_mps2, dt, v_end_air),
        avg_speed_mps=float(speed.mean()),
        avg_accel_mps2=float(accel.mean()),
        avg_power_W=float(propulsion_power_W(v_air, traj.a_mps2, model.c1_kg_per_m, model.c2_kg_m3_per_s4, model.g_mps2).mean()),
        user_rate_bps=float(bw * rates.r_u.mean()),
        adversary_rate_bps=float(bw * rates.r_e.mean()),
        secrecy_rate_bps=float(bw * rates.secrecy.mean()),
        icc_max_violation_bits=icc,
        speed_violation_mps=float(max(0.0, (limited - s.v_max_mps).max(), (s.v_min_mps - limited).max())),
        accel_violation_mps2=float(max(0.0, (accel - s.a_max_mps2).max())),
        kinematics_residual=kinematics_residual_m(traj),
        power_violation_W=_power_violation_W(s, traj),
    )
