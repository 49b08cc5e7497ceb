"""A cache of finished plans, so that a second run of the same scenario re-plans nothing.

A plan is stored under a key: the SHA-256 of everything its result depends on,

- the resolved scenario (:func:`planner.scenario.scenario_to_toml`: every field, including
  ones added later, since the TOML is written from the schema);
- the plan's name and the planning function with its options (:func:`function_identity`: a plain
  function's module and qualified name; a :func:`functools.partial`'s function, positional
  arguments and keywords, each encoded by value);
- the start (warm-start) trajectory's content hash (:func:`trajectory_hash`), if one is passed;
- the planner's code (:func:`code_fingerprint`: the bytes of every ``planner/*.py`` file) and the
  versions of the numerical libraries it solves with, so that a code or solver change
  invalidates every entry.

Each entry is the project's trajectory JSON (CONTRACT.md "Trajectory JSON", written atomically by
:meth:`Trajectory.save`) at ``CACHE_DIR/<key>.json``; its ``seconds`` is the original planning
time. JSON keeps every float64 exactly (Python writes the shortest repr that reads back to the
same double), so a loaded plan equals the stored one bit for bit. An entry that cannot be read or
parsed is a miss (and is removed, to be replaced), never an error.

``CACHE_DIR`` (:func:`cache_dir`): ``$UAVRELAY_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/uavrelay/plans``, else ``~/.cache/uavrelay/plans``. Nothing is ever evicted.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .scenario import Scenario, scenario_to_toml
from .trajectory import Trajectory
from .errors import InputError

__all__ = ["CACHE_ENV", "FORMAT", "PlanCache", "PlanCacheError", "cache_dir", "code_fingerprint", "function_identity",
           "plan_key", "trajectory_hash"]

#: The environment variable naming the cache directory (it wins over the XDG default).
CACHE_ENV = "UAVRELAY_CACHE_DIR"
#: Part of every key: bump it when the key's recipe changes.
FORMAT = "uavrelay.plan-cache/1"
#: Libraries whose version changes a plan (the solver, its modelling layer, the arrays).
_LIBRARIES = ("numpy", "scipy", "cvxpy", "clarabel")


class PlanCacheError(InputError):
    """A planning task that cannot be keyed (e.g. a lambda, or an option of an unknown type):
    it is planned, but not cached."""


def cache_dir(environ: Mapping[str, str] | None = None) -> Path:
    """``$UAVRELAY_CACHE_DIR``, else ``$XDG_CACHE_HOME/uavrelay/plans`` (an absolute path, as the
    XDG base directory specification requires), else ``~/.cache/uavrelay/plans``."""
    env = os.environ if environ is None else environ
    if env.get(CACHE_ENV):
        return Path(env[CACHE_ENV]).expanduser()
    xdg = env.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "uavrelay" / "plans"


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 over the name and bytes of every ``planner/*.py`` file (in name order) and the
    versions of numpy, scipy, cvxpy and clarabel. Read once per process: the code that plans is
    the code that was imported."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).resolve().parent.glob("*.py")):
        data = path.read_bytes()
        h.update(f"{path.name}\0{len(data)}\0".encode())
        h.update(data)
    for lib in _LIBRARIES:
        try:
            version = metadata.version(lib)
        except metadata.PackageNotFoundError:
            version = "absent"
        h.update(f"{lib}={version}\0".encode())
    return h.hexdigest()


def trajectory_hash(traj: Trajectory) -> str:
    """SHA-256 of a trajectory's JSON content (arrays, scenario, history, status, seconds)."""
    text = json.dumps(traj.to_json_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _encode(value: Any, where: str) -> str:
    """A stable text for an option value: equal values give equal texts, across processes."""
    if value is None or isinstance(value, (bool, int, float, str, bytes)):
        return repr(value)  # repr of a float is exact (shortest round-trip form)
    if isinstance(value, Scenario):
        return "Scenario(" + scenario_to_toml(value) + ")"
    if isinstance(value, Trajectory):
        return f"Trajectory(sha256={trajectory_hash(value)})"
    if isinstance(value, np.ndarray):
        arr = np.ascontiguousarray(value)
        return f"ndarray({arr.dtype.str}, {arr.shape}, sha256={hashlib.sha256(arr.tobytes()).hexdigest()})"
    if isinstance(value, (tuple, list)):
        inner = ", ".join(_encode(v, f"{where}[{i}]") for i, v in enumerate(value))
        return f"{type(value).__name__}({inner})"
    if isinstance(value, dict):
        items = sorted((_encode(k, where), _encode(v, f"{where}[{k!r}]")) for k, v in value.items())
        return "dict(" + ", ".join(f"{k}: {v}" for k, v in items) + ")"
    if callable(value):
        return function_identity(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = ", ".join(f"{f.name}={_encode(getattr(value, f.name), f'{where}.{f.name}')}" for f in dataclasses.fields(value))
        return f"{type(value).__module__}.{type(value).__qualname__}({fields})"
    raise PlanCacheError(f"plan cache: option {where} = {value!r} ({type(value).__name__}) has no stable encoding; "
                         "pass numbers, strings, arrays, scenarios, trajectories, dataclasses or module-level functions")


def function_identity(fn: Callable[..., Any]) -> str:
    """The planning function with its options, as text: ``module.qualname`` for a plain function;
    ``partial(FUNC, args=(...), keywords={...})`` for a :func:`functools.partial` (nested partials
    and callables among the options recursively). A lambda or a function defined inside another
    function is a :class:`PlanCacheError` (its closure is not part of its name)."""
    if isinstance(fn, functools.partial):
        args = _encode(tuple(fn.args), f"{function_identity(fn.func)} args")
        keywords = _encode(dict(fn.keywords), f"{function_identity(fn.func)} keywords")
        return f"partial({function_identity(fn.func)}, args={args}, keywords={keywords})"
    module, qualname = getattr(fn, "__module__", None), getattr(fn, "__qualname__", None)
    if not module or not qualname or "<" in qualname:
        raise PlanCacheError(f"plan cache: the planning function {fn!r} has no stable name (a lambda, a local "
                             "function or a callable object); use a module-level function or a partial of one")
    return f"{module}.{qualname}"


def plan_key(name: str, fn: Callable[..., Any], scenario: Scenario, start: Trajectory | None = None) -> str:
    """The cache key (64 hex digits) of planning ``name`` as ``fn(scenario)`` (from ``start``, if given).

    Raises :class:`PlanCacheError` for a function or option that cannot be keyed.
    """
    parts = [
        FORMAT,
        f"name: {name}",
        f"function: {function_identity(fn)}",
        f"start: {'none' if start is None else trajectory_hash(start)}",
        f"code: {code_fingerprint()}",
        "scenario:",
        scenario_to_toml(scenario),
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


@dataclass(frozen=True)
class PlanCache:
    """Plans on disk by key (:func:`plan_key`), one trajectory JSON file each."""

    directory: Path = dataclasses.field(default_factory=cache_dir)

    def path(self, key: str) -> Path:
        return Path(self.directory) / f"{key}.json"

    def get(self, key: str) -> Trajectory | None:
        """The stored plan, or None: no entry, or one that cannot be read or parsed (which is then
        removed, so that the re-planned result replaces it)."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            return Trajectory.load(path)
        except Exception:  # any unreadable or malformed entry is a miss, by design (module docstring)
            try:
                path.unlink()
            except OSError:
                pass
            return None

    def put(self, key: str, traj: Trajectory) -> Path:
        """Store ``traj`` under ``key`` atomically; returns the file. Raises OSError when the
        directory cannot be written (the caller decides whether that matters)."""
        path = self.path(key)
        traj.save(path)
        return path
