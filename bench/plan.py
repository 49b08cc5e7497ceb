"""Benchmark of the planner's optimiser (issues 2 and 13): today's (reference) path and the fast path side by side.

    python bench/plan.py            # everything (about 15 minutes on 2 shared cores)
    python bench/plan.py --quick    # Algorithm 1 at N = 200 only, steps at N = 100, 200, 400

The reference path compiles P1 and P2 through cvxpy at every solve (``fast=False``); the fast
path (the default, planner.solver.DEFAULT_FAST) solves through their compiled conic forms
(planner.solver.ConicForm), P2 first without Clarabel's iterative refinement and P1 with
Clarabel's default regularisation (planner.power_step.P1_FAST_ATTEMPTS), and accelerates the SCA
with extrapolated linearisation points (planner.algorithms.EXTRAPOLATE_COS). Prints
(1) Algorithm 1 under both paths on `paper` (N = 200) and N = 800, and the flight-aware model
(eta = 0) at N = 200: wall time, iterations, the share of wall time inside Clarabel (Clarabel's
own solve time, summed by planner.solver.clarabel_seconds), Clarabel's interior-point iterations
(planner.solver.clarabel_iterations: solver work that the machine's load does not disturb) and
time per iteration, how many accepted iterates came from an extrapolated point, exact EE, and the ratios fast /
reference measured in the same run (also the time the fast run took to first reach the
reference run's final EE, from its history); (2) one trajectory step (P2) for N = 100 ... 1600
under both paths, each N in a fresh process so that its peak memory (ru_maxrss) is its own: the
first solve (build + compile + solve), a re-solve at the same iterate, Clarabel's share, the fitted
growth exponent against N; (3) the reference path's DPP decision; (4) the flight-aware P2 step
against the paper-model step (fast path).
Goals (issue 13): Algorithm 1 <= 0.5 x the reference's wall time, >= 85 % inside the solver,
EE equal or higher (1e-6 relative), step growth <= N^1.5, N = 1600 under 1 GB; (issue 8) the
flight-aware step <= 1.3 x the paper-model step. Wall times on a shared machine are noisy: read
the ratios, which are measured in the same run.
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


def one_step(n: int, reuse: bool | None, fast: bool = False) -> dict:
    """Build and solve P2 twice at the default initial iterate of `paper` with N slots (the
    reference path with ``reuse`` forced if given, or the fast path with the algorithm's attempts)."""
    from planner import power_step as ps
    from planner.evaluate import evaluate
    from planner.initial import initial_trajectory
    from planner.scenario import load_scenario
    from planner.solver import CLARABEL_ATTEMPTS, fast_attempts
    from planner.trajectory_step import TrajectoryStepProblem

    s = load_scenario("paper").with_changes(slots=n)
    traj = initial_trajectory(s)
    sol = ps.solve_power_step(s, traj.q_m, fast=fast)
    traj = traj.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)
    m = evaluate(traj)
    lam = m.secrecy_bits / (s.bandwidth_Hz * s.dt_s) / m.energy_J
    attempts = fast_attempts(CLARABEL_ATTEMPTS) if fast else CLARABEL_ATTEMPTS
    t0 = time.perf_counter()
    prob = TrajectoryStepProblem(s)
    if reuse is not None:
        prob.reuse = reuse

    def solve():
        return prob.solve(traj.q_m, traj.v_mps, traj.p_b_W, traj.p_u_W, lam, attempts=attempts, fast=fast)

    solve()
    t_first = time.perf_counter() - t0
    again = [solve() for _ in range(3)]
    k = int(np.argsort([r.wall_seconds for r in again])[1])  # the median of three re-solves
    return {
        "n": n, "reuse": prob.reuse, "fast": fast, "first_s": t_first, "second_s": again[k].wall_seconds,
        "second_solver_s": again[k].solve_seconds, "status": "/".join(sorted({r.status for r in again})),
        "attempts": again[k].attempts,
        "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def run_step_subprocess(n: int, reuse: bool | None, fast: bool = False) -> dict:
    args = [sys.executable, __file__, "--step", str(n)]
    if reuse is not None:
        args += ["--reuse", "1" if reuse else "0"]
    if fast:
        args += ["--fast"]
    out = subprocess.run(args, capture_output=True, text=True, check=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    return json.loads(out.stdout.strip().splitlines()[-1])


def _algorithm1_run(s, fast: bool) -> dict:
    """Algorithm 1 on ``s`` under one path: wall time, Clarabel's time, iterations, exact EE, history."""
    from planner import solver
    from planner.algorithms import algorithm1
    from planner.evaluate import evaluate

    c0, i0 = solver.clarabel_seconds(), solver.clarabel_iterations()
    t0 = time.perf_counter()
    plan = algorithm1(s, fast=fast)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "inside_s": solver.clarabel_seconds() - c0, "iterations": plan.iterations - 1,
            "ipm": solver.clarabel_iterations() - i0,
            "extrapolated": sum("extrapolated" in h.status for h in plan.history),
            "ee": evaluate(plan).ee_bit_per_J, "status": plan.status,
            "history": [(h.ee_bit_per_J, h.seconds) for h in plan.history], "plan": plan}


def bench_algorithm1(cases: list[tuple[str, int, float]]) -> dict[str, dict[str, dict]]:
    """Algorithm 1 under the reference path and the fast path, side by side, for each
    ``(label, N, eta)`` (the `paper` preset with N slots over its horizon and recovery efficiency eta)."""
    from planner.scenario import load_scenario

    print("== Algorithm 1: today's reference path (cvxpy compile per solve) and the fast path (compiled conic form)")
    results = {}
    print(f"{'case':<20} {'path':<10} {'wall [s]':>9} {'its':>4} {'ext':>4} {'s/it':>6} {'in Clarabel':>11} {'IPM its':>8} "
          f"{'ms/IPM it':>9} {'exact EE [bit/J]':>17}  stop")
    for label, n, eta in cases:
        s = load_scenario("paper").with_changes(slots=n, recovery_efficiency=eta)
        runs = results[label] = {"reference": _algorithm1_run(s, False), "fast": _algorithm1_run(s, True)}
        for path, r in runs.items():
            print(f"{label:<20} {path:<10} {r['wall_s']:>9.2f} {r['iterations']:>4} {r['extrapolated']:>4} "
                  f"{r['wall_s'] / max(r['iterations'], 1):>6.2f} "
                  f"{100 * r['inside_s'] / r['wall_s']:>10.0f}% {r['ipm']:>8} {1e3 * r['inside_s'] / max(r['ipm'], 1):>9.2f} "
                  f"{r['ee']:>17.3f}  {r['status'][:44]}")
        ref, fast = runs["reference"], runs["fast"]
        # when the fast run first reached the reference run's final EE (its history's cumulative seconds)
        elapsed, reach = 0.0, None
        for ee, sec in fast["history"]:
            elapsed += sec
            if ee >= ref["ee"] * (1 - 1e-6):
                reach = elapsed
                break
        reach_text = f"{reach / ref['wall_s']:.2f} x (after {reach:.1f} s)" if reach is not None else "never"
        print(f"{'':<20} fast / reference: wall {fast['wall_s'] / ref['wall_s']:.2f} x (goal <= 0.5 x), Clarabel iterations "
              f"{fast['ipm'] / ref['ipm']:.2f} x, per SCA iteration "
              f"{(fast['wall_s'] / max(fast['iterations'], 1)) / (ref['wall_s'] / max(ref['iterations'], 1)):.2f} x, "
              f"EE {fast['ee'] / ref['ee'] - 1:+.2e} relative (goal >= -1e-6), reached the reference's EE at {reach_text}")
    return results


def bench_growth(ns: list[int]) -> None:
    print("== one trajectory step (P2) under both paths, fresh process per N (reference: compiled per solve for N > DPP_REUSE_MAX_SLOTS)")
    rows: dict[str, list[dict]] = {"reference": [], "fast": []}
    for n in ns:  # the two paths one after the other at each N, so that the machine's load hits both alike
        for path, rs in rows.items():
            rs.append(run_step_subprocess(n, False if path == "reference" else None, path == "fast"))
    print(f"{'N':>6} {'path':<10} {'first [s]':>10} {'step [s]':>9} {'x N=%d' % ns[0]:>8} {'Clarabel %':>10} {'peak MB':>8}  attempts  status")
    for i, n in enumerate(ns):
        for path, rs in rows.items():
            r, base = rs[i], rs[0]["second_s"]
            print(f"{n:>6} {path:<10} {r['first_s']:>10.2f} {r['second_s']:>9.3f} {r['second_s'] / base:>8.1f} "
                  f"{100 * r['second_solver_s'] / r['second_s']:>10.0f} {r['peak_MB']:>8.0f}  {r['attempts']:>8}  {r['status']}")
    for path, rs in rows.items():
        n = np.array([r["n"] for r in rs], dtype=float)
        t = np.array([r["second_s"] for r in rs])
        slope = np.polyfit(np.log(n), np.log(t), 1)[0]
        print(f"{path}: fitted growth of the step time N^{slope:.2f} (goal <= N^1.5); peak memory at N = {int(n[-1])}: "
              f"{rs[-1]['peak_MB'] / 1024:.2f} GB (goal < 1 GB)")


def bench_dpp(ns: list[int]) -> None:
    print("== DPP decision: the same step with cvxpy parameter re-use (compile once, then substitute)")
    for n in ns:
        r = run_step_subprocess(n, True)  # both on the reference path
        f = run_step_subprocess(n, False)
        print(f"N = {n}: re-use: first {r['first_s']:.2f} s, then {r['second_s']:.2f} s per step, peak {r['peak_MB']:.0f} MB; "
              f"fresh compile: {f['second_s']:.2f} s per step, peak {f['peak_MB']:.0f} MB; re-use pays after "
              f"{max(r['first_s'] - f['first_s'], 0) / max(f['second_s'] - r['second_s'], 1e-9):.0f} steps")


def bench_flight_aware(repeats: int = 5, paper_plan=None) -> None:
    """P2 with eta = 0 against P2 with eta = 1 on `paper` (N = 200) at the same iterates (the start
    with P1's powers, and Algorithm 1's plan: ``paper_plan`` if given, else Algorithm 1 is run under
    both models first), solved alternately so that load on the machine hits both alike."""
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
    plans = {} if paper_plan is None else {"paper (eta = 1)": paper_plan}
    for name, s in (() if paper_plan is not None else (("paper (eta = 1)", paper), ("flight-aware (eta = 0)", aware))):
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
    ap.add_argument("--fast", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="Algorithm 1 at N = 200 only, steps up to N = 400")
    ap.add_argument("--flight-aware", action="store_true", help="only the flight-aware step against the paper-model step")
    args = ap.parse_args()
    if args.step:
        print(json.dumps(one_step(args.step, None if args.reuse is None else bool(args.reuse), args.fast)))
        return
    import warnings

    warnings.simplefilter("ignore")
    if args.flight_aware:
        bench_flight_aware()
        return
    cases = [("paper N=200", 200, 1.0)] + ([] if args.quick else [("paper N=800", 800, 1.0), ("flight-aware N=200", 200, 0.0)])
    results = bench_algorithm1(cases)
    bench_growth([100, 200, 400] if args.quick else [100, 200, 400, 800, 1600])
    bench_dpp([100] if args.quick else [100, 200])
    bench_flight_aware(paper_plan=results["paper N=200"]["fast"]["plan"])


if __name__ == "__main__":
    main()
