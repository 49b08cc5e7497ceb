"""The one error taxonomy of uavrelay: what went wrong is said by the class, not by the module.

- :class:`InputError` (a :class:`ValueError`): the user's input breaks a rule (a scenario field,
  a file, a command-line value, a MAVLink field); the command line prints its message as one
  line and exits 2. Every input error of the project derives from it (ScenarioError,
  TrajectoryError, MissionFileError, LogFitError, ...).
- :class:`RunFailure` (a :class:`RuntimeError`): the input was fine but the work failed (a
  solver, a JSBSim model, a worker process, a refused upload); one line, exit 1.

Anything else that escapes is a bug, and the command line lets its traceback through. The
classes live in the planner because every other package may import it (the import direction is
planner <- flight_sim <- mavlink_bridge <- uavrelay).
"""

from __future__ import annotations

__all__ = ["UavrelayError", "InputError", "RunFailure"]


class UavrelayError(Exception):
    """Base of every error uavrelay raises on purpose."""


class InputError(UavrelayError, ValueError):
    """The input breaks a rule; the message names the field or file, the value and the rule (exit 2)."""


class RunFailure(UavrelayError, RuntimeError):
    """The work failed although the input was valid; the message says what failed and why (exit 1)."""
