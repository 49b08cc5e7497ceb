"""From a planned trajectory to mission files and a telemetry log: what the CLI calls.

- :func:`mission_from_trajectory`: thin the plan (planner.waypoints.thin_trajectory: spacing no
  closer than the turn radius at the bank limit, cross-track within a tolerance) and build the
  mission around the scenario's home (mission_items.mission_from_plan).
- :func:`export_mission`: the same, written as ``.plan`` or WPL 110 (``uavrelay mission``).
- :func:`write_run_outputs`: ``mission.plan``, ``mission.waypoints`` and, when the run has a
  ``flight.parquet``, ``flight.tlog`` (``uavrelay validate``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from planner.trajectory import Trajectory
from planner.waypoints import WaypointPlan, thin_trajectory

from .mission_file import write_mission, write_plan, write_waypoints
from .mission_items import Flavour, Mission, mission_from_plan
from .tlog import write_tlog

__all__ = ["MissionExport", "mission_from_trajectory", "export_mission", "write_run_outputs"]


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
                   bank_limit_deg: float = 30.0, tolerance_m: float = 10.0) -> MissionExport:
    """Write the trajectory's mission as ``format`` ('plan' or 'waypoints') to ``out_path``."""
    exp = mission_from_trajectory(traj, flavour=flavour, takeoff=takeoff, loop=loop,
                                  bank_limit_deg=bank_limit_deg, tolerance_m=tolerance_m)
    path = write_mission(exp.mission, out_path, format=format)
    return MissionExport(exp.mission, exp.plan, (Path(path),))


def write_run_outputs(run_dir: str | Path, traj: Trajectory | str | Path | None = None, *,
                      flavour: Flavour | str = Flavour.ARDUPILOT, takeoff: bool = False, loop: bool = True,
                      bank_limit_deg: float = 30.0, tolerance_m: float = 10.0) -> MissionExport:
    """Write ``mission.plan``, ``mission.waypoints`` and (if ``flight.parquet`` exists)
    ``flight.tlog`` into a run directory. ``traj`` defaults to ``run_dir/trajectory.json``."""
    d = Path(run_dir)
    exp = mission_from_trajectory(traj if traj is not None else d / "trajectory.json", flavour=flavour, takeoff=takeoff,
                                  loop=loop, bank_limit_deg=bank_limit_deg, tolerance_m=tolerance_m)
    paths = [d / "mission.plan", d / "mission.waypoints"]
    write_plan(exp.mission, paths[0])
    write_waypoints(exp.mission, paths[1])
    if (d / "flight.parquet").exists():
        write_tlog(d / "flight.parquet", d / "flight.tlog", mission=exp.mission, home=exp.mission.planned_home)
        paths.append(d / "flight.tlog")
    return MissionExport(exp.mission, exp.plan, tuple(paths))
