"""Thinning a trajectory into fixed-wing waypoints (shared by flight_sim's mission mode and
mavlink_bridge's export), in local metres, without MAVLink.

Rules: consecutive waypoints no closer than the turn radius at the bank limit, the polyline's
cross-track deviation from the planned path within a tolerance (reported), and an airspeed per
leg (the speed to fly on the leg that ends at the waypoint).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Waypoint", "WaypointPlan"]


@dataclass(frozen=True)
class Waypoint:
    """One fixed-wing waypoint in the scenario's east/north/up frame.

    ``up_m`` is relative to home (the scenario origin). ``airspeed_mps`` is the commanded
    airspeed on the leg that ends at this waypoint; ``t_s`` the planned time of arrival.
    ``slot`` is the trajectory slot index (0-based) the waypoint was taken from.
    """

    east_m: float
    north_m: float
    up_m: float
    airspeed_mps: float
    t_s: float
    slot: int


@dataclass(frozen=True)
class WaypointPlan:
    """A thinned mission: waypoints plus the rules they satisfy and how well they fit the plan."""

    waypoints: tuple[Waypoint, ...]
    periodic: bool
    bank_limit_rad: float
    min_spacing_m: float            # the turn radius at the bank limit and the slowest leg speed
    tolerance_m: float              # requested cross-track tolerance
    max_cross_track_m: float        # achieved: largest distance of the plan from the polyline
    acceptance_radius_m: float
