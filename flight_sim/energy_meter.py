"""What a flight spent, measured five ways, and what the paper's model says it should have spent.

Measured (integrated by aircraft/systems/uav_energy_meter.xml at the simulation rate, except the
electrical energy, integrated here at the log rate):

- thrust power ``P_T = T . v_air = T V cos(alpha) cos(beta)`` (the thrust line is body x): the
  work the propeller's thrust does on the airframe in the air-mass frame, net: at closed throttle
  the windmilling propeller brakes (``P_T < 0``) and that counts against the rest; and its
  positive part ``max(P_T, 0)``, integrated separately: the work the propulsion supplied (the
  energy a flown EE divides by; JSBSim's motor cannot regenerate);
- aerodynamic drag power ``P_D = D V`` (all drag, the speed brake included) and the brake's share
  ``P_B = D_brake V``;
- shaft power: what the propeller absorbs from the motor (negative when it windmills);
- electrical power of the brushless motor from its three constants (Kv, R, I0), on the shaft
  torque ``Q = P_shaft / omega``: ``I = Q / Kt + I0`` with ``Kt = 60 / (2 pi Kv)`` [N m / A],
  back-EMF ``E = RPM / Kv``, ``P_el = (E + I R) I``: negative when the windmilling propeller
  drives the motor hard enough (regeneration). JSBSim 1.3.3's own motor current takes the
  absolute value of the torque, so it is not used.

Energy balance (work-energy theorem in the air-mass frame, steady or no wind, no turbulence):
``int P_T dt = int P_D dt + Delta(m V^2 / 2) + Delta(m g h)`` with JSBSim's effective gravity;
:func:`energy_balance_residual_J` returns the left side minus the right side. :mod:`flight_sim.fly`
evaluates it from the plan's start, after the wind's lead-in (or from the end of the wind's ramp-in
when a flight has none: while the air mass accelerates it cannot hold).

Predictions (MODEL.md): :func:`predict_energies` applies the paper's model, its floored form
and the model with identified coefficients to the *flown* horizontal air-relative velocities
(:class:`flight_sim.flown_track.FlownTrack`: ground velocity minus the wind that acted, MODEL.md
"Steady wind") and the flown accelerations, sampled at the log rate. Each log step k of length dt needs

    E_k = dt [P(v_air_k, a_k) + m a_k . (v_air_k + a_k dt / 2)]      (planner.energy.required_power_W)

with ``a_k = (v_{k+1} - v_k) / dt_k`` the acceleration of the ground velocity (``dt_k`` the step's
own length; the log is uniform, ``dt`` its first step). That is the exact
thrust work in the air-mass frame: ``T.v_air = D V + m a.v_air`` in level flight, with the lift
(normal to ``v_air``) carrying the part of ``m a`` normal to ``v_air``. Under a steady wind
``a_k`` is also the air-relative acceleration, the kinetic terms telescope to
``m (|v_air,end|^2 - |v_air,0|^2) / 2`` and ``sum_k E_k`` is :func:`planner.energy.mission_energy_J`
on the air-relative track (in still air: on the ground track, as before); while the wind changes
(the ramp-in after trim, in the lead-in or in a flight without one; gusts) the air mass accelerates and only this form counts the work the
thrust really does. The floored form is ``sum_k max(E_k, 0)`` (:func:`planner.energy.floored_energy_J`).

The split of these energies by flight segment (straight, turn, accelerating, decelerating) is
:func:`flight_sim.validation.energy_breakdown`, the one implementation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planner.energy import EnergyModel, PowerCoefficients, required_power_W, substep_energies_J
from planner.scenario import Scenario

from .flown_track import FlownTrack

if TYPE_CHECKING:  # an annotation only: uavrelay.figures (through flight_sim.modelled_power) imports this module without JSBSim
    from .jsbsim_boundary import AirframeParams

__all__ = [
    "MeasuredEnergy",
    "EnergyPredictions",
    "model_energy_on_track_J",
    "electrical_power_W",
    "energy_balance_residual_J",
    "predict_energies",
    "trapezoid_J",
]


@dataclass(frozen=True)
class MeasuredEnergy:
    """Energies of one flight [J] and the balance check's terms.

    ``thrust_power_J`` is the net thrust work ``int T.v_air dt``, ``thrust_positive_J`` the work
    of its positive part ``int max(T.v_air, 0) dt`` (>= the net; the difference is the
    windmilling propeller's braking).
    """

    thrust_power_J: float
    thrust_positive_J: float
    drag_power_J: float
    shaft_J: float
    electrical_J: float
    brake_J: float
    kinetic_change_J: float
    potential_change_J: float

    @property
    def balance_residual_J(self) -> float:
        """``thrust - drag - dK - dU`` [J] (0 for a perfect meter)."""
        return energy_balance_residual_J(self.thrust_power_J, self.drag_power_J, self.kinetic_change_J, self.potential_change_J)

    def contract_dict(self) -> dict[str, float]:
        """CONTRACT.md's ``measured_energy_J``: thrust_power (net), drag_power (brake included), shaft,
        electrical, brake; and ``thrust_positive`` (the positive thrust work, an addition)."""
        return {"thrust_power": self.thrust_power_J, "drag_power": self.drag_power_J, "shaft": self.shaft_J,
                "electrical": self.electrical_J, "brake": self.brake_J, "thrust_positive": self.thrust_positive_J}


@dataclass(frozen=True)
class EnergyPredictions:
    """The paper's model on the flown kinematics [J]; ``identified_J`` is None without c1, c2."""

    model_J: float
    floored_J: float
    identified_J: float | None


def trapezoid_J(t_s: np.ndarray, power_W: np.ndarray) -> float:
    """``int P dt`` by the trapezoidal rule [J]."""
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(power_W, dtype=float)
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))


def electrical_power_W(shaft_power_W: np.ndarray, rpm: np.ndarray, params: AirframeParams) -> np.ndarray:
    """Brushless motor input power from shaft power and speed, three-constant model (module docstring) [W]."""
    p = np.asarray(shaft_power_W, dtype=float)
    r = np.asarray(rpm, dtype=float)
    omega = r * (2.0 * math.pi / 60.0)
    torque = np.where(omega > 1.0, p / np.maximum(omega, 1.0), 0.0)
    kt = 60.0 / (2.0 * math.pi * params.kv_rpm_per_volt)
    current = torque / kt + params.noload_current_A
    emf = r / params.kv_rpm_per_volt
    return (emf + current * params.resistance_ohm) * current


def energy_balance_residual_J(thrust_J: float, drag_J: float, kinetic_change_J: float, potential_change_J: float) -> float:
    """``int P_T - int P_D - dK - dU`` [J]: the energy meter's closure error."""
    return float(thrust_J - drag_J - kinetic_change_J - potential_change_J)


def predict_energies(track: FlownTrack, scenario: Scenario, identified: PowerCoefficients | None = None) -> EnergyPredictions:
    """The paper's model, floored model and identified model on a flown track's air-relative velocities [J].

    The track's steps (:class:`~flight_sim.flown_track.FlownTrack`: air-relative velocity at each
    step start, ground velocity's acceleration; uniform steps ``dt``, the first) give
    ``model_J = sum_k E_k``, ``floored_J = sum_k max(E_k, 0)`` (module docstring). Mass, gravity
    and c1, c2 are the scenario's (the paper's); ``identified`` replaces c1, c2 for the third
    figure (None: ``identified_J`` is None). A track of fewer than 3 rows predicts 0 J.
    """
    if len(track) < 3:
        return EnergyPredictions(0.0, 0.0, None if identified is None else 0.0)
    dt, v_air, a = float(track.step_s[0]), track.step_air_velocity_mps, track.acceleration_mps2
    s = scenario
    step_J = dt * required_power_W(v_air, a, dt, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2, s.mass_kg)
    ident = None
    if identified is not None:
        ident = float(np.sum(dt * required_power_W(v_air, a, dt, identified.c1_kg_per_m, identified.c2_kg_m3_per_s4,
                                                   s.g_mps2, s.mass_kg)))
    return EnergyPredictions(float(np.sum(step_J)), float(np.sum(np.maximum(step_J, 0.0))), ident)


def model_energy_on_track_J(track: FlownTrack, model: EnergyModel) -> float | None:
    """An energy model (:class:`planner.energy.EnergyModel`) evaluated on a flown track [J].

    The track's steps are slots (air-relative velocities, the wind that acted taken off; uniform
    steps ``dt``, the first); each step's energy is floored per sub-step as the model says, and the
    recovered share ``eta`` counted back: ``sum_kj (1 - eta) max(E_kj, 0) + eta E_kj``. For the
    paper's model (``eta = 1``) this is the sum of the steps' required energies, i.e. the flight's
    ``model_energy_J`` when the model's c1, c2 are the plan's. None for a track of fewer than 3 rows.
    """
    if len(track) < 3:
        return None
    dt, v_air, a = float(track.step_s[0]), track.step_air_velocity_mps, track.acceleration_mps2
    args = (model.c1_kg_per_m, model.c2_kg_m3_per_s4, model.g_mps2, model.mass_kg)
    if model.recovers_all:
        return float(np.sum(dt * required_power_W(v_air, a, dt, *args)))
    e = substep_energies_J(v_air, a, dt, *args, substeps=model.substeps)
    return float(np.sum((1.0 - model.eta) * np.maximum(e, 0.0) + model.eta * e))
