"""The flown track: what a flight log says about how the airframe moved, derived once.

:meth:`FlownTrack.from_log` takes a flight log (a :class:`flight_sim.flight_log.FlightLog`, a
pyarrow Table or a mapping of name -> array with CONTRACT.md's columns, or a Parquet path:
:func:`as_table`) and derives, in one place, what the energy meter, the validation, the figures
and the Rerun recording evaluate the model on (MODEL.md "Steady wind"):

- the ground velocity ``v_g = (ve_mps, vn_mps)`` and the wind that acted ``w = (wind_east_mps,
  wind_north_mps)`` (zeros for a log without the wind columns: still air), hence the air-relative
  velocity ``v = v_g - w`` [m/s], (M, 2) east/north;
- per step k (from ``t_k`` to ``t_{k+1}``, ``dt_k = t_{k+1} - t_k``) the ground velocity's
  acceleration ``a_k = (v_g,{k+1} - v_g,k) / dt_k`` [m/s^2], (M-1, 2) (under a steady wind also
  the air-relative acceleration), and its along-track ``a_t = a.v/|v|`` and signed normal
  ``a_n = (v x a)/|v|`` parts relative to the air-relative velocity at the step start
  (positive: turning left), :func:`along_normal_mps2`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .flight_log import COLUMNS, FlightLog, FlightLogError

__all__ = ["FlownTrack", "along_normal_mps2", "as_table", "log_column", "log_columns"]


def as_table(log: Any) -> Any:
    """A flight log as a table: a Parquet path is read (pyarrow), a FlightLog converted with
    ``to_table()``; a pyarrow Table or a mapping of name -> array is returned as is."""
    if isinstance(log, (str, Path)):
        import pyarrow.parquet as pq

        try:
            return pq.read_table(log)
        except (OSError, ValueError) as exc:
            raise FlightLogError(f"flight log '{log}': cannot read it as Parquet ({exc})") from None
    if not hasattr(log, "column_names") and not isinstance(log, Mapping) and hasattr(log, "to_table"):
        return log.to_table()
    return log


def log_columns(log: Any) -> list[str]:
    """Column names of a flight log: a pyarrow Table, a mapping of name -> array, or an object
    with ``to_table()`` (flight_sim.flight_log.FlightLog)."""
    if hasattr(log, "column_names"):
        return list(log.column_names)
    if isinstance(log, Mapping):
        return list(log.keys())
    if isinstance(log, FlightLog):
        return list(COLUMNS)  # its columns are fixed: no table built just to read the names
    if hasattr(log, "to_table"):
        return list(log.to_table().column_names)
    raise FlightLogError(f"flight log: a {type(log).__name__} is not a table (expected a pyarrow Table, a mapping or a FlightLog)")


def log_column(log: Any, name: str) -> np.ndarray:
    """One column of a flight log (see :func:`log_columns` for the accepted kinds) as float64.

    Raises :class:`FlightLogError` naming the missing column and the columns present.
    """
    names = log_columns(log)
    if name not in names:
        raise FlightLogError(f"flight log: column '{name}' is missing (CONTRACT.md 'Flight log columns'); present: {', '.join(names)}")
    col = getattr(log, name) if not hasattr(log, "column_names") and not isinstance(log, Mapping) else log[name]
    if hasattr(col, "to_numpy"):
        col = col.to_numpy()
    return np.asarray(col, dtype=float)


def along_normal_mps2(v_mps: np.ndarray, a_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Along-track ``a.v/|v|`` and signed normal ``(v x a)/|v|`` (positive: turning left) [m/s^2]
    of velocities ``v_mps`` and accelerations ``a_mps2``, both (m, 2) east/north (``|v|`` floored at 1e-9 m/s)."""
    v = np.asarray(v_mps, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    speed = np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-9)
    along = (a[:, 0] * v[:, 0] + a[:, 1] * v[:, 1]) / speed
    normal = (v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / speed
    return along, normal


@dataclass(frozen=True, eq=False)
class FlownTrack:
    """A flown track (module docstring), M logged rows, M >= 0, times strictly increasing.

    ``t_s`` (M,) [s]; ``position_enu_m`` (M, 3) east/north/up of the scenario origin [m], None when
    the log has no positions; ``ground_velocity_mps``, ``wind_mps`` and ``air_velocity_mps``
    (M, 2) east/north [m/s]; ``airspeed_mps`` (M,) the logged true airspeed (JSBSim's, vertical
    motion included), ``|air_velocity_mps|`` for a log without it; ``groundspeed_mps`` (M,) the
    logged one, else ``|ground_velocity_mps|``. Per step (M-1 of them): ``step_s`` [s],
    ``acceleration_mps2`` (M-1, 2), ``along_acceleration_mps2`` and ``normal_acceleration_mps2``
    (M-1,) [m/s^2].
    """

    t_s: np.ndarray
    position_enu_m: np.ndarray | None
    ground_velocity_mps: np.ndarray
    wind_mps: np.ndarray
    air_velocity_mps: np.ndarray
    airspeed_mps: np.ndarray
    groundspeed_mps: np.ndarray
    step_s: np.ndarray
    acceleration_mps2: np.ndarray
    along_acceleration_mps2: np.ndarray
    normal_acceleration_mps2: np.ndarray

    @classmethod
    def from_log(cls, log: Any) -> "FlownTrack":
        """The track of a flight log (any kind :func:`as_table` takes; a FlightLog is read as it is).

        Needs ``t_s``, ``ve_mps`` and ``vn_mps``; raises :class:`FlightLogError` naming a missing
        column, or for times that do not strictly increase.
        """
        if not isinstance(log, FlightLog):
            log = as_table(log)
        names = log_columns(log)
        t = log_column(log, "t_s")
        steps = np.diff(t)
        if np.any(~(steps > 0)):
            raise FlightLogError(f"flight log: column 't_s' must increase strictly, but a step of {steps.min():.6g} s is in it")
        v_g = np.column_stack([log_column(log, "ve_mps"), log_column(log, "vn_mps")])
        if "wind_east_mps" in names and "wind_north_mps" in names:
            w = np.column_stack([log_column(log, "wind_east_mps"), log_column(log, "wind_north_mps")])
        else:
            w = np.zeros_like(v_g)
        v = v_g - w
        a = np.diff(v_g, axis=0) / steps[:, None]
        along, normal = along_normal_mps2(v[:-1], a)
        has_position = all(c in names for c in ("east_m", "north_m", "up_m"))
        position = np.column_stack([log_column(log, c) for c in ("east_m", "north_m", "up_m")]) if has_position else None
        airspeed = log_column(log, "airspeed_mps") if "airspeed_mps" in names else np.hypot(v[:, 0], v[:, 1])
        groundspeed = log_column(log, "groundspeed_mps") if "groundspeed_mps" in names else np.hypot(v_g[:, 0], v_g[:, 1])
        return cls(t_s=t, position_enu_m=position, ground_velocity_mps=v_g, wind_mps=w, air_velocity_mps=v,
                   airspeed_mps=airspeed, groundspeed_mps=groundspeed, step_s=steps, acceleration_mps2=a,
                   along_acceleration_mps2=along, normal_acceleration_mps2=normal)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def step_air_velocity_mps(self) -> np.ndarray:
        """The air-relative velocity at each step's start, (M-1, 2) [m/s]: the slots the energy model prices."""
        return self.air_velocity_mps[:-1]
