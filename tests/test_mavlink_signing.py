"""MAVLink 2 signing: keys from files and the environment; a vehicle with signing on accepts a
signed upload and refuses unsigned and wrongly signed ones (its mission unchanged)."""

from __future__ import annotations

import hashlib
import time

import pytest

from planner.scenario import Home
from mavlink_bridge.link import open_link
from mavlink_bridge.mission_items import Flavour, build_mission, waypoint_item
from mavlink_bridge.mission_protocol import MissionTransferError, TransferSettings, download_items, upload_mission
from mavlink_bridge.signing import (
    SIGNING_KEY_ENV, SigningKeyError, key_fingerprint, key_from_passphrase, load_signing_key, parse_signing_key,
)
from lossy_proxy import LossyUdpProxy
from mavlink_bridge.vehicle import SimulatedVehicle
from uavrelay.cli import main as cli_main

HOME = Home()
KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
FAST = TransferSettings(timeout_s=0.05, retries=3)


def mission(n=20, lat0=47.3):
    return build_mission([waypoint_item(lat0 + 1e-5 * k, 8.5, 60.0) for k in range(n)], Flavour.ARDUPILOT, HOME, 15.0,
                         user_jump_targets=True)


def test_keys_from_file_environment_and_passphrase(tmp_path, monkeypatch):
    (tmp_path / "hex.key").write_text(KEY.hex() + "\n")
    assert load_signing_key(tmp_path / "hex.key") == KEY
    monkeypatch.delenv(SIGNING_KEY_ENV, raising=False)
    assert load_signing_key() is None
    monkeypatch.setenv(SIGNING_KEY_ENV, KEY.hex().upper())
    assert load_signing_key() == KEY
    monkeypatch.setenv(SIGNING_KEY_ENV, "abcd")
    with pytest.raises(SigningKeyError, match=f"environment variable {SIGNING_KEY_ENV}: 4 characters, expected 64 hex"):
        load_signing_key()
    (tmp_path / "bad.key").write_text("not hex at all" + "x" * 50)
    with pytest.raises(SigningKeyError, match="bad.key.*not hexadecimal"):
        load_signing_key(tmp_path / "bad.key")
    with pytest.raises(SigningKeyError, match="not found"):
        load_signing_key(tmp_path / "missing.key")
    assert key_from_passphrase("uavrelay") == hashlib.sha256(b"uavrelay").digest()
    assert len(key_fingerprint(KEY)) == 8 and parse_signing_key(KEY.hex()) == KEY


@pytest.fixture
def signed_vehicle():
    v = SimulatedVehicle("udpin:127.0.0.1:0", home=HOME, mission=mission(3, lat0=47.0), signing_key=KEY).start()
    yield v
    v.stop()


def test_signed_upload_is_accepted(signed_vehicle):
    m = mission()
    url = f"udpout:127.0.0.1:{signed_vehicle.port}"
    upload_mission(url, m, signing_key=KEY)
    assert tuple(signed_vehicle.server.items) == m.items
    assert download_items(url, signing_key=KEY) == m.items


def test_unsigned_upload_is_refused(signed_vehicle):
    old = tuple(signed_vehicle.server.items)
    with pytest.raises(MissionTransferError, match=r"MAV_MISSION_DENIED \(14\).*signing") as info:
        upload_mission(f"udpout:127.0.0.1:{signed_vehicle.port}", mission(), settings=FAST)
    assert info.value.result == 14
    assert tuple(signed_vehicle.server.items) == old and signed_vehicle.refused_frames >= 1


def test_wrong_key_upload_is_refused(signed_vehicle):
    old = tuple(signed_vehicle.server.items)
    gcs = open_link(f"udpout:127.0.0.1:{signed_vehicle.port}", signing_key=OTHER_KEY)
    try:
        with pytest.raises(MissionTransferError, match=r"signature that does not match our key \(fingerprint "):
            upload_mission(gcs, mission(), settings=FAST)
    finally:
        gcs.close()
    assert tuple(signed_vehicle.server.items) == old and signed_vehicle.refused_frames >= 1


@pytest.mark.parametrize("content", [b"0123456789abcdef0123456789abcdef", bytes(range(32)), b"k" * 32 + b"\n"],
                         ids=["32-hex-characters", "32-raw-bytes", "32-characters-and-newline"])
def test_32_character_key_file_is_refused_with_one_line(tmp_path, capsys, content):
    """README: the key is 64 hex characters; 32 characters of text are not taken as a raw key."""
    path = tmp_path / "short.key"
    path.write_bytes(content)
    with pytest.raises(SigningKeyError, match=r"short\.key'?: .*expected 64 hex characters"):
        load_signing_key(path)
    code = cli_main(["serve", "--signing-key", str(path), "--duration", "0.1", "--listen", "udpin:127.0.0.1:0"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "expected 64 hex characters" in err and "Traceback" not in err


def test_forged_frames_with_a_huge_timestamp_do_not_lock_out_the_keyed_ground_station(signed_vehicle):
    """Without the key, frames on the ground station's own stream (same link id, system and
    component) with a timestamp far in the future change nothing: the keyed upload after them
    succeeds."""
    url = f"udpout:127.0.0.1:{signed_vehicle.port}"
    gcs = open_link(url, signing_key=KEY)
    forger = open_link(url, signing_key=OTHER_KEY)
    try:
        huge = 2 ** 48 - 1000
        forger.setup_signing(OTHER_KEY, sign_outgoing=True, initial_timestamp=huge, link_id=gcs.mav.signing.link_id)
        for _ in range(5):
            forger.mav.heartbeat_send(6, 8, 0, 0, 0)
        deadline = time.monotonic() + 2.0
        while signed_vehicle.refused_frames < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert signed_vehicle.refused_frames >= 5
        m = mission()
        upload_mission(gcs, m, settings=FAST)
        assert tuple(signed_vehicle.server.items) == m.items
        assert max(signed_vehicle.conn.mav.signing.stream_timestamps.values()) < huge
        assert signed_vehicle.conn.mav.signing.timestamp < huge
    finally:
        forger.close()
        gcs.close()


def test_replayed_signed_frames_are_dropped_silently(signed_vehicle):
    """A correctly signed frame sent again (its timestamp not after the stream's last) is a
    replay: dropped, counted in replay_count, not a refused frame and no MISSION_ACK DENIED."""
    gcs = open_link(f"udpout:127.0.0.1:{signed_vehicle.port}", signing_key=KEY)
    try:
        frame = gcs.mav.heartbeat_encode(6, 8, 0, 0, 0).pack(gcs.mav)
        for _ in range(4):
            gcs.write(frame)
        deadline = time.monotonic() + 2.0
        signing = signed_vehicle.conn.mav.signing
        while signing.replay_count < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert signing.goodsig_count >= 1 and signing.replay_count == 3 and signed_vehicle.refused_frames == 0
    finally:
        gcs.close()


@pytest.mark.parametrize("seed", [1, 2])
def test_signed_upload_survives_loss_duplication_and_reordering(signed_vehicle, seed):
    m = mission(60)
    with LossyUdpProxy(signed_vehicle.port, drop=0.2, duplicate=0.2, reorder=0.2, seed=seed, max_impaired=2000,
                       lifetime_s=60) as proxy:
        gcs = open_link(f"udpout:127.0.0.1:{proxy.port}", signing_key=KEY)
        try:
            upload_mission(gcs, m)
            assert tuple(signed_vehicle.server.items) == m.items
            assert download_items(gcs) == m.items
        finally:
            gcs.close()
    assert proxy.stats.duplicated > 0 and proxy.stats.reordered > 0 and proxy.stats.dropped > 0
    assert signed_vehicle.conn.mav.signing.replay_count > 0 and signed_vehicle.refused_frames == 0
