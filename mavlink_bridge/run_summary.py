"""The typed run summary: ``summary.json`` (CONTRACT.md "summary.json") as frozen records.

:class:`RunSummary` is what every stage hands on and every reader takes (the report, the figures,
the README results, the recording, the vehicle, the bench). Its fields, and those of the records
it holds, are the file's keys: :mod:`planner.records` writes and reads them, so
:meth:`RunSummary.to_json_text` / :meth:`RunSummary.from_json_text` are the only place the keys
are spelled. Reading checks ``format`` (``uavrelay.summary/1``), the keys and the types, and a
file that does not fit is one :class:`~planner.errors.InputError` line naming the path in it.

The parts (None, and absent from the file, when the command did not produce them):

- ``bound`` (:class:`BoundEntry`), ``plans`` ({name: :class:`PlanEntry`}, the evaluator's figures
  under the plan's own energy model, :class:`EnergyModelRecord` for a plan priced without free
  braking), ``planning_wall_seconds``: ``plan`` and ``validate``;
- ``airframes`` ({name: :class:`AirframeRecord`}), ``replanned`` ({name: :class:`ReplanRecord`}),
  ``rankings`` ({"AIRFRAME-MODE": :class:`flight_sim.validation.Ranking`}), ``flight`` (the primary
  :class:`flight_sim.validation.FlightEntry`), ``flights``: ``validate``;
- ``scenario``, ``aircraft``, ``mode``, ``calibration`` ([:class:`CalibrationRecord`]),
  ``calibration_converged``: ``calibrate`` (with ``plans`` and ``flights``);
- ``wall_seconds``: the whole command.

The flight records live with their producer (:mod:`flight_sim.validation`); the plan, bound,
airframe, re-plan and calibration records here (the bridge is uavrelay's output layer).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, fields
from typing import Mapping

from planner.errors import InputError
from planner.evaluate import PlanMetrics
from planner.records import RecordError, from_json, omitted, to_json
from flight_sim.validation import (DecelerationProfile, DragFit, ElectricalFit, FlightEntry, Ranking,
                                   ThrustFit)

__all__ = ["FORMAT", "SummaryError", "EnergyModelRecord", "PlanEntry", "BoundEntry", "AirframeRecord",
           "ReplanRecord", "CalibrationFit", "CalibrationRecord", "RunSummary"]

FORMAT = "uavrelay.summary/1"


class SummaryError(InputError):
    """A ``summary.json`` that is not this version's summary (not JSON, another format, a bad key)."""


@dataclass(frozen=True)
class EnergyModelRecord:
    """The energy model a flight-aware plan was priced with (CONTRACT.md "Flight-aware plans"):
    recovery efficiency ``eta`` (0: no free braking), c1 [kg/m], c2 [kg m^3/s^4], mass [kg] and
    the quarter-slot ``substeps`` of its energy (:class:`planner.energy.EnergyModel`)."""

    eta: float
    c1_kg_per_m: float
    c2_kg_m3_per_s4: float
    mass_kg: float
    substeps: int


@dataclass(frozen=True)
class PlanEntry:
    """One ``plans`` entry: the evaluator's figures of a plan under its own scenario
    (``metrics``, :class:`planner.evaluate.PlanMetrics`: ``ee_bit_per_J`` and ``energy_J`` under its
    own energy model), and how its optimisation ended. ``ratio_to_bound`` (its EE over the
    scenario's EE cap; not for a plan of another scenario), ``energy_model`` (a flight-aware plan)
    and ``cached`` (``plan`` and ``validate``: it came from the plan cache, and ``seconds`` is the
    original planning time) are absent when None.

    In the file the metrics are the entry's own keys (flat, as CONTRACT.md lists them), except
    ``energy_paper_J``, which is ``energy_by_model_J["paper"]`` beside ``["floored"]``.
    """

    metrics: PlanMetrics
    converged: bool
    status: str
    iterations: int
    seconds: float
    energy_model: EnergyModelRecord | None = omitted()
    ratio_to_bound: float | None = omitted()
    cached: bool | None = omitted()

    def _json_out(self, data: dict) -> dict:
        metrics = data.pop("metrics")
        paper = metrics.pop("energy_paper_J")
        return {**metrics, **{k: data.pop(k) for k in ("converged", "status", "iterations", "seconds")},
                "energy_by_model_J": {"paper": paper, "floored": metrics["energy_floored_J"]}, **data}

    @classmethod
    def _json_in(cls, data: dict, where: str) -> dict:
        by_model = data.pop("energy_by_model_J", None)
        if not isinstance(by_model, Mapping) or set(by_model) != {"paper", "floored"}:
            raise SummaryError(f"{where}.energy_by_model_J: expected {{\"paper\": J, \"floored\": J}}, got {by_model!r:.60}")
        names = [f.name for f in fields(PlanMetrics) if f.name != "energy_paper_J"]
        metrics = {k: data.pop(k) for k in names if k in data}
        return {"metrics": {**metrics, "energy_paper_J": by_model["paper"]}, **data}


@dataclass(frozen=True)
class BoundEntry:
    """``bound`` (:func:`planner.bound.ee_upper_bound`): the best per-slot worst-case secrecy
    [bit/s/Hz] at ``point_m`` (east, north) [m], the least propulsion power [W] and its speed [m/s],
    and the EE cap [bit/J] they imply."""

    secrecy_se_max: float
    ee_max_bit_per_J: float
    point_m: tuple[float, float]
    min_power_W: float
    min_power_speed_mps: float


@dataclass(frozen=True)
class AirframeRecord:
    """``airframes[NAME]``: the airframe's identification (:class:`flight_sim.identify.Identification`)
    and mass [kg]."""

    identified: DragFit
    identified_thrust: ThrustFit
    identified_electrical: ElectricalFit
    mass_kg: float


@dataclass(frozen=True)
class ReplanRecord:
    """``replanned[NAME]``: the scenario re-planned for an airframe (its flight-aware plan ``plan``,
    :func:`flight_sim.validation.airframe_scenario`): its coefficients, limits, mass, recovery
    efficiency and wind (east, north) [m/s], and ``deceleration`` ({plan: profile}) of the
    primary plan and its own; or only ``status`` ("failed: REASON") when it could not be made."""

    plan: str | None = omitted()
    scenario: str | None = omitted()
    c1_kg_per_m: float | None = omitted()
    c2_kg_m3_per_s4: float | None = omitted()
    v_min_mps: float | None = omitted()
    v_max_mps: float | None = omitted()
    a_max_mps2: float | None = omitted()
    mass_kg: float | None = omitted()
    eta: float | None = omitted()
    wind_en_mps: tuple[float, float] | None = omitted()
    deceleration: Mapping[str, DecelerationProfile] | None = omitted()
    status: str | None = omitted()


@dataclass(frozen=True)
class CalibrationFit:
    """The thrust-power fit of one calibration flight's log (:func:`flight_sim.log_fit.fit_log`):
    c1, c2 with their 95 % intervals, RMS residual [W] and the samples used."""

    c1_kg_per_m: float
    c2_kg_m3_per_s4: float
    c1_ci95: tuple[float, float]
    c2_ci95: tuple[float, float]
    fit_rms_W: float
    samples_used: int


@dataclass(frozen=True)
class CalibrationRecord:
    """One ``calibration`` iteration (CONTRACT.md): the coefficients planned with, the plan's EE
    (own model) [bit/J], iterations and seconds, the flight's status, track error [m], flown EE
    [bit/J] and own-model error [%] (None when unknown), and the fit of its log (None: none)."""

    iteration: int
    c1_kg_per_m: float
    c2_kg_m3_per_s4: float
    plan_ee_bit_per_J: float
    plan_iterations: int
    plan_seconds: float
    status: str
    track_error_rms_m: float | None
    flown_ee_bit_per_J: float | None
    own_model_error_pct: float | None
    fitted: CalibrationFit | None


@dataclass(frozen=True)
class RunSummary:
    """``summary.json`` of a run (module docstring: which command writes which part)."""

    format: str = FORMAT
    scenario: str | None = omitted()
    aircraft: str | None = omitted()
    mode: str | None = omitted()
    bound: BoundEntry | None = omitted()
    plans: Mapping[str, PlanEntry] | None = omitted()
    planning_wall_seconds: float | None = omitted()
    airframes: Mapping[str, AirframeRecord] | None = omitted()
    replanned: Mapping[str, ReplanRecord] | None = omitted()
    rankings: Mapping[str, Ranking] | None = omitted()
    flight: FlightEntry | None = omitted()
    flights: tuple[FlightEntry, ...] | None = omitted()
    calibration: tuple[CalibrationRecord, ...] | None = omitted()
    calibration_converged: bool | None = omitted()
    wall_seconds: float | None = omitted()

    def __post_init__(self) -> None:
        if self.format != FORMAT:
            raise SummaryError(f"summary format {self.format!r}: expected {FORMAT!r}")

    # ---- reading helpers for the report, figures and recording
    @property
    def all_flights(self) -> tuple[FlightEntry, ...]:
        """Every flight (``flights``; the primary one alone if only it is there)."""
        if self.flights:
            return self.flights
        return (self.flight,) if self.flight is not None else ()

    @property
    def primary_flight(self) -> FlightEntry | None:
        """``flight``, or the first of ``flights``; None without flights."""
        if self.flight is not None:
            return self.flight
        return self.flights[0] if self.flights else None

    def find_flight(self, name: str) -> FlightEntry | None:
        """The flight named ``PLAN-AIRCRAFT-MODE`` (None when it was not flown)."""
        return next((e for e in self.all_flights if e.name == name), None)

    def plan(self, name: str) -> PlanEntry | None:
        """The ``plans`` entry of ``name`` (None when it was not planned)."""
        return (self.plans or {}).get(name)

    # ---- the one JSON codec of the file
    def to_json(self) -> dict:
        """The summary as JSON values (the file's keys; non-finite numbers as null)."""
        return to_json(self)

    def to_json_text(self) -> str:
        """``summary.json``'s text."""
        return json.dumps(self.to_json(), indent=1)

    @classmethod
    def from_json(cls, data: object, where: str = "summary") -> RunSummary:
        """The summary of parsed JSON ``data``; ``where`` names it in the error (e.g. the file)."""
        if not isinstance(data, Mapping):
            raise SummaryError(f"{where}: expected a JSON object, got {type(data).__name__}")
        if data.get("format") != FORMAT:
            raise SummaryError(f"{where}: format {data.get('format')!r}, expected {FORMAT!r} "
                               f"(a summary written by this version of uavrelay)")
        try:
            return from_json(cls, data, where)
        except RecordError as exc:
            raise SummaryError(str(exc)) from None

    @classmethod
    def from_json_text(cls, text: str, where: str = "summary") -> RunSummary:
        """The summary of ``summary.json``'s text; not JSON, another format, an unknown or
        missing key or a value of the wrong type is one :class:`SummaryError` line."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SummaryError(f"{where}: line {exc.lineno} column {exc.colno}: not valid JSON: {exc.msg}") from None
        return cls.from_json(data, where)
