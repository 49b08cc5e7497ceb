"""The MAVLink mission protocol (mavlink.io "Mission (Plan) Protocol"), both ends.

Ground side (blocking, any pymavlink connection or URL): :func:`upload_mission` and
:func:`download_mission` / :func:`download_items`.

- Upload: MISSION_COUNT -> the vehicle requests each item with MISSION_REQUEST_INT (or the old
  MISSION_REQUEST) -> we answer every request with that MISSION_ITEM_INT, whatever its order and
  however often it is repeated -> the vehicle ends with MISSION_ACK. If no request comes in time
  we resend MISSION_COUNT (before the first request) or the item last sent, up to ``retries``
  times in a row. An ACCEPTED ack counts only once the last item has been requested (an older
  ack cannot end a new upload early); any error ack ends the upload with its meaning.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT for each item in order,
  re-requested on timeout -> MISSION_ITEM_INT -> our MISSION_ACK.

Timeouts adapt to the link: the retry timeout is ``srtt + 4 rttvar`` (Jacobson/Karels, RFC 6298:
round trips measured only on exchanges that were not retried) within
[``min_timeout_s``, ``timeout_s``], doubled after each timeout. So a loopback link retries after
a few milliseconds and a 57600 baud radio after its own round trip. No fixed sleeps anywhere:
waiting is a select() until the next packet or the deadline.

Vehicle side: :class:`MissionServer`, a non-blocking state machine the simulated vehicle feeds
with every message it receives and polls for timeouts. It serves its mission to any request,
receives uploads item by item in order (re-requesting on timeout, ignoring duplicates and items
it did not ask for), and replaces its mission only when the last item has arrived (a partial
upload is never accepted). A repeated last item after completion gets the ACCEPTED ack again
(the first one was lost). Every received item is checked before it is stored
(:func:`received_item_result`, ArduPilot's checks): a bad one ends the upload with its
MAV_MISSION_INVALID_PARAMn / UNSUPPORTED_FRAME answer and the old mission stays; a MISSION_COUNT
above :data:`MAX_MISSION_ITEMS` is answered MAV_MISSION_NO_SPACE.

Failures raise :class:`MissionTransferError` (a RuntimeError) saying what was being done, what
was expected and what was seen (or not), including the meaning of a MISSION_ACK error.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Iterable

from planner.errors import InputError, RunFailure
from planner.scenario import MAX_SPEED_MPS, Home

from .geodesy import e7_to_deg
from .link import mavlink2, open_link, recv_until
from .mission_items import (MISSION_ITEMS_MAX, NAV_COMMANDS, Flavour, MavCmd, MavFrame, Mission, MissionError, MissionItem,
                            build_mission, first_commanded_airspeed_mps)
from .signing import enable_signing, key_fingerprint

__all__ = [
    "MissionTransferError",
    "TransferSettings",
    "TransferReport",
    "MISSION_RESULT_TEXT",
    "describe_mission_result",
    "upload_mission",
    "download_items",
    "download_mission",
    "MissionServer",
    "item_to_message",
    "item_from_message",
    "received_item_result",
    "MAX_MISSION_ITEMS",
    "ALTITUDE_LIMIT_M",
]

MISSION_TYPE_MISSION = mavlink2.MAV_MISSION_TYPE_MISSION

MAX_MISSION_ITEMS = 10000
"""The most items (ArduPilot: home included) the simulated vehicle stores: a MISSION_COUNT above it
is answered MISSION_ACK MAV_MISSION_NO_SPACE before any item is requested, so a huge upload costs
the vehicle nothing. A real autopilot's bound is its storage (ArduPilot: ``AP_Mission::num_commands_max``,
a few hundred on a board without an SD card); 10 000 items upload in a few seconds on loopback
and are far more than the planner's thinned plans need."""

ALTITUDE_LIMIT_M = 83000.0
"""|z| of a positional mission item must be below this [m]: ArduPilot's ``LOCATION_ALT_MAX_M`` (the
largest altitude its Location's int32 centimetres hold, libraries/AP_Common/Location.h); a larger
or NaN altitude is MAV_MISSION_INVALID_PARAM7."""

MISSION_RESULT_TEXT = {
    0: ("MAV_MISSION_ACCEPTED", "mission accepted"),
    1: ("MAV_MISSION_ERROR", "generic error, or the vehicle is not accepting missions right now"),
    2: ("MAV_MISSION_UNSUPPORTED_FRAME", "an item uses a coordinate frame the vehicle does not support"),
    3: ("MAV_MISSION_UNSUPPORTED", "an item's command is not supported by the vehicle"),
    4: ("MAV_MISSION_NO_SPACE", "the mission does not fit in the vehicle's storage"),
    5: ("MAV_MISSION_INVALID", "one of the parameters has an invalid value"),
    6: ("MAV_MISSION_INVALID_PARAM1", "param1 has an invalid value"),
    7: ("MAV_MISSION_INVALID_PARAM2", "param2 has an invalid value"),
    8: ("MAV_MISSION_INVALID_PARAM3", "param3 has an invalid value"),
    9: ("MAV_MISSION_INVALID_PARAM4", "param4 has an invalid value"),
    10: ("MAV_MISSION_INVALID_PARAM5_X", "x (latitude) has an invalid value"),
    11: ("MAV_MISSION_INVALID_PARAM6_Y", "y (longitude) has an invalid value"),
    12: ("MAV_MISSION_INVALID_PARAM7", "z (altitude) has an invalid value"),
    13: ("MAV_MISSION_INVALID_SEQUENCE", "an item arrived out of sequence, or a request named an item that does not exist"),
    14: ("MAV_MISSION_DENIED", "the vehicle refuses missions from this sender (it may require MAVLink 2 signing with its key)"),
    15: ("MAV_MISSION_OPERATION_CANCELLED", "the other end cancelled the transfer (e.g. it timed out waiting)"),
}


def describe_mission_result(result: int) -> str:
    """``NAME (code): meaning`` for a MAV_MISSION_RESULT value."""
    name, meaning = MISSION_RESULT_TEXT.get(int(result), ("unknown MAV_MISSION_RESULT", "not defined by MAVLink common.xml"))
    return f"{name} ({int(result)}): {meaning}"


class MissionTransferError(RunFailure):
    """A mission upload or download failed; the message says where, what was expected and seen."""

    def __init__(self, message: str, *, result: int | None = None, items_done: int = 0, items_total: int = 0):
        super().__init__(message)
        self.result = result
        self.items_done = items_done
        self.items_total = items_total


@dataclass(frozen=True)
class TransferSettings:
    """Timeouts [s] and retries of one transfer.

    ``timeout_s`` is the first and the largest retry timeout; after round trips have been
    measured the timeout is ``srtt + 4 rttvar`` but at least ``min_timeout_s``. ``retries`` is
    how many timeouts in a row are tolerated at any one step before the transfer fails.
    """

    timeout_s: float = 0.25
    min_timeout_s: float = 0.001
    retries: int = 12

    def __post_init__(self) -> None:
        if not (0 < self.min_timeout_s <= self.timeout_s):
            raise InputError(f"TransferSettings: need 0 < min_timeout_s ({self.min_timeout_s}) <= timeout_s ({self.timeout_s})")
        if self.retries < 0:
            raise InputError(f"TransferSettings: retries = {self.retries}, expected >= 0")


@dataclass(frozen=True)
class TransferReport:
    """What a transfer took: items, wall seconds, messages resent after timeouts, requests seen
    for items already sent (repeated or out of order)."""

    items: int
    seconds: float
    resent: int
    repeated_requests: int


class _RetryTimer:
    """Adaptive retransmission timeout (RFC 6298: srtt, rttvar, rto = srtt + 4 rttvar).

    Unlike TCP the back-off is per exchange: :meth:`timeout` for the ``misses``-th retry of one
    item is ``rto * 2**misses``; the next item starts again from ``rto`` (losses on a radio link
    are not congestion, so one unlucky item should not slow down the rest).
    """

    def __init__(self, settings: TransferSettings):
        self.settings = settings
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.rto = settings.timeout_s

    def sample(self, rtt_s: float) -> None:
        if self.srtt is None:
            self.srtt, self.rttvar = rtt_s, rtt_s / 2
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt_s)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt_s
        self.rto = min(self.settings.timeout_s, max(self.settings.min_timeout_s, self.srtt + 4 * self.rttvar))

    def timeout(self, misses: int) -> float:
        return min(self.settings.timeout_s, self.rto * (2 ** min(misses, 16)))


# -- wire conversion --------------------------------------------------------------------------
def item_to_message(item: MissionItem, seq: int, target_system: int, target_component: int,
                    mission_type: int = MISSION_TYPE_MISSION):
    """The MISSION_ITEM_INT message for ``item`` at ``seq`` (current = 1 for seq 0)."""
    return mavlink2.MAVLink_mission_item_int_message(
        target_system, target_component, seq, item.frame, item.command, 1 if seq == 0 else 0,
        1 if item.autocontinue else 0, item.param1, item.param2, item.param3, item.param4,
        item.latitude_e7, item.longitude_e7, item.altitude_m, mission_type)


def item_from_message(msg) -> MissionItem:
    """A MissionItem from a received MISSION_ITEM_INT (NaN params, "unset", become 0).

    The vehicle calls it only on items :func:`received_item_result` accepted (there NaN is allowed
    only where ArduPilot allows it: param4 of NAV_WAYPOINT, NAV_LAND and NAV_TAKEOFF, and the
    unused z of an item without a position).
    """
    def finite(v: float) -> float:
        return float(v) if math.isfinite(v) else 0.0

    return MissionItem(command=int(msg.command), frame=int(msg.frame), param1=finite(msg.param1), param2=finite(msg.param2),
                       param3=finite(msg.param3), param4=finite(msg.param4), latitude_e7=int(msg.x), longitude_e7=int(msg.y),
                       altitude_m=finite(msg.z), autocontinue=bool(msg.autocontinue))


_NAN_PARAM4_COMMANDS = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LAND, MavCmd.NAV_TAKEOFF})
_POSITIONAL_COMMANDS = frozenset(NAV_COMMANDS | {MavCmd.NAV_RETURN_TO_LAUNCH})
_INVALID_PARAM = (mavlink2.MAV_MISSION_INVALID_PARAM1, mavlink2.MAV_MISSION_INVALID_PARAM2,
                  mavlink2.MAV_MISSION_INVALID_PARAM3, mavlink2.MAV_MISSION_INVALID_PARAM4)
_JUMP_REPEAT_MAX = 32767   # ArduPilot stores DO_JUMP's repeat count as an int16


def _whole(value: float) -> bool:
    return math.isfinite(value) and value == math.floor(value)


def received_item_result(msg, count: int, first_user_seq: int = 0) -> int:
    """The MAV_MISSION_RESULT a vehicle answers a received MISSION_ITEM_INT with, before storing it:
    MAV_MISSION_ACCEPTED (0) if it may be stored, else the error naming the bad field.

    The checks are ArduPilot's (libraries/AP_Mission/AP_Mission.cpp ``sanity_check_params`` and
    ``mavlink_int_to_mission_cmd``; MissionItemProtocol_Waypoints.cpp for DO_JUMP), in this order:

    - ``frame`` not one of :data:`SUPPORTED_FRAMES`: MAV_MISSION_UNSUPPORTED_FRAME;
    - param1..param4 infinite, or NaN (except param4 of NAV_WAYPOINT, NAV_LAND, NAV_TAKEOFF, where
      NaN means "unchanged" and is stored as 0): MAV_MISSION_INVALID_PARAM1..4;
    - ``x`` outside +-90e7 (1e-7 deg): MAV_MISSION_INVALID_PARAM5_X; ``y`` outside +-180e7:
      MAV_MISSION_INVALID_PARAM6_Y (MissionItem holds no other latitude or longitude);
    - an item with a position whose ``z`` is NaN, infinite or at least :data:`ALTITUDE_LIMIT_M`
      in magnitude: MAV_MISSION_INVALID_PARAM7 (a NaN altitude is never flown as 0 m);
    - DO_JUMP: param1 (the target sequence number) a whole number in ``first_user_seq``..``count - 1``
      (ArduPilot: 1.., its home at 0 is no target), else MAV_MISSION_INVALID_PARAM1; param2 (repeats)
      a whole number in -1..32767 (-1: for ever), else MAV_MISSION_INVALID_PARAM2;
    - DO_CHANGE_SPEED: param2 (the speed) above planner.scenario.MAX_SPEED_MPS (340 m/s, what no
      airframe here flies): MAV_MISSION_INVALID_PARAM2 (ArduPilot stores any; speeds up to it above
      AIRSPEED_MAX are ignored in flight with a STATUSTEXT, mavlink_bridge.autopilot).

    ``count`` is the upload's MISSION_COUNT. Commands this vehicle does not fly are accepted (the
    autopilot skips them with a STATUSTEXT, mavlink_bridge.autopilot).
    """
    frame, command = int(msg.frame), int(msg.command)
    if frame not in SUPPORTED_FRAMES:
        return mavlink2.MAV_MISSION_UNSUPPORTED_FRAME
    for k, value in enumerate((msg.param1, msg.param2, msg.param3, msg.param4)):
        value = float(value)
        if math.isinf(value) or (math.isnan(value) and not (k == 3 and command in _NAN_PARAM4_COMMANDS)):
            return _INVALID_PARAM[k]
    if abs(int(msg.x)) > 90 * 10**7:
        return mavlink2.MAV_MISSION_INVALID_PARAM5_X
    if abs(int(msg.y)) > 180 * 10**7:
        return mavlink2.MAV_MISSION_INVALID_PARAM6_Y
    if command in _POSITIONAL_COMMANDS:
        z = float(msg.z)
        if not math.isfinite(z) or abs(z) >= ALTITUDE_LIMIT_M:
            return mavlink2.MAV_MISSION_INVALID_PARAM7
    if command == MavCmd.DO_JUMP:
        target, repeat = float(msg.param1), float(msg.param2)
        if not (_whole(target) and first_user_seq <= target < count):
            return mavlink2.MAV_MISSION_INVALID_PARAM1
        if not (_whole(repeat) and -1 <= repeat <= _JUMP_REPEAT_MAX):
            return mavlink2.MAV_MISSION_INVALID_PARAM2
    if command == MavCmd.DO_CHANGE_SPEED and float(msg.param2) > MAX_SPEED_MPS:
        return mavlink2.MAV_MISSION_INVALID_PARAM2
    return mavlink2.MAV_MISSION_ACCEPTED


# -- ground side ----------------------------------------------------------------------------
class _Peer:
    """Filters messages from the vehicle (system, component) addressed to us or to everyone."""

    def __init__(self, conn, target_system: int, target_component: int, mission_type: int):
        self.conn = conn
        self.target_system = target_system
        self.target_component = target_component
        self.mission_type = mission_type
        self.own_system = conn.mav.srcSystem

    def ours(self, msg) -> bool:
        if msg.get_srcSystem() != self.target_system:
            return False
        if self.target_component and msg.get_srcComponent() != self.target_component:
            return False
        ts = getattr(msg, "target_system", 0)
        if ts not in (0, self.own_system):
            return False
        return getattr(msg, "mission_type", MISSION_TYPE_MISSION) == self.mission_type

    def silence_hint(self) -> str:
        signing = self.conn.mav.signing
        if signing.secret_key is not None and signing.badsig_count:
            return (f"; {signing.badsig_count} frames arrived with a signature that does not match our key "
                    f"(fingerprint {key_fingerprint(signing.secret_key)}): the vehicle signs with another key")
        if signing.secret_key is not None:
            return "; if the vehicle signs, check that it uses the same key"
        return "; is the vehicle there (system/component id, URL), and does it require MAVLink 2 signing?"


def _wait_for_peer(conn, target_system: int, timeout_s: float) -> None:
    """A listening UDP link (udpin) can only answer someone it has heard: wait up to
    ``timeout_s`` for the vehicle's first message (its 1 Hz HEARTBEAT) before starting."""
    if not getattr(conn, "udp_server", False) or getattr(conn, "last_address", None) is not None:
        return
    recv_until(conn, time.monotonic() + timeout_s, lambda m: m.get_type() != "BAD_DATA" and m.get_srcSystem() == target_system)


def _with_link(link, signing_key, target_system, settings, fn):
    """``fn(conn)`` on ``link``, after :func:`_wait_for_peer`: a URL is opened (signing with
    ``signing_key``) and closed here; an open connection gets signing turned on if asked for."""
    if isinstance(link, str):
        conn = open_link(link, signing_key=signing_key)
        try:
            return _with_link(conn, None, target_system, settings, fn)
        finally:
            conn.close()
    if signing_key is not None and link.mav.signing.secret_key is None:
        enable_signing(link, signing_key)
    _wait_for_peer(link, target_system, max(2.5, settings.timeout_s * (settings.retries + 1)))
    return fn(link)


def upload_mission(link, mission: Mission | Iterable[MissionItem], *, target_system: int = 1, target_component: int = 1,
                   settings: TransferSettings = TransferSettings(), progress: Callable[[int, int], None] | None = None,
                   signing_key: bytes | None = None, mission_type: int = MISSION_TYPE_MISSION) -> TransferReport:
    """Upload ``mission`` (its items in wire order) to the vehicle over ``link``.

    ``link`` is a pymavlink connection URL (opened and closed here) or an open connection (e.g.
    from :func:`mavlink_bridge.link.open_link`). ``progress(items_sent, items_total)`` is
    called each time an item is sent for the first time. Returns a :class:`TransferReport`;
    raises :class:`MissionTransferError` if the vehicle rejects the mission or stops answering.
    """
    items = tuple(mission.items if isinstance(mission, Mission) else mission)
    if len(items) > MISSION_ITEMS_MAX:
        raise MissionError(f"mission upload: {len(items)} items, but MISSION_COUNT carries at most {MISSION_ITEMS_MAX} "
                           f"(a uint16); split the mission")
    return _with_link(link, signing_key, target_system, settings, lambda conn: _upload(conn, items, target_system, target_component, settings, progress, mission_type))


def _upload(conn, items, target_system, target_component, settings, progress, mission_type) -> TransferReport:
    peer = _Peer(conn, target_system, target_component, mission_type)
    count = len(items)
    messages = [item_to_message(it, seq, target_system, target_component, mission_type) for seq, it in enumerate(items)]
    timer = _RetryTimer(settings)
    start = time.monotonic()
    sent_once = [False] * count
    n_sent = 0
    resent = repeated = 0
    last_sent: int | None = None
    last_sent_time = start
    misses = 0    # timeouts in a row since the last request (> 0: the answer may be to a resend)
    types = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
    conn.mav.mission_count_send(target_system, target_component, count, mission_type)
    deadline = start + timer.timeout(0)
    while True:
        msg = recv_until(conn, deadline, lambda m: m.get_type() in types and peer.ours(m))
        now = time.monotonic()
        if msg is None:
            misses += 1
            if misses > settings.retries:
                what = (f"no MISSION_REQUEST for item 0 after MISSION_COUNT({count})" if last_sent is None
                        else f"no MISSION_REQUEST after item {last_sent} (of {count})" if n_sent < count
                        else f"no MISSION_ACK after the last item ({count - 1})")
                raise MissionTransferError(
                    f"mission upload to system {target_system} component {target_component} failed: {what}, "
                    f"{settings.retries} retries with timeouts up to {settings.timeout_s:g} s{peer.silence_hint()}",
                    items_done=n_sent, items_total=count)
            if last_sent is None:
                conn.mav.mission_count_send(target_system, target_component, count, mission_type)
            else:
                conn.mav.send(messages[last_sent])
            resent += 1
            deadline = now + timer.timeout(misses)
            continue
        if msg.get_type() == "MISSION_ACK":
            if msg.type == mavlink2.MAV_MISSION_ACCEPTED:
                if count == 0 or sent_once[-1]:
                    if progress is not None and n_sent < count:
                        progress(count, count)
                    return TransferReport(count, now - start, resent, repeated)
                continue  # an old ack: this upload has not reached its last item yet
            raise MissionTransferError(
                f"mission upload to system {target_system} component {target_component} rejected after {n_sent} of {count} items: "
                f"{describe_mission_result(msg.type)}", result=int(msg.type), items_done=n_sent, items_total=count)
        seq = int(msg.seq)
        if not 0 <= seq < count:
            continue  # a request from some other transfer
        if misses == 0 and (last_sent is None or seq == last_sent + 1):
            timer.sample(now - last_sent_time)      # a round trip not muddled by a resend
        conn.mav.send(messages[seq])
        if sent_once[seq]:
            repeated += 1
        else:
            sent_once[seq] = True
            n_sent += 1
            if progress is not None:
                progress(n_sent, count)
        last_sent, last_sent_time, misses = seq, now, 0
        deadline = now + timer.timeout(0)


def download_items(link, *, target_system: int = 1, target_component: int = 1,
                   settings: TransferSettings = TransferSettings(), progress: Callable[[int, int], None] | None = None,
                   signing_key: bytes | None = None, mission_type: int = MISSION_TYPE_MISSION) -> tuple[MissionItem, ...]:
    """Download the vehicle's mission items in wire order (see :func:`upload_mission` for ``link``)."""
    return _with_link(link, signing_key, target_system, settings, lambda conn: _download(conn, target_system, target_component, settings, progress, mission_type)[0])


def download_mission(link, *, flavour: Flavour | str = Flavour.ARDUPILOT, planned_home: Home | None = None,
                     target_system: int = 1, target_component: int = 1, settings: TransferSettings = TransferSettings(),
                     progress: Callable[[int, int], None] | None = None, signing_key: bytes | None = None) -> Mission:
    """Download the vehicle's mission as a :class:`Mission` of ``flavour``.

    For ArduPilot, item 0 is the vehicle's home and becomes ``planned_home`` (unless given).
    """
    flavour = Flavour.parse(flavour)
    items = download_items(link, target_system=target_system, target_component=target_component, settings=settings,
                           progress=progress, signing_key=signing_key)
    return mission_from_items(items, flavour, planned_home)


def mission_from_items(items, flavour: Flavour | str, planned_home: Home | None = None) -> Mission:
    """Wrap items in wire order (as downloaded) as a Mission of ``flavour``."""
    flavour = Flavour.parse(flavour)
    items = tuple(items)
    if flavour is Flavour.ARDUPILOT and items:
        h = items[0]
        vehicle_home = Home(e7_to_deg(h.latitude_e7), e7_to_deg(h.longitude_e7), h.altitude_m)
        home = vehicle_home if planned_home is None else planned_home
        try:
            mission = build_mission(items[1:], flavour, home, first_commanded_airspeed_mps(items), user_jump_targets=False,
                                    source_first_user_seq=1)
        except MissionError as exc:
            raise MissionTransferError(f"downloaded mission is inconsistent: {exc}") from None
        # keep the vehicle's own home item exactly as it reported it
        return Mission((items[0],) + mission.items[1:], flavour, home, mission.cruise_airspeed_mps)
    return Mission(items, flavour, Home() if planned_home is None else planned_home, first_commanded_airspeed_mps(items))


def _download(conn, target_system, target_component, settings, progress, mission_type):
    peer = _Peer(conn, target_system, target_component, mission_type)
    timer = _RetryTimer(settings)
    start = time.monotonic()
    resent = 0
    where = f"mission download from system {target_system} component {target_component}"

    def exchange(send, accept, what: str, done: int, total: int):
        nonlocal resent
        t_sent = time.monotonic()
        send()
        for attempt in range(settings.retries + 1):
            deadline = time.monotonic() + timer.timeout(attempt)
            # an error MISSION_ACK ends the download; an ACCEPTED one is left over from an upload
            msg = recv_until(conn, deadline, lambda m: peer.ours(m) and (accept(m) or (
                m.get_type() == "MISSION_ACK" and m.type != mavlink2.MAV_MISSION_ACCEPTED)))
            if msg is not None and msg.get_type() == "MISSION_ACK" and not accept(msg):
                raise MissionTransferError(f"{where} failed after {done} of {total} items: the vehicle answered "
                                           f"{describe_mission_result(msg.type)}", result=int(msg.type), items_done=done, items_total=total)
            if msg is not None:
                if attempt == 0:   # not retried: a clean round trip
                    timer.sample(time.monotonic() - t_sent)
                return msg
            if attempt < settings.retries:
                resent += 1
                send()
        raise MissionTransferError(f"{where} failed: no {what} after {settings.retries} retries with timeouts up to "
                                   f"{settings.timeout_s:g} s{peer.silence_hint()}", items_done=done, items_total=total)

    count_msg = exchange(lambda: conn.mav.mission_request_list_send(target_system, target_component, mission_type),
                         lambda m: m.get_type() == "MISSION_COUNT", "MISSION_COUNT answering MISSION_REQUEST_LIST", 0, 0)
    count = int(count_msg.count)
    items: list[MissionItem] = []
    for seq in range(count):
        msg = exchange(lambda: conn.mav.mission_request_int_send(target_system, target_component, seq, mission_type),
                       lambda m, s=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == s,
                       f"MISSION_ITEM_INT {seq} answering MISSION_REQUEST_INT", seq, count)
        try:
            items.append(item_from_message(msg))
        except MissionError as exc:
            conn.mav.mission_ack_send(target_system, target_component, mavlink2.MAV_MISSION_INVALID, mission_type)
            raise MissionTransferError(f"{where}: item {seq} is malformed: {exc}", items_done=seq, items_total=count) from None
        if progress is not None:
            progress(seq + 1, count)
    conn.mav.mission_ack_send(target_system, target_component, mavlink2.MAV_MISSION_ACCEPTED, mission_type)
    return tuple(items), TransferReport(count, time.monotonic() - start, resent, 0)


# -- vehicle side -----------------------------------------------------------------------------
SUPPORTED_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.MISSION, MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_INT,
                              MavFrame.GLOBAL_RELATIVE_ALT_INT})


class MissionServer:
    """The vehicle's end of the mission protocol, driven by :meth:`handle` and :meth:`poll`.

    ``send(msg)`` sends a message on the vehicle's link. ``items`` is the accepted mission (wire
    order); it changes only when an upload completed or MISSION_CLEAR_ALL arrived.
    ``max_items`` bounds uploads (MAV_MISSION_NO_SPACE beyond it, :data:`MAX_MISSION_ITEMS`).
    ``first_user_seq``: the lowest DO_JUMP target (1 for ArduPilot, whose home is item 0).
    Every item is checked with :func:`received_item_result` before it is stored, and the complete
    upload with ``check(items)`` (a MAV_MISSION_RESULT; the vehicle's: does it convert to the
    Mission it serves) before it replaces the mission and is acknowledged: a refusal there ends
    the upload with that result and the old mission stays.
    """

    def __init__(self, send: Callable[[object], None], items: Iterable[MissionItem] = (), *,
                 settings: TransferSettings = TransferSettings(),
                 max_items: int = MAX_MISSION_ITEMS, on_accepted: Callable[[tuple[MissionItem, ...]], None] | None = None,
                 first_user_seq: int = 0, check: Callable[[tuple[MissionItem, ...]], int] | None = None):
        if not 0 <= max_items <= MISSION_ITEMS_MAX:
            raise InputError(f"MissionServer: max_items = {max_items}, expected 0..{MISSION_ITEMS_MAX}")
        self.send = send
        self.items: tuple[MissionItem, ...] = tuple(items)
        self.settings = settings
        self.max_items = max_items
        self.first_user_seq = first_user_seq
        self.check = check
        self.on_accepted = on_accepted
        self.uploads_accepted = 0
        self.uploads_failed = 0
        self._timer = _RetryTimer(settings)
        self._rx: list[MissionItem] | None = None      # upload in progress
        self._rx_peer: tuple[int, int] | None = None
        self._rx_expected = 0
        self._rx_deadline = 0.0
        self._rx_requested_at = 0.0
        self._rx_misses = 0                              # timeouts since the last item (> 0: re-requested)
        self._done_peer: tuple[int, int] | None = None  # last completed upload, for re-acking
        self._done_count = 0
        self._done_until = 0.0

    @property
    def receiving(self) -> bool:
        return self._rx is not None

    def _ack(self, peer, result: int, mission_type: int = MISSION_TYPE_MISSION) -> None:
        self.send(mavlink2.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type))

    def _request(self, now: float) -> None:
        self.send(mavlink2.MAVLink_mission_request_int_message(self._rx_peer[0], self._rx_peer[1], self._rx_expected, MISSION_TYPE_MISSION))
        self._rx_requested_at = now
        self._rx_deadline = now + self._timer.timeout(self._rx_misses)

    def handle(self, msg, now: float | None = None) -> bool:
        """Process one received message; True if it belonged to the mission protocol."""
        now = time.monotonic() if now is None else now
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", MISSION_TYPE_MISSION)
        if kind == "MISSION_REQUEST_LIST":
            n = len(self.items) if mission_type == MISSION_TYPE_MISSION else 0
            self.send(mavlink2.MAVLink_mission_count_message(peer[0], peer[1], n, mission_type))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            seq = int(msg.seq)
            if mission_type != MISSION_TYPE_MISSION or not 0 <= seq < len(self.items):
                self._ack(peer, mavlink2.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            else:
                self.send(item_to_message(self.items[seq], seq, peer[0], peer[1]))
        elif kind == "MISSION_COUNT":
            self._on_count(msg, peer, mission_type, now)
        elif kind == "MISSION_ITEM_INT":
            self._on_item(msg, peer, mission_type, now)
        elif kind == "MISSION_ITEM":
            # float items: we only take MISSION_ITEM_INT (we advertise MAV_PROTOCOL_CAPABILITY_MISSION_INT)
            if self._rx is not None and peer == self._rx_peer:
                self._request(now)
        elif kind == "MISSION_CLEAR_ALL":
            if mission_type == MISSION_TYPE_MISSION:
                self._rx = None
                self.items = ()
            self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mission_type)
        elif kind == "MISSION_ACK":
            if self._rx is not None and peer == self._rx_peer and msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                self._abort()  # the ground station cancelled its upload
        else:
            return False
        return True

    def _on_count(self, msg, peer, mission_type, now) -> None:
        count = int(msg.count)
        if mission_type != MISSION_TYPE_MISSION:
            self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED if count == 0 else mavlink2.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if self._rx is not None and peer == self._rx_peer and count == len(self._rx):
            if self._rx_expected == 0:
                self._request(now)  # a repeated MISSION_COUNT: our first request was lost
            return  # otherwise a duplicate of the COUNT that started this upload
        if count > self.max_items:
            self._ack(peer, mavlink2.MAV_MISSION_NO_SPACE)
            return
        if count == 0:
            self._rx = None
            self._commit((), peer, now)
            return
        self._rx = [None] * count  # type: ignore[list-item]
        self._rx_peer = peer
        self._rx_expected = 0
        self._rx_misses = 0
        self._done_peer = None
        self._request(now)

    def _on_item(self, msg, peer, mission_type, now) -> None:
        seq = int(msg.seq)
        if self._rx is None or peer != self._rx_peer:
            if peer == self._done_peer and seq == self._done_count - 1 and now <= self._done_until:
                self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED)  # our ACCEPTED was lost
            return
        if mission_type != MISSION_TYPE_MISSION or seq != self._rx_expected:
            return  # a duplicate, or an item we did not ask for: keep waiting for the one we asked for
        result = received_item_result(msg, len(self._rx), self.first_user_seq)
        item = None
        if result == mavlink2.MAV_MISSION_ACCEPTED:
            try:
                item = item_from_message(msg)
            except MissionError:   # not reached after the checks above; never store what does not convert
                result = mavlink2.MAV_MISSION_INVALID
        if item is None:
            self._abort()
            self._ack(peer, result)
            return
        if self._rx_misses == 0:   # not re-requested: a clean round trip
            self._timer.sample(now - self._rx_requested_at)
        self._rx[seq] = item
        self._rx_expected += 1
        self._rx_misses = 0
        if self._rx_expected == len(self._rx):
            items = tuple(self._rx)
            result = self.check(items) if self.check is not None else mavlink2.MAV_MISSION_ACCEPTED
            if result != mavlink2.MAV_MISSION_ACCEPTED:
                self._abort()
                self._ack(peer, result)
                return
            self._rx = None
            self._commit(items, peer, now)
        else:
            self._request(now)

    def _commit(self, items, peer, now) -> None:
        self.items = items
        self.uploads_accepted += 1
        self._done_peer, self._done_count = peer, len(items)
        self._done_until = now + self.settings.timeout_s * (self.settings.retries + 2)
        self._ack(peer, mavlink2.MAV_MISSION_ACCEPTED)
        if self.on_accepted is not None:
            self.on_accepted(items)

    def _abort(self) -> None:
        if self._rx is not None:
            self.uploads_failed += 1
        self._rx = None
        self._rx_peer = None

    def poll(self, now: float | None = None) -> float | None:
        """Handle timeouts; returns the next deadline (monotonic s) or None if nothing waits."""
        now = time.monotonic() if now is None else now
        if self._rx is None:
            return None
        if now < self._rx_deadline:
            return self._rx_deadline
        self._rx_misses += 1
        if self._rx_misses > self.settings.retries:
            peer, partial = self._rx_peer, self._rx_expected > 0
            self._abort()
            if partial:   # tell the sender; a COUNT never followed by an item (a stale duplicate) ends silently
                self._ack(peer, mavlink2.MAV_MISSION_OPERATION_CANCELLED)
            return None
        self._request(now)
        return self._rx_deadline
