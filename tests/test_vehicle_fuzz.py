"""The vehicle's MAVLink surface is untrusted input (issue 12): fuzzed with hypothesis over real UDP.

A real pymavlink ground station sends the simulated vehicle (tests/test_mavlink_protocol.py's
``vehicle`` fixture: no flight, so fuzzing needs no JSBSim) every message type it reads, with every
field drawn from its whole wire type and from NaN, +-inf, float32's extremes and the edges of each
integer type; frames whose payload is random bytes under a valid checksum (every bit pattern of
every field, wrong "types" included: a NaN where a count is meant, garbage in a name), truncated
frames, frames with a flipped byte, MAVLink 1 frames and random bytes; then a flood bounded in
count and time. After each example the vehicle must still answer a command, and at the end it
still sends HEARTBEATs, accepts an upload and serves exactly that mission back; no handler may have
raised (``handler_faults``). A live vehicle (JSBSim, armed by the test) gets fuzzed autopilot
commands (which may disarm it, switch modes, jump in the mission) and flies the fuzzed missions it
accepts. Then one regression test per
case found in issue 12: REQUEST_MESSAGE with NaN/inf (COMMAND_LONG and COMMAND_INT), a DO_JUMP beyond
the mission, NaN altitudes, PARAM_SET NaN, an oversized MISSION_COUNT, and all of them against the
real ``uavrelay serve`` process.

The flood test shows the vehicle keeps its heartbeat under a flood; on a loopback link it does so
even without the loop's per-pass bound (MAX_RECEIVE_PER_PASS), because the kernel's receive buffer
holds only a few hundred datagrams and drains in any pause of the sender: the bound is for faster
links and senders than a test can make.
"""

from __future__ import annotations

import math
import signal
import struct
import subprocess
import sys
import time

import pytest
from hypothesis import given, settings, strategies as st

from mavlink_bridge.link import mavlink2
from mavlink_bridge.mission_items import MISSION_ITEMS_MAX, MavCmd, MavFrame, MissionError, MissionItem, waypoint_item
from mavlink_bridge.mission_protocol import (
    ALTITUDE_LIMIT_M, MAX_MISSION_ITEMS, SUPPORTED_FRAMES, MissionTransferError, download_items, item_to_message,
    upload_mission,
)
from mavlink_bridge.vehicle import SimulatedVehicle, live_autopilot
from planner.scenario import MAX_SPEED_MPS
from test_live_vehicle import Gcs
from test_mavlink_vehicle import free_udp_port
from test_mavlink_protocol import HOME, mission, same, vehicle  # noqa: F401  (vehicle: the shared fixture)

M = mavlink2
NAN, INF = float("nan"), float("inf")
F32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]
F32_TINY = struct.unpack("<f", b"\x01\x00\x00\x00")[0]   # the smallest subnormal

# every message type the vehicle reads (vehicle.SimulatedVehicle._handle, mission_protocol.MissionServer.handle,
# and pymavlink's own HEARTBEAT bookkeeping)
READ = (M.MAVLink_command_long_message, M.MAVLink_command_int_message, M.MAVLink_timesync_message,
        M.MAVLink_param_request_list_message, M.MAVLink_param_request_read_message, M.MAVLink_param_set_message,
        M.MAVLink_set_mode_message, M.MAVLink_mission_set_current_message, M.MAVLink_mission_request_list_message,
        M.MAVLink_mission_request_int_message, M.MAVLink_mission_request_message, M.MAVLink_mission_count_message,
        M.MAVLink_mission_item_int_message, M.MAVLink_mission_item_message, M.MAVLink_mission_clear_all_message,
        M.MAVLink_mission_ack_message, M.MAVLink_heartbeat_message)
# the commands it acts on (the rest are UNSUPPORTED), so that fuzzed parameters reach their checks
COMMANDS = (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_GET_HOME_POSITION,
            M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_DO_SET_MODE,
            M.MAV_CMD_MISSION_START, M.MAV_CMD_DO_SET_MISSION_CURRENT, M.MAV_CMD_DO_CHANGE_SPEED,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_LOITER_UNLIM)
_INT_RANGES = {"uint8_t": (0, 2**8 - 1), "int8_t": (-2**7, 2**7 - 1), "uint16_t": (0, 2**16 - 1),
               "int16_t": (-2**15, 2**15 - 1), "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1),
               "uint64_t": (0, 2**64 - 1), "int64_t": (-2**63, 2**63 - 1)}

# values that reach code: a third of the floats are non-finite, the rest the edges of float32, whole
# numbers the handlers look for (message ids, modes, the force-disarm magic) and any float32
FLOAT32 = st.one_of(st.sampled_from([NAN, INF, -INF]),
                    st.sampled_from([F32_MAX, -F32_MAX, 0.0, -0.0, F32_TINY, 2.0**24 + 2, -1.0, 1.0, 0.5, 2.0, 3.0, 21196.0,
                                     148.0, 242.0, 33.0, 10.0, 11.0, 12.0, 217.0, 1e9]),
                    st.floats(width=32))
MISSION_COMMANDS = tuple(int(c) for c in MavCmd) + (M.MAV_CMD_DO_SET_HOME, 31000)


def _mostly(common, kind: str, rare_in: int = 8):
    """``common`` (a strategy) seven times in eight, else any value of the wire type."""
    return st.integers(1, rare_in).flatmap(lambda k: _ints(kind) if k == 1 else common)


def _ints(kind: str):
    low, high = _INT_RANGES[kind]
    return st.one_of(st.sampled_from(sorted({low, high, 0, 1, min(high, 65535), max(low, -1)})), st.integers(low, high))


def _field(cls, name: str, kind: str):
    """A strategy for one field: its whole wire type, weighted towards the values that reach code."""
    if name in ("target_system", "target_component"):
        return _mostly(st.sampled_from([1, 1, 1, 0]), kind)
    if name == "command" and cls in (M.MAVLink_command_long_message, M.MAVLink_command_int_message):
        return _mostly(st.sampled_from(COMMANDS), kind)
    if name == "command":
        return _mostly(st.sampled_from(MISSION_COMMANDS), kind)
    if name == "mission_type":
        return _mostly(st.just(0), kind)
    if name == "frame":
        return _mostly(st.sampled_from([0, 2, 3, 5, 6]), kind)
    if name == "seq" or name == "count":
        return _mostly(st.integers(0, 8), kind, 3)
    if kind == "float":
        return FLOAT32
    if kind == "double":
        return st.floats()
    if kind == "char":
        length = dict(zip(cls.ordered_fieldnames, cls.array_lengths))[name]
        return st.one_of(st.sampled_from([b"AIRSPEED_MAX", b"BATT_CAPACITY", b""]), st.binary(max_size=length))
    return _ints(kind)


@st.composite
def fuzzed_message(draw, classes=READ):
    cls = draw(st.sampled_from(classes))
    return cls(*[draw(_field(cls, n, t)) for n, t in zip(cls.fieldnames, cls.fieldtypes)])


FINITE32 = st.one_of(st.sampled_from([0.0, -1.0, 1.0, 3.0, 100.0, F32_TINY, 2.0**24 + 2]),
                     st.floats(-1e5, 1e5, width=32))


@st.composite
def fuzzed_item(draw, seq: int = 0):
    """A MISSION_ITEM_INT: a third plausible (finite parameters and altitude, a position on Earth),
    so that uploads are accepted too; a third plausible but for one field fuzzed (so that each
    check is reached on its own); a third fuzzed in every field."""
    cls = M.MAVLink_mission_item_int_message
    fuzzed = {name: draw(_field(cls, name, t)) for name, t in zip(cls.fieldnames, cls.fieldtypes)}
    v = dict(fuzzed)
    mode = draw(st.sampled_from(["plausible", "one", "all"]))
    if mode != "all":
        v.update({name: draw(FINITE32) for name in ("param1", "param2", "param3", "param4", "z")})
        v.update(x=draw(st.integers(-90 * 10**7, 90 * 10**7)), y=draw(st.integers(-180 * 10**7, 180 * 10**7)),
                 frame=draw(st.sampled_from(sorted(SUPPORTED_FRAMES))))
    if mode == "one":
        name = draw(st.sampled_from(["param1", "param2", "param3", "param4", "x", "y", "z", "frame", "command"]))
        v[name] = fuzzed[name]
    v.update(target_system=1, target_component=1, seq=seq, mission_type=0)
    return cls(*[v[name] for name in cls.fieldnames])


@st.composite
def fuzzed_upload(draw) -> list[bytes]:
    """MISSION_COUNT(n) and items 0..n-1 with fuzzed fields, back to back (the vehicle takes an item
    it has not asked for yet if it is the next one), so the item checks and, when they pass, the
    mission's conversion and execution see every field."""
    n = draw(st.integers(1, 4))
    enc = _encoder()
    frames = [bytes(M.MAVLink_mission_count_message(1, 1, n, 0).pack(enc))]
    frames += [bytes(draw(fuzzed_item(seq)).pack(enc)) for seq in range(n)]
    return frames


def _encoder(src_system: int = 255, src_component: int = 190):
    return M.MAVLink(None, srcSystem=src_system, srcComponent=src_component)


def framed(msg_id: int, crc_extra: int, payload: bytes, seq: int = 0, sysid: int = 255, compid: int = 190) -> bytes:
    """A MAVLink 2 frame around any payload, with the valid checksum (so the parser decodes it)."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, sysid, compid, msg_id & 0xFFFF, msg_id >> 16)
    crc = M.x25crc(header[1:] + payload)
    crc.accumulate(bytes([crc_extra]))
    return header + payload + struct.pack("<H", crc.crc)


@st.composite
def packet(draw) -> bytes:
    """One datagram: a fuzzed message (MAVLink 2 or 1), one with a random payload under a valid
    checksum, a truncated or corrupted frame, or random bytes."""
    kind = draw(st.sampled_from(["command", "command", "message", "message", "upload", "upload", "payload", "truncated",
                                 "flipped", "mavlink1", "bytes"]))
    if kind == "bytes":
        return draw(st.binary(min_size=1, max_size=300))
    if kind == "upload":
        return b"".join(draw(fuzzed_upload()))   # several frames in one datagram, as a stream carries them
    if kind == "payload":
        cls = draw(st.sampled_from(READ))
        payload = draw(st.binary(max_size=cls.unpacker.size + 4))
        return framed(cls.id, cls.crc_extra, payload, draw(st.integers(0, 255)), draw(st.integers(0, 255)),
                      draw(st.integers(0, 255)))
    msg = draw(fuzzed_message((M.MAVLink_command_long_message, M.MAVLink_command_int_message) if kind == "command" else READ))
    frame = bytes(msg.pack(_encoder(), force_mavlink1=kind == "mavlink1" and msg.id < 256))
    if kind == "truncated":
        return frame[:draw(st.integers(1, len(frame) - 1))]
    if kind == "flipped":
        i = draw(st.integers(0, len(frame) - 1))
        return frame[:i] + bytes([frame[i] ^ draw(st.integers(1, 255))]) + frame[i + 1:]
    return frame


# a stream parser (pymavlink's, ArduPilot's) waits for the rest of a truncated frame: at most a
# MAVLink 2 frame (280 bytes with signature) of bytes that are no start marker completes and drops it
RESYNC = bytes(300)


def vehicle_gcs(vehicle) -> Gcs:
    return Gcs(f"udpout:127.0.0.1:{vehicle.port}")


_nonce = iter(range(1, 2**62))


def answers(gcs: Gcs, tries: int = 6, timeout_s: float = 0.5) -> bool:
    """The vehicle answers a TIMESYNC request carrying a fresh number (resent as ground stations
    do: a truncated frame before it may have eaten the first), and then a command."""
    nonce = next(_nonce)
    for _ in range(tries):
        gcs.conn.mav.timesync_send(0, nonce)
        if gcs.wait(lambda m: m.get_type() == "TIMESYNC" and m.tc1 != 0 and m.ts1 == nonce, timeout_s) is not None:
            break
    else:
        return False
    gcs.conn.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    # an ACCEPTED ack (a fuzzed request before it may have been acked DENIED or UNSUPPORTED)
    return gcs.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_REQUEST_MESSAGE
                    and m.result == M.MAV_RESULT_ACCEPTED, 2.0) is not None


def heartbeats_within(gcs: Gcs, seconds: float) -> int:
    n, end = 0, time.monotonic() + seconds
    while gcs.wait(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1, end - time.monotonic()) is not None:
        n += 1
    return n


def serves_exactly_what_it_was_sent(vehicle, gcs: Gcs) -> None:
    m = mission(20)
    upload_mission(gcs.conn, m)
    assert same(download_items(gcs.conn), m.items)
    assert same(vehicle.server.items, m.items)


# -- the fuzz suite ---------------------------------------------------------------------------------
def test_fuzzed_frames_never_stop_the_vehicle_and_it_serves_the_right_mission_after(vehicle):
    gcs = vehicle_gcs(vehicle)
    seen = {"examples": 0, "datagrams": 0}

    @settings(max_examples=400, deadline=None, database=None)
    @given(st.lists(packet(), min_size=1, max_size=12))
    def one_burst(datagrams):
        faults = vehicle.handler_faults   # (a shared vehicle: compare with before, so a failure names its own example)
        for d in datagrams:
            gcs.conn.write(d)
        gcs.conn.write(RESYNC)
        seen["examples"] += 1
        seen["datagrams"] += len(datagrams)
        assert answers(gcs), f"the vehicle stopped answering after {datagrams!r}"
        assert vehicle.handler_faults == faults, vehicle.last_fault

    try:
        one_burst()
        assert seen["examples"] >= 400 and vehicle._thread.is_alive()
        assert vehicle.received >= seen["examples"]   # the checks alone; most fuzzed frames count too
        assert heartbeats_within(gcs, 2.5) >= 2        # 1 Hz (wall clock)
        serves_exactly_what_it_was_sent(vehicle, gcs)
        assert vehicle.handler_faults == 0
    finally:
        gcs.close()


_POSITIONAL = {int(c) for c in MavCmd if c not in (MavCmd.DO_JUMP, MavCmd.DO_CHANGE_SPEED)}
_YAW_MAY_BE_NAN = {MavCmd.NAV_WAYPOINT, MavCmd.NAV_LAND, MavCmd.NAV_TAKEOFF}


def test_fuzzed_uploads_are_stored_exactly_or_refused_whole(vehicle):
    """An upload the vehicle ACCEPTs comes back exactly as sent (NaN only where MAVLink lets it mean
    "unset": a waypoint's yaw, and z of an item without a position; both read back 0); any refusal
    leaves the old mission. A NaN altitude can never be accepted as 0 m above home."""
    gcs = vehicle_gcs(vehicle)
    outcomes: dict[int, int] = {}

    @settings(max_examples=150, deadline=None, database=None)
    @given(st.integers(1, 4).flatmap(lambda n: st.tuples(*[fuzzed_item(seq) for seq in range(n)])))
    def one_upload(msgs):
        old, faults = vehicle.server.items, vehicle.handler_faults
        result = upload_messages(gcs, msgs)
        assert vehicle.handler_faults == faults, vehicle.last_fault
        outcomes[result] = outcomes.get(result, 0) + 1
        held = download_items(gcs.conn)
        if result != M.MAV_MISSION_ACCEPTED:
            assert held == old
            return
        assert len(held) == len(msgs)
        for m, it in zip(msgs, held):
            params = (m.param1, m.param2, m.param3, m.param4)
            for k, (sent, got) in enumerate(zip(params, (it.param1, it.param2, it.param3, it.param4))):
                if math.isnan(sent):
                    assert k == 3 and m.command in _YAW_MAY_BE_NAN and got == 0.0
                else:
                    assert got == sent
            assert (it.command, it.frame, it.latitude_e7, it.longitude_e7) == (m.command, m.frame, m.x, m.y)
            if m.command in _POSITIONAL:
                assert math.isfinite(m.z) and abs(m.z) < ALTITUDE_LIMIT_M and it.altitude_m == m.z
            else:
                assert it.altitude_m == (m.z if math.isfinite(m.z) else 0.0)
            if m.command == MavCmd.DO_JUMP:
                assert 1 <= m.param1 < len(msgs) and m.param1 == int(m.param1)
            if m.command == MavCmd.DO_CHANGE_SPEED:
                assert m.param2 <= MAX_SPEED_MPS

    try:
        one_upload()
        # the strategy reached both ends: accepted uploads and refusals for NaN/inf parameters and altitudes
        assert outcomes.get(M.MAV_MISSION_ACCEPTED, 0) >= 5, outcomes
        assert {M.MAV_MISSION_INVALID_PARAM1, M.MAV_MISSION_INVALID_PARAM7} <= set(outcomes), outcomes
        assert vehicle.handler_faults == 0 and answers(gcs)
        serves_exactly_what_it_was_sent(vehicle, gcs)
    finally:
        gcs.close()


# The flooder is another process (a thread of this one would share the GIL with the vehicle and never
# outpace it) sending from the ground station's own socket (inherited), so the vehicle's answers still
# come here; its messages need no answer (so only the vehicle's own HEARTBEATs and telemetry do).
_FLOODER = """
import socket, sys, time
fd, port, seconds, limit = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
frames = [bytes.fromhex(h) for h in sys.argv[5:]]
sock = socket.socket(fileno=fd)
n, end = 0, time.monotonic() + seconds
while n < limit and time.monotonic() < end:
    try:
        sock.sendto(frames[n % len(frames)], ("127.0.0.1", port))
        n += 1
    except OSError:   # the send buffer is full (a non-blocking socket): that is a flood
        pass
print(n)
"""


def test_a_flood_bounded_in_count_and_time_does_not_silence_the_vehicle(vehicle):
    gcs = vehicle_gcs(vehicle)
    enc = _encoder()
    frames = [bytes(m.pack(enc)).hex() for m in (
        M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        M.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1),
        M.MAVLink_command_long_message(7, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, NAN, 0, 0, 0, 0, 0, 0),  # another system's
        M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0))] + [RESYNC[:60].hex()]
    flood_s, flood_max = 3.0, 500_000
    received_before, t0 = vehicle.received, time.monotonic()
    flooder = subprocess.Popen([sys.executable, "-c", _FLOODER, str(gcs.conn.port.fileno()), str(vehicle.port), str(flood_s),
                                str(flood_max), *frames], pass_fds=[gcs.conn.port.fileno()], stdout=subprocess.PIPE, text=True)
    try:
        time.sleep(0.3)   # the flood is under way
        beats = heartbeats_within(gcs, flood_s - 0.6)
        sent = int(flooder.communicate(timeout=flood_s + 10)[0])
        handled = vehicle.received - received_before
        # a datagram every few microseconds: more than the vehicle handles, yet it kept its 1 Hz heartbeat
        assert sent >= 20_000, sent
        assert beats >= 2, f"{beats} HEARTBEATs in {flood_s - 0.6:.1f} s of a flood of {sent} datagrams"
        assert handled >= 2_000, (sent, handled)
        assert answers(gcs) and time.monotonic() - t0 < flood_s + 5.0
        assert vehicle.handler_faults == 0, vehicle.last_fault
        serves_exactly_what_it_was_sent(vehicle, gcs)
    finally:
        if flooder.poll() is None:
            flooder.kill()
            flooder.wait()
        gcs.close()


@pytest.fixture(scope="module")
def live_vehicle():
    """One live vehicle (JSBSim paper_uav; disarmed, the simulation holds, until a test arms it)."""
    v = SimulatedVehicle("udpin:127.0.0.1:0", autopilot=live_autopilot("paper_uav", HOME), speed=10.0).start()
    yield v
    v.stop()


# the parameters each command reads (mavlink_bridge.vehicle.SimulatedVehicle._command)
READ_PARAMS = {M.MAV_CMD_REQUEST_MESSAGE: ("param1",), M.MAV_CMD_SET_MESSAGE_INTERVAL: ("param1", "param2"),
               M.MAV_CMD_COMPONENT_ARM_DISARM: ("param1",), M.MAV_CMD_DO_SET_MODE: ("param1", "param2"),
               M.MAV_CMD_MISSION_START: ("param1",), M.MAV_CMD_DO_SET_MISSION_CURRENT: ("param1",),
               M.MAV_CMD_DO_CHANGE_SPEED: ("param1", "param2")}


# whole numbers the commands act on (arm 1, custom-mode flag 1, AUTO/RTL/LOITER 10-12, airspeeds, ids,
# the force-disarm magic), so that fuzzed commands also arm, fly and switch modes
PLAUSIBLE = st.sampled_from([0.0, 1.0, 1.0, 1.0, 2.0, 3.0, 10.0, 10.0, 11.0, 12.0, 15.0, 18.0, 148.0, 242.0, 33.0, 217.0,
                             21196.0, -1.0])


@st.composite
def fuzzed_command(draw):
    """COMMAND_LONG or COMMAND_INT to the vehicle with one of the commands it acts on, each of
    param1 and param2 either fuzzed (FLOAT32) or one of the PLAUSIBLE values, half and half."""
    cls = draw(st.sampled_from([M.MAVLink_command_long_message, M.MAVLink_command_int_message]))
    values = {n: draw(_field(cls, n, t)) for n, t in zip(cls.fieldnames, cls.fieldtypes)}
    values.update(target_system=1, target_component=1, command=draw(st.sampled_from(COMMANDS)))
    values.update({name: draw(st.one_of(PLAUSIBLE, FLOAT32)) for name in ("param1", "param2")})
    return cls(*[values[n] for n in cls.fieldnames])


def test_fuzzed_autopilot_commands_are_answered_never_fatal(live_vehicle):
    gcs = vehicle_gcs(live_vehicle)
    results: set[int] = set()

    uploads: dict[int, int] = {}

    @settings(max_examples=80, deadline=None, database=None)
    @given(st.one_of(st.none(), st.integers(1, 4).flatmap(lambda n: st.tuples(*[fuzzed_item(seq) for seq in range(n)]))),
           fuzzed_command())
    def one(upload, msg):
        faults = live_vehicle.handler_faults
        if upload is not None:   # a fuzzed mission; when it is accepted, it is flown (AUTO)
            result = upload_messages(gcs, upload)
            uploads[result] = uploads.get(result, 0) + 1
            if result == M.MAV_MISSION_ACCEPTED:
                gcs.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10.0)
        gcs.conn.mav.send(msg)
        ack = gcs.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == msg.command, 2.0)
        assert ack is not None, f"no COMMAND_ACK for {msg}"
        results.add(ack.result)
        read = READ_PARAMS.get(msg.command, ())
        if not all(math.isfinite(getattr(msg, name)) for name in read):
            assert ack.result == M.MAV_RESULT_DENIED, (msg, ack)   # a parameter it reads is NaN or inf
        assert live_vehicle.handler_faults == faults, live_vehicle.last_fault

    try:
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_ACCEPTED   # flying (fuzz may disarm it)
        one()
        assert M.MAV_RESULT_DENIED in results and M.MAV_MISSION_ACCEPTED in uploads, (results, uploads)
        assert live_vehicle.autopilot.flight.t_s > 0   # it flew (JSBSim) while being fuzzed
        assert live_vehicle._thread.is_alive() and answers(gcs) and live_vehicle.handler_faults == 0
        assert heartbeats_within(gcs, 2.5) >= 2
        serves_exactly_what_it_was_sent(live_vehicle, gcs)
    finally:
        gcs.close()


# -- regressions: the cases issue 12 found ----------------------------------------------------------
@pytest.mark.parametrize("value", [NAN, INF, -INF, 148.5, -148.0, 2.0**25])
@pytest.mark.parametrize("kind", ["COMMAND_LONG", "COMMAND_INT"])
def test_request_message_with_a_bad_id_is_denied(vehicle, kind, value):
    gcs = vehicle_gcs(vehicle)
    try:
        if kind == "COMMAND_LONG":
            gcs.conn.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, value, 0, 0, 0, 0, 0, 0)
        else:
            gcs.conn.mav.command_int_send(1, 1, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, value, 0, 0, 0, 0, 0, 0)
        ack = gcs.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_REQUEST_MESSAGE, 3.0)
        assert ack is not None and ack.result == M.MAV_RESULT_DENIED
        assert answers(gcs) and vehicle.handler_faults == 0
    finally:
        gcs.close()


@pytest.mark.parametrize("kind", ["COMMAND_LONG", "COMMAND_INT"])
def test_autopilot_commands_with_bad_parameters_are_denied(live_vehicle, kind):
    """Every parameter an autopilot command reads is checked: NaN, inf, fractions, sequence numbers
    the mission does not have are MAV_RESULT_DENIED; DO_JUMP is no command here (UNSUPPORTED)."""
    gcs = vehicle_gcs(live_vehicle)
    cases = [(M.MAV_CMD_COMPONENT_ARM_DISARM, NAN, 0.0), (M.MAV_CMD_COMPONENT_ARM_DISARM, 0.5, 0.0),
             (M.MAV_CMD_DO_SET_MODE, NAN, 10.0), (M.MAV_CMD_DO_SET_MODE, 1.0, INF), (M.MAV_CMD_DO_SET_MODE, 1.0, 10.5),
             (M.MAV_CMD_MISSION_START, 5000.0, 0.0), (M.MAV_CMD_MISSION_START, -INF, 0.0),
             (M.MAV_CMD_DO_SET_MISSION_CURRENT, 5000.0, 0.0), (M.MAV_CMD_DO_SET_MISSION_CURRENT, NAN, 0.0),
             (M.MAV_CMD_DO_CHANGE_SPEED, 0.0, INF), (M.MAV_CMD_DO_CHANGE_SPEED, NAN, 18.0),
             (M.MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, NAN), (M.MAV_CMD_SET_MESSAGE_INTERVAL, INF, 1e5)]
    try:
        for cmd, p1, p2 in cases + [(M.MAV_CMD_DO_JUMP, 5000.0, 1.0)]:
            if kind == "COMMAND_LONG":
                gcs.conn.mav.command_long_send(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0)
            else:
                gcs.conn.mav.command_int_send(1, 1, 0, cmd, 0, 0, p1, p2, 0, 0, 0, 0, 0)
            ack = gcs.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, 3.0)
            expected = M.MAV_RESULT_UNSUPPORTED if cmd == M.MAV_CMD_DO_JUMP else M.MAV_RESULT_DENIED
            assert ack is not None and ack.result == expected, (cmd, p1, p2, ack)
        assert answers(gcs) and live_vehicle.handler_faults == 0
    finally:
        gcs.close()


def upload_messages(gcs: Gcs, messages, timeout_s: float = 3.0) -> int:
    """Upload raw MISSION_ITEM_INT messages (any field values) answering the vehicle's requests;
    the MISSION_ACK type it ends with."""
    gcs.conn.mav.mission_count_send(1, 1, len(messages), 0)
    end = time.monotonic() + timeout_s
    while True:
        m = gcs.wait(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"), end - time.monotonic())
        assert m is not None, "the vehicle ended the upload with no MISSION_ACK"
        if m.get_type() == "MISSION_ACK":
            return m.type
        gcs.conn.mav.send(messages[m.seq])


def raw_item(seq: int, command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, p=(0.0, 25.0, 0.0, 0.0),
             x=473900000, y=85400000, z=100.0):
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, *p, x, y, z, 0)


def raw_upload(items):
    """The valid items as messages (seq 0 = ArduPilot's home), to put one bad one among."""
    return [item_to_message(it, seq, 1, 1) for seq, it in enumerate(items)]


@pytest.mark.parametrize("target", [5000.0, 4.0, 0.0, 1.5, NAN, -INF])
def test_do_jump_beyond_the_mission_is_refused_at_upload(vehicle, target):
    gcs = vehicle_gcs(vehicle)
    old = download_items(gcs.conn)
    try:
        good = mission(2)   # home, 2 waypoints, the jump: seq 0..3; 4 is past the end, 0 is ArduPilot's home
        msgs = raw_upload(good.items) + [raw_item(3, MavCmd.DO_JUMP, MavFrame.MISSION, (target, 1.0, 0.0, 0.0), 0, 0, 0.0)]
        assert upload_messages(gcs, msgs) == M.MAV_MISSION_INVALID_PARAM1
        assert same(download_items(gcs.conn), old) and vehicle.handler_faults == 0
        # the same jump through the ground-side API: a clear error naming the result
        with pytest.raises(MissionTransferError, match="MAV_MISSION_INVALID_PARAM1") as err:
            upload_mission(gcs.conn, good.items + (MissionItem(command=MavCmd.DO_JUMP, frame=MavFrame.MISSION, param1=5000.0,
                                                                param2=1.0),))
        assert err.value.result == M.MAV_MISSION_INVALID_PARAM1
        # a jump inside the mission is fine, and a bad repeat count is param2's fault
        ok = raw_upload(good.items) + [raw_item(3, MavCmd.DO_JUMP, MavFrame.MISSION, (1.0, -1.0, 0.0, 0.0), 0, 0, 0.0)]
        assert upload_messages(gcs, ok) == M.MAV_MISSION_ACCEPTED
        bad_repeat = ok[:3] + [raw_item(3, MavCmd.DO_JUMP, MavFrame.MISSION, (1.0, -2.0, 0.0, 0.0), 0, 0, 0.0)]
        assert upload_messages(gcs, bad_repeat) == M.MAV_MISSION_INVALID_PARAM2
        assert answers(gcs) and vehicle.handler_faults == 0
    finally:
        gcs.close()


@pytest.mark.parametrize("z", [NAN, INF, -INF, ALTITUDE_LIMIT_M, -1.0e6])
def test_a_bad_altitude_is_invalid_param7_never_zero(vehicle, z):
    gcs = vehicle_gcs(vehicle)
    old = download_items(gcs.conn)
    try:
        msgs = raw_upload(mission(3).items)
        msgs[2] = raw_item(2, z=z)
        assert upload_messages(gcs, msgs) == M.MAV_MISSION_INVALID_PARAM7
        assert same(download_items(gcs.conn), old)   # the old mission stays, no item became 0 m above home
    finally:
        gcs.close()


@pytest.mark.parametrize(("field", "value", "result"), [
    ("param1", NAN, M.MAV_MISSION_INVALID_PARAM1), ("param2", INF, M.MAV_MISSION_INVALID_PARAM2),
    ("param3", -INF, M.MAV_MISSION_INVALID_PARAM3), ("x", 900000001, M.MAV_MISSION_INVALID_PARAM5_X),
    ("y", -1800000001, M.MAV_MISSION_INVALID_PARAM6_Y), ("frame", 10, M.MAV_MISSION_UNSUPPORTED_FRAME),
])
def test_each_bad_item_field_gets_its_own_answer(vehicle, field, value, result):
    gcs = vehicle_gcs(vehicle)
    try:
        msgs = raw_upload(mission(2).items)
        setattr(msgs[1], field, value)
        assert upload_messages(gcs, msgs) == result
        # param4 (yaw) NaN is allowed on a waypoint, as ArduPilot allows it ("unchanged"): stored as 0
        msgs = raw_upload(mission(2).items)
        msgs[1].param4 = NAN
        assert upload_messages(gcs, msgs) == M.MAV_MISSION_ACCEPTED and vehicle.server.items[1].param4 == 0.0
    finally:
        gcs.close()


@pytest.mark.parametrize("value", [NAN, INF, -INF, 1.0e6, -5.0])
def test_param_set_outside_the_range_is_refused_and_the_old_value_reported(vehicle, value):
    gcs = vehicle_gcs(vehicle)
    try:
        before = vehicle.params["AIRSPEED_MAX"]
        gcs.conn.mav.param_set_send(1, 1, b"AIRSPEED_MAX", value, M.MAV_PARAM_TYPE_REAL32)
        pv = gcs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "AIRSPEED_MAX", 3.0)
        assert pv is not None and pv.param_value == before and vehicle.params["AIRSPEED_MAX"] == before
        # and a value in range is taken
        gcs.conn.mav.param_set_send(1, 1, b"AIRSPEED_MAX", before + 1.0, M.MAV_PARAM_TYPE_REAL32)
        pv = gcs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "AIRSPEED_MAX", 3.0)
        assert pv is not None and pv.param_value == before + 1.0
    finally:
        gcs.close()


@pytest.mark.parametrize("count", [MAX_MISSION_ITEMS + 1, MISSION_ITEMS_MAX])
def test_a_mission_above_the_limit_is_no_space_at_mission_count(vehicle, count):
    gcs = vehicle_gcs(vehicle)
    old = download_items(gcs.conn)
    try:
        gcs.conn.mav.mission_count_send(1, 1, count, 0)
        m = gcs.wait(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"), 3.0)
        assert m is not None and m.get_type() == "MISSION_ACK" and m.type == M.MAV_MISSION_NO_SPACE
        assert same(download_items(gcs.conn), old) and not vehicle.server.receiving
        # the limit itself is accepted: the vehicle asks for item 0 (then gives the upload up)
        gcs.conn.mav.mission_count_send(1, 1, MAX_MISSION_ITEMS, 0)
        m = gcs.wait(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"), 3.0)
        assert m is not None and m.get_type() == "MISSION_REQUEST_INT" and m.seq == 0
        gcs.conn.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)
    finally:
        gcs.close()


def test_a_100000_item_mission_is_refused_before_anything_is_sent(vehicle):
    """100 000 items cannot be announced at all (MISSION_COUNT's count is a uint16): the ground side
    refuses them in one line; the vehicle's own limit is answered NO_SPACE at MISSION_COUNT."""
    items = [waypoint_item(47.39, 8.54, 100.0)] * 100_000
    with pytest.raises(MissionError, match="100000 items, but MISSION_COUNT carries at most 65535"):
        upload_mission(f"udpout:127.0.0.1:{vehicle.port}", items)
    # one above the vehicle's own limit goes out and comes back NO_SPACE, as a clear error
    with pytest.raises(MissionTransferError, match="MAV_MISSION_NO_SPACE") as err:
        upload_mission(f"udpout:127.0.0.1:{vehicle.port}", items[:MAX_MISSION_ITEMS + 1])
    assert err.value.result == M.MAV_MISSION_NO_SPACE and err.value.items_done == 0


def test_uavrelay_serve_survives_the_packets_that_killed_it():
    """The issue's cases against the real ``uavrelay serve`` process (live, JSBSim): each gets its
    protocol answer, the process keeps answering and ends on SIGTERM with status 0 and no traceback."""
    port = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "uavrelay", "serve", "--listen", f"udpin:127.0.0.1:{port}", "--speed", "10",
                             "--duration", "120"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    gcs = Gcs(f"udpout:127.0.0.1:{port}")
    try:
        deadline = time.monotonic() + 30.0
        while not answers(gcs) and time.monotonic() < deadline:   # JSBSim trims the airframe first
            assert proc.poll() is None, proc.communicate()[1]
        assert answers(gcs)
        denied = lambda m: m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_REQUEST_MESSAGE  # noqa: E731
        gcs.conn.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, NAN, 0, 0, 0, 0, 0, 0)
        assert gcs.wait(denied, 3.0).result == M.MAV_RESULT_DENIED
        gcs.conn.mav.command_int_send(1, 1, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, INF, 0, 0, 0, 0, 0, 0)
        assert gcs.wait(denied, 3.0).result == M.MAV_RESULT_DENIED
        good = mission(3)
        with pytest.raises(MissionTransferError, match="MAV_MISSION_INVALID_PARAM1"):
            upload_mission(gcs.conn, good.items + (MissionItem(command=MavCmd.DO_JUMP, frame=MavFrame.MISSION, param1=5000.0,
                                                                param2=1.0),))
        msgs = raw_upload(good.items)
        msgs[2].z = NAN
        assert upload_messages(gcs, msgs) == M.MAV_MISSION_INVALID_PARAM7
        gcs.conn.mav.param_set_send(1, 1, b"AIRSPEED_MAX", NAN, M.MAV_PARAM_TYPE_REAL32)
        pv = gcs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "AIRSPEED_MAX", 3.0)
        assert pv is not None and math.isfinite(pv.param_value)
        assert answers(gcs) and proc.poll() is None
        upload_mission(gcs.conn, good)
        assert same(download_items(gcs.conn), good.items)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=15.0)
        assert proc.returncode == 0 and "Traceback" not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5.0)
        gcs.close()
