"""The wiring of a run: plan, then (later stages) fly, export, record. No physics lives here."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from planner.files import atomic_write_text
from planner.scenario import Scenario, scenario_to_toml
from planner.trajectory import IterationRecord, Trajectory

from .summary import bound_entry, plan_entry, write_summary

__all__ = ["ALGORITHMS", "DEFAULT_ALGORITHMS", "PlanRun", "run_plan", "Reporter", "UnknownAlgorithmError"]


class UnknownAlgorithmError(ValueError):
    """An algorithm name that uavrelay does not know."""


class Reporter:
    """Progress sink; the CLI passes one that draws on stderr, tests pass this silent one."""

    def start(self, name: str, total: int | None = None) -> None:  # noqa: D401 - interface
        pass

    def iteration(self, name: str, record: IterationRecord) -> None:
        pass

    def done(self, name: str, message: str) -> None:
        pass

    def note(self, message: str) -> None:
        pass


def _optimal_powers(scenario: Scenario, q_m):
    """P1 for a fixed trajectory, in the (p_b, p_u, zeta) form the geometric baselines take."""
    from planner.power_step import solve_power_step

    sol = solve_power_step(scenario, q_m)
    return sol.p_b_W, sol.p_u_W, sol.zeta


def _algorithm(name: str) -> Callable[[Scenario, Callable[[IterationRecord], None]], Trajectory]:
    def run(scenario: Scenario, progress: Callable[[IterationRecord], None]) -> Trajectory:
        from planner import algorithms

        return getattr(algorithms, name)(scenario, progress=progress)

    return run


def _geometric(module: str, function: str) -> Callable[[Scenario, Callable[[IterationRecord], None]], Trajectory]:
    def run(scenario: Scenario, progress: Callable[[IterationRecord], None]) -> Trajectory:
        import importlib

        fn = getattr(importlib.import_module(f"planner.{module}"), function)
        return fn(scenario, power_step=_optimal_powers)

    return run


#: Every plan uavrelay computes, by the name it has in ``plans/NAME.json`` and ``summary.json``.
ALGORITHMS: dict[str, Callable[[Scenario, Callable[[IterationRecord], None]], Trajectory]] = {
    "algorithm1": _algorithm("algorithm1"),
    "algorithm2": _algorithm("algorithm2"),
    "non_robust": _algorithm("non_robust"),
    "zeng_ee": _algorithm("zeng_ee"),
    "circular": _geometric("circular", "circular_plan"),
    "out_and_back": _geometric("out_and_back", "out_and_back_plan"),
}
DEFAULT_ALGORITHMS = tuple(ALGORITHMS)


@dataclass
class PlanRun:
    """What the planning stage produced: the plans, by name, and the summary parts."""

    scenario: Scenario
    plans: dict[str, Trajectory] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)


def run_plan(scenario: Scenario, out_dir: str | Path, algorithms: tuple[str, ...] = DEFAULT_ALGORITHMS,
             reporter: Reporter | None = None) -> PlanRun:
    """Plan every requested algorithm and write the run directory's planning files.

    Writes ``scenario.toml`` first, then each ``plans/NAME.json`` as soon as it is computed
    (a later failure loses nothing already written), ``trajectory.json`` (Algorithm 1) and
    ``summary.json`` (``plans`` and ``bound``).
    """
    unknown = [a for a in algorithms if a not in ALGORITHMS]
    if unknown:
        raise UnknownAlgorithmError(f"unknown algorithm '{unknown[0]}': choose from {', '.join(ALGORITHMS)}")
    from planner.bound import ee_upper_bound

    rep = reporter or Reporter()
    out = Path(out_dir)
    atomic_write_text(out / "scenario.toml", scenario_to_toml(scenario))

    run = PlanRun(scenario)
    t0 = time.perf_counter()
    bound = ee_upper_bound(scenario)
    run.summary["bound"] = bound_entry(bound)
    rep.note(f"bound: best worst-case secrecy {bound.secrecy_se_max:.3f} bit/s/Hz, EE <= {bound.ee_max_bit_per_J:.0f} bit/J "
             f"({time.perf_counter() - t0:.1f} s)")
    run.summary["plans"] = {}
    for name in algorithms:
        rep.start(name)
        traj = ALGORITHMS[name](scenario, lambda rec, _n=name: rep.iteration(_n, rec))
        traj.save(out / "plans" / f"{name}.json")
        if name == "algorithm1":
            traj.save(out / "trajectory.json")
        run.plans[name] = traj
        entry = plan_entry(traj, ee_max_bit_per_J=bound.ee_max_bit_per_J)
        run.summary["plans"][name] = entry
        write_summary(out / "summary.json", run.summary)
        rep.done(name, f"EE {entry['ee_bit_per_J']:.1f} bit/J, {entry['iterations']} iterations, "
                       f"{entry['seconds']:.1f} s, {'converged' if entry['converged'] else 'NOT converged: ' + entry['status']}")
    return run
