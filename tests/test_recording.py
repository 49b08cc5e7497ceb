"""The Rerun recording: written with rerun-sdk, read back with rerun.chunk.RrdReader.

Inputs are synthetic and exact (tests/synthetic_run.py): a circle flown with exact kinematics and
a flight log with every contract column, so every value read back has a known expected value.
Positions come back as float32, so they are compared with a float32 tolerance (rel 1e-6).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from mavlink_bridge.recording import (
    ITERATION,
    SIM_TIME,
    RecordingError,
    body_attitude_enu,
    quaternions_xyzw,
    read_column,
    read_recording,
    resolve_recording,
    write_recording,
    write_run_recording,
)
from mavlink_bridge.viewer import ViewerPorts, start_viewer, viewer_command, viewer_ports, web_viewer_url
from planner.evaluate import slot_rates
from mavlink_bridge.run_directory import RunDirectory
from mavlink_bridge.run_summary import SummaryError
from synthetic_run import circle_plan, flight_log, paper_scenario, summary_dict, typed_summary

N = 60


@pytest.fixture(scope="module")
def run():
    sc = paper_scenario(N)
    plans = {"algorithm1": circle_plan(sc), "circular": circle_plan(sc, center_m=(300.0, 100.0), radius_m=200.0, algorithm="circular")}
    log = flight_log(sc, duration_s=20.0)
    return sc, plans, log, typed_summary(summary_dict(plans))


@pytest.fixture(scope="module")
def rrd(run, tmp_path_factory):
    sc, plans, log, summary = run
    return write_recording(tmp_path_factory.mktemp("rec") / "recording.rrd", sc, plans, flights={"flight": log}, summary=summary)


def test_entities_and_row_counts(run, rrd):
    sc, plans, log, _ = run
    c = read_recording(rrd)
    e = c.entities
    assert c.application_id == "uavrelay"
    # The static scene.
    for path in ("/world", "/world/nodes/bs", "/world/nodes/user", "/world/adversaries/0", "/world/adversaries/1",
                 "/world/plans/algorithm1", "/world/plans/circular", "/world/flights/flight/path", "/summary"):
        assert path in e and e[path].static, path
    # Time series: one row per slot for the plans, one per logged step for the flight.
    for name in plans:
        for path in (f"/speed/plans/{name}", f"/power/plans/{name}/model", f"/power/plans/{name}/floored",
                     f"/rates/{name}/user", f"/rates/{name}/adversary", f"/rates/{name}/secrecy", f"/buffer/{name}",
                     f"/bank/plans/{name}", f"/transmit_power/{name}/uav"):
            assert e[path].rows == N and e[path].timelines == (SIM_TIME,), path
        assert e[f"/optimiser/{name}/ee"].rows == len(plans[name].history)
        assert e[f"/optimiser/{name}/lower_bound"].timelines == (ITERATION,)
    m = log.num_rows
    for sub in ("model", "model_floored", "model_identified", "thrust", "drag", "shaft", "electrical", "brake"):
        assert e[f"/power/flights/flight/{sub}"].rows == m, sub
    for path in ("/speed/flights/flight/airspeed", "/tracking/flight/track_error", "/bank/flights/flight", "/world/flights/flight/uav"):
        assert e[path].rows == m, path
    assert e["/world/plans/algorithm1/uav"].rows == N  # the primary plan's pose
    assert "/world/plans/circular/uav" not in e
    assert "Transform3D:quaternion" in e["/world/flights/flight/uav"].components


def test_positions_read_back_as_float32(run, rrd):
    sc, plans, log, _ = run
    _, strip = read_column(rrd, "/world/plans/algorithm1", "LineStrips3D:strips")
    assert strip.dtype == np.float32 and strip.shape == (N + 1, 3)  # closed loop: first point repeated
    q = plans["algorithm1"].q_m
    np.testing.assert_allclose(strip[:N, :2], q, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(strip[N], strip[0])
    assert np.all(strip[:, 2] == np.float32(sc.altitude_m))
    _, bs = read_column(rrd, "/world/nodes/bs", "Points3D:positions")
    np.testing.assert_array_equal(bs, np.array([[*sc.bs_m, 0.0]], dtype=np.float32))
    _, ring = read_column(rrd, "/world/adversaries/0", "LineStrips3D:strips")
    d = sc.adversaries[0]
    np.testing.assert_allclose(np.hypot(ring[:, 0] - d.center_m[0], ring[:, 1] - d.center_m[1]), d.radius_m, rtol=1e-5)
    assert np.all(ring[:, 2] == 0.0)  # at ground level
    t, xyz = read_column(rrd, "/world/flights/flight/uav", "Transform3D:translation", SIM_TIME)
    np.testing.assert_allclose(t, log["t_s"].to_numpy(), atol=1e-9)
    np.testing.assert_allclose(xyz[:, 0], log["east_m"].to_numpy(), rtol=1e-6, atol=1e-4)


def test_time_series_values(run, rrd):
    sc, plans, _, _ = run
    traj = plans["algorithm1"]
    t, speed = read_column(rrd, "/speed/plans/algorithm1", "Scalars:scalars", SIM_TIME)
    np.testing.assert_allclose(t, traj.t_s, atol=1e-9)
    np.testing.assert_allclose(speed, np.hypot(traj.v_mps[:, 0], traj.v_mps[:, 1]), rtol=1e-12)
    rates = slot_rates(sc, traj.q_m, traj.p_b_W, traj.p_u_W)
    _, secrecy = read_column(rrd, "/rates/algorithm1/secrecy", "Scalars:scalars", SIM_TIME)
    np.testing.assert_allclose(secrecy, sc.bandwidth_Hz * rates.secrecy, rtol=1e-12)
    assert secrecy.max() > 0  # the synthetic circle has positive worst-case secrecy
    it, ee = read_column(rrd, "/optimiser/algorithm1/ee", "Scalars:scalars", ITERATION)
    np.testing.assert_array_equal(it, [h.iteration for h in traj.history])
    np.testing.assert_allclose(ee, [h.ee_bit_per_J for h in traj.history])


def test_summary_document_and_blueprint(run, rrd):
    _, _, _, summary = run
    _, text = read_column(rrd, "/summary", "TextDocument:text")
    doc = str(text[0])
    assert "| algorithm1 |" in doc and f"{summary.plans['algorithm1'].metrics.ee_bit_per_J / 1e3:.3f}" in doc
    _, media = read_column(rrd, "/summary", "TextDocument:media_type")
    assert str(media[0]) == "text/markdown"
    c = read_recording(rrd)
    assert c.has_blueprint
    kinds = {(k, origin) for k, origin, _ in c.views}
    assert ("3D", "/world") in kinds and ("TextDocument", "/summary") in kinds
    assert {("TimeSeries", o) for o in ("/speed/plans", "/speed/flights", "/power/plans", "/power/flights/flight", "/rates",
                                        "/buffer", "/tracking", "/bank", "/optimiser")} <= kinds
    assert ("2D", "/map") in kinds  # the map view beside the 3D one


def test_map_view_and_labels(run, rrd):
    """The 2D map holds the scene, every plan and the flown path (north drawn up: y = -north);
    labels sit only on static entities, one per node, disk, plan and flight, and no time-series
    pane of the layout shows more than a few series (2 plans and 1 flight here)."""
    sc, plans, log, _ = run
    c = read_recording(rrd)
    e = c.entities
    for path in ("/map/nodes", "/map/adversaries/0", "/map/adversaries/1", "/map/plans/algorithm1", "/map/plans/circular",
                 "/map/flights/flight"):
        assert path in e and e[path].static, path
    _, strip = read_column(rrd, "/map/plans/algorithm1", "LineStrips2D:strips")
    np.testing.assert_allclose(strip[:N, 0], plans["algorithm1"].q_m[:, 0], rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(strip[:N, 1], -plans["algorithm1"].q_m[:, 1], rtol=1e-6, atol=1e-4)
    _, path2d = read_column(rrd, "/map/flights/flight", "LineStrips2D:strips")
    assert len(path2d) == log.num_rows
    labels = {}
    for path, info in e.items():
        for comp in info.components:
            if comp.endswith(":labels"):
                assert info.static, f"{path}: labels on a time series ({comp})"
                labels[path] = len(read_column(rrd, path, comp)[1])
    nodes = 1 + (sc.bs_m is not None)
    # 3D and 2D: nodes, disks, plans, flights once each, no more
    assert sum(labels.values()) == 2 * (nodes + len(sc.adversaries) + len(plans) + 1), labels
    series = {o: sum(1 for k, v in e.items() if (k == o or k.startswith(o + "/")) and "Scalars:scalars" in v.components)
              for kind, o, _ in c.views if kind == "TimeSeries"}
    assert max(series.values()) <= 8 and min(series.values()) >= 1, series


def test_attitude_convention():
    """Body x forward, y left, z up; yaw clockwise from north, roll right wing down."""
    r = body_attitude_enu(np.array([0.0, 0.0, 0.3]), np.array([0.0, 0.2, 0.0]), np.array([0.0, np.pi / 2, 0.0]))
    np.testing.assert_allclose(r[0] @ [1, 0, 0], [0, 1, 0], atol=1e-12)            # yaw 0: nose north
    np.testing.assert_allclose(r[1] @ [1, 0, 0], [np.cos(0.2), 0, np.sin(0.2)], atol=1e-12)  # yaw 90 deg east, nose up
    left_wing = r[2] @ [0, 1, 0]
    assert left_wing[2] == pytest.approx(np.sin(0.3))                              # right wing down: left wing up


def test_quaternions_match_scipy():
    """Shepperd's method against scipy's Rotation on random rotations and the half turns (q ~ -q)."""
    from scipy.spatial.transform import Rotation

    rots = np.concatenate([Rotation.random(500, random_state=7).as_matrix(),
                           np.array([np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1]), np.eye(3)])])
    q = quaternions_xyzw(rots)
    ref = Rotation.from_matrix(rots).as_quat()
    sign = np.sign(np.sum(q * ref, axis=1))
    np.testing.assert_allclose(q, ref * sign[:, None], atol=1e-12)


def test_run_directory_and_parquet(run, tmp_path):
    sc, plans, log, summary = run
    for name, traj in plans.items():
        traj.save(tmp_path / "plans" / f"{name}.json")
    pq.write_table(log, tmp_path / "flight.parquet")
    (tmp_path / "flights").mkdir()
    pq.write_table(log.slice(0, 100), tmp_path / "flights" / "circular-paper_uav-tracking.parquet")
    (tmp_path / "summary.json").write_text(summary.to_json_text())
    contents = RunDirectory(tmp_path).load()
    loaded, flights = contents.plans, contents.flights
    assert list(loaded) == ["algorithm1", "circular"] and set(flights) == {"flight", "circular-paper_uav-tracking"}
    path = write_run_recording(tmp_path)
    assert path == tmp_path / "recording.rrd" and resolve_recording(tmp_path) == path
    e = read_recording(path).entities
    assert e["/power/flights/circular-paper_uav-tracking/thrust"].rows == 100
    # its summary entry (matched by plan-aircraft-mode) supplies the identified c1, c2
    assert "/power/flights/circular-paper_uav-tracking/model_identified" in e
    assert not list(tmp_path.glob(".recording.rrd.*"))  # the temporary file was renamed away
    (tmp_path / "summary.json").write_text("{")
    with pytest.raises(SummaryError, match=r"summary.json': line 1 column 2: not valid JSON"):
        RunDirectory(tmp_path).load()


def test_errors_name_what_is_wrong(run, tmp_path):
    sc, plans, log, _ = run
    with pytest.raises(RecordingError, match="east_m"):
        write_recording(tmp_path / "r.rrd", sc, plans, flights={"flight": log.drop(["east_m"])})
    assert not (tmp_path / "r.rrd").exists() and not list(tmp_path.glob(".r.rrd.*"))
    with pytest.raises(RecordingError, match="no recording.rrd"):
        resolve_recording(tmp_path)
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(RecordingError, match="not a Rerun recording"):
        resolve_recording(tmp_path / "x.txt")
    with pytest.raises(RecordingError, match="no such"):
        resolve_recording(tmp_path / "missing")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp{,6}) of sockets listening on ``port``."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            addr, p = fields[1].split(":")
            if int(p, 16) == port and fields[3] == "0A":  # 0A = LISTEN
                out.add(addr)
    return out


def test_describe_for_the_terminal(rrd):
    text = read_recording(rrd).describe()
    assert "plans:   algorithm1, circular" in text and "flights: flight" in text
    assert "on 'sim_time'" in text and "on 'iteration'" in text and "3D" in text


def test_the_viewer_can_load_it(rrd):
    """The bundled viewer's own loader checks every archetype of the file (``rerun rrd verify``)."""
    from mavlink_bridge.viewer import rerun_executable

    res = subprocess.run([str(rerun_executable()), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "verified without error" in (res.stdout + res.stderr), res.stdout + res.stderr


def test_native_viewer_needs_a_display(rrd, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        with pytest.raises(RecordingError, match="use --web"):
            start_viewer(rrd)


def test_viewer_command_binds_loopback_and_the_url_names_the_proxy(rrd):
    ports = viewer_ports(9999, web=True)
    assert ports == ViewerPorts(web=9999, grpc=10000)
    cmd = viewer_command(rrd, web=True, ports=ports)
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1" and "--serve-web" in cmd  # --web-viewer would open a browser itself
    assert cmd[cmd.index("--web-viewer-port") + 1] == "9999" and cmd[cmd.index("--port") + 1] == "10000"
    assert "--bind" not in viewer_command(rrd)
    # the page alone is an empty viewer: the recording comes from the ?url= of the proxy
    assert web_viewer_url(ports) == "http://127.0.0.1:9999/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A10000%2Fproxy"
    assert viewer_ports(None, web=True) == ViewerPorts(9090, 9876) and viewer_ports(7000, web=False).grpc == 7000
    for bad in (0, 65535, 70000):
        with pytest.raises(RecordingError, match=r"--port: \d+ is not a TCP port"):
            viewer_ports(bad, web=True)


def _free_pair() -> int:
    """A port P with P and P + 1 free on 127.0.0.1."""
    for _ in range(100):
        p = _free_port()
        if p < 65535 and _bindable(p + 1):
            return p
    raise AssertionError("no two neighbouring free ports found")


def _bindable(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (from /proc/*/stat's parent ids)."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] != "Z":
                parents[int(d.name)] = int(fields[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {c for c, p in parents.items() if p in frontier} - out
        out |= frontier
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].split()[0] != "Z"


def _proxy_stream(port: int, wanted: bytes, timeout_s: float = 20.0) -> bytes:
    """What the viewer's gRPC proxy sends a web viewer: ``ReadMessages`` over gRPC-web (an empty
    request in one 5-byte frame), read until ``wanted`` shows up or ``timeout_s`` [s] passes."""
    req = urllib.request.Request(f"http://127.0.0.1:{port}/rerun.sdk_comms.v1alpha1.MessageProxyService/ReadMessages",
                                 data=b"\x00\x00\x00\x00\x00", method="POST",
                                 headers={"content-type": "application/grpc-web+proto", "x-grpc-web": "1"})
    got = b""
    deadline = time.monotonic() + timeout_s
    with urllib.request.urlopen(req, timeout=2) as r:
        assert r.status == 200 and r.headers["content-type"].startswith("application/grpc-web")
        while wanted not in got and time.monotonic() < deadline:
            try:
                chunk = r.read1(1 << 16)
            except (TimeoutError, socket.timeout):
                continue
            if not chunk:
                break
            got += chunk
    return got


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs /proc to see listening sockets and processes")
@pytest.mark.parametrize("stop_signal", [signal.SIGTERM, signal.SIGINT])
def test_view_web_serves_the_recording_and_stops_cleanly(rrd, stop_signal):
    """``uavrelay view RUN --web --port P``: the printed URL loads the page with ``?url=`` the
    proxy, the proxy streams this recording (its id is in the stream), both ports listen on
    127.0.0.1 only; SIGTERM or SIGINT leaves no process and frees both ports."""
    port = _free_pair()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}  # no browser opened
    proc = subprocess.Popen([sys.executable, "-m", "uavrelay", "view", str(rrd.parent), "--web", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()  # printed once both ports serve
        assert line, f"no URL printed; stderr: {proc.stderr.read() if proc.poll() is not None else ''}"
        url = line.split()[-1]
        assert url == web_viewer_url(ViewerPorts(port, port + 1)), line
        with urllib.request.urlopen(url, timeout=5) as r:
            page = r.read().decode()
        assert r.status == 200 and "re_viewer.js" in page and "URLSearchParams" in page  # the viewer reads ?url=
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/re_viewer.js", timeout=5) as r:
            assert r.status == 200 and len(r.read()) > 1000
        rec_id = read_recording(rrd).recording_id.encode()
        stream = _proxy_stream(port + 1, rec_id)
        assert rec_id in stream and b"uavrelay" in stream, f"{len(stream)} bytes from the proxy, not this recording"
        for p in (port, port + 1):
            assert _listening_addresses(p) == {"0100007F"}, f"port {p} listens on {_listening_addresses(p)}"
        children = _descendants(proc.pid)
        assert children, "the viewer runs as a child of uavrelay"
        proc.send_signal(stop_signal)
        assert proc.wait(timeout=20) == 0, proc.stderr.read()
        deadline = time.monotonic() + 5
        while any(_alive(c) for c in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [c for c in children if _alive(c)], "a process of the viewer survived"
        for p in (port, port + 1):
            assert not _listening_addresses(p) and _bindable(p), f"port {p} is still held"
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


def test_view_bad_port_and_port_in_use(rrd):
    from uavrelay.cli import main

    assert main(["view", str(rrd), "--web", "--port", "65535"]) == 2
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        taken = s.getsockname()[1]
        with pytest.raises(RecordingError, match=f"127.0.0.1:{taken} is in use"):
            start_viewer(rrd, web=True, port=taken)
