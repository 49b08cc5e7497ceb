"""The run directory: the one place its layout is spelled (CONTRACT.md "A run directory",
docs/run_directory.md), its atomic writes, its loading, and who may write it.

A run directory belongs to the command that wrote it. :meth:`RunDirectory.claim` is how every
writer (``validate``, ``plan``, ``fly``, ``calibrate``, ``sweep``, ``serve``, ``figures``) opens one:

- it takes an exclusive lock (``DIR/.uavrelay.lock``, ``fcntl.flock``): a second process that
  claims the same directory while the first still writes it is refused at once, and the lock
  dies with its process (even on SIGKILL), so there is no stale lock to clean up;
- it reads the owner record ``DIR/.uavrelay-run.json`` (``{"format": "uavrelay.run/1",
  "command": ...}``). A directory that holds another command's run (or run files with no owner
  record) is refused with one line naming ``--force`` and ``--out``: ``uavrelay plan`` into a
  finished ``validate`` run would otherwise replace its summary while its report and recording
  stayed and disagreed. With ``force``, or when the owner is the same command, the previous
  run's files are removed first, so the directory never mixes two runs. A sweep resumes its own
  directory instead (its ``cases/`` are the resume state).

Files the layout does not name are never touched. Every write goes through
:mod:`planner.files` (temporary file beside the target, fsync, rename).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Mapping, TypeVar

from planner.errors import InputError
from planner.files import atomic_write_text
from planner.scenario import Scenario, load_scenario, scenario_to_toml
from planner.trajectory import Trajectory

if TYPE_CHECKING:  # the summary type imports flight_sim; loading a run does not need it
    from .run_summary import RunSummary

__all__ = ["RunDirectory", "RunContents", "RunDirectoryError", "RunInUseError", "COMMANDS", "FILE_NAMES", "DIR_NAMES", "PARAM_FILE_NAMES",
           "PRIMARY_PLAN", "PRIMARY_FLIGHT", "in_run_order", "OWNER_FILE", "LOCK_FILE", "RUN_FORMAT"]

RUN_FORMAT = "uavrelay.run/1"
OWNER_FILE = ".uavrelay-run.json"
LOCK_FILE = ".uavrelay.lock"
#: The commands that write run directories; ``sweep`` resumes its own directory, the others replace theirs.
COMMANDS = ("validate", "plan", "fly", "calibrate", "sweep", "serve", "figures")
_RESUMING = frozenset({"sweep"})

# The layout (CONTRACT.md): file names relative to the run directory.
FILE_NAMES = {
    "scenario": "scenario.toml", "trajectory": "trajectory.json", "summary": "summary.json",
    "flight_log": "flight.parquet", "flight_entry": "flight.json", "tlog": "flight.tlog",
    "mission_plan": "mission.plan", "mission_waypoints": "mission.waypoints",
    "mission_energy": "mission_energy.csv", "recording": "recording.rrd", "report": "report.md",
    "results": "results.parquet", "sweep_report": "sweep_report.md", "sweep_spec": "sweep.toml",
}
DIR_NAMES = {"plans": "plans", "flights": "flights", "figures": "figures", "cases": "cases"}
#: Parameter files of the mission export (mavlink_bridge.mission_export.params_file_name): ArduPilot's, PX4's.
PARAM_FILE_NAMES = ("mission.param", "mission.params")
#: The primary plan (``trajectory.json`` too) and the name of the primary flight's log (``flight.parquet``).
PRIMARY_PLAN = "algorithm1"
PRIMARY_FLIGHT = "flight"

_T = TypeVar("_T")


def in_run_order(items: Mapping[str, _T], first: str) -> dict[str, _T]:
    """``items`` in the order a run lists them: ``first`` (the primary plan or flight), then by name.
    The loader and ``uavrelay validate``'s in-memory results use it alike, so a recording or
    figure made from either shows its plans and flights in the same order."""
    return dict(sorted(items.items(), key=lambda kv: (kv[0] != first, kv[0])))


class RunDirectoryError(InputError):
    """A run directory that cannot be used as asked (exit 2): another command's run, a file in its place."""


class RunInUseError(RunDirectoryError):
    """Another process holds the run directory's lock."""


@dataclass(frozen=True)
class RunContents:
    """What the looking-at stages (recording, figures, report) show of a run: its scenario, its
    plans (Algorithm 1 first), its flight logs by name (``flight`` for the primary flight: a
    Parquet path or an in-memory ``flight_sim.flight_log.FlightLog``) and its typed summary (None:
    none yet). ``uavrelay validate`` passes what it just computed; :meth:`RunDirectory.load`
    reads a finished run."""

    scenario: Scenario
    plans: Mapping[str, Trajectory]
    flights: Mapping[str, Any]
    summary: RunSummary | None


@dataclass(frozen=True)
class RunDirectory:
    """The paths of one run directory (nothing is created until something is written).

    Use :meth:`claim` to write one (lock and ownership); a plain ``RunDirectory(path)`` is for
    reading (:meth:`load_plans`, :meth:`load_summary`, ...).
    """

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    # ---- paths (the layout) ---------------------------------------------------------------
    @property
    def scenario_path(self) -> Path: return self.root / FILE_NAMES["scenario"]
    @property
    def trajectory_path(self) -> Path: return self.root / FILE_NAMES["trajectory"]
    @property
    def summary_path(self) -> Path: return self.root / FILE_NAMES["summary"]
    @property
    def flight_log_path(self) -> Path: return self.root / FILE_NAMES["flight_log"]
    @property
    def flight_entry_path(self) -> Path: return self.root / FILE_NAMES["flight_entry"]
    @property
    def tlog_path(self) -> Path: return self.root / FILE_NAMES["tlog"]
    @property
    def mission_plan_path(self) -> Path: return self.root / FILE_NAMES["mission_plan"]
    @property
    def mission_waypoints_path(self) -> Path: return self.root / FILE_NAMES["mission_waypoints"]
    @property
    def mission_energy_path(self) -> Path: return self.root / FILE_NAMES["mission_energy"]
    @property
    def recording_path(self) -> Path: return self.root / FILE_NAMES["recording"]
    @property
    def report_path(self) -> Path: return self.root / FILE_NAMES["report"]
    @property
    def results_path(self) -> Path: return self.root / FILE_NAMES["results"]
    @property
    def sweep_report_path(self) -> Path: return self.root / FILE_NAMES["sweep_report"]
    @property
    def sweep_spec_path(self) -> Path: return self.root / FILE_NAMES["sweep_spec"]
    @property
    def plans_dir(self) -> Path: return self.root / DIR_NAMES["plans"]
    @property
    def flights_dir(self) -> Path: return self.root / DIR_NAMES["flights"]
    @property
    def figures_dir(self) -> Path: return self.root / DIR_NAMES["figures"]
    @property
    def cases_dir(self) -> Path: return self.root / DIR_NAMES["cases"]

    def plan_path(self, name: str) -> Path:
        """``plans/NAME.json``."""
        return self.plans_dir / f"{_checked_name(name, 'plan')}.json"

    def flight_path(self, name: str, *, primary: bool = False) -> Path:
        """``flight.parquet`` for the primary flight, else ``flights/NAME.parquet``."""
        return self.flight_log_path if primary else self.flights_dir / f"{_checked_name(name, 'flight')}.parquet"

    def mission_paths(self) -> tuple[Path, Path]:
        """The mission files a vehicle or ground station loads, in order of preference."""
        return self.mission_plan_path, self.mission_waypoints_path

    # ---- writes ---------------------------------------------------------------------------
    def write_scenario(self, scenario: Scenario) -> Path:
        """``scenario.toml``: the resolved scenario with unit comments."""
        atomic_write_text(self.scenario_path, scenario_to_toml(scenario))
        return self.scenario_path

    def write_plan(self, name: str, traj: Trajectory, *, primary: bool = False) -> Path:
        """``plans/NAME.json``, and ``trajectory.json`` too for the primary plan (Algorithm 1)."""
        path = self.plan_path(name)
        traj.save(path)
        if primary:
            traj.save(self.trajectory_path)
        return path

    def write_summary(self, summary: RunSummary) -> Path:
        """``summary.json`` from the typed summary (its one JSON codec)."""
        atomic_write_text(self.summary_path, summary.to_json_text())
        return self.summary_path

    def write_text(self, path: Path, text: str) -> Path:
        """Any other text file of the run (``report.md``, ``flight.json``), atomically."""
        atomic_write_text(self._inside(path), text)
        return path

    # ---- loading --------------------------------------------------------------------------
    def require(self) -> RunDirectory:
        """This directory, or a one-line error when it does not exist."""
        if not self.root.is_dir():
            raise RunDirectoryError(f"run directory '{self.root}': not found")
        return self

    def load_scenario(self, plans: dict[str, Trajectory] | None = None) -> Scenario:
        """``scenario.toml``; without it, the primary plan's embedded scenario."""
        if self.scenario_path.is_file():
            return load_scenario(self.scenario_path)
        plans = self.load_plans() if plans is None else plans
        if not plans:
            raise RunDirectoryError(f"run directory '{self.root}': no scenario.toml and no plan to take it from")
        return next(iter(plans.values())).scenario

    def load_plans(self) -> dict[str, Trajectory]:
        """Every ``plans/NAME.json`` (Algorithm 1 first), else ``trajectory.json`` as ``algorithm1``."""
        plans = {p.stem: Trajectory.load(p) for p in self.plans_dir.glob("*.json")}
        if not plans and self.trajectory_path.is_file():
            plans[PRIMARY_PLAN] = Trajectory.load(self.trajectory_path)
        return in_run_order(plans, PRIMARY_PLAN)

    def flight_logs(self) -> dict[str, Path]:
        """``flight.parquet`` as ``flight`` and each ``flights/NAME.parquet`` as ``NAME``."""
        logs = {p.stem: p for p in self.flights_dir.glob("*.parquet")}
        if self.flight_log_path.is_file():
            logs[PRIMARY_FLIGHT] = self.flight_log_path
        return in_run_order(logs, PRIMARY_FLIGHT)

    def load_summary(self) -> RunSummary | None:
        """The typed ``summary.json`` (None when the run has none yet); a bad file is one line."""
        if not self.summary_path.is_file():
            return None
        from .run_summary import RunSummary

        try:
            text = self.summary_path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise RunDirectoryError(f"summary '{self.summary_path}': cannot be read ({exc})") from None
        return RunSummary.from_json_text(text, where=f"summary '{self.summary_path}'")

    def load(self) -> RunContents:
        """The whole run as :class:`RunContents` (a missing directory or a run without plans is one line)."""
        self.require()
        plans = self.load_plans()
        if not plans:
            raise RunDirectoryError(f"run directory '{self.root}': holds no plans (plans/*.json or trajectory.json); "
                                    "run 'uavrelay plan' first")
        return RunContents(self.load_scenario(plans), plans, self.flight_logs(), self.load_summary())

    def param_files(self) -> list[Path]:
        """The mission export's parameter files that exist here (ArduPilot's ``.param``, PX4's ``.params``)."""
        return [self.root / name for name in PARAM_FILE_NAMES if (self.root / name).is_file()]

    def mission_file(self) -> Path | None:
        """The run's mission file (``mission.plan``, else ``mission.waypoints``), or None."""
        return next((p for p in self.mission_paths() if p.is_file()), None)

    # ---- ownership ------------------------------------------------------------------------
    def writable(self) -> RunDirectory:
        """This directory, or a one-line error when a regular file stands where it would be
        (checked by :meth:`claim`, and by the CLI before a command starts its work)."""
        if self.root.exists() and not self.root.is_dir():
            raise RunDirectoryError(f"--out {self.root}: is a file, expected a directory (a new one, or a run directory to replace)")
        return self

    @property
    def owner_path(self) -> Path:
        return self.root / OWNER_FILE

    def owner(self) -> str | None:
        """The command that wrote this run (None: no owner record)."""
        try:
            data = json.loads(self.owner_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        if not isinstance(data, dict) or data.get("format") != RUN_FORMAT or data.get("command") not in COMMANDS:
            return None
        return str(data["command"])

    def run_files(self) -> list[Path]:
        """What of the layout exists here: the files a new run replaces (never anything else)."""
        found = [self.root / name for name in (*FILE_NAMES.values(), *PARAM_FILE_NAMES) if (self.root / name).is_file()]
        for d in (self.plans_dir, self.flights_dir, self.figures_dir, self.cases_dir):
            if d.is_dir():
                found.append(d)
        return found

    @classmethod
    @contextmanager
    def claim(cls, root: str | Path, command: str, *, force: bool = False) -> Iterator[RunDirectory]:
        """Open ``root`` for ``command`` to write (module docstring): lock it, refuse another
        command's run unless ``force``, clear the previous run's files, record the owner. The
        lock is held until the block ends."""
        if command not in COMMANDS:
            raise ValueError(f"RunDirectory.claim: unknown command {command!r}")
        run = cls(Path(root)).writable()
        try:
            run.root.mkdir(parents=True, exist_ok=True)
            lock = open(run.root / LOCK_FILE, "a+")
        except OSError as exc:
            raise RunDirectoryError(f"run directory '{run.root}': cannot be created or written ({exc.strerror or exc})") from None
        try:
            try:
                fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                lock.seek(0)
                holder = lock.read().strip() or "another process"
                raise RunInUseError(f"run directory '{run.root}': {holder} is writing it now; wait for it to finish "
                                    "or choose another --out") from None
            lock.seek(0)
            lock.truncate()
            lock.write(f"uavrelay {command} (pid {os.getpid()})")
            lock.flush()
            run._take_over(command, force)
            yield run
        finally:
            lock.close()  # releases the flock

    def _take_over(self, command: str, force: bool) -> None:
        owner, files = self.owner(), self.run_files()
        if owner == command and command in _RESUMING:
            return
        if files and owner != command and not force:
            what = f"a 'uavrelay {owner}' run" if owner else "run files of an earlier or unknown command"
            raise RunDirectoryError(f"run directory '{self.root}' holds {what} ({files[0].name}, ...); "
                                    f"use --force to replace it or a new --out")
        for path in files:
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
        atomic_write_text(self.owner_path, json.dumps({"format": RUN_FORMAT, "command": command}))

    def _inside(self, path: Path) -> Path:
        path = Path(path)
        if self.root.resolve() not in path.resolve().parents:
            raise ValueError(f"RunDirectory: '{path}' is not inside '{self.root}'")
        return path


def _checked_name(name: str, what: str) -> str:
    """A plan or flight name is a file name: no separators, no NUL, not empty, not '.'/'..'."""
    if not name or name in (".", "..") or "/" in name or "\\" in name or "\x00" in name:
        raise RunDirectoryError(f"{what} name {name!r}: must be a file name (no '/', NUL, '.' or '..')")
    return name
