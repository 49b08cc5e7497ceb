"""``report.md``: what a run found, in words and tables (CONTRACT.md "A run directory").

Every computed number in the report is read from the run's ``summary.json`` (the one evaluator's
figures, uavrelay.summary); the only constants here are the paper's own Table I values, printed as
the paper's claims beside them. Sections: the Table I analogue for every plan, the paper's rows
beside ours, the EE bound (MODEL.md item 11) and each plan's ratio to it, the flight validation
(when the summary has flights), the deviations from the paper (short; the README has them in
full), and every figure embedded.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from planner.files import atomic_write_text

__all__ = ["PaperRow", "PAPER_TABLE_I", "PLAN_COLUMNS", "FIGURE_CAPTIONS", "plans_table", "paper_table",
           "bound_section", "flight_section", "render_report", "write_report", "RunOutputs", "write_run_outputs"]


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

_DASH = "–"


def _num(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(float(x)) else None


def _fmt(x: Any, scale: float = 1.0, fmt: str = ".3f") -> str:
    v = _num(x)
    return _DASH if v is None else format(v * scale, fmt)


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
        conv = {True: "yes", False: "no"}.get(e.get("converged"), _DASH)
        rows.append([name, *(_fmt(e.get(c.key), c.scale, c.fmt) for c in PLAN_COLUMNS),
                     _fmt(_ratio(e, summary), 1.0, ".3f"), f"{conv} ({e.get('iterations', _DASH)})"])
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
            rows.append([f"{name}: not computed in this run", *([_DASH] * len(PLAN_COLUMNS))])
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
    if flights:
        return list(flights)
    return [summary["flight"]] if summary.get("flight") else []


def flight_section(summary: Mapping[str, Any]) -> str | None:
    """Measured against modelled energy per flight (kJ), the errors and the status; None without flights."""
    flights = _flights(summary)
    if not flights:
        return None

    def meas(e: Mapping[str, Any], k: str) -> Any:
        return (e.get("measured_energy_J") or {}).get(k)

    cols: list[tuple[str, Callable[[Mapping[str, Any]], str]]] = [
        ("plan", lambda e: str(e.get("plan", _DASH))),
        ("aircraft", lambda e: str(e.get("aircraft", _DASH))),
        ("mode", lambda e: str(e.get("mode", _DASH))),
        ("status", lambda e: str(e.get("status", _DASH))),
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
    ]
    lines = [
        "Energies over each flight: the paper's model on the flown velocities (with the paper's c1, c2; floored at zero "
        "required thrust power, i.e. no energy recovery; with the airframe's identified c1, c2) against what JSBSim "
        "measured. The error compares the model with the measured thrust-power energy; it is a finding, not a target.",
        "",
        _table([c[0] for c in cols], [[f(e) for _, f in cols] for e in flights], text_columns=4),
    ]
    ident = [(e, e.get("identified")) for e in flights if isinstance(e.get("identified"), Mapping)]
    if ident:
        lines += ["", "Identified c1, c2 of each airframe (fitted to its aerodynamic drag power; the model's own "
                  "c1, c2 are in `scenario.toml`):", ""]
        seen = set()
        for e, idf in ident:
            if e.get("aircraft") in seen:
                continue
            seen.add(e.get("aircraft"))
            lines.append(f"- {e.get('aircraft', _DASH)}: c1 = {_fmt(idf.get('c1'), 1.0, '.4e')} kg/m, c2 = {_fmt(idf.get('c2'), 1.0, '.1f')} "
                         f"kg m^3/s^4, fit rms {_fmt(idf.get('fit_rms_W'), 1.0, '.2f')} W, stall {_fmt(idf.get('stall_speed_mps'), 1.0, '.1f')} m/s")
    return "\n".join(lines)


_DEVIATIONS = """\
uavrelay builds the corrected model of MODEL.md, not the paper's algebra; README.md, section
"Deviations from the paper", lists all eleven points. The ones that shape the numbers above:

- the worst-case eavesdropper distance is the exact minimum over the disk, not the paper's formula (item 1);
- a larger uncertainty radius *lowers* the worst-case EE; robustness is judged by evaluating the
  non-robust plan under the true worst case (item 10);
- the paper's Table I cannot be reached in its own geometry (the bound above, item 11), and the
  "circular" row matches Zeng & Zhang's non-secure single-user optimum, not a secrecy result;
- the energy model lets the required thrust power go negative (energy recovery); the floored
  prediction and the flights measure what that assumption is worth."""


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
           "marked *paper's claim*, which are the paper's Table I as printed.", "",
           "## Plans (the paper's Table I, computed)", "",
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
    path = d / "report.md"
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


def write_run_outputs(run_dir: str | Path, *, primary: str = "algorithm1") -> RunOutputs:
    """The looking-at stage of ``uavrelay validate``, from the run directory's files alone.

    Reads ``scenario.toml``, ``plans/*.json``, ``flight.parquet``, ``flights/*.parquet`` and
    ``summary.json`` (mavlink_bridge.recording.load_run), then writes ``recording.rrd``,
    ``figures/*.png`` (planner.figures.run_figures; with flights also ``flight_power.png`` for the
    primary flight against its plan and ``flight_energy.png`` for every flight) and ``report.md``.
    """
    from flight_sim.figures import plot_energy_predicted_vs_measured, plot_power_along_flight
    from mavlink_bridge.recording import RECORDING_FILE, load_run, write_recording
    from planner.figures import run_figures

    d = Path(run_dir)
    scenario, plans, flights, summary = load_run(d)
    summary = summary or {}
    t0 = time.perf_counter()
    rrd = write_recording(d / RECORDING_FILE, scenario, plans, flights=flights, summary=summary, primary=primary)
    t1 = time.perf_counter()
    figs = run_figures(d / "figures", scenario, plans, primary=primary)
    primary_flight = summary.get("flight") or {}
    if "flight" in flights:
        plan = plans.get(str(primary_flight.get("plan", primary)))
        figs.append(plot_power_along_flight(flights["flight"], scenario, d / "figures" / "flight_power.png", plan=plan,
                                            identified=primary_flight.get("identified")))
    if _flights(summary):
        figs.append(plot_energy_predicted_vs_measured(_flights(summary), d / "figures" / "flight_energy.png"))
    t2 = time.perf_counter()
    report = write_report(d, summary, figs)
    return RunOutputs(rrd, tuple(figs), report, t1 - t0, t2 - t1, time.perf_counter() - t2)
