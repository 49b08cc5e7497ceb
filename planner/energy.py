"""Fixed-wing propulsion power and energy (Zeng & Zhang 2017; MODEL.md "Conventions").

``P(v, a) = c1 |v|^3 + (c2 / |v|) (1 + (|a|^2 - (a.v)^2 / |v|^2) / g^2)``: parasitic power plus
induced power, the latter raised by the load factor of the centripetal acceleration. The
planner optimises the upper bound with ``|a|^2`` in place of the centripetal part.
Velocities and accelerations are (..., 2) arrays in m/s and m/s^2.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "propulsion_power_W",
    "propulsion_power_bound_W",
    "required_power_W",
    "mission_energy_J",
    "floored_energy_J",
]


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
