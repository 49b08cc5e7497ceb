"""Benchmark: a plan flown with the autopilot against bare JSBSim on the same airframe, same run.

    python bench/fly.py [--aircraft paper_uav] [--laps 3] [--repeats 3]

Prints simulated seconds per wall second (the real-time factor) of

- bare JSBSim: the airframe (with its XML systems: inner loops, actuators, energy meter) trimmed
  and stepped at 120 Hz in a Python loop that only calls ``run()``;
- the autopilot: :func:`flight_sim.fly.fly`'s flight loop (guidance at 20 Hz, logging, failure
  checks) on a racetrack with speed changes, timed inside the worker (process start, trim and
  log assembly excluded; they are reported apart as the end-to-end time);

and their ratio. Each is the best of ``--repeats`` runs, alternated in one worker process, because
the machine is shared. Goals (issue 3): at least 1000 times real time with the autopilot and at least 0.6 of
bare JSBSim's rate.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the racetrack is test support

from planner.scenario import load_scenario  # noqa: E402

from flight_sim.fly import fly  # noqa: E402
from racetracks import racetrack_trajectory  # noqa: E402
from flight_sim.jsbsim_boundary import M_TO_FT, JSBSimModel, run_in_worker  # noqa: E402


def bare_rate(aircraft: str, seconds: float, dt_s: float = 1.0 / 120.0) -> float:
    """Real-time factor of bare ``run()`` calls on the trimmed airframe (inner loops engaged)."""
    m = JSBSimModel(aircraft, dt_s=dt_s)
    m.set_initial_conditions(47.397742, 8.545594, 588.0, 15.0, 0.0, terrain_alt_m=488.0)
    m.run_ic()
    m.start_engines()
    m.trim(1)
    m.set("ap/vt-cmd-fps", 15.0 * M_TO_FT)
    m.set("ap/h-cmd-ft", 588.0 * M_TO_FT)
    m.set("ap/engaged", 1.0)
    run = m.fdm.run
    steps = int(seconds / dt_s)
    t0 = time.perf_counter()
    for _ in range(steps):
        run()
    return steps * dt_s / (time.perf_counter() - t0)


def alternate(aircraft: str, traj, laps: int, repeats: int) -> tuple[list[float], list[float], float]:
    """In one worker process: bare JSBSim and the autopilot flight, alternated ``repeats`` times."""
    from flight_sim.fly import _fly_worker, _Spec
    from flight_sim.jsbsim_boundary import DEFAULT_DT_S, MODELS_ROOT

    spec = _Spec(traj, aircraft, "tracking", None, (0.0, 0.0, 0.0), None, 5.0, 3, laps, None, str(MODELS_ROOT),
                 DEFAULT_DT_S, 6, True, None, "speed_brake")
    seconds = traj.scenario.horizon_s * laps
    bare, auto, rms = [], [], 0.0
    for _ in range(repeats):
        bare.append(bare_rate(aircraft, seconds))
        result = _fly_worker(spec)
        if not result.ok:
            raise RuntimeError(f"the benchmark flight failed: {result.status}")
        auto.append(result.realtime_factor)
        rms = result.track_error_rms_m
    return bare, auto, rms


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--aircraft", default="paper_uav")
    ap.add_argument("--laps", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    traj = racetrack_trajectory(load_scenario("paper"))
    seconds = traj.scenario.horizon_s * args.laps
    bare, auto, rms = run_in_worker(alternate, args.aircraft, traj, args.laps, args.repeats)
    e2e = []
    for _ in range(2):
        t0 = time.perf_counter()
        result = fly(traj, aircraft=args.aircraft, laps=args.laps)
        e2e.append(time.perf_counter() - t0)
    b, a = max(bare), max(auto)
    print(f"aircraft {args.aircraft}, racetrack {traj.scenario.horizon_s:.1f} s x {args.laps} laps = {seconds:.0f} s simulated, 120 Hz")
    print(f"bare JSBSim:        {b:8.0f} x real time   (runs: {', '.join(f'{x:.0f}' for x in bare)})")
    print(f"with the autopilot: {a:8.0f} x real time   (runs: {', '.join(f'{x:.0f}' for x in auto)})")
    print(f"ratio autopilot / bare: {a / b:.2f}   (goal >= 0.6; absolute goal >= 1000 x real time)")
    print(f"end to end per flight (worker start, trim, flight, log): {min(e2e):.2f} s  "
          f"= {seconds / min(e2e):.0f} x real time; track error rms {rms:.2f} m")


if __name__ == "__main__":
    main()
