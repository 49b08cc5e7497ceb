"""Fixed-wing propulsion power and energy (Zeng & Zhang 2017; MODEL.md "Conventions").

``P(v, a) = c1 |v|^3 + (c2 / |v|) (1 + (|a|^2 - (a.v)^2 / |v|^2) / g^2)``: parasitic power plus
induced power, the latter raised by the load factor of the centripetal acceleration. The
planner optimises the upper bound with ``|a|^2`` in place of the centripetal part.
Velocities and accelerations are (..., 2) arrays in m/s and m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from .errors import InputError

__all__ = [
    "FLOOR_SUBSTEPS",
    "PowerCoefficients",
    "EnergyModel",
    "propulsion_power_W",
    "propulsion_power_bound_W",
    "required_power_W",
    "mission_energy_J",
    "floored_energy_J",
    "substep_energies_J",
]

#: Sub-samples per slot on which a model without full recovery floors the required energy
#: (MODEL.md "Planning without free braking", effect 1: within a 0.6 s slot the kinetic power
#: ``m a.v(t)`` swings by ``m |a|^2 dt``, 150 W at 5 m/s^2, so one floor per slot lets a braking
#: half-slot cancel a thrusting one; k = 4 closed most of that gap on the probe).
FLOOR_SUBSTEPS = 4


def _speed(v_mps: np.ndarray) -> np.ndarray:
    v = np.asarray(v_mps, dtype=float)
    return np.hypot(v[..., 0], v[..., 1])


def propulsion_power_W(v_mps: np.ndarray, a_mps2: np.ndarray, c1: float, c2: float, g_mps2: float) -> np.ndarray:
    """Exact propulsion power of Zeng & Zhang 2017, eq. (7) [W].

    Parameters: velocity ``v_mps`` (..., 2) [m/s], acceleration ``a_mps2`` (..., 2) [m/s^2],
    ``c1`` [kg/m], ``c2`` [kg m^3/s^4], gravity ``g_mps2`` [m/s^2]. Only the acceleration
    normal to the velocity (the centripetal part) raises the induced power.
    """
    v = np.asarray(v_mps, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    speed = _speed(v)
    along = np.sum(a * v, axis=-1) / speed
    normal_sq = np.maximum(np.sum(a * a, axis=-1) - along**2, 0.0)
    return c1 * speed**3 + (c2 / speed) * (1.0 + normal_sq / g_mps2**2)


def propulsion_power_bound_W(v_mps: np.ndarray, a_mps2: np.ndarray, c1: float, c2: float, g_mps2: float) -> np.ndarray:
    """The planner's upper bound on :func:`propulsion_power_W`: ``|a|^2`` replaces the normal part [W]."""
    v = np.asarray(v_mps, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    speed = _speed(v)
    return c1 * speed**3 + (c2 / speed) * (1.0 + np.sum(a * a, axis=-1) / g_mps2**2)


def required_power_W(
    v_mps: np.ndarray, a_mps2: np.ndarray, dt_s: float | np.ndarray, c1: float, c2: float, g_mps2: float, mass_kg: float
) -> np.ndarray:
    """Thrust power the airframe needs over each slot, ``P(v, a) + m a.(v + a dt/2)`` [W] (may be negative).

    ``v`` (..., 2) [m/s] at the slot starts, ``a`` (..., 2) [m/s^2] constant over the slot,
    ``dt_s`` [s] a scalar or one per slot. The kinetic power ``m a.v`` is averaged over the slot,
    in which the velocity runs linearly from ``v`` to ``v + a dt``: ``dt`` times it is exactly the
    slot's change of kinetic energy, so the sum of ``dt`` times this power is
    :func:`mission_energy_J`, and :func:`floored_energy_J` floors it at zero. (``m a.v`` at the
    slot start would under-count each slot by ``m |a|^2 dt / 2``: 45 W on a 5 m/s^2 turn with
    dt = 0.6 s and m = 10 kg.) Negative values are energy the airframe sheds.
    """
    v = np.asarray(v_mps, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    dt = np.asarray(dt_s, dtype=float)[..., None]
    return propulsion_power_W(v, a, c1, c2, g_mps2) + mass_kg * np.sum(a * (v + 0.5 * dt * a), axis=-1)


def mission_energy_J(
    v_mps: np.ndarray,
    a_mps2: np.ndarray,
    dt_s: float,
    c1: float,
    c2: float,
    g_mps2: float,
    mass_kg: float,
    v_end_mps: np.ndarray | None = None,
    bound: bool = False,
) -> float:
    """Propulsion energy of a mission, ``E = dt sum_n P(v[n], a[n]) + m (|v_end|^2 - |v[1]|^2) / 2`` [J].

    ``v_end_mps`` is the velocity after the last slot (``v[N] + a[N] dt``) and defaults to it;
    for a periodic mission it equals ``v[1]`` and the kinetic term vanishes. The kinetic term is
    not divided by dt (MODEL.md item 5). ``bound=True`` uses the planner's upper bound on P.
    """
    v = np.asarray(v_mps, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    power = (propulsion_power_bound_W if bound else propulsion_power_W)(v, a, c1, c2, g_mps2)
    v_end = v[-1] + a[-1] * dt_s if v_end_mps is None else np.asarray(v_end_mps, dtype=float)
    kinetic = 0.5 * mass_kg * (float(v_end @ v_end) - float(v[0] @ v[0]))
    return float(dt_s * np.sum(power) + kinetic)


def floored_energy_J(
    v_mps: np.ndarray, a_mps2: np.ndarray, dt_s: float, c1: float, c2: float, g_mps2: float, mass_kg: float
) -> float:
    """Energy with no recovery, ``E_floor = dt sum_n max(P(v[n], a[n]) + m a[n].(v[n] + a[n] dt/2), 0)`` [J].

    The integral of :func:`mission_energy_J` lets the required thrust power
    (:func:`required_power_W`) go negative, which assumes the airframe gets back the kinetic
    energy it sheds; this is the prediction for an airframe that cannot (MODEL.md "What the
    energy model leaves out").
    """
    power = required_power_W(v_mps, a_mps2, dt_s, c1, c2, g_mps2, mass_kg)
    return float(dt_s * np.sum(np.maximum(power, 0.0)))


def substep_energies_J(v_mps: np.ndarray, a_mps2: np.ndarray, dt_s: float, c1: float, c2: float, g_mps2: float,
                       mass_kg: float, substeps: int = FLOOR_SUBSTEPS, bound: bool = False) -> np.ndarray:
    """The energy the propulsion must supply in each of ``substeps`` equal parts of every slot [J], shape (N, k).

    Sub-slot j of slot n (length ``h = dt / k``) needs ``E_nj = h P(v[n], a[n]) + K_nj`` with the
    exact kinetic increment ``K_nj = m (|v[n] + (j+1) h a[n]|^2 - |v[n] + j h a[n]|^2) / 2``: the
    drag power is the model's per-slot value (its discretisation), the velocity runs linearly
    through the slot. ``sum_j E_nj`` is the slot's ``dt`` x :func:`required_power_W` exactly, so
    flooring per sub-slot only ever adds energy (MODEL.md "Planning without free braking").
    ``bound=True`` uses the planner's bound on P (:func:`propulsion_power_bound_W`).
    """
    if not (isinstance(substeps, int) and substeps >= 1):
        raise InputError(f"substep_energies_J: substeps = {substeps!r}, expected a whole number >= 1")
    v = np.asarray(v_mps, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    h = dt_s / substeps
    power = (propulsion_power_bound_W if bound else propulsion_power_W)(v, a, c1, c2, g_mps2)
    # |v + j h a|^2 for j = 0..k, shape (N, k + 1)
    j = np.arange(substeps + 1) * h
    speed2 = (np.sum(v * v, axis=-1)[:, None] + 2.0 * np.sum(v * a, axis=-1)[:, None] * j
              + np.sum(a * a, axis=-1)[:, None] * j**2)
    return h * power[:, None] + 0.5 * mass_kg * np.diff(speed2, axis=1)


@dataclass(frozen=True)
class PowerCoefficients:
    """The two coefficients of Zeng & Zhang 2017's power law, eq. (7):
    ``P(v, a) = c1 |v|^3 + (c2 / |v|) (1 + a_n^2 / g^2)``.

    ``c1_kg_per_m`` [kg/m = W s^3/m^3] (parasitic drag, ``rho S CD0 / 2`` for a drag polar
    ``CD = CD0 + K CL^2``) and ``c2_kg_m3_per_s4`` [kg m^3/s^4 = W m/s] (induced drag,
    ``2 K W^2 / (rho S)``); both finite and > 0. The one form of a (c1, c2) pair between layers:
    an identification's fit, an airframe's drag polar, the coefficients of an :class:`EnergyModel`.
    """

    c1_kg_per_m: float
    c2_kg_m3_per_s4: float

    def __post_init__(self) -> None:
        for name in ("c1_kg_per_m", "c2_kg_m3_per_s4"):
            given = getattr(self, name)
            try:
                value = float(given)
            except (TypeError, ValueError):
                value = math.nan
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"power coefficients: {name} = {given!r}, expected a finite value > 0")
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class EnergyModel:
    """What the planner and the evaluator price a flight's propulsion energy with.

    ``c1_kg_per_m`` [kg/m] and ``c2_kg_m3_per_s4`` [kg m^3/s^4] of Zeng & Zhang's power law,
    ``mass_kg`` [kg] and ``g_mps2`` [m/s^2] for the kinetic and induced terms, and the recovery
    efficiency ``eta`` in [0, 1] of energy the airframe sheds: 1 is the paper's free braking (the
    required thrust energy may go negative and counts as recovered), 0 an airframe that cannot
    recover any (a speed brake, a propeller that cannot regenerate), anything between a
    regenerating propeller. With per-sub-slot energies ``E_nj`` (:func:`substep_energies_J`):

        E_eta = sum_nj [(1 - eta) max(E_nj, 0) + eta E_nj]        (MODEL.md "Planning without free braking")

    For ``eta = 1`` this is :func:`mission_energy_J` exactly (the kinetic term telescopes; the
    same function is used, so a paper-model plan's energy is unchanged bit for bit).
    Velocities given to it are air-relative (MODEL.md "Steady wind").
    """

    c1_kg_per_m: float
    c2_kg_m3_per_s4: float
    mass_kg: float
    g_mps2: float
    eta: float = 1.0
    substeps: int = FLOOR_SUBSTEPS

    def __post_init__(self) -> None:
        for name in ("c1_kg_per_m", "c2_kg_m3_per_s4", "mass_kg", "g_mps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"energy model: {name} = {value!r}, expected a finite value > 0")
        if not (math.isfinite(self.eta) and 0.0 <= self.eta <= 1.0):
            raise InputError(f"energy model: eta = {self.eta!r}, expected a recovery efficiency in [0, 1]")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise InputError(f"energy model: substeps = {self.substeps!r}, expected a whole number >= 1")

    @property
    def coefficients(self) -> PowerCoefficients:
        """Its c1, c2 as a :class:`PowerCoefficients`."""
        return PowerCoefficients(self.c1_kg_per_m, self.c2_kg_m3_per_s4)

    @property
    def recovers_all(self) -> bool:
        """True for the paper's model (``eta = 1``): shed energy comes back for free."""
        return self.eta == 1.0

    def with_eta(self, eta: float) -> "EnergyModel":
        """The same airframe priced with another recovery efficiency."""
        return EnergyModel(self.c1_kg_per_m, self.c2_kg_m3_per_s4, self.mass_kg, self.g_mps2, float(eta), self.substeps)

    def energy_J(self, v_air_mps: np.ndarray, a_mps2: np.ndarray, dt_s: float, v_end_air_mps: np.ndarray | None = None,
                 bound: bool = False) -> float:
        """``E_eta`` of the slots ``(v[n], a[n])`` (N, 2) [m/s, m/s^2] of length ``dt_s`` [s] [J].

        ``v_end_air_mps``: the velocity after the last slot (default ``v[N] + a[N] dt``); only the
        paper's model (``eta = 1``) uses it, through the telescoped kinetic term. For ``eta < 1``
        each slot's kinetic increment is its own (``v[n] -> v[n] + a[n] dt``), which equals the
        telescoped sum for kinematically consistent slots. ``bound=True``: the planner's bound on P.
        """
        args = (self.c1_kg_per_m, self.c2_kg_m3_per_s4, self.g_mps2, self.mass_kg)
        if self.recovers_all:
            return mission_energy_J(v_air_mps, a_mps2, dt_s, *args, v_end_mps=v_end_air_mps, bound=bound)
        e = substep_energies_J(v_air_mps, a_mps2, dt_s, *args, substeps=self.substeps, bound=bound)
        return float(np.sum((1.0 - self.eta) * np.maximum(e, 0.0) + self.eta * e))
