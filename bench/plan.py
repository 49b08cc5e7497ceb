"""Benchmark of the planner's optimiser (issue 2): Algorithm 1 on `paper`, and P2's growth with N.

    python bench/plan.py            # everything (a few minutes on 2 cores)
    python bench/plan.py --quick    # Algorithm 1 and N = 100, 200, 400 only

Prints (1) Algorithm 1 on the `paper` preset: wall time, iterations, exact EE, and the share of
wall time spent inside Clarabel (cvxpy's solver_stats.solve_time, summed by
planner.solver.clarabel_seconds); (2) one trajectory step (P2) for N = 100 ... 1600, each in
a fresh process so that its peak memory (ru_maxrss) is its own: time of the first solve (build +
compile + solve), of a second solve at the same iterate, Clarabel's share, and the fitted growth
exponent of the per-step time against N (and its ratio to the N = 100 step, the baseline measured
in the same run); (3) the DPP decision: the same step with cvxpy's parameter re-use at small N;
(4) the flight-aware P2 step (eta = 0: no free braking, MODEL.md) against the paper-model step at
the same iterate, alternating in one process, and Algorithm 1 under both models.
Goals (issue 2): paper converged < 10 s, >= 70 % inside Clarabel, growth <= N^1.5, N = 1600 < 4 GB;
(issue 8) the flight-aware step <= 1.3 x the paper-model step.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def one_step(n: int, reuse: bool | None) -> dict:
    """Build and solve P2 twice at the default initial iterate of `paper` with N slots."""
    from planner import power_step as ps
    from planner.evaluate import evaluate
    from planner.initial import initial_trajectory
    from planner.scenario import load_scenario
    from planner.trajectory_step import TrajectoryStepProblem

    s = load_scenario("paper").with_changes(slots=n)
    traj = initial_trajectory(s)
    sol = ps.solve_power_step(s, traj.q_m)
    traj = traj.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)
    m = evaluate(traj)
    lam = m.secrecy_bits / (s.bandwidth_Hz * s.dt_s) / m.energy_J
    t0 = time.perf_counter()
    prob = TrajectoryStepProblem(s)
    if reuse is not None:
        prob.reuse = reuse
    prob.solve(traj.q_m, traj.v_mps, traj.p_b_W, traj.p_u_W, lam)
    t_first = time.perf_counter() - t0
    again = [prob.solve(traj.q_m, traj.v_mps, traj.p_b_W, traj.p_u_W, lam) for _ in range(3)]
    k = int(np.argsort([r.wall_seconds for r in again])[1])  # the median of three re-solves
    return {
        "n": n, "reuse": prob.reuse, "first_s": t_first, "second_s": again[k].wall_seconds,
        "second_solver_s": again[k].solve_seconds, "status": "/".join(sorted({r.status for r in again})),
        "attempts": again[k].attempts,
        "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def run_step_subprocess(n: int, reuse: bool | None) -> dict:
    args = [sys.executable, __file__, "--step", str(n)]
    if reuse is not None:
        args += ["--reuse", "1" if reuse else "0"]
    out = subprocess.run(args, capture_output=True, text=True, check=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_algorithm1() -> None:
    from planner import solver
    from planner.algorithms import algorithm1
    from planner.evaluate import evaluate
    from planner.scenario import load_scenario

    s = load_scenario("paper")
    c0 = solver.clarabel_seconds()
    t0 = time.perf_counter()
    plan = algorithm1(s)
    wall = time.perf_counter() - t0
    inside = solver.clarabel_seconds() - c0
    m = evaluate(plan)
    print("== Algorithm 1 on 'paper' (N = %d)" % s.slots)
    print(f"wall {wall:.2f} s, iterations {plan.iterations - 1} (+ the initial point), converged {plan.converged} "
          f"({plan.status})")
    print(f"exact EE {m.ee_bit_per_J:.1f} bit/J, secrecy {m.secrecy_bits:.4g} bit, energy {m.energy_J:.1f} J")
    print(f"inside Clarabel {inside:.2f} s = {100 * inside / wall:.0f} % of wall time (goal >= 70 %, < 10 s)")


def bench_growth(ns: list[int]) -> None:
    print("== one trajectory step (P2), fresh process per N, compiled per solve (N > DPP_REUSE_MAX_SLOTS)")
    rows = [run_step_subprocess(n, False) for n in ns]
    base = rows[0]["second_s"]
    print(f"{'N':>6} {'first [s]':>10} {'step [s]':>9} {'x N=%d' % ns[0]:>8} {'Clarabel %':>10} {'peak MB':>8}  attempts  status")
    for r in rows:
        print(f"{r['n']:>6} {r['first_s']:>10.2f} {r['second_s']:>9.2f} {r['second_s'] / base:>8.1f} "
              f"{100 * r['second_solver_s'] / r['second_s']:>10.0f} {r['peak_MB']:>8.0f}  {r['attempts']:>8}  {r['status']}")
    n = np.array([r["n"] for r in rows], dtype=float)
    t = np.array([r["second_s"] for r in rows])
    slope = np.polyfit(np.log(n), np.log(t), 1)[0]
    print(f"fitted growth of the step time: N^{slope:.2f} (goal <= N^1.5); peak memory at N = {int(n[-1])}: "
          f"{rows[-1]['peak_MB'] / 1024:.2f} GB (goal < 4 GB)")


def bench_dpp(ns: list[int]) -> None:
    print("== DPP decision: the same step with cvxpy parameter re-use (compile once, then substitute)")
    for n in ns:
        r = run_step_subprocess(n, True)
        f = run_step_subprocess(n, False)
        print(f"N = {n}: re-use: first {r['first_s']:.2f} s, then {r['second_s']:.2f} s per step, peak {r['peak_MB']:.0f} MB; "
              f"fresh compile: {f['second_s']:.2f} s per step, peak {f['peak_MB']:.0f} MB; re-use pays after "
              f"{max(r['first_s'] - f['first_s'], 0) / max(f['second_s'] - r['second_s'], 1e-9):.0f} steps")


def bench_flight_aware(repeats: int = 5) -> None:
    """P2 with eta = 0 against P2 with eta = 1 on `paper` (N = 200) at the same iterates (the start
    with P1's powers, and Algorithm 1's plan), solved alternately so that load on the machine hits
    both alike; then Algorithm 1 under both models."""
    from planner import power_step as ps
    from planner.algorithms import algorithm1
    from planner.evaluate import evaluate
    from planner.initial import initial_trajectory
    from planner.scenario import load_scenario
    from planner.trajectory_step import TrajectoryStepProblem

    paper = load_scenario("paper")
    aware = paper.with_changes(recovery_efficiency=0.0)
    start = initial_trajectory(paper)
    sol = ps.solve_power_step(paper, start.q_m)
    start = start.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)
    plans = {}
    for name, s in (("paper (eta = 1)", paper), ("flight-aware (eta = 0)", aware)):
        t0 = time.perf_counter()
        plans[name] = algorithm1(s)
        print(f"Algorithm 1, {name}: {time.perf_counter() - t0:.1f} s, {plans[name].iterations - 1} iterations, "
              f"EE {evaluate(plans[name]).ee_bit_per_J:.1f} bit/J under its own model ({plans[name].status})")
    problems = {"paper (eta = 1)": TrajectoryStepProblem(paper), "flight-aware (eta = 0)": TrajectoryStepProblem(aware)}
    for where, traj in (("the start", start), ("Algorithm 1's plan", plans["paper (eta = 1)"])):
        m = evaluate(traj)
        lam = m.secrecy_bits / (paper.bandwidth_Hz * paper.dt_s) / m.energy_J
        times: dict[str, list[float]] = {k: [] for k in problems}
        inside: dict[str, list[float]] = {k: [] for k in problems}
        for _ in range(repeats):
            for name, prob in problems.items():
                step = prob.solve(traj.q_m, traj.v_mps, traj.p_b_W, traj.p_u_W, lam, a_mps2=traj.a_mps2)
                times[name].append(step.wall_seconds)
                inside[name].append(step.solve_seconds)
        med = {k: float(np.median(v)) for k, v in times.items()}
        print(f"== P2 step at {where} (N = {paper.slots}, median of {repeats}, alternating): "
              + ", ".join(f"{k} {med[k]:.3f} s (Clarabel {float(np.median(inside[k])):.3f} s)" for k in problems)
              + f"; flight-aware / paper: {med['flight-aware (eta = 0)'] / med['paper (eta = 1)']:.2f} x (goal <= 1.3 x)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--reuse", type=int, choices=(0, 1), help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="N up to 400 only")
    ap.add_argument("--flight-aware", action="store_true", help="only the flight-aware step against the paper-model step")
    args = ap.parse_args()
    if args.step:
        print(json.dumps(one_step(args.step, None if args.reuse is None else bool(args.reuse))))
        return
    import warnings

    warnings.simplefilter("ignore")
    if args.flight_aware:
        bench_flight_aware()
        return
    bench_algorithm1()
    bench_growth([100, 200, 400] if args.quick else [100, 200, 400, 800, 1600])
    bench_dpp([100, 200])
    bench_flight_aware()


if __name__ == "__main__":
    main()
