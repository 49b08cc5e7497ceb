"""Benchmark: upload + download of a 700-item mission on loopback, clean and with 20 % loss.

The simulated vehicle runs in its own process (``mavlink_bridge.vehicle.serve``, as ``uavrelay
serve`` runs it); the ground side is this process, using the uploader/downloader the CLI uses.
Loss comes from ``tests/lossy_proxy.py``'s ``LossyUdpProxy`` (seeded, each datagram dropped with
probability 0.2 in each direction). Each case runs ``--repeats`` times; the median is printed
with its ratio to the clean run measured in the same invocation.

Goals (issue 4): clean < 0.5 s, 20 % loss < 5 s.

    python bench/mission.py [--items 700] [--repeats 3] [--loss 0.2]
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the lossy proxy is test support

from planner.scenario import Home  # noqa: E402
from mavlink_bridge.link import mavlink2, open_link, recv_until  # noqa: E402
from mavlink_bridge.mission_items import Flavour, build_mission, change_speed_item, waypoint_item  # noqa: E402
from mavlink_bridge.mission_protocol import download_mission, upload_mission  # noqa: E402
from lossy_proxy import LossyUdpProxy  # noqa: E402


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_mission(n_items: int):
    items = [change_speed_item(15.0 + k % 4) if k % 10 == 0 else
             waypoint_item(47.39 + 1e-5 * k, 8.54 + 1e-5 * (k % 50), 100.0 + (k % 7), acceptance_radius_m=25.0)
             for k in range(n_items - 1)]
    return build_mission(items, Flavour.ARDUPILOT, Home(), 15.0, user_jump_targets=True)   # + home = n_items


def wait_ready(url: str, timeout_s: float = 20.0) -> None:
    gcs = open_link(url)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            gcs.mav.command_long_send(1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
            if recv_until(gcs, time.monotonic() + 0.2, lambda m: m.get_type() == "COMMAND_ACK") is not None:
                return
        raise RuntimeError(f"the simulated vehicle at {url} did not answer within {timeout_s} s")
    finally:
        gcs.close()


def one_run(port: int, mission, loss: float, seed: int) -> tuple[float, float, int]:
    if loss > 0:
        proxy = LossyUdpProxy(port, drop=loss, seed=seed, lifetime_s=300)
        target = proxy.port
    else:
        proxy, target = None, port
    gcs = open_link(f"udpout:127.0.0.1:{target}")
    try:
        t0 = time.perf_counter()
        up = upload_mission(gcs, mission)
        t1 = time.perf_counter()
        back = download_mission(gcs)
        t2 = time.perf_counter()
        if back.items != mission.items:
            raise RuntimeError("downloaded mission differs from the uploaded one")
        return t1 - t0, t2 - t1, up.resent
    finally:
        gcs.close()
        if proxy is not None:
            proxy.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--items", type=int, default=700)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--loss", type=float, default=0.2)
    args = ap.parse_args()
    mission = make_mission(args.items)
    port = free_udp_port()
    with tempfile.TemporaryDirectory() as run_dir:
        code = f"from mavlink_bridge.vehicle import serve; serve({run_dir!r}, 'udpin:127.0.0.1:{port}', duration_s=600)"
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        vehicle = subprocess.Popen([sys.executable, "-c", code], env=env)
        try:
            wait_ready(f"udpout:127.0.0.1:{port}")
            results = {}
            for label, loss in (("clean", 0.0), (f"{args.loss:.0%} loss", args.loss)):
                runs = [one_run(port, mission, loss, seed=seed) for seed in range(args.repeats)]
                results[label] = runs
            base = statistics.median(u + d for u, d, _ in results["clean"])
            print(f"mission transfer benchmark: {len(mission.items)} items, loopback UDP, vehicle in its own process, "
                  f"median of {args.repeats}")
            print(f"{'case':>10} {'upload s':>9} {'download s':>11} {'total s':>8} {'resent':>7} {'x clean':>8}")
            for label, runs in results.items():
                up = statistics.median(r[0] for r in runs)
                down = statistics.median(r[1] for r in runs)
                total = statistics.median(r[0] + r[1] for r in runs)
                resent = statistics.median(r[2] for r in runs)
                print(f"{label:>10} {up:9.3f} {down:11.3f} {total:8.3f} {resent:7.0f} {total / base:8.1f}")
            clean_total = base
            lossy_total = statistics.median(r[0] + r[1] for r in results[f"{args.loss:.0%} loss"])
            print(f"goals: clean < 0.5 s: {'met' if clean_total < 0.5 else 'MISSED'}; "
                  f"{args.loss:.0%} loss < 5 s: {'met' if lossy_total < 5.0 else 'MISSED'}")
        finally:
            vehicle.terminate()
            vehicle.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
