"""The wiring of a run: plan, identify, fly, compare, export, record. No physics lives here."""

from __future__ import annotations

import time
from concurrent.futures import Executor
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, Callable, Iterator

from planner.algorithms import algorithm1, algorithm2, non_robust, zeng_ee
from planner.circular import circular_plan
from planner.errors import InputError
from planner.out_and_back import out_and_back_plan
from planner.power_step import solve_power_step
from planner.scenario import Scenario
from planner.trajectory import IterationRecord, Trajectory
from mavlink_bridge.run_directory import PRIMARY_FLIGHT, PRIMARY_PLAN, RunContents, RunDirectory, in_run_order

from flight_sim.validation import FlightEntry, Ranking
from mavlink_bridge.run_summary import CalibrationFit, CalibrationRecord, PlanEntry, ReplanRecord, RunSummary

from .summary import bound_entry, plan_entry

__all__ = ["ALGORITHMS", "DEFAULT_ALGORITHMS", "PlanRun", "run_plan", "Reporter", "UnknownAlgorithmError"]


@contextmanager
def claimed(out: str | Path | RunDirectory, command: str, force: bool = False) -> Iterator[RunDirectory]:
    """The run directory a stage writes: ``out`` itself when a caller already claimed it (validate
    passes its directory to :func:`run_plan`), else ``out`` claimed for ``command``
    (:meth:`mavlink_bridge.run_directory.RunDirectory.claim`: locked, never mixing two runs)."""
    if isinstance(out, RunDirectory):
        yield out
        return
    with RunDirectory.claim(out, command, force=force) as run_dir:
        yield run_dir


class UnknownAlgorithmError(InputError):
    """An algorithm name that uavrelay does not know."""


class Reporter:
    """Progress sink; the CLI passes one that draws on stderr, tests pass this silent one."""

    def start(self, name: str, total: int | None = None) -> None:
        pass

    def iteration(self, name: str, record: IterationRecord) -> None:
        pass

    def done(self, name: str, message: str) -> None:
        pass

    def note(self, message: str) -> None:
        pass


def _optimal_powers(scenario: Scenario, q_m):
    """P1 for a fixed trajectory, in the (p_b, p_u, zeta) form the geometric baselines take."""
    sol = solve_power_step(scenario, q_m)
    return sol.p_b_W, sol.p_u_W, sol.zeta


#: Every plan uavrelay computes, by the name it has in ``plans/NAME.json`` and ``summary.json``.
#: Module-level functions and partials of them, so that independent plans can run in worker processes.
ALGORITHMS: dict[str, Callable[[Scenario], Trajectory]] = {
    "algorithm1": algorithm1,
    "algorithm2": algorithm2,
    "non_robust": non_robust,
    "zeng_ee": zeng_ee,
    "circular": partial(circular_plan, power_step=_optimal_powers),
    "out_and_back": partial(out_and_back_plan, power_step=_optimal_powers),
}
DEFAULT_ALGORITHMS = tuple(ALGORITHMS)
DEFAULT_JOBS = 2


@dataclass
class PlanRun:
    """What the planning stage produced: the plans, by name, and the summary (``bound``, ``plans``,
    ``planning_wall_seconds``)."""

    scenario: Scenario
    plans: dict[str, Trajectory] = field(default_factory=dict)
    summary: RunSummary = field(default_factory=RunSummary)


def run_plan(scenario: Scenario, out_dir: str | Path | RunDirectory, algorithms: tuple[str, ...] = DEFAULT_ALGORITHMS,
             reporter: Reporter | None = None, *, jobs: int = DEFAULT_JOBS,
             extra: dict[str, tuple[Callable[[Scenario], Trajectory], Scenario]] | None = None,
             cache: bool = True, executor: Executor | None = None, force: bool = False) -> PlanRun:
    """Plan every requested algorithm (and ``extra`` name -> (function, scenario) tasks) in ``jobs``
    worker processes, or on ``executor`` when given (:func:`planner.parallel.plan_in_parallel`; the
    CLI passes :class:`uavrelay.engine.DaskExecutor`), and write the run directory's planning files.

    Writes ``scenario.toml`` first, then each ``plans/NAME.json`` as soon as it is computed
    (a later failure loses nothing already written), ``trajectory.json`` (Algorithm 1) and
    ``summary.json`` (``plans`` and ``bound``). Plans are judged by the evaluator under their own
    scenario (for ``non_robust``: the true one).

    With ``cache`` (the default; ``--no-cache`` turns it off) each task is first looked up in the
    plan cache (:mod:`planner.plan_cache`: keyed by its scenario, name, function and options and the
    planner's code); only misses go to the workers, and each is stored when done. A plan's summary
    entry says ``"cached": true`` when it came from the cache; its ``seconds`` is then the original
    planning time, not the time of this run.

    ``out_dir`` is claimed for ``plan`` (:func:`claimed`; ``force`` replaces another command's run).
    """
    unknown = [a for a in algorithms if a not in ALGORITHMS]
    if unknown:
        raise UnknownAlgorithmError(f"unknown algorithm '{unknown[0]}': choose from {', '.join(ALGORITHMS)}")
    with claimed(out_dir, "plan", force) as run_dir:
        return _plan_into(run_dir, scenario, algorithms, reporter, jobs=jobs, extra=extra, cache=cache, executor=executor)


def _plan_into(out: RunDirectory, scenario: Scenario, algorithms: tuple[str, ...], reporter: Reporter | None, *, jobs: int,
               extra: dict[str, tuple[Callable[[Scenario], Trajectory], Scenario]] | None, cache: bool,
               executor: Executor | None) -> PlanRun:
    from planner.bound import ee_upper_bound
    from planner.parallel import plan_in_parallel
    from planner.plan_cache import PlanCache, PlanCacheError, plan_key

    rep = reporter or Reporter()
    out.write_scenario(scenario)

    run = PlanRun(scenario)
    t0 = time.perf_counter()
    bound = ee_upper_bound(scenario)
    plan_entries: dict[str, Any] = {}
    run.summary = RunSummary(bound=bound_entry(bound), plans=plan_entries)
    rep.note(f"bound: best worst-case secrecy {bound.secrecy_se_max:.3f} bit/s/Hz, EE <= {bound.ee_max_bit_per_J:.0f} bit/J "
             f"({time.perf_counter() - t0:.1f} s)")
    tasks = {name: (ALGORITHMS[name], scenario) for name in algorithms}
    tasks.update(extra or {})
    store, keys, hits = (PlanCache() if cache else None), {}, {}
    for name, (fn, task_scenario) in (tasks.items() if store is not None else ()):
        try:
            keys[name] = plan_key(name, fn, task_scenario)
        except PlanCacheError as exc:
            rep.note(f"{exc}: planning {name} without the cache")
            continue
        if (hit := store.get(keys[name])) is not None:
            hits[name] = hit
    # The extra tasks (validate's flight-aware plans: the most SCA iterations) are submitted first,
    # so that the workers end together instead of one long plan running alone at the end.
    misses = {name: task for name, task in sorted(tasks.items(), key=lambda kv: kv[0] not in (extra or {}))
              if name not in hits}
    if misses:
        rep.start(f"planning {', '.join(misses)} " + ("on the engine" if executor is not None
                                                       else f"in {min(jobs, len(misses))} worker process(es)"))
    planned = {}

    def finished(name: str, traj: Trajectory, cached: bool) -> None:
        traj = traj.replace(algorithm=name)
        out.write_plan(name, traj, primary=name == PRIMARY_PLAN)
        if store is not None and not cached and name in keys:
            try:
                store.put(keys[name], traj)
            except OSError as exc:
                rep.note(f"plan cache: could not store {name} in {store.directory}: {exc}")
        planned[name] = traj
        entry = plan_entry(traj, ee_max_bit_per_J=bound.ee_max_bit_per_J if name in algorithms else None, cached=cached)
        plan_entries[name] = entry
        out.write_summary(replace(run.summary, plans=dict(plan_entries)))
        rep.done(name, (f"cached {keys[name][:12]}: " if cached else "")
                 + f"EE {entry.metrics.ee_bit_per_J:.1f} bit/J, {entry.iterations} iterations, "
                   f"{entry.seconds:.1f} s{' when planned' if cached else ''}, "
                   f"{'converged' if entry.converged else 'NOT converged: ' + entry.status}")

    for name, traj in hits.items():
        finished(name, traj, cached=True)
    for name, traj in plan_in_parallel(misses, jobs, executor=executor):
        finished(name, traj, cached=False)
        if len(planned) < len(tasks):
            rep.start(f"planning: {len(planned)}/{len(tasks)} done, waiting for "
                      f"{', '.join(n for n in tasks if n not in planned)}")
    run.plans = {name: planned[name] for name in tasks}  # in the order asked for
    # in the order asked for; planning_wall_seconds: bound, cache look-ups and planning
    run.summary = replace(run.summary, plans={name: plan_entries[name] for name in tasks},
                          planning_wall_seconds=time.perf_counter() - t0)
    out.write_summary(run.summary)
    rep.note(f"planning: {len(planned)} plans ({len(hits)} from the cache) in {run.summary.planning_wall_seconds:.1f} s")
    return run


# --------------------------------------------------------------------------------------------
# uavrelay validate: plan, identify the airframes, fly every plan on each in both modes, compare.
# PRIMARY_PLAN (algorithm1) is the run directory's primary plan (mavlink_bridge.run_directory).


def flight_aware_plan_name(aircraft: str) -> str:
    """The flight-aware plan of an airframe, ``flight_aware_<airframe>`` (CONTRACT.md)."""
    return f"flight_aware_{aircraft}"

PRIMARY_AIRCRAFT = "paper_uav"
PRIMARY_MODE = "tracking"
DEFAULT_AIRCRAFT = ("paper_uav", "aerosonde")
MODES = ("tracking", "mission")


@dataclass(frozen=True)
class FlightOptions:
    """Wind and turbulence for every flight of a run (steady NED wind [m/s], Dryden seed)."""

    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_seed: int | None = None


@dataclass
class ValidateRun:
    """What ``uavrelay validate`` produced; ``failed`` lists the flights that did not finish."""

    plan: PlanRun
    summary: RunSummary
    failed: list[str]
    out_dir: Path


def run_validate(scenario: Scenario, out_dir: str | Path, *, aircraft: tuple[str, ...] = DEFAULT_AIRCRAFT,
                 algorithms: tuple[str, ...] = DEFAULT_ALGORITHMS, options: FlightOptions = FlightOptions(),
                 reporter: Reporter | None = None, jobs: int = DEFAULT_JOBS, cache: bool = True,
                 executor: Executor | None = None, force: bool = False) -> ValidateRun:
    """The main job (CONTRACT.md ``uavrelay validate``), writing the whole run directory.

    1. identify each airframe's c1, c2 and stall speed from JSBSim trims;
    2. plan every algorithm (:func:`run_plan`, in ``jobs`` worker processes; from the plan cache
       unless ``cache`` is False);
    3. fly every plan on every airframe in tracking and mission mode, with the energy breakdown,
       the stall check of the plan against the airframe and the timing error;
    4. for every airframe, plan Algorithm 1 flight-aware: no free braking (``eta = 0``), its
       identified c1, c2 and mass, ``v_min`` = 1.3 x its stall speed, ``a_max`` from its bank
       limit, the scenario's wind (``plans/flight_aware_AIRCRAFT.json``), and fly that on it too;
    5. rank the plans by EE as modelled and as flown, per airframe and mode;
    6. export the mission and telemetry log, the Rerun recording, the figures and the report.

    A failed flight is recorded with its reason and the run goes on; nothing written is lost.
    ``summary.json`` gains ``wall_seconds`` (this call, imports and outputs included) and
    ``planning_wall_seconds`` (:func:`run_plan`'s share of it). ``out_dir`` is claimed for
    ``validate`` (:func:`claimed`; ``force`` replaces another command's run).
    """
    with claimed(out_dir, "validate", force) as run_dir:
        return _validate_into(run_dir, scenario, aircraft=aircraft, algorithms=algorithms, options=options,
                              reporter=reporter, jobs=jobs, cache=cache, executor=executor)


def _validate_into(out: RunDirectory, scenario: Scenario, *, aircraft: tuple[str, ...], algorithms: tuple[str, ...],
                   options: FlightOptions, reporter: Reporter | None, jobs: int, cache: bool,
                   executor: Executor | None) -> ValidateRun:
    t_run = time.perf_counter()
    from flight_sim.fly import fly
    from flight_sim.identify import identify
    from flight_sim.validation import airframe_scenario, ee_ranking

    rep = reporter or Reporter()
    if PRIMARY_PLAN not in algorithms:
        algorithms = (PRIMARY_PLAN, *algorithms)

    idents = {}
    for name in aircraft:
        t0 = time.perf_counter()
        idents[name] = identify(name)
        i = idents[name]
        rep.note(f"identified {name}: c1 = {i.c1:.4g} kg/m, c2 = {i.c2:.4g} kg m^3/s^4, stall {i.stall_speed_mps:.1f} m/s "
                 f"({time.perf_counter() - t0:.1f} s)")

    # Every airframe also flies its own flight-aware Algorithm 1 plan (CONTRACT.md "Flight-aware plans").
    replans: dict[str, tuple[str, Scenario]] = {}
    replanned: dict[str, ReplanRecord] = {}
    for name in aircraft:
        try:
            replans[name] = (flight_aware_plan_name(name), airframe_scenario(scenario, idents[name], recovery_efficiency=0.0))
        except ValueError as exc:
            rep.note(f"no flight-aware plan for {name}: {exc}")
            replanned[name] = ReplanRecord(status=f"failed: {exc}")
    plan_run = run_plan(scenario, out, algorithms, rep, jobs=jobs, cache=cache, executor=executor,
                        extra={plan_name: (algorithm1, own) for plan_name, own in replans.values()})
    # How hard each airframe's plans brake against what its drag alone can shed.
    from flight_sim.validation import DragFit, ElectricalFit, ThrustFit, deceleration_profile
    from mavlink_bridge.run_summary import AirframeRecord

    for name, (plan_name, own) in replans.items():
        i = idents[name]
        replanned[name] = ReplanRecord(
            plan=plan_name, scenario=own.name, c1_kg_per_m=own.c1_kg_per_m, c2_kg_m3_per_s4=own.c2_kg_m3_per_s4,
            v_min_mps=own.v_min_mps, v_max_mps=own.v_max_mps, a_max_mps2=own.a_max_mps2, mass_kg=own.mass_kg,
            eta=own.recovery_efficiency, wind_en_mps=tuple(own.wind_en_mps),
            deceleration={p: deceleration_profile(plan_run.plans[p], i.coefficients, i.mass_kg) for p in (PRIMARY_PLAN, plan_name)})
    summary = replace(plan_run.summary, replanned=replanned, airframes={
        name: AirframeRecord(DragFit.of(i), ThrustFit.of(i), ElectricalFit.of(i), i.mass_kg) for name, i in idents.items()})

    # Which plans fly on which airframe: every plan of the scenario, plus the airframe's own re-plan.
    base_plans = {name: plan_run.plans[name] for name in algorithms}
    plans_for: dict[str, dict[str, Trajectory]] = {name: dict(base_plans) for name in aircraft}
    for name, (plan_name, _) in replans.items():
        plans_for[name][plan_name] = plan_run.plans[plan_name]

    entries: list[FlightEntry] = []
    failed: list[str] = []
    rankings: dict[str, Ranking] = {}
    primary_entry: FlightEntry | None = None
    logs: dict[str, Any] = {}  # name -> flight log, as the recording names them (PRIMARY_FLIGHT: the primary)
    total = sum(len(p) for p in plans_for.values()) * len(MODES)
    done = 0
    wind_ned = flight_wind_ned_mps(scenario, options)
    for name in aircraft:
        ident = idents[name]
        for mode in MODES:
            results = {}
            for plan_name, traj in plans_for[name].items():
                done += 1
                rep.start(f"flight {done}/{total}: {plan_name} on {name}, {mode} mode")
                res = fly(traj, aircraft=name, mode=mode, wind_ned_mps=wind_ned,
                          turbulence_seed=options.turbulence_seed, identified=ident.coefficients)
                results[plan_name] = res
                entry = flight_summary(res, traj, plan_name, ident)
                primary = (plan_name, name, mode) == (PRIMARY_PLAN, PRIMARY_AIRCRAFT, PRIMARY_MODE)
                res.log.save(out.flight_path(entry.name, primary=primary))
                logs[PRIMARY_FLIGHT if primary else entry.name] = res.log
                if primary:
                    primary_entry = entry
                entries.append(entry)
                if not res.finished:  # a flight not tracked is measured and reported, not failed
                    failed.append(f"{entry.name} ({res.status})")
                rep.done(entry.name, _flight_line(entry))
            rankings[f"{name}-{mode}"] = ee_ranking(plans_for[name], results)
            summary = replace(summary, rankings=dict(rankings), flight=primary_entry, flights=tuple(entries))
            out.write_summary(summary)
    if summary.flight is None and entries:
        summary = replace(summary, flight=entries[0])
    summary = replace(summary, rankings=rankings)  # an empty map when nothing flew
    out.write_summary(summary)

    from mavlink_bridge import write_run_outputs as write_mavlink_outputs

    # mission_energy.csv from the first airframe's identified electrical power (the mission is the primary plan's)
    exported = write_mavlink_outputs(out, plan_run.plans[PRIMARY_PLAN], flight=logs.get(PRIMARY_FLIGHT),
                                     energy_model=idents[aircraft[0]].electrical if aircraft else None)
    rep.note(f"mission: {len(exported.mission.items)} items; wrote " + ", ".join(p.name for p in exported.paths))
    from .report import write_run_outputs as write_looking_outputs

    contents = RunContents(scenario, in_run_order(plan_run.plans, PRIMARY_PLAN), in_run_order(logs, PRIMARY_FLIGHT), summary)
    looked = write_looking_outputs(out, contents, primary=PRIMARY_PLAN)
    rep.note(f"recording, {len(looked.figures)} figures and report.md written "
             f"({looked.recording_s + looked.figures_s + looked.report_s:.1f} s)")
    summary = replace(summary, wall_seconds=time.perf_counter() - t_run)  # the whole run, outputs included
    out.write_summary(summary)
    return ValidateRun(plan_run, summary, failed, out.root)


def flight_wind_ned_mps(scenario: Scenario, options: FlightOptions = FlightOptions()) -> tuple[float, float, float]:
    """The steady wind [north, east, down] [m/s] the flights of ``scenario`` fly in: the wind its
    plans were made for (``scenario.wind_en_mps``), unless ``options`` asks for another (any
    non-zero ``options.wind_ned_mps`` wins)."""
    wind_ned = options.wind_ned_mps
    if scenario.has_wind and not any(wind_ned):
        wind_ned = (scenario.wind_en_mps[1], scenario.wind_en_mps[0], 0.0)
    return wind_ned


def flight_summary(res: Any, traj: Trajectory, plan_name: str, ident: Any) -> FlightEntry:
    """A finished flight's summary entry (CONTRACT.md ``flight`` keys), with its energy breakdown
    (none for a flight that failed or logged too little) and the plan's stall check against the
    airframe's identified stall speed."""
    from flight_sim.validation import ValidationError, energy_breakdown, flight_entry, stall_check

    try:
        breakdown = energy_breakdown(res, traj.scenario, identified=ident.coefficients) if res.finished else None
    except ValidationError:
        breakdown = None
    return flight_entry(res, plan_name, res.aircraft, res.mode, identification=ident, breakdown=breakdown,
                        stall=stall_check(traj, ident.stall_speed_mps), scenario=traj.scenario)


def _flight_line(entry: FlightEntry) -> str:
    if entry.status != "ok":
        return entry.status
    measured = entry.measured_energy_J["thrust_power"]
    return (f"track {entry.track_error_rms_m:.1f} m RMS, thrust work {measured / 1e3:.1f} kJ, "
            f"model {entry.model_energy_J / 1e3:.1f} kJ ({entry.energy_error_pct:+.1f} %), "
            f"floored {entry.model_energy_floored_J / 1e3:.1f} kJ ({entry.energy_error_floored_pct:+.1f} %)"
            + (f", own model (eta {entry.own_model_eta:g}) {entry.own_model_error_pct:+.1f} %"
               if entry.own_model_error_pct is not None and entry.own_model_eta != 1.0 else ""))


# --------------------------------------------------------------------------------------------
# uavrelay fly: one saved trajectory or mission file, one airframe.

MISSION_SUFFIXES = (".plan", ".waypoints", ".txt")


def load_flight_source(source: str | Path, scenario: Scenario) -> tuple[Trajectory, Any]:
    """A trajectory JSON file -> (plan, None); a mission file -> (its reference schedule, its waypoints).

    A mission file's waypoints are read around its own planned home; ``scenario`` supplies what
    a mission does not carry (the energy model's c1, c2, mass, the slot length).
    """
    path = Path(source)
    if path.suffix.lower() not in MISSION_SUFFIXES:
        return Trajectory.load(path), None
    from mavlink_bridge import read_mission
    from mavlink_bridge.mission_items import waypoint_plan_from_mission
    from planner.waypoints import reference_trajectory

    mission = read_mission(path)
    scenario = scenario.with_changes(home=mission.planned_home)
    plan = waypoint_plan_from_mission(mission, home=scenario.home, g_mps2=scenario.g_mps2)
    return reference_trajectory(plan, scenario, algorithm=path.stem), plan


def run_fly(source: str | Path, out_dir: str | Path, *, aircraft: str = PRIMARY_AIRCRAFT, mode: str | None = None,
            scenario: Scenario | None = None, laps: int = 1, options: FlightOptions = FlightOptions(),
            braking: str = "speed_brake", reporter: Reporter | None = None, force: bool = False) -> dict[str, Any]:
    """Fly one trajectory or mission file; write ``flight.parquet`` and ``flight.json`` (its
    CONTRACT.md ``flight`` entry) into ``out_dir``; return the entry.

    ``mode`` defaults to tracking for a trajectory and mission for a mission file. ``out_dir`` is
    claimed for ``fly`` (:func:`claimed`) before the flight starts.
    """
    from planner.scenario import load_scenario

    rep = reporter or Reporter()
    traj, waypoints = load_flight_source(source, scenario or load_scenario("paper"))
    with claimed(out_dir, "fly", force) as out:
        return _fly_into(out, traj, waypoints, Path(source).name, aircraft=aircraft, mode=mode, laps=laps,
                         options=options, braking=braking, reporter=rep)


def _fly_into(out: RunDirectory, traj: Trajectory, waypoints: Any, source_name: str, *, aircraft: str, mode: str | None,
              laps: int, options: FlightOptions, braking: str, reporter: Reporter) -> FlightEntry:
    from flight_sim.fly import fly
    from flight_sim.identify import identify

    rep = reporter
    mode = mode or ("mission" if waypoints is not None else "tracking")
    ident = identify(aircraft)
    rep.start(f"flying {source_name} on {aircraft}, {mode} mode")
    res = fly(traj, aircraft=aircraft, mode=mode, waypoints=waypoints, laps=laps, wind_ned_mps=options.wind_ned_mps,
              turbulence_seed=options.turbulence_seed, identified=ident.coefficients, braking=braking)
    entry = flight_summary(res, traj, traj.algorithm, ident)
    res.log.save(out.flight_log_path)
    import json

    from planner.records import to_json

    out.write_text(out.flight_entry_path, json.dumps(to_json(entry), indent=1))
    rep.done(entry.name, _flight_line(entry))
    return entry


# --------------------------------------------------------------------------------------------
# uavrelay calibrate: plan -> fly -> identify from the flight log -> re-plan, until the flown EE settles.

DEFAULT_CALIBRATION_ITERATIONS = 4
#: The loop has settled when the flown EE changes by less than this (relative) between iterations.
CALIBRATION_TOL = 0.01


@dataclass
class CalibrateRun:
    """What ``uavrelay calibrate`` produced: the iterations (CONTRACT.md ``summary.calibration``)."""

    iterations: tuple[CalibrationRecord, ...]
    converged: bool
    summary: RunSummary
    out_dir: Path


def run_calibrate(scenario: Scenario, out_dir: str | Path, *, aircraft: str = "aerosonde",
                  iterations: int = DEFAULT_CALIBRATION_ITERATIONS, mode: str = PRIMARY_MODE,
                  options: FlightOptions = FlightOptions(), reporter: Reporter | None = None,
                  force: bool = False) -> CalibrateRun:
    """The calibration loop of the flight-aware planning issue, writing a run directory.

    Iteration k plans Algorithm 1 flight-aware for ``aircraft`` (``eta = 0``, its stall speed,
    speed and bank limits and mass from :func:`flight_sim.identify.identify`) with the energy
    coefficients ``c1_k, c2_k`` (k = 0: the scenario's, e.g. the paper's), warm-started from the
    previous iteration's plan; flies it (``mode``); fits c1, c2 to the flight's own log
    (:func:`flight_sim.log_fit.fit_log`, the thrust-power fit: the kinetic and potential power
    removed exactly), which become ``c1_{k+1}, c2_{k+1}``. It stops when the flown EE changes by
    less than :data:`CALIBRATION_TOL` between iterations, or after ``iterations``. Each
    iteration's coefficients, plan EE (under its own model), flown EE (worst-case secrecy on the
    flown path over the positive thrust work, :func:`flight_sim.validation.supplied_energy_J`), the
    own model's error against the measured thrust work that matches it (eta = 0: the positive)
    and the fitted coefficients go to ``summary.json`` ``calibration`` and ``report.md``.
    A flight that fails or a log the fit cannot use ends the loop with that iteration's status.
    ``out_dir`` is claimed for ``calibrate`` (:func:`claimed`).
    """
    if iterations < 1:
        raise InputError(f"calibrate: iterations = {iterations!r}, expected >= 1")
    with claimed(out_dir, "calibrate", force) as out:
        return _calibrate_into(out, scenario, aircraft=aircraft, iterations=iterations, mode=mode, options=options,
                               reporter=reporter)


def _calibrate_into(out: RunDirectory, scenario: Scenario, *, aircraft: str, iterations: int, mode: str,
                    options: FlightOptions, reporter: Reporter | None) -> CalibrateRun:
    from flight_sim.fly import fly
    from flight_sim.identify import identify
    from flight_sim.log_fit import LogFitError, fit_log, read_parquet_series
    from flight_sim.validation import airframe_scenario, flight_entry, flown_secrecy_bits, supplied_energy_J

    rep = reporter or Reporter()
    t_run = time.perf_counter()
    ident = identify(aircraft)
    out.write_scenario(scenario)
    c1, c2 = scenario.c1_kg_per_m, scenario.c2_kg_m3_per_s4
    plans: dict[str, PlanEntry] = {}
    flights: list[FlightEntry] = []
    records: list[CalibrationRecord] = []
    summary = RunSummary(scenario=scenario.name, aircraft=aircraft, mode=mode, plans={}, flights=(), calibration=())

    def written(record: CalibrationRecord) -> RunSummary:
        """The summary with this iteration's record (replacing its earlier form), written."""
        if records and records[-1].iteration == record.iteration:
            records.pop()
        records.append(record)
        new = replace(summary, plans=dict(plans), flights=tuple(flights), calibration=tuple(records))
        out.write_summary(new)
        return new

    previous: Trajectory | None = None
    converged = False
    for k in range(iterations):
        own = airframe_scenario(scenario, ident, recovery_efficiency=0.0).with_changes(
            name=f"{scenario.name}-{aircraft}-calibration{k}", c1_kg_per_m=float(c1), c2_kg_m3_per_s4=float(c2))
        name = f"calibration_{k}"
        rep.start(f"calibration {k + 1}/{iterations}: planning with c1 = {c1:.4g}, c2 = {c2:.4g}")
        plan = algorithm1(own, initial=previous).replace(algorithm=name)
        out.write_plan(name, plan)
        plans[name] = plan_entry(plan)
        rep.start(f"calibration {k + 1}/{iterations}: flying {name} on {aircraft}, {mode} mode")
        res = fly(plan, aircraft=aircraft, mode=mode, wind_ned_mps=options.wind_ned_mps,
                  turbulence_seed=options.turbulence_seed, identified=ident.coefficients)
        entry = flight_entry(res, name, aircraft, mode, identification=ident, scenario=own)
        log_path = out.flight_path(entry.name)
        res.log.save(log_path)
        flights.append(entry)
        flown_ee = (flown_secrecy_bits(plan, res) / supplied_energy_J(res)
                    if res.ok and supplied_energy_J(res) > 0 else None)
        status = res.status
        try:
            fit = fit_log(read_parquet_series(log_path), mass_kg=ident.mass_kg, gravity_mps2=ident.gravity_mps2,
                          mass_source="airframe") if res.ok else None
        except LogFitError as exc:
            status = f"failed: log fit: {exc}"
            fit = None
        record = CalibrationRecord(
            iteration=k, c1_kg_per_m=float(c1), c2_kg_m3_per_s4=float(c2), plan_ee_bit_per_J=plans[name].metrics.ee_bit_per_J,
            plan_iterations=plan.iterations, plan_seconds=plan.seconds, status=status,
            track_error_rms_m=res.track_error_rms_m, flown_ee_bit_per_J=flown_ee,
            own_model_error_pct=entry.own_model_error_pct, fitted=None)
        summary = written(record)
        if fit is None or fit.thrust is None or flown_ee is None:
            rep.note(f"calibration stopped at iteration {k}: {record.status}")
            break
        record = replace(record, fitted=CalibrationFit(
            c1_kg_per_m=fit.thrust.c1, c2_kg_m3_per_s4=fit.thrust.c2, c1_ci95=tuple(fit.thrust.c1_ci95),
            c2_ci95=tuple(fit.thrust.c2_ci95), fit_rms_W=fit.thrust.fit_rms_W, samples_used=fit.samples_used))
        rep.done(name, f"plan EE {record.plan_ee_bit_per_J:.1f} bit/J, flown EE {flown_ee:.1f} bit/J, "
                       f"own model {record.own_model_error_pct:+.1f} %; fitted c1 = {fit.thrust.c1:.4g}, c2 = {fit.thrust.c2:.4g}")
        summary = written(record)
        if k > 0:
            before = records[k - 1].flown_ee_bit_per_J
            if abs(flown_ee - before) < CALIBRATION_TOL * abs(before):
                converged = True
                break
        c1, c2, previous = fit.thrust.c1, fit.thrust.c2, plan
    summary = replace(summary, calibration_converged=converged, wall_seconds=time.perf_counter() - t_run)
    out.write_summary(summary)
    from .report import calibration_report

    out.write_text(out.report_path, calibration_report(summary))
    return CalibrateRun(tuple(records), converged, summary, out.root)


# --------------------------------------------------------------------------------------------
# uavrelay identify --log: the mass of a log that lies in a run directory.

@dataclass(frozen=True)
class RunMass:
    """Mass [kg] and gravity [m/s^2] of the airframe that flew a uavrelay log, and where from."""

    mass_kg: float
    gravity_mps2: float
    source: str


def run_mass(log_path: str | Path) -> RunMass | None:
    """The mass and gravity for a log inside a uavrelay run directory (CONTRACT.md "A run
    directory"), or None when the log is not in one.

    The run directory is the log's directory (``DIR/flight.parquet``, ``DIR/flight.tlog``), or the
    one above ``flights/`` (``DIR/flights/NAME.parquet``). Mass: the flown airframe's, from the
    typed summary (``airframes[AIRCRAFT].mass_kg`` of the airframe that flew the log's entry:
    ``flight`` for the primary flight, the ``flights`` entry named NAME otherwise), else the run's
    ``scenario.toml`` (``uav.mass_kg``, the planning model's mass). Gravity: the scenario's
    ``g_mps2``, else flight_sim.log_fit's default. A summary or scenario that is there but
    unreadable is one InputError line.
    """
    from flight_sim.log_fit import DEFAULT_GRAVITY_MPS2
    from planner.scenario import load_scenario

    p = Path(log_path)
    run = RunDirectory(p.parent.parent if p.parent.name == "flights" else p.parent)
    scenario = load_scenario(run.scenario_path) if run.scenario_path.is_file() else None
    g = scenario.g_mps2 if scenario is not None else DEFAULT_GRAVITY_MPS2
    summary = run.load_summary()
    if summary is not None:
        if p.parent.name == "flights":
            entry = next((f for f in summary.flights or () if f.name == p.stem), None)
        else:
            entry = summary.flight if p.stem == PRIMARY_FLIGHT else None
        frame = (summary.airframes or {}).get(entry.aircraft) if entry is not None else None
        if frame is not None:
            return RunMass(float(frame.mass_kg), float(g), f"{run.summary_path} airframes.{entry.aircraft}.mass_kg")
    if scenario is not None:
        return RunMass(float(scenario.mass_kg), float(g), f"{run.scenario_path} uav.mass_kg")
    return None
