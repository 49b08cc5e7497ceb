"""``uavrelay sweep``: many scenarios planned and flown, one task per case (CONTRACT.md "Sweep files").

A sweep file (TOML) names a base scenario, the plans, airframes and modes, and the cases::

    name = "radius"                      # optional (default: the file's stem)
    base = "paper"                       # a preset name or a scenario TOML path (relative to the file)
    algorithms = ["algorithm1", "non_robust"]
    aircraft = ["paper_uav"]             # airframes to fly; [] plans only
    modes = ["tracking"]                 # tracking and/or mission (default: tracking)
    flight_aware = true                  # also plan and fly flight_aware_<airframe> (default: true when flying)

    [axes]                               # a grid: the product of the lists
    "adversary.0.radius_m" = [0.0, 30.0, 60.0]
    "mission.slots" = [60]               # one value: a fixed change of the base

    [sample]                             # seeded random cases, with or instead of axes
    n = 20
    seed = 1
    include_base = false                 # true: the base's own geometry is a sample too
    "nodes.user_m" = { low = [-300.0, -300.0], high = [300.0, 300.0] }

Field paths are the scenario TOML's (:mod:`planner.scenario`): ``section.key`` (``mission.slots``,
``uav.recovery_efficiency``, ``wind.east_mps``, ``nodes.user_m``, ...) and ``adversary.I.key``
(``adversary.0.radius_m``, ``adversary.1.center_m``), plus four derived paths: ``uav.c1_scale``
and ``uav.c2_scale`` (factors on the base's c1, c2), ``wind.speed_mps`` and ``wind.towards_deg``
(the steady wind as speed and the compass direction it blows towards, clockwise from north; either
alone keeps the base wind's other part, east for a calm base). Moving ``nodes.bs_m`` moves
``mission.start_m`` with it when the base starts over its BS and no path sets the start.

Cases: every point of the grid (one point when there are no axes) for every geometry: the base
alone without ``[sample]``; otherwise the ``n`` draws (and the base first, with ``include_base``).
A draw takes each ranged path uniformly in ``[low, high]`` (whole numbers for integer fields)
from ``numpy.random.default_rng(seed)``; a draw that some grid point's scenario rejects (a disk over
the user, a node out of reach) is drawn again, so every sampled geometry holds for the whole grid.
Every case is validated before any work starts (:func:`expand_cases`); a bad file is one
:class:`SweepError` line naming the axis (or key) and value.

Each case is one task (:func:`run_case`): plan its algorithms, and for every airframe also its
flight-aware Algorithm 1 plan (:func:`flight_sim.validation.airframe_scenario` with ``eta = 0``);
fly every plan on every airframe in every mode; one row per (case, plan) with ``aircraft`` and
``mode`` null (the plan as planned) and one per (case, plan, airframe, mode) flown (CONTRACT.md
``results.parquet``). A case's rows go to ``DIR/cases/KEY.parquet`` (atomically) when it ends,
keyed by :func:`case_key`: a hash of its resolved scenario and options (the plan cache's
:func:`planner.plan_cache.plan_key`, so a planner change re-runs every case); a resumed sweep
skips every case with a file. A plan the solver fails on, a flight that JSBSim aborts, are rows
with ``status`` "failed" and their ``reason`` in the case's file; a case whose worker dies (or
whose task raised) is one row with ``plan`` null, in ``results.parquet`` but not in ``cases/``,
so the next run tries it again. ``results.parquet`` is the union for the sweep's cases. Plans go
through the plan cache (:mod:`planner.plan_cache`, as validate's do), so a plan two cases share
(a flight-aware plan ignores the case's ``eta``) is planned once.

The engine is any :class:`concurrent.futures.Executor` (:func:`run_sweep`; the CLI passes
:func:`uavrelay.engine.dask_executor`'s), or none: every case in this process, in order.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import tomllib
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from mavlink_bridge.run_directory import RunDirectory
from planner.errors import InputError
from planner.files import atomic_path, atomic_write_text, parse_toml_limited, read_text_limited
from planner.scenario import (MAX_SCENARIO_FILE_BYTES, Scenario, ScenarioError, check_name, load_scenario, scenario_from_dict,
                              scenario_to_dict)

__all__ = [
    "DEFAULT_SWEEP_TOML", "FIXED_COLUMNS", "CaseResult", "SweepCase", "SweepError", "SweepRun", "SweepReporter",
    "RichSweepReporter", "SweepSpec", "SampleSpec", "case_key", "case_summary", "expand_cases", "known_aircraft", "load_sweep", "parse_sweep",
    "read_results", "run_case", "run_sweep",
]


class SweepError(InputError):
    """A sweep file breaks a rule; the message names the key or axis, the value and the rule."""


MAX_SWEEP_CASES = 10_000
"""Most cases a sweep file may ask for (grid points x (sample n + the base)): at the default
sweep's pace (24 cases in about 5 minutes on two cores) 10,000 cases are some 35 hours; more is
a typo (a 10^9-case product used to be expanded before any message)."""


#: The embedded default sweep (``uavrelay sweep`` with no file): energy model (eta 1: the paper's free
#: braking, 0: none) x uncertainty radius x airframe, on the paper geometry and three random ones, at
#: N = 60 slots (dt = 2 s): 24 cases. eta comes first so that the eta = 0 cases find the flight-aware
#: plans (which ignore eta) in the plan cache. About 5 minutes on 2 idle cores (README "Sweeps").
DEFAULT_SWEEP_TOML = """\
name = "default"
base = "paper"
algorithms = ["algorithm1", "non_robust"]
aircraft = ["paper_uav", "aerosonde"]
modes = ["tracking", "mission"]
flight_aware = true

[axes]
"uav.recovery_efficiency" = [1.0, 0.0]
"adversary.0.radius_m" = [0.0, 30.0, 60.0]
"mission.slots" = [60]

[sample]
n = 3
seed = 1
include_base = true
"nodes.user_m" = { low = [-100.0, -100.0], high = [100.0, 100.0] }
"adversary.0.center_m" = { low = [-350.0, -150.0], high = [-150.0, 150.0] }
"adversary.1.center_m" = { low = [-100.0, 100.0], high = [150.0, 250.0] }
"""

_TOP_KEYS = ("name", "base", "algorithms", "aircraft", "modes", "flight_aware", "axes", "sample")
_SAMPLE_KEYS = ("n", "seed", "include_base")
_DERIVED = ("uav.c1_scale", "uav.c2_scale", "wind.speed_mps", "wind.towards_deg")
_MODES = ("tracking", "mission")
#: Failed-sample redraws allowed per requested draw before the sample is refused as infeasible.
_DRAWS_PER_SAMPLE = 100


# --------------------------------------------------------------------------------------------
# The sweep file
@dataclass(frozen=True)
class SampleSpec:
    """``[sample]``: ``n`` seeded draws of ``ranges`` (path, low, high; low/high a number or a pair)."""

    n: int
    seed: int
    ranges: tuple[tuple[str, Any, Any], ...]
    include_base: bool = False


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep file (cases not yet expanded: :func:`expand_cases`)."""

    name: str
    base: Scenario
    algorithms: tuple[str, ...]
    aircraft: tuple[str, ...]
    modes: tuple[str, ...]
    flight_aware: bool
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    sample: SampleSpec | None
    text: str  # the file as given (written to DIR/sweep.toml)

    @property
    def columns(self) -> tuple[str, ...]:
        """The per-case value columns of ``results.parquet``: every axis path, then every sampled path."""
        paths = [p for p, _ in self.axes]
        paths += [p for p, _, _ in (self.sample.ranges if self.sample else ()) if p not in paths]
        return tuple(paths)


def known_aircraft() -> list[str]:
    """Airframes under ``aircraft/`` (``aircraft/NAME/NAME.xml``), sorted."""
    from flight_sim.jsbsim_boundary import MODELS_ROOT

    return sorted(p.parent.name for p in (MODELS_ROOT / "aircraft").glob("*/*.xml") if p.stem == p.parent.name)


def load_sweep(path: str | Path | None = None) -> SweepSpec:
    """Read and check a sweep file; ``None`` is the embedded :data:`DEFAULT_SWEEP_TOML`."""
    if path is None:
        return parse_sweep(tomllib.loads(DEFAULT_SWEEP_TOML), name="default", text=DEFAULT_SWEEP_TOML)
    p = Path(path)
    source = f"sweep file '{p}'"
    text = read_text_limited(p, source, SweepError, max_bytes=MAX_SCENARIO_FILE_BYTES)
    data = parse_toml_limited(text, source, SweepError)
    try:
        return parse_sweep(data, name=p.stem, text=text, directory=p.parent)
    except SweepError as exc:
        raise SweepError(f"{source}: {exc}") from None


def _str_list(key: str, value: Any, allowed: Sequence[str] | None, *, empty_ok: bool) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise SweepError(f"sweep key '{key}' = {value!r}: must be a list of names")
    if not value and not empty_ok:
        raise SweepError(f"sweep key '{key}' = []: must name at least one")
    for v in value:
        if allowed is not None and v not in allowed:
            raise SweepError(f"sweep key '{key}': unknown '{v}'; choose from {', '.join(allowed)}")
    if len(set(value)) != len(value):
        raise SweepError(f"sweep key '{key}' = {value!r}: names repeat")
    return tuple(value)


def parse_sweep(data: Mapping[str, Any], *, name: str = "sweep", text: str = "", directory: Path | None = None) -> SweepSpec:
    """Check a sweep file's table (see the module docstring); raises :class:`SweepError`."""
    from .pipeline import ALGORITHMS

    for key in data:
        if key not in _TOP_KEYS:
            raise SweepError(f"sweep key '{key}': unknown; a sweep file takes {', '.join(_TOP_KEYS)}")
    base_name = data.get("base", "paper")
    if not isinstance(base_name, str) or not base_name:
        raise SweepError(f"sweep key 'base' = {base_name!r}: must be a preset name or a scenario TOML path")
    base_path = Path(base_name)
    if directory is not None and base_path.suffix == ".toml" and not base_path.is_absolute():
        base_path = directory / base_path
    try:
        base = load_scenario(base_path if base_path.suffix == ".toml" else base_name)
    except ScenarioError as exc:
        raise SweepError(f"sweep key 'base' = {base_name!r}: {exc}") from None
    algorithms = _str_list("algorithms", data.get("algorithms", ["algorithm1"]), list(ALGORITHMS), empty_ok=False)
    aircraft = _str_list("aircraft", data.get("aircraft", []), known_aircraft(), empty_ok=True)
    modes = _str_list("modes", data.get("modes", ["tracking"]), _MODES, empty_ok=False)
    flight_aware = data.get("flight_aware", bool(aircraft))
    if not isinstance(flight_aware, bool):
        raise SweepError(f"sweep key 'flight_aware' = {flight_aware!r}: must be true or false")
    sweep_name = check_name(data.get("name", name), "name", SweepError, what="sweep key")

    base_dict = scenario_to_dict(base)
    raw_axes = data.get("axes", {})
    if not isinstance(raw_axes, dict):
        raise SweepError(f"sweep key 'axes' = {raw_axes!r}: must be a table of path = [values]")
    axes = []
    for path, values in raw_axes.items():
        if not isinstance(values, list):
            raise SweepError(f"sweep axis '{path}' = {values!r}: must be a list of values")
        if not values:
            raise SweepError(f"sweep axis '{path}' = []: an empty axis has no cases; give at least one value")
        leaf = _leaf(base_dict, path, f"sweep axis '{path}'")
        axes.append((path, tuple(_coerce(path, leaf, v) for v in values)))

    sample = None
    if "sample" in data:
        sample = _parse_sample(data["sample"], base_dict, {p for p, _ in axes})
    grid_points = math.prod(len(v) for _, v in axes)
    geometries = 1 if sample is None else sample.n + int(sample.include_base)
    if grid_points * geometries > MAX_SWEEP_CASES:
        raise SweepError(f"sweep: {grid_points} grid points x {geometries} geometries = {grid_points * geometries} cases, "
                         f"at most {MAX_SWEEP_CASES} (uavrelay.sweep.MAX_SWEEP_CASES); split the sweep")
    return SweepSpec(sweep_name, base, algorithms, aircraft, modes, flight_aware if aircraft else False,
                     tuple(axes), sample, text)


def _parse_sample(raw: Any, base_dict: dict[str, Any], axis_paths: set[str]) -> SampleSpec:
    if not isinstance(raw, dict):
        raise SweepError(f"sweep key 'sample' = {raw!r}: must be a table")
    n = raw.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f"sweep sample 'n' = {n!r}: must be a whole number >= 1 (the count of random cases)")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"sweep sample 'seed' = {seed!r}: must be a whole number >= 0")
    include_base = raw.get("include_base", False)
    if not isinstance(include_base, bool):
        raise SweepError(f"sweep sample 'include_base' = {include_base!r}: must be true or false")
    ranges = []
    for path, rng in raw.items():
        if path in _SAMPLE_KEYS:
            continue
        where = f"sweep sample '{path}'"
        if path in axis_paths:
            raise SweepError(f"{where}: is also an axis; a path is either swept or sampled")
        leaf = _leaf(base_dict, path, where)
        if not isinstance(rng, dict) or set(rng) != {"low", "high"}:
            raise SweepError(f"{where} = {rng!r}: must be {{ low = ..., high = ... }}")
        if isinstance(leaf, bool):
            raise SweepError(f"{where}: a true/false field cannot be sampled from a range")
        low, high = _coerce(path, leaf, rng["low"], "low"), _coerce(path, leaf, rng["high"], "high")
        lows, highs = (low, high) if isinstance(low, list) else ([low], [high])
        if any(not lo <= hi for lo, hi in zip(lows, highs)):
            raise SweepError(f"{where}: low = {rng['low']!r} must not exceed high = {rng['high']!r}")
        ranges.append((path, low, high))
    if not ranges:
        raise SweepError("sweep key 'sample': names no path to sample; add e.g. \"nodes.user_m\" = { low = [...], high = [...] }")
    return SampleSpec(n, seed, tuple(ranges), include_base)


def _leaf(base_dict: dict[str, Any], path: str, where: str) -> Any:
    """The base scenario's value at ``path`` (so its kind), or a SweepError naming the path."""
    if path in _DERIVED:
        return 1.0
    parts = path.split(".")
    if parts[0] == "adversary":
        advs = base_dict["adversary"]
        if len(parts) != 3 or not parts[1].isdigit():
            raise SweepError(f"{where}: unknown field; an adversary path is 'adversary.I.radius_m' or 'adversary.I.center_m'")
        i = int(parts[1])
        if i >= len(advs):
            raise SweepError(f"{where}: unknown field; the base scenario has {len(advs)} adversaries (indices 0..{len(advs) - 1})")
        if parts[2] not in advs[i]:
            raise SweepError(f"{where}: unknown field; an adversary takes {', '.join(advs[i])}")
        return advs[i][parts[2]]
    if len(parts) != 2 or parts[0] not in base_dict or not isinstance(base_dict[parts[0]], dict):
        sections = [k for k, v in base_dict.items() if isinstance(v, dict)]
        raise SweepError(f"{where}: unknown field; paths are SECTION.KEY with SECTION one of {', '.join(sections)}, "
                         f"adversary.I.KEY, or {', '.join(_DERIVED)}")
    section, key = parts
    if key not in base_dict[section]:
        if section == "nodes" and key == "bs_m":
            raise SweepError(f"{where}: the base scenario has no base station (nodes.bs = false)")
        raise SweepError(f"{where}: unknown field; [{section}] takes {', '.join(base_dict[section])} (units are part of the name)")
    return base_dict[section][key]


def _coerce(path: str, leaf: Any, value: Any, what: str = "") -> Any:
    """A sweep value in the kind of the scenario field it sets (float for a float field, ...)."""
    where = f"sweep axis '{path}'" + (f" {what}" if what else "")
    bad = SweepError(f"{where} = {value!r}: must be {_kind(leaf)} like the scenario field")
    if isinstance(leaf, bool):
        if not isinstance(value, bool):
            raise bad
        return value
    if isinstance(leaf, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if isinstance(leaf, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise bad
        return float(value)
    if isinstance(leaf, list):
        if (not isinstance(value, list) or len(value) != len(leaf)
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)):
            raise bad
        return [float(x) for x in value]
    if isinstance(leaf, str):
        if not isinstance(value, str):
            raise bad
        return value
    raise bad


def _kind(leaf: Any) -> str:
    if isinstance(leaf, bool):
        return "true or false"
    if isinstance(leaf, int):
        return "a whole number"
    if isinstance(leaf, float):
        return "a finite number"
    if isinstance(leaf, list):
        return f"a list of {len(leaf)} numbers"
    return "a string"


# --------------------------------------------------------------------------------------------
# Cases
@dataclass(frozen=True)
class SweepCase:
    """One task: a resolved scenario and what to do with it.

    ``values``: (path, value) of every axis and sampled path, in :attr:`SweepSpec.columns` order;
    ``sample_index`` the geometry's draw (None: the base's geometry); ``key`` :func:`case_key`;
    ``case_id`` its first 12 hex digits (stable across edits of the file that keep the case).
    """

    index: int
    key: str
    scenario: Scenario
    values: tuple[tuple[str, Any], ...]
    sample_index: int | None
    algorithms: tuple[str, ...]
    aircraft: tuple[str, ...]
    modes: tuple[str, ...]
    flight_aware: bool
    cache: bool = True  # look plans up in (and add them to) the plan cache; not part of the key

    @property
    def case_id(self) -> str:
        return self.key[:12]

    def label(self) -> str:
        """The case's grid values (and its draw), for progress lines."""
        parts = [f"{p}={_short(v)}" for p, v in self.values if v is not None and not isinstance(v, list)]
        if any(isinstance(v, list) for _, v in self.values):
            parts.append("base geometry" if self.sample_index is None else f"sample {self.sample_index}")
        return ", ".join(parts) or "base"


def _short(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _apply(base_dict: dict[str, Any], changes: Sequence[tuple[str, Any]]) -> dict[str, Any]:
    """The scenario dict with ``changes`` (path, value) applied; derived paths last."""
    d = json.loads(json.dumps(base_dict))  # a deep copy of plain data
    direct = [(p, v) for p, v in changes if p not in _DERIVED]
    derived = dict((p, v) for p, v in changes if p in _DERIVED)
    paths = {p for p, _ in direct}
    for path, value in direct:
        parts = path.split(".")
        if parts[0] == "adversary":
            d["adversary"][int(parts[1])][parts[2]] = value
        else:
            d[parts[0]][parts[1]] = value
    if "nodes.bs_m" in paths and "mission.start_m" not in paths and base_dict["nodes"].get("bs_m") == base_dict["mission"]["start_m"]:
        d["mission"]["start_m"] = d["nodes"]["bs_m"]
    if "uav.c1_scale" in derived:
        d["uav"]["c1_kg_per_m"] = base_dict["uav"]["c1_kg_per_m"] * derived["uav.c1_scale"]
    if "uav.c2_scale" in derived:
        d["uav"]["c2_kg_m3_per_s4"] = base_dict["uav"]["c2_kg_m3_per_s4"] * derived["uav.c2_scale"]
    if "wind.speed_mps" in derived or "wind.towards_deg" in derived:
        east, north = d["wind"]["east_mps"], d["wind"]["north_mps"]
        speed = derived.get("wind.speed_mps", math.hypot(east, north))
        towards = derived.get("wind.towards_deg", math.degrees(math.atan2(east, north)) if (east or north) else 90.0)
        d["wind"]["east_mps"] = speed * math.sin(math.radians(towards))
        d["wind"]["north_mps"] = speed * math.cos(math.radians(towards))
    return d


def _scenario_for(base_dict: dict[str, Any], changes: Sequence[tuple[str, Any]]) -> Scenario:
    return scenario_from_dict(_apply(base_dict, changes))


def case_key(scenario: Scenario, algorithms: Sequence[str], aircraft: Sequence[str], modes: Sequence[str],
             flight_aware: bool) -> str:
    """64 hex digits: :func:`planner.plan_cache.plan_key` of the case function on the resolved
    scenario, the options named in its name (so the planner's code and solver versions are part
    of it)."""
    from planner.plan_cache import plan_key

    options = json.dumps({"algorithms": list(algorithms), "aircraft": list(aircraft), "modes": list(modes),
                          "flight_aware": flight_aware, "format": "uavrelay.sweep-case/1"}, sort_keys=True)
    return plan_key(f"sweep case {options}", run_case, scenario)


def expand_cases(spec: SweepSpec, *, cache: bool = True) -> list[SweepCase]:
    """Every case of ``spec``, each scenario validated; raises :class:`SweepError` (one line naming
    the axis and value) before any work starts. ``cache``: the cases plan through the plan cache
    (:mod:`planner.plan_cache`; e.g. a flight-aware plan, which ignores the case's ``eta``, is
    planned once for every ``uav.recovery_efficiency`` value)."""
    import numpy as np

    base_dict = scenario_to_dict(spec.base)
    # Each axis value alone on the base first, so that the error names the one value at fault.
    for path, values in spec.axes:
        for value in values:
            try:
                _scenario_for(base_dict, [(path, value)])
            except ScenarioError as exc:
                raise SweepError(f"sweep axis '{path}' = {_short(value)}: {exc}") from None
    grid = [tuple(zip([p for p, _ in spec.axes], combo)) for combo in itertools.product(*(v for _, v in spec.axes))]

    def grid_scenarios(geometry: tuple[tuple[str, Any], ...]) -> list[Scenario]:
        return [_scenario_for(base_dict, [*point, *geometry]) for point in grid]

    geometries: list[tuple[int | None, tuple[tuple[str, Any], ...], list[Scenario]]] = []
    if spec.sample is None or spec.sample.include_base:
        scenarios = []
        for point in grid:
            try:
                scenarios.append(_scenario_for(base_dict, point))
            except ScenarioError as exc:
                raise SweepError(f"sweep case {', '.join(f'{p} = {_short(v)}' for p, v in point)}: {exc}") from None
        base_values = tuple((p, _base_value(base_dict, p)) for p, _, _ in (spec.sample.ranges if spec.sample else ()))
        geometries.append((None, base_values, scenarios))
    if spec.sample is not None:
        rng = np.random.default_rng(spec.sample.seed)
        last: Exception | None = None
        draws = 0
        while len([g for g in geometries if g[0] is not None]) < spec.sample.n:
            draws += 1
            if draws > _DRAWS_PER_SAMPLE * spec.sample.n:
                raise SweepError(f"sweep sample: {draws - 1} draws gave {len(geometries) - (spec.sample.include_base)} of "
                                 f"n = {spec.sample.n} geometries every grid point accepts; the last refusal: {last}")
            geometry = tuple((path, _draw(rng, low, high)) for path, low, high in spec.sample.ranges)
            try:
                scenarios = grid_scenarios(geometry)
            except ScenarioError as exc:
                last = exc
                continue
            geometries.append((len([g for g in geometries if g[0] is not None]), geometry, scenarios))

    cases = []
    for sample_index, geometry, scenarios in geometries:
        for point, scenario in zip(grid, scenarios):
            key = case_key(scenario, spec.algorithms, spec.aircraft, spec.modes, spec.flight_aware)
            values = dict(point) | dict(geometry)
            cases.append(SweepCase(len(cases), key, scenario, tuple((p, values.get(p)) for p in spec.columns),
                                   sample_index, spec.algorithms, spec.aircraft, spec.modes, spec.flight_aware, cache))
    seen: dict[str, SweepCase] = {}
    for case in cases:
        if case.key in seen:
            raise SweepError(f"sweep cases {seen[case.key].index} ({seen[case.key].label()}) and {case.index} "
                             f"({case.label()}) are the same scenario; drop the repeated axis value")
        seen[case.key] = case
    return cases


def _base_value(base_dict: dict[str, Any], path: str) -> Any:
    parts = path.split(".")
    if path in _DERIVED:
        return None
    if parts[0] == "adversary":
        return base_dict["adversary"][int(parts[1])][parts[2]]
    return base_dict[parts[0]][parts[1]]


def _draw(rng: Any, low: Any, high: Any) -> Any:
    if isinstance(low, list):
        return [float(x) for x in rng.uniform(low, high)]
    if isinstance(low, int):
        return int(rng.integers(low, high, endpoint=True))
    return float(rng.uniform(low, high))


# --------------------------------------------------------------------------------------------
# One case
#: results.parquet's columns besides the per-case value columns, with their Arrow types.
FIXED_COLUMNS: tuple[tuple[str, str], ...] = (
    ("case_id", "string"), ("case_index", "int64"), ("case_key", "string"), ("sample_index", "int64"),
    ("plan", "string"), ("aircraft", "string"), ("mode", "string"), ("status", "string"), ("reason", "string"),
    ("flight_aware", "bool"), ("plan_eta", "float64"), ("plan_cached", "bool"), ("converged", "bool"),
    ("ee_bit_per_J", "float64"), ("secrecy_bits", "float64"), ("energy_J", "float64"),
    ("energy_paper_J", "float64"), ("energy_floored_J", "float64"), ("bound_ee_bit_per_J", "float64"),
    ("ratio_to_bound", "float64"),
    ("flown_ee_bit_per_J", "float64"), ("measured_energy_J", "float64"), ("energy_error_pct", "float64"),
    ("energy_error_floored_pct", "float64"), ("energy_error_identified_pct", "float64"),
    ("own_model_error_pct", "float64"), ("brake_J", "float64"), ("track_error_rms_m", "float64"),
    ("plan_seconds", "float64"), ("fly_seconds", "float64"), ("case_seconds", "float64"),
)


@dataclass(frozen=True)
class CaseResult:
    """What a case task returns: its rows (FIXED_COLUMNS keys; the value columns are added by the
    caller, which knows the spec) and its wall time [s]."""

    key: str
    rows: tuple[dict[str, Any], ...]
    seconds: float


def _status(text: str) -> tuple[str, str | None]:
    """'ok' -> ('ok', None); 'failed: X' -> ('failed', 'X'); 'not tracked: X' -> ('not tracked', 'X')."""
    head, sep, rest = text.partition(": ")
    return (head, rest) if sep else (text, None)


def _pct(model: float | None, measured: float | None) -> float | None:
    if model is None or measured is None or not measured > 0:
        return None
    return 100.0 * (model - measured) / measured


def run_case(case: SweepCase) -> CaseResult:
    """Plan, fly and summarise one case (module docstring); never raises for a failed plan or flight.

    Plans: ``ALGORITHMS[name](scenario)`` (:data:`uavrelay.pipeline.ALGORITHMS`; from the plan cache
    when ``case.cache`` and it holds the plan: ``plan_cached`` true, ``plan_seconds`` the look-up), judged by
    :func:`uavrelay.summary.plan_entry` against :func:`planner.bound.ee_upper_bound` of the scenario
    the plan was made for (for a flight-aware plan: its airframe's c1, c2, mass and limits); with airframes
    and ``flight_aware``, ``flight_aware_<airframe>`` = Algorithm 1 on
    :func:`flight_sim.validation.airframe_scenario` (``eta = 0``, the identified c1, c2, mass, limits).
    Flights: :func:`flight_sim.fly.fly` in the scenario's wind (:func:`uavrelay.pipeline.flight_wind_ned_mps`),
    summarised by :func:`uavrelay.pipeline.flight_summary` (validate's entry) and ranked per airframe
    and mode by :func:`flight_sim.validation.ee_ranking` (flown EE = secrecy on the flown path over
    the measured thrust work).
    """
    from flight_sim.fly import fly
    from flight_sim.identify import identify
    from flight_sim.validation import airframe_scenario, ee_ranking
    from planner.algorithms import algorithm1
    from planner.bound import ee_upper_bound

    from .pipeline import ALGORITHMS, flight_aware_plan_name, flight_summary, flight_wind_ned_mps
    from .summary import plan_entry

    from planner.plan_cache import PlanCache, plan_key

    t_case = time.perf_counter()
    s = case.scenario
    store = PlanCache()
    bound = ee_upper_bound(s).ee_max_bit_per_J
    common = {"case_id": case.case_id, "case_index": case.index, "case_key": case.key, "sample_index": case.sample_index,
              "bound_ee_bit_per_J": bound}
    rows: list[dict[str, Any]] = []
    plans: dict[str, Any] = {}
    plan_rows: dict[str, dict[str, Any]] = {}

    def plan(name: str, fn: Callable[[Scenario], Any], scenario: Scenario, flight_aware: bool) -> None:
        t0 = time.perf_counter()
        row = {**common, "plan": name, "flight_aware": flight_aware, "plan_eta": scenario.recovery_efficiency,
               "plan_cached": False}
        try:
            key = plan_key(name, fn, scenario) if case.cache else None
            traj = store.get(key) if key is not None else None
            if traj is not None:
                row["plan_cached"] = True
            else:
                traj = fn(scenario).replace(algorithm=name)
                if key is not None:
                    try:
                        store.put(key, traj)
                    except OSError:  # a cache that cannot be written costs time, not results
                        pass
            # the bound of the model the plan was made with: a flight-aware plan's c1, c2 are its airframe's
            own_bound = bound if scenario is s else ee_upper_bound(scenario).ee_max_bit_per_J
            row["bound_ee_bit_per_J"] = own_bound
            entry = plan_entry(traj, ee_max_bit_per_J=own_bound)
        except Exception as exc:  # a solver failure is a row, and the case goes on (module docstring)
            row.update(status="failed", reason=f"planning: {type(exc).__name__}: {exc}".replace("\n", " "),
                       plan_seconds=time.perf_counter() - t0)
            rows.append(row)
            return
        row.update(status="ok", reason=None if entry.converged else entry.status, converged=entry.converged,
                   ee_bit_per_J=entry.metrics.ee_bit_per_J, secrecy_bits=entry.metrics.secrecy_bits,
                   energy_J=entry.metrics.energy_J, energy_paper_J=entry.metrics.energy_paper_J,
                   energy_floored_J=entry.metrics.energy_floored_J, ratio_to_bound=entry.ratio_to_bound,
                   plan_seconds=time.perf_counter() - t0)
        rows.append(row)
        plans[name] = traj
        plan_rows[name] = row

    for name in case.algorithms:
        plan(name, ALGORITHMS[name], s, False)
    idents = {}
    for aircraft in case.aircraft:
        try:
            idents[aircraft] = identify(aircraft)
        except Exception as exc:
            rows.append({**common, "plan": None, "aircraft": aircraft, "status": "failed",
                         "reason": f"identify {aircraft}: {type(exc).__name__}: {exc}"})
            continue
        if case.flight_aware:
            try:
                own = airframe_scenario(s, idents[aircraft], recovery_efficiency=0.0)
            except ValueError as exc:
                rows.append({**common, "plan": flight_aware_plan_name(aircraft), "flight_aware": True, "status": "failed",
                             "reason": f"no flight-aware scenario: {exc}"})
                continue
            plan(flight_aware_plan_name(aircraft), algorithm1, own, True)

    wind_ned = flight_wind_ned_mps(s)
    for aircraft, ident in idents.items():
        names = [n for n in plans if not plan_rows[n]["flight_aware"] or n == flight_aware_plan_name(aircraft)]
        for mode in case.modes:
            results, entries, seconds = {}, {}, {}
            flying = list(names)
            for name in list(flying):
                t0 = time.perf_counter()
                try:
                    res = fly(plans[name], aircraft=aircraft, mode=mode, wind_ned_mps=wind_ned,
                              identified=ident.coefficients)
                    results[name], entries[name] = res, flight_summary(res, plans[name], name, ident)
                except Exception as exc:  # fly reports a JSBSim abort in its status; anything else lands here
                    flying.remove(name)
                    rows.append({**plan_rows[name], "aircraft": aircraft, "mode": mode, "status": "failed",
                                 "reason": f"flight: {type(exc).__name__}: {exc}".replace("\n", " ")[:500],
                                 "fly_seconds": time.perf_counter() - t0})
                    continue
                seconds[name] = time.perf_counter() - t0
            ranking = ee_ranking({n: plans[n] for n in flying}, results) if flying else None
            for name in flying:
                e = entries[name]
                status, reason = _status(e.status)
                thrust = e.measured_energy_J["thrust_power"] if results[name].finished else None
                rows.append({**plan_rows[name], "aircraft": aircraft, "mode": mode, "status": status, "reason": reason,
                             "flown_ee_bit_per_J": ranking.plan(name).flown_ee_bit_per_J, "measured_energy_J": thrust,
                             "energy_error_pct": e.energy_error_pct, "energy_error_floored_pct": e.energy_error_floored_pct,
                             "energy_error_identified_pct": _pct(e.model_energy_identified_J, thrust),
                             "own_model_error_pct": e.own_model_error_pct,
                             "brake_J": e.measured_energy_J["brake"] if thrust is not None else None,
                             "track_error_rms_m": e.track_error_rms_m, "fly_seconds": seconds[name]})
    seconds = time.perf_counter() - t_case
    for row in rows:
        row["case_seconds"] = seconds
    return CaseResult(case.key, tuple(rows), seconds)


# --------------------------------------------------------------------------------------------
# The results
def _schema(spec: SweepSpec, cases: Sequence[SweepCase]) -> Any:
    import pyarrow as pa

    types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
    fields = [pa.field(name, types[kind]) for name, kind in FIXED_COLUMNS]
    for i, path in enumerate(spec.columns):
        example = next((dict(c.values)[path] for c in cases if dict(c.values).get(path) is not None), 0.0)
        kind = (pa.bool_() if isinstance(example, bool) else pa.int64() if isinstance(example, int)
                else pa.list_(pa.float64()) if isinstance(example, list) else pa.string() if isinstance(example, str)
                else pa.float64())
        fields.insert(4 + i, pa.field(path, kind))
    return pa.schema(fields)


def _table(rows: Sequence[Mapping[str, Any]], case: SweepCase | None, schema: Any) -> Any:
    import pyarrow as pa

    values = dict(case.values) if case is not None else {}
    full = [{name: (values.get(name) if name in values else row.get(name)) for name in schema.names} for row in rows]
    return pa.Table.from_pylist(full, schema=schema)


def _write_parquet(path: Path, table: Any) -> None:
    import pyarrow.parquet as pq

    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """``results.parquet`` (or a case file) as a list of row dicts."""
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


# --------------------------------------------------------------------------------------------
# The sweep
class SweepReporter:
    """Progress sink of :func:`run_sweep`; the CLI draws a bar, tests pass this silent one."""

    def start(self, total: int, done: int, engine: str) -> None:
        pass

    def case_done(self, case: SweepCase, failed: bool, message: str) -> None:
        pass

    def note(self, message: str) -> None:
        pass


class RichSweepReporter(SweepReporter):
    """A progress bar on stderr: cases done / failed / remaining, elapsed time and ETA; one line per
    failed case. Use as a context manager (the bar stops at the end, or before an error line)."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.console = Console(stderr=True, highlight=False)
        self.progress = Progress(TextColumn("[bold]sweep[/]"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[counts]}"), TimeElapsedColumn(), TextColumn("ETA"),
                                 TimeRemainingColumn(), console=self.console)
        self.task = None
        self.total = self.done = self.failed = 0

    def _counts(self) -> str:
        return f"done {self.done}, failed {self.failed}, remaining {self.total - self.done - self.failed}"

    def start(self, total: int, done: int, engine: str) -> None:
        self.total, self.done = total, done
        self.console.print(f"{total} cases, {done} done before, {total - done} to run on {engine}")
        self.progress.start()
        self.task = self.progress.add_task("sweep", total=total, completed=done, counts=self._counts())

    def case_done(self, case: SweepCase, failed: bool, message: str) -> None:
        if failed:
            self.failed += 1
            self.progress.console.print(f"[red]case {case.index} ({case.case_id}: {case.label()})[/] {message}")
        else:
            self.done += 1
        self.progress.update(self.task, advance=1, counts=self._counts())

    def note(self, message: str) -> None:
        self.progress.console.print(message)

    def __enter__(self) -> "RichSweepReporter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()


@dataclass(frozen=True)
class SweepRun:
    """What :func:`run_sweep` did: ``cases`` in all, ``resumed`` found done, ``computed`` run now,
    ``failed`` the ids of cases with a failed row (plan, flight or the task itself)."""

    out_dir: Path
    results_path: Path
    cases: int
    resumed: int
    computed: int
    failed: tuple[str, ...]
    rows: int
    wall_seconds: float


def _case_failed(rows: Sequence[Mapping[str, Any]]) -> bool:
    return any(r.get("status") == "failed" for r in rows)


def run_sweep(spec: SweepSpec, out_dir: str | Path, *, executor: Executor | None = None,
              case_fn: Callable[[SweepCase], CaseResult] = run_case, reporter: SweepReporter | None = None,
              engine: str = "this process", report: bool = True, cases: Sequence[SweepCase] | None = None,
              cache: bool = True) -> SweepRun:
    """Run every case of ``spec`` not already done in ``out_dir``; write ``results.parquet`` and
    (with ``report``) ``sweep_report.md`` and ``figures/``.

    ``executor`` runs ``case_fn(case)`` per case (None: in this process, in order); ``case_fn``
    must be picklable by the executor (a module-level function). Cases are expanded and validated
    first (:func:`expand_cases`: a :class:`SweepError` before anything is written). A case's file
    is written as soon as its task returns; Ctrl-C cancels what has not run, and the next call
    resumes. A task that raises or whose worker died (``KilledWorker``) is one failed row.
    ``cases``: :func:`expand_cases` of ``spec`` when the caller has them already; else they are
    expanded here, planning through the plan cache unless ``cache`` is False.
    """
    t0 = time.perf_counter()
    rep = reporter or SweepReporter()
    cases = list(expand_cases(spec, cache=cache) if cases is None else cases)
    out = Path(out_dir)
    layout = RunDirectory(out)
    schema = _schema(spec, cases)
    atomic_write_text(layout.sweep_spec_path, spec.text or "")
    case_dir = layout.cases_dir
    todo = [c for c in cases if not (case_dir / f"{c.key}.parquet").is_file()]
    resumed = len(cases) - len(todo)
    rep.start(len(cases), resumed, engine)
    failures: dict[str, Any] = {}
    failed_ids: set[str] = set()

    def finished(case: SweepCase, result: CaseResult | None, error: BaseException | None) -> None:
        if result is not None:
            table = _table(result.rows, case, schema)
            _write_parquet(case_dir / f"{case.key}.parquet", table)
            bad = _case_failed(result.rows)
            message = f"{len(result.rows)} rows in {result.seconds:.1f} s" + (
                f"; failed: {next(r['reason'] for r in result.rows if r.get('status') == 'failed')}" if bad else "")
        else:
            reason = _failure_reason(error)
            failures[case.key] = _table([{"case_id": case.case_id, "case_index": case.index, "case_key": case.key,
                                          "sample_index": case.sample_index, "status": "failed", "reason": reason}],
                                        case, schema)
            bad, message = True, f"failed: {reason}"
        if bad:
            failed_ids.add(case.case_id)
        rep.case_done(case, bad, message)

    if executor is None:
        for case in todo:
            try:
                result, error = case_fn(case), None
            except Exception as exc:
                result, error = None, exc
            finished(case, result, error)
    else:
        futures = {executor.submit(case_fn, case): case for case in todo}
        try:
            for fut in as_completed(futures):
                try:
                    result, error = fut.result(), None
                except Exception as exc:  # the task raised, or its worker died: a failed row (docstring)
                    result, error = None, exc
                finished(futures[fut], result, error)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise

    # The union, in case order: every case's file (this run's and earlier ones'), and this run's failures.
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = []
    for case in cases:
        path = case_dir / f"{case.key}.parquet"
        if path.is_file():
            table = pq.read_table(path).select(schema.names).cast(schema)
            if _case_failed(table.select(["status"]).to_pylist()):
                failed_ids.add(case.case_id)
            tables.append(table)
        elif case.key in failures:
            tables.append(failures[case.key])
    results = pa.concat_tables(tables) if tables else schema.empty_table()
    results_path = layout.results_path
    _write_parquet(results_path, results)
    run = SweepRun(out, results_path, len(cases), resumed, len(todo), tuple(sorted(failed_ids)), results.num_rows,
                   time.perf_counter() - t0)
    if report:
        from .sweep_report import write_sweep_report

        write_sweep_report(out, spec, engine=engine, wall_seconds=run.wall_seconds)
    return run


def _failure_reason(error: BaseException | None) -> str:
    name = type(error).__name__
    if name == "KilledWorker":
        return ("worker killed: the process running this case died on every attempt (a JSBSim abort, the memory "
                f"limit, or a signal): {str(error).splitlines()[0][:300]}")
    return f"task raised {name}: {str(error).splitlines()[0][:300] if str(error) else ''}"


def case_summary(cases: Sequence[SweepCase]) -> str:
    """One line: how many cases, from how many grid points and geometries."""
    geometries = len({c.sample_index for c in cases})
    return f"{len(cases)} cases ({len(cases) // max(geometries, 1)} grid points x {geometries} geometries)"

