"""Test support: a MAVLink telemetry log (.tlog) built in memory with pymavlink's own encoders,
for tests that need a log uavrelay did not write (its own writer is mavlink_bridge.tlog).

The format is what QGroundControl and MAVProxy write: per message an 8-byte big-endian count of
microseconds since the Unix epoch, then the packed frame.
"""

from __future__ import annotations

import struct
from pathlib import Path


class TlogBuilder:
    """Frames appended in time order; ``put(t_s, msg, mav)`` packs ``msg`` with encoder ``mav``
    (default: the one given at construction) at ``start_us + t_s`` seconds."""

    def __init__(self, start_us: int, mav) -> None:
        self.start_us = start_us
        self.mav = mav
        self.data = bytearray()

    def put(self, t_s: float, msg, mav=None) -> None:
        self.data.extend(struct.pack(">Q", self.start_us + int(round(t_s * 1e6))))
        self.data.extend(msg.pack(self.mav if mav is None else mav))

    def write(self, path: str | Path) -> None:
        Path(path).write_bytes(bytes(self.data))
