"""MAVLink 2 signing: keys from files and the environment; a vehicle with signing on accepts a
signed upload and refuses unsigned and wrongly signed ones (its mission unchanged)."""

from __future__ import annotations

import hashlib

import pytest

from planner.scenario import Home
from mavlink_bridge.link import open_link
from mavlink_bridge.mission_items import Flavour, build_mission, waypoint_item
from mavlink_bridge.mission_protocol import MissionTransferError, TransferSettings, download_items, upload_mission
from mavlink_bridge.signing import (
    SIGNING_KEY_ENV, SigningKeyError, key_fingerprint, key_from_passphrase, load_signing_key, parse_signing_key,
)
from mavlink_bridge.vehicle import SimulatedVehicle

HOME = Home()
KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
FAST = TransferSettings(timeout_s=0.05, retries=3)


def mission(n=20, lat0=47.3):
    return build_mission([waypoint_item(lat0 + 1e-5 * k, 8.5, 60.0) for k in range(n)], Flavour.ARDUPILOT, HOME, 15.0,
                         user_jump_targets=True)


def test_keys_from_file_environment_and_passphrase(tmp_path, monkeypatch):
    (tmp_path / "hex.key").write_text(KEY.hex() + "\n")
    (tmp_path / "raw.key").write_bytes(KEY)
    assert load_signing_key(tmp_path / "hex.key") == KEY == load_signing_key(tmp_path / "raw.key")
    monkeypatch.delenv(SIGNING_KEY_ENV, raising=False)
    assert load_signing_key() is None
    monkeypatch.setenv(SIGNING_KEY_ENV, KEY.hex().upper())
    assert load_signing_key() == KEY
    monkeypatch.setenv(SIGNING_KEY_ENV, "abcd")
    with pytest.raises(SigningKeyError, match=f"environment variable {SIGNING_KEY_ENV}: 2 bytes, expected 32"):
        load_signing_key()
    (tmp_path / "bad.key").write_text("not hex at all")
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
