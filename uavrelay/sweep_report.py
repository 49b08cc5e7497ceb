"""``sweep_report.md`` and ``figures/`` of a sweep directory, every number read from ``results.parquet``.

What a sweep shows (issue 10):

1. the paper model's flight error (``energy_error_pct``: the paper's model, free braking, on the
   flown track against the measured thrust work) across cases, beside the floored model's
   (``energy_error_floored_pct``) and each plan's own model's (``own_model_error_pct``; for a
   flight-aware plan the ``eta = 0`` model with the airframe's identified c1, c2), by airframe
   and mode, over the flights that flew their plan (status "ok");
2. the flown EE of each airframe's flight-aware plan against the paper-model plan (Algorithm 1),
   paired per case, airframe and mode;
3. robust (Algorithm 1) against non-robust EE, as planned and judged under the true worst case,
   paired per case, by uncertainty radius;
4. every plan's EE against the case's upper bound;
5. the failures and the flights that did not track their plan.

Distributions are given as n, median, the 10th and 90th percentiles, min and max (numpy's linear
interpolation). Figures are PNG and SVG (:func:`uavrelay.figures.save_figure`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from mavlink_bridge.run_directory import RunDirectory
from planner.files import atomic_write_text

__all__ = ["SWEEP_FIGURES", "distribution", "sweep_report", "write_sweep_report"]

#: File stems of the sweep figures under ``DIR/figures/`` (each as .png and .svg).
SWEEP_FIGURES = ("sweep_model_error", "sweep_flight_aware_paired", "sweep_robust_by_radius", "sweep_ee_vs_bound")
ERRORS = (("energy_error_pct", "paper model"), ("energy_error_floored_pct", "floored model"),
          ("own_model_error_pct", "plan's own model"))
PAPER_PLAN = "algorithm1"


def _finite(values: Iterable[Any]) -> np.ndarray:
    arr = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    return arr


def distribution(values: Iterable[Any]) -> dict[str, float | int | None]:
    """n, median, p10, p90, min, max of the finite values (None for each when there are none)."""
    x = _finite(values)
    if len(x) == 0:
        return {"n": 0, "median": None, "p10": None, "p90": None, "min": None, "max": None}
    p10, med, p90 = np.percentile(x, [10, 50, 90])
    return {"n": len(x), "median": float(med), "p10": float(p10), "p90": float(p90), "min": float(x.min()),
            "max": float(x.max())}


def _fmt(x: Any, spec: str = ".1f") -> str:
    return "n/a" if x is None else format(x, spec)


def _dist_cells(d: Mapping[str, Any], spec: str = "+.1f") -> list[str]:
    return [str(d["n"])] + [_fmt(d[k], spec) for k in ("median", "p10", "p90", "min", "max")]


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _flown(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get("aircraft") is not None and r.get("mode") is not None and r.get("plan") is not None]


def _planned(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get("aircraft") is None and r.get("plan") is not None and r.get("status") == "ok"]


def _groups(rows: Iterable[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    out: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        out[f"{r['aircraft']}-{r['mode']}"].append(r)
    return dict(sorted(out.items()))


def _radius_column(columns: Sequence[str]) -> str | None:
    for c in columns:
        if c.startswith("adversary.") and c.endswith(".radius_m"):
            return c
    return None


def model_errors(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """Per airframe-mode, per error column: the distribution over tracked flights (for the own
    model: the flight-aware plans' flights only, the model they were planned with)."""
    out = {}
    for group, rs in _groups(r for r in _flown(rows) if r["status"] == "ok").items():
        out[group] = {col: distribution(r[col] for r in rs if col != "own_model_error_pct" or r.get("flight_aware"))
                      for col, _ in ERRORS}
    return out


def flight_aware_pairs(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[tuple[float, float]]]:
    """Per airframe-mode: (paper-model plan's flown EE, flight-aware plan's flown EE) [bit/J] of every
    case where both flew their plan; the paper-model plan is Algorithm 1 planned with the paper's
    free braking (``plan_eta`` 1: cases sweeping ``uav.recovery_efficiency`` pair only their eta = 1
    cases)."""
    flown = {(r["case_id"], r["aircraft"], r["mode"], r["plan"]): r for r in _flown(rows)}
    out: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for (case, aircraft, mode, plan), r in sorted(flown.items()):
        if plan != f"flight_aware_{aircraft}":
            continue
        paper = flown.get((case, aircraft, mode, PAPER_PLAN))
        if paper is None or paper.get("plan_eta") != 1.0:
            continue
        if r["flown_ee_bit_per_J"] is None or paper["flown_ee_bit_per_J"] is None:
            continue
        out[f"{aircraft}-{mode}"].append((paper["flown_ee_bit_per_J"], r["flown_ee_bit_per_J"]))
    return dict(sorted(out.items()))


def robust_by_radius(rows: Sequence[Mapping[str, Any]], radius_col: str | None) -> dict[Any, list[tuple[float, float]]]:
    """Per radius value (one group "all" without a radius axis): (non-robust, robust) planned EE
    [bit/J] per case, both judged under the case's true worst case."""
    plans = {(r["case_id"], r["plan"]): r for r in _planned(rows)}
    out: dict[Any, list[tuple[float, float]]] = defaultdict(list)
    for (case, plan), r in sorted(plans.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        if plan != PAPER_PLAN or (case, "non_robust") not in plans:
            continue
        key = r.get(radius_col) if radius_col else "all"
        out[key].append((plans[(case, "non_robust")]["ee_bit_per_J"], r["ee_bit_per_J"]))
    return dict(sorted(out.items(), key=lambda kv: (str(type(kv[0])), kv[0])))


def _ratio_dist(pairs: Sequence[tuple[float, float]]) -> tuple[dict[str, Any], int]:
    ratios = [b / a for a, b in pairs if a and a > 0]
    return distribution(ratios), sum(1 for r in ratios if r > 1.0)


def sweep_report(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], *, name: str = "sweep",
                 engine: str = "", wall_seconds: float | None = None, figures: Sequence[str] = ()) -> str:
    """The report's Markdown from the result rows (:func:`uavrelay.sweep.read_results`)."""
    cases = sorted({r["case_id"] for r in rows})
    failed_cases = sorted({r["case_id"] for r in rows if r.get("status") == "failed"})
    flown = _flown(rows)
    lines = [f"# Sweep `{name}`", ""]
    lines.append(f"{len(cases)} cases, {len(rows)} rows ({len(_planned(rows))} plans, {len(flown)} flights); "
                 f"{len(failed_cases)} case{'s' if len(failed_cases) != 1 else ''} with a failure"
                 + (f"; this run took {wall_seconds:.0f} s on {engine}" if wall_seconds is not None else "") + ".")
    case_s = _finite({r["case_id"]: r.get("case_seconds") for r in rows}.values())
    if len(case_s):
        lines.append(f"A case took {np.median(case_s):.1f} s (median; {case_s.min():.1f} to {case_s.max():.1f} s), "
                     f"{case_s.sum() / 60:.1f} worker-minutes in all.")
    if columns:
        lines.append("Swept: " + ", ".join(f"`{c}`" for c in columns) + ".")
    lines.append("")

    lines += ["## The energy models' error in flight", "",
              "Model energy on the flown track against the measured thrust work, in % "
              "(negative: the model under-predicts), over the flights that flew their plan. "
              "Paper model: free braking; floored: no recovery; own model: the flight-aware plans' "
              "eta = 0 model with the airframe's identified c1, c2.", ""]
    errs = model_errors(rows)
    table = []
    for group, by_col in errs.items():
        for col, label in ERRORS:
            table.append([group, label, *_dist_cells(by_col[col])])
    lines += _table(["airframe-mode", "model", "n", "median", "p10", "p90", "min", "max"], table) if table else ["No tracked flights."]
    lines.append("")

    lines += ["## Flight-aware against paper-model plans (paired per case)", "",
              f"Flown EE of `flight_aware_<airframe>` over the flown EE of `{PAPER_PLAN}` planned with the paper's "
              "model (eta = 1) on the same case, airframe and mode (both tracked); > 1: the flight-aware plan "
              "delivers more secret bits per joule.", ""]
    pairs = flight_aware_pairs(rows)
    table = []
    for group, ps in pairs.items():
        d, wins = _ratio_dist(ps)
        table.append([group, *_dist_cells(d, ".3f"), f"{wins} of {d['n']}"])
    paper_flown = [r for r in flown if r["plan"] == PAPER_PLAN and r.get("plan_eta") == 1.0]
    untracked = sum(1 for r in paper_flown if r["status"] == "not tracked")
    lines += _table(["airframe-mode", "n", "median", "p10", "p90", "min", "max", "flight-aware better"], table) if table \
        else ["No case where both plans flew their track."]
    lines += ["", f"`{PAPER_PLAN}` (eta = 1) did not track its plan in {untracked} of {len(paper_flown)} flights "
                  "(no flown EE, not paired).", ""]

    radius_col = _radius_column(columns)
    lines += ["## Robust against non-robust planning" + (f" by `{radius_col}`" if radius_col else ""), "",
              "Planned EE of Algorithm 1 (robust) over that of the non-robust plan (radius 0 assumed), "
              "both judged under the case's true worst case.", ""]
    table = []
    for radius, ps in robust_by_radius(rows, radius_col).items():
        d, wins = _ratio_dist(ps)
        table.append([_fmt(radius, "g") if isinstance(radius, float) else str(radius), *_dist_cells(d, ".4f"),
                      f"{wins} of {d['n']}"])
    lines += _table(["radius [m]" if radius_col else "cases", "n", "median", "p10", "p90", "min", "max", "robust better"],
                    table) if table else ["Needs `algorithm1` and `non_robust` among the sweep's algorithms."]
    lines.append("")

    lines += ["## EE against the bound", "", "Planned EE over the case's EE upper bound (planner.bound).", ""]
    by_plan: dict[str, list[float]] = defaultdict(list)
    for r in _planned(rows):
        by_plan[r["plan"]].append(r.get("ratio_to_bound"))
    lines += _table(["plan", "n", "median", "p10", "p90", "min", "max"],
                    [[p, *_dist_cells(distribution(v), ".3f")] for p, v in sorted(by_plan.items())])
    lines.append("")

    lines += ["## Failures and flights off their plan", ""]
    statuses: dict[str, int] = defaultdict(int)
    for r in rows:
        statuses[r.get("status") or "?"] += 1
    lines.append("Rows by status: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) + ".")
    not_tracked: dict[str, int] = defaultdict(int)
    for r in flown:
        if r["status"] == "not tracked":
            not_tracked[f"{r['plan']} on {r['aircraft']}-{r['mode']}"] += 1
    if not_tracked:
        lines.append("Not tracked (track error above the limit): " + ", ".join(f"{k} {v}" for k, v in sorted(not_tracked.items())) + ".")
    bad = [r for r in rows if r.get("status") == "failed"]
    lines.append("")
    if bad:
        lines += _table(["case", "plan", "airframe-mode", "reason"],
                        [[r["case_id"], r.get("plan") or "(case)", f"{r.get('aircraft') or '-'}-{r.get('mode') or '-'}",
                          (r.get("reason") or "").replace("|", "/")[:200]] for r in bad[:40]])
        if len(bad) > 40:
            lines.append(f"... and {len(bad) - 40} more (results.parquet, status = 'failed').")
    else:
        lines.append("No failures.")
    lines.append("")
    if figures:
        lines += ["## Figures", ""] + [f"![{Path(f).stem}]({f})" for f in figures] + [""]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
def _figures(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], out: Path) -> list[Path]:
    from .figures import legend_beside, new_figure, save_figure

    paths = []
    errs = model_errors(rows)
    flown_ok = _groups(r for r in _flown(rows) if r["status"] == "ok")
    if flown_ok:
        fig, ax = new_figure(margins={"right": 0.8, "bottom": 0.16})
        groups = list(flown_ok)
        width = 0.25
        for k, (col, label) in enumerate(ERRORS):
            data = [_finite(r[col] for r in flown_ok[g] if col != "own_model_error_pct" or r.get("flight_aware")) for g in groups]
            pos = [i + (k - 1) * width for i, d in enumerate(data) if len(d)]
            if pos:
                bp = ax.boxplot([d for d in data if len(d)], positions=pos, widths=width * 0.9, patch_artist=True,
                                manage_ticks=False)
                for patch in bp["boxes"]:
                    patch.set_facecolor(f"C{k}")
                ax.plot([], [], color=f"C{k}", lw=6, label=label)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xticks(range(len(groups)), groups, fontsize=8)
        ax.set_ylabel("model - measured thrust work [%]")
        ax.set_title(f"Energy model error in flight across cases ({sum(e['energy_error_pct']['n'] for e in errs.values())} tracked flights)")
        legend_beside(ax)
        paths.append(save_figure(fig, out / "sweep_model_error.png"))

    pairs = flight_aware_pairs(rows)
    if pairs:
        fig, ax = new_figure(margins={"right": 0.8})
        lo, hi = math.inf, -math.inf
        for k, (group, ps) in enumerate(pairs.items()):
            x, y = np.array(ps).T
            ax.scatter(x, y, s=14, color=f"C{k}", label=f"{group} ({len(ps)})")
            lo, hi = min(lo, x.min(), y.min()), max(hi, x.max(), y.max())
        ax.plot([lo, hi], [lo, hi], color="k", lw=0.6, label="equal")
        ax.set_xlabel(f"flown EE of {PAPER_PLAN} (paper model, eta = 1) [bit/J]")
        ax.set_ylabel("flown EE of flight_aware_<airframe> [bit/J]")
        ax.set_title("Flight-aware against paper-model plans, paired per case")
        legend_beside(ax)
        paths.append(save_figure(fig, out / "sweep_flight_aware_paired.png"))

    radius_col = _radius_column(columns)
    by_radius = robust_by_radius(rows, radius_col)
    if by_radius:
        fig, ax = new_figure()
        keys = list(by_radius)
        data = [[b / a for a, b in by_radius[k] if a > 0] for k in keys]
        ax.boxplot(data, positions=range(len(keys)), manage_ticks=False)
        ax.set_xticks(range(len(keys)), [_fmt(k, "g") if isinstance(k, float) else str(k) for k in keys])
        ax.axhline(1.0, color="k", lw=0.6)
        ax.set_xlabel(f"{radius_col} [m]" if radius_col else "cases")
        ax.set_ylabel("EE robust / EE non-robust (true worst case)")
        ax.set_title("Robust against non-robust planning")
        paths.append(save_figure(fig, out / "sweep_robust_by_radius.png"))

    by_plan: dict[str, list[float]] = defaultdict(list)
    for r in _planned(rows):
        if r.get("ratio_to_bound") is not None:
            by_plan[r["plan"]].append(r["ratio_to_bound"])
    if by_plan:
        fig, ax = new_figure(margins={"bottom": 0.2})
        names = sorted(by_plan)
        ax.boxplot([by_plan[n] for n in names], positions=range(len(names)), manage_ticks=False)
        ax.set_xticks(range(len(names)), names, rotation=20, fontsize=7)
        ax.set_ylabel("planned EE / EE upper bound")
        ax.set_title("EE against the bound")
        paths.append(save_figure(fig, out / "sweep_ee_vs_bound.png"))
    return paths


def write_sweep_report(out_dir: str | Path, spec: Any, *, engine: str = "", wall_seconds: float | None = None) -> Path:
    """Read ``out_dir/results.parquet``; write the figures and ``sweep_report.md``; returns the report's path."""
    from .sweep import read_results

    out = Path(out_dir)
    layout = RunDirectory(out)
    rows = read_results(layout.results_path)
    figures = _figures(rows, spec.columns, layout.figures_dir)
    text = sweep_report(rows, spec.columns, name=spec.name, engine=engine, wall_seconds=wall_seconds,
                        figures=[str(p.relative_to(out)) for p in figures])
    path = layout.sweep_report_path
    atomic_write_text(path, text)
    return path
