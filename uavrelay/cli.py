"""The ``uavrelay`` command line (CONTRACT.md "Command line").

Errors in the user's input are one line on stderr and exit status 2; a run whose work failed
(a flight that crashed, an upload that was refused) exits 1 after writing what it could.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, NoReturn, Sequence

from planner.errors import InputError, RunFailure

__all__ = ["main"]

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


class UsageError(InputError):
    """A command-line value is wrong; the message says which and why."""


class RichReporter:
    """Progress on stderr: one line per finished plan, a live line per optimiser iteration."""

    def __init__(self) -> None:
        from rich.console import Console

        self.console = Console(stderr=True, highlight=False)
        self._status = None

    def start(self, name: str, total: int | None = None) -> None:
        if self._status is not None:
            self._status.update(f"[bold]{name}[/]")
            return
        self._status = self.console.status(f"[bold]{name}[/]")
        self._status.start()

    def iteration(self, name: str, record) -> None:
        if self._status is not None:
            self._status.update(f"[bold]{name}[/]: iteration {record.iteration}, EE {record.ee_bit_per_J:.1f} bit/J "
                                f"(lower bound {record.lower_bound:.1f}), {record.seconds:.1f} s")

    def done(self, name: str, message: str) -> None:
        if self._status is not None:
            self._status.stop()
            self._status = None
        self.console.print(f"[green]done[/] {name}: {message}")

    def note(self, message: str) -> None:
        self.console.print(message)

    def __enter__(self) -> "RichReporter":
        return self

    def __exit__(self, *exc: object) -> None:
        """Stop a live status line before an error line is printed (or the command ends)."""
        if self._status is not None:
            self._status.stop()
            self._status = None


def _scenario(arg: str):
    from planner.scenario import load_scenario

    return load_scenario(arg)


def _cmd_plan(args: argparse.Namespace) -> int:
    from .pipeline import ALGORITHMS, run_plan

    scenario = _scenario(args.scenario)
    algorithms = tuple(args.algorithm) if args.algorithm else tuple(ALGORITHMS)
    out = _out_dir(args.out, Path("runs") / scenario.name)
    with RichReporter() as reporter, _planning_executor(_jobs(args.jobs)) as executor:
        run = run_plan(scenario, out, algorithms, reporter, jobs=_jobs(args.jobs), cache=args.cache, executor=executor,
                       force=args.force)
    print(f"wrote {out}/ ({len(run.plans)} plans)")
    return 0


def _signing_key(path: str | None) -> bytes | None:
    from mavlink_bridge import load_signing_key

    return load_signing_key(path)


def _aircraft(name: str) -> str:
    """An airframe name that exists under aircraft/ (a typo is bad input, not a failed flight)."""
    from .sweep import known_aircraft

    known = known_aircraft()
    if name not in known:
        raise UsageError(f"unknown aircraft '{name}': choose from {', '.join(known)}")
    return name


def _cmd_identify(args: argparse.Namespace) -> int:
    if args.log:
        return _cmd_identify_log(args)
    from flight_sim.identify import identify

    if args.mass_kg is not None:
        raise UsageError(f"--mass-kg {args.mass_kg}: only with --log (a trimmed identification uses the airframe's own mass)")
    if args.out and Path(args.out).is_dir():
        raise UsageError(f"--out {args.out}: is a directory, expected the JSON file to write")
    ident = identify(_aircraft(args.aircraft or "paper_uav"))
    print(f"{ident.aircraft}: identified at {ident.altitude_msl_m:.0f} m MSL, rho = {ident.density_kg_m3:.4f} kg/m^3, "
          f"g = {ident.gravity_mps2:.5f} m/s^2, mass {ident.mass_kg:.2f} kg")
    print(f"  drag-power fit   c1 = {ident.c1:.6g} kg/m   c2 = {ident.c2:.6g} kg m^3/s^4   rms {ident.fit_rms_W:.3g} W")
    print(f"  thrust-power fit c1 = {ident.thrust_c1:.6g} kg/m   c2 = {ident.thrust_c2:.6g} kg m^3/s^4   rms {ident.thrust_fit_rms_W:.3g} W")
    print(f"  drag polar (analytic) c1 = {ident.analytic_c1:.6g}   c2 = {ident.analytic_c2:.6g}")
    print(f"  stall speed {ident.stall_speed_mps:.2f} m/s (CLmax); lowest trimmed level speed {ident.min_trim_speed_mps:.2f} m/s")
    tc = ident.turn_check
    for bank, measured, predicted in zip(tc.bank_deg, tc.factor_measured, tc.factor_predicted):
        print(f"  turn at {bank:4.1f} deg bank: induced-power factor {measured:.3f} measured, {predicted:.3f} modelled "
              f"(1/cos^2), {100 * (measured / predicted - 1):+.1f} %")
    if args.out:
        import json

        from planner.files import atomic_write_text

        atomic_write_text(args.out, json.dumps(ident.to_summary(), indent=1))
        print(f"wrote {args.out}")
    return 0


def _cmd_identify_log(args: argparse.Namespace) -> int:
    """``identify --log``: c1, c2 from a flight log (flight_sim.log_fit; a tlog via mavlink_bridge.tlog_reader)."""
    import json
    import math

    from flight_sim.log_fit import DEFAULT_GRAVITY_MPS2, fit_log
    from .pipeline import run_mass
    from mavlink_bridge.tlog_reader import log_series
    from planner.files import atomic_write_text

    if args.aircraft is not None:
        raise UsageError("--aircraft with --log: a log fit identifies the airframe that flew the log; give its mass with --mass-kg")
    series = log_series(args.log)
    if args.mass_kg is not None:
        if not (math.isfinite(args.mass_kg) and args.mass_kg > 0):
            raise UsageError(f"--mass-kg {args.mass_kg}: expected a positive, finite mass [kg]")
        run = run_mass(args.log)
        mass, g, where = args.mass_kg, run.gravity_mps2 if run else DEFAULT_GRAVITY_MPS2, "--mass-kg"
    else:
        run = run_mass(args.log)
        if run is None:
            raise UsageError(f"--log {args.log}: --mass-kg is required (the log is not in a uavrelay run directory "
                             "with a summary.json or scenario.toml to take the mass from)")
        mass, g, where = run.mass_kg, run.gravity_mps2, run.source
    fit = fit_log(series, mass, g, mass_source=where)
    print("\n".join(fit.summary_lines()))
    if args.out:
        atomic_write_text(args.out, json.dumps(fit.as_dict(), indent=1))
        print(f"wrote {args.out}")
    return 0


def _cmd_mission(args: argparse.Namespace) -> int:
    from mavlink_bridge import export_mission, upload_mission
    from mavlink_bridge.run_directory import RunDirectory

    from flight_sim.identify import identify
    from mavlink_bridge.mission_export import mission_params

    traj_path = Path(args.trajectory)
    aircraft = _aircraft(args.aircraft)
    suffix = {"plan": ".plan", "waypoints": ".waypoints", "geojson": ".geojson"}[args.format]
    out = Path(args.out) if args.out else traj_path.with_name("mission" + suffix)
    if out.is_dir():
        raise UsageError(f"--out {out}: is a directory, expected the mission file to write")
    upload_url = _url(args.upload, "--upload") if args.upload else None
    key = _signing_key(args.signing_key) if args.upload or args.signing_key else None
    flight = RunDirectory(traj_path.parent).flight_log_path  # the run's primary flight, beside its trajectory
    exp = export_mission(traj_path, out, format=args.format, flavour=args.flavour, takeoff=args.takeoff,
                         loop=not args.no_loop, bank_limit_deg=args.bank_limit_deg, tolerance_m=args.tolerance_m,
                         flight=flight if args.format == "geojson" and flight.exists() else None,
                         energy_model=identify(aircraft).electrical)
    plan = exp.plan
    print(f"wrote {out}: {len(exp.mission.items)} mission items from {len(plan.waypoints)} waypoints "
          f"(min spacing {plan.min_spacing_m:.0f} m, max cross-track {plan.max_cross_track_m:.1f} m "
          f"{'within' if plan.tolerance_met else 'ABOVE'} the {plan.tolerance_m:g} m tolerance)")
    for path in exp.paths[1:]:
        print(f"wrote {path}")
    for note in mission_params(exp.mission, flavour=args.flavour, bank_limit_deg=args.bank_limit_deg)[1]:
        print(f"note: {note}", file=sys.stderr)
    if not plan.tolerance_met and not args.allow_deviation:
        print(f"uavrelay mission: the thinned path deviates {plan.max_cross_track_m:.1f} m from the plan, "
              f"{plan.max_cross_track_m - plan.tolerance_m:.1f} m beyond the {plan.tolerance_m:g} m tolerance "
              f"(files written; --allow-deviation accepts it, --tolerance-m or --bank-limit-deg changes it)", file=sys.stderr)
        return 1
    if args.upload:
        from rich.console import Console

        console = Console(stderr=True)
        with console.status("uploading") as status:
            report = upload_mission(upload_url, exp.mission, signing_key=key,
                                    progress=lambda done, total: status.update(f"uploading: item {done}/{total}"))
        print(f"uploaded {report.items} items to {args.upload} in {report.seconds:.2f} s ({report.resent} resent)")
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from mavlink_bridge import DEFAULT_LISTEN_URL, serve

    listen = _url(args.listen or DEFAULT_LISTEN_URL, "--listen")
    aircraft = _aircraft(args.aircraft)
    _positive(args.speed, "--speed")
    _positive(args.duration, "--duration", allow_zero=True)
    if args.run_dir is not None and not Path(args.run_dir).is_dir():
        raise UsageError(f"run directory '{args.run_dir}': not found (expected a directory written by uavrelay validate)")
    key = _signing_key(args.signing_key)
    wind = _wind(args.wind_ned_mps)
    out = _out_dir(args.out, Path(".")) if args.out else None
    if out is not None and args.run_dir is not None and out.resolve() == Path(args.run_dir).resolve():
        raise UsageError(f"--out {out}: is RUN_DIR itself; the vehicle's flight would replace the run it flies "
                         "(choose another --out)")
    what = f"a replay of {args.run_dir}" if args.replay else f"{args.aircraft} live" + (f" with {args.run_dir}'s mission" if args.run_dir else "")
    print(f"serving {what} on {listen} (speed x{args.speed:g}"
          f"{f', for {args.duration:g} s' if args.duration else ', until Ctrl-C'})", file=sys.stderr)
    with contextlib.ExitStack() as claim:
        if out is not None:  # claimed before the vehicle starts: a refused --out is said at once
            claim.enter_context(_claim(out, "serve", args.force))
        report = serve(args.run_dir, listen, aircraft=aircraft, speed=args.speed, duration_s=args.duration,
                       signing_key=key, out_dir=out, wind_ned_mps=wind,
                       replay=args.replay)
    print(f"stopped ({report.stopped_by}) after {report.wall_s:.1f} s, {report.flight_s:.1f} s of flight"
          f"{f' ({report.flight_status})' if report.flight_status else ''}: {report.sent} messages sent, "
          f"{report.uploads_accepted} uploads accepted, {report.refused_frames} frames refused", file=sys.stderr)
    if report.handler_faults:
        print(f"serve: {report.handler_faults} received messages raised an internal error (a bug: please report it; "
              "each was answered with a STATUSTEXT naming its type, and the vehicle went on)", file=sys.stderr)
    for path in report.paths:
        print(f"wrote {path}")
    return 1 if report.flight_status.startswith("failed") else 0


def _cmd_view(args: argparse.Namespace) -> int:
    from mavlink_bridge.recording import read_recording, resolve_recording
    from mavlink_bridge.viewer import view, viewer_ports

    viewer_ports(args.port, web=args.web)  # a bad --port is said before the recording is read
    target = Path(args.target)
    if target.is_file() and target.suffix.lower() == ".tlog":   # any MAVLink telemetry log, converted first
        from mavlink_bridge.tlog_recording import write_tlog_recording

        target = write_tlog_recording(target)
        print(f"wrote {target}", file=sys.stderr)
    rrd = resolve_recording(target)
    print(read_recording(rrd).describe(), file=sys.stderr)
    return view(rrd, web=args.web, port=args.port)


def _cmd_figures(args: argparse.Namespace) -> int:
    from planner.algorithms import algorithm1
    from .figures import paper_figures

    scenario = _scenario(args.scenario)
    out = _out_dir(args.out, Path("runs") / scenario.name / "paper_figures")
    _jobs(args.jobs)
    reporter = RichReporter()
    reporter.note(f"planning the paper's sweeps in {args.jobs} worker process(es)")
    with _claim(out, "figures", args.force), _planning_executor(_jobs(args.jobs)) as executor:
        paths = paper_figures(scenario, algorithm1, out, jobs=_jobs(args.jobs), executor=executor,
                              progress=lambda key, traj: reporter.note(f"done {key}: {traj.iterations} iterations"))
    for p in paths:
        print(f"wrote {p}")
    return 0


def _claim(out: Path, command: str, force: bool):
    """``out`` claimed for ``command`` (mavlink_bridge.run_directory: locked; another command's run
    refused unless ``--force``), for the commands whose writing is not in the pipeline."""
    from mavlink_bridge.run_directory import RunDirectory

    return RunDirectory.claim(out, command, force=force)


def _out_dir(value: str | None, default: Path) -> Path:
    """The run directory ``--out`` names (or ``default``): an existing regular file there is bad input."""
    from mavlink_bridge.run_directory import RunDirectory

    return RunDirectory(Path(value) if value else default).writable().root


def _url(value: str, option: str) -> str:
    """A MAVLink connection string (mavlink_bridge.link.normalise_url checks its form); the error
    names the option it came from."""
    from mavlink_bridge.link import LinkError, normalise_url

    try:
        normalise_url(value)
    except LinkError as exc:
        raise UsageError(f"{option}: {exc}") from None
    return value


#: Turbulence seeds JSBSim takes as given: an int it does not wrap or clip (issue 12: -1 and
#: 2^32 + 1 flew seed 1's turbulence).
_SEED_RANGE = (0, 2**31 - 1)
#: No airframe here flies faster than 40 m/s (their VNE): a wind at or above it cannot be flown.
MAX_WIND_MPS = 40.0


def _seed(seed: int | None) -> int | None:
    if seed is not None and not _SEED_RANGE[0] <= seed <= _SEED_RANGE[1]:
        raise UsageError(f"--turbulence-seed {seed}: expected a whole number in {_SEED_RANGE[0]}..{_SEED_RANGE[1]}")
    return seed


def _positive(value: float | None, option: str, *, allow_zero: bool = False) -> float | None:
    """A finite number > 0 (>= 0 with ``allow_zero``), or None when the option was not given."""
    import math

    if value is None:
        return None
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise UsageError(f"{option} {value}: expected a finite number {'>=' if allow_zero else '>'} 0")
    return value


def _planning_executor(jobs: int):
    """What independent plans run on: for ``jobs`` > 1 the Dask engine of ``uavrelay sweep``
    (:class:`uavrelay.engine.DaskExecutor`: ``jobs`` LocalCluster workers, or the scheduler at
    ``$DASK_SCHEDULER_ADDRESS``; started at the first plan, so a run whose plans all come from the
    plan cache starts none), else this process (None). A context manager."""
    import contextlib

    if jobs <= 1:
        return contextlib.nullcontext()
    from .engine import DaskExecutor

    return DaskExecutor(workers=jobs)


def _jobs(jobs: int) -> int:
    if jobs < 1:
        raise UsageError(f"--jobs {jobs}: expected at least 1 worker process")
    return jobs


def _wind(values: list[float] | None) -> tuple[float, float, float]:
    if values is None:
        return (0.0, 0.0, 0.0)
    import math

    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"--wind-ned-mps {values}: every component must be finite")
    if math.hypot(*values) >= MAX_WIND_MPS:
        raise UsageError(f"--wind-ned-mps {values}: {math.hypot(*values):.0f} m/s of wind; no airframe here flies "
                         f"{MAX_WIND_MPS:.0f} m/s (expected less)")
    return (values[0], values[1], values[2])


def _cmd_validate(args: argparse.Namespace) -> int:
    from .pipeline import DEFAULT_AIRCRAFT, run_validate

    scenario = _scenario(args.scenario)
    aircraft = tuple(_aircraft(a) for a in (args.aircraft or DEFAULT_AIRCRAFT))
    out = _out_dir(args.out, Path("runs") / scenario.name)
    options, jobs = _flight_options(args), _jobs(args.jobs)
    with RichReporter() as reporter, _planning_executor(_jobs(args.jobs)) as executor:
        run = run_validate(scenario, out, aircraft=aircraft, options=options, reporter=reporter,
                           jobs=jobs, cache=args.cache, executor=executor, force=args.force)
    flight, flights = run.summary.flight, run.summary.flights or ()
    print(f"wrote {out}/: {len(run.summary.plans or {})} plans, {len(flights)} flights, report.md")
    if flight is not None and flight.ok:
        print(f"primary flight ({flight.plan} on {flight.aircraft}, {flight.mode}): measured thrust work "
              f"{flight.measured_energy_J['thrust_power'] / 1e3:.1f} kJ; the paper's model says "
              f"{flight.model_energy_J / 1e3:.1f} kJ ({flight.energy_error_pct:+.1f} %), floored "
              f"{flight.model_energy_floored_J / 1e3:.1f} kJ ({flight.energy_error_floored_pct:+.1f} %)")
    if run.failed:
        print(f"uavrelay validate: {len(run.failed)} of {len(flights)} flights failed: "
              + "; ".join(run.failed), file=sys.stderr)
        return EXIT_FAILED
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from .pipeline import run_calibrate

    scenario = _scenario(args.scenario)
    aircraft = _aircraft(args.aircraft)
    if args.iterations < 1:
        raise UsageError(f"--iterations {args.iterations}: must be >= 1")
    out = _out_dir(args.out, Path("runs") / f"{scenario.name}-calibrate-{aircraft}")
    options = _flight_options(args)
    with RichReporter() as reporter:
        run = run_calibrate(scenario, out, aircraft=aircraft, iterations=args.iterations, mode=args.mode,
                            options=options, reporter=reporter, force=args.force)
    for r in run.iterations:
        flown = "n/a" if r.flown_ee_bit_per_J is None else f"{r.flown_ee_bit_per_J:.1f}"
        err = "n/a" if r.own_model_error_pct is None else f"{r.own_model_error_pct:+.1f} %"
        print(f"iteration {r.iteration}: c1 = {r.c1_kg_per_m:.4g}, c2 = {r.c2_kg_m3_per_s4:.4g}; plan EE "
              f"{r.plan_ee_bit_per_J:.1f} bit/J, flown EE {flown} bit/J, own model {err} ({r.status})")
    print(f"wrote {out}/: summary.json, report.md; "
          + ("the flown EE settled" if run.converged else "the flown EE did not settle"))
    last = run.iterations[-1] if run.iterations else None
    if last is None or not last.status == "ok":
        print(f"uavrelay calibrate: iteration {len(run.iterations) - 1} ended '{last.status if last else 'none'}'",
              file=sys.stderr)
        return EXIT_FAILED
    return 0


def _cmd_fly(args: argparse.Namespace) -> int:
    from .pipeline import run_fly

    source = Path(args.source)
    out = _out_dir(args.out, Path("runs") / f"fly-{source.stem}-{args.aircraft}")
    if args.laps < 1:
        raise UsageError(f"--laps {args.laps}: expected at least 1 lap")
    aircraft, scenario, options = _aircraft(args.aircraft), _scenario(args.scenario), _flight_options(args)
    with RichReporter() as reporter:
        entry = run_fly(source, out, aircraft=aircraft, mode=args.mode, scenario=scenario,
                        laps=args.laps, braking=args.braking, reporter=reporter, options=options, force=args.force)
    print(f"wrote {out}/flight.parquet and flight.json")
    if entry.status.startswith("failed"):
        print(f"uavrelay fly: the flight {entry.status}", file=sys.stderr)
        return EXIT_FAILED
    if entry.status != "ok":  # finished, but far from the plan: measured, not a failure
        print(f"uavrelay fly: the flight finished but was {entry.status}; its energies are measured on the path it flew",
              file=sys.stderr)
    return 0


def _flight_options(args: argparse.Namespace):
    from .pipeline import FlightOptions

    return FlightOptions(wind_ned_mps=_wind(args.wind_ned_mps), turbulence_seed=_seed(args.turbulence_seed))


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .engine import dask_executor
    from .sweep import RichSweepReporter, case_summary, expand_cases, load_sweep, run_sweep

    spec = load_sweep(args.sweep)
    cases = expand_cases(spec, cache=args.cache)  # every case validated before any work starts
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: expected at least 1 worker process")
    if args.workers is not None and (args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")):
        raise UsageError("--workers with a scheduler: an existing cluster has its own workers")
    out = _out_dir(args.out, Path("runs") / f"sweep-{spec.name}")
    scheduler = args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if scheduler and not re.fullmatch(r"(tcp|tls|ucx|inproc)://[^\s/]+(:\d+)?/?|[\w.-]+:\d+", scheduler):
        raise UsageError(f"--scheduler {scheduler!r}: expected a Dask scheduler address, e.g. tcp://HOST:8786")
    print(f"sweep '{spec.name}': {case_summary(cases)} into {out}/", file=sys.stderr)
    with _claim(out, "sweep", args.force), \
            dask_executor(args.scheduler, workers=args.workers, dashboard=args.dashboard) as engine:
        if args.dashboard:
            print(f"Dask dashboard: {engine.dashboard_link or 'not available (pip install bokeh)'}", file=sys.stderr)
        with RichSweepReporter() as reporter:
            run = run_sweep(spec, out, executor=engine.executor, reporter=reporter, engine=engine.description, cases=cases)
    print(f"wrote {run.results_path} ({run.rows} rows, {run.cases} cases: {run.resumed} resumed, {run.computed} run now) "
          f"and {out / 'sweep_report.md'}")
    if run.failed:
        print(f"uavrelay sweep: {len(run.failed)} of {run.cases} cases failed (status 'failed' in results.parquet; "
              f"see {out / 'sweep_report.md'})", file=sys.stderr)
        return EXIT_FAILED
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (``uavrelay CMD: error: ...``, exit 2), like every
    other input error, instead of a usage block and the message."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, one_line(f"{self.prog}: error: {message} (see '{self.prog} --help')") + "\n")


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    p = _Parser(prog="uavrelay", description="Plan, fly and check energy-efficient secure UAV relay trajectories.")
    p.add_argument("--version", action="version", version=f"uavrelay {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def scenario_arg(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--scenario", default="paper", metavar="NAME_OR_TOML",
                        help="preset name (paper, zeng2017) or a scenario TOML file (default: paper)")

    def jobs_arg(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--jobs", type=int, default=2, help="worker processes for independent optimisations (default: 2)")

    def wind_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--wind-ned-mps", type=float, nargs=3, metavar=("N", "E", "D"),
                        help="steady wind vector, north/east/down [m/s] (default: calm)")
        sp.add_argument("--turbulence-seed", type=int, metavar="SEED", help="Dryden turbulence with this seed (default: none)")

    def cache_arg(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--no-cache", dest="cache", action="store_false",
                        help="re-plan everything, ignoring and not filling the plan cache "
                             "($UAVRELAY_CACHE_DIR, else $XDG_CACHE_HOME/uavrelay/plans, else ~/.cache/uavrelay/plans)")

    def signing_arg(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--signing-key", metavar="FILE",
                        help="MAVLink 2 signing key file (64 hex characters: a 32-byte key); default: $UAVRELAY_SIGNING_KEY if set")

    sp = sub.add_parser("plan", help="planning only: Algorithm 1, Algorithm 2 and the baselines")
    scenario_arg(sp)
    sp.add_argument("--algorithm", action="append", metavar="NAME",
                    help="plan only this algorithm (repeatable): algorithm1, algorithm2, non_robust, zeng_ee, circular, out_and_back")
    sp.add_argument("--out", metavar="DIR", help="run directory (default: runs/SCENARIO_NAME)")
    sp.add_argument("--force", action="store_true", help="replace a run of another command in --out (default: refuse)")
    jobs_arg(sp)
    cache_arg(sp)
    sp.set_defaults(func=_cmd_plan)

    sp = sub.add_parser("identify", help="fit c1, c2 of an airframe from steady level flights and turns, or from a flight log")
    sp.add_argument("--aircraft", help="airframe under aircraft/ (paper_uav, aerosonde; default: paper_uav)")
    sp.add_argument("--log", metavar="FILE", help="fit c1, c2 from this flight log instead: a flight.parquet or a MAVLink .tlog")
    sp.add_argument("--mass-kg", type=float, metavar="M",
                    help="with --log: the airframe's mass [kg] (default: from the log's uavrelay run directory)")
    sp.add_argument("--out", metavar="FILE", help="also write the identified coefficients as JSON")
    sp.set_defaults(func=_cmd_identify)

    sp = sub.add_parser("mission", help="export or upload a MAVLink mission")
    sp.add_argument("trajectory", metavar="TRAJECTORY", help="a trajectory JSON file (e.g. runs/paper/trajectory.json)")
    sp.add_argument("--format", choices=("plan", "waypoints", "geojson"), default="plan",
                    help="QGroundControl .plan, QGC WPL 110 text, or GeoJSON of plan, mission and flown track (any GIS)")
    sp.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot")
    sp.add_argument("--out", metavar="FILE", help="mission file (default: mission.plan or mission.waypoints beside TRAJECTORY)")
    sp.add_argument("--upload", metavar="URL", help="also upload over this pymavlink connection, e.g. udpout:127.0.0.1:14540")
    sp.add_argument("--takeoff", action="store_true", help="start the mission with a takeoff item")
    sp.add_argument("--aircraft", default="paper_uav",
                    help="airframe whose identified electrical power gives mission_energy.csv (default: paper_uav)")
    sp.add_argument("--no-loop", action="store_true", help="no DO_JUMP back to the first waypoint for periodic plans")
    sp.add_argument("--bank-limit-deg", type=float, default=30.0, help="bank limit setting the minimum waypoint spacing")
    sp.add_argument("--tolerance-m", type=float, default=10.0, help="cross-track tolerance of the thinned path")
    sp.add_argument("--allow-deviation", action="store_true",
                    help="exit 0 even when the thinned path breaks the tolerance (default: exit 1 after writing)")
    signing_arg(sp)
    sp.set_defaults(func=_cmd_mission)

    sp = sub.add_parser("serve", help="a MAVLink vehicle that flies the uploaded (or the run's) mission live in JSBSim")
    sp.add_argument("run_dir", metavar="RUN_DIR", nargs="?",
                    help="a run directory: its mission, home and mission.param are preloaded (optional)")
    sp.add_argument("--aircraft", default="paper_uav", help="airframe under aircraft/ (default: paper_uav)")
    sp.add_argument("--listen", metavar="URL",
                    help="pymavlink connection string (default: udpout:127.0.0.1:14550, where QGroundControl listens)")
    sp.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second (default: 1, real time)")
    sp.add_argument("--duration", type=float, metavar="S", help="stop after S wall seconds (default: until Ctrl-C)")
    sp.add_argument("--out", metavar="DIR", help="when it stops, write the flight there: flight.parquet, flight.tlog, flight.json")
    sp.add_argument("--force", action="store_true", help="replace a run of another command in --out (default: refuse)")
    sp.add_argument("--wind-ned-mps", type=float, nargs=3, metavar=("N", "E", "D"),
                    help="steady wind vector, north/east/down [m/s] (default: calm)")
    sp.add_argument("--replay", action="store_true", help="replay RUN_DIR/flight.parquet instead of flying live")
    signing_arg(sp)
    sp.set_defaults(func=_cmd_serve)

    sp = sub.add_parser("view", help="open the Rerun recording (of a run, or of any MAVLink .tlog, converted to FILE.rrd)")
    sp.add_argument("target", metavar="RUN_DIR_OR_RRD_OR_TLOG")
    sp.add_argument("--web", action="store_true",
                    help="serve the web viewer on 127.0.0.1 (loopback only) and print (and open) its address")
    sp.add_argument("--port", type=int, metavar="N",
                    help="--web: the page on port N and the recording's gRPC proxy on N + 1 (default 9090 and 9876); "
                         "native: the viewer's own server port (default 9876)")
    sp.set_defaults(func=_cmd_view)

    sp = sub.add_parser("figures", help="the paper's figures that need several optimisations, run in parallel")
    scenario_arg(sp)
    jobs_arg(sp)
    sp.add_argument("--out", metavar="DIR", help="output directory (default: runs/SCENARIO_NAME/paper_figures)")
    sp.add_argument("--force", action="store_true", help="replace a run of another command in --out (default: refuse)")
    sp.set_defaults(func=_cmd_figures)

    sp = sub.add_parser("validate", help="the main job: plan, fly in JSBSim, compare energies, export, record")
    scenario_arg(sp)
    sp.add_argument("--aircraft", action="append", metavar="NAME",
                    help="fly on this airframe (repeatable; default: paper_uav and aerosonde)")
    sp.add_argument("--out", metavar="DIR", help="run directory (default: runs/SCENARIO_NAME)")
    sp.add_argument("--force", action="store_true", help="replace a run of another command in --out (default: refuse)")
    wind_args(sp)
    jobs_arg(sp)
    cache_arg(sp)
    sp.set_defaults(func=_cmd_validate)

    sp = sub.add_parser("calibrate", help="plan, fly, identify c1, c2 from the flight log, re-plan, until the flown EE settles")
    scenario_arg(sp)
    sp.add_argument("--aircraft", default="aerosonde", help="airframe under aircraft/ (default: aerosonde)")
    sp.add_argument("--iterations", type=int, default=4, metavar="K", help="at most K plan-fly-fit rounds (default: 4)")
    sp.add_argument("--mode", choices=("tracking", "mission"), default="tracking", help="how each plan is flown (default: tracking)")
    sp.add_argument("--out", metavar="DIR", help="run directory (default: runs/SCENARIO-calibrate-AIRCRAFT)")
    sp.add_argument("--force", action="store_true", help="replace a run of another command in --out (default: refuse)")
    wind_args(sp)
    sp.set_defaults(func=_cmd_calibrate)

    sp = sub.add_parser("fly", help="fly a saved trajectory or mission file in JSBSim")
    sp.add_argument("source", metavar="TRAJECTORY_OR_MISSION",
                    help="a trajectory JSON file, or a mission file (.plan, .waypoints)")
    sp.add_argument("--aircraft", default="paper_uav", help="airframe under aircraft/ (default: paper_uav)")
    sp.add_argument("--mode", choices=("tracking", "mission"),
                    help="tracking: keep to the plan's schedule; mission: fly its waypoints "
                         "(default: tracking for a trajectory, mission for a mission file)")
    scenario_arg(sp)
    sp.add_argument("--laps", type=int, default=1, help="laps of a periodic plan (default: 1)")
    sp.add_argument("--braking", choices=("speed_brake", "propeller"), default="speed_brake",
                    help="how the airframe sheds speed (default: its speed brake)")
    sp.add_argument("--out", metavar="DIR", help="output directory (default: runs/fly-NAME-AIRCRAFT)")
    sp.add_argument("--force", action="store_true", help="replace a run of another command in --out (default: refuse)")
    wind_args(sp)
    sp.set_defaults(func=_cmd_fly)

    sp = sub.add_parser("sweep", help="many scenarios planned and flown on Dask: results.parquet and sweep_report.md")
    sp.add_argument("sweep", nargs="?", metavar="SWEEP.toml", help="a sweep file (default: the embedded default sweep)")
    sp.add_argument("--scheduler", metavar="ADDR",
                    help="an existing Dask scheduler, e.g. tcp://HOST:8786 (default: $DASK_SCHEDULER_ADDRESS, "
                         "else a LocalCluster on this machine)")
    sp.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: one per core)")
    sp.add_argument("--out", metavar="DIR", help="sweep directory (default: runs/sweep-NAME); a second run resumes it")
    sp.add_argument("--force", action="store_true", help="replace a run of another command in --out (default: refuse)")
    sp.add_argument("--dashboard", action="store_true", help="serve and print the Dask dashboard address (127.0.0.1)")
    cache_arg(sp)
    sp.set_defaults(func=_cmd_sweep)
    return p


def one_line(text: str) -> str:
    """``text`` as one printable line: line breaks and other control characters a user's value
    may carry (a name with U+0085 or U+2028 split the error line in two) are shown escaped."""
    return "".join(c if c.isprintable() or c == "\t" else repr(c)[1:-1] for c in text)


#: OS errors that mean a path the user named is wrong (exit 2); any other is a failed run (exit 1).
_BAD_PATH = (FileNotFoundError, IsADirectoryError, NotADirectoryError)


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread when SIGINT, SIGTERM or SIGHUP arrives (:func:`_on_stop_signal`),
    so every signal runs the clean-up of Ctrl-C: ``with`` blocks close, worker processes are
    stopped, temporary files removed."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: The signals that stop a command: the line it prints names the signal, the exit status is 128 + its number.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: The clean-up after a stop signal has this long [s] (it takes 0.3-2.5 s measured, workers
#: stopped and files removed); then the command exits at once with the same line and status.
#: This also holds when the signal's exception was lost (Python drops one raised inside a
#: ``__del__`` or a finalizer). The workers die with the command (planner.parallel.die_with_parent).
STOP_DEADLINE_S = 5.0
_RETRY_S = 0.05  # a signal that came during a finalizer is raised this soon after it [s]
# the command, the signal whose clean-up runs, its deadline (time.monotonic() [s]), whether it is
# still to be raised (it came during a finalizer) and whether its line was printed
_stopping: dict[str, Any] = {"command": "uavrelay", "signum": None, "deadline": 0.0, "pending": False, "printed": False}


def _interrupted_line(signum: int) -> str:
    return f"{_stopping['command']}: interrupted ({signal.Signals(signum).name})"


def _exit_now(signum: int) -> None:
    if not _stopping["printed"]:
        os.write(2, (_interrupted_line(signum) + "\n").encode())
    os._exit(128 + signum)


def _in_finalizer(frame: Any) -> bool:
    """Whether ``frame`` runs in a ``__del__`` or a weakref finalizer, where Python would print
    an exception raised by a signal handler and drop it ("Exception ignored in ...")."""
    while frame is not None:
        code = frame.f_code
        if code.co_name == "__del__" or code.co_filename.endswith(f"{os.sep}weakref.py"):
            return True
        frame = frame.f_back
    return False


def _on_alarm(_sig: int, frame: Any) -> None:
    """SIGALRM after a stop signal: past the deadline exit; else raise a pending signal once no
    finalizer runs (the interval timer keeps trying every _RETRY_S)."""
    signum = int(_stopping["signum"])
    remaining_s = float(_stopping["deadline"]) - time.monotonic()
    if remaining_s <= 0.0:
        _exit_now(signum)
    if _stopping["pending"] and not _in_finalizer(frame):
        _stopping["pending"] = False
        signal.setitimer(signal.ITIMER_REAL, remaining_s)
        raise Interrupted(signum)


def _on_stop_signal(signum: int, frame: Any) -> None:
    first = _stopping["signum"]
    if isinstance(first, int):  # a second signal during the clean-up: stop at once
        _exit_now(first)
    _stopping.update(signum=signum, deadline=time.monotonic() + STOP_DEADLINE_S)
    if hasattr(signal, "setitimer"):
        signal.signal(signal.SIGALRM, _on_alarm)
        if _in_finalizer(frame):
            _stopping["pending"] = True
            signal.setitimer(signal.ITIMER_REAL, _RETRY_S, _RETRY_S)
            return
        signal.setitimer(signal.ITIMER_REAL, STOP_DEADLINE_S)
    raise Interrupted(signum)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command. Errors are decided by class (planner.errors): an :class:`InputError` is
    one line and exit 2, a :class:`RunFailure` one line and exit 1; anything else is a bug and
    keeps its traceback. SIGINT, SIGTERM and SIGHUP stop the command through the same clean-up
    (:class:`Interrupted`) with one line, ``uavrelay CMD: interrupted (SIGTERM)``, and exit
    128 + the signal's number (130, 143, 129); a second signal during that clean-up, or a clean-up
    longer than :data:`STOP_DEADLINE_S`, exits at once."""
    args = _parser().parse_args(argv)
    previous = {}
    _stopping.update(command=f"uavrelay {args.command}", signum=None, pending=False, printed=False)
    if threading.current_thread() is threading.main_thread():
        previous = {sig: signal.signal(sig, _on_stop_signal) for sig in STOP_SIGNALS}
        if hasattr(signal, "setitimer"):
            previous[signal.SIGALRM] = signal.getsignal(signal.SIGALRM) or signal.SIG_DFL
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        if signal.SIGALRM in previous:
            signal.setitimer(signal.ITIMER_REAL, 0)  # the clean-up is done: no deadline exit after this line
        _stopping["printed"] = True
        print(_interrupted_line(signum), file=sys.stderr)
        return 128 + signum
    except (InputError, RunFailure) as exc:
        print(one_line(f"uavrelay {args.command}: error: {exc}"), file=sys.stderr)
        return EXIT_BAD_INPUT if isinstance(exc, InputError) else EXIT_FAILED
    except OSError as exc:
        print(one_line(f"uavrelay {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")), file=sys.stderr)
        return EXIT_BAD_INPUT if isinstance(exc, _BAD_PATH) else EXIT_FAILED
    finally:
        if signal.SIGALRM in previous:
            signal.setitimer(signal.ITIMER_REAL, 0)  # the deadline of a clean-up that finished
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
