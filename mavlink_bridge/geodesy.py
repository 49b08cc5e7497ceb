"""Geodesy between the scenario's east/north/up frame and WGS-84, around the scenario's Home.

One boundary: :func:`enu_to_latlon` (for missions and telemetry) and :func:`latlon_to_enu` (for
reading missions back), both through pymap3d's exact ENU <-> geodetic transforms on the WGS-84
ellipsoid. MAVLink carries latitude and longitude as integers of 1e-7 degree; the conversion is
:func:`deg_to_e7` (rounded, never truncated: ``int(lat * 1e7)`` is off by up to 1.1 cm and
always towards zero) and :func:`e7_to_deg`.

Altitude is *not* taken from the ENU transform: the ENU up axis is a tangent plane, so a point
at constant ``up_m`` sits ``d^2 / (2 R)`` higher above the ellipsoid at distance ``d`` (0.8 m at
3.2 km). Missions set the altitude relative to home directly from the planned altitude; the
transform only supplies the latitude and longitude below the planned point.
"""

from __future__ import annotations

import numpy as np
import pymap3d

from planner.errors import InputError
from planner.scenario import Home

__all__ = ["E7_PER_DEG", "deg_to_e7", "e7_to_deg", "enu_to_latlon", "latlon_to_enu"]

E7_PER_DEG = 10_000_000
"""MAVLink's integer unit of latitude/longitude is 1e-7 degree (MISSION_ITEM_INT x, y)."""


def deg_to_e7(deg: float | np.ndarray) -> int | np.ndarray:
    """Degrees -> MAVLink 1e-7 degree integers, rounded to the nearest (half away from zero).

    Valid for |deg| <= 214.7 (int32 range); raises ValueError outside it or for non-finite input.
    """
    arr = np.asarray(deg, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"degrees to 1e-7 integers: non-finite value in {deg!r}")
    scaled = arr * E7_PER_DEG
    out = np.sign(scaled) * np.floor(np.abs(scaled) + 0.5)
    if np.any(np.abs(out) > 2**31 - 1):
        raise InputError(f"degrees to 1e-7 integers: {deg!r} is outside the int32 range (|deg| <= 214.7)")
    if out.ndim == 0:
        return int(out)
    return out.astype(np.int64)


def e7_to_deg(e7: int | np.ndarray) -> float | np.ndarray:
    """MAVLink 1e-7 degree integers -> degrees (the nearest double to ``e7 / 1e7``)."""
    if np.ndim(e7) == 0:
        return int(e7) / E7_PER_DEG
    return np.asarray(e7, dtype=np.int64) / E7_PER_DEG


def enu_to_latlon(east_m, north_m, up_m, home: Home):
    """Latitude and longitude [deg] of points given east/north/up [m] of ``home``.

    pymap3d.enu2geodetic on WGS-84 with the tangent plane at (home.lat_deg, home.lon_deg,
    home.alt_m); ``home.alt_m`` is used as the ellipsoidal height of the origin (the difference
    to AMSL, tens of metres, moves the result by well under 1e-7 degree over a few km).
    Returns ``(lat_deg, lon_deg)`` with the shape of the inputs. The geodetic height is
    discarded on purpose (module docstring).
    """
    lat, lon, _h = pymap3d.enu2geodetic(
        np.asarray(east_m, dtype=float), np.asarray(north_m, dtype=float), np.asarray(up_m, dtype=float),
        home.lat_deg, home.lon_deg, home.alt_m, deg=True,
    )
    if np.ndim(lat) == 0:
        return float(lat), float(lon)
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


def latlon_to_enu(lat_deg, lon_deg, relative_altitude_m, home: Home):
    """East and north [m] of ``home`` for points at a height ``relative_altitude_m`` above home.

    The inverse of :func:`enu_to_latlon` for the horizontal position: the point is placed at
    geodetic height ``home.alt_m + relative_altitude_m`` and pymap3d.geodetic2enu gives its
    east/north (its up differs from ``relative_altitude_m`` by the curvature drop, ignored).
    """
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    h = home.alt_m + np.asarray(relative_altitude_m, dtype=float)
    e, n, _u = pymap3d.geodetic2enu(lat, lon, h, home.lat_deg, home.lon_deg, home.alt_m, deg=True)
    if np.ndim(e) == 0:
        return float(e), float(n)
    return np.asarray(e, dtype=float), np.asarray(n, dtype=float)
