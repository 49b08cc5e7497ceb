"""The scenario: nodes, channel, radio and airframe limits, and the mission horizon.

A scenario is loaded from a preset name (``paper``, ``zeng2017``; MODEL.md "Presets") or from a
TOML file, and validated completely before any work starts: every bad field raises
:class:`ScenarioError` naming the field, the value and the rule.

TOML layout (every key carries its unit; a key with another unit is rejected as unknown)::

    preset = "paper"            # optional: start from a preset, override what follows
    name = "my-scenario"

    [nodes]
    user_m = [0.0, 0.0]         # east, north of the scenario origin [m]
    bs_m = [650.0, 170.0]       # base station [m]; omit (with bs = false) for a UAV source
    bs = true                   # false: the UAV is the data source (no BS link, no causality)

    [[adversary]]               # zero or more uncertainty disks
    center_m = [-200.0, 0.0]
    radius_m = 60.0

    [channel]
    bandwidth_Hz = 1e6
    noise_dBm = -110.0
    beta0_dB = -60.0            # channel power gain at 1 m

    [power]
    uav_peak_W = 1.0
    uav_avg_W = 0.5
    bs_peak_W = 4.0
    bs_avg_W = 1.0

    [uav]
    altitude_m = 100.0
    c1_kg_per_m = 9.26e-4       # P = c1 v^3 + ...  [W s^3 / m^3 = kg / m]
    c2_kg_m3_per_s4 = 2250.0    # ... + c2 / v (1 + a^2/g^2)  [W m / s = kg m^3 / s^4]
    v_min_mps = 3.0
    v_max_mps = 100.0
    a_max_mps2 = 5.0
    mass_kg = 10.0
    g_mps2 = 9.81
    recovery_efficiency = 1.0   # eta in [0, 1]: share of shed kinetic energy recovered (1: the paper)

    [wind]                      # steady wind, the direction it blows towards [m/s]
    east_mps = 0.0
    north_mps = 0.0

    [mission]
    horizon_s = 120.0
    slots = 200
    periodic = true             # closed loop: q[N+1] = q[1], v[N+1] = v[1]
    start_m = [650.0, 170.0]    # where the loop starts and ends (default: over the BS)

    [home]                      # geodetic origin of the east-north frame, for MAVLink export
    lat_deg = 47.397742
    lon_deg = 8.545594
    alt_m = 488.0
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .energy import EnergyModel
from .errors import InputError
from .files import parse_toml_limited, read_text_limited

__all__ = [
    "AirframeLimits",
    "airframe_scenario",
    "Disk",
    "Home",
    "Scenario",
    "ScenarioError",
    "PRESETS",
    "load_scenario",
    "MAX_SLOTS",
    "MAX_HORIZON_S",
    "MAX_POSITION_M",
    "MAX_SPEED_MPS",
    "MAX_ALTITUDE_M",
    "MAX_MAGNITUDE",
    "MAX_SCENARIO_FILE_BYTES",
    "check_name",
    "check_home",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_to_toml",
]


class ScenarioError(InputError):
    """A scenario field breaks a rule; the message names the field, the value and the rule."""


# -- limits (README "Reliability"): each refused at load with its range --------------------------
MAX_SLOTS = 5000
"""Most slots N a scenario may have. Every planner step is one convex problem with O(N)
variables and constraints (MODEL.md); 100,000 slots ran for minutes at 1.7 GB before the first
iteration (issue 12). Measured on the shared two-core machine (one Algorithm 1 iteration on the
paper preset): N = 1000 in 11.8 s at 186 MB peak, N = 5000 in 227 s at 789 MB, so a 5000-slot
plan still fits any machine's memory and shows its progress every few minutes; its trajectory
file is 1.0 MB."""

MAX_HORIZON_S = 3600.0
"""Longest mission horizon T [s]: one hour, a small fixed-wing's endurance, and what a JSBSim
flight of the plan must then simulate (at 120 Hz: 432,000 steps)."""

MAX_POSITION_M = 100_000.0
"""Largest |east| or |north| [m] of any point (nodes, start, adversaries, a plan's positions):
the east-north tangent plane around home, which the missions, the flight's guidance and the
recording share, is a local frame (the tangent plane departs from the ellipsoid by d^2 / 2R =
0.8 km at 100 km). A point at 1e308 m is refused, not turned into a one-waypoint mission."""

MAX_SPEED_MPS = 340.0
"""Largest uav.v_max_mps [m/s]: the speed of sound at sea level; the power model (c1 v^3 +
c2 / v) is a subsonic one and no airframe of the project flies faster."""

MAX_ALTITUDE_M = 10_000.0
"""Largest uav.altitude_m above home and |home.alt_m| [m]: within JSBSim's standard atmosphere
and far above any small UAV's ceiling."""

MAX_MAGNITUDE = 1e12
"""Largest magnitude of any other number of a scenario (SI units; dB fields: 300 dB): beyond
any physical value here, and small enough that the energy model (c1 v^3) and the rates stay
far inside the double range (10 ** (1e5 / 10) raised OverflowError before)."""

MAX_DB = 300.0
"""Largest |noise_dBm| and |beta0_dB| (10^30 in linear units)."""

MAX_SCENARIO_FILE_BYTES = 2**20
"""Largest scenario TOML file [bytes] (1 MiB; a resolved scenario is about 3 kB)."""

MAX_NAME_CHARS = 64
"""Longest scenario name a file may give (it names a run directory; the names derived from it,
``NAME-non-robust`` and ``NAME-AIRFRAME``, must stay within the file systems' 255 bytes, and
:func:`validate` allows those up to :data:`MAX_DERIVED_NAME_CHARS`)."""

MAX_DERIVED_NAME_CHARS = 200


def check_name(value: Any, field_name: str = "name", error: type[InputError] | None = None, *,
               max_chars: int = MAX_NAME_CHARS, what: str = "scenario field") -> str:
    """``value`` if it is a valid file name (a run's name is a directory under ``runs/``, not a
    path): a non-empty string of at most ``max_chars`` characters, no ``/`` or ``\\``,
    not ``.`` or ``..``, no control character (NUL included), not starting with ``-`` (it would
    read as an option) and no leading or trailing space. Raises ``error`` (default
    :class:`ScenarioError`) naming the field (``what 'field_name'``), the value and the rule."""
    err = error or ScenarioError
    rule = None
    if not isinstance(value, str) or not value:
        rule = "must be a non-empty string"
    elif len(value) > max_chars:
        rule = f"must have at most {max_chars} characters (it has {len(value)})"
    elif "/" in value or "\\" in value or value in (".", ".."):
        rule = "must be a file name, not a path (no '/', '\\', '.' or '..'): it names the run directory"
    elif any(ord(c) < 32 or ord(c) == 127 for c in value):
        rule = "must not hold control characters (NUL included)"
    elif value.startswith("-") or value != value.strip():
        rule = "must not start with '-' or begin or end with a space"
    if rule is not None:
        shown = value if not isinstance(value, str) or len(value) <= 120 else value[:120] + "..."
        raise err(f"{what} '{field_name}' = {shown!r}: {rule}")
    return value


@dataclass(frozen=True)
class Disk:
    """An adversary's uncertainty disk: it lies somewhere within ``radius_m`` of ``center_m``."""

    center_m: tuple[float, float]
    radius_m: float


@dataclass(frozen=True)
class Home:
    """Geodetic position of the scenario origin (east = north = up = 0).

    The default is a field near Zurich at sea-level-corrected ground height, chosen because
    JSBSim's gravity there (latitude about 47.4 deg) is 9.81 m/s^2 (MODEL.md: gravity depends on
    latitude).
    """

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_m: float = 488.0


@dataclass(frozen=True)
class Scenario:
    """A fully resolved scenario, SI units throughout (MODEL.md "Conventions").

    Positions are (east, north) in metres of the scenario origin. ``bs_m`` is ``None`` when the
    UAV itself is the data source (Zeng & Zhang's single-user setting): then there is no BS link
    and no information-causality constraint. ``recovery_efficiency`` is the energy model's
    ``eta`` (:class:`planner.energy.EnergyModel`: 1 the paper's free braking, 0 none);
    ``wind_en_mps`` the steady wind (east, north) [m/s] the UAV flies in: speeds, drag power and
    the kinetic term are air-relative, ``v - wind`` (MODEL.md "Steady wind").
    """

    name: str
    user_m: tuple[float, float]
    bs_m: tuple[float, float] | None
    adversaries: tuple[Disk, ...]
    bandwidth_Hz: float
    noise_dBm: float
    beta0_dB: float
    uav_peak_W: float
    uav_avg_W: float
    bs_peak_W: float
    bs_avg_W: float
    altitude_m: float
    c1_kg_per_m: float
    c2_kg_m3_per_s4: float
    v_min_mps: float
    v_max_mps: float
    a_max_mps2: float
    mass_kg: float
    g_mps2: float
    horizon_s: float
    slots: int
    periodic: bool
    start_m: tuple[float, float]
    home: Home = field(default_factory=Home)
    recovery_efficiency: float = 1.0
    wind_en_mps: tuple[float, float] = (0.0, 0.0)

    # -- derived quantities ------------------------------------------------------------------
    @property
    def dt_s(self) -> float:
        """Slot length ``dt = T / N`` [s]."""
        return self.horizon_s / self.slots

    @property
    def noise_W(self) -> float:
        """Noise power ``sigma^2`` [W]."""
        return 10.0 ** (self.noise_dBm / 10.0) * 1e-3

    @property
    def beta0(self) -> float:
        """Channel power gain at the 1 m reference distance [linear]."""
        return 10.0 ** (self.beta0_dB / 10.0)

    @property
    def gamma_m2_per_W(self) -> float:
        """Reference SNR ``gamma = beta0 / sigma^2`` [m^2 / W] (MODEL.md)."""
        return self.beta0 / self.noise_W

    @property
    def energy_model(self) -> EnergyModel:
        """The energy model this scenario plans and judges with (c1, c2, mass, g, eta)."""
        return EnergyModel(self.c1_kg_per_m, self.c2_kg_m3_per_s4, self.mass_kg, self.g_mps2, self.recovery_efficiency)

    @property
    def has_wind(self) -> bool:
        return self.wind_en_mps != (0.0, 0.0)

    def air_velocity_mps(self, v_ground_mps: np.ndarray) -> np.ndarray:
        """Air-relative velocity ``v - wind`` (..., 2) [m/s] of ground velocities (docs/model.md "Steady wind")."""
        return np.asarray(v_ground_mps, dtype=float) - np.asarray(self.wind_en_mps, dtype=float)

    @property
    def has_bs(self) -> bool:
        return self.bs_m is not None

    @property
    def forwarding_slots(self) -> slice:
        """The slots in which the UAV transmits, as a slice of the (N,) per-slot arrays: 2..N with a
        BS (information causality: nothing to forward in slot 1), 1..N when the UAV is the source."""
        return slice(1, None) if self.has_bs else slice(None)

    def with_changes(self, **changes: Any) -> "Scenario":
        """A validated copy with some fields replaced (e.g. ``adversaries=...``)."""
        new = dataclasses.replace(self, **changes)
        validate(new)
        return new

    def non_robust(self) -> "Scenario":
        """The same scenario with every uncertainty radius set to 0 (the non-robust planner's view)."""
        return self.with_changes(
            adversaries=tuple(Disk(d.center_m, 0.0) for d in self.adversaries),
            name=f"{self.name}-non-robust",
        )


# --------------------------------------------------------------------------------------------
# TOML schema: section -> key -> (Scenario field, kind). Kinds: "float", "pos", "int", "bool", "str".
_SCHEMA: dict[str, dict[str, tuple[str, str]]] = {
    "": {"name": ("name", "str")},
    "nodes": {"user_m": ("user_m", "pos"), "bs_m": ("bs_m", "pos"), "bs": ("_bs", "bool")},
    "channel": {
        "bandwidth_Hz": ("bandwidth_Hz", "float"),
        "noise_dBm": ("noise_dBm", "float"),
        "beta0_dB": ("beta0_dB", "float"),
    },
    "power": {
        "uav_peak_W": ("uav_peak_W", "float"),
        "uav_avg_W": ("uav_avg_W", "float"),
        "bs_peak_W": ("bs_peak_W", "float"),
        "bs_avg_W": ("bs_avg_W", "float"),
    },
    "uav": {
        "altitude_m": ("altitude_m", "float"),
        "c1_kg_per_m": ("c1_kg_per_m", "float"),
        "c2_kg_m3_per_s4": ("c2_kg_m3_per_s4", "float"),
        "v_min_mps": ("v_min_mps", "float"),
        "v_max_mps": ("v_max_mps", "float"),
        "a_max_mps2": ("a_max_mps2", "float"),
        "mass_kg": ("mass_kg", "float"),
        "g_mps2": ("g_mps2", "float"),
        "recovery_efficiency": ("recovery_efficiency", "float"),
    },
    "wind": {"east_mps": ("east_mps", "float"), "north_mps": ("north_mps", "float")},
    "mission": {
        "horizon_s": ("horizon_s", "float"),
        "slots": ("slots", "int"),
        "periodic": ("periodic", "bool"),
        "start_m": ("start_m", "pos"),
    },
    "home": {"lat_deg": ("lat_deg", "float"), "lon_deg": ("lon_deg", "float"), "alt_m": ("alt_m", "float")},
}
_ADVERSARY_KEYS = {"center_m": "pos", "radius_m": "float"}
# Scenario field -> "section.key" as a TOML file spells it, for error messages.
_QUALIFIED = {fname: (f"{sec}.{key}" if sec else key) for sec, keys in _SCHEMA.items() for key, (fname, _) in keys.items()}
_QUALIFIED["wind_en_mps"] = "wind"

_PAPER: dict[str, Any] = {
    "name": "paper",
    "nodes": {"user_m": [0.0, 0.0], "bs_m": [650.0, 170.0], "bs": True},
    "adversary": [
        {"center_m": [-200.0, 0.0], "radius_m": 60.0},
        {"center_m": [0.0, 100.0], "radius_m": 30.0},
    ],
    "channel": {"bandwidth_Hz": 1e6, "noise_dBm": -110.0, "beta0_dB": -60.0},
    "power": {"uav_peak_W": 1.0, "uav_avg_W": 0.5, "bs_peak_W": 4.0, "bs_avg_W": 1.0},
    "uav": {
        "altitude_m": 100.0,
        "c1_kg_per_m": 9.26e-4,
        "c2_kg_m3_per_s4": 2250.0,
        "v_min_mps": 3.0,
        "v_max_mps": 100.0,
        "a_max_mps2": 5.0,
        "mass_kg": 10.0,
        "g_mps2": 9.81,
        "recovery_efficiency": 1.0,
    },
    "wind": {"east_mps": 0.0, "north_mps": 0.0},
    "mission": {"horizon_s": 120.0, "slots": 200, "periodic": True, "start_m": [650.0, 170.0]},
    "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0},
}

_ZENG2017: dict[str, Any] = {
    "name": "zeng2017",
    "nodes": {"user_m": [0.0, 0.0], "bs": False},
    "adversary": [],
    # 10 dBm transmit power, beta0 = -50 dB, noise -110 dBm: 30 dB SNR straight above the user.
    "channel": {"bandwidth_Hz": 1e6, "noise_dBm": -110.0, "beta0_dB": -50.0},
    "power": {"uav_peak_W": 0.01, "uav_avg_W": 0.01, "bs_peak_W": 0.0, "bs_avg_W": 0.0},
    "uav": dict(_PAPER["uav"]),
    "wind": dict(_PAPER["wind"]),
    "mission": {"horizon_s": 120.0, "slots": 200, "periodic": True, "start_m": [300.0, 0.0]},
    "home": dict(_PAPER["home"]),
}

PRESETS: dict[str, dict[str, Any]] = {"paper": _PAPER, "zeng2017": _ZENG2017}


# --------------------------------------------------------------------------------------------
def _fail(field_name: str, value: Any, rule: str) -> ScenarioError:
    return ScenarioError(f"scenario field '{field_name}' = {value!r}: {rule}")


def _number(path: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(path, value, "must be a number (units are in the key's name)")
    try:
        x = float(value)
    except OverflowError:
        raise _fail(path, value, "is outside the range of a double") from None
    if not math.isfinite(x):
        raise _fail(path, value, "must be finite (no NaN or infinity)")
    return x


def _convert(path: str, kind: str, value: Any) -> Any:
    if kind == "float":
        return _number(path, value)
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(path, value, "must be a whole number")
        return int(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise _fail(path, value, "must be true or false")
        return value
    if kind == "str":
        return check_name(value, path)
    if kind == "pos":
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise _fail(path, value, "must be a pair [east_m, north_m]")
        return (_number(path, value[0]), _number(path, value[1]))
    raise AssertionError(kind)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build and validate a scenario from the TOML layout (see the module docstring).

    A ``preset`` key starts from that preset; every other key overrides it. Unknown sections
    or keys (including a known quantity in another unit, e.g. ``altitude_ft``) are rejected.
    """
    data = dict(data)
    preset = data.pop("preset", None)
    if preset is not None:
        if not isinstance(preset, str) or preset not in PRESETS:
            raise _fail("preset", preset, f"must be one of {sorted(PRESETS)}")
        data = _merge(PRESETS[preset], data)

    fields: dict[str, Any] = {}
    home: dict[str, float] = {}
    wind: dict[str, float] = {}
    for key, value in data.items():
        if key == "adversary":
            continue
        if key in _SCHEMA[""]:
            fname, kind = _SCHEMA[""][key]
            fields[fname] = _convert(key, kind, value)
            continue
        if key not in _SCHEMA or not isinstance(value, dict):
            raise _fail(key, value, f"unknown key; known sections are {sorted(k for k in _SCHEMA if k)} and [[adversary]]")
        for sub, subvalue in value.items():
            path = f"{key}.{sub}"
            if sub not in _SCHEMA[key]:
                raise _fail(path, subvalue, f"unknown key; [{key}] takes {sorted(_SCHEMA[key])} (units are part of the name)")
            fname, kind = _SCHEMA[key][sub]
            target = home if key == "home" else wind if key == "wind" else fields
            target[fname] = _convert(path, kind, subvalue)

    adversaries = []
    raw_adv = data.get("adversary", [])
    if not isinstance(raw_adv, list):
        raise _fail("adversary", raw_adv, "must be an array of tables [[adversary]]")
    for i, adv in enumerate(raw_adv):
        if not isinstance(adv, dict):
            raise _fail(f"adversary[{i}]", adv, "must be a table with center_m and radius_m")
        for sub in adv:
            if sub not in _ADVERSARY_KEYS:
                raise _fail(f"adversary[{i}].{sub}", adv[sub], f"unknown key; an adversary takes {sorted(_ADVERSARY_KEYS)}")
        for sub in _ADVERSARY_KEYS:
            if sub not in adv:
                raise _fail(f"adversary[{i}].{sub}", None, "is required")
        adversaries.append(
            Disk(_convert(f"adversary[{i}].center_m", "pos", adv["center_m"]), _number(f"adversary[{i}].radius_m", adv["radius_m"]))
        )

    has_bs = fields.pop("_bs", "bs_m" in fields)
    if not has_bs:
        fields["bs_m"] = None
    elif "bs_m" not in fields:
        raise _fail("nodes.bs_m", None, "is required when nodes.bs = true")
    if "start_m" not in fields:
        fields["start_m"] = fields["bs_m"] if fields.get("bs_m") is not None else fields.get("user_m")
    fields["adversaries"] = tuple(adversaries)
    fields["home"] = Home(**home)
    fields["wind_en_mps"] = (wind.get("east_mps", 0.0), wind.get("north_mps", 0.0))

    optional = {"home", "recovery_efficiency"}
    missing = [f.name for f in dataclasses.fields(Scenario) if f.name not in fields and f.name not in optional]
    if missing:
        raise _fail(missing[0], None, "is required (no preset given to take it from)")
    scenario = Scenario(**fields)
    validate(scenario)
    return scenario


def validate(s: Scenario) -> None:
    """Check every rule; raise :class:`ScenarioError` on the first broken one."""

    def positive(name: str, value: float) -> None:
        if not value > 0:
            raise _fail(_QUALIFIED.get(name, name), value, "must be > 0")

    # Scenarios built in Python (with_changes, dataclasses.replace) skip the TOML parser's checks.
    check_name(s.name, "name", max_chars=MAX_DERIVED_NAME_CHARS)
    if isinstance(s.slots, bool) or not isinstance(s.slots, (int, np.integer)):
        raise _fail("mission.slots", s.slots, "must be a whole number")
    for f in dataclasses.fields(Scenario):
        value = getattr(s, f.name)
        if isinstance(value, float):
            if not math.isfinite(value):
                raise _fail(_QUALIFIED.get(f.name, f.name), value, "must be finite (no NaN or infinity)")
            db = f.name.endswith("_dB") or f.name.endswith("_dBm")
            limit = MAX_DB if db else MAX_MAGNITUDE
            if abs(value) > limit:
                raise _fail(_QUALIFIED.get(f.name, f.name), value, f"must lie in [-{limit:g}, {limit:g}] "
                            f"(planner.scenario.{'MAX_DB' if db else 'MAX_MAGNITUDE'})")
    for name, point in (("user_m", s.user_m), ("bs_m", s.bs_m), ("start_m", s.start_m), ("wind_en_mps", s.wind_en_mps)):
        if point is not None and not all(math.isfinite(x) for x in point):
            raise _fail(_QUALIFIED[name], point, "must be finite (no NaN or infinity)")
        if point is not None and name != "wind_en_mps" and max(abs(x) for x in point) > MAX_POSITION_M:
            raise _fail(_QUALIFIED[name], point, f"must lie within {MAX_POSITION_M:g} m of the origin in east and north "
                        "(a local east-north frame; planner.scenario.MAX_POSITION_M)")
    for i, d in enumerate(s.adversaries):
        if not all(math.isfinite(x) for x in (*d.center_m, d.radius_m)):
            raise _fail(f"adversary[{i}]", d, "must be finite (no NaN or infinity)")
        if max(abs(x) for x in d.center_m) > MAX_POSITION_M or d.radius_m > MAX_POSITION_M:
            raise _fail(f"adversary[{i}].center_m", list(d.center_m), f"centre and radius must lie within {MAX_POSITION_M:g} m "
                        "(a local east-north frame; planner.scenario.MAX_POSITION_M)")

    def non_negative(name: str, value: float) -> None:
        if not value >= 0:
            raise _fail(name, value, "must be >= 0 (no negative powers or radii)")

    for name in ("bandwidth_Hz", "altitude_m", "c1_kg_per_m", "c2_kg_m3_per_s4", "v_min_mps",
                 "v_max_mps", "a_max_mps2", "mass_kg", "g_mps2", "horizon_s"):
        positive(name, getattr(s, name))
    if s.slots < 3:
        raise _fail("mission.slots", s.slots, "must be >= 3 (the BS sends in 1..N-1, the UAV forwards in 2..N)")
    if s.slots > MAX_SLOTS:
        raise _fail("mission.slots", s.slots, f"must lie in [3, {MAX_SLOTS}] (planner.scenario.MAX_SLOTS: "
                    "every planner step is one convex problem over all N slots)")
    if s.horizon_s > MAX_HORIZON_S:
        raise _fail("mission.horizon_s", s.horizon_s, f"must lie in (0, {MAX_HORIZON_S:g}] s (one hour; planner.scenario.MAX_HORIZON_S)")
    if s.v_max_mps > MAX_SPEED_MPS:
        raise _fail("uav.v_max_mps", s.v_max_mps, f"must lie in (0, {MAX_SPEED_MPS:g}] m/s (subsonic; planner.scenario.MAX_SPEED_MPS)")
    if s.altitude_m > MAX_ALTITUDE_M:
        raise _fail("uav.altitude_m", s.altitude_m, f"must lie in (0, {MAX_ALTITUDE_M:g}] m above home (planner.scenario.MAX_ALTITUDE_M)")
    if s.v_min_mps > s.v_max_mps:
        raise _fail("uav.v_min_mps", s.v_min_mps, f"must not exceed uav.v_max_mps = {s.v_max_mps}")
    if not 0.0 <= s.recovery_efficiency <= 1.0:
        raise _fail("uav.recovery_efficiency", s.recovery_efficiency,
                    "must lie in [0, 1] (1: shed energy recovered for free, as the paper assumes; 0: none)")
    wind_mps = math.hypot(*s.wind_en_mps)
    if wind_mps >= s.v_max_mps:
        raise _fail("wind", list(s.wind_en_mps), f"a wind of {wind_mps:.1f} m/s is not below uav.v_max_mps = {s.v_max_mps}: "
                    "the UAV cannot make headway against it")
    for name in ("uav_peak_W", "uav_avg_W", "bs_peak_W", "bs_avg_W"):
        non_negative(f"power.{name}", getattr(s, name))
    if s.uav_avg_W > s.uav_peak_W:
        raise _fail("power.uav_avg_W", s.uav_avg_W, f"average must not exceed peak power.uav_peak_W = {s.uav_peak_W}")
    if s.bs_avg_W > s.bs_peak_W:
        raise _fail("power.bs_avg_W", s.bs_avg_W, f"average must not exceed peak power.bs_peak_W = {s.bs_peak_W}")
    if s.uav_peak_W <= 0:
        raise _fail("power.uav_peak_W", s.uav_peak_W, "must be > 0 (the UAV must be able to transmit)")
    if s.has_bs and s.bs_peak_W <= 0:
        raise _fail("power.bs_peak_W", s.bs_peak_W, "must be > 0 when there is a base station")
    for i, d in enumerate(s.adversaries):
        non_negative(f"adversary[{i}].radius_m", d.radius_m)
        dist = math.dist(d.center_m, s.user_m)
        if dist <= d.radius_m:
            raise _fail(
                f"adversary[{i}].radius_m", d.radius_m,
                f"the disk covers the user (centre {dist:.1f} m from the user): no positive worst-case secrecy is possible",
            )
    check_home(s.home)
    # A loop that cannot be closed within the horizon at v_max (less the wind: the worst-case
    # headway on one of the two legs) is infeasible from the start.
    reach_m = (s.v_max_mps - wind_mps) * s.horizon_s / 2
    for name, point in (("nodes.user_m", s.user_m), ("nodes.bs_m", s.bs_m)):
        if point is not None and math.dist(point, s.start_m) > reach_m:
            raise _fail(name, point, f"is farther than (v_max - |wind|) T / 2 = {reach_m:.0f} m from mission.start_m; the UAV cannot reach it and return")


def check_home(home: Home, where: str = "home", error: type[InputError] | None = None, *,
               what: str = "scenario field") -> Home:
    """``home`` if its latitude lies in [-90, 90] deg, its longitude in [-180, 180] deg and its
    altitude in +-:data:`MAX_ALTITUDE_M` [m], all finite numbers; else ``error`` (default
    :class:`ScenarioError`) naming ``what 'where.FIELD'``, the value and the range."""
    err = error or ScenarioError
    ranges = {"lat_deg": 90.0, "lon_deg": 180.0, "alt_m": MAX_ALTITUDE_M}
    for name, limit in ranges.items():
        value = getattr(home, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise err(f"{what} '{where}.{name}' = {value!r}: must be a finite number")
        if not -limit <= value <= limit:
            raise err(f"{what} '{where}.{name}' = {value!r}: must lie in [-{limit:g}, {limit:g}]")
    return home


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a preset by name or a TOML file by path; validated (raises :class:`ScenarioError`)."""
    text = str(name_or_path)
    if text in PRESETS:
        return scenario_from_dict({"preset": text})
    path = Path(text)
    try:
        is_file = "\0" not in text and path.is_file()
    except (OSError, ValueError):   # a name too long for the file system
        is_file = False
    if not is_file:
        raise ScenarioError(f"scenario {text[:200]!r}: neither a preset ({', '.join(sorted(PRESETS))}) nor a readable TOML file")
    source = f"scenario file '{path}'"
    data = parse_toml_limited(read_text_limited(path, source, ScenarioError, max_bytes=MAX_SCENARIO_FILE_BYTES),
                              source, ScenarioError)
    data.setdefault("name", path.stem)
    try:
        return scenario_from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The scenario in the TOML layout (the inverse of :func:`scenario_from_dict`)."""
    nodes: dict[str, Any] = {"user_m": list(s.user_m), "bs": s.has_bs}
    if s.bs_m is not None:
        nodes["bs_m"] = list(s.bs_m)
    return {
        "name": s.name,
        "nodes": nodes,
        "adversary": [{"center_m": list(d.center_m), "radius_m": d.radius_m} for d in s.adversaries],
        **{section: {k: getattr(s, k) for k in _SCHEMA[section]} for section in ("channel", "power", "uav")},
        "wind": {"east_mps": s.wind_en_mps[0], "north_mps": s.wind_en_mps[1]},
        "mission": {"horizon_s": s.horizon_s, "slots": s.slots, "periodic": s.periodic, "start_m": list(s.start_m)},
        "home": dataclasses.asdict(s.home),
    }


_UNIT_COMMENTS = {
    "user_m": "user position, east/north [m]",
    "bs_m": "base station position, east/north [m]",
    "bs": "false: the UAV is the data source (no BS link, no causality)",
    "center_m": "disk centre, east/north [m]",
    "radius_m": "uncertainty radius [m]",
    "bandwidth_Hz": "B [Hz]",
    "noise_dBm": "sigma^2 [dBm]",
    "beta0_dB": "channel power gain at 1 m [dB]",
    "uav_peak_W": "UAV transmit power, peak [W]",
    "uav_avg_W": "UAV transmit power, average over slots 2..N [W]",
    "bs_peak_W": "BS transmit power, peak [W]",
    "bs_avg_W": "BS transmit power, average over slots 1..N-1 [W]",
    "altitude_m": "H, fixed flight altitude [m]",
    "c1_kg_per_m": "c1 in P = c1 v^3 + c2/v (1 + a^2/g^2) [W s^3/m^3]",
    "c2_kg_m3_per_s4": "c2 [W m/s]",
    "v_min_mps": "minimum airspeed [m/s]",
    "v_max_mps": "maximum airspeed [m/s]",
    "a_max_mps2": "maximum acceleration [m/s^2]",
    "mass_kg": "m, for the kinetic-energy term [kg]",
    "g_mps2": "gravity [m/s^2]",
    "recovery_efficiency": "eta: share of shed kinetic energy recovered (1: the paper's free braking, 0: none)",
    "east_mps": "steady wind towards east [m/s]",
    "north_mps": "steady wind towards north [m/s]",
    "horizon_s": "T [s]",
    "slots": "N",
    "periodic": "closed loop: q[N+1] = q[1], v[N+1] = v[1]",
    "start_m": "loop start and end, east/north [m]",
    "lat_deg": "latitude of the origin [deg]",
    "lon_deg": "longitude of the origin [deg]",
    "alt_m": "altitude of the origin above mean sea level [m]",
}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def scenario_to_toml(s: Scenario) -> str:
    """The fully resolved scenario as TOML, every parameter with its unit in a comment."""
    d = scenario_to_dict(s)
    lines = ["# uavrelay scenario, fully resolved (SI units; see planner/scenario.py)", f"name = {_toml_value(d['name'])}", ""]

    def table(header: str, items: dict[str, Any]) -> None:
        lines.append(header)
        for k, v in items.items():
            lines.append(f"{k} = {_toml_value(v)}  # {_UNIT_COMMENTS.get(k, '')}")
        lines.append("")

    table("[nodes]", d["nodes"])
    for adv in d["adversary"]:
        table("[[adversary]]", adv)
    for section in ("channel", "power", "uav", "wind", "mission", "home"):
        table(f"[{section}]", d[section])
    return "\n".join(lines)


@dataclass(frozen=True)
class AirframeLimits:
    """What an identified airframe sets in a plan (planner-side; flight_sim.identify fills it).

    ``c1_kg_per_m``, ``c2_kg_m3_per_s4``: its identified power law; ``mass_kg``, ``g_mps2``;
    ``stall_speed_mps``: the 1 g stall speed; ``max_speed_mps``: the fastest speed it is known to
    hold level (None: no cap); ``bank_limit_rad``: the largest bank its autopilot commands.
    """

    name: str
    c1_kg_per_m: float
    c2_kg_m3_per_s4: float
    mass_kg: float
    g_mps2: float
    stall_speed_mps: float
    max_speed_mps: float | None = None
    bank_limit_rad: float | None = None


def airframe_scenario(scenario: Scenario, airframe: AirframeLimits, *, stall_margin: float = 1.3,
                      recovery_efficiency: float | None = None, turn_margin: float = 1.1) -> Scenario:
    """``scenario`` with an airframe's energy model and limits, in one call (MODEL.md "Planning
    without free braking": "Airframe limits belong in the same plan").

    c1, c2, mass and g become the airframe's; ``v_min = stall_margin x stall speed``;
    ``v_max`` is capped at ``airframe.max_speed_mps``; ``a_max`` at the acceleration of the
    steepest turn the autopilot flies at ``v_min``: the bank limit ``phi`` there is the smaller of
    ``airframe.bank_limit_rad`` and the bank at which ``v_min`` is ``turn_margin`` above the
    stall speed at the turn's load factor, ``n = (v_min / (turn_margin V_s))^2 = 1 / cos(phi)``,
    and a level turn at bank ``phi`` accelerates ``g tan(phi)``. ``recovery_efficiency`` (eta)
    when given (flight-aware plans use 0). The name becomes ``f"{scenario.name}-{airframe.name}"``.
    Raises :class:`ScenarioError` when the stall margin leaves no speed range or the result
    breaks another rule.
    """
    if not (math.isfinite(stall_margin) and stall_margin >= 1.0):
        raise _fail("stall_margin", stall_margin, "must be a finite value >= 1")
    a = airframe
    v_min = stall_margin * a.stall_speed_mps
    v_max = scenario.v_max_mps if a.max_speed_mps is None else min(scenario.v_max_mps, a.max_speed_mps)
    if v_min >= v_max:
        raise _fail("uav.v_min_mps", v_min, f"'{a.name}' needs {stall_margin} x stall speed {a.stall_speed_mps:.2f} m/s, "
                    f"which is not below v_max = {v_max:.2f} m/s")
    a_max = scenario.a_max_mps2
    n_max = (v_min / (turn_margin * a.stall_speed_mps)) ** 2
    bank = math.acos(1.0 / n_max) if n_max > 1.0 else 0.0
    if a.bank_limit_rad is not None:
        bank = min(bank, a.bank_limit_rad)
    if bank > 0.0:
        a_max = min(a_max, a.g_mps2 * math.tan(bank))
    changes: dict[str, Any] = dict(
        name=f"{scenario.name}-{a.name}", c1_kg_per_m=float(a.c1_kg_per_m), c2_kg_m3_per_s4=float(a.c2_kg_m3_per_s4),
        v_min_mps=float(v_min), v_max_mps=float(v_max), a_max_mps2=float(a_max), mass_kg=float(a.mass_kg),
        g_mps2=float(a.g_mps2),
    )
    if recovery_efficiency is not None:
        changes["recovery_efficiency"] = float(recovery_efficiency)
    return scenario.with_changes(**changes)
