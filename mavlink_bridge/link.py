"""Opening a MAVLink 2 connection from a pymavlink connection URL.

URLs are pymavlink's (``udpin:HOST:PORT`` listen and reply to the last sender, ``udpout:HOST:PORT``
send to a listener, ``tcp:HOST:PORT``, ``tcpin:HOST:PORT``, a serial device path), plus two
spellings for convenience: ``serial:DEVICE[:BAUD]`` and MAVSDK-style ``udpin://HOST:PORT`` /
``udpout://`` / ``tcp://`` (the ``//`` is dropped).

The connection always speaks MAVLink 2 (the ``pymavlink.dialects.v20.ardupilotmega`` parser and
packer), whatever ``MAVLINK20`` says in the environment, so mission_type and signing work.
"""

from __future__ import annotations

import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from .signing import enable_signing
from planner.errors import InputError

__all__ = ["mavlink2", "open_link", "normalise_url", "LinkError", "local_port", "recv_until"]

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink2.MAV_COMP_ID_MISSIONPLANNER   # 190


class LinkError(InputError):
    """A connection URL cannot be opened; the message names the URL and the reason."""


def normalise_url(url: str) -> tuple[str, int]:
    """pymavlink device string and baud rate for ``url`` (see the module docstring)."""
    if not isinstance(url, str) or not url.strip():
        raise LinkError(f"connection URL {url!r}: empty; expected e.g. udpin:127.0.0.1:14540 or udpout:127.0.0.1:14550")
    url = url.strip()
    for scheme in ("udpin", "udpout", "udp", "tcpin", "tcp", "serial"):
        if url.startswith(scheme + "://"):
            url = scheme + ":" + url[len(scheme) + 3:]
            break
    baud = 57600
    scheme, sep, address = url.partition(":")
    if url.startswith("/dev/"):
        return url, baud
    if not sep or scheme not in ("udpin", "udpout", "udp", "tcpin", "tcp", "serial"):
        raise LinkError(f"connection URL {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, udp:, tcp:HOST:PORT, "
                        "tcpin:HOST:PORT, serial:DEVICE[:BAUD] or a /dev/ device")
    if scheme != "serial":
        host, sep, port = address.rpartition(":")
        if not (sep and host and port.isdigit() and 0 <= int(port) <= 65535):
            raise LinkError(f"connection URL {url!r}: expected {scheme}:HOST:PORT with a port in 0..65535")
    if url.startswith("serial:"):
        rest = url[len("serial:"):]
        device, sep, tail = rest.rpartition(":")
        if sep and tail.isdigit():
            return device, int(tail)
        return rest, baud
    return url, baud


def open_link(url: str, *, source_system: int = GCS_SYSTEM_ID, source_component: int = GCS_COMPONENT_ID,
              signing_key: bytes | None = None, accept_unsigned: bool = False, on_rejected=None):
    """A pymavlink connection (mavutil.mavfile) speaking MAVLink 2, optionally signing.

    With ``signing_key`` every frame sent is signed and frames without a valid signature are
    dropped (unless ``accept_unsigned``); ``on_rejected(msg_id)`` sees each dropped frame.
    Raises :class:`LinkError` if the URL cannot be opened (bad syntax, port in use, no device).
    """
    device, baud = normalise_url(url)
    try:
        conn = mavutil.mavlink_connection(device, baud=baud, source_system=source_system,
                                          source_component=source_component, autoreconnect=False)
    except (OSError, ValueError, IndexError) as exc:
        raise LinkError(f"connection URL {url!r}: cannot open: {exc}") from None
    # Force MAVLink 2 on this connection only (pymavlink otherwise starts with v1 and switches
    # on the first v2 frame it hears, changing its process-wide dialect).
    conn.mav = mavlink2.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    if signing_key is not None:
        enable_signing(conn, signing_key, accept_unsigned=accept_unsigned, on_rejected=on_rejected)
    return conn


def local_port(conn) -> int:
    """The local port a UDP/TCP connection is bound to (for ``udpin:127.0.0.1:0``)."""
    return int(conn.port.getsockname()[1])


def recv_until(conn, deadline: float, accept) -> object | None:
    """Receive until ``accept(msg)`` is true or ``time.monotonic()`` passes ``deadline``.

    Blocks in select() between packets (no sleeps); returns the accepted message or None.
    """
    while True:
        msg = conn.recv_msg()
        if msg is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            conn.select(remaining)
            continue
        if accept(msg):
            return msg
