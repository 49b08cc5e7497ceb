"""``summary.json``: the figures of a run (CONTRACT.md "summary.json"), built from the evaluator.

The file's type and its one JSON codec are :class:`mavlink_bridge.run_summary.RunSummary`; here
are the builders that need the evaluator and the bound (:func:`plan_entry`, :func:`bound_entry`)
and the file's write and read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mavlink_bridge.run_summary import FORMAT, BoundEntry, EnergyModelRecord, PlanEntry, RunSummary
from planner.errors import InputError
from planner.evaluate import PlanMetrics, evaluate
from planner.files import atomic_write_text
from planner.trajectory import Trajectory

__all__ = ["FORMAT", "plan_entry", "bound_entry", "write_summary", "read_summary"]


def plan_entry(traj: Trajectory, metrics: PlanMetrics | None = None, ee_max_bit_per_J: float | None = None,
               cached: bool | None = None) -> PlanEntry:
    """One ``plans`` entry: CONTRACT.md's keys plus the floored energy and the ratio to the bound,
    ``energy_by_model_J`` (the plan under the paper's and the no-recovery model) and, for a plan
    priced without free braking, its ``energy_model``. ``ee_bit_per_J`` and ``energy_J`` are under
    the plan's own model. ``cached``: whether it came from the plan cache (None: not said)."""
    m = evaluate(traj) if metrics is None else metrics
    model = traj.scenario.energy_model
    return PlanEntry(
        metrics=m, converged=traj.converged, status=traj.status, iterations=traj.iterations, seconds=traj.seconds,
        # a flight-aware plan says what it was priced with (CONTRACT.md)
        energy_model=None if model.recovers_all else EnergyModelRecord(
            eta=model.eta, c1_kg_per_m=model.c1_kg_per_m, c2_kg_m3_per_s4=model.c2_kg_m3_per_s4,
            mass_kg=model.mass_kg, substeps=model.substeps),
        ratio_to_bound=m.ee_bit_per_J / ee_max_bit_per_J if ee_max_bit_per_J else None,
        cached=cached,
    )


def bound_entry(bound: Any) -> BoundEntry:
    """The ``bound`` part (:class:`planner.bound.Bound`): the best per-slot worst-case secrecy, the
    least propulsion power (and its speed) and the EE cap they imply."""
    x, y = (float(c) for c in bound.point_m)
    return BoundEntry(secrecy_se_max=bound.secrecy_se_max, ee_max_bit_per_J=bound.ee_max_bit_per_J, point_m=(x, y),
                      min_power_W=bound.min_power_W, min_power_speed_mps=bound.min_power_speed_mps)


def write_summary(path: str | Path, summary: RunSummary) -> None:
    """Write ``summary.json`` atomically (:meth:`RunSummary.to_json_text`)."""
    atomic_write_text(path, summary.to_json_text())


def read_summary(path: str | Path) -> RunSummary:
    """The typed summary of ``path``; unreadable, not JSON, another format or a bad key is one
    :class:`~planner.errors.InputError` line."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"summary '{path}': cannot be read ({exc.strerror or exc})") from None
    return RunSummary.from_json_text(text, where=f"summary '{path}'")
