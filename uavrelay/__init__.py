"""uavrelay: plan, fly and check energy-efficient secure UAV relay trajectories.

The Python API in four calls (each returns the typed results the command line writes out)::

    import uavrelay

    scenario = uavrelay.load_scenario("paper")                   # a preset or a TOML file
    run = uavrelay.plan(scenario, ["circular"], "runs/api")      # plans/NAME.json, summary.json
    flight = uavrelay.fly(run.plans["circular"], aircraft="paper_uav")   # a JSBSim flight
    print(flight.status, flight.measured_energy_J["thrust_power"])

:func:`validate` is the whole job of ``uavrelay validate`` (plan, identify, fly every plan on every
airframe, report). The packages underneath are ``planner`` (the optimiser, no simulator),
``flight_sim`` (JSBSim flights and energy), ``mavlink_bridge`` (missions, telemetry, Rerun), and
this one (the command line, the pipeline's wiring, the report). Imports are lazy, so that
``uavrelay --help`` does not load cvxpy or JSBSim.
"""

from __future__ import annotations

from importlib import metadata as _metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

if TYPE_CHECKING:
    from flight_sim.fly import FlightResult
    from planner.scenario import Scenario
    from planner.trajectory import Trajectory

    from .pipeline import PlanRun, ValidateRun

__all__ = ["__version__", "load_scenario", "plan", "fly", "validate"]

try:
    __version__ = _metadata.version("uavrelay")
except _metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"


def load_scenario(name_or_path: str | Path) -> "Scenario":
    """A validated scenario from a preset name (``paper``, ``zeng2017``) or a TOML file
    (:func:`planner.scenario.load_scenario`; raises :class:`planner.scenario.ScenarioError`)."""
    from planner.scenario import load_scenario as _load

    return _load(name_or_path)


def plan(scenario: "Scenario | str", algorithms: Sequence[str] | None = None, out_dir: str | Path | None = None, *,
         jobs: int = 2, cache: bool = True) -> "PlanRun":
    """Plan ``algorithms`` (default: all of ``uavrelay plan``) for ``scenario`` into ``out_dir``
    (default ``runs/SCENARIO_NAME``), as ``uavrelay plan`` does; returns the plans by name and
    the summary (:func:`uavrelay.pipeline.run_plan`)."""
    from .pipeline import DEFAULT_ALGORITHMS, run_plan

    s = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    out = Path(out_dir) if out_dir is not None else Path("runs") / s.name
    return run_plan(s, out, tuple(algorithms or DEFAULT_ALGORITHMS), jobs=jobs, cache=cache)


def fly(trajectory: "Trajectory", aircraft: str = "paper_uav", mode: str = "tracking", **options: Any) -> "FlightResult":
    """Fly a plan in JSBSim (:func:`flight_sim.fly.fly`: ``laps``, ``wind_ned_mps``,
    ``turbulence_seed``, ... as keywords); a failed flight is a result whose ``status`` says why."""
    from flight_sim.fly import fly as _fly

    return _fly(trajectory, aircraft=aircraft, mode=mode, **options)


def validate(scenario: "Scenario | str" = "paper", out_dir: str | Path | None = None, **options: Any) -> "ValidateRun":
    """The main job, ``uavrelay validate`` (:func:`uavrelay.pipeline.run_validate`; ``aircraft``,
    ``jobs``, ``cache``, ``options`` as keywords), into ``out_dir`` (default ``runs/SCENARIO_NAME``)."""
    from .pipeline import run_validate

    s = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    out = Path(out_dir) if out_dir is not None else Path("runs") / s.name
    return run_validate(s, out, **options)
