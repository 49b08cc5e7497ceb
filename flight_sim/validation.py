"""What ``uavrelay validate`` reports about flown plans: pure functions over flight results.

Nothing here runs JSBSim; every function takes finished :class:`~flight_sim.fly.FlightResult`\\ s,
plans (:class:`planner.trajectory.Trajectory`) and identifications
(:class:`~flight_sim.identify.Identification`) and returns a frozen dataclass (written to
``summary.json`` by :mod:`planner.records`), so the pipeline only calls them. MODEL.md "What the energy model leaves
out" is the subject; the functions are:

- :func:`energy_breakdown`: measured energy (thrust, drag, brake, shaft, electrical power) against
  the paper's model, its floored form and the model with identified c1, c2, split by flight
  segment (straight, turn, accelerating, decelerating; :func:`classify_segments`), and how much of
  the gap between measured thrust energy and the model is braking the model assumed free.
- :func:`timing_error`: along-track lag of the flown position behind the scheduled point
  (tracking mode).
- :func:`stall_check`: the slots where a plan asks for less than the stall speed times a margin.
- :func:`airframe_scenario`: the scenario re-parameterised for an identified airframe (its c1,
  c2, mass and gravity, ``v_min`` = margin x stall speed, ``v_max`` capped at its envelope), to
  re-plan for it.
- :func:`ee_ranking`: each plan's energy efficiency as the model predicts it and as measured in
  flight, and whether the two orders agree (Kendall tau).
- :func:`flight_entry`: one CONTRACT.md ``flight`` / ``flights`` entry (a :class:`FlightEntry`;
  its fields, and those of the records it holds, are ``summary.json``'s keys: :mod:`planner.records`).

Per-step energies (the breakdown's unit of account). A log of ``n`` rows at times ``t_0..t_{n-1}``
(uniform step ``dt``, :mod:`flight_sim.fly` logs at the guidance rate) has ``n - 1`` steps; step k
runs from ``t_k`` to ``t_{k+1}``. On the flown horizontal air-relative velocities
``v_k = (ve - wind_east, vn - wind_north)`` (MODEL.md "Steady wind"; in still air the ground
velocities) with ``a_k`` the acceleration of the ground velocity ``(v_g,{k+1} - v_g,k) / dt``
(:class:`flight_sim.flown_track.FlownTrack`, as
:func:`flight_sim.energy_meter.predict_energies`; under a steady wind it is also the
air-relative acceleration):

    model_k    = dt [P(v_k, a_k) + m a_k . (v_k + a_k dt / 2)]      (required thrust power)
    floored_k  = max(model_k, 0)                                     (no energy recovery)
    credited_k = max(-model_k, 0)                                    (what the model gets back)

``P`` is MODEL.md's exact propulsion power (:func:`planner.energy.propulsion_power_W`;
``model_k / dt`` is :func:`planner.energy.required_power_W`). Under a steady wind (or none) the
kinetic term ``m a_k . (v_k + a_k dt/2) dt`` is exactly ``m (|v_{k+1}|^2 - |v_k|^2) / 2``, so
``sum_k model_k`` equals :func:`planner.energy.mission_energy_J` (with ``v_end`` the last logged
velocity); ``sum_k floored_k`` equals :func:`planner.energy.floored_energy_J`; hence
``floored - model = credited`` exactly. Measured step energies are the trapezoid of the logged
powers over the step (``sum`` = :func:`flight_sim.energy_meter.trapezoid_J`); they differ slightly
from the meter's totals (integrated by JSBSim at the simulation rate), and the breakdown reports
that difference (``log_vs_meter_pct``).

Segment thresholds (:func:`classify_segments`; on accelerations smoothed over ``smooth_s``, the
energies use the raw ones): ``|a_n| > TURN_ACCEL_MPS2`` (0.5 m/s^2, about a 3 degree bank) is a
turn; otherwise ``a_t > ACCEL_THRESHOLD_MPS2`` (+0.2 m/s^2) is accelerating, ``a_t <
-ACCEL_THRESHOLD_MPS2`` decelerating, and the rest straight. ``a_t = a.v/|v|`` is the along-track
and ``a_n = (a x v)/|v|`` the normal acceleration relative to the flown air-relative velocity
(in still air: of the ground track): the airspeed change and the load the energy depends on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

import numpy as np

from planner.energy import PowerCoefficients, propulsion_power_W, required_power_W, substep_energies_J
from planner.errors import InputError
from planner.evaluate import evaluate, slot_rates
from planner.records import NOT_WRITTEN, RecordError, omitted
from planner.scenario import AirframeLimits, Scenario
from planner.scenario import airframe_scenario as planner_airframe_scenario
from planner.trajectory import Trajectory

from .energy_meter import model_energy_on_track_J, predict_energies
from .flight_log import FlightLog
from .flown_track import FlownTrack, along_normal_mps2
from .fly import FlightResult
from .identify import Identification

__all__ = [
    "SEGMENTS",
    "TURN_ACCEL_MPS2",
    "ACCEL_THRESHOLD_MPS2",
    "SMOOTH_S",
    "DEFAULT_STALL_MARGIN",
    "MEASURED_KEYS",
    "SegmentEnergy",
    "EnergyBreakdown",
    "TimingError",
    "StallCheck",
    "PlanEE",
    "Ranking",
    "ValidationError",
    "flown_kinematics",
    "classify_segments",
    "energy_breakdown",
    "timing_error",
    "stall_check",
    "airframe_scenario",
    "flown_secrecy_bits",
    "supplied_energy_J",
    "matched_thrust_work_J",
    "ee_ranking",
    "kendall_tau",
    "DragFit",
    "ThrustFit",
    "ElectricalFit",
    "FlightEntry",
    "flight_entry",
    "DecelerationProfile",
    "deceleration_profile",
]

#: Segment names, in the order the breakdown lists them.
SEGMENTS = ("straight", "turn", "accelerating", "decelerating")
#: ``|a_n|`` above this [m/s^2] is a turn (0.5 m/s^2 is a bank of about 2.9 deg).
TURN_ACCEL_MPS2 = 0.5
#: ``|a_t|`` above this [m/s^2] (and not a turn) is accelerating or decelerating.
ACCEL_THRESHOLD_MPS2 = 0.2
#: Centred moving-average window [s] applied to the flown accelerations before classifying.
SMOOTH_S = 0.5
#: Default stall margin: plans should not ask for less than 1.3 x the 1 g stall speed.
DEFAULT_STALL_MARGIN = 1.3
#: CONTRACT.md's ``measured_energy_J`` keys, paired with the flight-log power columns.
MEASURED_KEYS = {"thrust_power": "thrust_power_W", "drag_power": "drag_power_W", "shaft": "shaft_power_W",
                 "electrical": "electrical_power_W", "brake": "brake_power_W"}


class ValidationError(InputError):
    """A validation cannot be computed from what it was given (the message says what and why)."""


# --------------------------------------------------------------------------------------------
# Flown kinematics and segments
def _uniform_track(log: FlightLog) -> tuple[float, FlownTrack]:
    """The log's mean step ``dt`` [s] and its :class:`~flight_sim.flown_track.FlownTrack`.

    Raises :class:`ValidationError` for fewer than 3 rows or a non-uniform time step (the log of
    :func:`flight_sim.fly.fly` is uniform).
    """
    t = np.asarray(log.t_s, dtype=float)
    if len(t) < 3:
        raise ValidationError(f"flight log has {len(t)} rows, expected >= 3 to form accelerations")
    steps = np.diff(t)
    dt = float(steps.mean())
    if not dt > 0 or np.max(np.abs(steps - dt)) > 1e-6 * max(dt, 1.0) + 1e-9:
        raise ValidationError(f"flight log time step varies from {steps.min():.6g} to {steps.max():.6g} s, expected uniform")
    return dt, FlownTrack.from_log(log)


def flown_kinematics(log: FlightLog) -> tuple[float, np.ndarray, np.ndarray]:
    """``(dt, v, a)`` of the flown steps: ``v`` the (n-1, 2) east/north air-relative velocities at
    the step starts [m/s] (ground velocity minus the logged wind) and ``a`` (n-1, 2) [m/s^2] the
    ground velocity's ``(v_{k+1} - v_k) / dt_k`` (module docstring, :class:`flight_sim.flown_track.FlownTrack`).

    Raises :class:`ValidationError` for fewer than 3 rows or a non-uniform time step (the log of
    :func:`flight_sim.fly.fly` is uniform).
    """
    dt, track = _uniform_track(log)
    return dt, track.step_air_velocity_mps, track.acceleration_mps2


def _smooth(x: np.ndarray, dt_s: float, smooth_s: float) -> np.ndarray:
    """Centred moving average over ``round(smooth_s / dt_s)`` steps (at least 1; shrinking at the ends)."""
    w = max(1, int(round(smooth_s / dt_s)))
    if w == 1 or len(x) < 2:
        return x
    kernel = np.ones(w)
    return np.convolve(x, kernel, mode="same") / np.convolve(np.ones(len(x)), kernel, mode="same")


def _smoothed(along: np.ndarray, normal: np.ndarray, dt_s: float, smooth_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Along-track and normal accelerations, each averaged by :func:`_smooth` (what the segments are classified on)."""
    return _smooth(along, dt_s, smooth_s), _smooth(normal, dt_s, smooth_s)


def _segments(along: np.ndarray, normal: np.ndarray, turn_mps2: float, accel_mps2: float) -> np.ndarray:
    """Segment index per step from the smoothed along-track and normal accelerations (turn first)."""
    seg = np.zeros(len(along), dtype=int)
    seg[along > accel_mps2] = SEGMENTS.index("accelerating")
    seg[along < -accel_mps2] = SEGMENTS.index("decelerating")
    seg[np.abs(normal) > turn_mps2] = SEGMENTS.index("turn")
    return seg


def classify_segments(v_mps: np.ndarray, a_mps2: np.ndarray, dt_s: float, *,
                      turn_mps2: float = TURN_ACCEL_MPS2, accel_mps2: float = ACCEL_THRESHOLD_MPS2,
                      smooth_s: float = SMOOTH_S) -> np.ndarray:
    """Segment index (into :data:`SEGMENTS`) of each step, shape (m,), from velocity and acceleration (m, 2).

    The along-track ``a_t`` and normal ``a_n`` accelerations are averaged over a centred window of
    ``round(smooth_s / dt_s)`` steps (at least 1; the window shrinks at the ends), then
    ``|a_n| > turn_mps2`` is a turn, else ``a_t > accel_mps2`` accelerating, ``a_t < -accel_mps2``
    decelerating, else straight (module docstring).
    """
    v = np.asarray(v_mps, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    if v.shape != a.shape or v.ndim != 2 or v.shape[1] != 2:
        raise ValidationError(f"classify_segments: velocity {v.shape} and acceleration {a.shape}, expected equal (m, 2)")
    return _segments(*_smoothed(*along_normal_mps2(v, a), dt_s, smooth_s), turn_mps2, accel_mps2)


# --------------------------------------------------------------------------------------------
# Energy breakdown
@dataclass(frozen=True)
class SegmentEnergy:
    """Energies [J] of one segment (or the whole flight) and its time.

    ``measured_J`` has CONTRACT.md's ``measured_energy_J`` keys (log-integrated); ``model_J`` is
    the paper's model, ``floored_J`` its no-recovery form, ``identified_J`` the model with the
    identified c1, c2 (None without), ``credited_J`` the negative required energy the model
    counts as recovered (``floored_J - model_J``). ``gap_J`` = measured thrust - model.
    """

    segment: str
    steps: int
    time_s: float
    time_share: float
    measured_J: dict[str, float]
    model_J: float
    floored_J: float
    identified_J: float | None
    credited_J: float

    JSON_DERIVED: ClassVar[tuple[str, ...]] = ("gap_J",)

    @property
    def gap_J(self) -> float:
        return self.measured_J["thrust_power"] - self.model_J


@dataclass(frozen=True)
class EnergyBreakdown:
    """Measured energy against each prediction, by segment, and the braking share of the gap.

    ``segments`` follows :data:`SEGMENTS`; ``total`` is their sum (the same definitions, so the
    sums match to rounding). ``turn_detail`` splits the turn segment by its (smoothed) along-track
    acceleration with the same threshold (``turn_accelerating``, ``turn_decelerating``,
    ``turn_steady``): optimised plans turn almost all the time, and brake in the turns. ``meter_J`` is the flight's own measured totals (JSBSim's integrators,
    :attr:`FlightResult.measured_energy_J`); ``log_vs_meter_pct`` the log-integrated thrust energy
    against the meter's (the step-rate discretisation error, %). Gap attribution, all [J], on the
    log-integrated totals:

    - ``gap_J`` = measured thrust energy - model energy (what the model misses);
    - ``credited_J`` = energy the model books as recovered while the required power is negative
      (``floored - model``), i.e. braking it assumed free; ``credited_share`` = ``credited / gap``;
    - ``brake_J``: the measured brake (speed brake) dissipation; ``brake_share`` = ``brake / gap``;
    - ``regenerated_J``: electrical energy regenerated by a windmilling propeller (>= 0);
    - ``residual_J`` = measured thrust - floored: what no-recovery accounting still leaves
      (installation effect, drag polar vs c1, c2, tracking).
    Shares are None when the gap is not positive.

    In ``summary.json`` (:mod:`planner.records`) ``segments`` and ``turn_detail`` are
    ``{name: segment}`` maps, the derived totals above are written beside the fields, and
    ``aircraft``, ``plan``, ``mode`` are the flight entry's (:class:`FlightEntry` fills them in).
    """

    aircraft: str
    plan: str
    mode: str
    dt_s: float
    segments: tuple[SegmentEnergy, ...]
    total: SegmentEnergy
    turn_detail: tuple[SegmentEnergy, ...]
    meter_J: dict[str, float]
    log_vs_meter_pct: float | None
    regenerated_J: float
    thresholds: dict[str, float]

    @property
    def gap_J(self) -> float:
        return self.total.gap_J

    @property
    def credited_J(self) -> float:
        return self.total.credited_J

    @property
    def brake_J(self) -> float:
        return self.total.measured_J["brake"]

    @property
    def residual_J(self) -> float:
        return self.total.measured_J["thrust_power"] - self.total.floored_J

    @property
    def credited_share(self) -> float | None:
        return self.credited_J / self.gap_J if self.gap_J > 0 else None

    @property
    def brake_share(self) -> float | None:
        return self.brake_J / self.gap_J if self.gap_J > 0 else None

    def segment(self, name: str) -> SegmentEnergy:
        """The entry of segment ``name`` (one of :data:`SEGMENTS`)."""
        if name not in SEGMENTS:
            raise ValidationError(f"segment {name!r}: expected one of {SEGMENTS}")
        return self.segments[SEGMENTS.index(name)]

    JSON_DERIVED: ClassVar[tuple[str, ...]] = ("gap_J", "credited_J", "credited_share", "brake_J", "brake_share",
                                               "residual_J")
    _FLIGHT_KEYS: ClassVar[tuple[str, ...]] = ("aircraft", "plan", "mode")

    def _json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        for key in self._FLIGHT_KEYS:
            del data[key]
        data["segments"] = {s["segment"]: s for s in data["segments"]}
        data["turn_detail"] = {s["segment"]: s for s in data["turn_detail"]}
        return data

    @classmethod
    def _json_in(cls, data: dict[str, Any], where: str) -> dict[str, Any]:
        for key in ("segments", "turn_detail"):
            if not isinstance(data.get(key), Mapping):
                raise RecordError(f"{where}.{key}: expected a JSON object of segments, got {data.get(key)!r:.40}")
            data[key] = list(data[key].values())
        return data


def energy_breakdown(result: FlightResult, scenario: Scenario, *,
                     identified: PowerCoefficients | None = None,
                     turn_mps2: float = TURN_ACCEL_MPS2, accel_mps2: float = ACCEL_THRESHOLD_MPS2,
                     smooth_s: float = SMOOTH_S) -> EnergyBreakdown:
    """Measured against predicted energy of ``result`` by flight segment (module docstring).

    ``scenario`` gives the model's c1, c2, mass and gravity (the plan's scenario, as
    :func:`flight_sim.energy_meter.predict_energies` uses); ``identified`` the c1, c2 of the
    identified prediction (e.g. :attr:`flight_sim.identify.Identification.coefficients`; same
    mass and gravity). Thresholds as :func:`classify_segments`. Raises
    :class:`ValidationError` for a log too short to form accelerations (a flight failed at once).
    """
    log = result.log
    dt, track = _uniform_track(log)
    v, a = track.step_air_velocity_mps, track.acceleration_mps2
    # once: the segments and the turn detail
    along, normal = _smoothed(track.along_acceleration_mps2, track.normal_acceleration_mps2, dt, smooth_s)
    seg = _segments(along, normal, turn_mps2, accel_mps2)
    s = scenario
    # model_k of the module docstring [J], shape (m,)
    model = dt * required_power_W(v, a, dt, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2, s.mass_kg)
    ident = None if identified is None else dt * required_power_W(v, a, dt, identified.c1_kg_per_m,
                                                                   identified.c2_kg_m3_per_s4, s.g_mps2, s.mass_kg)
    t = np.asarray(log.t_s, dtype=float)
    step_t = np.diff(t)
    measured = {k: 0.5 * (getattr(log, col)[1:] + getattr(log, col)[:-1]) * step_t for k, col in MEASURED_KEYS.items()}
    total_time = float(step_t.sum())

    def entry(name: str, mask: np.ndarray) -> SegmentEnergy:
        time_s = float(step_t[mask].sum())
        return SegmentEnergy(
            segment=name, steps=int(mask.sum()), time_s=time_s,
            time_share=time_s / total_time if total_time > 0 else 0.0,
            measured_J={k: float(e[mask].sum()) for k, e in measured.items()},
            model_J=float(model[mask].sum()), floored_J=float(np.maximum(model[mask], 0.0).sum()),
            identified_J=None if ident is None else float(ident[mask].sum()),
            credited_J=float(np.maximum(-model[mask], 0.0).sum()),
        )

    segments = tuple(entry(name, seg == i) for i, name in enumerate(SEGMENTS))
    total = entry("total", np.ones(len(seg), dtype=bool))
    turning = seg == SEGMENTS.index("turn")
    turn_detail = (entry("turn_accelerating", turning & (along > accel_mps2)),
                   entry("turn_decelerating", turning & (along < -accel_mps2)),
                   entry("turn_steady", turning & (np.abs(along) <= accel_mps2)))
    meter = dict(result.measured_energy_J)
    log_thrust = total.measured_J["thrust_power"]
    pct = 100.0 * (log_thrust - meter["thrust_power"]) / meter["thrust_power"] if meter.get("thrust_power", 0.0) > 0 else None
    regen = float(np.sum(np.maximum(-measured["electrical"], 0.0)))
    return EnergyBreakdown(
        aircraft=result.aircraft, plan=result.plan, mode=result.mode, dt_s=dt, segments=segments, total=total,
        turn_detail=turn_detail, meter_J=meter, log_vs_meter_pct=pct, regenerated_J=regen,
        thresholds={"turn_mps2": turn_mps2, "accel_mps2": accel_mps2, "smooth_s": smooth_s},
    )


# --------------------------------------------------------------------------------------------
# Timing error (tracking mode)
@dataclass(frozen=True)
class TimingError:
    """Along-track error of a tracking flight against its schedule.

    ``along_m`` (n,) is ``(q_ref - q) . t_ref`` (positive: behind the scheduled point), ``lag_s``
    (n,) is ``along_m / |v_ref|`` (positive: late) at the rows where the reference moves faster
    than ``min_speed_mps`` (elsewhere NaN); the figures summarise the finite rows. The per-row
    arrays are not part of ``summary.json``: one read back from it has them empty.
    """

    along_rms_m: float
    lag_rms_s: float
    lag_mean_s: float
    lag_max_abs_s: float
    lag_final_s: float
    along_m: np.ndarray = field(default_factory=lambda: np.empty(0), metadata=NOT_WRITTEN)
    lag_s: np.ndarray = field(default_factory=lambda: np.empty(0), metadata=NOT_WRITTEN)


def timing_error(result: FlightResult, min_speed_mps: float = 1.0) -> TimingError | None:
    """Along-track lag of a tracking-mode flight behind the reference schedule, or None.

    The reference's position is the logged scheduled point (``ref_east_m, ref_north_m``), its
    velocity the central difference of it (``numpy.gradient``); ``t_ref = v_ref / |v_ref|``. None
    for a mission-mode flight (no schedule) or a log of fewer than 3 rows.
    """
    log = result.log
    if result.mode != "tracking" or len(log) < 3:
        return None
    t = np.asarray(log.t_s, dtype=float)
    vre = np.gradient(np.asarray(log.ref_east_m, float), t)
    vrn = np.gradient(np.asarray(log.ref_north_m, float), t)
    speed = np.hypot(vre, vrn)
    moving = speed > min_speed_mps
    safe = np.where(moving, speed, 1.0)
    along = ((log.ref_east_m - log.east_m) * vre + (log.ref_north_m - log.north_m) * vrn) / safe
    along = np.where(moving, along, np.nan)
    lag = along / safe
    fin = lag[np.isfinite(lag)]
    if len(fin) == 0:
        return None
    return TimingError(
        along_m=along, lag_s=lag, along_rms_m=float(np.sqrt(np.nanmean(along**2))),
        lag_rms_s=float(np.sqrt(np.mean(fin**2))), lag_mean_s=float(fin.mean()),
        lag_max_abs_s=float(np.abs(fin).max()), lag_final_s=float(fin[-1]),
    )


# --------------------------------------------------------------------------------------------
# Stall check
@dataclass(frozen=True)
class StallCheck:
    """Where a plan asks for speeds below ``margin`` x the airframe's stall speed.

    ``limit_mps`` = margin x ``stall_speed_mps`` (1 g). ``slots_below`` are the 0-based slot
    indices (slot n at index n-1, CONTRACT.md) with planned speed ``|v[n]| < limit_mps``;
    ``fraction_below`` their share of the N slots (= share of the time: slots are equal), and
    ``time_below_s`` that time. ``slots_below_turning`` applies the load factor of the planned
    centripetal acceleration: stall speed in a turn is ``V_s sqrt(n)``, ``n = sqrt(1 + a_n^2/g^2)``
    (the plan's own g). ``min_speed_mps`` is the slowest planned speed, at ``min_speed_slot``.
    With ``max_speed_mps`` given (the airframe's fastest level speed or VNE), ``slots_above`` are
    the slots planned faster than it and ``max_speed_mps`` the fastest planned speed (the other
    edge of the envelope; empty / None without it).
    """

    plan: str
    stall_speed_mps: float
    margin: float
    limit_mps: float
    min_speed_mps: float
    min_speed_slot: int
    slots_below: tuple[int, ...]
    fraction_below: float
    time_below_s: float
    slots_below_turning: tuple[int, ...]
    fraction_below_turning: float
    speed_limit_high_mps: float | None = None
    max_speed_mps: float | None = None
    slots_above: tuple[int, ...] = ()

    JSON_DERIVED: ClassVar[tuple[str, ...]] = ("ok",)

    @property
    def ok(self) -> bool:
        """True when no slot asks for less than the limit (load factor included) or more than the high limit."""
        return not self.slots_below and not self.slots_below_turning and not self.slots_above


def stall_check(traj: Trajectory, stall_speed_mps: float, margin: float = DEFAULT_STALL_MARGIN, *,
                max_speed_mps: float | None = None) -> StallCheck:
    """Check the plan's speeds against ``margin`` x ``stall_speed_mps`` [m/s] (see :class:`StallCheck`),
    and against ``max_speed_mps`` [m/s] when given.

    Raises :class:`ValidationError` for a non-positive or non-finite stall speed or a margin < 1.
    """
    if not (math.isfinite(stall_speed_mps) and stall_speed_mps > 0):
        raise ValidationError(f"stall_check: stall_speed_mps = {stall_speed_mps!r}, expected a finite value > 0")
    if not (math.isfinite(margin) and margin >= 1.0):
        raise ValidationError(f"stall_check: margin = {margin!r}, expected a finite value >= 1")
    v, a = traj.v_mps, traj.a_mps2
    speed = np.hypot(v[:, 0], v[:, 1])
    _, normal = along_normal_mps2(v, a)
    g = traj.scenario.g_mps2
    load = np.sqrt(1.0 + (normal / g) ** 2)
    limit = margin * stall_speed_mps
    below = np.flatnonzero(speed < limit)
    below_turning = np.flatnonzero(speed < limit * np.sqrt(load))
    n = len(speed)
    i_min = int(np.argmin(speed))
    return StallCheck(
        plan=traj.algorithm, stall_speed_mps=float(stall_speed_mps), margin=float(margin), limit_mps=float(limit),
        min_speed_mps=float(speed[i_min]), min_speed_slot=i_min,
        slots_below=tuple(int(i) for i in below), fraction_below=len(below) / n,
        time_below_s=len(below) * traj.dt_s,
        slots_below_turning=tuple(int(i) for i in below_turning), fraction_below_turning=len(below_turning) / n,
        speed_limit_high_mps=None if max_speed_mps is None else float(max_speed_mps),
        max_speed_mps=None if max_speed_mps is None else float(speed.max()),
        slots_above=() if max_speed_mps is None else tuple(int(i) for i in np.flatnonzero(speed > max_speed_mps)),
    )


# --------------------------------------------------------------------------------------------
# The scenario for an airframe
def _envelope_max_mps(identification: Identification) -> float | None:
    """Fastest level speed the identification trimmed [m/s], or None.

    :func:`flight_sim.identify.identify` sweeps level flight up to 0.97 x the fastest speed that
    trims with the throttle at most full (its ``HIGH_SPEED_FRACTION``); that fastest swept speed is
    the highest speed at which the airframe is known to hold level flight. (Identify does not
    expose the bisected maximum itself; with explicit ``speeds_mps`` this is their maximum.)
    """
    speeds = np.asarray(identification.level.airspeed_mps, dtype=float)
    return float(speeds.max()) if len(speeds) else None


def airframe_scenario(scenario: Scenario, identification: Identification,
                      margin: float = DEFAULT_STALL_MARGIN, *, never_exceed_mps: float | None = None,
                      recovery_efficiency: float | None = None) -> Scenario:
    """``scenario`` re-parameterised for the identified airframe, to plan for it
    (:func:`planner.scenario.airframe_scenario` with the identification's numbers).

    c1, c2 are the drag-power fit (``identification.c1, .c2``: the airframe's aerodynamics, eq. (1)
    of :mod:`flight_sim.identify`), ``mass_kg`` and ``g_mps2`` the airframe's mass and JSBSim's
    effective gravity there (the same g the fit used; MODEL.md), ``v_min_mps`` = ``margin`` x its
    1 g stall speed; ``v_max_mps`` is capped at the fastest level speed the identification trimmed
    (:func:`_envelope_max_mps`; 39.7 m/s for paper_uav, 31.3 m/s for the Aerosonde, both below their
    documented VNE of 40 m/s) and at ``never_exceed_mps`` when given; ``a_max_mps2`` at the steepest
    turn the guidance flies at ``v_min`` (its bank limit :data:`flight_sim.guidance.BANK_HARD_LIMIT_RAD`
    and stall margin :data:`flight_sim.guidance.STALL_SPEED_MARGIN`). ``recovery_efficiency``: the
    plan's eta when given (0 for a flight-aware plan). The name becomes ``f"{scenario.name}-{aircraft}"``.
    Raises :class:`ValidationError` (a ValueError) when the stall margin leaves no speed range, and
    :class:`planner.scenario.ScenarioError` if the result breaks another scenario rule (e.g. the
    loop cannot be closed at the capped v_max).
    """
    from .guidance import BANK_HARD_LIMIT_RAD, STALL_SPEED_MARGIN

    if not (math.isfinite(margin) and margin >= 1.0):
        raise ValidationError(f"airframe_scenario: margin = {margin!r}, expected a finite value >= 1")
    ident = identification
    v_cap = _envelope_max_mps(ident)
    if never_exceed_mps is not None:
        v_cap = float(never_exceed_mps) if v_cap is None else min(v_cap, float(never_exceed_mps))
    v_min, v_max = margin * ident.stall_speed_mps, scenario.v_max_mps if v_cap is None else min(scenario.v_max_mps, v_cap)
    if v_min >= v_max:
        raise ValidationError(f"airframe_scenario: '{ident.aircraft}' needs v_min = {margin} x stall speed "
                              f"{ident.stall_speed_mps:.2f} = {v_min:.2f} m/s, but v_max is {v_max:.2f} m/s")
    limits = AirframeLimits(name=ident.aircraft, c1_kg_per_m=float(ident.c1), c2_kg_m3_per_s4=float(ident.c2),
                            mass_kg=float(ident.mass_kg), g_mps2=float(ident.gravity_mps2),
                            stall_speed_mps=float(ident.stall_speed_mps), max_speed_mps=v_cap,
                            bank_limit_rad=BANK_HARD_LIMIT_RAD)
    return planner_airframe_scenario(scenario, limits, stall_margin=margin, recovery_efficiency=recovery_efficiency,
                                     turn_margin=STALL_SPEED_MARGIN)


# --------------------------------------------------------------------------------------------
# EE ranking: model vs flight
@dataclass(frozen=True)
class PlanEE:
    """One plan's energy efficiency [bit/J], predicted and measured.

    ``model_ee`` = ``planner.evaluate`` (worst-case secrecy / model energy);
    ``flown_ee`` = worst-case secrecy on the flown positions / ``measured_energy_J``, the energy the
    propulsion supplied (:func:`supplied_energy_J`: the positive thrust work);
    ``planned_secrecy_flown_ee`` = the plan's own secrecy / that energy (what the
    energy alone changes). None when the flight failed or was not tracked (``status`` says which
    and why: a flight far from its plan measures another trajectory). Energies per lap. ``track_error_rms_m`` is
    the flight's (a plan the airframe cannot follow changes its secrecy, not only its energy).
    """

    plan: str
    status: str
    track_error_rms_m: float | None
    model_ee_bit_per_J: float
    model_energy_J: float
    planned_secrecy_bits: float
    flown_secrecy_bits: float | None
    measured_energy_J: float | None
    flown_ee_bit_per_J: float | None
    planned_secrecy_flown_ee_bit_per_J: float | None


@dataclass(frozen=True)
class Ranking:
    """Plans ranked by EE as the model predicts and as measured in flight (best first).

    ``model_order`` ranks every plan whose flight flew it (status "ok") by ``model_ee``; ``flown_order``
    the same plans by ``flown_ee`` and ``planned_secrecy_order`` by the plan's secrecy over the
    measured energy. ``kendall_tau`` compares model and flown orders (1: same order, -1:
    reversed; None for fewer than two plans); ``agree`` is True when the orders are identical.
    """

    plans: tuple[PlanEE, ...]
    model_order: tuple[str, ...]
    flown_order: tuple[str, ...]
    planned_secrecy_order: tuple[str, ...]
    kendall_tau: float | None
    kendall_tau_planned_secrecy: float | None
    agree: bool

    def plan(self, name: str) -> PlanEE | None:
        """The entry of plan ``name`` (None when it was not ranked)."""
        return next((p for p in self.plans if p.plan == name), None)

    # In summary.json ``plans`` is a ``{plan: entry}`` map (the entry without its ``plan`` key).
    def _json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        data["plans"] = {p.pop("plan"): p for p in data["plans"]}
        return data

    @classmethod
    def _json_in(cls, data: dict[str, Any], where: str) -> dict[str, Any]:
        plans = data.get("plans")
        if not isinstance(plans, Mapping):
            raise RecordError(f"{where}.plans: expected a JSON object of plans, got {plans!r:.40}")
        data["plans"] = [{"plan": name, **entry} if isinstance(entry, Mapping) else entry for name, entry in plans.items()]
        return data


def kendall_tau(order_a: tuple[str, ...] | list[str], order_b: tuple[str, ...] | list[str]) -> float | None:
    """Kendall's tau-a of two orders of the same items: (concordant - discordant) / pairs; None below 2 items."""
    if sorted(order_a) != sorted(order_b):
        raise ValidationError(f"kendall_tau: orders hold different items: {list(order_a)} vs {list(order_b)}")
    n = len(order_a)
    if n < 2:
        return None
    rank_b = {name: i for i, name in enumerate(order_b)}
    r = [rank_b[name] for name in order_a]
    score = sum(1 if r[j] > r[i] else -1 for i in range(n) for j in range(i + 1, n))
    return score / (n * (n - 1) / 2)


def flown_secrecy_bits(plan: Trajectory, result: FlightResult) -> float:
    """Worst-case secrecy [bit] of ``plan``'s powers on the flown path (first lap).

    The flown east/north positions are resampled (``numpy.interp``) at N equally spaced times
    ``t_n = n T_f / N`` over the first lap's flown duration ``T_f = flight_seconds / laps`` (in
    tracking mode ``T_f`` is the plan's horizon, so these are the slot times); then
    ``B (T_f / N) sum_n max(zeta[n] - R_e[n], 0)`` with :func:`planner.evaluate.slot_rates`
    (greedy forwarding) at the plan's powers, as :func:`planner.evaluate.evaluate` does.
    """
    s = plan.scenario
    log = result.log
    if len(log) < 2 or result.flight_seconds <= 0:
        raise ValidationError(f"flown_secrecy_bits: flight '{result.plan}' on '{result.aircraft}' has no usable log ({len(log)} rows)")
    lap_s = result.flight_seconds / max(result.laps, 1)
    dt = lap_s / s.slots
    t = np.arange(s.slots) * dt
    q = np.column_stack([np.interp(t, log.t_s, log.east_m), np.interp(t, log.t_s, log.north_m)])
    rates = slot_rates(s, q, plan.p_b_W, plan.p_u_W)
    return float(s.bandwidth_Hz * dt * rates.secrecy.sum())


def supplied_energy_J(result: FlightResult) -> float:
    """The energy a flight's propulsion supplied, per lap [J]: the positive thrust work
    ``int max(T.v_air, 0) dt`` (``measured_energy_J["thrust_positive"]``) / laps; what a flown EE
    divides by. With the throttle closed the windmilling propeller brakes, which the net thrust
    work counts as negative work, but JSBSim's motor cannot regenerate: that braking returns no
    energy to spend (on the Algorithm 1 plan on paper_uav, 1.2 kJ of a lap)."""
    return result.measured_energy_J["thrust_positive"] / max(result.laps, 1)


def matched_thrust_work_J(measured_energy_J: Mapping[str, float], eta: float) -> float:
    """The measured thrust work an energy model of recovery efficiency ``eta`` predicts [J]:
    ``W+ + eta W-``, with ``W+`` the positive thrust work (``measured_energy_J["thrust_positive"]``)
    and ``W- = W_net - W+ <= 0`` the negative (the windmilling propeller's braking; ``W_net`` =
    ``measured_energy_J["thrust_power"]``). ``eta = 1`` (the paper's free braking) is the net
    thrust work, as ``energy_error_pct`` compares; ``eta = 0`` (no recovery) the positive."""
    positive = measured_energy_J["thrust_positive"]
    return positive + eta * (measured_energy_J["thrust_power"] - positive)


def ee_ranking(plans: Mapping[str, Trajectory], flights: Mapping[str, FlightResult]) -> Ranking:
    """Rank ``plans`` by EE as modelled (:func:`planner.evaluate.evaluate`) and as flown.

    ``flights`` maps a plan name to its flight (one airframe, one mode); plans without a flight
    are an error, flights that failed or were not tracked (:attr:`FlightResult.ok` False) are listed
    with their status but not ranked. Flown EE = :func:`flown_secrecy_bits`
    / :func:`supplied_energy_J` (the positive thrust work per lap). Ties keep the order of ``plans``.
    """
    missing = [name for name in plans if name not in flights]
    if missing:
        raise ValidationError(f"ee_ranking: no flight for plan(s) {missing}; flights given for {list(flights)}")
    rows = []
    for name, plan in plans.items():
        res = flights[name]
        m = evaluate(plan)
        flown_bits = energy = ee = ee_planned = None
        if res.ok and len(res.log) >= 2:
            energy = supplied_energy_J(res)
            flown_bits = flown_secrecy_bits(plan, res)
            if energy > 0:
                ee, ee_planned = flown_bits / energy, m.secrecy_bits / energy
        rows.append(PlanEE(plan=name, status=res.status, track_error_rms_m=res.track_error_rms_m, model_ee_bit_per_J=m.ee_bit_per_J, model_energy_J=m.energy_J,
                           planned_secrecy_bits=m.secrecy_bits, flown_secrecy_bits=flown_bits, measured_energy_J=energy,
                           flown_ee_bit_per_J=ee, planned_secrecy_flown_ee_bit_per_J=ee_planned))
    ranked = [r for r in rows if r.flown_ee_bit_per_J is not None]

    def order(key: str) -> tuple[str, ...]:
        return tuple(r.plan for r in sorted(ranked, key=lambda r: -getattr(r, key)))

    model_order = order("model_ee_bit_per_J")
    flown_order = order("flown_ee_bit_per_J")
    planned_order = order("planned_secrecy_flown_ee_bit_per_J")
    return Ranking(plans=tuple(rows), model_order=model_order, flown_order=flown_order,
                   planned_secrecy_order=planned_order, kendall_tau=kendall_tau(model_order, flown_order),
                   kendall_tau_planned_secrecy=kendall_tau(model_order, planned_order),
                   agree=model_order == flown_order)


# --------------------------------------------------------------------------------------------
# The summary.json entry
@dataclass(frozen=True)
class DragFit:
    """``identified``: c1 [kg/m], c2 [kg m^3/s^4] and RMS residual [W] of the drag-power fit
    (eq. (1) with the lift load factor) and the 1 g stall speed [m/s] (None: not identified)."""

    c1: float | None
    c2: float | None
    fit_rms_W: float | None
    stall_speed_mps: float | None

    @classmethod
    def of(cls, identification: Identification) -> DragFit:
        return cls(float(identification.c1), float(identification.c2), float(identification.fit_rms_W),
                   float(identification.stall_speed_mps))

    @property
    def coefficients(self) -> PowerCoefficients | None:
        """The fit's c1, c2 (None when not identified)."""
        return None if self.c1 is None or self.c2 is None else PowerCoefficients(self.c1, self.c2)


@dataclass(frozen=True)
class ThrustFit:
    """``identified_thrust``: c1, c2 and RMS residual [W] of the thrust-power fit against speed alone."""

    c1: float | None
    c2: float | None
    fit_rms_W: float | None

    @classmethod
    def of(cls, identification: Identification) -> ThrustFit:
        return cls(float(identification.thrust_c1), float(identification.thrust_c2), float(identification.thrust_fit_rms_W))


@dataclass(frozen=True)
class ElectricalFit:
    """``identified_electrical``: eq. (2) ``P_el = p0_W + c1 v^3 + c2 n^2 / v`` [W] fitted to the
    trims' motor input power, and its RMS residual [W]."""

    p0_W: float
    c1: float
    c2: float
    fit_rms_W: float

    @classmethod
    def of(cls, identification: Identification) -> ElectricalFit:
        e = identification.electrical
        return cls(float(e.p0_W), float(e.c1), float(e.c2), float(e.fit_rms_W))


@dataclass(frozen=True)
class FlightEntry:
    """One CONTRACT.md ``flight`` / ``flights`` entry of ``summary.json`` (:func:`flight_entry`
    says what each number is). The field names are the file's keys (:mod:`planner.records`);
    ``name`` (``PLAN-AIRCRAFT-MODE``, the ``flights/NAME.parquet`` stem) is derived. Energies [J],
    ``measured_energy_J`` by channel (``thrust_power, drag_power, shaft, electrical, brake,
    thrust_positive``), ``wind_ned_mps`` [north, east, down] [m/s]. ``identified_electrical``,
    ``timing_error``, ``breakdown`` and ``stall_check`` are absent from the file when None.
    """

    aircraft: str
    plan: str
    mode: str
    status: str
    flight_seconds: float
    sim_wall_seconds: float
    track_error_rms_m: float | None
    track_error_max_m: float | None
    model_energy_J: float
    model_energy_floored_J: float
    model_energy_identified_J: float | None
    measured_energy_J: Mapping[str, float]
    energy_error_pct: float | None
    energy_error_floored_pct: float | None
    wind_ned_mps: tuple[float, float, float]
    turbulence_seed: int | None
    identified: DragFit
    identified_thrust: ThrustFit
    timing_error_s: float | None
    energy_balance_residual_J: float
    balance_start_s: float
    regenerated_J: float
    braking: str
    laps: int
    stall_speed_mps: float | None
    own_model_energy_J: float | None
    own_model_measured_J: float | None
    own_model_error_pct: float | None
    own_model_eta: float | None
    identified_electrical: ElectricalFit | None = omitted()
    timing_error: TimingError | None = omitted()
    breakdown: EnergyBreakdown | None = omitted()
    stall_check: StallCheck | None = omitted()

    JSON_DERIVED: ClassVar[tuple[str, ...]] = ("name",)

    @property
    def name(self) -> str:
        """``PLAN-AIRCRAFT-MODE``: the flight's name in ``flights/NAME.parquet`` and the report."""
        return f"{self.plan}-{self.aircraft}-{self.mode}"

    @property
    def ok(self) -> bool:
        """The flight ran to its end and flew its plan (status "ok")."""
        return self.status == "ok"

    @property
    def finished(self) -> bool:
        """The flight ran to its end, tracked or not (status "ok" or "not tracked: ...")."""
        return self.ok or self.status.startswith("not tracked")

    # The breakdown's aircraft, plan and mode are the entry's (not repeated in the file).
    @classmethod
    def _json_in(cls, data: dict[str, Any], where: str) -> dict[str, Any]:
        if isinstance(data.get("breakdown"), Mapping):
            data["breakdown"] = {**data["breakdown"], **{k: data.get(k) for k in EnergyBreakdown._FLIGHT_KEYS}}
        return data


def flight_entry(result: FlightResult, plan_name: str, aircraft: str, mode: str, *,
                 identification: Identification | None = None, breakdown: EnergyBreakdown | None = None,
                 stall: StallCheck | None = None, scenario: Scenario | None = None) -> FlightEntry:
    """One CONTRACT.md ``flight`` / ``flights`` entry for ``result`` (a :class:`FlightEntry`).

    Every contract key of :class:`~flight_sim.fly.FlightResult` (including ``wind_ned_mps`` [N, E, D]
    [m/s] and ``turbulence_seed`` (None without turbulence), with ``plan``, ``aircraft`` and
    ``mode`` as given, and ``identified`` / ``identified_thrust`` / ``identified_electrical`` of the
    identification; None (JSON null) for what is unknown: the identified values
    without an identification (the flight's stall speed still fills ``stall_speed_mps``; no
    ``identified_electrical``), an error percentage without a positive measured energy), plus
    ``name`` = ``f"{plan_name}-{aircraft}-{mode}"`` (the ``flights/NAME.parquet`` stem). When
    the flight carries no ``model_energy_identified_J`` and an identification is given, it is
    computed here on the flown air-relative velocities (:func:`flight_sim.energy_meter.predict_energies`, which
    needs ``scenario``: the plan's). Extras: ``timing_error`` (tracking mode, :func:`timing_error`)
    and ``timing_error_s`` (its RMS lag; None in mission mode), ``breakdown`` and ``stall_check`` when given,
    ``energy_balance_residual_J`` (from ``balance_start_s``: 0, or the end of the wind's ramp-in
    for a flight in wind without a lead-in), ``regenerated_J``, ``braking``, ``laps``, ``stall_speed_mps``; with ``scenario``
    (the plan's), the plan's own energy model (:attr:`planner.scenario.Scenario.energy_model`, its
    recovery efficiency ``own_model_eta``) on the flown air-relative track,
    ``own_model_energy_J`` (:func:`flight_sim.energy_meter.model_energy_on_track_J`; for a
    paper-model plan it is ``model_energy_J``), against the measured energy that matches it,
    ``own_model_measured_J`` = :func:`matched_thrust_work_J` (the positive thrust work plus eta
    times the negative: the net thrust work at eta = 1, as ``energy_error_pct``; the positive at
    eta = 0, since that model never books the windmilling propeller's braking as work), and
    ``own_model_error_pct`` = ``100 (own - measured) / measured`` (None when unknown).
    """
    identified_J = result.model_energy_identified_J
    if identification is not None:
        fits = (DragFit.of(identification), ThrustFit.of(identification), ElectricalFit.of(identification))
        if identified_J is None and scenario is not None and len(result.log) >= 3:
            identified_J = predict_energies(FlownTrack.from_log(result.log), scenario, identification.coefficients).identified_J
    else:
        fits = (DragFit(None, None, None, result.stall_speed_mps), ThrustFit(None, None, None), None)
    timing = timing_error(result)
    # The energy model the plan was made with, on the flown air-relative track, against the
    # measured thrust work that matches it (CONTRACT.md "Flight-aware plans"; docstring).
    own = (None if scenario is None or not result.finished
           else model_energy_on_track_J(FlownTrack.from_log(result.log), scenario.energy_model))
    eta = None if scenario is None else scenario.recovery_efficiency
    measured = None if eta is None else matched_thrust_work_J(result.measured_energy_J, eta)
    return FlightEntry(
        aircraft=aircraft, plan=plan_name, mode=mode, status=result.status, flight_seconds=result.flight_seconds,
        sim_wall_seconds=result.sim_wall_seconds, track_error_rms_m=result.track_error_rms_m,
        track_error_max_m=result.track_error_max_m, model_energy_J=result.model_energy_J,
        model_energy_floored_J=result.model_energy_floored_J, model_energy_identified_J=identified_J,
        measured_energy_J=dict(result.measured_energy_J), energy_error_pct=result.energy_error_pct,
        energy_error_floored_pct=result.energy_error_floored_pct,
        wind_ned_mps=tuple(float(w) for w in result.wind_ned_mps), turbulence_seed=result.turbulence_seed,
        identified=fits[0], identified_thrust=fits[1], identified_electrical=fits[2],
        timing_error_s=timing.lag_rms_s if timing is not None else None, timing_error=timing,
        breakdown=breakdown, stall_check=stall,
        energy_balance_residual_J=result.energy_balance_residual_J, balance_start_s=result.balance_start_s,
        regenerated_J=result.regenerated_J, braking=result.braking, laps=result.laps,
        stall_speed_mps=result.stall_speed_mps, own_model_energy_J=own, own_model_measured_J=measured,
        own_model_error_pct=(100.0 * (own - measured) / measured
                             if own is not None and measured is not None and measured > 0 else None),
        own_model_eta=eta,
    )


# --------------------------------------------------------------------------------------------
# Deceleration profile: how much of a plan's braking drag alone can do
@dataclass(frozen=True)
class DecelerationProfile:
    """How hard a plan brakes against what the airframe's drag alone sheds (:func:`deceleration_profile`)."""

    max_decel_mps2: float
    drag_decel_at_mean_speed_mps2: float
    fraction_beyond_drag: float
    coasting_fraction: float
    braking_J: float


def deceleration_profile(plan: Trajectory, coefficients: PowerCoefficients, mass_kg: float) -> DecelerationProfile:
    """A plan's decelerations against what the airframe's drag alone can shed (MODEL.md
    "What the energy model leaves out").

    On the airframe's coefficients, each quarter slot's required energy ``E_nj`` (drag work plus
    the exact kinetic increment, :func:`planner.energy.substep_energies_J`, air-relative) is
    negative exactly when the plan slows down faster than drag alone does: then a brake (or a
    regenerating propeller) must take ``-E_nj``. Returns ``max_decel_mps2`` (the hardest planned
    along-track deceleration), ``drag_decel_at_mean_speed_mps2`` (the straight-flight drag
    deceleration ``(c1 v^3 + c2 / v) / (m v)`` at the mean airspeed), ``fraction_beyond_drag``
    (the share of the time with ``E_nj`` below -10 % of the drag work: braking needed; the margin
    keeps out coasting, which the planner's ``|a|^2`` bound of the induced power puts a little
    below zero), ``coasting_fraction`` (the share with ``|E_nj|`` within 10 % of the drag work:
    gliding at the drag limit with the thrust off)
    and ``braking_J`` (``sum max(-E_nj, 0)``: what the brakes must take per lap).
    """
    s = plan.scenario
    c1_kg_per_m, c2_kg_m3_per_s4 = coefficients.c1_kg_per_m, coefficients.c2_kg_m3_per_s4
    v_air = s.air_velocity_mps(plan.v_mps)
    a = plan.a_mps2
    speed = np.hypot(v_air[:, 0], v_air[:, 1])
    along = np.sum(a * v_air, axis=1) / speed
    e = substep_energies_J(v_air, a, s.dt_s, c1_kg_per_m, c2_kg_m3_per_s4, s.g_mps2, mass_kg)
    drag = (s.dt_s / e.shape[1]) * propulsion_power_W(v_air, a, c1_kg_per_m, c2_kg_m3_per_s4, s.g_mps2)[:, None]
    mean_v = float(speed.mean())
    straight = (c1_kg_per_m * mean_v**3 + c2_kg_m3_per_s4 / mean_v) / (mass_kg * mean_v)
    return DecelerationProfile(
        max_decel_mps2=float(max(0.0, -along.min())),
        drag_decel_at_mean_speed_mps2=float(straight),
        fraction_beyond_drag=float(np.mean(e < -0.1 * drag)),
        coasting_fraction=float(np.mean(np.abs(e) <= 0.1 * drag)),
        braking_J=float(np.sum(np.maximum(-e, 0.0))),
    )