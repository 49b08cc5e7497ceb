"""A synthetic flight log (every CONTRACT.md column) without JSBSim, for the mission-export, tlog
and mission-parameter tests (a test fixture: no library code or bench script uses it).

:func:`circle_flight` flies a coordinated counter-clockwise circle around home at constant
airspeed and height; its latitude/longitude come from pymap3d (mavlink_bridge.geodesy) so the
log is self-consistent; its "measured" electrical power is the paper's model power
``c1 v^3 + c2 / v (1 + (v^2/r)^2 / g^2)`` (planner.energy.propulsion_power_W, MODEL.md) divided by
an efficiency.
"""

from __future__ import annotations

import math

import numpy as np

from flight_sim.flight_log import FlightLog
from planner.energy import propulsion_power_W
from planner.scenario import Home

from mavlink_bridge.geodesy import enu_to_latlon

__all__ = ["circle_flight"]


def circle_flight(home: Home = Home(), *, radius_m: float = 150.0, airspeed_mps: float = 18.0, up_m: float = 100.0,
                  duration_s: float = 60.0, rate_Hz: float = 10.0, c1_kg_per_m: float = 9.26e-4,
                  c2_kg_m3_per_s4: float = 2250.0, efficiency: float = 0.6, g_mps2: float = 9.81):
    """A pyarrow Table with CONTRACT.md's flight-log columns (flight_sim.flight_log.FlightLog)
    for a circle of ``radius_m`` [m]."""
    t = np.arange(0.0, duration_s, 1.0 / rate_Hz)
    th = airspeed_mps / radius_m * t
    east, north = radius_m * np.cos(th), radius_m * np.sin(th)
    ve, vn = -airspeed_mps * np.sin(th), airspeed_mps * np.cos(th)
    up = np.full_like(t, up_m)
    lat, lon = enu_to_latlon(east, north, up, home)
    roll = np.full_like(t, -math.atan(airspeed_mps**2 / radius_m / g_mps2))
    yaw = np.mod(np.arctan2(ve, vn), 2 * np.pi)
    v = airspeed_mps
    centripetal = -(v**2 / radius_m) * np.column_stack([np.cos(th), np.sin(th)])   # towards home [m/s^2]
    thrust_power = propulsion_power_W(np.column_stack([ve, vn]), centripetal, c1_kg_per_m, c2_kg_m3_per_s4, g_mps2)
    cols = {
        "t_s": t, "east_m": east, "north_m": north, "up_m": up, "lat_deg": lat, "lon_deg": lon,
        "alt_m": home.alt_m + up, "airspeed_mps": np.full_like(t, v), "groundspeed_mps": np.full_like(t, v),
        "vn_mps": vn, "ve_mps": ve, "vd_mps": np.zeros_like(t),
        "roll_rad": roll, "pitch_rad": np.full_like(t, 0.02), "yaw_rad": yaw, "alpha_rad": np.full_like(t, 0.05),
        "thrust_N": thrust_power / v, "thrust_power_W": thrust_power, "drag_power_W": thrust_power,
        "shaft_power_W": thrust_power / 0.8, "electrical_power_W": thrust_power / efficiency,
        "brake_power_W": np.zeros_like(t), "throttle": np.full_like(t, 0.55), "brake": np.zeros_like(t),
        "ref_east_m": east, "ref_north_m": north, "track_error_m": np.full_like(t, 0.5),
    }
    return FlightLog(**cols).to_table()
