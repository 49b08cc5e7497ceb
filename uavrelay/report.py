"""``report.md``: what a run found, in words and tables (CONTRACT.md "A run directory").

Every computed number in the report is read from the run's summary
(:class:`mavlink_bridge.run_summary.RunSummary`: the one evaluator's figures, uavrelay.summary, and
flight_sim.validation's flight entries); the only constants here are the paper's own Table I
values, printed as the paper's claims beside them. A number the summary does not hold (a part the
command did not produce, a failed flight) is shown as "n/a". Sections, in order:

- "What the flights say": sentences generated from the numbers (:func:`findings`): the primary
  flight's measured thrust work against the model and the floored prediction, the share of the gap
  the model credits as recovered (braking it assumed free) and the brake's dissipation, each other
  airframe's stall check on the primary plan and its re-plan in flight, the ranking agreement, the
  failures;
- the Table I analogue for every plan, the paper's rows beside ours, the EE bound (MODEL.md item
  11) and each plan's ratio to it;
- the flight validation (energies, errors, track and timing error per flight), the identified
  c1, c2 of each airframe (drag-power and thrust-power fits), the energy breakdown by flight
  segment (primary flight, the primary plan on each other airframe and its re-plan), the stall
  check, the re-planned scenarios, the EE rankings (model against flown), the failed flights;
- the deviations from the paper (short; the README has them in full), and every figure embedded.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from flight_sim.validation import EnergyBreakdown, FlightEntry, PlanEE, SegmentEnergy, StallCheck
from mavlink_bridge.run_directory import PRIMARY_FLIGHT, RunContents, RunDirectory
from mavlink_bridge.run_summary import PlanEntry, ReplanRecord, RunSummary
from planner.files import atomic_write_text

__all__ = ["NA", "PaperRow", "PAPER_TABLE_I", "PLAN_COLUMNS", "BREAKDOWN_COLUMNS", "FIGURE_CAPTIONS", "plans_table",
           "paper_table", "bound_section", "findings", "findings_section", "flight_section", "airframes_section",
           "breakdown_table", "breakdown_section", "stall_section", "replanned_section", "FlightAwareComparison",
           "flight_aware_comparisons", "flight_aware_table", "flight_aware_section", "calibration_table", "calibration_section",
           "calibration_report", "ranking_section",
           "failures_section", "render_report", "write_report", "RunOutputs", "write_run_outputs"]


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Table I ("Various EE UAV Algorithms"), as printed in the paper."""

    label: str
    avg_speed_mps: float
    avg_accel_mps2: float
    user_rate_Mbps: float
    adversary_rate_Mbps: float
    avg_power_W: float
    ee_kbit_per_J: float


#: The paper's Table I, keyed by the uavrelay plan each row corresponds to (seed LaTeX, Sec. VI).
PAPER_TABLE_I: dict[str, PaperRow] = {
    "algorithm1": PaperRow("Algorithm 1", 26.23, 3.01, 10.12, 1.22, 116.98, 74.55),
    "zeng_ee": PaperRow("EE UAV [Zeng]", 25.67, 3.24, 8.34, 0.0, 116.02, 71.89),
    "circular": PaperRow("EE UAV, circular [Zeng]", 25.20, 4.02, 8.16, 0.0, 119.10, 68.56),
}


@dataclass(frozen=True)
class Column:
    """A report column: header, summary key, scale to the shown unit, format, and the PaperRow field."""

    header: str
    key: str
    scale: float
    fmt: str
    paper_field: str | None = None


#: The Table I columns, computed from ``summary.json`` ``plans`` entries.
PLAN_COLUMNS: tuple[Column, ...] = (
    Column("avg speed [m/s]", "avg_speed_mps", 1.0, ".2f", "avg_speed_mps"),
    Column("avg accel [m/s^2]", "avg_accel_mps2", 1.0, ".2f", "avg_accel_mps2"),
    Column("user rate [Mbit/s]", "user_rate_bps", 1e-6, ".3f", "user_rate_Mbps"),
    Column("adversary rate [Mbit/s]", "adversary_rate_bps", 1e-6, ".3f", "adversary_rate_Mbps"),
    Column("avg power [W]", "avg_power_W", 1.0, ".2f", "avg_power_W"),
    Column("EE [kbit/J]", "ee_bit_per_J", 1e-3, ".3f", "ee_kbit_per_J"),
)

FIGURE_CAPTIONS = {
    "trajectories": "Trajectories of the plans with the BS, the user and the adversaries' uncertainty disks (paper: 'The UAV optimal trajectory design').",
    "ee_vs_radius": "Worst-case EE against the uncertainty radius, robust against non-robust, both judged under the true worst case.",
    "secrecy_vs_radius": "Worst-case secrecy rate against the uncertainty radius.",
    "convergence_ee": "Convergence of Algorithm 1: exact EE and its convex lower bound per iteration.",
    "convergence_energy": "Convergence of the energy: exact propulsion energy against the planner's bound per iteration.",
    "transmit_power": "UAV transmit power over the flight time.",
    "flight_power": "Modelled against measured propulsion power along the primary flight.",
    "flight_energy": "Energy of each flight: the paper's model (plain, floored, identified) against the JSBSim measurement.",
}

#: What the report shows for a number the summary does not hold (a part not produced, a failed flight).
NA = "n/a"


def _num(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(float(x)) else None


def _fmt(x: Any, scale: float = 1.0, fmt: str = ".3f") -> str:
    v = _num(x)
    return NA if v is None else format(v * scale, fmt)


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], text_columns: int = 1) -> str:
    """A markdown table; the first ``text_columns`` columns left-aligned, the numbers right-aligned."""
    sep = ["---"] * text_columns + ["---:"] * (len(headers) - text_columns)
    lines = ["| " + " | ".join(headers) + " |", "| " + " | ".join(sep) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _ratio(entry: PlanEntry, summary: RunSummary) -> float | None:
    """The plan's EE over the scenario's cap: ``ratio_to_bound`` when the summary has it, else (a plan of
    another scenario, e.g. flight-aware) its EE over this scenario's bound."""
    r = _num(entry.ratio_to_bound)
    if r is not None:
        return r
    ee, cap = _num(entry.metrics.ee_bit_per_J), _num(summary.bound.ee_max_bit_per_J) if summary.bound is not None else None
    return ee / cap if ee is not None and cap else None


def plans_table(summary: RunSummary) -> str:
    """The Table I analogue: one row per plan of ``summary.plans``, plus its ratio to the bound."""
    headers = ["plan", *(c.header for c in PLAN_COLUMNS), "EE / bound", "converged (iterations)"]
    rows = []
    for name, e in (summary.plans or {}).items():
        rows.append([name, *(_fmt(getattr(e.metrics, c.key), c.scale, c.fmt) for c in PLAN_COLUMNS),
                     _fmt(_ratio(e, summary), 1.0, ".3f"), f"{'yes' if e.converged else 'no'} ({e.iterations})"])
    return _table(headers, rows)


def paper_table(summary: RunSummary) -> str:
    """The paper's Table I rows (its claims) each beside the uavrelay plan that corresponds to it."""
    headers = ["row", *(c.header for c in PLAN_COLUMNS)]
    rows = []
    for name, paper in PAPER_TABLE_I.items():
        rows.append([f"{paper.label}: paper's claim", *(format(getattr(paper, c.paper_field), c.fmt) for c in PLAN_COLUMNS)])
        e = summary.plan(name)
        if e is None:
            rows.append([f"{name}: not computed in this run", *([NA] * len(PLAN_COLUMNS))])
        else:
            rows.append([f"{name}: uavrelay", *(_fmt(getattr(e.metrics, c.key), c.scale, c.fmt) for c in PLAN_COLUMNS)])
    return _table(headers, rows)


def bound_section(summary: RunSummary) -> str:
    """The EE bound of MODEL.md item 11 and how far each plan is from it."""
    b = summary.bound
    cap = None if b is None else _num(b.ee_max_bit_per_J)
    if cap is None:
        return "The summary holds no bound."
    x, y = b.point_m
    paper = PAPER_TABLE_I["algorithm1"].ee_kbit_per_J
    lines = [
        f"No plan in this geometry can beat **{cap / 1e3:.3f} kbit/J**: the best per-slot worst-case secrecy is "
        f"{_fmt(b.secrecy_se_max, 1.0, '.4f')} bit/s/Hz at ({x:.1f}, {y:.1f}) m, and the propulsion power never falls below its "
        f"straight-and-level minimum (MODEL.md item 11; `planner/bound.py`). The paper's claimed {paper:.2f} kbit/J is "
        f"{paper / (cap / 1e3):.1f} times this bound.",
        "",
    ]
    rows = [[name, _fmt(e.metrics.ee_bit_per_J, 1e-3, ".3f"), _fmt(_ratio(e, summary), 1.0, ".3f")]
            for name, e in (summary.plans or {}).items()]
    lines.append(_table(["plan", "EE [kbit/J]", "EE / bound"], rows))
    return "\n".join(lines)


def _sig(x: Any, digits: int = 3) -> str:
    """``x`` with ``digits`` significant digits (a fit residual of 5.9e-12 W must not read 0.00)."""
    return _fmt(x, 1.0, f".{digits}g")


def _pct(fraction: Any, fmt: str = ".1f") -> str:
    """A fraction shown in percent."""
    return _fmt(fraction, 100.0, fmt)


def _airframe_names(summary: RunSummary) -> list[str]:
    """Airframes in the order ``summary.airframes`` lists them, then any other that flew."""
    names = list(summary.airframes or {})
    for e in summary.all_flights:
        if e.aircraft not in names:
            names.append(e.aircraft)
    return names


def _other_airframes(summary: RunSummary) -> list[str]:
    """The airframes other than the primary flight's (the realistic ones, re-planned for)."""
    prim = summary.primary_flight
    return [n for n in _airframe_names(summary) if prim is None or n != prim.aircraft]


def _replan(summary: RunSummary, aircraft: str) -> ReplanRecord | None:
    return (summary.replanned or {}).get(aircraft)


def _stall_speed(summary: RunSummary, aircraft: str) -> float | None:
    a = (summary.airframes or {}).get(aircraft)
    return None if a is None else _num(a.identified.stall_speed_mps)


def _ranking_plan(summary: RunSummary, aircraft: str, mode: str, plan: str) -> PlanEE | None:
    r = (summary.rankings or {}).get(f"{aircraft}-{mode}")
    return None if r is None else r.plan(plan)


def _flown_ee(summary: RunSummary, aircraft: str, mode: str, plan: str) -> float | None:
    """The ranking's flown EE [bit/J] of ``plan`` on ``aircraft`` in ``mode`` (None: not ranked)."""
    p = _ranking_plan(summary, aircraft, mode, plan)
    return None if p is None else _num(p.flown_ee_bit_per_J)


# --------------------------------------------------------------------------------------------
# "What the flights say": sentences generated from the numbers


#: How the sentences name a flight's ``braking`` configuration (flight_sim.fly.BRAKING).
_BRAKING = {"speed_brake": "speed brake", "propeller": "windmilling propeller"}


def _primary_sentence(e: FlightEntry) -> str | None:
    thrust = _num(e.measured_energy_J.get("thrust_power"))
    model, floored = _num(e.model_energy_J), _num(e.model_energy_floored_J)
    err, ferr = _num(e.energy_error_pct), _num(e.energy_error_floored_pct)
    if None in (thrust, model, floored, err, ferr):
        return None
    return (f"On the primary flight ({e.plan} on {e.aircraft}, {e.mode} mode) JSBSim "
            f"measured {thrust / 1e3:.1f} kJ of thrust work; the paper's model predicts {model / 1e3:.1f} kJ "
            f"({err:+.1f} %), and the floored prediction, which recovers no energy, {floored / 1e3:.1f} kJ ({ferr:+.1f} %).")


def _gap_sentence(e: FlightEntry) -> str | None:
    b = e.breakdown
    if b is None:
        return None
    gap, credited, brake = _num(b.gap_J), _num(b.credited_J), _num(b.brake_J)
    residual = _num(b.residual_J)
    if None in (gap, credited, brake):
        return None
    if gap <= 0:
        return (f"The model does not under-predict this flight (measured thrust work minus model {gap / 1e3:.1f} kJ); "
                f"it still credits {credited / 1e3:.1f} kJ as recovered while the required thrust power is negative.")
    text = (f"Of the {gap / 1e3:.1f} kJ the model misses, {credited / 1e3:.1f} kJ ({100 * b.credited_share:.1f} %) is energy it "
            f"books as recovered while the required thrust power is negative, i.e. braking it assumed free; the airframe's "
            f"{_BRAKING.get(e.braking, 'brake')} dissipated {brake / 1e3:.1f} kJ ({100 * b.brake_share:.1f} % of the gap)")
    if residual is not None:
        text += f", and {residual / 1e3:.1f} kJ remain above the floored prediction"
    return text + "."


def _stall_sentence(summary: RunSummary, aircraft: str, prim: FlightEntry) -> str | None:
    plan, mode = prim.plan, prim.mode
    e = summary.find_flight(f"{plan}-{aircraft}-{mode}")
    sc = None if e is None else e.stall_check
    if sc is None:
        return None
    stall, limit, frac, vmin = _num(sc.stall_speed_mps), _num(sc.limit_mps), _num(sc.fraction_below), _num(sc.min_speed_mps)
    if None in (stall, limit, frac, vmin):
        return None
    margin = _num(sc.margin)
    margin_text = f"{margin:.2g} x stall" if margin is not None else "stall plus margin"
    head = (f"The {aircraft} airframe stalls at {stall:.1f} m/s; the {plan} plan's slowest speed is {vmin:.1f} m/s, and it asks "
            f"for less than {limit:.1f} m/s ({margin_text}) in {100 * frac:.1f} % of its slots")
    if frac <= 0:
        return head + f": the {aircraft} can fly it as planned."
    track, track_prim = _num(e.track_error_rms_m), _num(prim.track_error_rms_m)
    text = head + f", so the {aircraft} cannot fly the paper's slow loops"
    if not e.finished:
        return text + f": the flight {e.status}."
    if track is not None:
        text += f": flown anyway in {mode} mode, its track error was {track:.1f} m RMS"
        if track_prim is not None:
            text += f" ({prim.aircraft}: {track_prim:.1f} m)"
        if not e.ok:
            text += ", so it is reported as not tracked and left out of the EE ranking"
    return text + "."


def _replan_sentence(summary: RunSummary, aircraft: str, prim: FlightEntry) -> str | None:
    rp = _replan(summary, aircraft)
    if rp is None:
        return None
    if rp.plan is None:
        return f"Re-planning for the {aircraft} did not happen: {rp.status if rp.status is not None else NA}."
    c1, c2, vmin = _num(rp.c1_kg_per_m), _num(rp.c2_kg_m3_per_s4), _num(rp.v_min_mps)
    if None in (c1, c2, vmin):
        return None
    plan, mode, paper_plan = rp.plan, prim.mode, prim.plan
    own = summary.plan(plan)
    text = (f"Re-planned with its identified c1 = {c1:.4g} kg/m, c2 = {c2:.4g} kg m^3/s^4 and v_min = {vmin:.1f} m/s, "
            f"Algorithm 1 ({plan}) promises {_fmt(own.metrics.ee_bit_per_J if own is not None else None, 1.0, '.0f')} bit/J")
    e = summary.find_flight(f"{plan}-{aircraft}-{mode}")
    if e is None:
        return text + f"; it was not flown in {mode} mode."
    if not e.ok:
        return text + f"; its flight {e.status}."
    thrust, model, err = _num(e.measured_energy_J.get("thrust_power")), _num(e.model_energy_J), _num(e.energy_error_pct)
    if None not in (thrust, model, err):
        text += (f"; flown in {mode} mode it measured {thrust / 1e3:.1f} kJ of thrust work against the model's "
                 f"{model / 1e3:.1f} kJ ({err:+.1f} %)")
    flown = _flown_ee(summary, aircraft, mode, plan)
    flown_paper = _flown_ee(summary, aircraft, mode, paper_plan)
    if flown is not None:
        text += f" and reached {flown:.0f} bit/J in flight"
        if flown_paper is not None:
            text += f", against {flown_paper:.0f} bit/J for the {paper_plan} plan on the same airframe"
    return text + "."


def _ranking_sentence(summary: RunSummary) -> str | None:
    if not summary.rankings:
        return None
    parts = [f"{_fmt(r.kendall_tau, 1.0, '.2f')} on {key} ({'same order' if r.agree else 'orders differ'})"
             for key, r in summary.rankings.items()]
    return ("Ranked by EE, the model's order and the order measured in flight have Kendall tau "
            + ", ".join(parts) + " (1: the same order, -1: reversed).")


def _failure_sentence(summary: RunSummary) -> str | None:
    flights = summary.all_flights
    if not flights:
        return None
    failed = [e for e in flights if not e.finished]
    untracked = [e for e in flights if e.finished and not e.ok]
    said = (f"{len(failed)} of {len(flights)} flights failed: " + ", ".join(f"{e.name} ({e.status})" for e in failed) + "."
            if failed else f"All {len(flights)} flights completed.")
    if untracked:
        said += (f" {len(untracked)} finished far from their plan (measured, not ranked): "
                 + ", ".join(f"{e.name} ({e.status})" for e in untracked) + ".")
    return said


def findings(summary: RunSummary) -> list[str]:
    """The report's opening sentences, each generated from the summary's numbers (none when they are missing).

    In order: the primary flight's measured thrust work against the model and the floored
    prediction; the gap and the shares of it the model credits as recovered and the brake
    dissipated (``breakdown``); for every other airframe its stall check on the primary plan and
    how its re-plan (``replanned``) fares in flight; the Kendall tau of each ranking; the failures.
    """
    prim = summary.primary_flight
    if prim is None:
        return []
    out = [_primary_sentence(prim), _gap_sentence(prim)]
    for ac in _other_airframes(summary):
        out += [_stall_sentence(summary, ac, prim), _replan_sentence(summary, ac, prim)]
    out += [_ranking_sentence(summary), _failure_sentence(summary)]
    return [s for s in out if s]


def findings_section(summary: RunSummary) -> str | None:
    """"What the flights say": :func:`findings` as one paragraph; None without flights."""
    sentences = findings(summary)
    return " ".join(sentences) if sentences else None


# --------------------------------------------------------------------------------------------
# Tables of the flights


def flight_section(summary: RunSummary) -> str | None:
    """Measured against modelled energy per flight (kJ), the errors, track and timing error and the status; None without flights."""
    flights = summary.all_flights
    if not flights:
        return None

    def meas(e: FlightEntry, k: str) -> Any:
        return e.measured_energy_J.get(k)

    cols: list[tuple[str, Callable[[FlightEntry], str]]] = [
        ("plan", lambda e: e.plan),
        ("aircraft", lambda e: e.aircraft),
        ("mode", lambda e: e.mode),
        ("status", lambda e: e.status),
        ("model [kJ]", lambda e: _fmt(e.model_energy_J, 1e-3)),
        ("model floored [kJ]", lambda e: _fmt(e.model_energy_floored_J, 1e-3)),
        ("model identified [kJ]", lambda e: _fmt(e.model_energy_identified_J, 1e-3)),
        ("measured thrust [kJ]", lambda e: _fmt(meas(e, "thrust_power"), 1e-3)),
        ("measured drag [kJ]", lambda e: _fmt(meas(e, "drag_power"), 1e-3)),
        ("shaft [kJ]", lambda e: _fmt(meas(e, "shaft"), 1e-3)),
        ("electrical [kJ]", lambda e: _fmt(meas(e, "electrical"), 1e-3)),
        ("brake [kJ]", lambda e: _fmt(meas(e, "brake"), 1e-3)),
        ("model error [%]", lambda e: _fmt(e.energy_error_pct, 1.0, ".2f")),
        ("floored error [%]", lambda e: _fmt(e.energy_error_floored_pct, 1.0, ".2f")),
        ("track error rms / max [m]", lambda e: f"{_fmt(e.track_error_rms_m, 1.0, '.2f')} / {_fmt(e.track_error_max_m, 1.0, '.2f')}"),
        ("timing lag rms / max [s]", lambda e: f"{_fmt(e.timing_error_s, 1.0, '.3f')} / "
                                              f"{_fmt(e.timing_error.lag_max_abs_s if e.timing_error else None, 1.0, '.3f')}"),
    ]
    return "\n".join([
        "Energies over each flight: the paper's model on the flown air-relative velocities (with the paper's c1, c2; floored at zero "
        "required thrust power, i.e. no energy recovery; with the airframe's identified c1, c2) against what JSBSim "
        "measured. The error compares the model with the measured thrust-power energy; it is a finding, not a target. "
        "Track error is the distance from the scheduled point (tracking mode) or from the planned path (mission mode); "
        "the timing lag is how far behind its schedule a tracking flight flew (mission mode has no schedule: n/a).",
        "",
        _table([c[0] for c in cols], [[f(e) for _, f in cols] for e in flights], text_columns=4),
    ])


def airframes_section(summary: RunSummary) -> str | None:
    """Identified c1, c2 of each airframe (``summary.airframes``): the drag-power fit (``identified``) and the
    thrust-power fit (``identified_thrust``), their RMS residuals to three significant digits, stall speed and
    mass. None without airframes."""
    if not summary.airframes:
        return None
    headers = ["airframe", "mass [kg]", "stall speed [m/s]", "drag fit c1 [kg/m]", "drag fit c2 [kg m^3/s^4]",
               "drag fit rms [W]", "thrust fit c1 [kg/m]", "thrust fit c2 [kg m^3/s^4]", "thrust fit rms [W]"]
    rows = []
    for name, a in summary.airframes.items():
        d, t = a.identified, a.identified_thrust
        rows.append([name, _fmt(a.mass_kg, 1.0, ".2f"), _fmt(d.stall_speed_mps, 1.0, ".2f"),
                     _fmt(d.c1, 1.0, ".4e"), _fmt(d.c2, 1.0, ".1f"), _sig(d.fit_rms_W),
                     _fmt(t.c1, 1.0, ".4e"), _fmt(t.c2, 1.0, ".1f"), _sig(t.fit_rms_W)])
    return "\n".join([
        "Least-squares fits of P = c1 v^3 + c2 n^2 / v to trimmed level flights and coordinated turns in JSBSim: to the "
        "aerodynamic drag power (the airframe's c1, c2, used for the identified prediction and the re-plan) and to the "
        "thrust power (which also carries the thrust line's installation effect). The model's own c1, c2 are in "
        "`scenario.toml`.",
        "",
        _table(headers, rows),
    ])


@dataclass(frozen=True)
class Cell:
    """A breakdown column: header, the segment's field (and, for ``measured_J``, its channel), scale to the shown unit, format."""

    header: str
    path: tuple[str, ...]
    scale: float
    fmt: str

    def value(self, seg: SegmentEnergy) -> Any:
        v = getattr(seg, self.path[0])
        return v.get(self.path[1]) if len(self.path) > 1 else v


#: The energy-breakdown columns, read from each segment (flight_sim.validation.SegmentEnergy).
BREAKDOWN_COLUMNS: tuple[Cell, ...] = (
    Cell("time [s]", ("time_s",), 1.0, ".2f"),
    Cell("time share [%]", ("time_share",), 100.0, ".1f"),
    Cell("measured thrust [kJ]", ("measured_J", "thrust_power"), 1e-3, ".3f"),
    Cell("measured drag [kJ]", ("measured_J", "drag_power"), 1e-3, ".3f"),
    Cell("brake [kJ]", ("measured_J", "brake"), 1e-3, ".3f"),
    Cell("electrical [kJ]", ("measured_J", "electrical"), 1e-3, ".3f"),
    Cell("model [kJ]", ("model_J",), 1e-3, ".3f"),
    Cell("floored [kJ]", ("floored_J",), 1e-3, ".3f"),
    Cell("identified [kJ]", ("identified_J",), 1e-3, ".3f"),
    Cell("credited [kJ]", ("credited_J",), 1e-3, ".3f"),
    Cell("gap [kJ]", ("gap_J",), 1e-3, ".3f"),
)


def _breakdown_rows(b: EnergyBreakdown) -> list[tuple[str, SegmentEnergy]]:
    """(label, segment): the segments, the total, then the turn split by along-track acceleration."""
    return ([(s.segment, s) for s in b.segments] + [("total", b.total)]
            + [(s.segment.replace("turn_", "turn: ", 1), s) for s in b.turn_detail])


def _share(fraction: Any) -> str:
    v = _num(fraction)
    return "share n/a: the model does not under-predict" if v is None else f"{100 * v:.1f} % of the gap"


def breakdown_table(entry: FlightEntry) -> str:
    """One flight's energy by segment (straight, turn, accelerating, decelerating, total, and the turn split
    into accelerating / decelerating / steady) and the attribution of its gap; "n/a" text without a breakdown."""
    b = entry.breakdown
    if b is None:
        return f"No energy breakdown for this flight (status: {entry.status}): n/a."
    rows = [[label, *(_fmt(c.value(seg), c.scale, c.fmt) for c in BREAKDOWN_COLUMNS)] for label, seg in _breakdown_rows(b)]
    table = _table(["segment", *(c.header for c in BREAKDOWN_COLUMNS)], rows)
    attribution = (
        f"Gap (measured thrust work - model): {_fmt(b.gap_J, 1e-3)} kJ; credited by the model as recovered "
        f"(floored - model): {_fmt(b.credited_J, 1e-3)} kJ ({_share(b.credited_share)}); "
        f"brake dissipation: {_fmt(b.brake_J, 1e-3)} kJ ({_share(b.brake_share)}); "
        f"regenerated: {_fmt(b.regenerated_J, 1e-3)} kJ; residual (measured thrust - floored): "
        f"{_fmt(b.residual_J, 1e-3)} kJ. Log-integrated thrust work against the meter's: "
        f"{_fmt(b.log_vs_meter_pct, 1.0, '.3f')} %."
    )
    return "\n".join([table, "", attribution])


def _breakdown_flights(summary: RunSummary) -> list[tuple[str, str, FlightEntry | None]]:
    """(name, caption, entry or None): the primary flight, and for every other airframe the primary plan
    and its re-plan, in the primary flight's mode."""
    prim = summary.primary_flight
    if prim is None:
        return []
    plan, mode = prim.plan, prim.mode
    out: list[tuple[str, str, FlightEntry | None]] = [(prim.name, "the primary flight", prim)]
    for ac in _other_airframes(summary):
        name = f"{plan}-{ac}-{mode}"
        out.append((name, f"the {plan} plan on the {ac}", summary.find_flight(name)))
        rp = _replan(summary, ac)
        if rp is not None and rp.plan:
            name = f"{rp.plan}-{ac}-{mode}"
            out.append((name, f"Algorithm 1 re-planned for the {ac}", summary.find_flight(name)))
    return out


def breakdown_section(summary: RunSummary) -> str | None:
    """The energy breakdown of the primary flight and of the other airframes' flights (:func:`breakdown_table`)."""
    chosen = _breakdown_flights(summary)
    if not chosen:
        return None
    b = summary.flight.breakdown if summary.flight is not None else None
    turn = _fmt(b.thresholds.get("turn_mps2") if b else None, 1.0, ".2g")
    accel = _fmt(b.thresholds.get("accel_mps2") if b else None, 1.0, ".2g")
    lines = [
        f"Each step of the flight log is a turn when its normal acceleration exceeds {turn} m/s^2, else accelerating or "
        f"decelerating when its along-track acceleration exceeds +/-{accel} m/s^2, else straight. *Credited* is the "
        "energy the paper's model books as recovered where the required thrust power is negative (braking it assumed "
        "free); *gap* is measured thrust work minus the model.",
    ]
    for name, caption, entry in chosen:
        lines += ["", f"### {name}", "", f"Energy by segment of {caption}.", ""]
        lines.append(breakdown_table(entry) if entry is not None else "Not flown in this run: n/a.")
    return "\n".join(lines)


def stall_section(summary: RunSummary) -> str | None:
    """Per airframe and plan, where the plan asks for less than margin x the airframe's stall speed (``stall_check``);
    a generated verdict per airframe. None when no flight carries a stall check."""
    seen: dict[tuple[str, str], StallCheck] = {}
    for e in summary.all_flights:
        if (e.aircraft, e.plan) not in seen and e.stall_check is not None:
            seen[(e.aircraft, e.plan)] = e.stall_check
    if not seen:
        return None
    headers = ["airframe", "plan", "stall speed [m/s]", "margin", "limit [m/s]", "min planned speed [m/s]",
               "slots below [%]", "below, with load factor [%]", "time below [s]", "verdict"]
    rows = []
    for (ac, plan), sc in seen.items():
        rows.append([ac, plan, _fmt(sc.stall_speed_mps, 1.0, ".2f"), _fmt(sc.margin, 1.0, ".2f"),
                     _fmt(sc.limit_mps, 1.0, ".2f"), _fmt(sc.min_speed_mps, 1.0, ".2f"),
                     _pct(sc.fraction_below), _pct(sc.fraction_below_turning),
                     _fmt(sc.time_below_s, 1.0, ".1f"), _stall_verdict(sc)])
    prim = summary.primary_flight
    primary_plan = None if prim is None else prim.plan
    verdicts = []
    for ac in dict.fromkeys(k[0] for k in seen):
        below = [(plan, sc) for (a, plan), sc in seen.items() if a == ac and (_num(sc.fraction_below) or 0) > 0]
        total = sum(1 for a, _ in seen if a == ac)
        sc_primary = seen.get((ac, str(primary_plan)))
        frac = None if sc_primary is None else _num(sc_primary.fraction_below)
        text = f"- {ac}: {len(below)} of {total} plans ask for speeds below the limit"
        if below:
            text += " (" + ", ".join(f"{p} {_pct(sc.fraction_below)} %" for p, sc in below) + " of the slots)"
        if frac is not None and frac > 0:
            text += (f"; the {primary_plan} plan's slowest speed is {_fmt(sc_primary.min_speed_mps, 1.0, '.1f')} m/s "
                     f"against a limit of {_fmt(sc_primary.limit_mps, 1.0, '.1f')} m/s: the {ac} cannot fly the "
                     "paper's slow loops as planned (flown anyway; see the track error above)")
        verdicts.append(text + ".")
    return "\n".join([
        "The plan's speed in every slot against margin x the airframe's 1 g stall speed (the limit); with the load factor "
        "of the planned turn the limit rises by sqrt(n).",
        "",
        _table(headers, rows, text_columns=2),
        "",
        *verdicts,
    ])


def _stall_verdict(sc: StallCheck) -> str:
    """"below the limit" (1 g), "below in turns" (only with the load factor), "above the high limit" or "ok"."""
    if sc.fraction_below > 0:
        return "below the limit"
    if sc.fraction_below_turning > 0:
        return "below in turns"
    if sc.slots_above:
        return "above the high limit"
    return "ok"


def replanned_section(summary: RunSummary) -> str | None:
    """``summary.replanned``: the scenario re-planned for each airframe (its identified c1, c2, v_min from its
    stall speed, v_max from its envelope) and how the plan fares, modelled and flown. None without it."""
    if not summary.replanned:
        return None
    prim = summary.primary_flight
    mode = prim.mode if prim is not None else "tracking"
    headers = ["airframe", "plan", "scenario", "c1 [kg/m]", "c2 [kg m^3/s^4]", "v_min [m/s]", "v_min / stall speed",
               "v_max [m/s]", "model EE [bit/J]", f"flown EE, {mode} [bit/J]", "status"]
    rows = []
    for ac, rp in summary.replanned.items():
        plan = rp.plan
        vmin, stall = _num(rp.v_min_mps), _stall_speed(summary, ac)
        flight = summary.find_flight(f"{plan}-{ac}-{mode}") if plan else None
        status = rp.status or (flight.status if flight is not None else "not flown")
        own = summary.plan(plan) if plan else None
        rows.append([ac, plan if plan else NA, rp.scenario if rp.scenario is not None else NA, _fmt(rp.c1_kg_per_m, 1.0, ".4e"),
                     _fmt(rp.c2_kg_m3_per_s4, 1.0, ".1f"), _fmt(vmin, 1.0, ".2f"),
                     _fmt(vmin / stall if vmin is not None and stall else None, 1.0, ".2f"), _fmt(rp.v_max_mps, 1.0, ".2f"),
                     _fmt(own.metrics.ee_bit_per_J if own is not None else None, 1.0, ".1f") if plan else NA,
                     _fmt(_flown_ee(summary, ac, mode, plan), 1.0, ".1f") if plan else NA,
                     status])
    notes = []
    for ac, rp in summary.replanned.items():
        e = summary.find_flight(f"{rp.plan}-{ac}-{mode}") if rp.plan else None
        sc = None if e is None else e.stall_check
        if sc is None:
            continue
        vmin, below, turning = _num(sc.min_speed_mps), _num(sc.fraction_below), _num(sc.fraction_below_turning)
        if None not in (vmin, below, turning):
            notes.append(f"- {rp.plan} on the {ac}: slowest planned speed {vmin:.2f} m/s against a 1 g limit of "
                         f"{_fmt(sc.limit_mps, 1.0, '.2f')} m/s; {100 * below:.1f} % of its slots below it, "
                         f"{100 * turning:.1f} % below it with the load factor of the planned turns.")
    return "\n".join([
        "Algorithm 1 planned for each airframe, flight-aware (no free braking), with its identified c1, c2 (drag-power fit), "
        "its mass, v_min = margin x its stall speed and a_max from its bank limit.",
        "",
        _table(headers, rows, text_columns=3),
        *([""] + notes if notes else []),
    ])


@dataclass(frozen=True)
class FlightAwareComparison:
    """One airframe and mode: the paper-model plan and the airframe's flight-aware plan, as flown.

    Flown EE [bit/J] is the ranking's (worst-case secrecy on the flown path over the positive
    thrust work), None for a flight that is not ranked (failed or not tracked) or missing; each
    error [%] is the flight's own model (the paper's for the paper-model plan, eta = 0 for the
    flight-aware plan) against the measured thrust work that matches it (net, resp. positive;
    :func:`flight_sim.validation.matched_thrust_work_J`), None unless the flight finished; brake
    energies [J] are measured.
    """

    aircraft: str
    mode: str
    paper_plan: str
    plan: str
    paper_flight: FlightEntry | None
    aware_flight: FlightEntry
    paper_flown_ee_bit_per_J: float | None
    aware_flown_ee_bit_per_J: float | None
    paper_error_pct: float | None
    aware_error_pct: float | None
    paper_brake_J: float | None
    aware_brake_J: float | None

    @property
    def ranked(self) -> bool:
        """Both flights flew their plans (status ok), so their flown EE compare."""
        return self.paper_flight is not None and self.paper_flight.ok and self.aware_flight.ok

    @property
    def gain_pct(self) -> float | None:
        """``100 (EE_aware / EE_paper - 1)`` of the flown EE [%]; None unless both are ranked."""
        a, p = self.aware_flown_ee_bit_per_J, self.paper_flown_ee_bit_per_J
        return 100.0 * (a / p - 1.0) if a and p and self.ranked else None


def flight_aware_comparisons(summary: RunSummary, paper_plan: str = "algorithm1") -> list[FlightAwareComparison]:
    """Every airframe with a flight-aware plan (``summary.replanned[AIRFRAME].plan`` =
    ``flight_aware_AIRFRAME``), in each mode it was flown, against ``paper_plan`` on the same airframe."""
    out = []
    for ac, rp in (summary.replanned or {}).items():
        plan = rp.plan
        if plan is None or not plan.startswith("flight_aware_"):
            continue
        for mode in ("tracking", "mission"):
            paper_e, aware_e = summary.find_flight(f"{paper_plan}-{ac}-{mode}"), summary.find_flight(f"{plan}-{ac}-{mode}")
            if aware_e is None:
                continue
            paper_err = _num(paper_e.own_model_error_pct) if paper_e is not None and paper_e.finished else None
            out.append(FlightAwareComparison(
                ac, mode, paper_plan, plan, paper_e, aware_e,
                _flown_ee(summary, ac, mode, paper_plan), _flown_ee(summary, ac, mode, plan),
                paper_err, _num(aware_e.own_model_error_pct) if aware_e.finished else None,
                _num(paper_e.measured_energy_J.get("brake")) if paper_e is not None else None,
                _num(aware_e.measured_energy_J.get("brake"))))
    return out


def flight_aware_table(summary: RunSummary) -> str | None:
    """:func:`flight_aware_comparisons` as a table (a flight that is not ranked shows its status, the
    gain "not ranked"); None without flight-aware flights."""
    rows = []
    for c in flight_aware_comparisons(summary):
        def flown(ee: float | None, e: FlightEntry | None) -> str:
            return _fmt(ee, 1.0, ".0f") if ee and (e is None or e.ok) else (e.status if e is not None else NA)

        gain = c.gain_pct
        rows.append([c.aircraft, c.mode, flown(c.paper_flown_ee_bit_per_J, c.paper_flight),
                     flown(c.aware_flown_ee_bit_per_J, c.aware_flight),
                     f"{gain:+.1f} %" if gain is not None else ("not ranked" if not c.ranked else NA),
                     f"{c.paper_error_pct:+.1f} %" if c.paper_error_pct is not None else NA,
                     f"{c.aware_error_pct:+.1f} %" if c.aware_error_pct is not None else NA,
                     _fmt(c.paper_brake_J, 1e-3, ".2f"), _fmt(c.aware_brake_J, 1e-3, ".2f")])
    if not rows:
        return None
    paper_plan = "algorithm1"
    headers = ["airframe", "mode", f"flown EE {paper_plan} [bit/J]", "flown EE flight-aware [bit/J]", "gain",
               f"{paper_plan}: paper model vs thrust work", "flight-aware: own model vs thrust work",
               f"brake {paper_plan} [kJ]", "brake flight-aware [kJ]"]
    return _table(headers, rows, text_columns=2)


def flight_aware_section(summary: RunSummary) -> str | None:
    """Each airframe's flight-aware plan (eta = 0, its own coefficients and limits) against the
    paper-model plan on the same airframe (:func:`flight_aware_table`: flown EE, each plan's own
    model against the measured thrust work, brake energy), and the decelerations each plan asks
    for against what drag alone sheds. None without flight-aware plans."""
    table = flight_aware_table(summary)
    if table is None:
        return None
    decel = []
    for ac, rp in (summary.replanned or {}).items():
        for p, prof in (rp.deceleration or {}).items():
            decel.append(
                f"- {p} on the {ac}: hardest deceleration {_fmt(prof.max_decel_mps2, 1.0, '.2f')} m/s^2 against "
                f"{_fmt(prof.drag_decel_at_mean_speed_mps2, 1.0, '.2f')} m/s^2 that drag alone sheds at its mean "
                f"airspeed; {_pct(prof.fraction_beyond_drag)} % of its slots brake harder than drag, "
                f"{_pct(prof.coasting_fraction)} % coast at the drag limit; the brakes must take "
                f"{_fmt(prof.braking_J, 1e-3, '.2f')} kJ per lap.")
    return "\n".join([
        "Algorithm 1 planned for each airframe with the energy it will really spend: no free braking (eta = 0, the "
        "required energy floored per quarter slot), the airframe's identified c1, c2 (drag-power fit) and mass, "
        "v_min = 1.3 x its stall speed and a_max from its bank limit. Flown EE is the worst-case secrecy on the flown "
        "path over the positive thrust work (the energy the propulsion supplied: a windmilling propeller's braking "
        "returns none); each plan's own model (the paper's for algorithm1, eta = 0 for the flight-aware plan) is "
        "evaluated on the flown air-relative track, against the net thrust work at eta = 1 and the positive at eta = 0.",
        "",
        table,
        *([""] + decel if decel else []),
    ])


def calibration_table(summary: RunSummary) -> str | None:
    """``summary.calibration`` (``uavrelay calibrate``) as a table: each iteration's coefficients,
    plan EE, flown EE, own-model error, track error, the coefficients fitted to its flight log with
    their 95 % intervals, and its status. None without it."""
    if not summary.calibration:
        return None
    headers = ["iteration", "c1 planned [kg/m]", "c2 planned [kg m^3/s^4]", "plan EE [bit/J]", "flown EE [bit/J]",
               "own model vs thrust work", "track RMS [m]", "c1 fitted (95 %)", "c2 fitted (95 %)", "status"]
    rows = []
    for r in summary.calibration:
        fit = r.fitted
        err = _num(r.own_model_error_pct)
        rows.append([str(r.iteration), _fmt(r.c1_kg_per_m, 1.0, ".4e"), _fmt(r.c2_kg_m3_per_s4, 1.0, ".1f"),
                     _fmt(r.plan_ee_bit_per_J, 1.0, ".1f"), _fmt(r.flown_ee_bit_per_J, 1.0, ".1f"),
                     f"{err:+.1f} %" if err is not None else NA, _fmt(r.track_error_rms_m, 1.0, ".1f"),
                     f"{_fmt(fit.c1_kg_per_m, 1.0, '.4e')} [{_fmt(fit.c1_ci95[0], 1.0, '.4e')}, {_fmt(fit.c1_ci95[1], 1.0, '.4e')}]" if fit else NA,
                     f"{_fmt(fit.c2_kg_m3_per_s4, 1.0, '.1f')} [{_fmt(fit.c2_ci95[0], 1.0, '.1f')}, {_fmt(fit.c2_ci95[1], 1.0, '.1f')}]" if fit else NA,
                     r.status])
    return _table(headers, rows, text_columns=1)


def calibration_section(summary: RunSummary) -> str | None:
    """The calibration loop (:func:`calibration_table`) with what it does and whether it settled.
    None without ``summary.calibration``."""
    table = calibration_table(summary)
    if table is None:
        return None
    verdict = ("The flown EE settled (changed by less than 1 %)." if summary.calibration_converged
               else "The flown EE did not settle within the iterations allowed.")
    return "\n".join([
        "Plan (flight-aware, eta = 0) -> fly -> fit c1, c2 to the flight's own log (thrust power, the kinetic and "
        "potential power removed exactly) -> re-plan with them, warm-started from the previous plan.",
        "", table, "", verdict])


def calibration_report(summary: RunSummary) -> str:
    """``report.md`` of a ``uavrelay calibrate`` run."""
    section = calibration_section(summary) or "No iteration finished."
    return (f"# uavrelay calibration: {summary.aircraft or NA} on {summary.scenario or NA}\n\n"
            f"## The calibration loop\n\n{section}\n")


def ranking_section(summary: RunSummary) -> str | None:
    """Per airframe and mode (``summary.rankings``): the plans ranked by EE as the model predicts and as flown,
    Kendall tau, and each plan's EE both ways. None without rankings."""
    if not summary.rankings:
        return None
    lines = ["Model EE: the plan's worst-case secrecy over the model energy of its own scenario (the paper's c1, c2; "
             "the airframe's identified ones for a re-plan). Flown EE: the worst-case secrecy "
             "on the flown path over the positive thrust work (per lap); *planned secrecy / measured* keeps the plan's "
             "secrecy and changes only the energy. Failed flights are listed, not ranked."]
    headers = ["plan", "status", "model EE [bit/J]", "flown EE [bit/J]", "planned secrecy / measured [bit/J]",
               "model rank", "flown rank", "track error rms [m]"]
    for key, r in summary.rankings.items():
        model_order, flown_order = list(r.model_order), list(r.flown_order)
        agree = "the orders agree" if r.agree else "the orders differ"
        lines += ["", f"### {key}", "",
                  f"Model order: {', '.join(model_order) or NA}. Flown order: {', '.join(flown_order) or NA}. "
                  f"Kendall tau = {_fmt(r.kendall_tau, 1.0, '.3f')} (1: the same order, -1: reversed; {agree}); "
                  f"against the planned-secrecy order {_fmt(r.kendall_tau_planned_secrecy, 1.0, '.3f')}.", ""]
        rows = []
        for p in r.plans:
            rows.append([p.plan, p.status, _fmt(p.model_ee_bit_per_J, 1.0, ".1f"),
                         _fmt(p.flown_ee_bit_per_J, 1.0, ".1f"), _fmt(p.planned_secrecy_flown_ee_bit_per_J, 1.0, ".1f"),
                         str(model_order.index(p.plan) + 1) if p.plan in model_order else NA,
                         str(flown_order.index(p.plan) + 1) if p.plan in flown_order else NA,
                         _fmt(p.track_error_rms_m, 1.0, ".2f")])
        lines.append(_table(headers, rows, text_columns=2) if rows else "No plans in this ranking: n/a.")
    return "\n".join(lines)


def failures_section(summary: RunSummary) -> str | None:
    """Failed and not-tracked flights (and failed re-plans) with their status line; None without flights."""
    flights = summary.all_flights
    if not flights:
        return None
    rows = [[e.name, e.status] for e in flights if not e.ok]
    rows += [[f"re-plan for {ac}", rp.status] for ac, rp in (summary.replanned or {}).items()
             if rp.status is not None and rp.status != "ok"]
    if not rows:
        return f"None: all {len(flights)} flights ended with status ok."
    untracked = sum(e.finished and not e.ok for e in flights)
    lead = (f"{len(rows) - untracked} failure(s) and {untracked} flight(s) not tracked (finished far from their plan: "
            "measured, not ranked)" if untracked else f"{len(rows)} failure(s)")
    return "\n".join([f"{lead}; the other flights of the run completed.", "",
                      _table(["flight", "status"], rows, text_columns=2)])


_DEVIATIONS = """\
uavrelay builds the corrected model of docs/model.md, not the paper's algebra; README.md, section
"Deviations from the paper", lists all eleven points. The ones that shape the numbers above:

- the worst-case eavesdropper distance is the exact minimum over the disk, not the paper's formula (item 1);
- a larger uncertainty radius *lowers* the worst-case EE; robustness is judged by evaluating the
  non-robust plan under the true worst case (item 10);
- the paper's Table I cannot be reached in its own geometry (the bound above, item 11), and the
  "circular" row matches Zeng & Zhang's non-secure single-user optimum, not a secrecy result;
- the energy model lets the required thrust power go negative (energy recovery); the floored
  prediction and the flights measure what that assumption is worth."""


MISSION_ENERGY_ROWS = 12   # legs shown in the report; the rest are in mission_energy.csv


def mission_energy_section(summary: RunSummary, run_dir: str | Path) -> str | None:
    """The mission's energy budget from ``run_dir/mission_energy.csv`` (mavlink_bridge.mission_energy):
    per leg (the first MISSION_ENERGY_ROWS) and the total, predicted electrical energy [Wh] and
    battery share [%]; None without the file."""
    import csv

    path = RunDirectory(Path(run_dir)).mission_energy_path
    if not path.is_file():
        return None
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    def number(text: Any) -> float | None:
        try:
            return float(text)
        except (TypeError, ValueError):
            return None

    rows = [{k: (v if k in ("leg", "from_seq", "to_seq") else number(v)) for k, v in r.items()} for r in rows]
    legs = [r for r in rows if r.get("leg") != "total"]
    total = next((r for r in rows if r.get("leg") == "total"), None)
    if not legs or total is None:
        return None
    table_rows = [[r["leg"], f"{r['from_seq']} -> {r['to_seq']}", _fmt(r["length_m"], fmt=".0f"), _fmt(r["airspeed_mps"], fmt=".1f"),
                   _fmt(r["turn_deg"], fmt=".0f"), _fmt(r["energy_Wh"], fmt=".2f"), _fmt(r["battery_pct"], fmt=".2f")]
                  for r in legs[:MISSION_ENERGY_ROWS]]
    if len(legs) > MISSION_ENERGY_ROWS:
        table_rows.append([f"... {len(legs) - MISSION_ENERGY_ROWS} more", "", "", "", "", "", ""])
    table_rows.append(["**total**", "", _fmt(total["length_m"], fmt=".0f"), "", "", _fmt(total["energy_Wh"], fmt=".2f"),
                       _fmt(total["battery_pct"], fmt=".2f")])
    names = list(summary.airframes or {})
    model = summary.airframes[names[0]].identified_electrical if names else None
    source = (f"{names[0]}'s identified electrical power (p0 + e1 v^3 + e2 n^2/v fitted to its trims, RMS "
              f"{_sig(model.fit_rms_W)} W)" if model is not None else "the airframe's identified electrical power")
    intro = (f"Predicted for the exported mission (`mission_energy.csv`; one lap of a looped mission) from {source}: "
             "each leg straight at its commanded airspeed, then the turn onto the next leg at the bank limit, its speed "
             "change's kinetic energy paid by thrust (slowing down never below no thrust work); battery "
             "share against `mission.param`'s BATT_CAPACITY.")
    return intro + "\n\n" + _table(["leg", "items", "length [m]", "airspeed [m/s]", "turn [deg]", "energy [Wh]", "battery [%]"],
                                    table_rows, text_columns=2)


def _figure_lines(run_dir: Path, figures: Sequence[str | Path]) -> list[str]:
    lines = []
    for f in figures:
        p = Path(f)
        full = p if p.is_absolute() else run_dir / p
        try:
            rel = Path(os.path.relpath(full, run_dir))
        except ValueError:  # another drive (Windows)
            rel = full
        caption = FIGURE_CAPTIONS.get(p.stem, p.stem.replace("_", " "))
        lines += [f"![{caption}]({rel.as_posix()})", "", f"*{caption}*", ""]
    return lines


def render_report(summary: RunSummary, figures: Sequence[str | Path] = (), *, run_dir: str | Path = ".",
                  title: str | None = None) -> str:
    """The report as markdown text (see the module docstring); figure links are relative to ``run_dir``."""
    d = Path(run_dir)
    name = title or f"uavrelay run: {d.resolve().name}"
    out = [f"# {name}", "",
           "Every number below is computed by uavrelay's evaluator and read from `summary.json`, except the rows "
           "marked *paper's claim*, which are the paper's Table I as printed; n/a marks a number the summary does "
           "not hold.", ""]
    said = findings_section(summary)
    if said:
        out += ["## What the flights say", "", said, ""]
    out += ["## Plans (the paper's Table I, computed)", "",
            "Averages over the N slots; rates under the true worst case over each adversary's disk, with greedy "
            "information causality; EE = worst-case secret bits per joule of propulsion energy.", "",
            plans_table(summary), "",
            "## The paper's Table I beside ours", "",
            paper_table(summary), "",
            "## The bound", "",
            bound_section(summary), ""]
    flights = flight_section(summary)
    out += ["## Flight validation", ""]
    out += [flights, ""] if flights else ["This run has no flights (planning only).", ""]
    for heading, section in (("Airframes: identified c1, c2", airframes_section),
                             ("Energy by flight segment", breakdown_section),
                             ("Stall check", stall_section),
                             ("Flight-aware plans against the paper-model plan", flight_aware_section),
                             ("Re-planned for the airframe", replanned_section),
                             ("EE ranking: model against flight", ranking_section),
                             ("Failed flights", failures_section)):
        text = section(summary)
        if text:
            out += [f"## {heading}", "", text, ""]
    budget = mission_energy_section(summary, d)
    if budget:
        out += ["## Mission energy budget", "", budget, ""]
    out += ["## Deviations from the paper", "", _DEVIATIONS, ""]
    if figures:
        out += ["## Figures", ""] + _figure_lines(d, figures)
    return "\n".join(out).rstrip() + "\n"


def write_report(run_dir: str | Path, summary: RunSummary, figures: Sequence[str | Path] = (), *,
                 title: str | None = None) -> Path:
    """Write ``run_dir/report.md`` atomically from the run's summary and the figure paths; returns its path.

    ``figures``: PNG paths (absolute, or relative to ``run_dir``), embedded in the given order.
    """
    d = Path(run_dir)
    path = RunDirectory(d).report_path
    atomic_write_text(path, render_report(summary, figures, run_dir=d, title=title))
    return path


@dataclass(frozen=True)
class RunOutputs:
    """What :func:`write_run_outputs` wrote, and how long each part took [s]."""

    recording: Path
    figures: tuple[Path, ...]
    report: Path
    recording_s: float
    figures_s: float
    report_s: float


def write_run_outputs(run: RunDirectory, contents: RunContents, *, primary: str = "algorithm1") -> RunOutputs:
    """The looking-at stage of ``uavrelay validate``, from what the run computed (``contents``:
    ``uavrelay validate`` passes its in-memory results; ``RunDirectory.load()`` reads a finished run).

    Writes ``recording.rrd``, ``figures/*.png`` and ``.svg`` (uavrelay.figures.run_figures; with
    flights also ``flight_power.png`` for the primary flight against its plan and
    ``flight_energy.png`` for every flight) and ``report.md`` into ``run``.
    """
    from mavlink_bridge.recording import write_recording

    from .figures import plot_energy_predicted_vs_measured, plot_power_along_flight, run_figures

    scenario, plans, flights, summary = contents.scenario, contents.plans, contents.flights, contents.summary
    t0 = time.perf_counter()
    rrd = write_recording(run.recording_path, scenario, plans, flights=flights, summary=summary, primary=primary)
    t1 = time.perf_counter()
    figs = run_figures(run.figures_dir, scenario, plans, primary=primary)
    primary_flight = summary.flight if summary is not None else None
    if PRIMARY_FLIGHT in flights:
        plan = plans.get(primary_flight.plan if primary_flight is not None else primary)
        figs.append(plot_power_along_flight(flights[PRIMARY_FLIGHT], scenario, run.figures_dir / "flight_power.png", plan=plan,
                                            identified=primary_flight.identified.coefficients if primary_flight else None))
    if summary is not None and summary.all_flights:
        figs.append(plot_energy_predicted_vs_measured(summary.all_flights, run.figures_dir / "flight_energy.png"))
    t2 = time.perf_counter()
    report = write_report(run.root, summary if summary is not None else RunSummary(), figs)
    return RunOutputs(rrd, tuple(figs), report, t1 - t0, t2 - t1, time.perf_counter() - t2)
