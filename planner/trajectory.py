"""A planned trajectory with its radio resources, and its JSON file format.

File format ``uavrelay.trajectory/1`` (CONTRACT.md "Trajectory JSON"): arrays of N entries, slot
n at index n-1; positions east/north/up of the scenario origin.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_write_text
from .scenario import Scenario, ScenarioError, scenario_from_dict, scenario_to_dict
from .errors import InputError

__all__ = ["IterationRecord", "Trajectory", "TrajectoryError", "FORMAT", "kinematics_residual_m"]

FORMAT = "uavrelay.trajectory/1"


class TrajectoryError(InputError):
    """A trajectory file or array is malformed; the message says which field and why."""


@dataclass(frozen=True)
class IterationRecord:
    """One iterate of an SCA algorithm: exact objective, its convex lower bound, energy, time."""

    iteration: int
    ee_bit_per_J: float
    lower_bound: float
    seconds: float
    secrecy_bits: float = math.nan
    energy_J: float = math.nan
    energy_bound_J: float = math.nan
    status: str = "optimal"

    def to_dict(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "IterationRecord":
        known = {k: (math.nan if v is None else v) for k, v in d.items() if k in IterationRecord.__dataclass_fields__}
        return IterationRecord(**known)


@dataclass(frozen=True)
class Trajectory:
    """A plan: UAV kinematics per slot and the transmit powers and forwarding rates.

    Shapes: ``q_m``, ``v_mps``, ``a_mps2`` are (N, 2) east/north; ``p_b_W``, ``p_u_W``, ``zeta``
    are (N,). ``zeta`` is the forwarded spectral efficiency [bit/s/Hz] the plan intends in each
    slot. Kinematics follow MODEL.md: ``q[n+1] = q[n] + v[n] dt + a[n] dt^2/2``,
    ``v[n+1] = v[n] + a[n] dt``.
    """

    algorithm: str
    scenario: Scenario
    q_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    p_b_W: np.ndarray
    p_u_W: np.ndarray
    zeta: np.ndarray
    history: tuple[IterationRecord, ...] = ()
    converged: bool = True
    status: str = "optimal"
    seconds: float = 0.0

    def __post_init__(self) -> None:
        n = self.scenario.slots
        for name, shape in (("q_m", (n, 2)), ("v_mps", (n, 2)), ("a_mps2", (n, 2)), ("p_b_W", (n,)), ("p_u_W", (n,)), ("zeta", (n,))):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != shape:
                raise TrajectoryError(f"trajectory field '{name}': shape {arr.shape}, expected {shape} (N = {n} slots)")
            if not np.all(np.isfinite(arr)):
                raise TrajectoryError(f"trajectory field '{name}': holds NaN or infinite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def dt_s(self) -> float:
        return self.scenario.dt_s

    @property
    def t_s(self) -> np.ndarray:
        """Start time of each slot [s]."""
        return np.arange(self.scenario.slots) * self.dt_s

    @property
    def iterations(self) -> int:
        return len(self.history)

    def replace(self, **changes: Any) -> "Trajectory":
        values = {f: getattr(self, f) for f in self.__dataclass_fields__}
        values.update(changes)
        return Trajectory(**values)

    # -- JSON --------------------------------------------------------------------------------
    def to_json_dict(self) -> dict[str, Any]:
        z = np.full(self.scenario.slots, self.scenario.altitude_m)
        return {
            "format": FORMAT,
            "algorithm": self.algorithm,
            "scenario": scenario_to_dict(self.scenario),
            "dt": self.dt_s,
            "t": self.t_s.tolist(),
            "x": self.q_m[:, 0].tolist(),
            "y": self.q_m[:, 1].tolist(),
            "z": z.tolist(),
            "vx": self.v_mps[:, 0].tolist(),
            "vy": self.v_mps[:, 1].tolist(),
            "ax": self.a_mps2[:, 0].tolist(),
            "ay": self.a_mps2[:, 1].tolist(),
            "p_b": self.p_b_W.tolist(),
            "p_u": self.p_u_W.tolist(),
            "zeta": self.zeta.tolist(),
            "converged": self.converged,
            "status": self.status,
            "seconds": self.seconds,
            "history": [h.to_dict() for h in self.history],
        }

    def save(self, path: str | Path) -> None:
        """Write the trajectory JSON atomically."""
        atomic_write_text(path, json.dumps(self.to_json_dict(), indent=1))

    @staticmethod
    def from_json_dict(d: dict[str, Any], source: str = "trajectory") -> "Trajectory":
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            got = d.get("format") if isinstance(d, dict) else type(d).__name__
            raise TrajectoryError(f"{source}: field 'format' is {got!r}, expected {FORMAT!r}")
        if "scenario" not in d:
            raise TrajectoryError(f"{source}: field 'scenario' is missing")
        if not isinstance(d["scenario"], dict):
            raise TrajectoryError(f"{source}: field 'scenario' is a {type(d['scenario']).__name__}, expected a table")
        try:
            scenario = scenario_from_dict(d["scenario"])
        except ScenarioError as exc:
            raise TrajectoryError(f"{source}: embedded {exc}") from None

        def arr(key: str) -> np.ndarray:
            if key not in d:
                raise TrajectoryError(f"{source}: field '{key}' is missing")
            try:
                values = np.asarray(d[key], dtype=float)
            except (TypeError, ValueError):
                raise TrajectoryError(f"{source}: field '{key}' is not an array of numbers") from None
            if values.shape != (scenario.slots,):
                raise TrajectoryError(f"{source}: field '{key}' is not an array of numbers of length N = "
                                      f"{scenario.slots} (shape {values.shape})")
            return values

        raw_history = d.get("history", [])
        if not isinstance(raw_history, list):
            raise TrajectoryError(f"{source}: field 'history' is a {type(raw_history).__name__}, expected a list of iteration records")
        records = []
        for i, h in enumerate(raw_history):
            try:
                records.append(IterationRecord.from_dict(h))
            except (AttributeError, TypeError) as exc:  # not a table, or a required key missing
                raise TrajectoryError(f"{source}: field 'history[{i}]' = {h!r} is not an iteration record ({exc})") from None
        try:
            seconds = float(d.get("seconds", 0.0))
        except (TypeError, ValueError):
            raise TrajectoryError(f"{source}: field 'seconds' = {d.get('seconds')!r}, expected a number [s]") from None

        dt = d.get("dt")
        if not isinstance(dt, (int, float)) or not math.isclose(float(dt), scenario.dt_s, rel_tol=1e-9):
            raise TrajectoryError(f"{source}: field 'dt' = {dt!r} does not match the scenario's T/N = {scenario.dt_s}")
        arrays = dict(
            q_m=np.column_stack([arr("x"), arr("y")]),
            v_mps=np.column_stack([arr("vx"), arr("vy")]),
            a_mps2=np.column_stack([arr("ax"), arr("ay")]),
            p_b_W=arr("p_b"),
            p_u_W=arr("p_u"),
            zeta=arr("zeta"),
        )
        try:
            return Trajectory(
                algorithm=str(d.get("algorithm", "unknown")),
                scenario=scenario,
                **arrays,
                history=tuple(records),
                converged=bool(d.get("converged", True)),
                status=str(d.get("status", "optimal")),
                seconds=seconds,
            )
        except TrajectoryError as exc:  # the dataclass's own checks (e.g. NaN), naming the field
            raise TrajectoryError(f"{source}: {exc}") from None

    @staticmethod
    def load(path: str | Path) -> "Trajectory":
        """Read a trajectory JSON file; raises :class:`TrajectoryError` naming what is wrong."""
        p = Path(path)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise TrajectoryError(f"trajectory file '{p}': not found") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise TrajectoryError(f"trajectory file '{p}': not valid JSON: {exc}") from None
        return Trajectory.from_json_dict(data, source=f"trajectory file '{p}'")


def kinematics_residual_m(traj: Trajectory) -> float:
    """Largest violation of the linear kinematics (and periodic closure) [m or m/s].

    ``q[n+1] - q[n] - v[n] dt - a[n] dt^2/2`` and ``v[n+1] - v[n] - a[n] dt`` for n = 1..N-1,
    plus the wrap-around from N to 1 when the scenario is periodic.
    """
    dt = traj.dt_s
    q, v, a = traj.q_m, traj.v_mps, traj.a_mps2
    q_next, v_next = q[1:], v[1:]
    if traj.scenario.periodic:
        q_next = np.vstack([q_next, q[:1]])
        v_next = np.vstack([v_next, v[:1]])
    m = len(q_next)
    rq = q_next - q[:m] - v[:m] * dt - a[:m] * dt**2 / 2
    rv = v_next - v[:m] - a[:m] * dt
    return float(max(np.abs(rq).max(initial=0.0), np.abs(rv).max(initial=0.0)))
