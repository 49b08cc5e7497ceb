"""From a planned trajectory to mission files and a telemetry log: what the CLI calls.

- :func:`mission_from_trajectory`: thin the plan (planner.waypoints.thin_trajectory: spacing no
  closer than the turn radius at the bank limit, cross-track within a tolerance) and build the
  mission around the scenario's home (mission_items.mission_from_plan).
- :func:`export_mission`: the same, written as ``.plan`` or WPL 110 (``uavrelay mission``).
- :func:`write_run_outputs`: ``mission.plan``, ``mission.waypoints``, ``mission.param`` and, when
  the run has a ``flight.parquet``, ``flight.tlog`` (``uavrelay validate``).
- :func:`mission_params`: the parameters an autopilot needs to fly the mission as planned:
  AIRSPEED_MIN / AIRSPEED_MAX (PX4: FW_AIRSPD_MIN / FW_AIRSPD_MAX) covering every commanded
  airspeed (stock ArduPlane's AIRSPEED_MAX of 22 m/s ignores faster DO_CHANGE_SPEEDs), the
  cruise airspeed, the acceptance radius and the bank limit the thinning assumed;
  :func:`write_mission_params` writes them as ArduPilot ``mission.param`` or QGC ``mission.params``.
- with an ``energy_model`` (the airframe's identified electrical power, from the caller), both
  exports also write ``mission_energy.csv`` beside the mission (mavlink_bridge.mission_energy:
  predicted electrical energy [Wh] and battery share per leg and in total).
- :func:`mission_geojson`: plan, mission and (optionally) flown track as a GeoJSON
  FeatureCollection (RFC 7946: WGS84 longitude, latitude, height above home), readable by any GIS.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.trajectory import Trajectory
from planner.waypoints import WaypointPlan, thin_trajectory

from .mission_file import write_mission, write_plan, write_waypoints
from .geodesy import enu_to_latlon
from .mission_items import Flavour, MavCmd, Mission, mission_from_plan, mission_waypoints_enu
from .mission_energy import MISSION_ENERGY_FILE, capacity_Wh_from_params, mission_energy, write_mission_energy
from .run_directory import PARAM_FILE_NAMES, RunDirectory
from .params import AIRSPEED_MAX_DEFAULT_MPS, PARAMETERS, ParamStore, write_params_file
from .tlog import write_tlog

__all__ = ["MissionExport", "mission_from_trajectory", "export_mission", "write_run_outputs", "mission_params",
           "write_mission_params", "params_file_name", "mission_geojson", "write_energy_budget", "FORMATS"]

FORMATS = ("plan", "waypoints", "geojson")
AIRSPEED_MARGIN_MPS = 1.0   # AIRSPEED_MIN/MAX this far outside the slowest/fastest commanded airspeed


@dataclass(frozen=True)
class MissionExport:
    """A mission, the waypoint plan it came from (with its achieved cross-track deviation), and
    the files written (empty if none)."""

    mission: Mission
    plan: WaypointPlan
    paths: tuple[Path, ...] = ()


def mission_from_trajectory(traj: Trajectory | str | Path, *, flavour: Flavour | str = Flavour.ARDUPILOT,
                            takeoff: bool = False, loop: bool = True, loop_repeats: int = -1,
                            bank_limit_deg: float = 30.0, tolerance_m: float = 10.0,
                            acceptance_radius_m: float | None = None) -> MissionExport:
    """The mission for a trajectory (a Trajectory or a trajectory JSON path).

    ``loop``: end periodic plans with a DO_JUMP back to their first leg (``loop_repeats``, -1 for
    ever); ignored for plans that are not periodic. Raises planner.trajectory.TrajectoryError
    for a bad file, ValueError (MissionError) for a plan that gives no mission.
    """
    if not isinstance(traj, Trajectory):
        traj = Trajectory.load(traj)
    plan = thin_trajectory(traj, bank_limit_deg=bank_limit_deg, tolerance_m=tolerance_m,
                           acceptance_radius_m=acceptance_radius_m)
    mission = mission_from_plan(plan, traj.scenario.home, flavour=flavour, takeoff=takeoff,
                                loop=loop and plan.periodic, loop_repeats=loop_repeats)
    return MissionExport(mission, plan)


def export_mission(traj: Trajectory | str | Path, out_path: str | Path, *, format: str = "plan",
                   flavour: Flavour | str = Flavour.ARDUPILOT, takeoff: bool = False, loop: bool = True,
                   bank_limit_deg: float = 30.0, tolerance_m: float = 10.0, params: bool = True,
                   flight: str | Path | None = None, energy_model=None) -> MissionExport:
    """Write the trajectory's mission as ``format`` ('plan', 'waypoints' or 'geojson') to
    ``out_path`` and, with ``params``, the parameter file beside it (:func:`write_mission_params`,
    ``mission.param`` / ``mission.params`` in the same directory). ``flight``: a flight.parquet
    whose track the GeoJSON also carries. ``energy_model`` (flight_sim.identify.ElectricalPowerModel):
    also ``mission_energy.csv`` beside it (:func:`write_energy_budget`)."""
    if not isinstance(traj, Trajectory):
        traj = Trajectory.load(traj)
    exp = mission_from_trajectory(traj, flavour=flavour, takeoff=takeoff, loop=loop,
                                  bank_limit_deg=bank_limit_deg, tolerance_m=tolerance_m)
    if format == "geojson":
        from planner.files import atomic_write_text

        track = None
        if flight is not None:
            from flight_sim.flight_log import FlightLog

            track = FlightLog.load(flight)
        atomic_write_text(out_path, json.dumps(mission_geojson(exp.mission, traj, track), indent=1))
        paths = [Path(out_path)]
    else:
        paths = [Path(write_mission(exp.mission, out_path, format=format))]
    if params:
        paths.append(write_mission_params(exp.mission, Path(out_path).with_name(params_file_name(flavour)), flavour=flavour,
                                          bank_limit_deg=bank_limit_deg))
    if energy_model is not None:
        paths.append(write_energy_budget(exp.mission, energy_model, Path(out_path).with_name(MISSION_ENERGY_FILE),
                                         flavour=flavour, bank_limit_deg=bank_limit_deg))
    return MissionExport(exp.mission, exp.plan, tuple(paths))


def write_energy_budget(mission: Mission, energy_model, path: str | Path, *, flavour: Flavour | str = Flavour.ARDUPILOT,
                        bank_limit_deg: float = 30.0) -> Path:
    """``mission_energy.csv`` for ``mission``: the budget (mission_energy.mission_energy) against
    the battery capacity of the mission's parameter file (BATT_CAPACITY); the path."""
    values, _notes = mission_params(mission, flavour=flavour, bank_limit_deg=bank_limit_deg)
    budget = mission_energy(mission, energy_model, capacity_Wh=capacity_Wh_from_params(values), bank_limit_deg=bank_limit_deg)
    return write_mission_energy(budget, path)


def commanded_airspeeds_mps(mission: Mission) -> list[float]:
    """Every airspeed the mission commands (DO_CHANGE_SPEED param2 > 0, else its cruise airspeed) [m/s]."""
    speeds = [it.param2 for it in mission.items if it.command == MavCmd.DO_CHANGE_SPEED and it.param2 > 0]
    return speeds or [mission.cruise_airspeed_mps]


def mission_params(mission: Mission, *, flavour: Flavour | str = Flavour.ARDUPILOT,
                   bank_limit_deg: float = 30.0) -> tuple[list[tuple[str, float, int]], list[str]]:
    """The parameters that let an autopilot fly ``mission`` as planned, and notes saying which
    differ from the stock defaults and why.

    AIRSPEED_MIN = the slowest commanded airspeed - 1 m/s rounded down, or the stock 9 m/s if
    lower; AIRSPEED_MAX = the fastest + 1 m/s rounded up, or the stock 22 m/s if higher;
    AIRSPEED_CRUISE = the first commanded airspeed, WP_RADIUS = the waypoints' smallest positive
    acceptance radius, ROLL_LIMIT_DEG = ``bank_limit_deg`` x 1.5 (the spacing assumed the bank
    limit; guidance may bank that much further to hold the path); the rest at their defaults.
    """
    flavour = Flavour.parse(flavour)
    speeds = commanded_airspeeds_mps(mission)
    store = ParamStore(flavour)
    notes = []
    v_min, v_max = min(speeds), max(speeds)
    store.set("AIRSPEED_MIN", max(1.0, min(store["AIRSPEED_MIN"], math.floor(v_min - AIRSPEED_MARGIN_MPS))))
    store.set("AIRSPEED_MAX", max(AIRSPEED_MAX_DEFAULT_MPS, math.ceil(v_max + AIRSPEED_MARGIN_MPS)))
    store.set("AIRSPEED_CRUISE", min(max(mission.cruise_airspeed_mps, store["AIRSPEED_MIN"]), store["AIRSPEED_MAX"]))
    if v_max > AIRSPEED_MAX_DEFAULT_MPS:
        notes.append(f"the plan commands up to {v_max:.1f} m/s, above the stock {store.spec('AIRSPEED_MAX').name(flavour)} "
                     f"of {AIRSPEED_MAX_DEFAULT_MPS:g} m/s: load the parameter file before flying it "
                     f"(it sets {store['AIRSPEED_MAX']:g} m/s)")
    if v_min < PARAMETERS[0].default:
        notes.append(f"the plan commands down to {v_min:.1f} m/s, below the stock {store.spec('AIRSPEED_MIN').name(flavour)} "
                     f"of {PARAMETERS[0].default:g} m/s (the file sets {store['AIRSPEED_MIN']:g} m/s; mind the stall speed)")
    radii = [it.param2 for it in mission.items if it.command == MavCmd.NAV_WAYPOINT and it.param2 > 0]
    if radii:
        store.set("WP_RADIUS", min(radii))
    store.set("ROLL_LIMIT_DEG", min(90.0, round(1.5 * bank_limit_deg, 1)))
    return store.items(), notes


def params_file_name(flavour: Flavour | str) -> str:
    """``mission.param`` (ArduPilot) or ``mission.params`` (PX4, QGroundControl's format)."""
    return PARAM_FILE_NAMES[0] if Flavour.parse(flavour) is Flavour.ARDUPILOT else PARAM_FILE_NAMES[1]


def write_mission_params(mission: Mission, path: str | Path, *, flavour: Flavour | str = Flavour.ARDUPILOT,
                         bank_limit_deg: float = 30.0) -> Path:
    """Write :func:`mission_params` as a parameter file (mavlink_bridge.params); the path."""
    values, notes = mission_params(mission, flavour=flavour, bank_limit_deg=bank_limit_deg)
    header = "uavrelay: parameters to fly the mission beside this file as planned\n" + "\n".join(notes)
    return write_params_file(values, path, flavour, header=header)


def mission_geojson(mission: Mission, traj: Trajectory | None = None, track=None) -> dict:
    """A GeoJSON FeatureCollection (RFC 7946; positions [longitude, latitude, height above home
    in m]) of the planned path (``traj``'s slot positions, a LineString, ``"kind": "plan"``), the
    mission's waypoints (a LineString ``"kind": "mission"`` and one Point per navigation item
    with its ``seq``, ``command`` and acceptance radius) and the flown track (a flight log,
    ``"kind": "flight"``, thinned to one point per second)."""
    home = mission.planned_home
    features = []

    def line(lat, lon, up, kind, **props):
        coords = [[round(float(a), 8), round(float(b), 8), round(float(c), 2)] for a, b, c in zip(lon, lat, up)]
        features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords},
                         "properties": {"kind": kind, **props}})

    if traj is not None:
        q = traj.q_m
        up = np.full(len(q), traj.scenario.altitude_m)
        lat, lon = enu_to_latlon(q[:, 0], q[:, 1], up, home)
        line(lat, lon, up, "plan", algorithm=traj.algorithm, slots=int(len(q)))
    seqs, east, north, ups = mission_waypoints_enu(mission, home)
    if seqs:
        lat, lon = enu_to_latlon(east, north, ups, home)
        line(lat, lon, ups, "mission", items=len(mission.items))
        for k, seq in enumerate(seqs):
            it = mission.items[seq]
            features.append({"type": "Feature",
                             "geometry": {"type": "Point", "coordinates": [round(float(lon[k]), 8), round(float(lat[k]), 8), float(ups[k])]},
                             "properties": {"kind": "waypoint", "seq": seq, "command": it.command,
                                            "acceptance_radius_m": it.param2 if it.command == MavCmd.NAV_WAYPOINT else None}})
    if track is not None and len(track):
        step = max(1, int(round(1.0 / max(float(np.median(np.diff(track.t_s))), 1e-3)))) if len(track) > 1 else 1
        line(track.lat_deg[::step], track.lon_deg[::step], track.up_m[::step], "flight",
             seconds=float(track.t_s[-1] - track.t_s[0]))
    return {"type": "FeatureCollection", "features": features}


def write_run_outputs(run: RunDirectory | str | Path, traj: Trajectory | str | Path | None = None, *,
                      flight: Any = None, flavour: Flavour | str = Flavour.ARDUPILOT, takeoff: bool = False,
                      loop: bool = True, bank_limit_deg: float = 30.0, tolerance_m: float = 10.0,
                      energy_model=None) -> MissionExport:
    """Write ``mission.plan``, ``mission.waypoints``, the parameter file and, for a run with a
    primary flight, ``flight.tlog`` with the mission and those parameters in it into a run
    directory (:class:`~mavlink_bridge.run_directory.RunDirectory`); with ``energy_model``,
    ``mission_energy.csv`` too. ``traj``: the primary plan (default: the run's
    ``trajectory.json``); ``flight``: the primary flight's log (a FlightLog, Table or path;
    default: the run's ``flight.parquet`` when it exists)."""
    run = run if isinstance(run, RunDirectory) else RunDirectory(Path(run))
    exp = mission_from_trajectory(traj if traj is not None else run.trajectory_path, flavour=flavour, takeoff=takeoff,
                                  loop=loop, bank_limit_deg=bank_limit_deg, tolerance_m=tolerance_m)
    paths = [*run.mission_paths(), run.root / params_file_name(flavour)]
    write_plan(exp.mission, paths[0])
    write_waypoints(exp.mission, paths[1])
    write_mission_params(exp.mission, paths[2], flavour=flavour, bank_limit_deg=bank_limit_deg)
    if flight is None and run.flight_log_path.exists():
        flight = run.flight_log_path
    if flight is not None:
        values, _notes = mission_params(exp.mission, flavour=flavour, bank_limit_deg=bank_limit_deg)
        write_tlog(flight, run.tlog_path, mission=exp.mission, home=exp.mission.planned_home, params=values)
        paths.append(run.tlog_path)
    if energy_model is not None:
        paths.append(write_energy_budget(exp.mission, energy_model, run.mission_energy_path, flavour=flavour,
                                         bank_limit_deg=bank_limit_deg))
    return MissionExport(exp.mission, exp.plan, tuple(paths))
