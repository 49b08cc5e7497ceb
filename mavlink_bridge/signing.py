"""MAVLink 2 message signing keys: from a file, an environment variable or a passphrase.

A key is 32 bytes (MAVLink 2 "Message Signing": SHA-256 over key + frame, 48-bit signature).
Accepted spellings, in a file or the environment variable :data:`SIGNING_KEY_ENV`:

- 64 hexadecimal characters (surrounding whitespace ignored);
- a file of exactly 32 raw bytes.

:func:`key_from_passphrase` gives the key MAVProxy and QGroundControl derive from a passphrase
(SHA-256 of its UTF-8 bytes), so the same passphrase signs the same way everywhere.
:func:`enable_signing` turns signing on for a pymavlink connection (pymavlink's
``setup_signing``): outgoing frames are signed and, unless ``accept_unsigned``, incoming frames
without a valid signature are dropped before they reach the application.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Callable
from planner.errors import InputError

__all__ = ["SIGNING_KEY_ENV", "SigningKeyError", "KEY_BYTES", "parse_signing_key", "load_signing_key",
           "key_from_passphrase", "enable_signing", "key_fingerprint"]

SIGNING_KEY_ENV = "UAVRELAY_SIGNING_KEY"
KEY_BYTES = 32


class SigningKeyError(InputError):
    """A signing key is missing or malformed; the message says where it came from and why."""


def parse_signing_key(data: bytes | str, source: str = "signing key") -> bytes:
    """32 raw bytes, or 64 hex characters (str or bytes), -> the 32-byte key."""
    if isinstance(data, bytes) and len(data) == KEY_BYTES:
        return bytes(data)
    try:
        text = data.decode("ascii") if isinstance(data, bytes) else data
    except UnicodeDecodeError:
        raise SigningKeyError(f"{source}: {len(data)} bytes that are not hex text; expected {KEY_BYTES} raw bytes or {2 * KEY_BYTES} hex characters") from None
    text = text.strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(f"{source}: not hexadecimal; expected {2 * KEY_BYTES} hex characters (or a file of {KEY_BYTES} raw bytes)") from None
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"{source}: {len(key)} bytes, expected {KEY_BYTES} ({2 * KEY_BYTES} hex characters)")
    return key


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


def enable_signing(conn, key: bytes, *, accept_unsigned: bool = False,
                   on_rejected: Callable[[int], None] | None = None) -> None:
    """Sign everything ``conn`` (a pymavlink mavfile) sends with ``key``; drop incoming frames
    that are unsigned or wrongly signed unless ``accept_unsigned``.

    ``on_rejected(msg_id)`` is called for each dropped frame (pymavlink calls the
    allow-unsigned callback for unsigned frames and for frames whose signature failed).
    """
    key = parse_signing_key(key)

    def allow(_mav, msg_id: int) -> bool:
        if accept_unsigned:
            return True
        if on_rejected is not None:
            on_rejected(msg_id)
        return False

    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=allow)
