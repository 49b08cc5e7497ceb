"""The ``uavrelay`` command line (CONTRACT.md "Command line").

Errors in the user's input are one line on stderr and exit status 2; a run whose work failed
(a flight that crashed, an upload that was refused) exits 1 after writing what it could.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

__all__ = ["main"]

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
_OUR_PACKAGES = ("planner", "flight_sim", "mavlink_bridge", "uavrelay")


class UsageError(ValueError):
    """A command-line value is wrong; the message says which and why."""


class RichReporter:
    """Progress on stderr: one line per finished plan, a live line per optimiser iteration."""

    def __init__(self) -> None:
        from rich.console import Console

        self.console = Console(stderr=True, highlight=False)
        self._status = None

    def start(self, name: str, total: int | None = None) -> None:
        self._status = self.console.status(f"[bold]{name}[/]: starting")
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


def _scenario(arg: str):
    from planner.scenario import load_scenario

    return load_scenario(arg)


def _cmd_plan(args: argparse.Namespace) -> int:
    from .pipeline import ALGORITHMS, run_plan

    scenario = _scenario(args.scenario)
    algorithms = tuple(args.algorithm) if args.algorithm else tuple(ALGORITHMS)
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    run = run_plan(scenario, out, algorithms, RichReporter())
    print(f"wrote {out}/ ({len(run.plans)} plans)")
    return 0


def _not_yet(args: argparse.Namespace) -> int:
    raise UsageError(f"'uavrelay {args.command}' is not available in this version yet (see README.md, 'Status')")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uavrelay", description="Plan, fly and check energy-efficient secure UAV relay trajectories.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def scenario_arg(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--scenario", default="paper", metavar="NAME_OR_TOML",
                        help="preset name (paper, zeng2017) or a scenario TOML file (default: paper)")

    sp = sub.add_parser("plan", help="planning only: Algorithm 1, Algorithm 2 and the baselines")
    scenario_arg(sp)
    sp.add_argument("--algorithm", action="append", metavar="NAME",
                    help="plan only this algorithm (repeatable): algorithm1, algorithm2, non_robust, zeng_ee, circular, out_and_back")
    sp.add_argument("--out", metavar="DIR", help="run directory (default: runs/SCENARIO_NAME)")
    sp.set_defaults(func=_cmd_plan)

    for name, helptext in (
        ("validate", "the main job: plan, fly in JSBSim, compare energies, export, record"),
        ("fly", "fly a saved trajectory or mission file in JSBSim"),
        ("identify", "fit c1, c2 of an airframe from steady level flights and turns"),
        ("mission", "export or upload a MAVLink mission"),
        ("serve", "a simulated MAVLink vehicle that serves the mission and streams the flight"),
        ("view", "open the Rerun recording"),
        ("figures", "the paper's figures that need several optimisations"),
        ("sweep", "parameter sweeps (a later capability)"),
    ):
        sp = sub.add_parser(name, help=helptext)
        sp.add_argument("rest", nargs=argparse.REMAINDER)
        sp.set_defaults(func=_not_yet)
    return p


def _is_ours(exc: BaseException) -> bool:
    return type(exc).__module__.split(".")[0] in _OUR_PACKAGES


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("uavrelay: interrupted", file=sys.stderr)
        return 130
    except (ValueError, RuntimeError) as exc:
        if not _is_ours(exc):
            raise
        print(f"uavrelay {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT if isinstance(exc, ValueError) else EXIT_FAILED
    except OSError as exc:
        print(f"uavrelay {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
