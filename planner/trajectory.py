"""A planned trajectory with its radio resources, and its JSON file format.

File format ``uavrelay.trajectory/1`` (CONTRACT.md "Trajectory JSON"): arrays of N entries, slot
n at index n-1; positions east/north/up of the scenario origin.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_write_text, parse_json_limited, read_text_limited
from .scenario import (MAX_DERIVED_NAME_CHARS, MAX_POSITION_M, MAX_SPEED_MPS, Scenario, ScenarioError, check_name,
                       scenario_from_dict, scenario_to_dict)
from .errors import InputError

__all__ = ["IterationRecord", "Trajectory", "TrajectoryError", "FORMAT", "KINEMATICS_TOLERANCE",
           "MAX_GROUND_SPEED_MPS", "kinematics_residuals", "kinematics_residual_m"]

FORMAT = "uavrelay.trajectory/1"

KINEMATICS_TOLERANCE = 1e-3
"""Largest kinematics residual [m for positions, m/s for velocities] a loaded trajectory may
have (:func:`kinematics_residual_m`). Every planner of the project writes plans whose residual is
at most 1.3e-11 (measured over 90 plans of every algorithm, N = 40..200, in the plan cache and
in run directories): the tolerance is eight orders above that and still far below anything a
flight could show, so a file whose positions contradict its velocities is refused instead of
flown and reported ok (issue 12)."""

MAX_GROUND_SPEED_MPS = 2 * MAX_SPEED_MPS
"""Largest ground speed [m/s] in a loaded trajectory: an airspeed up to
:data:`planner.scenario.MAX_SPEED_MPS` plus a wind below it. (Consistent kinematics alone do not
bound the speed: v, -v, v, ... with a = -2 v / dt stays in place.)"""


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
            shown = repr(got) if len(repr(got)) <= 80 else repr(got)[:80] + "..."
            raise TrajectoryError(f"{source}: field 'format' is {shown}, expected {FORMAT!r}")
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
            raw = d[key]
            if not isinstance(raw, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in raw):
                raise TrajectoryError(f"{source}: field '{key}' is not an array of numbers")
            try:
                values = np.asarray(raw, dtype=float)
            except (TypeError, ValueError, OverflowError):
                raise TrajectoryError(f"{source}: field '{key}' is not an array of numbers (finite doubles)") from None
            if values.shape != (scenario.slots,):
                raise TrajectoryError(f"{source}: field '{key}' is not an array of numbers of length N = "
                                      f"{scenario.slots} (shape {values.shape})")
            return values

        raw_history = d.get("history", [])
        if not isinstance(raw_history, list):
            raise TrajectoryError(f"{source}: field 'history' is a {type(raw_history).__name__}, expected a list of iteration records")
        records = []
        for i, h in enumerate(raw_history):
            records.append(_iteration_record(h, f"{source}: field 'history[{i}]'"))
        seconds = d.get("seconds", 0.0)
        if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not 0 <= seconds < math.inf:
            raise TrajectoryError(f"{source}: field 'seconds' = {seconds!r}, expected a finite number >= 0 [s]")
        seconds = float(seconds)
        converged = d.get("converged", True)
        if not isinstance(converged, bool):
            raise TrajectoryError(f"{source}: field 'converged' = {converged!r}, expected true or false")
        status = d.get("status", "optimal")
        if not isinstance(status, str) or len(status) > 1000:
            raise TrajectoryError(f"{source}: field 'status' = {status!r:.80}, expected a string (at most 1000 characters)")
        algorithm = check_name(d.get("algorithm", "unknown"), "algorithm", TrajectoryError, max_chars=MAX_DERIVED_NAME_CHARS,
                               what=f"{source}: field")

        dt = d.get("dt")
        if (isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt)
                or not math.isclose(float(dt), scenario.dt_s, rel_tol=1e-9)):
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
            traj = Trajectory(
                algorithm=algorithm,
                scenario=scenario,
                **arrays,
                history=tuple(records),
                converged=converged,
                status=status,
                seconds=seconds,
            )
        except TrajectoryError as exc:  # the dataclass's own checks (e.g. NaN), naming the field
            raise TrajectoryError(f"{source}: {exc}") from None
        check_loaded_kinematics(traj, source)
        return traj

    @staticmethod
    def load(path: str | Path) -> "Trajectory":
        """Read a trajectory JSON file; raises :class:`TrajectoryError` naming what is wrong."""
        p = Path(path)
        source = f"trajectory file '{p}'"
        data = parse_json_limited(read_text_limited(p, source, TrajectoryError), source, TrajectoryError)
        return Trajectory.from_json_dict(data, source=source)


_RECORD_NUMBERS = ("ee_bit_per_J", "lower_bound", "seconds", "secrecy_bits", "energy_J", "energy_bound_J")


def _iteration_record(h: Any, where: str) -> IterationRecord:
    """An :class:`IterationRecord` from its JSON table, each field's type checked (``where`` names it)."""
    if not isinstance(h, dict):
        raise TrajectoryError(f"{where} = {h!r:.80} is not an iteration record (a table)")
    for key in ("iteration", "ee_bit_per_J", "lower_bound", "seconds"):
        if key not in h:
            raise TrajectoryError(f"{where}: key '{key}' is missing")
    it = h["iteration"]
    if isinstance(it, bool) or not isinstance(it, int) or it < 0:
        raise TrajectoryError(f"{where}.iteration = {it!r:.80}, expected a whole number >= 0")
    for key in _RECORD_NUMBERS:
        v = h.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise TrajectoryError(f"{where}.{key} = {v!r:.80}, expected a number or null")
    if not isinstance(h.get("status", "optimal"), str):
        raise TrajectoryError(f"{where}.status = {h['status']!r:.80}, expected a string")
    return IterationRecord.from_dict(h)


def check_loaded_kinematics(traj: Trajectory, source: str = "trajectory") -> None:
    """Refuse (:class:`TrajectoryError`) a trajectory that cannot be a plan: a position beyond
    :data:`planner.scenario.MAX_POSITION_M`, a ground speed beyond :data:`MAX_GROUND_SPEED_MPS`,
    or kinematics whose residual (:func:`kinematics_residuals`) exceeds
    :data:`KINEMATICS_TOLERANCE`; the message names the slot, the residual and the tolerance."""
    q_abs = np.abs(traj.q_m)
    if q_abs.max(initial=0.0) > MAX_POSITION_M:
        n, axis = np.unravel_index(int(np.argmax(q_abs)), q_abs.shape)
        key = "xy"[axis]
        raise TrajectoryError(f"{source}: field '{key}' = {float(traj.q_m[n, axis])!r} at slot {n + 1}: positions must lie within "
                              f"{MAX_POSITION_M:g} m of the origin (planner.scenario.MAX_POSITION_M)")
    speed = np.hypot(traj.v_mps[:, 0], traj.v_mps[:, 1])
    if speed.max(initial=0.0) > MAX_GROUND_SPEED_MPS:
        n = int(np.argmax(speed))
        raise TrajectoryError(f"{source}: fields 'vx', 'vy': speed {speed[n]:.6g} m/s at slot {n + 1} exceeds "
                              f"{MAX_GROUND_SPEED_MPS:g} m/s (planner.trajectory.MAX_GROUND_SPEED_MPS)")
    rq, rv = kinematics_residuals(traj)
    worst_q = np.abs(rq).max(axis=1, initial=0.0) if len(rq) else np.zeros(0)
    worst_v = np.abs(rv).max(axis=1, initial=0.0) if len(rv) else np.zeros(0)
    worst = float(max(worst_q.max(initial=0.0), worst_v.max(initial=0.0)))
    if worst > KINEMATICS_TOLERANCE:
        if worst_q.max(initial=0.0) >= worst_v.max(initial=0.0):
            n, what = int(np.argmax(worst_q)), f"q[n+1] - q[n] - v[n] dt - a[n] dt^2/2 = {worst:.6g} m"
        else:
            n, what = int(np.argmax(worst_v)), f"v[n+1] - v[n] - a[n] dt = {worst:.6g} m/s"
        nxt = n + 2 if n + 1 < traj.scenario.slots else 1
        raise TrajectoryError(f"{source}: kinematics inconsistent: between slots {n + 1} and {nxt}, {what} exceeds the "
                              f"tolerance {KINEMATICS_TOLERANCE:g} (positions x, y must follow from vx, vy, ax, ay; MODEL.md)")


def kinematics_residual_m(traj: Trajectory) -> float:
    """Largest violation of the linear kinematics (and periodic closure) [m or m/s]: the largest
    magnitude in :func:`kinematics_residuals`."""
    rq, rv = kinematics_residuals(traj)
    return float(max(np.abs(rq).max(initial=0.0), np.abs(rv).max(initial=0.0)))


def kinematics_residuals(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """The residuals of the linear kinematics (MODEL.md), each (M, 2) east/north:
    ``q[n+1] - q[n] - v[n] dt - a[n] dt^2/2`` [m] and ``v[n+1] - v[n] - a[n] dt`` [m/s] for
    n = 1..N-1, plus the wrap-around from N to 1 when the scenario is periodic (M = N, else N - 1).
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
    return rq, rv
