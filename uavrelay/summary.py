"""``summary.json``: the figures of a run (CONTRACT.md "summary.json"), built from the evaluator."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from planner.errors import InputError
from planner.evaluate import PlanMetrics, evaluate
from planner.files import atomic_write_text
from planner.trajectory import Trajectory

__all__ = ["FORMAT", "plan_entry", "bound_entry", "json_clean", "write_summary", "read_summary"]

FORMAT = "uavrelay.summary/1"


def plan_entry(traj: Trajectory, metrics: PlanMetrics | None = None, ee_max_bit_per_J: float | None = None) -> dict[str, Any]:
    """One ``plans`` entry: CONTRACT.md's keys plus the floored energy and the ratio to the bound,
    ``energy_by_model_J`` (the plan under the paper's and the no-recovery model) and, for a plan
    priced without free braking, its ``energy_model``. ``ee_bit_per_J`` and ``energy_J`` are under
    the plan's own model."""
    m = evaluate(traj) if metrics is None else metrics
    entry: dict[str, Any] = {
        "ee_bit_per_J": m.ee_bit_per_J,
        "secrecy_bits": m.secrecy_bits,
        "energy_J": m.energy_J,
        "energy_bound_J": m.energy_bound_J,
        "energy_floored_J": m.energy_floored_J,
        "avg_speed_mps": m.avg_speed_mps,
        "avg_accel_mps2": m.avg_accel_mps2,
        "avg_power_W": m.avg_power_W,
        "user_rate_bps": m.user_rate_bps,
        "adversary_rate_bps": m.adversary_rate_bps,
        "secrecy_rate_bps": m.secrecy_rate_bps,
        "icc_max_violation_bits": m.icc_max_violation_bits,
        "speed_violation_mps": m.speed_violation_mps,
        "accel_violation_mps2": m.accel_violation_mps2,
        "kinematics_residual": m.kinematics_residual,
        "power_violation_W": m.power_violation_W,
        "converged": traj.converged,
        "status": traj.status,
        "iterations": traj.iterations,
        "seconds": traj.seconds,
    }
    entry["energy_by_model_J"] = m.energy_by_model_J
    model = traj.scenario.energy_model
    if not model.recovers_all:  # a flight-aware plan says what it was priced with (CONTRACT.md)
        entry["energy_model"] = {"eta": model.eta, "c1_kg_per_m": model.c1_kg_per_m,
                                 "c2_kg_m3_per_s4": model.c2_kg_m3_per_s4, "mass_kg": model.mass_kg,
                                 "substeps": model.substeps}
    if ee_max_bit_per_J:
        entry["ratio_to_bound"] = m.ee_bit_per_J / ee_max_bit_per_J
    return entry


def bound_entry(bound: Any) -> dict[str, Any]:
    """The ``bound`` part: the best per-slot worst-case secrecy, the least propulsion power (and its
    speed) and the EE cap they imply."""
    return {
        "secrecy_se_max": bound.secrecy_se_max,
        "ee_max_bit_per_J": bound.ee_max_bit_per_J,
        "point_m": [float(x) for x in bound.point_m],
        "min_power_W": bound.min_power_W,
        "min_power_speed_mps": bound.min_power_speed_mps,
    }


def json_clean(obj: Any) -> Any:
    """JSON has no NaN: write null for a missing or undefined number."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    return obj


def write_summary(path: str | Path, parts: dict[str, Any]) -> None:
    """Write ``summary.json`` atomically with the format tag and the given parts."""
    atomic_write_text(path, json.dumps(json_clean({"format": FORMAT, **parts}), indent=1))


def read_summary(path: str | Path) -> dict[str, Any]:
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if data.get("format") != FORMAT:
        raise InputError(f"summary file '{path}': format {data.get('format')!r}, expected {FORMAT!r}")
    return data
