"""Validation figures from flight logs: the paper's power model against what the airframe measured.

Inputs follow CONTRACT.md: a flight log is a table (pyarrow) with the contract's columns
(``t_s, ve_mps, vn_mps, thrust_power_W, drag_power_W, ...``), a flight entry is one element of
``summary.json``'s ``flights`` list. Figures are PNG files drawn with matplotlib's Agg canvas
(no pyplot, no global state: safe in worker processes) and written atomically.

The modelled power along a flight (:func:`modelled_power_along_flight`) is Zeng & Zhang 2017's
fixed-wing model (planner.energy) evaluated on the *flown* horizontal air-relative velocity and the time
derivative of the ground velocity, in three variants (MODEL.md "What the energy model leaves out"):

- ``paper_W``: ``P(v, a) = c1 |v|^3 + (c2/|v|)(1 + a_n^2 / g^2)`` with the scenario's c1, c2;
- ``floored_W``: the required thrust power with no recovery, ``max(P(v, a) + m a.v, 0)``
  (per logged step, as planner.energy.floored_energy_J integrates it);
- ``identified_W``: ``P(v, a)`` with the airframe's identified c1, c2 (``flight.identified``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from planner.energy import propulsion_power_W, required_power_W
from planner.figures import envelope
from planner.figures import new_figure as _new_figure
from planner.figures import save_figure
from planner.scenario import Scenario
from planner.trajectory import Trajectory

from .flight_log import COLUMNS, FlightLog, FlightLogError

__all__ = [
    "FlightLogError",
    "ModelledPower",
    "as_table",
    "log_column",
    "log_columns",
    "modelled_power_along_flight",
    "planned_power_at",
    "plot_power_along_flight",
    "plot_energy_predicted_vs_measured",
]

#: Measured power columns of the flight log, with the legend label each gets.
MEASURED_POWER_COLUMNS = {
    "thrust_power_W": "measured thrust power T.v",
    "drag_power_W": "measured drag power (incl. brake)",
    "shaft_power_W": "measured shaft power",
    "electrical_power_W": "measured electrical power",
    "brake_power_W": "measured brake share",
}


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


def modelled_power_along_flight(log: Any, scenario: Scenario, identified: Mapping[str, float] | None = None) -> ModelledPower:
    """Zeng & Zhang 2017 eq. (7) on the flown horizontal air-relative velocity (see the module docstring).

    Each logged step is a slot: ``v[n] = (ve_mps - wind_east_mps, vn_mps - wind_north_mps)`` [m/s]
    (air-relative; a log without the wind columns is still air), ``dt[n] = t[n+1] - t[n]`` and
    the forward difference of the ground velocity ``a[n] = (v_g[n+1] - v_g[n]) / dt[n]`` [m/s^2] (the last step repeats the
    one before), as flight_sim.energy_meter.predict_energies takes them, so ``sum(P[n] dt[n])``
    over the steps is its energy. The floored power is per step
    ``max(P(v, a) + m a.(v + a dt/2), 0)`` (planner.energy.required_power_W, the
    summand of planner.energy.floored_energy_J; the scenario's
    mass ``m`` [kg]). ``identified``: a mapping with ``c1`` [kg/m] and ``c2`` [kg m^3/s^4]
    (summary ``flight.identified``) or None.
    """
    log = as_table(log)
    t = log_column(log, "t_s")
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise FlightLogError(f"flight log: column 't_s' must hold >= 2 strictly increasing times, got {len(t)} rows")
    v = np.column_stack([log_column(log, "ve_mps"), log_column(log, "vn_mps")])
    dt = np.diff(t)
    a = np.diff(v, axis=0) / dt[:, None]
    a = np.vstack([a, a[-1:]])
    dt = np.append(dt, dt[-1])
    if "wind_east_mps" in log_columns(log):  # air-relative, as predict_energies (an older log: still air)
        v = v - np.column_stack([log_column(log, "wind_east_mps"), log_column(log, "wind_north_mps")])
    s = scenario
    paper = propulsion_power_W(v, a, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
    floored = np.maximum(required_power_W(v, a, dt, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2, s.mass_kg), 0.0)
    ident = None
    if identified is not None and identified.get("c1") is not None and identified.get("c2") is not None:
        ident = propulsion_power_W(v, a, float(identified["c1"]), float(identified["c2"]), s.g_mps2)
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


def plot_power_along_flight(
    log: Any,
    scenario: Scenario,
    path: str | Path,
    *,
    plan: Trajectory | None = None,
    identified: Mapping[str, float] | None = None,
    title: str = "",
) -> Path:
    """Modelled against measured power along a flight (PNG, 960 x 540 px).

    Upper panel: the measured thrust, drag, shaft and electrical power of the log (those present)
    and the model on the flown velocities (paper c1, c2; floored; identified c1, c2), plus the
    plan's own modelled power when ``plan`` is given. Lower panel: flown airspeed. All in W, m/s.
    """
    log = as_table(log)
    model = modelled_power_along_flight(log, scenario, identified)
    names = log_columns(log)
    fig, (ax, ax_v) = _new_figure(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    t = model.t_s

    def line(y: np.ndarray, *args: Any, **kw: Any) -> None:
        ax.plot(*envelope(t, y), *args, **kw)

    for col, label in MEASURED_POWER_COLUMNS.items():
        if col in names and col != "brake_power_W":
            line(log_column(log, col), lw=1.0, label=label)
    line(model.paper_W, "k--", lw=1.2, label="model P(v, a), paper c1 c2 (m a.v apart)")
    line(model.floored_W, "k:", lw=1.4, label="model P + m a.v, floored at 0 (no recovery)")
    if model.identified_W is not None:
        line(model.identified_W, color="tab:purple", ls="-.", lw=1.2, label="model, identified c1 c2")
    if plan is not None:
        slots = np.arange(t[0], t[-1] + plan.dt_s, plan.dt_s)  # one step per slot, repeated each lap
        ax.step(slots, planned_power_at(plan, slots), where="post", color="0.5", lw=0.8, label=f"plan {plan.algorithm}: P(v, a)")
    ax.set_ylabel("power [W]")
    ax.set_title(title or "Modelled against measured propulsion power along the flight")
    ax.legend(fontsize=7, ncols=2, loc="best")
    ax.grid(alpha=0.3)
    speed = log_column(log, "airspeed_mps") if "airspeed_mps" in names else model.speed_mps
    ax_v.plot(*envelope(t, speed), color="tab:blue", lw=1.0)
    ax_v.set_ylabel("airspeed [m/s]")
    ax_v.set_xlabel("simulated time [s]")
    ax_v.grid(alpha=0.3)
    return save_figure(fig, path)


def _label(entry: Mapping[str, Any], index: int) -> str:
    parts = [str(entry[k]) for k in ("plan", "aircraft", "mode") if entry.get(k)]
    return "\n".join(parts) if parts else f"flight {index + 1}"


def _num(x: Any) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(float(x)) else math.nan


def plot_energy_predicted_vs_measured(flights: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Energy of each flight predicted (model, floored, identified) against measured (PNG, 960 x 540).

    ``flights``: summary.json's ``flights`` entries (CONTRACT.md). Grouped bars per flight, in kJ:
    ``model_energy_J``, ``model_energy_floored_J``, ``model_energy_identified_J`` and the measured
    ``thrust_power`` and ``drag_power`` energies; a failed or not-tracked flight is drawn hatched and labelled so.
    """
    if not flights:
        raise ValueError("plot_energy_predicted_vs_measured: no flights given (summary 'flights' is empty)")
    series = [
        ("model (paper c1, c2)", lambda e: e.get("model_energy_J"), "0.25"),
        ("model floored", lambda e: e.get("model_energy_floored_J"), "0.55"),
        ("model identified", lambda e: e.get("model_energy_identified_J"), "tab:purple"),
        ("measured thrust power", lambda e: (e.get("measured_energy_J") or {}).get("thrust_power"), "tab:orange"),
        ("measured drag power", lambda e: (e.get("measured_energy_J") or {}).get("drag_power"), "tab:red"),
    ]
    fig, ax = _new_figure(margins={"bottom": 0.17})
    x = np.arange(len(flights))
    width = 0.8 / len(series)
    for k, (label, get, color) in enumerate(series):
        values = np.array([_num(get(e)) for e in flights]) / 1e3
        bars = ax.bar(x + (k - (len(series) - 1) / 2) * width, np.nan_to_num(values), width, label=label, color=color)
        for bar, e in zip(bars, flights):
            if str(e.get("status", "ok")) != "ok":
                bar.set_hatch("//")

    def mark(e: Mapping[str, Any]) -> str:
        status = str(e.get("status", "ok"))
        return "" if status == "ok" else "\n(not tracked)" if status.startswith("not tracked") else "\n(failed)"

    ax.set_xticks(x, [_label(e, i) + mark(e) for i, e in enumerate(flights)], fontsize=8)
    ax.set_ylabel("energy over the flight [kJ]")
    ax.set_title("Propulsion energy: the paper's model against the JSBSim measurement")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return save_figure(fig, path)
