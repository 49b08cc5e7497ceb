"""MAVLink 2 message signing keys: from a file, an environment variable or a passphrase.

A key is 32 bytes (MAVLink 2 "Message Signing": SHA-256 over key + frame, 48-bit signature).
Accepted spellings, in a file or the environment variable :data:`SIGNING_KEY_ENV`:

- 64 hexadecimal characters (surrounding whitespace ignored); nothing else. In particular a
  32-character text is refused, not taken as 32 raw bytes (README: "a 32-byte key from
  --signing-key FILE or $UAVRELAY_SIGNING_KEY (64 hex characters)"): a typed passphrase or a
  half-length hex key would otherwise silently become a weak key.

Incoming signed frames are checked by :func:`check_signature` (installed by
:func:`enable_signing` in place of pymavlink's), in the MAVLink 2 signing spec's order of
trust: the 48-bit signature first, and only a frame whose signature verifies may touch the
link's state. pymavlink records the stream's timestamp before it checks the signature, so one
forged frame with a huge timestamp locked the keyed peer out; here it changes nothing. Per
stream (link_id, system id, component id) the timestamp must increase (spec, "Timestamp
handling"); a correctly signed frame that does not is a replay (a duplicate or a reordered
datagram on a lossy link, or an attacker's copy) and is dropped silently: counted in
``signing.replay_count``, not reported as a refused frame, so a duplicated MISSION_COUNT is not
answered with MAV_MISSION_DENIED and a transfer survives duplication and reordering. A new
stream more than one minute behind our own timestamp is a replay too.

:func:`key_from_passphrase` gives the key MAVProxy and QGroundControl derive from a passphrase
(SHA-256 of its UTF-8 bytes), so the same passphrase signs the same way everywhere.
:func:`enable_signing` turns signing on for a pymavlink connection (pymavlink's
``setup_signing``): outgoing frames are signed and, unless ``accept_unsigned``, incoming frames
without a valid signature are dropped before they reach the application.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import os
import sys
from pathlib import Path
from typing import Callable
from planner.errors import InputError

__all__ = ["SIGNING_KEY_ENV", "SigningKeyError", "KEY_BYTES", "parse_signing_key", "load_signing_key",
           "key_from_passphrase", "enable_signing", "key_fingerprint", "check_signature"]

SIGNING_KEY_ENV = "UAVRELAY_SIGNING_KEY"
KEY_BYTES = 32


class SigningKeyError(InputError):
    """A signing key is missing or malformed; the message says where it came from and why."""


def parse_signing_key(data: bytes | str, source: str = "signing key") -> bytes:
    """64 hex characters (str or bytes, surrounding whitespace ignored) -> the 32-byte key.

    Anything else is refused with :class:`SigningKeyError` naming the source, what it holds and
    the rule; 32 bytes of text in particular are not taken as a raw key.
    """
    try:
        text = data.decode("ascii") if isinstance(data, bytes) else data
    except UnicodeDecodeError:
        raise SigningKeyError(f"{source}: {len(data)} bytes that are not hex text; expected {2 * KEY_BYTES} hex characters") from None
    text = text.strip()
    if len(text) != 2 * KEY_BYTES:
        raise SigningKeyError(f"{source}: {len(text)} characters, expected {2 * KEY_BYTES} hex characters ({KEY_BYTES} bytes)")
    try:
        return bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(f"{source}: not hexadecimal; expected {2 * KEY_BYTES} hex characters ({KEY_BYTES} bytes)") from None


def load_signing_key(path: str | Path | None = None, *, env_var: str = SIGNING_KEY_ENV) -> bytes | None:
    """The signing key from ``path`` if given, else from the environment variable, else None.

    Raises :class:`SigningKeyError` for a missing file or a malformed key (never silently
    falls back to unsigned).
    """
    if path is not None:
        p = Path(path)
        try:
            data = p.read_bytes()
        except FileNotFoundError:
            raise SigningKeyError(f"signing key file '{p}': not found") from None
        return parse_signing_key(data, f"signing key file '{p}'")
    value = os.environ.get(env_var)
    if value is None or value.strip() == "":
        return None
    return parse_signing_key(value, f"environment variable {env_var}")


def key_from_passphrase(passphrase: str) -> bytes:
    """SHA-256 of the passphrase's UTF-8 bytes (MAVProxy's ``signing setup``, QGroundControl)."""
    if not passphrase:
        raise SigningKeyError("signing passphrase is empty")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def key_fingerprint(key: bytes) -> str:
    """First 8 hex digits of SHA-256(key): names a key in messages without revealing it."""
    return hashlib.sha256(key).hexdigest()[:8]


REPLAY_WINDOW_NEW_STREAM = 6_000_000
"""How far a new stream's first timestamp may lag our own [10 us units] (spec: one minute)."""

_SIGNATURE_BLOCK = 13
"""link_id (1 byte) + timestamp (6, little-endian, 10 us since 2015-01-01) + signature (6)."""


def check_signature(mav, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Verify a signed MAVLink 2 frame for ``mav`` (a pymavlink MAVLink object): True if it is
    correctly signed and new, False if the signature is wrong (pymavlink then counts it in
    ``badsig_count`` and asks the allow-unsigned callback), and raises the dialect's
    ``MAVError`` for a correctly signed replay (dropped as BAD_DATA, nobody told).

    signature = SHA-256(key + frame without its last 6 bytes)[:6] is checked first; only then
    the timestamp (link_id, system, component) stream rule: t > the stream's last t, or for a
    new stream t >= our timestamp - :data:`REPLAY_WINDOW_NEW_STREAM`. A frame that passes
    both sets the stream's t and our timestamp to max(ours, t); nothing else changes state.
    """
    signing = mav.signing
    if len(msgbuf) < _SIGNATURE_BLOCK + 12:    # header (10) + CRC (2) + signature block at least
        return False
    digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
        return False
    link_id = msgbuf[-_SIGNATURE_BLOCK]
    timestamp = int.from_bytes(bytes(msgbuf[-12:-6]), "little")
    stream = (link_id, src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if (timestamp <= last) if last is not None else (timestamp + REPLAY_WINDOW_NEW_STREAM < signing.timestamp):
        signing.replay_count = getattr(signing, "replay_count", 0) + 1
        error = sys.modules[type(mav).__module__].MAVError
        raise error(f"replayed signed frame: stream (link {link_id}, system {src_system}, component {src_component}) "
                    f"timestamp {timestamp} not after {last if last is not None else signing.timestamp}")
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


def enable_signing(conn, key: bytes, *, accept_unsigned: bool = False,
                   on_rejected: Callable[[int], None] | None = None) -> None:
    """Sign everything ``conn`` (a pymavlink mavfile) sends with ``key`` (32 bytes, e.g. from
    :func:`load_signing_key`); drop incoming frames that are unsigned or wrongly signed unless
    ``accept_unsigned``, and correctly signed replays always (:func:`check_signature`, which
    replaces pymavlink's on this connection only).

    ``on_rejected(msg_id)`` is called for each dropped unsigned or wrongly signed frame
    (pymavlink calls the allow-unsigned callback for both); replays are not reported.
    """
    if not isinstance(key, (bytes, bytearray)) or len(key) != KEY_BYTES:
        raise SigningKeyError(f"signing key: {type(key).__name__} of length {len(key) if hasattr(key, '__len__') else '?'}, "
                              f"expected {KEY_BYTES} bytes (load_signing_key reads 64 hex characters)")
    key = bytes(key)

    def allow(_mav, msg_id: int) -> bool:
        if accept_unsigned:
            return True
        if on_rejected is not None:
            on_rejected(msg_id)
        return False

    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=allow)
    conn.mav.signing.replay_count = 0
    conn.mav.check_signature = functools.partial(check_signature, conn.mav)
