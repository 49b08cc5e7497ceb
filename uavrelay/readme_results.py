"""Rewrite README.md's results from a ``uavrelay validate`` run, so that its numbers are a run's.

    python -m uavrelay.readme_results RUN_DIR [--calibration CAL_DIR] [--readme README.md] [--check]

README.md marks every generated part with a pair of HTML comments (invisible when rendered)::

    <!-- results:NAME -->
    ...generated text...
    <!-- /results:NAME -->

Everything between a pair is replaced by :data:`BLOCKS` ``[NAME](results)``; every byte outside
the pairs is kept. A README marker no block knows, a block without its markers in the README, or
a prose number the summary does not hold is a :class:`ReadmeResultsError` naming it (tables show
"n/a" for a missing number, like the report). Running it twice gives the same file.

The numbers come from ``RUN_DIR/summary.json`` (and, for the paper's coefficients, the primary
plan's ``RUN_DIR/plans/NAME.json``); the calibration block from ``CAL_DIR/summary.json`` of a
``uavrelay calibrate`` run; the paper's Table I rows from :data:`uavrelay.report.PAPER_TABLE_I`;
Zeng & Zhang's circle from :func:`planner.circular.circular_optimum` on the ``zeng2017`` preset.
Without ``--calibration`` the calibration block is left as it is (a calibrate run takes minutes
and does not change with a validate run); every other block is rewritten.

To add a block: write a function ``(Results) -> str`` returning the markdown (or None: "this run
says nothing here, keep the README's text"), add it to :data:`BLOCKS`, and put the marker pair
around today's text in README.md.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from planner.errors import InputError
from planner.files import atomic_write_text

from flight_sim.validation import DecelerationProfile, FlightEntry
from mavlink_bridge.run_directory import RunDirectory
from mavlink_bridge.run_summary import AirframeRecord, CalibrationRecord, PlanEntry, RunSummary

from .report import (NA, PAPER_TABLE_I, _flown_ee, _fmt, _num, _other_airframes, _ratio, _replan, _table, calibration_table,
                     flight_aware_comparisons, flight_aware_table)
from .summary import read_summary

__all__ = ["BLOCKS", "ReadmeResultsError", "Results", "load_results", "render_blocks", "rewrite", "rewrite_readme",
           "marker_names", "readme_flights", "main"]

_OPEN = "<!-- results:{} -->"
_CLOSE = "<!-- /results:{} -->"
_PAIR = re.compile(r"<!-- results:([A-Za-z0-9_]+) -->\n(.*?)<!-- /results:\1 -->", re.DOTALL)
_ANY = re.compile(r"<!-- (/?)results:([A-Za-z0-9_]+) -->")

#: How the prose names an airframe (default: its name in backticks).
AIRFRAME_LABELS = {"aerosonde": "The Aerosonde (Beard & McLain 2012)"}


class ReadmeResultsError(InputError):
    """The README's markers, or the run's summary, do not fit the generator; the message says which."""


@dataclass(frozen=True)
class Results:
    """A validate run as the generator reads it: its directory and summary; optionally a
    ``uavrelay calibrate`` run's directory and summary (None: not given)."""

    run_dir: Path
    summary: RunSummary
    calibration_dir: Path | None = None
    calibration: RunSummary | None = None

    def flight(self, name: str) -> FlightEntry:
        """The flight ``name`` (``PLAN-AIRCRAFT-MODE``), which must have flown its plan."""
        e = self.summary.find_flight(name)
        if e is None:
            raise ReadmeResultsError(f"summary: no flight '{name}' (flights: {', '.join(f.name for f in self.summary.all_flights)})")
        if not e.ok:
            raise ReadmeResultsError(f"summary: flight '{name}' {e.status}; the README's prose needs it flown")
        return e


def _need(value: Any, what: str) -> float:
    v = _num(value)
    if v is None:
        raise ReadmeResultsError(f"{what}: missing or not a number ({value!r}); regenerate from a `uavrelay validate` "
                                 "run of this version")
    return v


def _read(d: Path, command: str) -> RunSummary:
    """The run's summary, checked by its type (format, keys, types)."""
    path = RunDirectory(d).summary_path
    if not path.is_file():
        raise ReadmeResultsError(f"run directory '{d}': no summary.json (run `uavrelay {command} --out {d}` first)")
    return read_summary(path)


def load_results(run_dir: str | Path, calibration_dir: str | Path | None = None) -> Results:
    """A validate run directory and, if given, a calibrate run directory (its summary must hold
    ``calibration``)."""
    d = Path(run_dir)
    summary = _read(d, "validate")
    if calibration_dir is None:
        return Results(d, summary)
    c = Path(calibration_dir)
    cal = _read(c, "calibrate")
    if cal.calibration is None:
        raise ReadmeResultsError(f"calibration directory '{c}': its summary.json has no 'calibration' list "
                                 "(is it a `uavrelay calibrate` run?)")
    return Results(d, summary, c, cal)


def _wrap(text: str) -> str:
    """A paragraph hard-wrapped at 100 characters like the rest of README.md (words never split)."""
    return textwrap.fill(text, width=100, break_long_words=False, break_on_hyphens=False)


def _within(pct: float) -> str:
    """``|pct|`` rounded up to 0.1 %, for "within X %" (rounding down would overstate the agreement)."""
    return f"{math.ceil(abs(pct) * 10 - 1e-9) / 10:.1f}"


def _primary_flight(r: Results) -> FlightEntry:
    prim = r.summary.primary_flight
    if prim is None:
        raise ReadmeResultsError("summary: no primary flight ('flight')")
    return r.flight(prim.name)


def _airframe(r: Results, aircraft: str) -> AirframeRecord:
    """``summary.airframes[aircraft]`` (a :class:`ReadmeResultsError` naming it when absent)."""
    a = (r.summary.airframes or {}).get(aircraft)
    if a is None:
        raise ReadmeResultsError(f"summary.airframes.{aircraft}: missing; regenerate from a `uavrelay validate` run of this version")
    return a


def _plan_entry(r: Results, plan: str) -> PlanEntry:
    e = r.summary.plan(plan)
    if e is None:
        raise ReadmeResultsError(f"summary.plans.{plan}: missing; regenerate from a `uavrelay validate` run of this version")
    return e


# --------------------------------------------------------------------------------------------
# One function per block: (Results) -> markdown (no trailing newline).


def run_paragraph(r: Results) -> str:
    """Where the numbers come from: the run's wall time, its planning share, whether the plans
    came from the cache, the flights that completed, and how many of those were not tracked."""
    wall = _need(r.summary.wall_seconds, "summary.wall_seconds")
    planning = _need(r.summary.planning_wall_seconds, "summary.planning_wall_seconds")
    plans = r.summary.plans or {}
    cached = sum(bool(e.cached) for e in plans.values())
    source = "" if not cached else (", every plan from the plan cache" if cached == len(plans) else f", {cached} of {len(plans)} plans from the plan cache")
    flights = r.summary.all_flights
    failed = [e for e in flights if not e.finished]
    untracked = sum(e.finished and not e.ok for e in flights)
    done = (f"all {len(flights)} flights completed" if not failed else
            f"{len(flights) - len(failed)} of {len(flights)} flights completed; "
            + ", ".join(f"{e.name} {e.status}" for e in failed))
    text = (f"The numbers in this section come from one `uavrelay validate` run on this machine ({wall:.0f} s, "
            f"{planning:.0f} s of it planning{source}; {done}); every one of them is recomputed by each run into "
            "`summary.json` and `report.md`, which also holds the energy split by flight segment, the stall checks, the "
            "flight-aware plans and the EE rankings (model against flight).")
    if untracked:
        text += (f" {untracked} of the flights finished too far from their plan to count as tracking it (status "
                 "`not tracked`): they are measured and listed, but not ranked.")
    return _wrap(text)


def bound_paragraph(r: Results) -> str:
    """The EE bound (MODEL.md item 11) against the paper's claim."""
    b = r.summary.bound
    if b is None:
        raise ReadmeResultsError("summary.bound: missing; regenerate from a `uavrelay validate` run of this version")
    se, cap = _need(b.secrecy_se_max, "summary.bound.secrecy_se_max"), _need(b.ee_max_bit_per_J, "summary.bound.ee_max_bit_per_J")
    p_min = _need(b.min_power_W, "summary.bound.min_power_W")
    v_star = _need(b.min_power_speed_mps, "summary.bound.min_power_speed_mps")
    x, y = (_need(c, "summary.bound.point_m") for c in b.point_m)  # shown as round(x): an int, never "-0"
    paper = PAPER_TABLE_I["algorithm1"].ee_kbit_per_J
    head = "**The paper's Table I cannot be reached.**" if cap / 1e3 < paper else "**The paper's Table I is within the bound.**"
    return _wrap(f"{head} The best per-slot worst-case secrecy anywhere in the plane is {se:.3f} bit/s/Hz (at ({round(x)}, {round(y)}) m, "
                 f"between the user and the eavesdroppers), and the propulsion power never falls below {p_min:.0f} W "
                 f"(at {v_star:.0f} m/s), so no plan can exceed **{cap / 1e3:.2f} kbit/J**; the paper claims {paper:.2f}. "
                 "Our plans, judged under the true worst case over each disk:")


def plans_table(r: Results) -> str:
    """Every plan of the run (the Table I analogue, condensed), then the paper's Table I rows in
    italics, then a note on the plans priced with their own energy model (no ratio to the bound,
    which is the paper model's)."""
    s = r.summary
    plans = s.plans or {}
    rows, own = [], []
    for name, e in plans.items():
        if e.energy_model is not None:
            own.append(name)
        ratio = "-" if e.energy_model is not None else _fmt(_ratio(e, s), 1.0, ".3f")
        m = e.metrics
        rows.append([name, _fmt(m.avg_speed_mps, 1.0, ".2f"), _fmt(m.avg_accel_mps2, 1.0, ".2f"),
                     f"{_fmt(m.user_rate_bps, 1e-6, '.2f')} / {_fmt(m.adversary_rate_bps, 1e-6, '.2f')}",
                     _fmt(m.avg_power_W, 1.0, ".1f"), _fmt(m.ee_bit_per_J, 1e-3, ".3f"),
                     ratio, f"{e.iterations}, {_fmt(e.seconds, 1.0, '.1f')}"])
    cap = _num(s.bound.ee_max_bit_per_J) if s.bound is not None else None
    for p in PAPER_TABLE_I.values():
        # Zeng's designs are not secure: the paper gives no adversary rate and no secrecy EE to bound.
        secure = p.adversary_rate_Mbps > 0
        ratio = f"*{p.ee_kbit_per_J / (cap / 1e3):.1f}*" if secure and cap else ""
        adversary = f"{p.adversary_rate_Mbps:.2f}" if secure else "0"
        rows.append([f"*paper, {p.label}*", f"*{p.avg_speed_mps:.2f}*", f"*{p.avg_accel_mps2:.2f}*",
                     f"*{p.user_rate_Mbps:.2f} / {adversary}*", f"*{p.avg_power_W:.2f}*", f"*{p.ee_kbit_per_J:.2f}*", ratio, ""])
    headers = ["plan", "avg speed [m/s]", "avg accel [m/s^2]", "user / adversary rate [Mbit/s]", "avg power [W]",
               "EE [kbit/J]", "EE / bound", "iterations, s"]
    table = _table(headers, rows)
    if not own:
        return table
    etas = sorted({_fmt(plans[n].energy_model.eta, 1.0, "g") for n in own})
    their = "their" if len(own) > 1 else "its"
    note = (f"{', '.join(f'`{n}`' for n in own)}: priced with {their} own energy model "
            f"(eta = {' / '.join(etas)}: no free braking; the airframe's identified c1, c2 and mass), so "
            f"{their} power and EE are not the paper model's and the bound (the paper model's) gives no ratio.")
    ref = plans.get("algorithm1")
    its = [_num(plans[n].iterations) for n in own]
    ref_its = _num(ref.iterations) if ref is not None else None
    if ref_its is not None and None not in its:
        # Iterations, not seconds: the seconds are wall times of plans solved side by side in
        # worker processes on a shared machine, so they do not compare one plan's cost with another's.
        verb = "costs" if min(its) > ref_its else "does not always cost"
        note += (f" Pricing braking {verb} iterations: {' and '.join(f'{i:.0f}' for i in its)} against "
                 f"algorithm1's {ref_its:.0f} (the seconds are wall times of plans solved side by side, two at a time).")
    return table + "\n\n" + _wrap(note)


def baselines_paragraph(r: Results) -> str:
    """Zeng & Zhang's circle reproduced on the ``zeng2017`` preset, and what robust planning buys."""
    from planner.circular import circular_optimum
    from planner.scenario import load_scenario

    z = circular_optimum(load_scenario("zeng2017"))
    robust, naive = _plan_entry(r, "algorithm1").metrics.ee_bit_per_J, _plan_entry(r, "non_robust").metrics.ee_bit_per_J
    gain = 100.0 * (robust / naive - 1.0)
    verb = "buys" if gain >= 0 else "costs"
    return _wrap("The paper's \"circular\" row is Zeng & Zhang's *non-secure* single-user optimum: our "
                 f"`zeng2017` preset reproduces it (`planner/circular.py`: r = {z.radius_m:.0f} m, V = {z.speed_mps:.2f} m/s, "
                 f"{z.power_W:.2f} W, {z.ee_bit_per_J / 1e3:.2f} kbit/J). Robust planning {verb} {abs(gain):.0f} % over the "
                 "non-robust plan judged under the true worst "
                 f"case ({robust / 1e3:.3f} against {naive / 1e3:.3f} kbit/J).")


def _plan(r: Results, plan: str):
    """The run's ``plans/NAME.json``."""
    from planner.trajectory import Trajectory

    return Trajectory.load(r.run_dir / "plans" / f"{plan}.json")


def _deceleration(r: Results, aircraft: str, plan: str) -> DecelerationProfile:
    """``summary.replanned[aircraft].deceleration[plan]`` (flight_sim.validation.deceleration_profile
    of the plan on the airframe's identified c1, c2 and mass)."""
    rp = _replan(r.summary, aircraft)
    d = None if rp is None else (rp.deceleration or {}).get(plan)
    if d is None:
        raise ReadmeResultsError(f"summary.replanned.{aircraft}.deceleration.{plan}: missing; regenerate from a "
                                 "`uavrelay validate` run of this version")
    return d


def paper_model_paragraph(r: Results) -> str:
    """The primary flight: the paper's model against measured thrust work, the brake, the floored prediction."""
    e = _primary_flight(r)
    plan, ac = e.plan, e.aircraft
    err = _need(e.energy_error_pct, "primary flight energy_error_pct")
    ferr = _need(e.energy_error_floored_pct, "primary flight energy_error_floored_pct")
    thrust = _need(e.measured_energy_J.get("thrust_power"), "primary flight measured_energy_J.thrust_power")
    brake = _need(e.measured_energy_J.get("brake"), "primary flight measured_energy_J.brake")
    model, rms = _need(e.model_energy_J, "primary flight model_energy_J"), _need(e.track_error_rms_m, "primary flight track_error_rms_m")
    ident = _airframe(r, ac).identified
    c1, c2 = _need(ident.c1, f"summary.airframes.{ac}.identified.c1"), _need(ident.c2, f"summary.airframes.{ac}.identified.c2")
    scenario = _plan(r, plan).scenario  # the paper's coefficients are the plan's
    c1_paper, c2_paper = scenario.c1_kg_per_m, scenario.c2_kg_m3_per_s4
    ident_pct = 100.0 * max(abs(c1 / c1_paper - 1.0), abs(c2 / c2_paper - 1.0))
    smooth = [_num(f.energy_error_pct)
              for p in ("circular", "out_and_back") if (f := r.summary.find_flight(f"{p}-{ac}-{e.mode}")) is not None and f.ok]
    smooth = [x for x in smooth if x is not None]
    if len(smooth) < 2:
        raise ReadmeResultsError(f"summary: the circular and out_and_back flights on {ac} ({e.mode} mode) are needed")
    decel = _deceleration(r, ac, plan)
    hardest = _need(decel.max_decel_mps2, f"summary.replanned.{ac}.deceleration.{plan}.max_decel_mps2")
    drag = _need(decel.drag_decel_at_mean_speed_mps2, f"summary.replanned.{ac}.deceleration.{plan}.drag_decel_at_mean_speed_mps2")
    direction = "under-predicts" if err < 0 else "over-predicts"
    return _wrap(f"**The paper's model {direction} the energy of its own optimised plans by {abs(err):.0f} %.** Flown in "
                 f"JSBSim on `{ac}`, an airframe whose drag polar reproduces the paper's c1, c2 exactly "
                 f"(`uavrelay identify` recovers them within {_within(ident_pct)} %), the Algorithm 1 plan is tracked to "
                 f"{rms:.1f} m RMS and needs {thrust / 1e3:.1f} kJ of thrust work where the model says {model / 1e3:.1f} kJ "
                 f"({err:+.0f} %). The model credits back the kinetic energy the plan sheds in its hard decelerations (it asks "
                 f"for up to {hardest:.1f} m/s^2, where the airframe's drag alone sheds {drag:.1f} m/s^2 at the plan's mean "
                 f"airspeed), so the airframe has to burn {brake / 1e3:.1f} kJ in its speed brake. The floored prediction (no energy "
                 f"recovery, docs/model.md) misses by only {ferr:+.0f} %. Smooth plans (circular, out-and-back) fly within "
                 f"{_within(max(abs(x) for x in smooth))} % of the model.")


def readme_flights(summary: RunSummary) -> list[str]:
    """The flights the README's table shows, by name: on the primary airframe the primary plan, the
    circle and the airframe's flight-aware plan in the primary mode and the primary plan in every
    other mode; on every other airframe the primary plan, the circle and that airframe's
    flight-aware plan (``summary.replanned``) in the primary mode."""
    prim = summary.primary_flight
    if prim is None:
        return []
    plan, ac, mode = prim.plan, prim.aircraft, prim.mode

    def own(aircraft: str) -> list[str]:
        rp = _replan(summary, aircraft)
        return [f"{rp.plan}-{aircraft}-{mode}"] if rp is not None and rp.plan is not None else []

    names = [f"{plan}-{ac}-{mode}", f"circular-{ac}-{mode}", *own(ac)]
    names += sorted({f"{plan}-{ac}-{e.mode}" for e in summary.all_flights if e.aircraft == ac and e.mode != mode})
    for other in _other_airframes(summary):
        names += [f"{plan}-{other}-{mode}", f"circular-{other}-{mode}", *own(other)]
    return [n for n in names if summary.find_flight(n) is not None]


def flights_table(r: Results) -> str:
    """Measured against modelled energy of the flights :func:`readme_flights` picks [kJ]; a flight
    that finished far from its plan shows its numbers with "not tracked" beside its track error."""
    def with_error(energy_J: float | None, pct: float | None) -> str:
        pct = _num(pct)
        return f"{_fmt(energy_J, 1e-3, '.1f')}" + (f" ({pct:+.1f} %)" if pct is not None else "")

    rows = []
    for name in readme_flights(r.summary):
        e = r.summary.find_flight(name)
        if not e.finished:
            rows.append([name, e.status, *([NA] * 7)])
            continue
        meas = e.measured_energy_J
        track = f"{_fmt(e.track_error_rms_m, 1.0, '.1f')} / {_fmt(e.track_error_max_m, 1.0, '.1f')}"
        eta = _num(e.own_model_eta)
        own = "= paper model" if eta == 1.0 else f"{with_error(e.own_model_energy_J, e.own_model_error_pct)}, eta {_fmt(eta, 1.0, 'g')}"
        matched = _num(e.own_model_measured_J)
        if eta != 1.0 and matched is not None:  # compared with the thrust work that model predicts (positive at eta 0)
            pct = _num(e.own_model_error_pct)
            own = (f"{_fmt(e.own_model_energy_J, 1e-3, '.1f')} vs {matched / 1e3:.1f}"
                   + (f" ({pct:+.1f} %)" if pct is not None else "") + f", eta {_fmt(eta, 1.0, 'g')}")
        rows.append([name, track if e.ok else f"{track} (not tracked)",
                     _fmt(meas.get("thrust_power"), 1e-3, ".1f"), _fmt(meas.get("brake"), 1e-3, ".1f"),
                     _fmt(meas.get("electrical"), 1e-3, ".1f"), with_error(e.model_energy_J, e.energy_error_pct),
                     with_error(e.model_energy_floored_J, e.energy_error_floored_pct),
                     _fmt(e.model_energy_identified_J, 1e-3, ".1f"), own])
    headers = ["flight (plan-airframe-mode)", "track RMS / max [m]", "thrust work [kJ]", "brake [kJ]", "electrical [kJ]",
               "paper model [kJ]", "floored [kJ]", "identified c1, c2 [kJ]", "plan's own model [kJ] (vs the thrust work it predicts)"]
    return _table(headers, rows)


def _flight_aware_sentence(r: Results, ac: str, mode: str, stall_mps: float) -> str:
    """How the airframe's flight-aware plan (``summary.replanned[ac]``, eta 0) flies: its limits,
    its track error and its own model against the measured thrust work."""
    rp = _replan(r.summary, ac)
    if rp is None or rp.plan is None:
        status = NA if rp is None or rp.status is None else rp.status
        return f" No flight-aware plan was made for it ({status})."
    name = f"{rp.plan}-{ac}-{mode}"
    own = r.summary.find_flight(name)
    what = f"summary.replanned.{ac}"
    v_min, a_max = _need(rp.v_min_mps, f"{what}.v_min_mps"), _need(rp.a_max_mps2, f"{what}.a_max_mps2")
    eta = _need(rp.eta, f"{what}.eta")
    head = (f" Planned flight-aware instead (Algorithm 1 with its own c1, c2 and mass, v_min = {v_min / stall_mps:.1f} x stall "
            f"speed, a_max = {a_max:.1f} m/s^2, recovery efficiency eta = {eta:g})")
    if own is None or not own.ok:
        return head + f", its flight {NA if own is None else own.status}."
    err = _need(own.own_model_error_pct, f"flight {name} own_model_error_pct")
    return (head + f", it gets a plan it tracks to {_need(own.track_error_rms_m, f'flight {name} track_error_rms_m'):.1f} m RMS "
            f"whose energy its own model gets within {_within(err)} %: the model's shape is right for smooth flight; the "
            "paper's coefficients and its free braking are what break.")


def airframe_paragraph(r: Results) -> str:
    """Each other airframe: its identified coefficients, the primary plan's slots below its stall
    margin, how it flies that plan (its status: tracked, not tracked, failed), and how its
    flight-aware plan flies."""
    prim = _primary_flight(r)
    plan, mode = prim.plan, prim.mode
    paragraphs = []
    for ac in _other_airframes(r.summary):
        ident, what = _airframe(r, ac).identified, f"summary.airframes.{ac}.identified"
        c1, c2 = _need(ident.c1, f"{what}.c1"), _need(ident.c2, f"{what}.c2")
        stall = _need(ident.stall_speed_mps, f"{what}.stall_speed_mps")
        name = f"{plan}-{ac}-{mode}"
        e = r.summary.find_flight(name)
        if e is None:
            raise ReadmeResultsError(f"summary: no flight '{name}'; the README's prose needs the primary plan flown on {ac}")
        sc = e.stall_check
        frac = _need(sc.fraction_below if sc else None, f"flight {name} stall_check.fraction_below")
        margin = _need(sc.margin if sc else None, f"flight {name} stall_check.margin")
        label = AIRFRAME_LABELS.get(ac, f"The `{ac}` airframe")
        text = (f"{label} identifies as c1 = {c1:.3g} kg/m, c2 = {c2:.0f} kg m^3/s^4 and stalls at {stall:.0f} m/s: "
                f"{100 * frac:.0f} % of the paper plan's slots are below {margin:.1f} times its stall speed, so its autopilot "
                "(which keeps the angle of attack and the bank within a stall margin) ")
        if not e.finished:
            text += f"cannot fly the paper plan: the flight {e.status}."
        else:
            rms = _need(e.track_error_rms_m, f"flight {name} track_error_rms_m")
            times = _need(e.measured_energy_J.get("thrust_power"), f"flight {name} thrust work") / \
                _need(e.model_energy_J, f"flight {name} model_energy_J")
            if e.ok:
                text += (f"flies the paper plan late and wide ({rms:.0f} m RMS from the schedule) and spends {times:.1f} "
                         "times what the paper's model says.")
            else:
                text += (f"cannot follow the paper plan: in {mode} mode it flies {rms:.0f} m RMS from its schedule (at most "
                         f"{_need(e.track_error_max_m, f'flight {name} track_error_max_m'):.0f} m), so the flight is "
                         f"reported `not tracked` and kept out of the EE ranking; its thrust work is {times:.1f} times what "
                         "the paper's model gives for the path it flew.")
        text += _flight_aware_sentence(r, ac, mode, stall)
        paragraphs.append(_wrap(("**A real airframe is not the paper's.** " if not paragraphs else "") + text))
    if not paragraphs:
        raise ReadmeResultsError("summary: no airframe other than the primary flight's was flown")
    return "\n\n".join(paragraphs)


#: The issue's goal for a flight-aware plan's own model against the measured thrust work in
#: tracking mode (issue 8, "In uavrelay validate") [%].
OWN_MODEL_GOAL_PCT = 3.0


def flight_aware_block(r: Results) -> str:
    """Each airframe's flight-aware plan against the paper-model plan, flown in both modes
    (:func:`uavrelay.report.flight_aware_table`), and a paragraph with the headline numbers: the
    flown EE gain on the primary airframe, how close each plan's own model comes to its flight,
    and the primary airframe's deceleration profiles (hardest deceleration against drag alone,
    the braking energy per lap) and measured brake energy."""
    comps = flight_aware_comparisons(r.summary)
    table = flight_aware_table(r.summary)
    if not comps or table is None:
        raise ReadmeResultsError("summary: no flight-aware plan was flown (summary.replanned[AIRFRAME].plan "
                                 "= flight_aware_AIRFRAME); regenerate from a `uavrelay validate` run of this version")
    prim = _primary_flight(r)
    ac, mode, paper_plan = prim.aircraft, prim.mode, prim.plan
    head = next((c for c in comps if (c.aircraft, c.mode) == (ac, mode)), None)
    if head is None:
        raise ReadmeResultsError(f"summary: no flight-aware plan was flown on {ac} in {mode} mode (the primary flight's "
                                 "airframe and mode)")
    others = [c for c in comps if c is not head and c.gain_pct is not None]
    gains = ", ".join(f"{c.gain_pct:+.0f} %" + ("" if c.aircraft == ac else f" on `{c.aircraft}`") + f" in {c.mode} mode"
                      for c in others)
    if head.gain_pct is not None:
        gain = head.gain_pct
        verdict = ("**Planning with the energy the airframe will really spend pays in flight.**" if gain > 0 else
                   "**Planning with the energy the airframe will really spend does not pay in flight here.**")
        plan_ee = _need(_plan_entry(r, head.plan).metrics.ee_bit_per_J, f"summary.plans.{head.plan}.ee_bit_per_J")
        text = (f"{verdict} On `{ac}` in {mode} mode the flight-aware plan `{head.plan}` flies at "
                f"{head.aware_flown_ee_bit_per_J:.0f} bit/J (planned: {plan_ee:.0f}) against {head.paper_flown_ee_bit_per_J:.0f} "
                f"bit/J for the paper-model plan ({gain:+.0f} %)" + (f", and {gains}." if gains else "."))
    else:
        statuses = "; ".join(f"`{p}` {e.status if e is not None else 'not flown'}" for p, e in
                             ((paper_plan, head.paper_flight), (head.plan, head.aware_flight)) if e is None or not e.ok)
        text = (f"**On `{ac}` in {mode} mode this run cannot compare the flight-aware plan with the paper-model plan in "
                f"flight:** {statuses}." + (f" Elsewhere the flight-aware plan gains {gains}." if gains else ""))
    rest = [c for c in comps if c is not head and c.gain_pct is None]
    no_paper = [c for c in rest if c.paper_flight is not None and not c.paper_flight.ok and c.aware_flight.ok]
    for other in dict.fromkeys(c.aircraft for c in no_paper):
        cs = [c for c in no_paper if c.aircraft == other]
        how = " or ".join(dict.fromkeys(c.paper_flight.status.split(":")[0] for c in cs))
        modes = "either mode" if len(cs) > 1 else f"{cs[0].mode} mode"
        flown = " and ".join(f"{_fmt(c.aware_flown_ee_bit_per_J, 1.0, '.0f')} bit/J in {c.mode} mode" for c in cs)
        text += (f" On `{other}` the paper plan is {how} in {modes}, so there is no flown EE to compare with; its "
                 f"flight-aware plan flies at {flown}.")
    for c in rest:
        if not c.aware_flight.ok:
            text += f" The flight-aware plan on `{c.aircraft}` in {c.mode} mode is {c.aware_flight.status}."
    errs = {m: [abs(c.aware_error_pct) for c in comps if c.mode == m and c.aware_error_pct is not None] for m in ("tracking", "mission")}
    if not errs["tracking"]:
        raise ReadmeResultsError("summary: no finished flight-aware flight in tracking mode has own_model_error_pct")
    worst = max(errs["tracking"])
    goal = "" if worst <= OWN_MODEL_GOAL_PCT else "not "
    paper_err = _need(head.paper_error_pct, f"flight {paper_plan}-{ac}-{mode} own_model_error_pct (a finished flight)")
    # A summary whose flights carry own_model_measured_J compares an eta = 0 model with the positive
    # thrust work (flight_sim.validation.matched_thrust_work_J); say which work it is.
    matched = any(_num(c.aware_flight.own_model_measured_J) is not None for c in comps)
    work = "the measured positive thrust work (what a model without recovery predicts)" if matched else "the measured thrust work"
    text += (f" The flight-aware plans' own model (no free braking, floored per quarter slot) meets {work} "
             f"within {_within(worst)} % on the tracking flights of {'every airframe' if len(errs['tracking']) > 1 else f'`{ac}`'} "
             f"(the goal, {OWN_MODEL_GOAL_PCT:.0f} %, is {goal}met)")
    if errs["mission"]:
        text += f" and within {_within(max(errs['mission']))} % in mission mode"
    text += f"; the paper's model misses the paper plan's {mode} flight on `{ac}` by {paper_err:+.0f} %."
    d_paper, d_aware = _deceleration(r, ac, paper_plan), _deceleration(r, ac, head.plan)
    where = f"summary.replanned.{ac}.deceleration"

    def num(d: DecelerationProfile, plan: str, key: str) -> float:
        return _need(getattr(d, key), f"{where}.{plan}.{key}")

    # The profiles' slot fractions (beyond drag, coasting) are not quoted: they compare the along-track
    # deceleration with the drag alone and leave out the slot's own kinetic term m |a|^2 dt / 2, which
    # in a hard turn keeps the required power positive; the braking energy is exact.
    text += (f" The paper plan asks for decelerations up to {num(d_paper, paper_plan, 'max_decel_mps2'):.1f} m/s^2 where drag "
             f"alone sheds {num(d_paper, paper_plan, 'drag_decel_at_mean_speed_mps2'):.2f} m/s^2 at its mean airspeed, so "
             f"its brakes must take {_energy(num(d_paper, paper_plan, 'braking_J'))} per lap (the speed brake burned "
             f"{_energy(_need(head.paper_brake_J, 'paper flight brake'))} in flight); the flight-aware plan decelerates at most "
             f"{num(d_aware, head.plan, 'max_decel_mps2'):.1f} m/s^2, and its brakes must take "
             f"{_energy(num(d_aware, head.plan, 'braking_J'))} per lap (measured: "
             f"{_energy(_need(head.aware_brake_J, 'flight-aware flight brake'))}).")
    return table + "\n\n" + _wrap(text)


def _energy(joules: float) -> str:
    """An energy for prose: kJ with one decimal from 100 J up, else J with two significant digits
    (a plan that hardly brakes must not read "0.0 kJ")."""
    return f"{joules / 1e3:.1f} kJ" if abs(joules) >= 100.0 else f"{float(f'{joules:.2g}'):g} J"


def calibration_block(r: Results) -> str | None:
    """A ``uavrelay calibrate`` run (``--calibration DIR``): every iteration
    (:func:`uavrelay.report.calibration_table`) and a paragraph: where it started, how far the first
    plan's model was off, what the fit found, and whether and when the flown EE settled. None (the
    README's block is kept) without a calibration directory."""
    if r.calibration is None:
        return None
    cal = r.calibration
    records = list(cal.calibration or ())
    table = calibration_table(cal)
    if not records or table is None:
        raise ReadmeResultsError(f"calibration directory '{r.calibration_dir}': no iteration finished")
    first, last = records[0], records[-1]
    where = "calibration summary.calibration"
    ac, scenario, mode = cal.aircraft or NA, cal.scenario or NA, cal.mode or NA

    def num(rec: CalibrationRecord, *keys: str) -> float:
        value: Any = rec
        for k in keys:  # a record's field, or the field of its fit
            value = getattr(value, k) if value is not None else None
        return _need(value, f"{where}[{rec.iteration}].{'.'.join(keys)}")

    text = (f"**The calibration loop closes plan -> fly -> identify -> re-plan.** `uavrelay calibrate --aircraft {ac}` "
            f"on the `{scenario}` scenario ({mode} mode) starts from the scenario's coefficients, c1 = {_sci(num(first, 'c1_kg_per_m'))} kg/m "
            f"and c2 = {num(first, 'c2_kg_m3_per_s4'):.0f} kg m^3/s^4: that plan promises {num(first, 'plan_ee_bit_per_J'):.0f} "
            f"bit/J, flies at {num(first, 'flown_ee_bit_per_J'):.0f} bit/J, and its model misses the measured thrust work by "
            f"{num(first, 'own_model_error_pct'):+.0f} %. The thrust-power fit to that flight's own log gives "
            f"c1 = {num(first, 'fitted', 'c1_kg_per_m'):.4g} kg/m and c2 = {num(first, 'fitted', 'c2_kg_m3_per_s4'):.0f} "
            "kg m^3/s^4")
    if len(records) > 1:
        second = records[1]
        text += (f"; re-planned with them, the plan flies at {num(second, 'flown_ee_bit_per_J'):.0f} bit/J and its model "
                 f"is within {_within(num(second, 'own_model_error_pct'))} % of the flight")
    text += "."
    if cal.calibration_converged and len(records) > 1:
        before = records[-2]
        change = 100.0 * (num(last, "flown_ee_bit_per_J") / num(before, "flown_ee_bit_per_J") - 1.0)
        text += (f" The flown EE settled in {len(records)} plan-fly-fit rounds: iteration {last.iteration} "
                 f"(planned with c1 = {num(last, 'c1_kg_per_m'):.4g} kg/m, c2 = {num(last, 'c2_kg_m3_per_s4'):.0f} kg m^3/s^4) "
                 f"changed it by {change:+.2f} % from iteration {before.iteration}, below the 1 % rule.")
    else:
        text += f" The flown EE did not settle within the {len(records)} rounds run (the last: {last.status})."
    # The validate run's flight-aware plan for the same airframe (coefficients from trimmed flights, not a log).
    rp = _replan(r.summary, ac)
    same = rp is not None and rp.plan and rp.scenario == f"{scenario}-{ac}"  # airframe_scenario's name
    flown = _flown_ee(r.summary, ac, mode, rp.plan) if same else None
    if flown is not None and _num(last.flown_ee_bit_per_J) is not None:
        d = 100 * (num(last, "flown_ee_bit_per_J") / flown - 1)
        text += (f" The validate run's `{rp.plan}`, planned with the trim identification's c1, c2, flies at {flown:.0f} bit/J; "
                 f"the loop's last plan flies {abs(d):.1f} % {'below' if d < 0 else 'above'} it.")
    wall = _num(cal.wall_seconds)
    if wall is not None:
        text += f" The loop took {wall:.0f} s."
    return table + "\n\n" + _wrap(text)


def _sci(x: float) -> str:
    """Three significant digits; below 0.01 as ``9.26e-4`` (not 0.000926 or 9.26e-04)."""
    if x == 0 or abs(x) >= 1e-2:
        return f"{x:.3g}"
    mantissa, exponent = f"{x:.2e}".split("e")
    return f"{float(mantissa):g}e{int(exponent)}"


def electrical_paragraph(r: Results) -> str:
    """Electrical energy against thrust work, over every completed flight (tracked or not: both are measured)."""
    ratios = []
    for e in r.summary.all_flights:
        thrust, electrical = _num(e.measured_energy_J.get("thrust_power")), _num(e.measured_energy_J.get("electrical"))
        if e.finished and thrust and electrical is not None:
            ratios.append(electrical / thrust)
    if not ratios:
        raise ReadmeResultsError("summary: no completed flight with electrical and thrust energy")
    lo, hi = f"{min(ratios):.1f}", f"{max(ratios):.1f}"
    return _wrap(f"Over the {len(ratios)} completed flights, electrical energy is {lo if lo == hi else f'{lo} to {hi}'} "
                 "times the thrust work (propeller and motor efficiency, which vary with advance ratio and which the model "
                 "has no term for).")


#: Every generated block of README.md, by marker name, in the README's order.
BLOCKS: dict[str, Callable[[Results], str | None]] = {
    "run": run_paragraph,
    "bound": bound_paragraph,
    "plans": plans_table,
    "baselines": baselines_paragraph,
    "paper_model": paper_model_paragraph,
    "flights": flights_table,
    "airframes": airframe_paragraph,
    "electrical": electrical_paragraph,
    "flight_aware": flight_aware_block,
    "calibration": calibration_block,
}


# --------------------------------------------------------------------------------------------
# The rewrite


def marker_names(text: str) -> list[str]:
    """The names of the marker pairs in ``text``, in order; a :class:`ReadmeResultsError` for an
    unclosed, unopened, nested or repeated marker."""
    names, open_name = [], None
    for m in _ANY.finditer(text):
        closing, name = m.group(1) == "/", m.group(2)
        if not closing:
            if open_name is not None:
                raise ReadmeResultsError(f"README marker '{m.group(0)}' opens inside block '{open_name}' (close it first)")
            if name in names:
                raise ReadmeResultsError(f"README marker '{m.group(0)}' appears twice")
            open_name = name
        else:
            if name != open_name:
                raise ReadmeResultsError(f"README marker '{m.group(0)}' closes a block that is not open")
            names.append(name)
            open_name = None
    if open_name is not None:
        raise ReadmeResultsError(f"README marker '{_OPEN.format(open_name)}' is never closed ('{_CLOSE.format(open_name)}')")
    return names


def rewrite(text: str, blocks: Mapping[str, str | None]) -> str:
    """``text`` with the content of every marker pair replaced by ``blocks[name]`` (plus a newline);
    a block that is None keeps the text it has.

    Every marker in ``text`` must have a block and every block a marker pair.
    """
    names = marker_names(text)
    unknown = [n for n in names if n not in blocks]
    if unknown:
        raise ReadmeResultsError(f"README marker(s) {', '.join(unknown)} have no generator (known: {', '.join(blocks)})")
    missing = [n for n in blocks if n not in names]
    if missing:
        raise ReadmeResultsError(f"README lacks the marker pair(s) of {', '.join(missing)} "
                                 f"(e.g. '{_OPEN.format(missing[0])}' ... '{_CLOSE.format(missing[0])}', each on its own line)")
    def block(m: re.Match) -> str:
        new = blocks[m.group(1)]
        return m.group(0) if new is None else f"{_OPEN.format(m.group(1))}\n{new.rstrip()}\n{_CLOSE.format(m.group(1))}"

    return _PAIR.sub(block, text)


def render_blocks(results: Results) -> dict[str, str | None]:
    """Every block of :data:`BLOCKS`, rendered from ``results`` (None: the run says nothing for that
    block, e.g. ``calibration`` without a calibration directory; the README keeps its text)."""
    return {name: fn(results) for name, fn in BLOCKS.items()}


def rewrite_readme(run_dir: str | Path, readme: str | Path, *, calibration_dir: str | Path | None = None,
                   check: bool = False) -> bool:
    """Rewrite ``readme`` from ``run_dir`` (and the calibration block from ``calibration_dir``, else
    that block stays as it is); returns whether its text changed. With ``check`` the file is left
    alone (the return value says whether it is stale)."""
    path = Path(readme)
    text = path.read_text(encoding="utf-8")
    new = rewrite(text, render_blocks(load_results(run_dir, calibration_dir)))
    if new != text and not check:
        atomic_write_text(path, new)
    return new != text


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m uavrelay.readme_results", description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a `uavrelay validate` run directory (with summary.json)")
    ap.add_argument("--calibration", metavar="CAL_DIR", help="a `uavrelay calibrate` run directory for the calibration "
                    "block (default: leave that block as it is)")
    ap.add_argument("--readme", default="README.md", help="the README to rewrite (default: ./README.md)")
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if the README is not what RUN_DIR gives")
    args = ap.parse_args(argv)
    try:
        changed = rewrite_readme(args.run_dir, args.readme, calibration_dir=args.calibration, check=args.check)
    except (ValueError, OSError) as exc:  # TrajectoryError, ScenarioError, ReadmeResultsError; a missing file
        print(f"readme_results: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    source = args.run_dir + (f" and {args.calibration}" if args.calibration else " (calibration block kept)")
    if args.check:
        print(f"{args.readme}: {'stale: differs from' if changed else 'up to date with'} {source}")
        return 1 if changed else 0
    print(f"{args.readme}: {'rewrote the results from' if changed else 'already up to date with'} {source}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
