"""flight.tlog: simulated time stamps, read back by pymavlink's own tlog reader, carrying the
logged positions and the measured electrical power."""

from __future__ import annotations

import math
import struct

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from pymavlink import mavutil

from planner.scenario import Home
from planner.waypoints import Waypoint, WaypointPlan
from mavlink_bridge.mission_items import MavCmd, mission_from_plan
from synthetic_flight import circle_flight
from mavlink_bridge.telemetry import BatteryModel, FlightLogError, load_flight
from mavlink_bridge.tlog import DEFAULT_START_UNIX_S, write_tlog

HOME = Home(47.397742, 8.545594, 488.0)


def read_all(path):
    conn = mavutil.mavlink_connection(str(path))
    out = []
    try:
        while True:
            m = conn.recv_match()
            if m is None:
                return out
            out.append(m)
    finally:
        conn.close()


def test_tlog_round_trip_through_pymavlink(tmp_path):
    table = circle_flight(HOME, radius_m=150.0, airspeed_mps=18.0, duration_s=70.0, rate_Hz=50.0)  # one lap: 52 s
    pq.write_table(table, tmp_path / "flight.parquet")
    wps = tuple(Waypoint(150 * math.cos(a), 150 * math.sin(a), 100.0, 18.0, 0.0, k)
                for k, a in enumerate(np.linspace(0, 2 * math.pi, 6, endpoint=False)))
    mission = mission_from_plan(WaypointPlan(wps, True, 0.5, 40.0, 10.0, 2.0, 20.0), HOME, loop=True)
    n = write_tlog(tmp_path / "flight.parquet", tmp_path / "flight.tlog", mission=mission)
    msgs = read_all(tmp_path / "flight.tlog")
    assert len(msgs) == n
    kinds = {}
    for m in msgs:
        kinds.setdefault(m.get_type(), []).append(m)
    assert len(kinds["HEARTBEAT"]) == 70 and len(kinds["GLOBAL_POSITION_INT"]) == 700
    assert {"ATTITUDE", "VFR_HUD", "SYS_STATUS", "BATTERY_STATUS", "MISSION_CURRENT", "HOME_POSITION"} <= set(kinds)
    assert all(m.get_srcSystem() == 1 and m.get_srcComponent() == 1 for m in msgs)

    # raw file layout: 8-byte big-endian microseconds, then a MAVLink 2 frame (magic 0xFD)
    raw = (tmp_path / "flight.tlog").read_bytes()
    assert struct.unpack(">Q", raw[:8])[0] == int(DEFAULT_START_UNIX_S * 1e6) and raw[8] == 0xFD

    t = table.column("t_s").to_numpy()
    lat, lon = table.column("lat_deg").to_numpy(), table.column("lon_deg").to_numpy()
    for m in kinds["GLOBAL_POSITION_INT"][::37]:
        t_sim = m._timestamp - DEFAULT_START_UNIX_S          # simulated time, not the wall clock
        assert abs(t_sim - m.time_boot_ms / 1000) < 1e-6
        i = int(np.searchsorted(t, t_sim + 1e-6, side="right")) - 1
        assert (m.lat, m.lon) == (round(lat[i] * 1e7), round(lon[i] * 1e7))
        assert m.relative_alt == 100_000 and m.alt == round((HOME.alt_m + 100.0) * 1000)
    # the measured electrical power: V * I per message, energy_consumed [hJ] integrated
    power_W = table.column("electrical_power_W").to_numpy()[0]
    battery = BatteryModel()
    last = kinds["BATTERY_STATUS"][-1]
    assert abs(last.voltages[0] / 1000 * last.current_battery / 100 - power_W) <= battery.voltage_V * 0.01
    t_last = last._timestamp - DEFAULT_START_UNIX_S
    assert abs(last.energy_consumed * 100 - power_W * t_last) <= 100
    # MISSION_CURRENT walks the waypoints around the circle (starting on the first) and loops
    seqs = [m.seq for m in kinds["MISSION_CURRENT"]]
    nav = [s for s, it in enumerate(mission.items) if it.command == MavCmd.NAV_WAYPOINT and s > 0]
    assert set(seqs) == set(nav) and seqs[0] == nav[1] and any(b < a for a, b in zip(seqs, seqs[1:]))


def test_tlog_from_table_and_bad_logs(tmp_path):
    table = circle_flight(HOME, duration_s=5.0)
    n = write_tlog(table, tmp_path / "a.tlog")
    assert n == len(read_all(tmp_path / "a.tlog"))
    with pytest.raises(FlightLogError, match=r"columns missing \['electrical_power_W'\], unexpected \[\]"):
        load_flight(table.drop(["electrical_power_W"]))
    with pytest.raises(FlightLogError, match="not found"):
        write_tlog(tmp_path / "none.parquet", tmp_path / "b.tlog")
    bad = table.set_column(0, "t_s", pa.array(np.zeros(table.num_rows)))
    with pytest.raises(FlightLogError, match="not strictly increasing"):
        load_flight(bad)
    assert not (tmp_path / "b.tlog").exists()


def test_tlog_takes_flight_sims_flight_log(tmp_path):
    """telemetry reads logs with flight_sim.flight_log (one loader): a FlightLog, its Parquet file
    and its table give the same tlog bytes; NaN in an encoded column is refused by name."""
    from flight_sim.flight_log import FlightLog
    from mavlink_bridge.tlog import tlog_bytes

    table = circle_flight(HOME, duration_s=5.0)
    log = FlightLog.from_table(table)
    log.save(tmp_path / "flight.parquet")
    data, n = tlog_bytes(log)
    assert tlog_bytes(table) == (data, n) == tlog_bytes(tmp_path / "flight.parquet")
    vd = log.vd_mps.copy()
    vd[3] = np.nan
    with pytest.raises(FlightLogError, match=r"\['vd_mps'\] hold NaN"):
        load_flight(table.set_column(table.column_names.index("vd_mps"), "vd_mps", pa.array(vd)))


def test_tlog_records_mission_params_and_statustext(tmp_path):
    """validate's flight.tlog carries the exported mission (MISSION_COUNT + MISSION_ITEM_INT, read
    back as pymavlink's mavmission.py does), the mission.param values as PARAM_VALUE and the
    mission's STATUSTEXTs: started, each waypoint reached in order, complete."""
    import pyarrow.parquet as pq_

    from mavlink_bridge.mission_export import mission_params, write_run_outputs
    from mavlink_bridge.params import read_params_file
    from synthetic_run import circle_plan, flight_log, paper_scenario

    scenario = paper_scenario(slots=40)
    traj = circle_plan(scenario, center_m=(0.0, -70.0), radius_m=150.0)
    traj.save(tmp_path / "trajectory.json")
    pq_.write_table(flight_log(scenario, center_m=(0.0, -70.0), radius_m=150.0, duration_s=60.0), tmp_path / "flight.parquet")
    exp = write_run_outputs(tmp_path, loop=False)
    conn = mavutil.mavlink_connection(str(tmp_path / "flight.tlog"))
    count, items, params, texts = None, {}, {}, []
    while (m := conn.recv_match(type=["MISSION_COUNT", "MISSION_ITEM_INT", "PARAM_VALUE", "STATUSTEXT"])) is not None:
        kind = m.get_type()
        if kind == "MISSION_COUNT":
            count = m.count
        elif kind == "MISSION_ITEM_INT":
            items[m.seq] = m
        elif kind == "PARAM_VALUE":
            params[m.param_id] = (m.param_value, m.param_index, m.param_count)
        else:
            texts.append((m._timestamp - DEFAULT_START_UNIX_S, m.text))
    conn.close()
    mission = exp.mission
    assert count == len(mission.items) == len(items) and sorted(items) == list(range(count))
    for seq, it in enumerate(mission.items):
        m = items[seq]
        assert (m.command, m.frame, m.x, m.y) == (it.command, it.frame, it.latitude_e7, it.longitude_e7)
        assert m.z == pytest.approx(it.altitude_m) and m.param2 == pytest.approx(it.param2)
    values, _ = mission_params(mission)
    on_disk = read_params_file(tmp_path / "mission.param")
    assert [name for name, _v, _k in values] == sorted(params, key=lambda n: params[n][1])
    for index, (name, value, _kind) in enumerate(values):
        assert params[name][0] == pytest.approx(value)
        assert on_disk[name] == pytest.approx(value, rel=1e-5)   # the file holds 6 significant digits
        assert params[name][1:] == (index, len(values))
    assert texts[0][0] == 0.0 and texts[0][1].startswith("Mission: started at item ")
    reached = [int(t.split("#")[1]) for _, t in texts if t.startswith("Reached waypoint #")]
    nav = [s for s, it in enumerate(mission.items) if it.command == MavCmd.NAV_WAYPOINT and s > 0]
    first = int(texts[0][1].rsplit(" ", 1)[1])
    assert reached == nav[nav.index(first):][:len(reached)] and len(reached) >= 3   # in order from where it started
    times = [t for t, _ in texts]
    assert times == sorted(times)
    assert (texts[-1][1] == "Mission complete") == (reached[-1] == nav[-1])
