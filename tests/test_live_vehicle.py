"""The live vehicle (issue 11): `serve` flies the uploaded mission in JSBSim, with real clients.

MAVSDK (MissionRaw, Action, Telemetry, MavlinkDirect; its mavsdk_server core) uploads a mission,
arms, starts it and sees every waypoint reached in order within its acceptance radius; pymavlink
does the same through a lossy UDP proxy; a PARAM_SET of AIRSPEED_MAX caps the flown airspeed; the
battery drains by the measured electrical energy; modes, commands and their COMMAND_ACKs.
Everything runs on 127.0.0.1 at 20-40 x real time (the simulation itself runs about 700 x), so a
flight of a minute takes a few seconds of wall time.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from flight_sim.energy_meter import trapezoid_J
from mavlink_bridge.geodesy import latlon_to_enu
from mavlink_bridge.link import mavlink2, open_link, recv_until
from mavlink_bridge.mission_items import MavCmd, MavFrame, MissionItem, mission_from_plan, mission_waypoints_enu
from mavlink_bridge.mission_protocol import download_items, upload_mission
from lossy_proxy import LossyUdpProxy
from mavlink_bridge.vehicle import SimulatedVehicle, live_autopilot, serve
from planner.scenario import Home
from planner.waypoints import Waypoint, WaypointPlan
from test_mavlink_vehicle import free_udp_port, mavsdk_session

HOME = Home(47.397742, 8.545594, 488.0)
ACCEPT_M = 30.0


def square_mission(side_m=300.0, up_m=100.0, speeds=(18.0, 19.0, 18.0, 19.0), accept_m=ACCEPT_M):
    """Four waypoints on a square (a quarter of a lap of about 60 s at 18-19 m/s)."""
    pts = [(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]
    wps = tuple(Waypoint(e, n, up_m, v, 0.0, k) for k, ((e, n), v) in enumerate(zip(pts, speeds)))
    return mission_from_plan(WaypointPlan(wps, False, math.radians(30), 40.0, 10.0, 3.0, accept_m), HOME)


def nav_positions(mission):
    seqs, e, n, _ = mission_waypoints_enu(mission, HOME)
    return dict(zip(seqs, zip(e, n)))


class Gcs:
    """A pymavlink ground station on ``url``: commands with their acks, messages until a deadline."""

    def __init__(self, url: str):
        self.conn = open_link(url)
        self.conn.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def command(self, cmd: int, *params: float, timeout_s: float = 3.0, tries: int = 5) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        for _ in range(tries):   # a lossy link may drop the command or its ack: resend, as ground stations do
            self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
            ack = recv_until(self.conn, time.monotonic() + timeout_s / tries,
                             lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
            if ack is not None:
                return ack.result
        return None

    def wait(self, accept, timeout_s: float):
        return recv_until(self.conn, time.monotonic() + timeout_s, accept)

    def close(self):
        self.conn.close()


def fly_and_collect(gcs: Gcs, mission, timeout_s: float):
    """Arm, AUTO, then the items reached with the position sent just before each, until the
    mission completes (RTL); also the STATUSTEXTs."""
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink2.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10.0) == mavlink2.MAV_RESULT_ACCEPTED
    reached, texts, last = [], [], None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = gcs.wait(lambda m: m.get_type() in ("MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT", "STATUSTEXT"),
                     deadline - time.monotonic())
        if m is None:
            break
        kind = m.get_type()
        if kind == "GLOBAL_POSITION_INT":
            last = m
        elif kind == "MISSION_ITEM_REACHED":
            e, n = latlon_to_enu(last.lat * 1e-7, last.lon * 1e-7, last.relative_alt * 1e-3, HOME)
            reached.append((m.seq, float(e), float(n)))
        else:
            texts.append(m.text)
            if "Mission complete" in m.text:
                break
    return reached, texts


def assert_reached_in_order(reached, mission, radius_m=ACCEPT_M):
    wp = nav_positions(mission)
    assert [s for s, _, _ in reached] == sorted(wp), reached
    for seq, e, n in reached:
        # the position is the one sent with the reached message (1e-7 deg, mm); 0.5 m for rounding
        assert math.hypot(e - wp[seq][0], n - wp[seq][1]) <= radius_m + 0.5, (seq, e, n, wp[seq])


def test_mavsdk_uploads_arms_starts_and_sees_every_waypoint_reached(tmp_path: Path):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    mission = square_mission()
    port = free_udp_port()
    vehicle = SimulatedVehicle(f"udpout:127.0.0.1:{port}", autopilot=live_autopilot("paper_uav", HOME), speed=25.0,
                               out_dir=tmp_path).start()

    async def session():
        async with mavsdk_session(vehicle=vehicle, port=port) as (system, _):
            mr, action, tel, direct = MissionRawAsync(system), ActionAsync(system), TelemetryAsync(system), MavlinkDirectAsync(system)
            try:
                await mr.upload_mission([RawItem(seq=s, frame=it.frame, command=it.command, current=int(s == 0), autocontinue=1,
                                                 param1=it.param1, param2=it.param2, param3=it.param3, param4=it.param4,
                                                 x=it.latitude_e7, y=it.longitude_e7, z=it.altitude_m, mission_type=0)
                                         for s, it in enumerate(mission.items)])
                got = await mr.download_mission()
                events: list = []
                done = asyncio.Event()

                async def watch():   # one subscription to both, so their order is the vehicle's
                    last = None
                    async for m in direct.subscribe_message(""):
                        if m.message_name == "GLOBAL_POSITION_INT":
                            last = json.loads(m.fields_json)
                        elif m.message_name == "MISSION_ITEM_REACHED":
                            events.append((json.loads(m.fields_json)["seq"], last))
                        elif m.message_name == "STATUSTEXT" and "Mission complete" in m.fields_json:
                            done.set()
                            return

                watcher = asyncio.ensure_future(watch())
                await action.arm()
                await mr.start_mission()
                armed = None
                async for a in tel.subscribe_armed():
                    armed = a
                    break
                await asyncio.wait_for(done.wait(), 30.0)
                progress = await mr.mission_progress()
                finished = await mr.is_mission_finished()
                watcher.cancel()
                return got, events, armed, progress, finished
            finally:
                for p in (mr, action, tel, direct):
                    p.destroy()

    try:
        got, events, armed, progress, finished = asyncio.run(asyncio.wait_for(session(), 60.0))
    finally:
        report = vehicle.stop()
    assert armed is True
    # the download is the upload, frames included (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT for the waypoints)
    assert [(i.command, i.frame, i.x, i.y) for i in got] == [(i.command, i.frame, i.latitude_e7, i.longitude_e7) for i in mission.items]
    reached = []
    for seq, pos in events:
        e, n = latlon_to_enu(pos["lat"] * 1e-7, pos["lon"] * 1e-7, pos["relative_alt"] * 1e-3, HOME)
        reached.append((seq, float(e), float(n)))
    assert_reached_in_order(reached, mission)
    # MAVSDK's MissionRaw counts wire items and says "finished" with current == total
    assert (progress.current, progress.total) == (len(mission.items), len(mission.items)) and finished
    assert report.flight_status == "ok"
    # the flight is logged like any other
    summary = json.loads((tmp_path / "flight.json").read_text())
    assert [r["seq"] for r in summary["mission_items_reached"]] == sorted(nav_positions(mission))
    assert pq.read_table(tmp_path / "flight.parquet").num_rows > 1000


def test_pymavlink_flies_the_mission_through_a_lossy_link():
    mission = square_mission(side_m=250.0)
    vehicle = SimulatedVehicle("udpin:127.0.0.1:0", autopilot=live_autopilot("paper_uav", HOME), speed=25.0).start()
    try:
        with LossyUdpProxy(vehicle.port, drop=0.1, duplicate=0.05, reorder=0.05, seed=3, lifetime_s=60) as proxy:
            gcs = Gcs(f"udpout:127.0.0.1:{proxy.port}")
            try:
                upload_mission(gcs.conn, mission)
                assert download_items(gcs.conn) == mission.items
                # the reached messages themselves may be lost on this link: the vehicle's own record says all
                reached, texts = fly_and_collect(gcs, mission, timeout_s=30.0)
            finally:
                gcs.close()
            assert proxy.stats.dropped > 0
    finally:
        vehicle.stop()
    wp = nav_positions(mission)
    own = [(s, e, n) for s, _t, e, n in vehicle.autopilot.reached]
    assert_reached_in_order(own, mission)
    assert set(s for s, _, _ in reached) <= set(wp) and len(reached) >= 2   # most of them arrived
    assert vehicle.autopilot.mode == 11   # RTL after the mission


def test_airspeed_max_set_in_flight_caps_the_flown_airspeed():
    vehicle = SimulatedVehicle("udpin:127.0.0.1:0", autopilot=live_autopilot("paper_uav", HOME), speed=40.0).start()
    gcs = Gcs(f"udpout:127.0.0.1:{vehicle.port}")

    def set_param(name, value):
        gcs.conn.mav.param_set_send(1, 1, name.encode(), value, mavlink2.MAV_PARAM_TYPE_REAL32)
        pv = gcs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, 3.0)
        assert pv is not None
        return pv.param_value

    def airspeed_after(sim_s):
        """Mean VFR_HUD airspeed over the last third of ``sim_s`` simulated seconds."""
        t_end = time.monotonic() + sim_s / vehicle.speed
        samples = []
        while time.monotonic() < t_end:
            m = gcs.wait(lambda m: m.get_type() == "VFR_HUD", 1.0)
            samples.append((time.monotonic(), m.airspeed))
        return float(np.mean([v for t, v in samples if t > t_end - sim_s / vehicle.speed / 3]))

    try:
        assert set_param("AIRSPEED_CRUISE", 20.0) == 20.0
        assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink2.MAV_RESULT_ACCEPTED
        fast = airspeed_after(40.0)
        assert set_param("AIRSPEED_MAX", 14.0) == 14.0
        gcs.conn.mav.param_request_read_send(1, 1, b"AIRSPEED_MAX", -1)
        assert gcs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "AIRSPEED_MAX", 3.0).param_value == 14.0
        capped = airspeed_after(40.0)
        # a value outside the range is refused: the reply carries the value still held
        assert set_param("AIRSPEED_MAX", -3.0) == 14.0
        gcs.conn.mav.param_request_list_send(1, 1)
        names = set()
        while (m := gcs.wait(lambda m: m.get_type() == "PARAM_VALUE", 1.0)) is not None:
            names.add(m.param_id)
            if len(names) == m.param_count:
                break
        assert {"AIRSPEED_MIN", "AIRSPEED_MAX", "AIRSPEED_CRUISE", "WP_RADIUS", "ROLL_LIMIT_DEG", "BATT_CAPACITY"} <= names
    finally:
        gcs.close()
        vehicle.stop()
    assert fast == pytest.approx(20.0, abs=0.5)
    assert capped == pytest.approx(14.0, abs=0.5)


def test_battery_drains_by_the_measured_electrical_energy(tmp_path: Path):
    """BATTERY_STATUS's consumed energy (hJ) and charge (mAh) against the trapezoid of the logged
    electrical power: within 1 % (the message's 100 J step is 0.5 % of this flight's ~20 kJ)."""
    vehicle = SimulatedVehicle("udpin:127.0.0.1:0", autopilot=live_autopilot("paper_uav", HOME), speed=40.0,
                               out_dir=tmp_path).start()
    gcs = Gcs(f"udpout:127.0.0.1:{vehicle.port}")
    try:
        gcs.conn.mav.param_set_send(1, 1, b"BATT_CAPACITY", 500.0, mavlink2.MAV_PARAM_TYPE_INT32)   # a small battery: % moves
        assert gcs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "BATT_CAPACITY", 3.0).param_value == 500.0
        assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink2.MAV_RESULT_ACCEPTED
        time.sleep(100.0 / vehicle.speed)
        # disarming in flight is refused unless forced; forced, the simulation is held
        assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0.0) == mavlink2.MAV_RESULT_FAILED
        assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0) == mavlink2.MAV_RESULT_ACCEPTED
        hb = gcs.wait(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED, 3.0)
        assert hb is not None
        assert gcs.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, 147.0) == mavlink2.MAV_RESULT_ACCEPTED
        battery = gcs.wait(lambda m: m.get_type() == "BATTERY_STATUS", 3.0)
    finally:
        gcs.close()
        vehicle.stop()
    log = pq.read_table(tmp_path / "flight.parquet", columns=["t_s", "electrical_power_W"])
    energy_J = trapezoid_J(log.column("t_s").to_numpy(), log.column("electrical_power_W").to_numpy())
    assert energy_J > 10_000.0
    assert battery.energy_consumed * 100.0 == pytest.approx(energy_J, rel=0.01)
    assert battery.current_consumed * 3.6 * 22.2 == pytest.approx(energy_J, rel=0.01)
    assert battery.battery_remaining == int(100.0 * (1.0 - energy_J / 3600.0 / (0.5 * 22.2)))
    summary = json.loads((tmp_path / "flight.json").read_text())
    assert summary["battery"]["consumed_Wh"] * 3600.0 == pytest.approx(energy_J, rel=1e-9)
    assert summary["measured_energy_J"]["electrical"] == pytest.approx(energy_J, rel=1e-9)


def test_modes_commands_and_mission_items():
    """SET_MODE, LOITER and RTL geometry, DO_JUMP and NAV_LOITER_TURNS in a mission,
    DO_CHANGE_SPEED above AIRSPEED_MAX ignored, UNSUPPORTED for the rest, AUTO refused
    without a mission, frames kept on download."""
    vehicle = SimulatedVehicle("udpin:127.0.0.1:0", autopilot=live_autopilot("paper_uav", HOME), speed=40.0).start()
    gcs = Gcs(f"udpout:127.0.0.1:{vehicle.port}")
    ap = vehicle.autopilot
    try:
        assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10.0) == mavlink2.MAV_RESULT_FAILED
        assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5.0) == mavlink2.MAV_RESULT_FAILED
        assert gcs.command(mavlink2.MAV_CMD_DO_FLIGHTTERMINATION, 1.0) == mavlink2.MAV_RESULT_UNSUPPORTED
        assert gcs.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0.0, 40.0) == mavlink2.MAV_RESULT_FAILED   # above AIRSPEED_MAX
        assert gcs.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0.0, 17.0) == mavlink2.MAV_RESULT_ACCEPTED
        # a mission in frame 3 (MAV_FRAME_GLOBAL_RELATIVE_ALT): a waypoint, 1 loiter turn, a jump back once, then a waypoint
        lat, lon = (float(x) for x in (HOME.lat_deg + 300 / 111_000, HOME.lon_deg))
        wp = lambda la, lo: MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL_RELATIVE_ALT, param2=30.0,  # noqa: E731
                                        latitude_e7=round(la * 1e7), longitude_e7=round(lo * 1e7), altitude_m=100.0)
        items = (MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL, latitude_e7=round(HOME.lat_deg * 1e7),
                             longitude_e7=round(HOME.lon_deg * 1e7), altitude_m=HOME.alt_m),
                 wp(lat, lon),
                 MissionItem(command=MavCmd.NAV_LOITER_TURNS, frame=MavFrame.GLOBAL_RELATIVE_ALT, param1=1.0, param3=-50.0,
                             latitude_e7=round(lat * 1e7), longitude_e7=round((lon + 300 / 75_000) * 1e7), altitude_m=110.0),
                 MissionItem(command=MavCmd.DO_JUMP, frame=MavFrame.MISSION, param1=1.0, param2=1.0),
                 wp(HOME.lat_deg, HOME.lon_deg))
        upload_mission(gcs.conn, items)
        assert [(i.frame, i.command) for i in download_items(gcs.conn)] == [(i.frame, i.command) for i in items]
        assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink2.MAV_RESULT_ACCEPTED
        gcs.conn.mav.set_mode_send(1, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10)
        ack = gcs.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 11, 3.0)
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
        hb = gcs.wait(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == 10, 3.0)
        assert hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        done = gcs.wait(lambda m: m.get_type() == "STATUSTEXT" and "Mission complete" in m.text, 30.0)
        assert done is not None
        seqs = [s for s, *_ in ap.reached]
        assert seqs == [1, 2, 1, 2, 4]   # the jump repeated the waypoint and the loiter once
        # RTL: back to home, circling it at WP_LOITER_RAD and RTL_ALTITUDE
        time.sleep(60.0 / vehicle.speed)
        assert gcs.command(mavlink2.MAV_CMD_NAV_LOITER_UNLIM) == mavlink2.MAV_RESULT_ACCEPTED   # LOITER where it is
        time.sleep(5.0 / vehicle.speed)
        assert ap.mode == 12
        rtl = gcs.command(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        assert rtl == mavlink2.MAV_RESULT_ACCEPTED and ap.mode == 11
        time.sleep(60.0 / vehicle.speed)
    finally:
        gcs.close()
        vehicle.stop()
    log = ap.flight.log()
    last = log.t_s > log.t_s[-1] - 20.0
    r = np.hypot(log.east_m[last], log.north_m[last])
    assert np.all(np.abs(r - 60.0) < 8.0), (r.min(), r.max())
    assert np.all(np.abs(log.up_m[last] - 100.0) < 5.0)


def test_serve_flies_live_preloads_the_run_and_writes_out(tmp_path: Path):
    """serve() with a run directory: its mission preloaded, its mission.param applied, the flight
    written with --out; without one, a parked-at-home start; bad options one line."""
    from mavlink_bridge.mission_file import write_plan

    run = tmp_path / "run"
    run.mkdir()
    write_plan(square_mission(), run / "mission.plan")
    (run / "mission.param").write_text("# test\nAIRSPEED_MAX,25\nAIRSPEED_CRUISE,19\n")
    holder = []
    report = serve(run, "udpin:127.0.0.1:0", speed=20.0, duration_s=0.5, out_dir=tmp_path / "out",
                   ready=lambda v: holder.append(v))
    v = holder[0]
    assert report.stopped_by == "duration" and report.flight_status == "ok"
    assert len(v.server.items) == len(square_mission().items)
    assert v.params["AIRSPEED_MAX"] == 25.0 and v.params["AIRSPEED_CRUISE"] == 19.0
    assert (tmp_path / "out" / "flight.tlog").stat().st_size > 0
    from pymavlink import mavutil
    tlog = mavutil.mavlink_connection(str(tmp_path / "out" / "flight.tlog"))
    kinds = set()
    while (m := tlog.recv_match()) is not None:
        kinds.add(m.get_type())
    tlog.close()
    assert {"MISSION_COUNT", "MISSION_ITEM_INT", "PARAM_VALUE", "HEARTBEAT", "GLOBAL_POSITION_INT"} <= kinds
    from mavlink_bridge.vehicle import VehicleError
    with pytest.raises(VehicleError, match="aircraft 'nope'"):
        serve(None, "udpin:127.0.0.1:0", aircraft="nope", duration_s=0.1)
    (run / "mission.param").write_text("AIRSPEED_MAX,-5\n")
    with pytest.raises(VehicleError, match="AIRSPEED_MAX"):
        serve(run, "udpin:127.0.0.1:0", duration_s=0.1)


def test_mission_uploaded_in_flight_replaces_the_old_one_as_ardupilot_does():
    """ArduPilot (AP_Mission::replace_cmd, ::update, ::resume): the active waypoint keeps its old
    target under its sequence number; once it is reached the vehicle goes on with the next item of
    the new mission; a new mission with nothing after the active item completes it (RTL)."""
    old, new = square_mission(side_m=300.0), square_mission(side_m=500.0)
    old_wp, new_wp = nav_positions(old), nav_positions(new)
    ap = live_autopilot("paper_uav", HOME, mission=old)
    assert ap.arm(True) == mavlink2.MAV_RESULT_ACCEPTED and ap.set_mode(10) == mavlink2.MAV_RESULT_ACCEPTED

    def fly_until_reached(count, limit_s=200.0):
        t0 = ap.flight.state.t_s
        while len(ap.reached) < count:
            assert ap.tick() and ap.flight.state.t_s - t0 < limit_s, (ap.reached, ap.mode)

    fly_until_reached(1)
    assert ap.reached[0][0] == 2 and ap.current == 4
    ap.outbox.clear()
    ap.set_mission(new.items)
    assert ap.current == 4 and ap.mode == 10
    assert any("Flight plan received" in m.text for m in ap.outbox if hasattr(m, "text"))
    fly_until_reached(2)
    seq, _t, e, n = ap.reached[1]
    assert seq == 4 and math.hypot(e - old_wp[4][0], n - old_wp[4][1]) <= ACCEPT_M + 1.0   # the old target, kept
    assert math.hypot(e - new_wp[4][0], n - new_wp[4][1]) > 200.0
    assert ap.current == 6   # on into the new mission: its item 6
    fly_until_reached(3)
    seq, _t, e, n = ap.reached[2]
    assert seq == 6 and math.hypot(e - new_wp[6][0], n - new_wp[6][1]) <= ACCEPT_M + 1.0
    # a shorter mission: nothing after the active item 8 -> it is flown, then the mission completes (RTL)
    ap.set_mission(old.items[:3])
    assert ap.current == 8 and ap.mode == 10
    ap.outbox.clear()
    fly_until_reached(4)
    assert ap.reached[3][0] == 8 and ap.mode == 11
    assert any("Mission complete" in m.text for m in ap.outbox if hasattr(m, "text"))
    # a completed mission restarts from its first item on AUTO (AP_Mission::resume -> start)
    ap.set_mission(old.items)
    assert ap.set_mode(10) == mavlink2.MAV_RESULT_ACCEPTED and ap.current == 2
    fly_until_reached(5)
    assert ap.current == 4
    # stopped in LOITER: AUTO resumes at the current index of the new mission when it exists ...
    ap.set_mode(12)
    ap.set_mission(new.items)
    assert ap.set_mode(10) == mavlink2.MAV_RESULT_ACCEPTED and ap.current == 4
    assert ap.flight.guidance.inner is not None and ap._target[:2] == pytest.approx(new_wp[4], abs=1.0)
    # ... and from the first item when the new mission is shorter than that index
    ap.set_mode(12)
    ap.set_mission(new.items[:4])
    assert ap.set_mode(10) == mavlink2.MAV_RESULT_ACCEPTED and ap.current == 2
