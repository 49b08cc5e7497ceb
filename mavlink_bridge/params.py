"""The flight parameters of the live vehicle and of exported missions, under ArduPlane's and PX4's names.

:data:`PARAMETERS` lists what matters to a flight here, each with its ArduPlane name (4.5+), its
PX4 name, unit, range and default (ArduPlane's default where one exists):

===================  ================  =====  ======================================================
ArduPlane            PX4               unit   meaning
===================  ================  =====  ======================================================
AIRSPEED_MIN         FW_AIRSPD_MIN     m/s    lowest airspeed the autopilot commands
AIRSPEED_MAX         FW_AIRSPD_MAX     m/s    highest airspeed it commands (mission speeds are capped)
AIRSPEED_CRUISE      FW_AIRSPD_TRIM    m/s    airspeed when nothing else is commanded
WP_RADIUS            NAV_ACC_RAD       m      waypoint acceptance radius of items that give none
WP_LOITER_RAD        NAV_LOITER_RAD    m      loiter radius (negative: counter-clockwise)
ROLL_LIMIT_DEG       FW_R_LIM          deg    bank limit
RTL_ALTITUDE         RTL_RETURN_ALT    m      return altitude above home
BATT_CAPACITY        BAT1_CAPACITY     mAh    battery capacity
===================  ================  =====  ======================================================

:class:`ParamStore` holds the values (MAVLink's PARAM_VALUE numbering, index = position in
:data:`PARAMETERS`), refuses a value outside its range with :class:`ParamError`, and reads and
writes ArduPilot ``.param`` files (``NAME,VALUE`` lines, as Mission Planner and MAVProxy read
them) and QGroundControl ``.params`` files (``SYSID COMPID NAME VALUE TYPE``, tab separated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from planner.errors import InputError
from planner.files import atomic_write_text, read_text_limited

from .link import mavlink2
from .mission_items import Flavour

__all__ = ["ParamSpec", "PARAMETERS", "ParamStore", "ParamError", "params_file_text", "read_params_file",
           "AIRSPEED_MAX_DEFAULT_MPS"]

AIRSPEED_MAX_DEFAULT_MPS = 22.0
"""ArduPlane's default AIRSPEED_MAX [m/s]: a plan flying faster needs a parameter file beside it."""

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
INT32 = mavlink2.MAV_PARAM_TYPE_INT32


class ParamError(InputError):
    """A parameter name is unknown or its value is outside its range (the message says which)."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ArduPlane and PX4 names, unit, inclusive range, default, MAV_PARAM_TYPE."""

    ardupilot: str
    px4: str
    unit: str
    low: float
    high: float
    default: float
    type: int = REAL32
    description: str = ""

    def name(self, flavour: Flavour | str) -> str:
        return self.ardupilot if Flavour.parse(flavour) is Flavour.ARDUPILOT else self.px4


PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("AIRSPEED_MIN", "FW_AIRSPD_MIN", "m/s", 1.0, 200.0, 9.0, description="lowest commanded airspeed"),
    ParamSpec("AIRSPEED_MAX", "FW_AIRSPD_MAX", "m/s", 1.0, 200.0, AIRSPEED_MAX_DEFAULT_MPS, description="highest commanded airspeed"),
    ParamSpec("AIRSPEED_CRUISE", "FW_AIRSPD_TRIM", "m/s", 1.0, 200.0, 15.0, description="cruise airspeed"),
    ParamSpec("WP_RADIUS", "NAV_ACC_RAD", "m", 1.0, 32767.0, 90.0, description="default waypoint acceptance radius"),
    ParamSpec("WP_LOITER_RAD", "NAV_LOITER_RAD", "m", -32767.0, 32767.0, 60.0, description="loiter radius, negative counter-clockwise"),
    ParamSpec("ROLL_LIMIT_DEG", "FW_R_LIM", "deg", 5.0, 90.0, 45.0, description="bank limit"),
    ParamSpec("RTL_ALTITUDE", "RTL_RETURN_ALT", "m", 5.0, 10000.0, 100.0, description="return altitude above home"),
    ParamSpec("BATT_CAPACITY", "BAT1_CAPACITY", "mAh", 1.0, 1.0e7, 18018.0, INT32, "battery capacity"),
)


class ParamStore:
    """Parameter values by name for one flavour's names (module docstring).

    ``overrides`` maps names (either flavour's) to values, checked like :meth:`set`.
    """

    def __init__(self, flavour: Flavour | str = Flavour.ARDUPILOT, overrides: dict[str, float] | None = None):
        self.flavour = Flavour.parse(flavour)
        self.specs = PARAMETERS
        self._by_name = {}
        for spec in PARAMETERS:
            self._by_name[spec.ardupilot] = spec
            self._by_name[spec.px4] = spec
        self._values = {spec.ardupilot: spec.default for spec in PARAMETERS}
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._by_name[name]
        except KeyError:
            raise ParamError(f"parameter '{name}': unknown (known: {', '.join(s.name(self.flavour) for s in PARAMETERS)})") from None

    def __getitem__(self, name: str) -> float:
        return self._values[self.spec(name).ardupilot]

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def set(self, name: str, value: float) -> float:
        """Set ``name`` to ``value`` (rounded for integer parameters); the value stored."""
        spec = self.spec(name)
        value = float(value)
        if not math.isfinite(value) or not spec.low <= value <= spec.high:
            raise ParamError(f"parameter '{name}' = {value:g}: outside {spec.low:g}..{spec.high:g} {spec.unit}")
        if spec.type == INT32:
            value = float(round(value))
        self._values[spec.ardupilot] = value
        return value

    def names(self) -> list[str]:
        """The names in PARAM_VALUE index order, in this store's flavour."""
        return [spec.name(self.flavour) for spec in PARAMETERS]

    def index(self, name: str) -> int:
        return PARAMETERS.index(self.spec(name))

    def items(self) -> list[tuple[str, float, int]]:
        """(name, value, MAV_PARAM_TYPE) in index order."""
        return [(spec.name(self.flavour), self._values[spec.ardupilot], spec.type) for spec in PARAMETERS]

    def value_message(self, name_or_index: str | int):
        """PARAM_VALUE of one parameter (integers carried as their float value, ArduPilot's encoding)."""
        spec = PARAMETERS[name_or_index] if isinstance(name_or_index, int) else self.spec(name_or_index)
        name = spec.name(self.flavour)
        return mavlink2.MAVLink_param_value_message(name.encode("ascii"), float(self._values[spec.ardupilot]), spec.type,
                                                    len(PARAMETERS), PARAMETERS.index(spec))


def params_file_text(values: Iterable[tuple[str, float, int]], flavour: Flavour | str, *, header: str = "",
                     system_id: int = 1, component_id: int = 1) -> str:
    """A parameter file: ArduPilot ``.param`` (``NAME,VALUE``) or, for PX4, QGroundControl's
    ``.params`` (``SYSID<TAB>COMPID<TAB>NAME<TAB>VALUE<TAB>TYPE``). ``header`` lines become comments."""
    flavour = Flavour.parse(flavour)
    comments = "".join(f"# {line}\n" for line in header.splitlines())
    if flavour is Flavour.ARDUPILOT:
        return comments + "".join(f"{name},{_num(value, kind)}\n" for name, value, kind in values)
    out = comments + "# Vehicle-Id Component-Id Name Value Type\n"
    return out + "".join(f"{system_id}\t{component_id}\t{name}\t{_num(value, kind)}\t{kind}\n" for name, value, kind in values)


def _num(value: float, kind: int) -> str:
    return str(int(round(value))) if kind == INT32 else f"{value:.6g}"


def read_params_file(path: str | Path) -> dict[str, float]:
    """Name -> value of an ArduPilot ``.param`` (``NAME,VALUE`` or ``NAME VALUE``) or QGC
    ``.params`` file; ``#`` starts a comment. Raises :class:`ParamError` naming the bad line.

    Read with planner.files.read_text_limited (a regular UTF-8 file of at most 1 MiB: a full
    ArduPilot parameter dump is about 30 kB). A name is 1 to 16 printable ASCII characters
    without spaces (PARAM_VALUE's ``param_id`` is char[16]); a value a finite number."""
    p = Path(path)
    text = read_text_limited(p, f"parameter file '{p}'", ParamError, max_bytes=2**20)
    out: dict[str, float] = {}
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split("\t") if "\t" in line else line.replace(",", " ").split()
        parts = [x.strip() for x in parts if x.strip()]
        if len(parts) == 2:
            name, value = parts
        elif len(parts) == 5:
            name, value = parts[2], parts[3]
        else:
            raise ParamError(f"parameter file '{p}' line {number}: {line!r}, expected NAME,VALUE or SYSID COMPID NAME VALUE TYPE")
        if not (1 <= len(name) <= 16 and all(33 <= ord(c) < 127 for c in name)):
            raise ParamError(f"parameter file '{p}' line {number}: name {name!r:.40}: expected 1 to 16 printable ASCII "
                             "characters (PARAM_VALUE param_id is char[16])")
        try:
            number_value = float(value)
        except ValueError:
            raise ParamError(f"parameter file '{p}' line {number}: value {value!r:.40} of {name} is not a number") from None
        if not math.isfinite(number_value):
            raise ParamError(f"parameter file '{p}' line {number}: value {value!r:.40} of {name} is not finite")
        out[name] = number_value
    return out


def write_params_file(values, path: str | Path, flavour: Flavour | str, *, header: str = "") -> Path:
    """Write :func:`params_file_text` atomically; the path."""
    atomic_write_text(path, params_file_text(values, flavour, header=header))
    return Path(path)
