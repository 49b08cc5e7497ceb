"""Benchmark of the plan cache (issue 8): `uavrelay validate` twice on the same scenario, same run.

    python bench/validate.py            # the paper preset on both default airframes (a few minutes)
    python bench/validate.py --quick    # paper_uav only

Runs :func:`uavrelay.pipeline.run_validate` into two temporary run directories with one fresh,
temporary plan cache (``UAVRELAY_CACHE_DIR``; the user's cache is never touched): the first run
plans everything and fills the cache, the second finds every plan there. Prints for each run the
wall time, the planning stage's wall time (``summary.json``'s ``planning_wall_seconds``: bound,
cache look-ups and planning) and its share of the wall time, and how many plans came from the
cache; then the ratio of the cached run's wall time to the first run's, the baseline measured in
the same run. Goal (issue 8): cached <= 0.3 x the first.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def one_run(scenario, out: Path, aircraft: tuple[str, ...], jobs: int) -> dict:
    from uavrelay.pipeline import run_validate

    t0 = time.perf_counter()
    run = run_validate(scenario, out, aircraft=aircraft, jobs=jobs)
    wall = time.perf_counter() - t0
    plans = run.summary.plans or {}
    return {"wall_s": wall, "planning_s": run.summary.planning_wall_seconds, "plans": len(plans),
            "cached": sum(bool(e.cached) for e in plans.values()), "flights": len(run.summary.flights or ()),
            "failed": len(run.failed), "plan_seconds_sum": sum(e.seconds for e in plans.values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper", help="preset name or scenario TOML (default: paper)")
    ap.add_argument("--quick", action="store_true", help="fly on paper_uav only (no aerosonde flights or re-plan)")
    ap.add_argument("--jobs", type=int, default=2, help="planning worker processes (default: 2)")
    args = ap.parse_args()

    import warnings

    warnings.simplefilter("ignore")
    from planner.plan_cache import CACHE_ENV
    from planner.scenario import load_scenario
    from uavrelay.pipeline import DEFAULT_AIRCRAFT

    scenario = load_scenario(args.scenario)
    aircraft = ("paper_uav",) if args.quick else DEFAULT_AIRCRAFT
    with tempfile.TemporaryDirectory(prefix="uavrelay-bench-validate-") as tmp:
        os.environ[CACHE_ENV] = str(Path(tmp) / "cache")
        first = one_run(scenario, Path(tmp) / "first", aircraft, args.jobs)
        cached = one_run(scenario, Path(tmp) / "cached", aircraft, args.jobs)

    print(f"== uavrelay validate on '{scenario.name}' (N = {scenario.slots}), airframes {', '.join(aircraft)}, "
          f"{args.jobs} planning job(s), fresh temporary plan cache")
    print(f"{'run':>7} {'wall [s]':>9} {'planning [s]':>13} {'planning share':>15} {'plans cached':>13} {'flights':>8}")
    for label, r in (("first", first), ("cached", cached)):
        print(f"{label:>7} {r['wall_s']:>9.1f} {r['planning_s']:>13.1f} {100 * r['planning_s'] / r['wall_s']:>14.0f} % "
              f"{r['cached']:>6} of {r['plans']:<4} {r['flights']:>8}" + (f"  ({r['failed']} failed)" if r["failed"] else ""))
    print(f"first run: the plans' own planning times sum to {first['plan_seconds_sum']:.1f} s of worker time")
    ratio = cached["wall_s"] / first["wall_s"]
    print(f"ratio cached / first wall time: {ratio:.2f}  (goal <= 0.3){'' if ratio <= 0.3 else '  NOT MET'}")
    print(f"what the cached run still spends: {cached['wall_s'] - cached['planning_s']:.1f} s outside planning "
          f"(identification, {cached['flights']} flights, mission, recording, figures, report)")


if __name__ == "__main__":
    main()
