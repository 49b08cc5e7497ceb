"""Every loader of a user's file, fuzzed (issue 12): mutated files give one InputError line, never
another exception type; plus a regression test for each case the issue found.

The loaders: scenario TOML (planner.scenario.load_scenario), trajectory JSON
(planner.trajectory.Trajectory.load), mission files (mavlink_bridge.mission_file.read_mission:
QGC .plan JSON and WPL 110 text), sweep TOML (uavrelay.sweep.load_sweep), parameter files
(mavlink_bridge.params.read_params_file) and Rerun recordings (mavlink_bridge.recording). Each
starts from a valid file the project itself writes, so an unmutated file must load; hypothesis
then flips bytes, truncates, swaps values for huge integers, deep nesting, NULs, wrong types and
NaN/inf. The property: the loader returns, or raises an :class:`planner.errors.InputError`
whose message is one line naming the file; any other exception is a bug (the CLI would print
its traceback).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavlink_bridge.mission_file import read_mission, write_plan, write_waypoints
from mavlink_bridge.mission_items import MISSION_ITEMS_MAX, mission_from_plan
from mavlink_bridge.params import read_params_file
from planner.errors import InputError
from planner.files import MAX_NESTING_DEPTH, parse_json_limited, parse_toml_limited, read_text_limited
from planner.scenario import MAX_SLOTS, Home, load_scenario, scenario_to_toml
from planner.trajectory import KINEMATICS_TOLERANCE, Trajectory, kinematics_residual_m
from planner.waypoints import thin_trajectory
from synthetic_run import circle_plan, paper_scenario
from uavrelay.sweep import MAX_SWEEP_CASES, load_sweep

FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

SWEEP_TOML = """\
name = "fuzz"
base = "paper"
algorithms = ["algorithm1", "non_robust"]
aircraft = []
modes = ["tracking"]

[axes]
"adversary.0.radius_m" = [0.0, 30.0]
"mission.slots" = [40]

[sample]
n = 2
seed = 1
"nodes.user_m" = { low = [-100.0, -100.0], high = [100.0, 100.0] }
"""

PARAMS_TEXT = "# ArduPilot parameters\nAIRSPEED_CRUISE,18\nAIRSPEED_MIN,12.5\nAIRSPEED_MAX 30\nWP_RADIUS,25\n"


# -- valid files, as the project writes them ----------------------------------------------------
@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> dict[str, tuple[bytes, str]]:
    """Loader name -> (a valid file's bytes, its suffix)."""
    d = tmp_path_factory.mktemp("valid")
    sc = paper_scenario(40)
    plan = circle_plan(sc)
    plan.save(d / "t.json")
    mission = mission_from_plan(thin_trajectory(plan, bank_limit_deg=30.0, tolerance_m=5.0), sc.home, loop=True)
    write_plan(mission, d / "m.plan")
    write_waypoints(mission, d / "m.waypoints")
    return {
        "scenario": (scenario_to_toml(sc).encode(), ".toml"),
        "trajectory": ((d / "t.json").read_bytes(), ".json"),
        "plan": ((d / "m.plan").read_bytes(), ".plan"),
        "waypoints": ((d / "m.waypoints").read_bytes(), ".waypoints"),
        "sweep": (SWEEP_TOML.encode(), ".toml"),
        "params": (PARAMS_TEXT.encode(), ".param"),
    }


LOADERS = {
    "scenario": load_scenario,
    "trajectory": Trajectory.load,
    "plan": read_mission,
    "waypoints": read_mission,
    "sweep": load_sweep,
    "params": read_params_file,
}
JSON_LOADERS = ("trajectory", "plan")
TOML_LOADERS = ("scenario", "sweep")


def load_or_input_error(name: str, path: Path):
    """The loader's result, or None after an InputError of one line naming the file; any other
    exception fails the test (pytest shows it)."""
    try:
        return LOADERS[name](path)
    except InputError as exc:
        msg = str(exc)
        assert "\n" not in msg, f"{name}: error of several lines: {msg!r}"
        assert str(path) in msg, f"{name}: error does not name the file: {msg!r}"
        return None


def test_the_unmutated_files_load(valid, tmp_path):
    for name, (data, suffix) in valid.items():
        path = tmp_path / f"{name}{suffix}"
        path.write_bytes(data)
        assert LOADERS[name](path) is not None, name


# -- mutations ---------------------------------------------------------------------------------
NUMBER = re.compile(rb"(?<![\w.\"])-?\d+(\.\d+)?([eE][-+]?\d+)?(?![\w\"])")


@st.composite
def byte_mutation(draw, data: bytes) -> bytes:
    """Byte flips, a truncation, or a cut-and-splice of the file."""
    kind = draw(st.sampled_from(["flip", "truncate", "splice"]))
    if kind == "truncate":
        return data[: draw(st.integers(0, len(data) - 1))]
    if kind == "splice":
        a = draw(st.integers(0, len(data)))
        b = draw(st.integers(a, len(data)))
        return data[:a] + draw(st.binary(max_size=16)) + data[b:]
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 8))):
        i = draw(st.integers(0, len(out) - 1))
        out[i] = draw(st.integers(0, 255))
    return bytes(out)


HOSTILE_JSON = st.sampled_from([
    "9" * 25, "9" * 400, "-" + "9" * 5000, "1e999", "-1e999", "NaN", "Infinity", "-Infinity", "null", "true", "\"\"",
    "\"a\\u0000b\"", "\"../../etc\"", "[]", "{}", "[[1, 2], [3]]", "{\"a\": {\"b\": 1}}", "1e308", "-1e308", "0", "-1",
    "[" * 40 + "1" + "]" * 40, "[" * 5000 + "]" * 5000, "{\"a\":" * 3000 + "1" + "}" * 3000, "5e-324", "1.7976931348623157e308",
])
HOSTILE_TOML = st.sampled_from([
    "9" * 25, "9" * 5000, "1e999", "nan", "inf", "-inf", "true", "\"\"", "\"a\\u0000b\"", "\"/abs/path\"", "\"../x\"",
    "[]", "{}", "[[1.0, 2.0], [3.0]]", "{ a = 1 }", "1979-05-27", "1979-05-27T07:32:00Z", "1e308", "0", "-1", "100000",
    "[" * 40 + "1" + "]" * 40, "[" * 5000 + "]" * 5000, "'''x'''", "0x7fffffffffffffff", "-9223372036854775808",
])


@st.composite
def value_mutation(draw, data: bytes, hostile) -> bytes:
    """One number or value of the file swapped for a hostile literal (huge ints, deep nesting,
    NUL, wrong types, NaN/inf)."""
    text = data.decode()
    numbers = [m.span() for m in NUMBER.finditer(data)]
    value = draw(hostile)
    if numbers and draw(st.booleans()):
        a, b = draw(st.sampled_from(numbers))
        return (text[:a] + value + text[b:]).encode()
    # else replace a whole right-hand side of a line "key = value" / "key": value
    lines = text.split("\n")
    candidates = [i for i, line in enumerate(lines) if re.search(r"(=|\":)\s*\S", line)]
    if not candidates:
        return data
    i = draw(st.sampled_from(candidates))
    lines[i] = re.sub(r"((?:=|\":)\s*).*?(,?)$", lambda m: m.group(1) + value + m.group(2), lines[i], count=1)
    return "\n".join(lines).encode()


def _write(tmp_path: Path, name: str, suffix: str, data: bytes) -> Path:
    path = tmp_path / f"fuzz-{name}{suffix}"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("name", list(LOADERS))
@FUZZ
@given(data=st.data())
def test_byte_mutations_give_one_input_error_line_or_load(valid, tmp_path, name, data):
    raw, suffix = valid[name]
    load_or_input_error(name, _write(tmp_path, name, suffix, data.draw(byte_mutation(raw))))


@pytest.mark.parametrize("name", list(LOADERS))
@FUZZ
@given(data=st.data())
def test_value_mutations_give_one_input_error_line_or_load(valid, tmp_path, name, data):
    raw, suffix = valid[name]
    hostile = HOSTILE_JSON if name in JSON_LOADERS else HOSTILE_TOML
    load_or_input_error(name, _write(tmp_path, name, suffix, data.draw(value_mutation(raw, hostile))))


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(alphabet=st.characters(codec="utf-8"), max_size=8),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=4), children, max_size=3),
    max_leaves=8,
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:3]):
            yield from _paths(v, (*prefix, i))


@pytest.mark.parametrize("name", JSON_LOADERS)
@FUZZ
@given(data=st.data())
def test_json_fields_of_any_type_give_one_input_error_line_or_load(valid, tmp_path, name, data):
    """A field anywhere in the JSON tree replaced by any JSON value (or deleted)."""
    raw, suffix = valid[name]
    tree = json.loads(raw)
    paths = [p for p in _paths(tree) if p]
    path = data.draw(st.sampled_from(paths))
    parent = tree
    for key in path[:-1]:
        parent = parent[key]
    if data.draw(st.booleans()) and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = data.draw(JSON_VALUES)
    load_or_input_error(name, _write(tmp_path, name, suffix, json.dumps(tree).encode()))


# -- the guarded reader itself -------------------------------------------------------------------
def test_the_reader_refuses_what_would_escape_as_another_exception(tmp_path):
    src = "file 'x'"
    deep = "[" * (MAX_NESTING_DEPTH + 1) + "]" * (MAX_NESTING_DEPTH + 1)
    for text, says in [(deep, "nested deeper than 32"), ("[" * 100000 + "]" * 100000, "nested deeper"),
                       ("1" * 5000, "64-bit"), ("[" + "9" * 300 + "]", "64-bit"), ('{"a\\u0000": 1}', "NUL"),
                       ('["a\\u0000b"]', "NUL"), ("{", "not valid JSON")]:
        with pytest.raises(InputError, match=says):
            parse_json_limited(text, src)
    assert parse_json_limited("[" * MAX_NESTING_DEPTH + "]" * MAX_NESTING_DEPTH, src) is not None
    for text, says in [("a = " + deep, "nested deeper than 32"), ("a = " + "[" * 100000 + "]" * 100000, "nested deeper"),
                       ("a = " + "1" * 5000, "not valid TOML"), ("a = 9223372036854775808", "64-bit"),
                       ('a = "x\\u0000"', "NUL")]:
        with pytest.raises(InputError, match=says):
            parse_toml_limited(text, src)
    assert parse_toml_limited("a = 9223372036854775807", src) == {"a": 2**63 - 1}
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 100 + b"\n")
    with pytest.raises(InputError, match="larger than the limit of 50 bytes"):
        read_text_limited(big, src, max_bytes=50)
    with pytest.raises(InputError, match="not a regular file"):
        read_text_limited(tmp_path, src)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)                         # opening it would block until a writer came
    with pytest.raises(InputError, match="not a regular file"):
        read_text_limited(fifo, src)
    (tmp_path / "latin1").write_bytes("caf\xe9".encode("latin-1"))
    with pytest.raises(InputError, match="not UTF-8 text .byte 3"):
        read_text_limited(tmp_path / "latin1", src)


def test_a_huge_file_is_refused_before_it_is_parsed(tmp_path):
    """A scenario padded to 2 MiB (the limit is 1 MiB) and a trajectory over 64 MiB: one line each."""
    sc = tmp_path / "padded.toml"
    sc.write_text('preset = "paper"\n' + ("#" * 1000 + "\n") * 2100)
    with pytest.raises(InputError, match=r"padded.toml'.*larger than the limit of 1048576 bytes"):
        load_scenario(sc)
    tr = tmp_path / "huge.json"
    with open(tr, "wb") as fh:              # sparse: no disk is used for the 65 MiB of zeros
        fh.truncate(65 * 2**20)
    with pytest.raises(InputError, match=r"huge.json'.*larger than the limit of 67108864 bytes"):
        Trajectory.load(tr)


# -- scenario limits and names ---------------------------------------------------------------------
def _scenario_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text('preset = "paper"\n' + body)
    return path


@pytest.mark.parametrize("body, says", [
    ("[mission]\nslots = 100000\n", f"'mission.slots' = 100000: must lie in \\[3, {MAX_SLOTS}\\]"),
    ("[mission]\nslots = 99999999999999999999\n", "64-bit range"),
    ("[mission]\nhorizon_s = 1e6\n", r"'mission.horizon_s' = 1000000.0: must lie in \(0, 3600\] s"),
    ("[nodes]\nuser_m = [1e308, 0.0]\n", r"'nodes.user_m' .* must lie within 100000 m"),
    ("[mission]\nstart_m = [0.0, -2e5]\n", r"'mission.start_m' .* must lie within 100000 m"),
    ("[uav]\nv_max_mps = 1000.0\n", r"'uav.v_max_mps' = 1000.0: must lie in \(0, 340\]"),
    ("[uav]\naltitude_m = 1e5\n", r"'uav.altitude_m' = 100000.0: must lie in \(0, 10000\]"),
    ("[channel]\nnoise_dBm = 1e5\n", r"'channel.noise_dBm' = 100000.0: must lie in \[-300, 300\]"),
    ("[uav]\nmass_kg = 1e300\n", r"'uav.mass_kg' = 1e\+300: must lie in \[-1e\+12, 1e\+12\]"),
    ("[home]\nlon_deg = 200.0\n", r"'home.lon_deg' = 200.0: must lie in \[-180, 180\]"),
    ("[home]\nalt_m = 1e9\n", r"'home.alt_m' = 1000000000.0: must lie in \[-10000, 10000\]"),
    ('name = "../x"\n', r"'name' = '../x': must be a file name, not a path"),
    ('name = "/abs/run"\n', r"'name' = '/abs/run': must be a file name, not a path"),
    ('name = "a\\u0000b"\n', "NUL"),
    ('name = ""\n', "'name' = '': must be a non-empty string"),
    ('name = ".."\n', "must be a file name, not a path"),
    ('name = "' + "x" * 65 + '"\n', "must have at most 64 characters"),
    ("preset = [1]\n", "'preset' = \\[1\\]: must be one of"),
])
def test_scenario_limits_and_names_are_refused_at_load_with_the_rule(tmp_path, body, says):
    path = _scenario_file(tmp_path, body) if not body.startswith("preset") else tmp_path / "p.toml"
    if body.startswith("preset"):
        path.write_text(body)
    with pytest.raises(InputError, match=says) as err:
        load_scenario(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_the_limits_still_admit_their_edges(tmp_path):
    s = load_scenario(_scenario_file(tmp_path, f'name = "edge case 1"\n[mission]\nslots = {MAX_SLOTS}\nhorizon_s = 3600.0\n'))
    assert s.slots == MAX_SLOTS and s.name == "edge case 1"
    assert load_scenario(_scenario_file(tmp_path, "[home]\nlon_deg = 179.9999\n")).home.lon_deg == 179.9999


# -- trajectories ----------------------------------------------------------------------------------
def test_a_trajectory_whose_positions_contradict_its_velocities_is_refused(tmp_path):
    plan = circle_plan(paper_scenario(40))
    path = tmp_path / "plan.json"
    plan.save(path)
    data = json.loads(path.read_text())
    data["x"][7] += 5.0                     # one position 5 m off what its velocity says
    path.write_text(json.dumps(data))
    with pytest.raises(InputError) as err:
        Trajectory.load(path)
    msg = str(err.value)
    assert "kinematics inconsistent" in msg and f"tolerance {KINEMATICS_TOLERANCE:g}" in msg
    assert "between slots 8 and 9" in msg or "between slots 7 and 8" in msg
    residual = float(re.search(r"= ([0-9.e+-]+) m", msg).group(1))
    assert residual == pytest.approx(5.0, rel=1e-6)
    # a position off by less than the tolerance still loads
    data["x"][7] += 0.5 * KINEMATICS_TOLERANCE - 5.0
    path.write_text(json.dumps(data))
    assert kinematics_residual_m(Trajectory.load(path)) < KINEMATICS_TOLERANCE


def test_a_point_at_1e308_is_refused_not_made_a_one_waypoint_mission(tmp_path):
    plan = circle_plan(paper_scenario(40))
    path = tmp_path / "plan.json"
    plan.save(path)
    data = json.loads(path.read_text())
    data["x"][0] = 1e308
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"field 'x' = 1e\+308 at slot 1: positions must lie within 100000 m"):
        Trajectory.load(path)


def test_every_planner_writes_trajectories_that_load(tmp_path, paper_algorithm1):
    """Plans of every kind, saved and loaded: the kinematics check must never refuse a real plan
    (their residuals are ~1e-11; 110 plans of every algorithm measured, KINEMATICS_TOLERANCE).
    Algorithm 1 on the paper preset (the session's shared plan; algorithm2 and non_robust are
    the same SCA steps with other disks), and the baselines on the paper geometry in 40 slots
    (out_and_back needs T >= 83 s there)."""
    from uavrelay.pipeline import ALGORITHMS

    sc = load_scenario("paper").with_changes(slots=40)
    plans = {"algorithm1": paper_algorithm1[0],
             **{name: ALGORITHMS[name](sc) for name in ("zeng_ee", "circular", "out_and_back")}}
    for name, plan in plans.items():
        plan.save(tmp_path / f"{name}.json")
        back = Trajectory.load(tmp_path / f"{name}.json")
        assert kinematics_residual_m(back) < 1e-6 * KINEMATICS_TOLERANCE, name


# -- mission files -----------------------------------------------------------------------------------
def test_mission_files_refuse_positions_and_counts_mavlink_cannot_carry(valid, tmp_path):
    plan = json.loads(valid["plan"][0])
    for home, says in [([1e300, 8.5, 488.0], r"'mission.plannedHomePosition.lat_deg' = 1e\+300: must lie in \[-90, 90\]"),
                       ([47.0, 200.0, 488.0], r"'mission.plannedHomePosition.lon_deg' = 200.0: must lie in \[-180, 180\]")]:
        bad = {**plan, "mission": {**plan["mission"], "firmwareType": 12, "plannedHomePosition": home}}   # PX4: no home item
        path = tmp_path / "bad.plan"
        path.write_text(json.dumps(bad))
        with pytest.raises(InputError, match=says):
            read_mission(path)
    item = dict(plan["mission"]["items"][-2])
    item["params"] = [*item["params"][:5], 200.0, item["params"][6]]
    bad = {**plan, "mission": {**plan["mission"], "items": [item]}}
    path.write_text(json.dumps(bad))
    with pytest.raises(InputError, match=r"longitude 200.0 deg outside \[-180, 180\]"):
        read_mission(path)
    # more items than MISSION_COUNT (a uint16) can announce
    lines = ["QGC WPL 110", "0\t1\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488\t1"]
    lines += [f"{i}\t0\t3\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t100\t1" for i in range(1, MISSION_ITEMS_MAX + 1)]
    path = tmp_path / "long.waypoints"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=f"long.waypoints': {MISSION_ITEMS_MAX + 1} item lines, a mission at most {MISSION_ITEMS_MAX}"):
        read_mission(path)                  # refused before 65536 lines are parsed
    from mavlink_bridge.mission_items import Mission, waypoint_item

    wp = waypoint_item(47.0, 8.5, 100.0)
    assert len(Mission((wp,) * MISSION_ITEMS_MAX, "px4").items) == MISSION_ITEMS_MAX     # the edge itself is a mission
    with pytest.raises(InputError, match=f"{MISSION_ITEMS_MAX + 1} items, at most {MISSION_ITEMS_MAX}"):
        Mission((wp,) * (MISSION_ITEMS_MAX + 1), "px4")


# -- parameter and sweep files -----------------------------------------------------------------------
def test_parameter_files_refuse_nul_names_and_non_finite_values(tmp_path):
    path = tmp_path / "m.param"
    for text, says in [("WP\x00RADIUS,25\n", "printable ASCII"), ("WP_RADIUS,inf\n", "not finite"),
                       ("WP_RADIUS," + "9" * 400 + "\n", "not finite"), ("A_NAME_OF_17_CHAR,1\n", "1 to 16"),
                       (b"\xff\xfe".decode("latin-1") + "X,1\n", None)]:
        path.write_text(text, encoding="utf-8" if says else "latin-1")
        with pytest.raises(InputError, match=says or "not UTF-8"):
            read_params_file(path)


def test_sweep_files_refuse_too_many_cases_and_path_names(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP_TOML.replace("n = 2", "n = 100000"))
    with pytest.raises(InputError, match=f"= 200000 cases, at most {MAX_SWEEP_CASES}"):
        load_sweep(path)
    path.write_text(SWEEP_TOML.replace('name = "fuzz"', 'name = "../../x"'))
    with pytest.raises(InputError, match="sweep key 'name' = '../../x': must be a file name"):
        load_sweep(path)


# -- recordings --------------------------------------------------------------------------------------
def test_a_truncated_recording_is_refused_by_the_reader_and_the_viewer(tmp_path):
    from mavlink_bridge.recording import read_recording, resolve_recording, write_recording

    sc = paper_scenario(40)
    rrd = write_recording(tmp_path / "recording.rrd", sc, {"algorithm1": circle_plan(sc)})
    assert read_recording(rrd).entities and resolve_recording(tmp_path) == rrd
    data = rrd.read_bytes()
    for keep in (len(data) - 1, len(data) // 2, 64):
        cut = tmp_path / "cut" / "recording.rrd"
        cut.parent.mkdir(exist_ok=True)
        cut.write_bytes(data[:keep])
        for check in (read_recording, resolve_recording):
            with pytest.raises(InputError, match="truncated|not a readable .rrd"):
                check(cut)
        with pytest.raises(InputError, match="truncated|not a readable .rrd"):
            resolve_recording(cut.parent)


# -- the antimeridian ----------------------------------------------------------------------------------
def test_a_flight_across_the_antimeridian_tracks_as_well_as_anywhere_else():
    """A home at longitude 179.9999 deg (the racetrack crosses 180 deg 7.5 m east of it) flew
    62.6 m RMS off its plan, and -179.9999 deg 155.7 m, while the same flight at 8.5 deg flew
    0.85 m: the guidance's longitude difference jumped by 360 deg. Now the three are the same
    flight to well under a centimetre (the tangent planes at the three homes differ only by the
    longitude, and the latitude is the same). 12 s of flight, about 2 s of wall time."""
    from flight_sim.fly import fly
    from racetracks import racetrack_trajectory

    base = load_scenario("paper")
    results = {}
    for lon in (8.545594, 179.9999, -179.9999):
        s = base.with_changes(home=Home(base.home.lat_deg, lon, base.home.alt_m))
        results[lon] = fly(racetrack_trajectory(s), mode="tracking", max_seconds=12.0)
    ref = results[8.545594]
    assert ref.status == "ok" and ref.track_error_rms_m < 2.0
    for lon in (179.9999, -179.9999):
        r = results[lon]
        assert r.status == "ok"
        assert r.track_error_rms_m == pytest.approx(ref.track_error_rms_m, abs=0.01)
        assert r.track_error_max_m == pytest.approx(ref.track_error_max_m, abs=0.01)
        lons = r.log.lon_deg
        assert lons.min() < -179.99 and lons.max() > 179.99           # it did cross the antimeridian
        assert np.abs(r.log.east_m - ref.log.east_m).max() < 0.01     # the log's positions are the same too
