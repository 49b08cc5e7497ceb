"""The mission protocol over real loopback UDP: clean, through a lossy proxy, cut mid-way,
against a peer that asks out of order, and every MISSION_ACK error as a message."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from planner.scenario import Home
from mavlink_bridge.link import mavlink2, open_link, recv_until
from mavlink_bridge.mission_items import Flavour, MissionItem, build_mission, change_speed_item, waypoint_item
from mavlink_bridge.mission_protocol import (
    MissionTransferError, TransferSettings, describe_mission_result, download_items, download_mission, item_to_message,
    upload_mission,
)
from lossy_proxy import LossyUdpProxy
from mavlink_bridge.vehicle import SimulatedVehicle

HOME = Home(47.397742, 8.545594, 488.0)


def mission(n: int, lat0: float = 47.39, alt_m: float = 100.0):
    items = []
    for k in range(n):
        items.append(change_speed_item(16.0 + k % 5) if k % 7 == 3 else
                     waypoint_item(lat0 + 1e-5 * k, 8.54 + 2e-5 * k, alt_m + 0.5 * (k % 3), acceptance_radius_m=25.0))
    return build_mission(items, Flavour.ARDUPILOT, HOME, 16.0, user_jump_targets=True)


def same(a, b) -> bool:
    return len(a) == len(b) and all(x.same_on_wire(y) for x, y in zip(a, b))


@pytest.fixture
def vehicle():
    # The vehicle gives up a transfer after retries x timeout_s of silence from the ground station:
    # 6 x 0.1 s was shorter than a loaded CI machine's scheduling stalls (a 100-item upload through
    # the lossy proxy was once abandoned by the vehicle mid-way); 8 x 0.2 s still lets the tests
    # below see it give up well within their 3 s and 5 s deadlines.
    v = SimulatedVehicle("udpin:127.0.0.1:0", home=HOME, mission=mission(5, lat0=47.0),
                         mission_settings=TransferSettings(timeout_s=0.2, retries=8)).start()
    yield v
    v.stop()


def test_clean_upload_download_with_progress(vehicle):
    m = mission(300)
    seen: list[tuple[int, int]] = []
    gcs = open_link(f"udpout:127.0.0.1:{vehicle.port}")
    try:
        report = upload_mission(gcs, m, progress=lambda done, total: seen.append((done, total)))
        assert report.items == 301 and same(vehicle.server.items, m.items)
        assert seen[-1] == (301, 301) and [d for d, _ in seen] == sorted(d for d, _ in seen)
        back = download_mission(gcs)
        assert back.items == m.items and back.planned_home == HOME   # exact: float32-representable values
    finally:
        gcs.close()
    # a URL works as well as an open link
    assert same(download_items(f"udpout:127.0.0.1:{vehicle.port}"), m.items)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_upload_survives_drops_duplicates_and_reordering(vehicle, seed):
    m = mission(100)
    with LossyUdpProxy(vehicle.port, drop=0.2, duplicate=0.1, reorder=0.1, seed=seed, max_impaired=2000, lifetime_s=60) as proxy:
        gcs = open_link(f"udpout:127.0.0.1:{proxy.port}")
        try:
            report = upload_mission(gcs, m)
            assert same(vehicle.server.items, m.items)
            assert report.resent > 0 and proxy.stats.dropped > 0 and proxy.stats.duplicated > 0 and proxy.stats.reordered > 0
            assert download_mission(gcs).items == m.items
        finally:
            gcs.close()


@pytest.mark.parametrize("seed", [11, 12, 13, 14])
def test_bad_link_completes_exactly_or_fails_clearly_never_partial(vehicle, seed):
    old = tuple(vehicle.server.items)
    m = mission(80)
    settings = TransferSettings(timeout_s=0.03, min_timeout_s=0.001, retries=3)
    with LossyUdpProxy(vehicle.port, drop=0.45, duplicate=0.1, reorder=0.1, seed=seed, lifetime_s=30) as proxy:
        gcs = open_link(f"udpout:127.0.0.1:{proxy.port}")
        try:
            upload_mission(gcs, m, settings=settings)
            ok = True
        except MissionTransferError as exc:
            ok = False
            assert "mission upload to system 1 component 1" in str(exc) and ("no MISSION" in str(exc) or "rejected" in str(exc))
            assert exc.items_total == 81
        finally:
            gcs.close()
    deadline = time.monotonic() + 3.0
    while vehicle.server.receiving and time.monotonic() < deadline:   # let the vehicle give up, too
        time.sleep(0.02)
    held = tuple(vehicle.server.items)
    assert same(held, m.items) if ok else (same(held, old) or same(held, m.items))


def test_link_cut_mid_upload_keeps_the_old_mission(vehicle):
    old = tuple(vehicle.server.items)
    with LossyUdpProxy(vehicle.port, blackout_after=40, lifetime_s=30) as proxy:
        gcs = open_link(f"udpout:127.0.0.1:{proxy.port}")
        try:
            with pytest.raises(MissionTransferError, match=r"no MISSION_REQUEST after item \d+ \(of 201\)") as info:
                upload_mission(gcs, mission(200), settings=TransferSettings(timeout_s=0.05, retries=3))
            assert 30 <= info.value.items_done < 201
        finally:
            gcs.close()
    deadline = time.monotonic() + 5.0
    while vehicle.server.receiving and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not vehicle.server.receiving and vehicle.server.uploads_failed == 1
    assert same(vehicle.server.items, old)


def test_out_of_order_and_repeated_requests_are_answered():
    """A hand-driven vehicle asks 0, 2, 1, 1, 3, 0, 4 and then accepts; every answer must be
    the item asked for, and the ACK only counts after the last item was asked for."""
    fake = open_link("udpin:127.0.0.1:0", source_system=1, source_component=1)
    port = fake.port.getsockname()[1]
    m = mission(5)
    got: dict[int, list] = {}
    order = [0, 2, 1, 1, 3, 0, 4, 5]

    def vehicle_side():
        msg = recv_until(fake, time.monotonic() + 5, lambda x: x.get_type() == "MISSION_COUNT")
        assert msg is not None and msg.count == 6
        fake.mav.mission_ack_send(255, 190, mavlink2.MAV_MISSION_ACCEPTED)       # an early, stale ack: ignored
        for seq in order:
            fake.mav.mission_request_int_send(255, 190, seq)
            item = recv_until(fake, time.monotonic() + 5, lambda x: x.get_type() == "MISSION_ITEM_INT")
            got.setdefault(seq, []).append(item)
        fake.mav.mission_ack_send(255, 190, mavlink2.MAV_MISSION_ACCEPTED)

    t = threading.Thread(target=vehicle_side, daemon=True)
    t.start()
    try:
        gcs = open_link(f"udpout:127.0.0.1:{port}")
        try:
            report = upload_mission(gcs, m, settings=TransferSettings(timeout_s=1.0))
        finally:
            gcs.close()
    finally:
        t.join(5)
        fake.close()
    assert report.repeated_requests == 2
    for seq, answers in got.items():
        for a in answers:
            assert a.seq == seq and a.x == m.items[seq].latitude_e7 and a.command == m.items[seq].command


def test_mission_ack_errors_become_clear_messages():
    with SimulatedVehicle("udpin:127.0.0.1:0", home=HOME) as v:
        v.server.max_items = 10
        gcs = open_link(f"udpout:127.0.0.1:{v.port}")
        try:
            with pytest.raises(MissionTransferError, match=r"MAV_MISSION_NO_SPACE \(4\): the mission does not fit") as info:
                upload_mission(gcs, mission(20))
            assert info.value.result == 4
            local = MissionItem(command=16, frame=mavlink2.MAV_FRAME_LOCAL_NED, latitude_e7=10, longitude_e7=10, altitude_m=5.0)
            with pytest.raises(MissionTransferError, match=r"rejected after 3 of 3 items: MAV_MISSION_UNSUPPORTED_FRAME"):
                upload_mission(gcs, [waypoint_item(47.0, 8.0, 50.0), waypoint_item(47.0, 8.1, 50.0), local])
            assert v.server.items == ()
        finally:
            gcs.close()
    for code in range(16):
        text = describe_mission_result(code)
        assert text.startswith("MAV_MISSION_") and f"({code})" in text
    assert "signing" in describe_mission_result(14)


def test_nobody_there_fails_fast_with_a_hint():
    silent = open_link("udpin:127.0.0.1:0", source_system=1, source_component=1)   # a port that never answers
    port = silent.port.getsockname()[1]
    try:
        with pytest.raises(MissionTransferError, match=r"no MISSION_REQUEST for item 0 after MISSION_COUNT\(4\).*signing"):
            upload_mission(f"udpout:127.0.0.1:{port}", mission(3), settings=TransferSettings(timeout_s=0.02, retries=2))
        with pytest.raises(MissionTransferError, match=r"no MISSION_COUNT"):
            download_items(f"udpout:127.0.0.1:{port}", settings=TransferSettings(timeout_s=0.02, retries=2))
    finally:
        silent.close()


def upload_then_download(vehicle_url: str, gcs_url: str, m) -> None:
    """A vehicle on ``vehicle_url`` holds exactly ``m`` after an upload from ``gcs_url``, and a
    download over the same link gives ``m``'s items back."""
    v = SimulatedVehicle(vehicle_url, home=HOME).start()
    try:
        upload_mission(gcs_url, m)
        assert same(v.server.items, m.items)
        assert download_items(gcs_url) == m.items
    finally:
        v.stop()


def test_tcp_link_upload_and_download():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    upload_then_download(f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}", mission(60))


def test_ground_station_listening_like_qgc():
    """SITL style: the vehicle sends to the ground station's port (udpout), the uploader
    listens there (udpin) and first waits to hear the vehicle."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    upload_then_download(f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}", mission(40))


def test_item_to_message_rounds_nothing_away():
    it = waypoint_item(47.39774199, -8.54559399, 123.25, acceptance_radius_m=7.5)
    msg = item_to_message(it, 3, 1, 1)
    assert (msg.x, msg.y, msg.seq, msg.frame, msg.z, msg.param2) == (473977420, -85455940, 3, 6, 123.25, 7.5)
    assert msg.current == 0 and item_to_message(it, 0, 1, 1).current == 1
