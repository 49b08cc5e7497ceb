"""Rewrite README.md's results from a ``uavrelay validate`` run, so that its numbers are a run's.

    python -m uavrelay.readme_results RUN_DIR [--readme README.md] [--check]

README.md marks every generated part with a pair of HTML comments (invisible when rendered)::

    <!-- results:NAME -->
    ...generated text...
    <!-- /results:NAME -->

Everything between a pair is replaced by :data:`BLOCKS` ``[NAME](results)``; every byte outside
the pairs is kept. A README marker no block knows, a block without its markers in the README, or
a prose number the summary does not hold is a :class:`ReadmeResultsError` naming it (tables show
"n/a" for a missing number, like the report). Running it twice gives the same file.

The numbers come from ``RUN_DIR/summary.json`` (and, for the primary plan's deceleration,
``RUN_DIR/plans/NAME.json``); the paper's Table I rows from :data:`uavrelay.report.PAPER_TABLE_I`;
Zeng & Zhang's circle from :func:`planner.circular.circular_optimum` on the ``zeng2017`` preset.

To add a block: write a function ``(Results) -> str`` returning the markdown, add it to
:data:`BLOCKS`, and put the marker pair around today's text in README.md.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from planner.files import atomic_write_text

from .report import (NA, PAPER_TABLE_I, _error_pct, _find_flight, _flight_name, _flights, _fmt, _get, _num, _ok,
                     _other_airframes, _primary, _ratio, _replan, _table)
from .summary import read_summary

__all__ = ["BLOCKS", "ReadmeResultsError", "Results", "load_results", "render_blocks", "rewrite", "rewrite_readme",
           "marker_names", "readme_flights", "main"]

_OPEN = "<!-- results:{} -->"
_CLOSE = "<!-- /results:{} -->"
_PAIR = re.compile(r"<!-- results:([A-Za-z0-9_]+) -->\n(.*?)<!-- /results:\1 -->", re.DOTALL)
_ANY = re.compile(r"<!-- (/?)results:([A-Za-z0-9_]+) -->")

#: How the prose names an airframe (default: its name in backticks).
AIRFRAME_LABELS = {"aerosonde": "The Aerosonde (Beard & McLain 2012)"}


class ReadmeResultsError(ValueError):
    """The README's markers, or the run's summary, do not fit the generator; the message says which."""


@dataclass(frozen=True)
class Results:
    """A validate run as the generator reads it: its directory and ``summary.json``."""

    run_dir: Path
    summary: Mapping[str, Any]

    def need(self, *keys: str) -> float:
        """The number at ``summary[k1][k2]...``; a :class:`ReadmeResultsError` naming the path if absent."""
        return _need(_get(self.summary, *keys), "summary." + ".".join(keys))

    def flight(self, name: str) -> Mapping[str, Any]:
        e = _find_flight(self.summary, name)
        if e is None:
            raise ReadmeResultsError(f"summary: no flight '{name}' (flights: {', '.join(_flight_name(f) for f in _flights(self.summary))})")
        if not _ok(e):
            raise ReadmeResultsError(f"summary: flight '{name}' {e.get('status', NA)}; the README's prose needs it flown")
        return e


def _need(value: Any, what: str) -> float:
    v = _num(value)
    if v is None:
        raise ReadmeResultsError(f"{what}: missing or not a number ({value!r}); regenerate from a `uavrelay validate` "
                                 "run of this version")
    return v


def load_results(run_dir: str | Path) -> Results:
    d = Path(run_dir)
    path = d / "summary.json"
    try:
        summary = read_summary(path)
    except FileNotFoundError:
        raise ReadmeResultsError(f"run directory '{d}': no summary.json (run `uavrelay validate --out {d}` first)") from None
    except json.JSONDecodeError as exc:
        raise ReadmeResultsError(f"summary file '{path}': not valid JSON: {exc}") from None
    return Results(d, summary)


def _wrap(text: str) -> str:
    """A paragraph hard-wrapped at 100 characters like the rest of README.md (words never split)."""
    return textwrap.fill(text, width=100, break_long_words=False, break_on_hyphens=False)


def _within(pct: float) -> str:
    """``|pct|`` rounded up to 0.1 %, for "within X %" (rounding down would overstate the agreement)."""
    return f"{math.ceil(abs(pct) * 10 - 1e-9) / 10:.1f}"


def _primary_flight(r: Results) -> Mapping[str, Any]:
    prim = _primary(r.summary)
    if prim is None:
        raise ReadmeResultsError("summary: no primary flight ('flight')")
    return r.flight(_flight_name(prim))


# --------------------------------------------------------------------------------------------
# One function per block: (Results) -> markdown (no trailing newline).


def run_paragraph(r: Results) -> str:
    """Where the numbers come from: the run's wall time, its planning share, whether the plans
    came from the cache, and the flights that completed."""
    wall, planning = r.need("wall_seconds"), r.need("planning_wall_seconds")
    plans = r.summary.get("plans") or {}
    cached = sum(bool(e.get("cached")) for e in plans.values())
    source = "" if not cached else (", every plan from the plan cache" if cached == len(plans) else f", {cached} of {len(plans)} plans from the plan cache")
    flights = _flights(r.summary)
    failed = [e for e in flights if not _ok(e)]
    done = (f"all {len(flights)} flights completed" if not failed else
            f"{len(flights) - len(failed)} of {len(flights)} flights completed; "
            + ", ".join(f"{_flight_name(e)} {e.get('status', NA)}" for e in failed))
    return _wrap(f"The numbers in this section come from one `uavrelay validate` run on this machine ({wall:.0f} s, "
                 f"{planning:.0f} s of it planning{source}; {done}); every one of them is recomputed by each run into "
                 "`summary.json` and `report.md`, which also holds the energy split by flight segment, the stall checks, the "
                 "re-plans and the EE rankings (model against flight).")


def bound_paragraph(r: Results) -> str:
    """The EE bound (MODEL.md item 11) against the paper's claim."""
    se, cap = r.need("bound", "secrecy_se_max"), r.need("bound", "ee_max_bit_per_J")
    p_min, v_star = r.need("bound", "min_power_W"), r.need("bound", "min_power_speed_mps")
    point = _get(r.summary, "bound", "point_m")
    if not (isinstance(point, Sequence) and len(point) == 2):
        raise ReadmeResultsError(f"summary.bound.point_m: {point!r}, expected [east_m, north_m]")
    x, y = (_need(c, "summary.bound.point_m") for c in point)  # shown as round(x): an int, never "-0"
    paper = PAPER_TABLE_I["algorithm1"].ee_kbit_per_J
    head = "**The paper's Table I cannot be reached.**" if cap / 1e3 < paper else "**The paper's Table I is within the bound.**"
    return _wrap(f"{head} The best per-slot worst-case secrecy anywhere in the plane is {se:.3f} bit/s/Hz (at ({round(x)}, {round(y)}) m, "
                 f"between the user and the eavesdroppers), and the propulsion power never falls below {p_min:.0f} W "
                 f"(at {v_star:.0f} m/s), so no plan can exceed **{cap / 1e3:.2f} kbit/J**; the paper claims {paper:.2f}. "
                 "Our plans, judged under the true worst case over each disk:")


def plans_table(r: Results) -> str:
    """Every plan of the run (the Table I analogue, condensed), then the paper's Table I rows in italics."""
    s = r.summary
    rows = []
    for name, e in (s.get("plans") or {}).items():
        rows.append([name, _fmt(e.get("avg_speed_mps"), 1.0, ".2f"), _fmt(e.get("avg_accel_mps2"), 1.0, ".2f"),
                     f"{_fmt(e.get('user_rate_bps'), 1e-6, '.2f')} / {_fmt(e.get('adversary_rate_bps'), 1e-6, '.2f')}",
                     _fmt(e.get("avg_power_W"), 1.0, ".1f"), _fmt(e.get("ee_bit_per_J"), 1e-3, ".3f"),
                     _fmt(_ratio(e, s), 1.0, ".3f"), f"{e.get('iterations', NA)}, {_fmt(e.get('seconds'), 1.0, '.1f')}"])
    cap = _num(_get(s, "bound", "ee_max_bit_per_J"))
    for p in PAPER_TABLE_I.values():
        # Zeng's designs are not secure: the paper gives no adversary rate and no secrecy EE to bound.
        secure = p.adversary_rate_Mbps > 0
        ratio = f"*{p.ee_kbit_per_J / (cap / 1e3):.1f}*" if secure and cap else ""
        adversary = f"{p.adversary_rate_Mbps:.2f}" if secure else "0"
        rows.append([f"*paper, {p.label}*", f"*{p.avg_speed_mps:.2f}*", f"*{p.avg_accel_mps2:.2f}*",
                     f"*{p.user_rate_Mbps:.2f} / {adversary}*", f"*{p.avg_power_W:.2f}*", f"*{p.ee_kbit_per_J:.2f}*", ratio, ""])
    headers = ["plan", "avg speed [m/s]", "avg accel [m/s^2]", "user / adversary rate [Mbit/s]", "avg power [W]",
               "EE [kbit/J]", "EE / bound", "iterations, s"]
    return _table(headers, rows)


def baselines_paragraph(r: Results) -> str:
    """Zeng & Zhang's circle reproduced on the ``zeng2017`` preset, and what robust planning buys."""
    from planner.circular import circular_optimum
    from planner.scenario import load_scenario

    z = circular_optimum(load_scenario("zeng2017"))
    robust, naive = r.need("plans", "algorithm1", "ee_bit_per_J"), r.need("plans", "non_robust", "ee_bit_per_J")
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


def _max_deceleration_mps2(r: Results, plan: str) -> float:
    """The plan's largest along-track deceleration ``-(a . v) / |v|`` over its slots [m/s^2]."""
    traj = _plan(r, plan)
    speed = np.linalg.norm(traj.v_mps, axis=1)
    along = np.einsum("ij,ij->i", traj.a_mps2, traj.v_mps) / np.maximum(speed, 1e-9)
    return float(max(-along.min(), 0.0))


def paper_model_paragraph(r: Results) -> str:
    """The primary flight: the paper's model against measured thrust work, the brake, the floored prediction."""
    e = _primary_flight(r)
    plan, ac = str(e["plan"]), str(e["aircraft"])
    err = _need(_error_pct(e, "energy_error_pct", "model_energy_J"), "primary flight energy_error_pct")
    ferr = _need(_error_pct(e, "energy_error_floored_pct", "model_energy_floored_J"), "primary flight energy_error_floored_pct")
    thrust = _need(_get(e, "measured_energy_J", "thrust_power"), "primary flight measured_energy_J.thrust_power")
    brake = _need(_get(e, "measured_energy_J", "brake"), "primary flight measured_energy_J.brake")
    model, rms = _need(e.get("model_energy_J"), "primary flight model_energy_J"), _need(e.get("track_error_rms_m"), "primary flight track_error_rms_m")
    c1, c2 = r.need("airframes", ac, "identified", "c1"), r.need("airframes", ac, "identified", "c2")
    scenario = _plan(r, plan).scenario  # the paper's coefficients are the plan's
    c1_paper, c2_paper = scenario.c1_kg_per_m, scenario.c2_kg_m3_per_s4
    ident_pct = 100.0 * max(abs(c1 / c1_paper - 1.0), abs(c2 / c2_paper - 1.0))
    smooth = [_error_pct(f, "energy_error_pct", "model_energy_J")
              for p in ("circular", "out_and_back") if (f := _find_flight(r.summary, f"{p}-{ac}-{e['mode']}")) and _ok(f)]
    smooth = [x for x in smooth if x is not None]
    if len(smooth) < 2:
        raise ReadmeResultsError(f"summary: the circular and out_and_back flights on {ac} ({e['mode']} mode) are needed")
    direction = "under-predicts" if err < 0 else "over-predicts"
    return _wrap(f"**The paper's model {direction} the energy of its own optimised plans by {abs(err):.0f} %.** Flown in "
                 f"JSBSim on `{ac}`, an airframe whose drag polar reproduces the paper's c1, c2 exactly "
                 f"(`uavrelay identify` recovers them within {_within(ident_pct)} %), the Algorithm 1 plan is tracked to "
                 f"{rms:.1f} m RMS and needs {thrust / 1e3:.1f} kJ of thrust work where the model says {model / 1e3:.1f} kJ "
                 f"({err:+.0f} %). The model credits back the kinetic energy the plan sheds in its hard decelerations (it asks "
                 f"for up to {_max_deceleration_mps2(r, plan):.1f} m/s^2; the airframe's drag cannot shed speed that fast), "
                 f"so the airframe has to burn {brake / 1e3:.1f} kJ in its speed brake. The floored prediction (no energy "
                 f"recovery, MODEL.md) misses by only {ferr:+.0f} %. Smooth plans (circular, out-and-back) fly within "
                 f"{_within(max(abs(x) for x in smooth))} % of the model.")


def readme_flights(summary: Mapping[str, Any]) -> list[str]:
    """The flights the README's table shows, by name: on the primary airframe the primary plan and
    the circle in the primary mode and the primary plan in every other mode; on every other
    airframe the primary plan, the circle and that airframe's re-plan in the primary mode."""
    prim = _primary(summary)
    if prim is None:
        return []
    plan, ac, mode = str(prim.get("plan")), str(prim.get("aircraft")), str(prim.get("mode"))
    names = [f"{plan}-{ac}-{mode}", f"circular-{ac}-{mode}"]
    names += sorted({f"{plan}-{ac}-{e.get('mode')}" for e in _flights(summary) if e.get("aircraft") == ac and e.get("mode") != mode})
    for other in _other_airframes(summary):
        names += [f"{plan}-{other}-{mode}", f"circular-{other}-{mode}"]
        rp = _replan(summary, other)
        if rp is not None and "plan" in rp:
            names.append(f"{rp['plan']}-{other}-{mode}")
    return [n for n in names if _find_flight(summary, n) is not None]


def flights_table(r: Results) -> str:
    """Measured against modelled energy of the flights :func:`readme_flights` picks [kJ]."""
    def with_error(e: Mapping[str, Any], model_key: str, pct_key: str) -> str:
        pct = _error_pct(e, pct_key, model_key)
        return f"{_fmt(e.get(model_key), 1e-3, '.1f')}" + (f" ({pct:+.1f} %)" if pct is not None else "")

    rows = []
    for name in readme_flights(r.summary):
        e = _find_flight(r.summary, name)
        if not _ok(e):
            rows.append([name, str(e.get("status", NA)), *([NA] * 6)])
            continue
        meas = e.get("measured_energy_J") or {}
        rows.append([name, f"{_fmt(e.get('track_error_rms_m'), 1.0, '.1f')} / {_fmt(e.get('track_error_max_m'), 1.0, '.1f')}",
                     _fmt(meas.get("thrust_power"), 1e-3, ".1f"), _fmt(meas.get("brake"), 1e-3, ".1f"),
                     _fmt(meas.get("electrical"), 1e-3, ".1f"), with_error(e, "model_energy_J", "energy_error_pct"),
                     with_error(e, "model_energy_floored_J", "energy_error_floored_pct"),
                     _fmt(e.get("model_energy_identified_J"), 1e-3, ".1f")])
    headers = ["flight (plan-airframe-mode)", "track RMS / max [m]", "thrust work [kJ]", "brake [kJ]", "electrical [kJ]",
               "paper model [kJ]", "floored [kJ]", "identified c1, c2 [kJ]"]
    return _table(headers, rows)


def airframe_paragraph(r: Results) -> str:
    """Each other airframe: its identified coefficients, the primary plan's slots below its stall
    margin, how it flies that plan, and how its own re-plan flies."""
    prim = _primary_flight(r)
    plan, mode = str(prim["plan"]), str(prim["mode"])
    paragraphs = []
    for ac in _other_airframes(r.summary):
        c1, c2 = r.need("airframes", ac, "identified", "c1"), r.need("airframes", ac, "identified", "c2")
        stall = r.need("airframes", ac, "identified", "stall_speed_mps")
        e = r.flight(f"{plan}-{ac}-{mode}")
        frac = _need(_get(e, "stall_check", "fraction_below"), f"flight {plan}-{ac}-{mode} stall_check.fraction_below")
        margin = _need(_get(e, "stall_check", "margin"), f"flight {plan}-{ac}-{mode} stall_check.margin")
        rms = _need(e.get("track_error_rms_m"), f"flight {plan}-{ac}-{mode} track_error_rms_m")
        times = _need(_get(e, "measured_energy_J", "thrust_power"), f"flight {plan}-{ac}-{mode} thrust work") / \
            _need(e.get("model_energy_J"), f"flight {plan}-{ac}-{mode} model_energy_J")
        label = AIRFRAME_LABELS.get(ac, f"The `{ac}` airframe")
        text = (f"{label} identifies as c1 = {c1:.3g} kg/m, c2 = {c2:.0f} kg m^3/s^4 and stalls at {stall:.0f} m/s: "
                f"{100 * frac:.0f} % of the paper plan's slots are below {margin:.1f} times its stall speed, so its autopilot "
                "(which keeps the angle of attack and the bank within a stall margin) flies the paper plan late and wide "
                f"({rms:.0f} m RMS from the schedule) and spends {times:.1f} times what the paper's model says.")
        rp = _replan(r.summary, ac)
        if rp is not None and "plan" in rp:
            own = r.flight(f"{rp['plan']}-{ac}-{mode}")
            v_min = _need(rp.get("v_min_mps"), f"summary.replanned.{ac}.v_min_mps")
            own_err = _need(_error_pct(own, "energy_error_pct", "model_energy_J"), f"flight {rp['plan']}-{ac}-{mode} energy_error_pct")
            text += (f" Re-planned with its own c1, c2 and v_min = {v_min / stall:.1f} x stall speed, Algorithm 1 gives a plan "
                     f"it tracks to {_need(own.get('track_error_rms_m'), 'track_error_rms_m'):.1f} m whose energy the model "
                     f"(with its coefficients) gets within {_within(own_err)} %: the model's shape is right for smooth flight; "
                     "its coefficients and its free braking are what break.")
        paragraphs.append(_wrap(("**A real airframe is not the paper's.** " if not paragraphs else "") + text))
    if not paragraphs:
        raise ReadmeResultsError("summary: no airframe other than the primary flight's was flown")
    return "\n\n".join(paragraphs)


def electrical_paragraph(r: Results) -> str:
    """Electrical energy against thrust work, over every completed flight."""
    ratios = []
    for e in _flights(r.summary):
        thrust, electrical = _num(_get(e, "measured_energy_J", "thrust_power")), _num(_get(e, "measured_energy_J", "electrical"))
        if _ok(e) and thrust and electrical is not None:
            ratios.append(electrical / thrust)
    if not ratios:
        raise ReadmeResultsError("summary: no completed flight with electrical and thrust energy")
    lo, hi = f"{min(ratios):.1f}", f"{max(ratios):.1f}"
    return _wrap(f"Over the {len(ratios)} completed flights, electrical energy is {lo if lo == hi else f'{lo} to {hi}'} "
                 "times the thrust work (propeller and motor efficiency, which vary with advance ratio and which the model "
                 "has no term for).")


#: Every generated block of README.md, by marker name, in the README's order.
BLOCKS: dict[str, Callable[[Results], str]] = {
    "run": run_paragraph,
    "bound": bound_paragraph,
    "plans": plans_table,
    "baselines": baselines_paragraph,
    "paper_model": paper_model_paragraph,
    "flights": flights_table,
    "airframes": airframe_paragraph,
    "electrical": electrical_paragraph,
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


def rewrite(text: str, blocks: Mapping[str, str]) -> str:
    """``text`` with the content of every marker pair replaced by ``blocks[name]`` (plus a newline).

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
    return _PAIR.sub(lambda m: f"{_OPEN.format(m.group(1))}\n{blocks[m.group(1)].rstrip()}\n{_CLOSE.format(m.group(1))}", text)


def render_blocks(results: Results) -> dict[str, str]:
    """Every block of :data:`BLOCKS`, rendered from ``results``."""
    return {name: fn(results) for name, fn in BLOCKS.items()}


def rewrite_readme(run_dir: str | Path, readme: str | Path, *, check: bool = False) -> bool:
    """Rewrite ``readme`` from ``run_dir``; returns whether its text changed. With ``check`` the
    file is left alone (the return value says whether it is stale)."""
    path = Path(readme)
    text = path.read_text(encoding="utf-8")
    new = rewrite(text, render_blocks(load_results(run_dir)))
    if new != text and not check:
        atomic_write_text(path, new)
    return new != text


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m uavrelay.readme_results", description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a `uavrelay validate` run directory (with summary.json)")
    ap.add_argument("--readme", default="README.md", help="the README to rewrite (default: ./README.md)")
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if the README is not what RUN_DIR gives")
    args = ap.parse_args(argv)
    try:
        changed = rewrite_readme(args.run_dir, args.readme, check=args.check)
    except (ValueError, OSError) as exc:  # TrajectoryError, ScenarioError, ReadmeResultsError; a missing file
        print(f"readme_results: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    if args.check:
        print(f"{args.readme}: {'stale: differs from' if changed else 'up to date with'} {args.run_dir}")
        return 1 if changed else 0
    print(f"{args.readme}: {'rewrote the results from' if changed else 'already up to date with'} {args.run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
