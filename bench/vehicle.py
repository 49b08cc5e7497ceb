"""Benchmark: the live vehicle's pacing and telemetry rate (issue 11).

    python bench/vehicle.py [--speed 10] [--flight-s 300] [--rate-hz 25] [--aircraft paper_uav]

A live ``serve`` vehicle (mavlink_bridge.vehicle, JSBSim flight) on 127.0.0.1 flies a mission
that loops for ever (a square with a DO_JUMP) while a pymavlink ground station asks, with
MAV_CMD_SET_MESSAGE_INTERVAL, for GLOBAL_POSITION_INT at ``--rate-hz`` (of simulated time, as
SITL with a speed-up) and listens for ``--flight-s`` simulated seconds (``flight-s / speed`` wall
seconds). Prints

- pace: simulated seconds flown (the vehicle's flight clock, and the span of time_boot_ms in the
  received positions) per (speed x wall second) since arming, overall and over every sixth of
  the run (drift would show as a trend); goal within 1 % of 1;
- rate: GLOBAL_POSITION_INT received per simulated second over the requested rate, and per wall
  second over ``rate x speed``; goal within 5 %.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mavlink_bridge.link import mavlink2, open_link, recv_until  # noqa: E402
from mavlink_bridge.mission_items import mission_from_plan  # noqa: E402
from mavlink_bridge.mission_protocol import upload_mission  # noqa: E402
from mavlink_bridge.vehicle import SimulatedVehicle, live_autopilot  # noqa: E402
from planner.scenario import Home  # noqa: E402
from planner.waypoints import Waypoint, WaypointPlan  # noqa: E402

HOME = Home(47.397742, 8.545594, 488.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=10.0)
    ap.add_argument("--flight-s", type=float, default=300.0, help="simulated seconds to fly")
    ap.add_argument("--rate-hz", type=float, default=25.0, help="GLOBAL_POSITION_INT rate asked for [Hz of simulated time]")
    ap.add_argument("--aircraft", default="paper_uav")
    args = ap.parse_args(argv)

    side = 400.0
    pts = [(side, 0.0), (side, side), (0.0, side), (0.0, 0.0)]
    wps = tuple(Waypoint(e, n, 100.0, 18.0, 0.0, k) for k, (e, n) in enumerate(pts))
    mission = mission_from_plan(WaypointPlan(wps, True, math.radians(30), 40.0, 10.0, 3.0, 30.0), HOME, loop=True)
    vehicle = SimulatedVehicle("udpin:127.0.0.1:0", autopilot=live_autopilot(args.aircraft, HOME, mission=mission),
                               speed=args.speed).start()
    gcs = open_link(f"udpout:127.0.0.1:{vehicle.port}")
    try:
        gcs.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        upload_mission(gcs, mission)

        def command(cmd, *p):
            p = list(p) + [0.0] * (7 - len(p))
            gcs.mav.command_long_send(1, 1, cmd, 0, *p)
            ack = recv_until(gcs, time.monotonic() + 3.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
            if ack is None or ack.result != mavlink2.MAV_RESULT_ACCEPTED:
                raise SystemExit(f"command {cmd}: {ack}")

        command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 1e6 / args.rate_hz)
        command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10.0)
        command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        wall0 = time.monotonic()
        flight0 = vehicle.autopilot.flight.t_s
        wall_s = args.flight_s / args.speed
        samples = []   # (wall since arm, time_boot_ms)
        checkpoints = []   # (wall since arm, flight seconds since arm)
        next_check = wall0
        while (now := time.monotonic()) < wall0 + wall_s:
            m = recv_until(gcs, min(wall0 + wall_s, now + 0.5), lambda m: m.get_type() == "GLOBAL_POSITION_INT")
            now = time.monotonic()
            if m is not None:
                samples.append((now - wall0, m.time_boot_ms))
            if now >= next_check:
                checkpoints.append((now - wall0, vehicle.autopilot.flight.t_s - flight0))
                next_check += wall_s / 6.0
        wall_end = time.monotonic() - wall0
        flight_end = vehicle.autopilot.flight.t_s - flight0
    finally:
        gcs.close()
        report = vehicle.stop()
    print(f"{args.aircraft} at --speed {args.speed:g}: {wall_end:.2f} s wall, {flight_end:.2f} s flown "
          f"(flight status {report.flight_status}, {len(vehicle.autopilot.reached)} waypoints reached)")
    print(f"pace (flight clock): {flight_end / (args.speed * wall_end):.5f} of {args.speed:g} x wall time (goal 1 +- 0.01)")
    for (w0, f0), (w1, f1) in zip(checkpoints, checkpoints[1:] + [(wall_end, flight_end)]):
        if w1 - w0 > 0.1:
            print(f"  {w0:6.2f}..{w1:6.2f} s wall: {(f1 - f0) / (args.speed * (w1 - w0)):.5f}")
    settled = [s for s in samples if s[0] > 1.0]   # after the first second (the stream starts with the request)
    (wa, ba), (wb, bb) = settled[0], settled[-1]
    sim_span = (bb - ba) / 1000.0
    print(f"pace (time_boot_ms of received positions): {sim_span / (args.speed * (wb - wa)):.5f}")
    n = len(settled) - 1
    print(f"GLOBAL_POSITION_INT: {n / sim_span:.3f} per simulated second, asked {args.rate_hz:g} Hz: ratio {n / sim_span / args.rate_hz:.4f} "
          f"(goal 1 +- 0.05); {n / (wb - wa):.1f} per wall second, ratio {n / (wb - wa) / (args.rate_hz * args.speed):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
