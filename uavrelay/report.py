"""``report.md``: what a run found, in words and tables (CONTRACT.md "A run directory").

Every computed number in the report is read from the run's ``summary.json`` (the one evaluator's
figures, uavrelay.summary, and flight_sim.validation's flight entries); the only constants here are
the paper's own Table I values, printed as the paper's claims beside them. A number the summary does
not hold (an older or partial summary, a failed flight) is shown as "n/a". Sections, in order:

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
from typing import Any, Callable, Mapping, Sequence

from mavlink_bridge.run_directory import RunContents, RunDirectory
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

#: What the report shows for a number the summary does not hold (older or partial summaries, failed flights).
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


def _ratio(entry: Mapping[str, Any], summary: Mapping[str, Any]) -> float | None:
    r = _num(entry.get("ratio_to_bound"))
    if r is not None:
        return r
    ee, cap = _num(entry.get("ee_bit_per_J")), _num((summary.get("bound") or {}).get("ee_max_bit_per_J"))
    return ee / cap if ee is not None and cap else None


def plans_table(summary: Mapping[str, Any]) -> str:
    """The Table I analogue: one row per plan of ``summary["plans"]``, plus its ratio to the bound."""
    plans = summary.get("plans") or {}
    headers = ["plan", *(c.header for c in PLAN_COLUMNS), "EE / bound", "converged (iterations)"]
    rows = []
    for name, e in plans.items():
        conv = {True: "yes", False: "no"}.get(e.get("converged"), NA)
        rows.append([name, *(_fmt(e.get(c.key), c.scale, c.fmt) for c in PLAN_COLUMNS),
                     _fmt(_ratio(e, summary), 1.0, ".3f"), f"{conv} ({e.get('iterations', NA)})"])
    return _table(headers, rows)


def paper_table(summary: Mapping[str, Any]) -> str:
    """The paper's Table I rows (its claims) each beside the uavrelay plan that corresponds to it."""
    plans = summary.get("plans") or {}
    headers = ["row", *(c.header for c in PLAN_COLUMNS)]
    rows = []
    for name, paper in PAPER_TABLE_I.items():
        rows.append([f"{paper.label}: paper's claim", *(format(getattr(paper, c.paper_field), c.fmt) for c in PLAN_COLUMNS)])
        e = plans.get(name)
        if e is None:
            rows.append([f"{name}: not computed in this run", *([NA] * len(PLAN_COLUMNS))])
        else:
            rows.append([f"{name}: uavrelay", *(_fmt(e.get(c.key), c.scale, c.fmt) for c in PLAN_COLUMNS)])
    return _table(headers, rows)


def bound_section(summary: Mapping[str, Any]) -> str:
    """The EE bound of MODEL.md item 11 and how far each plan is from it."""
    b = summary.get("bound") or {}
    cap = _num(b.get("ee_max_bit_per_J"))
    if cap is None:
        return "The summary holds no bound."
    point = b.get("point_m")
    where = f" at ({point[0]:.1f}, {point[1]:.1f}) m" if isinstance(point, (list, tuple)) and len(point) == 2 else ""
    paper = PAPER_TABLE_I["algorithm1"].ee_kbit_per_J
    lines = [
        f"No plan in this geometry can beat **{cap / 1e3:.3f} kbit/J**: the best per-slot worst-case secrecy is "
        f"{_fmt(b.get('secrecy_se_max'), 1.0, '.4f')} bit/s/Hz{where}, and the propulsion power never falls below its "
        f"straight-and-level minimum (MODEL.md item 11; `planner/bound.py`). The paper's claimed {paper:.2f} kbit/J is "
        f"{paper / (cap / 1e3):.1f} times this bound.",
        "",
    ]
    rows = [[name, _fmt(e.get("ee_bit_per_J"), 1e-3, ".3f"), _fmt(_ratio(e, summary), 1.0, ".3f")]
            for name, e in (summary.get("plans") or {}).items()]
    lines.append(_table(["plan", "EE [kbit/J]", "EE / bound"], rows))
    return "\n".join(lines)


def _flights(summary: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    flights = summary.get("flights")
    if isinstance(flights, Sequence) and not isinstance(flights, (str, bytes)) and flights:
        return [e for e in flights if isinstance(e, Mapping)]
    return [summary["flight"]] if isinstance(summary.get("flight"), Mapping) else []


def _get(d: Any, *keys: str) -> Any:
    """``d[k1][k2]...``, or None when a level is missing or not a mapping (older or partial summaries)."""
    for k in keys:
        if not isinstance(d, Mapping):
            return None
        d = d.get(k)
    return d


def _sig(x: Any, digits: int = 3) -> str:
    """``x`` with ``digits`` significant digits (a fit residual of 5.9e-12 W must not read 0.00)."""
    return _fmt(x, 1.0, f".{digits}g")


def _pct(fraction: Any, fmt: str = ".1f") -> str:
    """A fraction shown in percent."""
    return _fmt(fraction, 100.0, fmt)


def _flight_name(e: Mapping[str, Any]) -> str:
    """The flight's ``name`` (the ``flights/NAME.parquet`` stem), or ``plan-aircraft-mode`` for older summaries."""
    name = e.get("name")
    return str(name) if name else f"{e.get('plan', NA)}-{e.get('aircraft', NA)}-{e.get('mode', NA)}"


def _find_flight(summary: Mapping[str, Any], name: str) -> Mapping[str, Any] | None:
    for e in _flights(summary):
        if _flight_name(e) == name:
            return e
    return None


def _primary(summary: Mapping[str, Any]) -> Mapping[str, Any] | None:
    prim = summary.get("flight")
    if isinstance(prim, Mapping):
        return prim
    flights = _flights(summary)
    return flights[0] if flights else None


def _ok(e: Mapping[str, Any]) -> bool:
    """The flight flew its plan (status "ok"): ranked, and its numbers describe the plan."""
    return e.get("status") == "ok"


def _finished(e: Mapping[str, Any]) -> bool:
    """The flight ran to its end, tracked or not ("not tracked: ..."): its energies are measured."""
    return _ok(e) or str(e.get("status", "")).startswith("not tracked")


def _error_pct(e: Mapping[str, Any], pct_key: str, model_key: str) -> float | None:
    """The summary's error percentage, or (older summaries) ``100 (model - measured) / measured`` from its energies."""
    pct = _num(e.get(pct_key))
    if pct is not None:
        return pct
    model, measured = _num(e.get(model_key)), _num(_get(e, "measured_energy_J", "thrust_power"))
    return 100.0 * (model - measured) / measured if model is not None and measured else None


def _airframe_names(summary: Mapping[str, Any]) -> list[str]:
    """Airframes in the order ``summary["airframes"]`` lists them, then any other that flew."""
    frames = summary.get("airframes")
    names = [str(n) for n in frames] if isinstance(frames, Mapping) else []
    for e in _flights(summary):
        ac = e.get("aircraft")
        if ac is not None and str(ac) not in names:
            names.append(str(ac))
    return names


def _other_airframes(summary: Mapping[str, Any]) -> list[str]:
    """The airframes other than the primary flight's (the realistic ones, re-planned for)."""
    prim = _primary(summary)
    primary_ac = None if prim is None else prim.get("aircraft")
    return [n for n in _airframe_names(summary) if n != primary_ac]


def _replan(summary: Mapping[str, Any], aircraft: str) -> Mapping[str, Any] | None:
    rp = _get(summary, "replanned", aircraft)
    return rp if isinstance(rp, Mapping) else None


def _stall_speed(summary: Mapping[str, Any], aircraft: str) -> float | None:
    v = _num(_get(summary, "airframes", aircraft, "identified", "stall_speed_mps"))
    if v is not None:
        return v
    for e in _flights(summary):
        if e.get("aircraft") == aircraft:
            v = _num(_get(e, "identified", "stall_speed_mps")) or _num(_get(e, "stall_check", "stall_speed_mps"))
            if v is not None:
                return v
    return None


def _ranking_plan(summary: Mapping[str, Any], aircraft: str, mode: str, plan: str, key: str) -> float | None:
    return _num(_get(summary, "rankings", f"{aircraft}-{mode}", "plans", plan, key))


# --------------------------------------------------------------------------------------------
# "What the flights say": sentences generated from the numbers


#: How the sentences name a flight's ``braking`` configuration (flight_sim.fly.BRAKING).
_BRAKING = {"speed_brake": "speed brake", "propeller": "windmilling propeller"}


def _primary_sentence(e: Mapping[str, Any]) -> str | None:
    thrust = _num(_get(e, "measured_energy_J", "thrust_power"))
    model, floored = _num(e.get("model_energy_J")), _num(e.get("model_energy_floored_J"))
    err = _error_pct(e, "energy_error_pct", "model_energy_J")
    ferr = _error_pct(e, "energy_error_floored_pct", "model_energy_floored_J")
    if None in (thrust, model, floored, err, ferr):
        return None
    return (f"On the primary flight ({e.get('plan', NA)} on {e.get('aircraft', NA)}, {e.get('mode', NA)} mode) JSBSim "
            f"measured {thrust / 1e3:.1f} kJ of thrust work; the paper's model predicts {model / 1e3:.1f} kJ "
            f"({err:+.1f} %), and the floored prediction, which recovers no energy, {floored / 1e3:.1f} kJ ({ferr:+.1f} %).")


def _gap_sentence(e: Mapping[str, Any]) -> str | None:
    b = e.get("breakdown")
    if not isinstance(b, Mapping):
        return None
    gap, credited, brake = _num(b.get("gap_J")), _num(b.get("credited_J")), _num(b.get("brake_J"))
    residual = _num(b.get("residual_J"))
    if None in (gap, credited, brake):
        return None
    if gap <= 0:
        return (f"The model does not under-predict this flight (measured thrust work minus model {gap / 1e3:.1f} kJ); "
                f"it still credits {credited / 1e3:.1f} kJ as recovered while the required thrust power is negative.")
    credited_share = _num(b.get("credited_share"))
    brake_share = _num(b.get("brake_share"))
    credited_share = credited / gap if credited_share is None else credited_share
    brake_share = brake / gap if brake_share is None else brake_share
    text = (f"Of the {gap / 1e3:.1f} kJ the model misses, {credited / 1e3:.1f} kJ ({100 * credited_share:.1f} %) is energy it "
            f"books as recovered while the required thrust power is negative, i.e. braking it assumed free; the airframe's "
            f"{_BRAKING.get(str(e.get('braking')), 'brake')} dissipated {brake / 1e3:.1f} kJ ({100 * brake_share:.1f} % of the gap)")
    if residual is not None:
        text += f", and {residual / 1e3:.1f} kJ remain above the floored prediction"
    return text + "."


def _stall_sentence(summary: Mapping[str, Any], aircraft: str, prim: Mapping[str, Any]) -> str | None:
    plan, mode = prim.get("plan"), prim.get("mode")
    e = _find_flight(summary, f"{plan}-{aircraft}-{mode}")
    sc = _get(e, "stall_check")
    stall, limit = _num(_get(sc, "stall_speed_mps")), _num(_get(sc, "limit_mps"))
    frac, vmin = _num(_get(sc, "fraction_below")), _num(_get(sc, "min_speed_mps"))
    if None in (stall, limit, frac, vmin):
        return None
    margin = _num(_get(sc, "margin"))
    margin_text = f"{margin:.2g} x stall" if margin is not None else "stall plus margin"
    head = (f"The {aircraft} airframe stalls at {stall:.1f} m/s; the {plan} plan's slowest speed is {vmin:.1f} m/s, and it asks "
            f"for less than {limit:.1f} m/s ({margin_text}) in {100 * frac:.1f} % of its slots")
    if frac <= 0:
        return head + f": the {aircraft} can fly it as planned."
    track, track_prim = _num(e.get("track_error_rms_m")), _num(prim.get("track_error_rms_m"))
    text = head + f", so the {aircraft} cannot fly the paper's slow loops"
    if not _finished(e):
        return text + f": the flight {e.get('status', NA)}."
    if track is not None:
        text += f": flown anyway in {mode} mode, its track error was {track:.1f} m RMS"
        if track_prim is not None:
            text += f" ({prim.get('aircraft', NA)}: {track_prim:.1f} m)"
        if not _ok(e):
            text += ", so it is reported as not tracked and left out of the EE ranking"
    return text + "."


def _replan_sentence(summary: Mapping[str, Any], aircraft: str, prim: Mapping[str, Any]) -> str | None:
    rp = _replan(summary, aircraft)
    if rp is None:
        return None
    if "plan" not in rp:
        return f"Re-planning for the {aircraft} did not happen: {rp.get('status', NA)}."
    c1, c2, vmin = _num(rp.get("c1_kg_per_m")), _num(rp.get("c2_kg_m3_per_s4")), _num(rp.get("v_min_mps"))
    if None in (c1, c2, vmin):
        return None
    plan, mode, paper_plan = str(rp["plan"]), prim.get("mode"), prim.get("plan")
    text = (f"Re-planned with its identified c1 = {c1:.4g} kg/m, c2 = {c2:.4g} kg m^3/s^4 and v_min = {vmin:.1f} m/s, "
            f"Algorithm 1 ({plan}) promises {_fmt(_get(summary, 'plans', plan, 'ee_bit_per_J'), 1.0, '.0f')} bit/J")
    e = _find_flight(summary, f"{plan}-{aircraft}-{mode}")
    if e is None:
        return text + f"; it was not flown in {mode} mode."
    if not _ok(e):
        return text + f"; its flight {e.get('status', NA)}."
    thrust, model = _num(_get(e, "measured_energy_J", "thrust_power")), _num(e.get("model_energy_J"))
    err = _error_pct(e, "energy_error_pct", "model_energy_J")
    if None not in (thrust, model, err):
        text += (f"; flown in {mode} mode it measured {thrust / 1e3:.1f} kJ of thrust work against the model's "
                 f"{model / 1e3:.1f} kJ ({err:+.1f} %)")
    flown = _ranking_plan(summary, aircraft, str(mode), plan, "flown_ee_bit_per_J")
    flown_paper = _ranking_plan(summary, aircraft, str(mode), str(paper_plan), "flown_ee_bit_per_J")
    if flown is not None:
        text += f" and reached {flown:.0f} bit/J in flight"
        if flown_paper is not None:
            text += f", against {flown_paper:.0f} bit/J for the {paper_plan} plan on the same airframe"
    return text + "."


def _ranking_sentence(summary: Mapping[str, Any]) -> str | None:
    rankings = summary.get("rankings")
    if not isinstance(rankings, Mapping) or not rankings:
        return None
    parts = []
    for key, r in rankings.items():
        tau = _num(_get(r, "kendall_tau"))
        agree = _get(r, "agree")
        verdict = {True: "same order", False: "orders differ"}.get(agree, NA)
        parts.append(f"{_fmt(tau, 1.0, '.2f')} on {key} ({verdict})")
    return ("Ranked by EE, the model's order and the order measured in flight have Kendall tau "
            + ", ".join(parts) + " (1: the same order, -1: reversed).")


def _failure_sentence(summary: Mapping[str, Any]) -> str | None:
    flights = _flights(summary)
    if not flights:
        return None
    failed = [e for e in flights if not _finished(e)]
    untracked = [e for e in flights if _finished(e) and not _ok(e)]
    said = (f"{len(failed)} of {len(flights)} flights failed: " + ", ".join(f"{_flight_name(e)} ({e.get('status', NA)})" for e in failed) + "."
            if failed else f"All {len(flights)} flights completed.")
    if untracked:
        said += (f" {len(untracked)} finished far from their plan (measured, not ranked): "
                 + ", ".join(f"{_flight_name(e)} ({e.get('status', NA)})" for e in untracked) + ".")
    return said


def findings(summary: Mapping[str, Any]) -> list[str]:
    """The report's opening sentences, each generated from ``summary.json``'s numbers (none when they are missing).

    In order: the primary flight's measured thrust work against the model and the floored
    prediction; the gap and the shares of it the model credits as recovered and the brake
    dissipated (``breakdown``); for every other airframe its stall check on the primary plan and
    how its re-plan (``replanned``) fares in flight; the Kendall tau of each ranking; the failures.
    """
    prim = _primary(summary)
    if prim is None:
        return []
    out = [_primary_sentence(prim), _gap_sentence(prim)]
    for ac in _other_airframes(summary):
        out += [_stall_sentence(summary, ac, prim), _replan_sentence(summary, ac, prim)]
    out += [_ranking_sentence(summary), _failure_sentence(summary)]
    return [s for s in out if s]


def findings_section(summary: Mapping[str, Any]) -> str | None:
    """"What the flights say": :func:`findings` as one paragraph; None without flights."""
    sentences = findings(summary)
    return " ".join(sentences) if sentences else None


# --------------------------------------------------------------------------------------------
# Tables of the flights


def flight_section(summary: Mapping[str, Any]) -> str | None:
    """Measured against modelled energy per flight (kJ), the errors, track and timing error and the status; None without flights."""
    flights = _flights(summary)
    if not flights:
        return None

    def meas(e: Mapping[str, Any], k: str) -> Any:
        return _get(e, "measured_energy_J", k)

    cols: list[tuple[str, Callable[[Mapping[str, Any]], str]]] = [
        ("plan", lambda e: str(e.get("plan", NA))),
        ("aircraft", lambda e: str(e.get("aircraft", NA))),
        ("mode", lambda e: str(e.get("mode", NA))),
        ("status", lambda e: str(e.get("status", NA))),
        ("model [kJ]", lambda e: _fmt(e.get("model_energy_J"), 1e-3)),
        ("model floored [kJ]", lambda e: _fmt(e.get("model_energy_floored_J"), 1e-3)),
        ("model identified [kJ]", lambda e: _fmt(e.get("model_energy_identified_J"), 1e-3)),
        ("measured thrust [kJ]", lambda e: _fmt(meas(e, "thrust_power"), 1e-3)),
        ("measured drag [kJ]", lambda e: _fmt(meas(e, "drag_power"), 1e-3)),
        ("shaft [kJ]", lambda e: _fmt(meas(e, "shaft"), 1e-3)),
        ("electrical [kJ]", lambda e: _fmt(meas(e, "electrical"), 1e-3)),
        ("brake [kJ]", lambda e: _fmt(meas(e, "brake"), 1e-3)),
        ("model error [%]", lambda e: _fmt(e.get("energy_error_pct"), 1.0, ".2f")),
        ("floored error [%]", lambda e: _fmt(e.get("energy_error_floored_pct"), 1.0, ".2f")),
        ("track error rms / max [m]", lambda e: f"{_fmt(e.get('track_error_rms_m'), 1.0, '.2f')} / {_fmt(e.get('track_error_max_m'), 1.0, '.2f')}"),
        ("timing lag rms / max [s]", lambda e: f"{_fmt(e.get('timing_error_s'), 1.0, '.3f')} / {_fmt(_get(e, 'timing_error', 'lag_max_abs_s'), 1.0, '.3f')}"),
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


def airframes_section(summary: Mapping[str, Any]) -> str | None:
    """Identified c1, c2 of each airframe: the drag-power fit (``identified``) and the thrust-power fit
    (``identified_thrust``), their RMS residuals to three significant digits, stall speed and mass.

    From ``summary["airframes"]``; older summaries without it fall back on each flight's entries.
    None when neither exists.
    """
    frames: dict[str, Mapping[str, Any]] = {}
    if isinstance(summary.get("airframes"), Mapping):
        frames = {str(k): v for k, v in summary["airframes"].items() if isinstance(v, Mapping)}
    for e in _flights(summary):
        ac = e.get("aircraft")
        if ac is not None and str(ac) not in frames and isinstance(e.get("identified"), Mapping):
            frames[str(ac)] = {"identified": e.get("identified"), "identified_thrust": e.get("identified_thrust")}
    if not frames:
        return None
    headers = ["airframe", "mass [kg]", "stall speed [m/s]", "drag fit c1 [kg/m]", "drag fit c2 [kg m^3/s^4]",
               "drag fit rms [W]", "thrust fit c1 [kg/m]", "thrust fit c2 [kg m^3/s^4]", "thrust fit rms [W]"]
    rows = []
    for name, a in frames.items():
        d, t = a.get("identified"), a.get("identified_thrust")
        rows.append([name, _fmt(a.get("mass_kg"), 1.0, ".2f"), _fmt(_get(d, "stall_speed_mps"), 1.0, ".2f"),
                     _fmt(_get(d, "c1"), 1.0, ".4e"), _fmt(_get(d, "c2"), 1.0, ".1f"), _sig(_get(d, "fit_rms_W")),
                     _fmt(_get(t, "c1"), 1.0, ".4e"), _fmt(_get(t, "c2"), 1.0, ".1f"), _sig(_get(t, "fit_rms_W"))])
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
    """A breakdown column: header, key path into a segment entry, scale to the shown unit, format."""

    header: str
    path: tuple[str, ...]
    scale: float
    fmt: str


#: The energy-breakdown columns, read from ``breakdown["segments"][NAME]`` (flight_sim.validation.SegmentEnergy).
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


def _breakdown_rows(b: Mapping[str, Any]) -> list[tuple[str, Mapping[str, Any]]]:
    """(label, segment entry): the segments, the total, then the turn split by along-track acceleration."""
    rows: list[tuple[str, Mapping[str, Any]]] = []
    segs = b.get("segments")
    if isinstance(segs, Mapping):
        rows += [(str(k), v) for k, v in segs.items() if isinstance(v, Mapping)]
    if isinstance(b.get("total"), Mapping):
        rows.append(("total", b["total"]))
    detail = b.get("turn_detail")
    if isinstance(detail, Mapping):
        rows += [(str(k).replace("turn_", "turn: ", 1), v) for k, v in detail.items() if isinstance(v, Mapping)]
    return rows


def _share(fraction: Any) -> str:
    v = _num(fraction)
    return "share n/a: the model does not under-predict" if v is None else f"{100 * v:.1f} % of the gap"


def breakdown_table(entry: Mapping[str, Any]) -> str:
    """One flight's energy by segment (straight, turn, accelerating, decelerating, total, and the turn split
    into accelerating / decelerating / steady) and the attribution of its gap; "n/a" text without a breakdown."""
    b = entry.get("breakdown")
    if not isinstance(b, Mapping):
        return f"No energy breakdown for this flight (status: {entry.get('status', NA)}): n/a."
    rows = [[label, *(_fmt(_get(seg, *c.path), c.scale, c.fmt) for c in BREAKDOWN_COLUMNS)] for label, seg in _breakdown_rows(b)]
    table = _table(["segment", *(c.header for c in BREAKDOWN_COLUMNS)], rows)
    attribution = (
        f"Gap (measured thrust work - model): {_fmt(b.get('gap_J'), 1e-3)} kJ; credited by the model as recovered "
        f"(floored - model): {_fmt(b.get('credited_J'), 1e-3)} kJ ({_share(b.get('credited_share'))}); "
        f"brake dissipation: {_fmt(b.get('brake_J'), 1e-3)} kJ ({_share(b.get('brake_share'))}); "
        f"regenerated: {_fmt(b.get('regenerated_J'), 1e-3)} kJ; residual (measured thrust - floored): "
        f"{_fmt(b.get('residual_J'), 1e-3)} kJ. Log-integrated thrust work against the meter's: "
        f"{_fmt(b.get('log_vs_meter_pct'), 1.0, '.3f')} %."
    )
    return "\n".join([table, "", attribution])


def _breakdown_flights(summary: Mapping[str, Any]) -> list[tuple[str, str, Mapping[str, Any] | None]]:
    """(name, caption, entry or None): the primary flight, and for every other airframe the primary plan
    and its re-plan, in the primary flight's mode."""
    prim = _primary(summary)
    if prim is None:
        return []
    plan, mode = prim.get("plan"), prim.get("mode")
    out: list[tuple[str, str, Mapping[str, Any] | None]] = [(_flight_name(prim), "the primary flight", prim)]
    for ac in _other_airframes(summary):
        name = f"{plan}-{ac}-{mode}"
        out.append((name, f"the {plan} plan on the {ac}", _find_flight(summary, name)))
        rp = _replan(summary, ac)
        if rp is not None and rp.get("plan"):
            name = f"{rp['plan']}-{ac}-{mode}"
            out.append((name, f"Algorithm 1 re-planned for the {ac}", _find_flight(summary, name)))
    return out


def breakdown_section(summary: Mapping[str, Any]) -> str | None:
    """The energy breakdown of the primary flight and of the other airframes' flights (:func:`breakdown_table`)."""
    chosen = _breakdown_flights(summary)
    if not chosen:
        return None
    b = _get(summary, "flight", "breakdown", "thresholds")
    turn, accel = _fmt(_get(b, "turn_mps2"), 1.0, ".2g"), _fmt(_get(b, "accel_mps2"), 1.0, ".2g")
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


def stall_section(summary: Mapping[str, Any]) -> str | None:
    """Per airframe and plan, where the plan asks for less than margin x the airframe's stall speed (``stall_check``);
    a generated verdict per airframe. None when no flight carries a stall check."""
    seen: dict[tuple[str, str], Mapping[str, Any]] = {}
    for e in _flights(summary):
        key = (str(e.get("aircraft", NA)), str(e.get("plan", NA)))
        if key not in seen and isinstance(e.get("stall_check"), Mapping):
            seen[key] = e["stall_check"]
    if not seen:
        return None
    headers = ["airframe", "plan", "stall speed [m/s]", "margin", "limit [m/s]", "min planned speed [m/s]",
               "slots below [%]", "below, with load factor [%]", "time below [s]", "verdict"]
    rows = []
    for (ac, plan), sc in seen.items():
        verdict = _stall_verdict(sc)
        rows.append([ac, plan, _fmt(sc.get("stall_speed_mps"), 1.0, ".2f"), _fmt(sc.get("margin"), 1.0, ".2f"),
                     _fmt(sc.get("limit_mps"), 1.0, ".2f"), _fmt(sc.get("min_speed_mps"), 1.0, ".2f"),
                     _pct(sc.get("fraction_below")), _pct(sc.get("fraction_below_turning")),
                     _fmt(sc.get("time_below_s"), 1.0, ".1f"), verdict])
    prim = _primary(summary)
    primary_plan = None if prim is None else prim.get("plan")
    verdicts = []
    for ac in dict.fromkeys(k[0] for k in seen):
        below = [(plan, sc) for (a, plan), sc in seen.items() if a == ac and (_num(sc.get("fraction_below")) or 0) > 0]
        total = sum(1 for a, _ in seen if a == ac)
        sc_primary = seen.get((ac, str(primary_plan)))
        frac = _num(_get(sc_primary, "fraction_below"))
        text = f"- {ac}: {len(below)} of {total} plans ask for speeds below the limit"
        if below:
            text += " (" + ", ".join(f"{p} {_pct(sc.get('fraction_below'))} %" for p, sc in below) + " of the slots)"
        if frac is not None and frac > 0:
            text += (f"; the {primary_plan} plan's slowest speed is {_fmt(sc_primary.get('min_speed_mps'), 1.0, '.1f')} m/s "
                     f"against a limit of {_fmt(sc_primary.get('limit_mps'), 1.0, '.1f')} m/s: the {ac} cannot fly the "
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


def _stall_verdict(sc: Mapping[str, Any]) -> str:
    """"below the limit" (1 g), "below in turns" (only with the load factor), "above the high limit", "ok" or n/a."""
    below, turning = _num(sc.get("fraction_below")), _num(sc.get("fraction_below_turning"))
    if below is not None and below > 0:
        return "below the limit"
    if turning is not None and turning > 0:
        return "below in turns"
    if sc.get("slots_above"):
        return "above the high limit"
    ok = sc.get("ok")
    return "ok" if ok is True or (ok is None and below == 0) else NA


def replanned_section(summary: Mapping[str, Any]) -> str | None:
    """``summary["replanned"]``: the scenario re-planned for each airframe (its identified c1, c2, v_min from its
    stall speed, v_max from its envelope) and how the plan fares, modelled and flown. None without it."""
    rp_all = summary.get("replanned")
    if not isinstance(rp_all, Mapping) or not rp_all:
        return None
    prim = _primary(summary)
    mode = str(prim.get("mode")) if prim is not None else "tracking"
    headers = ["airframe", "plan", "scenario", "c1 [kg/m]", "c2 [kg m^3/s^4]", "v_min [m/s]", "v_min / stall speed",
               "v_max [m/s]", "model EE [bit/J]", f"flown EE, {mode} [bit/J]", "status"]
    rows = []
    for ac, rp in rp_all.items():
        if not isinstance(rp, Mapping):
            continue
        plan = rp.get("plan")
        vmin, stall = _num(rp.get("v_min_mps")), _stall_speed(summary, str(ac))
        flight = _find_flight(summary, f"{plan}-{ac}-{mode}") if plan else None
        status = rp.get("status") or (flight.get("status", NA) if flight is not None else "not flown")
        rows.append([str(ac), str(plan) if plan else NA, str(rp.get("scenario", NA)), _fmt(rp.get("c1_kg_per_m"), 1.0, ".4e"),
                     _fmt(rp.get("c2_kg_m3_per_s4"), 1.0, ".1f"), _fmt(vmin, 1.0, ".2f"),
                     _fmt(vmin / stall if vmin is not None and stall else None, 1.0, ".2f"), _fmt(rp.get("v_max_mps"), 1.0, ".2f"),
                     _fmt(_get(summary, "plans", str(plan), "ee_bit_per_J"), 1.0, ".1f") if plan else NA,
                     _fmt(_ranking_plan(summary, str(ac), mode, str(plan), "flown_ee_bit_per_J"), 1.0, ".1f") if plan else NA,
                     str(status)])
    notes = []
    for ac, rp in rp_all.items():
        plan = _get(rp, "plan")
        sc = _get(_find_flight(summary, f"{plan}-{ac}-{mode}"), "stall_check") if plan else None
        vmin, below, turning = _num(_get(sc, "min_speed_mps")), _num(_get(sc, "fraction_below")), _num(_get(sc, "fraction_below_turning"))
        if None not in (vmin, below, turning):
            notes.append(f"- {plan} on the {ac}: slowest planned speed {vmin:.2f} m/s against a 1 g limit of "
                         f"{_fmt(_get(sc, 'limit_mps'), 1.0, '.2f')} m/s; {100 * below:.1f} % of its slots below it, "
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
    paper_flight: Mapping[str, Any] | None
    aware_flight: Mapping[str, Any]
    paper_flown_ee_bit_per_J: float | None
    aware_flown_ee_bit_per_J: float | None
    paper_error_pct: float | None
    aware_error_pct: float | None
    paper_brake_J: float | None
    aware_brake_J: float | None

    @property
    def ranked(self) -> bool:
        """Both flights flew their plans (status ok), so their flown EE compare."""
        return self.paper_flight is not None and _ok(self.paper_flight) and _ok(self.aware_flight)

    @property
    def gain_pct(self) -> float | None:
        """``100 (EE_aware / EE_paper - 1)`` of the flown EE [%]; None unless both are ranked."""
        a, p = self.aware_flown_ee_bit_per_J, self.paper_flown_ee_bit_per_J
        return 100.0 * (a / p - 1.0) if a and p and self.ranked else None


def flight_aware_comparisons(summary: Mapping[str, Any], paper_plan: str = "algorithm1") -> list[FlightAwareComparison]:
    """Every airframe with a flight-aware plan (``summary["replanned"][AIRFRAME]["plan"]`` =
    ``flight_aware_AIRFRAME``), in each mode it was flown, against ``paper_plan`` on the same airframe."""
    rp_all = summary.get("replanned")
    if not isinstance(rp_all, Mapping):
        return []
    out = []
    for ac, rp in rp_all.items():
        plan = _get(rp, "plan")
        if not isinstance(plan, str) or not plan.startswith("flight_aware_"):
            continue
        for mode in ("tracking", "mission"):
            paper_e, aware_e = _find_flight(summary, f"{paper_plan}-{ac}-{mode}"), _find_flight(summary, f"{plan}-{ac}-{mode}")
            if aware_e is None:
                continue
            paper_err = _num(paper_e.get("own_model_error_pct")) if paper_e is not None and _finished(paper_e) else None
            out.append(FlightAwareComparison(
                str(ac), mode, paper_plan, plan, paper_e, aware_e,
                _ranking_plan(summary, str(ac), mode, paper_plan, "flown_ee_bit_per_J"),
                _ranking_plan(summary, str(ac), mode, plan, "flown_ee_bit_per_J"),
                paper_err, _num(aware_e.get("own_model_error_pct")) if _finished(aware_e) else None,
                _num(_get(paper_e, "measured_energy_J", "brake")), _num(_get(aware_e, "measured_energy_J", "brake"))))
    return out


def flight_aware_table(summary: Mapping[str, Any]) -> str | None:
    """:func:`flight_aware_comparisons` as a table (a flight that is not ranked shows its status, the
    gain "not ranked"); None without flight-aware flights."""
    rows = []
    for c in flight_aware_comparisons(summary):
        def flown(ee: float | None, e: Mapping[str, Any] | None) -> str:
            return _fmt(ee, 1.0, ".0f") if ee and (e is None or _ok(e)) else str(_get(e, "status") or NA)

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


def flight_aware_section(summary: Mapping[str, Any]) -> str | None:
    """Each airframe's flight-aware plan (eta = 0, its own coefficients and limits) against the
    paper-model plan on the same airframe (:func:`flight_aware_table`: flown EE, each plan's own
    model against the measured thrust work, brake energy), and the decelerations each plan asks
    for against what drag alone sheds. None without flight-aware plans."""
    table = flight_aware_table(summary)
    if table is None:
        return None
    decel = []
    for ac, rp in (summary.get("replanned") or {}).items():
        d = _get(rp, "deceleration")
        if isinstance(d, Mapping):
            for p, prof in d.items():
                if not isinstance(prof, Mapping):
                    continue
                decel.append(
                    f"- {p} on the {ac}: hardest deceleration {_fmt(prof.get('max_decel_mps2'), 1.0, '.2f')} m/s^2 against "
                    f"{_fmt(prof.get('drag_decel_at_mean_speed_mps2'), 1.0, '.2f')} m/s^2 that drag alone sheds at its mean "
                    f"airspeed; {_pct(prof.get('fraction_beyond_drag'))} % of its slots brake harder than drag, "
                    f"{_pct(prof.get('coasting_fraction'))} % coast at the drag limit; the brakes must take "
                    f"{_fmt(prof.get('braking_J'), 1e-3, '.2f')} kJ per lap.")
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


def calibration_table(summary: Mapping[str, Any]) -> str | None:
    """``summary["calibration"]`` (``uavrelay calibrate``) as a table: each iteration's coefficients,
    plan EE, flown EE, own-model error, track error, the coefficients fitted to its flight log with
    their 95 % intervals, and its status. None without it."""
    cal = summary.get("calibration")
    if not isinstance(cal, list) or not cal:
        return None
    headers = ["iteration", "c1 planned [kg/m]", "c2 planned [kg m^3/s^4]", "plan EE [bit/J]", "flown EE [bit/J]",
               "own model vs thrust work", "track RMS [m]", "c1 fitted (95 %)", "c2 fitted (95 %)", "status"]
    rows = []
    for r in cal:
        fit = r.get("fitted") or {}
        ci1, ci2 = fit.get("c1_ci95") or [None, None], fit.get("c2_ci95") or [None, None]
        err = _num(r.get("own_model_error_pct"))
        rows.append([str(r.get("iteration")), _fmt(r.get("c1_kg_per_m"), 1.0, ".4e"), _fmt(r.get("c2_kg_m3_per_s4"), 1.0, ".1f"),
                     _fmt(r.get("plan_ee_bit_per_J"), 1.0, ".1f"), _fmt(r.get("flown_ee_bit_per_J"), 1.0, ".1f"),
                     f"{err:+.1f} %" if err is not None else NA, _fmt(r.get("track_error_rms_m"), 1.0, ".1f"),
                     f"{_fmt(fit.get('c1_kg_per_m'), 1.0, '.4e')} [{_fmt(ci1[0], 1.0, '.4e')}, {_fmt(ci1[1], 1.0, '.4e')}]" if fit else NA,
                     f"{_fmt(fit.get('c2_kg_m3_per_s4'), 1.0, '.1f')} [{_fmt(ci2[0], 1.0, '.1f')}, {_fmt(ci2[1], 1.0, '.1f')}]" if fit else NA,
                     str(r.get("status", NA))])
    return _table(headers, rows, text_columns=1)


def calibration_section(summary: Mapping[str, Any]) -> str | None:
    """The calibration loop (:func:`calibration_table`) with what it does and whether it settled.
    None without ``summary["calibration"]``."""
    table = calibration_table(summary)
    if table is None:
        return None
    verdict = ("The flown EE settled (changed by less than 1 %)." if summary.get("calibration_converged")
               else "The flown EE did not settle within the iterations allowed.")
    return "\n".join([
        "Plan (flight-aware, eta = 0) -> fly -> fit c1, c2 to the flight's own log (thrust power, the kinetic and "
        "potential power removed exactly) -> re-plan with them, warm-started from the previous plan.",
        "", table, "", verdict])


def calibration_report(summary: Mapping[str, Any]) -> str:
    """``report.md`` of a ``uavrelay calibrate`` run."""
    section = calibration_section(summary) or "No iteration finished."
    return (f"# uavrelay calibration: {summary.get('aircraft', NA)} on {summary.get('scenario', NA)}\n\n"
            f"## The calibration loop\n\n{section}\n")


def ranking_section(summary: Mapping[str, Any]) -> str | None:
    """Per airframe and mode (``summary["rankings"]``): the plans ranked by EE as the model predicts and as flown,
    Kendall tau, and each plan's EE both ways. None without rankings."""
    rankings = summary.get("rankings")
    if not isinstance(rankings, Mapping) or not rankings:
        return None
    lines = ["Model EE: the plan's worst-case secrecy over the model energy of its own scenario (the paper's c1, c2; "
             "the airframe's identified ones for a re-plan). Flown EE: the worst-case secrecy "
             "on the flown path over the positive thrust work (per lap); *planned secrecy / measured* keeps the plan's "
             "secrecy and changes only the energy. Failed flights are listed, not ranked."]
    headers = ["plan", "status", "model EE [bit/J]", "flown EE [bit/J]", "planned secrecy / measured [bit/J]",
               "model rank", "flown rank", "track error rms [m]"]
    for key, r in rankings.items():
        if not isinstance(r, Mapping):
            continue
        model_order = [str(p) for p in (r.get("model_order") or [])]
        flown_order = [str(p) for p in (r.get("flown_order") or [])]
        agree = {True: "the orders agree", False: "the orders differ"}.get(r.get("agree"), "agreement n/a")
        lines += ["", f"### {key}", "",
                  f"Model order: {', '.join(model_order) or NA}. Flown order: {', '.join(flown_order) or NA}. "
                  f"Kendall tau = {_fmt(r.get('kendall_tau'), 1.0, '.3f')} (1: the same order, -1: reversed; {agree}); "
                  f"against the planned-secrecy order {_fmt(r.get('kendall_tau_planned_secrecy'), 1.0, '.3f')}.", ""]
        plans = r.get("plans") if isinstance(r.get("plans"), Mapping) else {}
        rows = []
        for plan, p in plans.items():
            p = p if isinstance(p, Mapping) else {}
            rows.append([str(plan), str(p.get("status", NA)), _fmt(p.get("model_ee_bit_per_J"), 1.0, ".1f"),
                         _fmt(p.get("flown_ee_bit_per_J"), 1.0, ".1f"), _fmt(p.get("planned_secrecy_flown_ee_bit_per_J"), 1.0, ".1f"),
                         str(model_order.index(plan) + 1) if plan in model_order else NA,
                         str(flown_order.index(plan) + 1) if plan in flown_order else NA,
                         _fmt(p.get("track_error_rms_m"), 1.0, ".2f")])
        lines.append(_table(headers, rows, text_columns=2) if rows else "No plans in this ranking: n/a.")
    return "\n".join(lines)


def failures_section(summary: Mapping[str, Any]) -> str | None:
    """Failed and not-tracked flights (and failed re-plans) with their status line; None without flights."""
    flights = _flights(summary)
    if not flights:
        return None
    rows = [[_flight_name(e), str(e.get("status", NA))] for e in flights if not _ok(e)]
    rp_all = summary.get("replanned")
    if isinstance(rp_all, Mapping):
        rows += [[f"re-plan for {ac}", str(rp.get("status"))] for ac, rp in rp_all.items()
                 if isinstance(rp, Mapping) and str(rp.get("status", "ok")) != "ok"]
    if not rows:
        return f"None: all {len(flights)} flights ended with status ok."
    untracked = sum(_finished(e) and not _ok(e) for e in flights)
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


def mission_energy_section(summary: Mapping[str, Any], run_dir: str | Path) -> str | None:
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
    names = list(summary.get("airframes") or {})
    model = _get(summary, "airframes", names[0], "identified_electrical") if names else None
    source = (f"{names[0]}'s identified electrical power (p0 + e1 v^3 + e2 n^2/v fitted to its trims, RMS "
              f"{_sig(model.get('fit_rms_W'))} W)" if isinstance(model, Mapping) else "the airframe's identified electrical power")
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


def render_report(summary: Mapping[str, Any], figures: Sequence[str | Path] = (), *, run_dir: str | Path = ".",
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


def write_report(run_dir: str | Path, summary: Mapping[str, Any], figures: Sequence[str | Path] = (), *,
                 title: str | None = None) -> Path:
    """Write ``run_dir/report.md`` atomically from the summary dict and the figure paths; returns its path.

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
    if "flight" in flights:
        plan = plans.get(primary_flight.plan if primary_flight is not None else primary)
        figs.append(plot_power_along_flight(flights["flight"], scenario, run.figures_dir / "flight_power.png", plan=plan,
                                            identified=primary_flight.identified.coefficients if primary_flight else None))
    if summary is not None and summary.all_flights:
        figs.append(plot_energy_predicted_vs_measured(summary.all_flights, run.figures_dir / "flight_energy.png"))
    t2 = time.perf_counter()
    report = write_report(run.root, summary.to_json() if summary is not None else {}, figs)
    return RunOutputs(rrd, tuple(figs), report, t1 - t0, t2 - t1, time.perf_counter() - t2)
