"""The simulated vehicle with real clients on loopback: MAVSDK 4 (its C++ core) and pymavlink.

(The live vehicle, flying the mission in JSBSim, is tests/test_live_vehicle.py.) MAVSDK connects
to ``serve(run_dir, ..., replay=True)``, downloads the run's mission and compares it item by
item with the .plan file, uploads another, reads streamed positions and the battery. pymavlink
checks the HEARTBEAT, AUTOPILOT_VERSION, COMMAND_ACKs; a subprocess checks SIGTERM.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from planner.scenario import Home
from planner.waypoints import Waypoint, WaypointPlan
from mavlink_bridge.geodesy import latlon_to_enu
from mavlink_bridge.link import mavlink2, open_link, recv_until
from mavlink_bridge.mission_file import read_plan, write_plan
from mavlink_bridge.mission_items import mission_from_plan
from synthetic_flight import circle_flight
from mavlink_bridge.telemetry import BatteryModel
from mavlink_bridge.vehicle import SimulatedVehicle, VehicleError, serve

HOME = Home(47.397742, 8.545594, 488.0)
RADIUS_M, AIRSPEED_MPS, UP_M = 150.0, 18.0, 100.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def plan(n=10, radius_m=RADIUS_M, up_m=UP_M, speed=AIRSPEED_MPS) -> WaypointPlan:
    wps = tuple(Waypoint(radius_m * math.cos(2 * math.pi * k / n), radius_m * math.sin(2 * math.pi * k / n), up_m,
                         speed + (k % 2), 5.0 * k, k) for k in range(n))
    return WaypointPlan(wps, True, math.radians(30), 40.0, 10.0, 3.0, 20.0)


@contextlib.asynccontextmanager
async def mavsdk_session(*, mission=None, vehicle=None, port=None):
    """MAVSDK (ground station, listening on udpin) connected to a simulated vehicle that sends
    to it (udpout), as SITL does. Yields (asyncio System, vehicle); stops both afterwards."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    if vehicle is None:
        port = free_udp_port()
        vehicle = SimulatedVehicle(f"udpout:127.0.0.1:{port}", mission=mission, home=HOME).start()
    try:
        async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as sdk:
            await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await sdk.first_autopilot(timeout_s=10.0)
            assert system is not None, "MAVSDK found no autopilot within 10 s"
            yield system, vehicle
    finally:
        vehicle.stop()


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    write_plan(mission_from_plan(plan(), HOME, flavour="ardupilot", takeoff=True, loop=True), tmp_path / "mission.plan")
    pq.write_table(circle_flight(HOME, radius_m=RADIUS_M, airspeed_mps=AIRSPEED_MPS, up_m=UP_M, duration_s=60.0), tmp_path / "flight.parquet")
    return tmp_path


def test_mavsdk_downloads_uploads_and_watches_serve(run_dir: Path):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    port = free_udp_port()
    holder: list[SimulatedVehicle] = []
    ready = threading.Event()
    result: dict = {}

    def run():
        result["report"] = serve(run_dir, f"udpout:127.0.0.1:{port}", speed=4.0, duration_s=60.0, replay=True,
                                 ready=lambda v: (holder.append(v), ready.set()))

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(10.0)
    vehicle = holder[0]
    expected = read_plan(run_dir / "mission.plan")
    other = mission_from_plan(plan(n=7, radius_m=220.0, up_m=80.0), HOME, flavour="ardupilot")

    async def session():
        async with mavsdk_session(vehicle=vehicle, port=port) as (system, _):
            mr, tel = MissionRawAsync(system), TelemetryAsync(system)
            try:
                got = await mr.download_mission()
                uploads = [RawItem(seq=s, frame=it.frame, command=it.command, current=int(s == 0), autocontinue=1,
                                   param1=it.param1, param2=it.param2, param3=it.param3, param4=it.param4,
                                   x=it.latitude_e7, y=it.longitude_e7, z=it.altitude_m, mission_type=0)
                           for s, it in enumerate(other.items)]
                await mr.upload_mission(uploads)
                again = await mr.download_mission()
                positions = []
                async for pos in tel.subscribe_position():
                    positions.append(pos)
                    if len(positions) >= 5:
                        break
                battery = None
                async for b in tel.subscribe_battery():
                    # MAVSDK's first battery update sometimes has no current (NaN; seen in 2 of 8
                    # runs, presumably one made from SYS_STATUS alone): wait for one that has it
                    if math.isfinite(b.current_battery_a):
                        battery = b
                        break
                return got, again, positions, battery
            finally:
                mr.destroy()
                tel.destroy()

    try:
        got, again, positions, battery = asyncio.run(asyncio.wait_for(session(), 60.0))
    finally:
        vehicle.stop()
        thread.join(10.0)
    assert not thread.is_alive() and result["report"].stopped_by == "stop()"

    # downloaded mission == the .plan file, item for item, exactly (z and params as float32)
    assert len(got) == len(expected.items)
    for seq, (theirs, ours) in enumerate(zip(got, expected.items)):
        assert theirs.seq == seq
        assert (theirs.command, theirs.frame, theirs.x, theirs.y) == (ours.command, ours.frame, ours.latitude_e7, ours.longitude_e7), seq
        assert np.float32(theirs.z) == np.float32(ours.altitude_m), seq
        assert [np.float32(getattr(theirs, f"param{k}")) for k in range(1, 5)] == \
               [np.float32(getattr(ours, f"param{k}")) for k in range(1, 5)], seq
    # the upload replaced the vehicle's mission; MAVSDK reads back what it wrote
    assert len(vehicle.server.items) == len(other.items)
    assert all(a.same_on_wire(b) for a, b in zip(vehicle.server.items, other.items))
    assert [(i.x, i.y, i.command) for i in again] == [(i.latitude_e7, i.longitude_e7, i.command) for i in other.items]
    # streamed positions lie on the logged circle, at the logged height, and move
    for pos in positions:
        e, n = latlon_to_enu(pos.latitude_deg, pos.longitude_deg, pos.relative_altitude_m, HOME)
        assert abs(math.hypot(e, n) - RADIUS_M) < 0.5
        assert abs(pos.relative_altitude_m - UP_M) < 0.01
        assert abs(pos.absolute_altitude_m - (HOME.alt_m + UP_M)) < 0.01
    assert len({(p.latitude_deg, p.longitude_deg) for p in positions}) > 1
    # the battery carries the logged electrical power: V * I = P (to 1 cA)
    power_W = pq.read_table(run_dir / "flight.parquet", columns=["electrical_power_W"]).column(0).to_numpy()[0]
    assert abs(battery.voltage_v - BatteryModel().voltage_V) < 1e-3
    assert abs(battery.voltage_v * battery.current_battery_a - power_W) <= 0.011 * BatteryModel().voltage_V


def test_heartbeat_autopilot_version_and_command_acks():
    with SimulatedVehicle("udpin:127.0.0.1:0", home=HOME) as vehicle:
        gcs = open_link(f"udpout:127.0.0.1:{vehicle.port}")
        try:
            gcs.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = recv_until(gcs, time.monotonic() + 3.0, lambda m: m.get_type() == "HEARTBEAT")
            assert hb is not None
            assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
            assert hb.type == mavlink2.MAV_TYPE_FIXED_WING and hb.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA

            def command(cmd, p1=0.0, p2=0.0, want=None):
                gcs.mav.command_long_send(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0)
                ack = recv_until(gcs, time.monotonic() + 3.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
                assert ack is not None, f"no COMMAND_ACK for command {cmd}"
                extra = recv_until(gcs, time.monotonic() + 3.0, lambda m: m.get_type() == want) if want else None
                return ack.result, extra

            result, version = command(mavlink2.MAV_CMD_REQUEST_MESSAGE, float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                                      want="AUTOPILOT_VERSION")
            assert result == mavlink2.MAV_RESULT_ACCEPTED
            for cap in (mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT, mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2):
                assert version.capabilities & cap
            result, version = command(mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0, want="AUTOPILOT_VERSION")
            assert result == mavlink2.MAV_RESULT_ACCEPTED and version is not None
            assert command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)[0] == mavlink2.MAV_RESULT_UNSUPPORTED
            assert command(mavlink2.MAV_CMD_REQUEST_MESSAGE, 397.0)[0] == mavlink2.MAV_RESULT_UNSUPPORTED
            assert command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 50_000.0)[0] == mavlink2.MAV_RESULT_ACCEPTED
            assert vehicle.intervals["GLOBAL_POSITION_INT"] == pytest.approx(0.05)
        finally:
            gcs.close()


def test_serve_stops_on_its_duration_and_rejects_bad_input(tmp_path: Path):
    report = serve(tmp_path, "udpin:127.0.0.1:0", duration_s=0.3)
    assert report.stopped_by == "duration" and report.wall_s >= 0.3
    assert report.sent >= 2    # at least a heartbeat and the first telemetry
    with pytest.raises(VehicleError, match="not a directory"):
        serve(tmp_path / "nope", "udpin:127.0.0.1:0", duration_s=0.1)
    with pytest.raises(VehicleError, match="speed"):
        serve(tmp_path, "udpin:127.0.0.1:0", duration_s=0.1, speed=0.0)
    (tmp_path / "mission.plan").write_text("{")
    with pytest.raises(VehicleError, match="line 1"):
        serve(tmp_path, "udpin:127.0.0.1:0", duration_s=0.1)


def test_serve_stops_cleanly_on_sigterm(run_dir: Path):
    """A real process running serve() in its main thread: SIGTERM ends it with status 0."""
    gcs = open_link("udpin:127.0.0.1:0")
    port = gcs.port.getsockname()[1]
    root = Path(__file__).resolve().parents[1]
    code = ("import sys; from mavlink_bridge.vehicle import serve; "
            f"r = serve({str(run_dir)!r}, 'udpout:127.0.0.1:{port}', speed=10.0, duration_s=60.0); "
            "sys.exit(0 if r.stopped_by == 'SIGTERM' else 3)")
    env = {**os.environ, "PYTHONPATH": str(root) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        hb = recv_until(gcs, time.monotonic() + 20.0, lambda m: m.get_type() == "GLOBAL_POSITION_INT")
        assert hb is not None, "the served vehicle sent no telemetry"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10.0)
        assert proc.returncode == 0, err.decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5.0)
        gcs.close()


def test_vehicle_closes_its_link_when_it_cannot_start_or_never_runs():
    """A refused option (a malformed signing key) and a vehicle stopped before it ran leave no
    socket open (Python reports a socket collected unclosed as a ResourceWarning)."""
    import gc
    import warnings

    from mavlink_bridge.signing import SigningKeyError

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(SigningKeyError, match="length 9, expected 32 bytes"):
            SimulatedVehicle("udpin:127.0.0.1:0", home=HOME, signing_key=b"too short")
        SimulatedVehicle("udpin:127.0.0.1:0", home=HOME).stop()
        gc.collect()
    leaked = [str(w.message) for w in caught if issubclass(w.category, ResourceWarning)]
    assert leaked == []
