"""Benchmark of the sweep engine (issue 10): throughput on 2 workers against 1, the engine's
per-case overhead against calling the case function directly, and peak memory per worker.

    python bench/sweep.py               # 8 cases: Algorithm 1 at N = 40 over 60 s, flown on paper_uav
    python bench/sweep.py --cases 12

The same cases (the paper geometry, adversary 0's radius 0, 10, 20, ... m) are run three ways in
this one process, each into a fresh temporary sweep directory (so nothing is resumed), with the
per-case files and results.parquet written every time and no report:

1. ``direct``: :func:`uavrelay.sweep.run_sweep` with no executor (the case function called in this
   process, in order);
2. ``1 worker``: a LocalCluster of 1 worker process (:func:`uavrelay.engine.dask_executor`);
3. ``2 workers``: a LocalCluster of 2 worker processes.

Every cluster runs one warm-up case first (a worker's first case imports cvxpy and the planner), and
so does ``direct``, which runs once before and once after the clusters (their mean is the
baseline: the load of a shared machine drifts); cluster start-up is timed apart. Within each run
the case function's own time (``case_seconds``) is summed too, so the engine's share of the wall
time is also given from a single run, free of that drift. Prints each wall time, the throughput ratio
2 workers / 1 worker (goal >= 1.8), the engine's overhead per case, (1 worker - direct) / direct
(goal <= 5 %), and each worker's peak resident memory (``ru_maxrss`` of the worker and of its
JSBSim child processes). The machine's load average is printed before and after: other work on the
same cores moves every number.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SWEEP = """
name = "bench"
base = "paper"
algorithms = ["algorithm1"]
aircraft = ["paper_uav"]
modes = ["tracking"]
flight_aware = false
[axes]
"adversary.0.radius_m" = {radii}
"mission.slots" = [40]
"mission.horizon_s" = [60.0]
"""


def _peak_memory() -> dict[str, float]:
    """This process's peak resident memory and its children's (JSBSim workers) [MB] (Linux: KB units)."""
    import resource

    return {"self_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "children_MB": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}


def _spec(radii: list[float]):
    import tomllib

    from uavrelay.sweep import parse_sweep

    text = SWEEP.format(radii=radii)
    return parse_sweep(tomllib.loads(text), name="bench", text=text)


def _timed_sweep(spec, out: Path, executor=None) -> tuple[float, float]:
    """(wall time of run_sweep [s], the case function's own time summed over the cases [s])."""
    from uavrelay.sweep import read_results, run_sweep

    t0 = time.perf_counter()
    run = run_sweep(spec, out, executor=executor, report=False, cache=False)
    wall = time.perf_counter() - t0
    if run.failed or run.computed != run.cases:
        raise SystemExit(f"bench: the sweep did not run every case cleanly ({run})")
    inside = sum({r["case_id"]: r["case_seconds"] for r in read_results(run.results_path)}.values())
    return wall, inside


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=8, help="cases per measurement (default: 8)")
    args = ap.parse_args()
    if args.cases < 2:
        raise SystemExit("bench: --cases must be >= 2")

    import warnings

    warnings.simplefilter("ignore")
    from uavrelay.engine import dask_executor

    radii = [10.0 * i for i in range(args.cases)]
    spec = _spec(radii)
    warm = _spec([95.0])  # another scenario: a warm-up case never resumes a measured one
    print(f"== uavrelay sweep engine: {args.cases} cases (Algorithm 1, N = 40 over 60 s, flown on paper_uav); "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    results: dict[str, float] = {}
    inside: dict[str, float] = {}
    memory: dict[str, list[dict[str, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="uavrelay-bench-sweep-") as tmp:
        root = Path(tmp)
        _timed_sweep(warm, root / "warm-direct")
        results["direct"], inside["direct"] = _timed_sweep(spec, root / "direct")
        for workers in (1, 2):
            t0 = time.perf_counter()
            with dask_executor(workers=workers) as engine:
                start_s = time.perf_counter() - t0
                # one warm-up case per worker
                from concurrent.futures import wait

                from uavrelay.sweep import expand_cases, run_case

                warm_cases = expand_cases(_spec([91.0 + i for i in range(workers)]), cache=False)
                wait([engine.executor.submit(run_case, c) for c in warm_cases])
                results[f"{workers} worker"], inside[f"{workers} worker"] = _timed_sweep(spec, root / f"engine{workers}",
                                                                                      engine.executor)
                memory[f"{workers} worker"] = list(engine.client.run(_peak_memory).values())
            print(f"   LocalCluster of {workers}: started in {start_s:.1f} s")
        # direct again, after the engines: the machine's load drifts, so the baseline brackets them
        direct2, inside2 = _timed_sweep(spec, root / "direct-again")
        results["direct"], inside["direct"] = (results["direct"] + direct2) / 2, (inside["direct"] + inside2) / 2

    n = args.cases
    for name, wall in results.items():
        print(f"   {name:>9}: {wall:6.1f} s for {n} cases, {wall / n:5.2f} s a case, {n / wall * 60:5.1f} cases/min; "
              f"the case function's own time {inside[name]:.1f} s")
    speedup = results["1 worker"] / results["2 worker"]
    overhead = (results["1 worker"] - results["direct"]) / results["direct"]
    in_run = (results["1 worker"] - inside["1 worker"]) / inside["1 worker"]
    in_run_direct = (results["direct"] - inside["direct"]) / inside["direct"]
    print(f"throughput 2 workers / 1 worker: {speedup:.2f} x  (goal >= 1.8)")
    print(f"engine overhead per case, (1 worker - direct) / direct: {100 * overhead:+.1f} %  (goal <= 5 %), "
          f"{(results['1 worker'] - results['direct']) / n * 1000:+.0f} ms a case (direct: the mean of a run before "
          "and one after the engines)")
    print(f"  within each run, wall / the case function's own time - 1: 1 worker {100 * in_run:+.1f} %, "
          f"direct {100 * in_run_direct:+.1f} % (the engine's share: {100 * (in_run - in_run_direct):+.1f} points)")
    for name, mems in memory.items():
        print(f"peak memory, {name}: " + "; ".join(f"worker {i}: {m['self_MB']:.0f} MB (+ JSBSim child {m['children_MB']:.0f} MB)"
                                                  for i, m in enumerate(mems)))
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
