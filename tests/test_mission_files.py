"""Mission files: .plan and WPL 110 round trips (exact), corrupt files (line / field named),
and an independent parser (MAVSDK's QGroundControl importer) reading our .plan."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from planner.scenario import Home
from planner.waypoints import Waypoint, WaypointPlan
from mavlink_bridge.mission_file import (
    MissionFileError, plan_to_dict, read_mission, read_plan, read_waypoints, waypoints_from_text, write_plan,
    write_waypoints,
)
from mavlink_bridge.mission_items import MavCmd, mission_from_plan

HOME = Home(47.397742, 8.545594, 488.0)


def odd_plan() -> WaypointPlan:
    """Waypoints whose latitudes/longitudes land near half-steps of 1e-7 degree, odd speeds."""
    wps = tuple(Waypoint(123.456789 * k - 700.0, 987.654321 * math.sin(k) + 0.0049, 80.0 + 0.125 * k,
                         15.0 + 1.37 * (k % 4), 4.0 * k, k) for k in range(12))
    return WaypointPlan(wps, True, math.radians(30), 40.0, 10.0, 6.0, 22.5)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("fmt", ["plan", "waypoints"])
def test_round_trip_is_exact(tmp_path: Path, flavour: str, fmt: str):
    mission = mission_from_plan(odd_plan(), HOME, flavour=flavour, takeoff=True, loop=True, loop_repeats=3)
    path = tmp_path / f"m.{fmt}"
    if fmt == "plan":
        write_plan(mission, path)
        back = read_plan(path)
    else:
        write_waypoints(mission, path)
        back = read_waypoints(path, flavour=flavour)
    assert back == mission                                     # dataclass equality: every int and float
    assert [it.latitude_e7 for it in back.items] == [it.latitude_e7 for it in mission.items]
    assert read_mission(path, flavour=flavour) == mission       # format told apart by content
    assert not list(tmp_path.glob(".*.tmp"))                   # atomic write left no temporary file


def test_plan_file_has_qgc_fields(tmp_path: Path):
    mission = mission_from_plan(odd_plan(), HOME, flavour="ardupilot", loop=True)
    d = plan_to_dict(mission)
    assert d["fileType"] == "Plan" and d["version"] == 1
    m = d["mission"]
    assert m["firmwareType"] == 3 and m["vehicleType"] == 1 and m["plannedHomePosition"] == [HOME.lat_deg, HOME.lon_deg, HOME.alt_m]
    assert len(m["items"]) == len(mission.items) - 1            # ArduPilot's home is plannedHomePosition, not an item
    wp = next(i for i in m["items"] if i["command"] == MavCmd.NAV_WAYPOINT)
    assert wp["type"] == "SimpleItem" and wp["frame"] == 3 and wp["AltitudeMode"] == 1 and wp["AMSLAltAboveTerrain"] is None
    assert wp["Altitude"] == wp["params"][6] and wp["autoContinue"] is True
    jump = m["items"][-1]
    assert jump["command"] == MavCmd.DO_JUMP and jump["params"][0] == 1   # doJumpId of the first item
    assert d["geoFence"]["version"] == 2 and d["rallyPoints"]["points"] == []
    assert plan_to_dict(mission.with_flavour("px4"))["mission"]["firmwareType"] == 12


def _plan_text(tmp_path: Path) -> tuple[Path, dict]:
    mission = mission_from_plan(odd_plan(), HOME, flavour="ardupilot")
    path = tmp_path / "m.plan"
    write_plan(mission, path)
    return path, json.loads(path.read_text())


def test_corrupt_plan_files_name_the_line_or_field(tmp_path: Path):
    path, d = _plan_text(tmp_path)
    text = path.read_text().splitlines()
    text[7] = text[7] + ","                                     # a JSON syntax error on line 8
    path.write_text("\n".join(text))
    with pytest.raises(MissionFileError, match=r"line 8"):
        read_plan(path)

    cases = [
        (lambda d: d.update(fileType="Mission"), "'fileType'"),
        (lambda d: d["mission"].pop("items"), r"'mission\.items' is missing"),
        (lambda d: d["mission"]["items"][3]["params"].__setitem__(4, "47.1"), r"mission\.items\[3\]\.params\[4\]"),
        (lambda d: d["mission"]["items"][2].__setitem__("params", [0, 0, 0]), r"mission\.items\[2\]\.params' has 3 entries"),
        (lambda d: d["mission"]["items"][1].__setitem__("command", "16"), r"mission\.items\[1\]\.command"),
        (lambda d: d["mission"]["items"][0].__setitem__("type", "ComplexItem"), "SimpleItem"),
        (lambda d: d["mission"].__setitem__("plannedHomePosition", [47.0]), "plannedHomePosition"),
        (lambda d: d["mission"]["items"][5]["params"].__setitem__(4, 95.0), r"mission\.items\[5\].*latitude"),
        (lambda d: d["mission"].__setitem__("cruiseSpeed", "fast"), r"'mission\.cruiseSpeed' = 'fast', expected int or float"),
    ]
    for corrupt, pattern in cases:
        _, d = _plan_text(tmp_path)
        corrupt(d)
        path.write_text(json.dumps(d))
        with pytest.raises(MissionFileError, match=pattern):
            read_plan(path)
    with pytest.raises(MissionFileError, match="not found"):
        read_plan(tmp_path / "missing.plan")


def test_corrupt_waypoints_files_name_the_line_and_field(tmp_path: Path):
    mission = mission_from_plan(odd_plan(), HOME, flavour="ardupilot")
    good = (tmp_path / "m.waypoints")
    write_waypoints(mission, good)
    lines = good.read_text().splitlines()

    def field(ls, line, index, value):
        parts = ls[line].split("\t")
        parts[index] = value
        ls[line] = "\t".join(parts)

    def bad(edit, pattern):
        ls = list(lines)
        edit(ls)
        with pytest.raises(MissionFileError, match=pattern):
            waypoints_from_text("\n".join(ls) + "\n", source="w")

    bad(lambda ls: ls.__setitem__(0, "QGC WPL 100"), r"w line 1: header")
    bad(lambda ls: ls.__setitem__(4, "\t".join(ls[4].split("\t")[:9])), r"w line 5: 9 fields, expected 12")
    bad(lambda ls: field(ls, 6, 8, "abc"), r"w line 7: field 'latitude' = 'abc' is not a number")
    bad(lambda ls: field(ls, 3, 0, "7"), r"w line 4: field 'index' = 7, expected 2")
    bad(lambda ls: field(ls, 2, 2, "3.5"), r"w line 3: field 'frame' = 3.5")
    bad(lambda ls: field(ls, 5, 10, "inf"), r"w line 6: field 'altitude' = 'inf' is not finite")
    bad(lambda ls: ls.__delitem__(slice(1, None)), "no items")


def test_mavsdk_reads_our_plan_file_item_for_item(tmp_path: Path):
    """MAVSDK's own QGC .plan importer (C++, independent of our reader) gives the same items;
    it writes ArduPilot's home as MAV_FRAME_GLOBAL_INT (5) and keeps QGC's frame 3 where we use
    its _INT twin 6 on the wire."""
    import asyncio

    mission = mission_from_plan(odd_plan(), HOME, flavour="ardupilot", takeoff=True, loop=True)
    path = tmp_path / "m.plan"
    write_plan(mission, path)
    from test_mavlink_vehicle import mavsdk_session  # one place that knows how to start MAVSDK

    async def run():
        async with mavsdk_session(mission=mission) as (system, _vehicle):
            from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

            mr = MissionRawAsync(system)
            try:
                return (await mr.import_qgroundcontrol_mission(str(path))).mission_items
            finally:
                mr.destroy()

    imported = asyncio.run(asyncio.wait_for(run(), 60))
    assert len(imported) == len(mission.items)
    frame_map = {5: 0, 3: 6}
    for seq, (theirs, ours) in enumerate(zip(imported, mission.items)):
        assert theirs.seq == seq and theirs.command == ours.command, seq
        assert frame_map.get(theirs.frame, theirs.frame) == ours.frame, seq
        assert (theirs.x, theirs.y) == (ours.latitude_e7, ours.longitude_e7), seq
        assert math.isclose(theirs.z, ours.altitude_m, abs_tol=1e-4), seq
        for k in range(1, 5):
            assert math.isclose(getattr(theirs, f"param{k}"), getattr(ours, f"param{k}"), abs_tol=1e-6), (seq, k)
