"""The paper's power model along a flown path, and flight logs as tables (no drawing here).

The modelled power along a flight (:func:`modelled_power_along_flight`) is Zeng & Zhang 2017's
fixed-wing model (planner.energy) evaluated on the *flown* horizontal air-relative velocity and the time
derivative of the ground velocity, in three variants (MODEL.md "What the energy model leaves out"):

- ``paper_W``: ``P(v, a) = c1 |v|^3 + (c2/|v|)(1 + a_n^2 / g^2)`` with the scenario's c1, c2;
- ``floored_W``: the required thrust power with no recovery, ``max(P(v, a) + m a.v, 0)``
  (per logged step, as planner.energy.floored_energy_J integrates it);
- ``identified_W``: ``P(v, a)`` with the airframe's identified c1, c2 (``flight.identified``).

A flight log here is a table (pyarrow) with CONTRACT.md's columns, a mapping of name -> array, a
:class:`flight_sim.flight_log.FlightLog` or a Parquet path (:func:`as_table`); the velocities
and accelerations are its :class:`flight_sim.flown_track.FlownTrack`'s. The figures
(uavrelay.figures) and the Rerun recording (mavlink_bridge.recording) draw these series.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.energy import PowerCoefficients, propulsion_power_W, required_power_W
from planner.scenario import Scenario
from planner.trajectory import Trajectory

from .flight_log import FlightLogError
from .flown_track import FlownTrack, as_table, log_column, log_columns

__all__ = [
    "FlightLogError",
    "ModelledPower",
    "as_table",
    "log_column",
    "log_columns",
    "modelled_power_along_flight",
    "planned_power_at",
]


@dataclass(frozen=True)
class ModelledPower:
    """The paper's propulsion-power model along a flown path, each an (M,) array [W] at ``t_s`` [s].

    ``identified_W`` is None when no identified c1, c2 were given.
    """

    t_s: np.ndarray
    speed_mps: np.ndarray
    paper_W: np.ndarray
    floored_W: np.ndarray
    identified_W: np.ndarray | None


def modelled_power_along_flight(log: Any, scenario: Scenario, identified: PowerCoefficients | None = None) -> ModelledPower:
    """Zeng & Zhang 2017 eq. (7) on the flown horizontal air-relative velocity (see the module docstring).

    Each logged step is a slot: ``v[n] = (ve_mps - wind_east_mps, vn_mps - wind_north_mps)`` [m/s]
    (air-relative; a log without the wind columns is still air), ``dt[n] = t[n+1] - t[n]`` and
    the forward difference of the ground velocity ``a[n] = (v_g[n+1] - v_g[n]) / dt[n]`` [m/s^2] (the last step repeats the
    one before), as flight_sim.energy_meter.predict_energies takes them, so ``sum(P[n] dt[n])``
    over the steps is its energy. The floored power is per step
    ``max(P(v, a) + m a.(v + a dt/2), 0)`` (planner.energy.required_power_W, the
    summand of planner.energy.floored_energy_J; the scenario's
    mass ``m`` [kg]). ``identified``: the identified c1, c2 (a summary flight entry's
    ``identified.coefficients``, :class:`flight_sim.validation.DragFit`) or None. ``log`` is a flight log or its
    :class:`~flight_sim.flown_track.FlownTrack` (an older log without the wind columns: still air).
    """
    track = log if isinstance(log, FlownTrack) else FlownTrack.from_log(log)
    t = track.t_s
    if len(t) < 2:
        raise FlightLogError(f"flight log: column 't_s' must hold >= 2 strictly increasing times, got {len(t)} rows")
    v = track.air_velocity_mps
    a = np.vstack([track.acceleration_mps2, track.acceleration_mps2[-1:]])
    dt = np.append(track.step_s, track.step_s[-1])
    s = scenario
    paper = propulsion_power_W(v, a, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
    floored = np.maximum(required_power_W(v, a, dt, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2, s.mass_kg), 0.0)
    ident = None
    if identified is not None:
        ident = propulsion_power_W(v, a, identified.c1_kg_per_m, identified.c2_kg_m3_per_s4, s.g_mps2)
    return ModelledPower(t, np.hypot(v[:, 0], v[:, 1]), paper, floored, ident)


def planned_power_at(traj: Trajectory, t_s: np.ndarray) -> np.ndarray:
    """The plan's modelled power ``P(v[n], a[n])`` [W] at times ``t_s`` [s] (slot-wise constant).

    A periodic plan repeats every horizon T, so a flight of several laps is compared lap by lap.
    """
    s = traj.scenario
    power = propulsion_power_W(traj.v_mps, traj.a_mps2, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
    t = np.asarray(t_s, dtype=float)
    if s.periodic:
        t = np.mod(t, s.horizon_s)
    slot = np.clip((t // s.dt_s).astype(int), 0, s.slots - 1)
    return power[slot]
