"""What the Rerun recording, the figures and the report add to a run, against its planning time.

Goal (issue 5): logging and figures add at most 5 % to ``uavrelay validate``'s wall time. The
baseline, measured in the same run, is Algorithm 1 on the scenario (planner.algorithms; if that
module is missing, a fixed cvxpy + Clarabel solve). The stage under test runs **cold** in a fresh
Python process (imports of rerun and matplotlib included, as ``validate`` pays them once; the
planner, scipy and pyarrow are imported before the clock starts, as ``validate`` has them already)
on a run directory holding the Algorithm 1 plan, a 50 Hz flight log of one lap sampled from the
plan's kinematics (every CONTRACT.md column) and summary.json: ``uavrelay.report.write_run_outputs``
(the recording, the run's figures, both flight figures, report.md), as ``validate`` calls it.
The first imports (rerun, flight_sim, matplotlib is imported inside the figures) count as
recording time. It is also timed warm
(in this process, second call) to separate imports from work. ``validate`` also flies, so the
ratio against planning alone overstates the share.

    python bench/recording.py [--scenario paper] [--slots N] [--all-plans] [--repeat K]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402


def _baseline(scenario):
    """Algorithm 1 if it exists, else a fixed cvxpy solve; returns (seconds, plan or None, label)."""
    try:
        from planner.algorithms import algorithm1
    except ImportError:
        algorithm1 = None
    if algorithm1 is not None:
        t0 = time.perf_counter()
        plan = algorithm1(scenario)
        return time.perf_counter() - t0, plan, f"Algorithm 1 ({plan.iterations} iterations)"
    import cvxpy as cp

    n = scenario.slots
    x = cp.Variable((n, 2))
    t0 = time.perf_counter()
    cp.Problem(cp.Minimize(cp.sum_squares(cp.diff(x, axis=0)) + cp.sum(cp.norm(x - 1.0, axis=1))),
               [cp.norm(x, axis=1) <= 10.0]).solve(solver=cp.CLARABEL)
    return time.perf_counter() - t0, None, "fixed cvxpy solve (planner.algorithms missing)"


def _all_plans(scenario):
    """The whole planning stage of ``validate`` (uavrelay.pipeline.run_plan, every default plan)."""
    from uavrelay.pipeline import run_plan

    with tempfile.TemporaryDirectory(prefix="bench-plan-") as tmp:
        t0 = time.perf_counter()
        run = run_plan(scenario, tmp)
        return time.perf_counter() - t0, run.plans["algorithm1"], f"planning stage, {len(run.plans)} plans ({', '.join(run.plans)})"


def _flight_table(plan, rate_Hz: float = 50.0):
    """One lap of the plan sampled at ``rate_Hz`` from its exact kinematics, every contract column."""
    import pyarrow as pa

    from planner.energy import propulsion_power_W

    s = plan.scenario
    t = np.arange(0.0, s.horizon_s, 1.0 / rate_Hz)
    n = np.minimum((t // s.dt_s).astype(int), s.slots - 1)
    tau = (t - n * s.dt_s)[:, None]
    q = plan.q_m[n] + plan.v_mps[n] * tau + 0.5 * plan.a_mps2[n] * tau**2
    v = plan.v_mps[n] + plan.a_mps2[n] * tau
    a = plan.a_mps2[n]
    speed = np.hypot(v[:, 0], v[:, 1])
    power = propulsion_power_W(v, a, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
    a_n = (v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / speed
    z = np.zeros_like(t)
    cols = {
        "t_s": t, "east_m": q[:, 0], "north_m": q[:, 1], "up_m": z + s.altitude_m, "lat_deg": z + s.home.lat_deg,
        "lon_deg": z + s.home.lon_deg, "alt_m": z + s.home.alt_m + s.altitude_m, "airspeed_mps": speed, "groundspeed_mps": speed,
        "vn_mps": v[:, 1], "ve_mps": v[:, 0], "vd_mps": z, "roll_rad": np.arctan(-a_n / s.g_mps2), "pitch_rad": z,
        "yaw_rad": np.mod(np.pi / 2 - np.arctan2(v[:, 1], v[:, 0]), 2 * np.pi), "alpha_rad": z + 0.05,
        "thrust_N": 1.1 * power / speed, "thrust_power_W": 1.1 * power, "drag_power_W": 1.05 * power, "shaft_power_W": 1.5 * power,
        "electrical_power_W": 1.8 * power, "brake_power_W": z, "throttle": z + 0.5, "brake": z,
        "ref_east_m": q[:, 0], "ref_north_m": q[:, 1], "track_error_m": z + 0.5,
    }
    return pa.table(cols)


def _prepare(run_dir: Path, plan) -> None:
    import pyarrow.parquet as pq

    from planner.bound import ee_upper_bound
    from planner.scenario import scenario_to_toml
    from planner.files import atomic_write_text
    from flight_sim.validation import DragFit, FlightEntry, ThrustFit
    from mavlink_bridge.run_summary import RunSummary
    from uavrelay.summary import bound_entry, plan_entry, write_summary

    s = plan.scenario
    atomic_write_text(run_dir / "scenario.toml", scenario_to_toml(s))
    plan.save(run_dir / "plans" / "algorithm1.json")
    log = _flight_table(plan)
    pq.write_table(log, run_dir / "flight.parquet")
    bound = ee_upper_bound(s)
    flight = FlightEntry(
        aircraft="bench", plan="algorithm1", mode="tracking", status="ok", flight_seconds=s.horizon_s, sim_wall_seconds=0.0,
        track_error_rms_m=0.0, track_error_max_m=0.0, model_energy_J=1.0, model_energy_floored_J=1.0,
        model_energy_identified_J=1.0,
        measured_energy_J={"thrust_power": 1.1, "drag_power": 1.05, "shaft": 1.5, "electrical": 1.8, "brake": 0.0},
        energy_error_pct=None, energy_error_floored_pct=None, wind_ned_mps=(0.0, 0.0, 0.0), turbulence_seed=None,
        identified=DragFit(s.c1_kg_per_m, s.c2_kg_m3_per_s4, None, None), identified_thrust=ThrustFit(None, None, None),
        timing_error_s=None, energy_balance_residual_J=0.0, balance_start_s=0.0, regenerated_J=0.0, braking="speed_brake",
        laps=1, stall_speed_mps=None, own_model_energy_J=None, own_model_measured_J=None, own_model_error_pct=None,
        own_model_eta=None)
    write_summary(run_dir / "summary.json", RunSummary(
        plans={"algorithm1": plan_entry(plan, ee_max_bit_per_J=bound.ee_max_bit_per_J)}, bound=bound_entry(bound),
        flight=flight, flights=(flight,)))


def _already_loaded_by_validate() -> None:
    """What ``uavrelay validate`` has imported before this stage: the planner (cvxpy, scipy), the
    summary writer and pyarrow (flight logs); their import time is not this stage's cost."""
    import importlib

    for name in ("planner.algorithms", "planner.bound", "planner.evaluate", "uavrelay.summary", "pyarrow.parquet"):
        try:
            importlib.import_module(name)
        except ImportError:
            pass


def _stage(run_dir: Path) -> dict[str, float]:
    """The recording + figures + report stage of ``validate`` (uavrelay.report.write_run_outputs),
    imports included; seconds per part."""
    t0 = time.perf_counter()
    from mavlink_bridge.run_directory import RunDirectory
    from uavrelay.report import write_run_outputs

    imported = time.perf_counter() - t0
    run = RunDirectory(run_dir)
    out = write_run_outputs(run, run.load())
    return {"recording_s": out.recording_s + imported, "figures_s": out.figures_s, "report_s": out.report_s,
            "figures": len(out.figures)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--slots", type=int, default=None, help="override N (default: the scenario's)")
    p.add_argument("--all-plans", action="store_true",
                   help="baseline: every default plan (uavrelay.pipeline.run_plan) instead of Algorithm 1 alone")
    p.add_argument("--repeat", type=int, default=3, help="cold runs of the stage; the median is reported (default 3)")
    p.add_argument("--stage", metavar="RUN_DIR", help=argparse.SUPPRESS)  # child mode: time the stage cold
    args = p.parse_args(argv)
    if args.stage:
        _already_loaded_by_validate()
        print(json.dumps(_stage(Path(args.stage))))
        return 0

    from planner.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.slots:
        scenario = scenario.with_changes(slots=args.slots)
    plan_s, plan, label = _all_plans(scenario) if args.all_plans else _baseline(scenario)
    if plan is None:  # no optimiser yet: record the start trajectory planner.initial makes, or a circle
        from planner.initial import initial_trajectory

        plan = initial_trajectory(scenario, None)
    with tempfile.TemporaryDirectory(prefix="bench-recording-") as tmp:
        run_dir = Path(tmp)
        _prepare(run_dir, plan)
        colds, walls = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            child = subprocess.run([sys.executable, __file__, "--stage", str(run_dir)], capture_output=True, text=True)
            if child.returncode != 0:
                print(child.stderr, file=sys.stderr)
                raise SystemExit(f"bench: the cold stage failed (exit {child.returncode})")
            walls.append(time.perf_counter() - t0)
            colds.append(json.loads(child.stdout.strip().splitlines()[-1]))
        # the median run by total (the machine is shared: single cold runs vary by 2x)
        order = sorted(range(len(colds)), key=lambda i: sum(colds[i][k] for k in ("recording_s", "figures_s", "report_s")))
        cold, cold_wall = colds[order[len(order) // 2]], walls[order[len(order) // 2]]
        _stage(run_dir)  # warm-up in this process
        warm = _stage(run_dir)
        rrd_MB = (run_dir / "recording.rrd").stat().st_size / 1e6
    cold_s = cold["recording_s"] + cold["figures_s"] + cold["report_s"]
    warm_s = warm["recording_s"] + warm["figures_s"] + warm["report_s"]
    n_log = int(math.ceil(scenario.horizon_s * 50.0))
    print(f"scenario {scenario.name}, N = {scenario.slots}, flight log {n_log} rows, recording {rrd_MB:.2f} MB, {cold['figures']} figures")
    print(f"baseline: {label}: {plan_s:.2f} s")
    print(f"cold (fresh process, imports included; median of {args.repeat}): recording {cold['recording_s']:.3f} s, figures {cold['figures_s']:.3f} s, "
          f"report {cold['report_s']:.3f} s; total {cold_s:.3f} s (process wall incl. interpreter start {cold_wall:.2f} s)")
    print(f"warm (second call in-process):          recording {warm['recording_s']:.3f} s, figures {warm['figures_s']:.3f} s, "
          f"report {warm['report_s']:.3f} s; total {warm_s:.3f} s")
    print(f"ratio cold / planning = {cold_s / plan_s:.4f} ({100 * cold_s / plan_s:.2f} %; goal <= 5 %)")
    print(f"ratio warm / planning = {warm_s / plan_s:.4f} ({100 * warm_s / plan_s:.2f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
