"""The flight log: one row per guidance step, exactly CONTRACT.md's columns, stored as Parquet.

Columns (SI, units in the names; positions east/north/up of the scenario origin, geodetic
``lat_deg, lon_deg, alt_m`` (WGS84 height); velocities north/east/down; angles in radians):
see :data:`COLUMNS`. ``drag_power_W`` includes the speed brake, ``brake_power_W`` is its share.
``ref_east_m, ref_north_m`` is the reference point guidance used at that step and
``track_error_m`` the horizontal distance to it (tracking mode: the scheduled point of the plan;
mission mode: the nearest point of the planned path). ``wind_east_mps, wind_north_mps`` is the
horizontal wind acting on the airframe at that step (JSBSim's total wind: the steady wind, ramped
in after trim, before the plan starts unless a flight has no lead-in (:mod:`flight_sim.fly`), plus
any turbulence; the direction it blows towards), so that the air-relative
velocity is ``(ve - wind_east, vn - wind_north)`` (MODEL.md "Steady wind"). These two come after
CONTRACT.md's columns; a log written before they existed reads them as zeros (still air, which is
what every model energy of such a log assumed).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from planner.errors import InputError
from planner.files import atomic_write_bytes

__all__ = ["COLUMNS", "OPTIONAL_COLUMNS", "FlightLog", "FlightLogError", "read_parquet_table"]

COLUMNS = (
    "t_s", "east_m", "north_m", "up_m", "lat_deg", "lon_deg", "alt_m", "airspeed_mps", "groundspeed_mps",
    "vn_mps", "ve_mps", "vd_mps", "roll_rad", "pitch_rad", "yaw_rad", "alpha_rad", "thrust_N", "thrust_power_W",
    "drag_power_W", "shaft_power_W", "electrical_power_W", "brake_power_W", "throttle", "brake",
    "ref_east_m", "ref_north_m", "track_error_m", "wind_east_mps", "wind_north_mps",
)
#: Columns a log may lack (older logs): read as zeros.
OPTIONAL_COLUMNS = ("wind_east_mps", "wind_north_mps")


class FlightLogError(InputError):
    """A flight log's columns are missing, extra, of unequal length, or its file is unreadable."""


@dataclass(frozen=True)
class FlightLog:
    """A flight's log: every field an (n,) float array (read-only), one entry per logged step.

    The wind columns may be omitted (None): they are then zeros, still air.
    """

    t_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    up_m: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    airspeed_mps: np.ndarray
    groundspeed_mps: np.ndarray
    vn_mps: np.ndarray
    ve_mps: np.ndarray
    vd_mps: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rad: np.ndarray
    alpha_rad: np.ndarray
    thrust_N: np.ndarray
    thrust_power_W: np.ndarray
    drag_power_W: np.ndarray
    shaft_power_W: np.ndarray
    electrical_power_W: np.ndarray
    brake_power_W: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray
    ref_east_m: np.ndarray
    ref_north_m: np.ndarray
    track_error_m: np.ndarray
    wind_east_mps: np.ndarray | None = field(default=None)
    wind_north_mps: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        n = None
        for f in fields(self):
            value = getattr(self, f.name)
            arr = np.zeros(n or 0) if value is None and f.name in OPTIONAL_COLUMNS else np.array(value, dtype=float)
            if arr.ndim != 1:
                raise FlightLogError(f"flight log column '{f.name}': shape {arr.shape}, expected (n,)")
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise FlightLogError(f"flight log column '{f.name}': {arr.shape[0]} rows, expected {n} (as t_s)")
            arr.setflags(write=False)
            object.__setattr__(self, f.name, arr)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @staticmethod
    def empty() -> "FlightLog":
        return FlightLog(**{c: np.zeros(0) for c in COLUMNS})

    def slice(self, start: int, stop: int) -> "FlightLog":
        return FlightLog(**{c: getattr(self, c)[start:stop] for c in COLUMNS})

    # -- Parquet -----------------------------------------------------------------------------
    def to_table(self) -> pa.Table:
        return pa.table({c: pa.array(getattr(self, c), type=pa.float64()) for c in COLUMNS})

    def to_parquet_bytes(self) -> bytes:
        buf = io.BytesIO()
        pq.write_table(self.to_table(), buf, compression="zstd")
        return buf.getvalue()

    def save(self, path: str | Path) -> None:
        """Write the log as Parquet atomically (a crash leaves no half-written file)."""
        atomic_write_bytes(path, self.to_parquet_bytes())

    @staticmethod
    def from_table(table: pa.Table, source: str = "flight log") -> "FlightLog":
        names = set(table.column_names)
        missing = [c for c in COLUMNS if c not in names and c not in OPTIONAL_COLUMNS]
        extra = sorted(names - set(COLUMNS))
        if missing or extra:
            raise FlightLogError(f"{source}: columns missing {missing}, unexpected {extra} (CONTRACT.md 'Flight log columns')")
        return FlightLog(**{c: table.column(c).to_numpy(zero_copy_only=False).astype(float) for c in COLUMNS if c in names})

    @staticmethod
    def load(path: str | Path) -> "FlightLog":
        p = Path(path)
        return FlightLog.from_table(read_parquet_table(p), source=f"flight log '{p}'")


def read_parquet_table(path: str | Path, error: type[InputError] = FlightLogError) -> pa.Table:
    """A flight log's Parquet table; a missing or unreadable file is ``error`` (an InputError)
    naming the file and what is wrong with it."""
    p = Path(path)
    try:
        return pq.read_table(p)
    except FileNotFoundError:
        raise error(f"flight log '{p}': not found") from None
    except (pa.ArrowException, OSError) as exc:
        raise error(f"flight log '{p}': not a readable Parquet file ({str(exc).splitlines()[0]})") from None
