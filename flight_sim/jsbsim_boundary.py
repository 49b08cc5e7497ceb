"""The one boundary between uavrelay (SI units) and JSBSim (imperial units, property tree).

Everything that touches JSBSim goes through this module:

- unit conversion, with named constants (``FT_TO_M``, ``LBF_TO_N``, ...): nothing else in the
  project converts JSBSim's feet, pounds or slugs;
- :func:`create_fdm` builds an ``FGFDMExec`` rooted at a directory laid out like this
  repository (``ROOT/aircraft/NAME/NAME.xml``, per-aircraft engines in
  ``ROOT/aircraft/NAME/Engines/``, shared engines in ``ROOT/aircraft/engine/``, shared systems in
  ``ROOT/aircraft/systems/``);
- :class:`JSBSimModel` wraps it: property get/set through cached property nodes, where a write
  to a property that does not exist raises (JSBSim would silently create it), initial conditions
  at a geodetic home position, trim, gravity and density as JSBSim computes them, and the
  airframe constants the guidance needs (:class:`AirframeParams`, read from the ``uav/*``
  properties each aircraft file declares);
- :data:`STATE_CHANNELS` names the state a flight reads each guidance tick (one JSBSim property
  and its factor to SI per field of :class:`StateSample`), :meth:`JSBSimModel.state_reader` reads
  it converted, and :func:`state_columns` turns logged samples into named (M,) arrays; the energy
  integrators likewise (:data:`ENERGY_CHANNELS`, :class:`EnergyReading`,
  :meth:`JSBSimModel.energy_reader`): nothing outside this module indexes a state row by position;
- :func:`run_in_worker` runs a function that uses JSBSim in a separate process, so that a
  broken model (one that will not load, raises at run time, or aborts the process when the
  simulator object is destroyed, as JSBSim 1.3.3 does after an exception inside an XML function)
  becomes a :class:`FlightModelError` in the caller instead of killing it.

An airframe usable by ``flight_sim`` declares these properties in its aircraft file (values in
the units of their names; dimensionless otherwise): ``uav/cd0``, ``uav/k-induced``, ``uav/cl0``,
``uav/cl-alpha-per-rad``, ``uav/cl-max``, ``uav/alpha-stall-rad``, ``uav/cd-brake-max``,
``uav/motor-kv-rpm-per-volt``, ``uav/motor-resistance-ohm``, ``uav/motor-noload-current-A``,
``uav/motor-max-volts``, and includes ``<system file="uav_autopilot"/>``,
``<system file="uav_actuators"/>`` and ``<system file="uav_energy_meter"/>``; its speed-brake
drag force is ``aero/force/D_brake``.

Gravity: JSBSim's ``accelerations/gravity-ft_sec2`` is the gravitational attraction of its WGS84
model (9.822 m/s^2 at the default home, latitude 47.4 deg, 588 m); the weight an airframe must
lift in the Earth-fixed frame also loses the centrifugal part of the Earth's rotation
(``omega^2 r cos^2(lat)`` along the vertical), which gives 9.807 m/s^2 there.
:meth:`JSBSimModel.effective_gravity_mps2` returns that value; use it for weight and potential
energy (MODEL.md: gravity depends on latitude).
"""

from __future__ import annotations

import faulthandler
import importlib.resources
import math
import multiprocessing as mp
import multiprocessing.connection
import os
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Callable, NamedTuple, Sequence

import jsbsim
import numpy as np
from planner.energy import PowerCoefficients
from planner.errors import InputError, RunFailure
from planner.parallel import die_with_parent

__all__ = [
    "FT_TO_M",
    "M_TO_FT",
    "LBF_TO_N",
    "N_TO_LBF",
    "SLUG_TO_KG",
    "SLUG_PER_FT3_TO_KG_PER_M3",
    "FTLBF_TO_J",
    "FTLBF_PER_S_TO_W",
    "KTS_TO_MPS",
    "PSF_TO_PA",
    "EARTH_ROTATION_RAD_PER_S",
    "MODELS_ROOT",
    "DEFAULT_DT_S",
    "FlightModelError",
    "AirframeParams",
    "StateSample",
    "STATE_CHANNELS",
    "STATE_PROPERTIES",
    "state_columns",
    "EnergyReading",
    "ENERGY_CHANNELS",
    "JSBSimModel",
    "create_fdm",
    "run_in_worker",
]

# -- units (exact definitions) ----------------------------------------------------------------
FT_TO_M = 0.3048
M_TO_FT = 1.0 / FT_TO_M
LBF_TO_N = 4.4482216152605
N_TO_LBF = 1.0 / LBF_TO_N
SLUG_TO_KG = LBF_TO_N / FT_TO_M  # 1 slug = 1 lbf s^2 / ft = 14.5939 kg
SLUG_PER_FT3_TO_KG_PER_M3 = SLUG_TO_KG / FT_TO_M**3
FTLBF_TO_J = FT_TO_M * LBF_TO_N
FTLBF_PER_S_TO_W = FTLBF_TO_J
KTS_TO_MPS = 1852.0 / 3600.0
PSF_TO_PA = LBF_TO_N / FT_TO_M**2
EARTH_ROTATION_RAD_PER_S = 7.292115e-5  # WGS84, the value JSBSim uses

def _models_root() -> Path:
    """JSBSim's root directory for the shipped airframes: the directory that holds ``aircraft/``.

    The models are package data: pyproject.toml maps the repository's top-level ``aircraft/``
    into the package as ``flight_sim.aircraft``, so :mod:`importlib.resources` finds them in an
    installed wheel (``site-packages/flight_sim/aircraft``). In a source tree (an editable
    install puts the repository itself on the path) ``flight_sim/`` has no ``aircraft/``: then
    it is the repository's ``aircraft/`` beside the package.
    """
    try:
        return Path(str(importlib.resources.files("flight_sim.aircraft"))).parent
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[1]


#: The root directory of the shipped JSBSim models (``MODELS_ROOT / "aircraft" / NAME / NAME.xml``).
MODELS_ROOT = _models_root()
DEFAULT_DT_S = 1.0 / 120.0


class FlightModelError(RunFailure):
    """A JSBSim model would not load, raised while running, or killed its worker process."""


@dataclass(frozen=True)
class AirframeParams:
    """What the guidance knows about an airframe (from its ``uav/*`` properties and metrics).

    ``CL = cl0 + cl_alpha_per_rad alpha`` up to ``cl_max``; drag polar ``CD = cd0 + k_induced CL^2``;
    speed brake ``CD += cd_brake_max * brake``. Brushless motor constants: ``kv_rpm_per_volt``,
    ``resistance_ohm``, ``noload_current_A``, ``max_volts``.
    """

    name: str
    mass_kg: float
    wing_area_m2: float
    span_m: float
    cd0: float
    k_induced: float
    cl0: float
    cl_alpha_per_rad: float
    cl_max: float
    alpha_stall_rad: float
    cd_brake_max: float
    kv_rpm_per_volt: float
    resistance_ohm: float
    noload_current_A: float
    max_volts: float

    def stall_speed_mps(self, rho_kg_m3: float, g_mps2: float, load_factor: float = 1.0) -> float:
        """``V_s = sqrt(2 n m g / (rho S CLmax))`` [m/s]."""
        return math.sqrt(2.0 * load_factor * self.mass_kg * g_mps2 / (rho_kg_m3 * self.wing_area_m2 * self.cl_max))

    def power_coefficients(self, rho_kg_m3: float, g_mps2: float) -> PowerCoefficients:
        """The drag polar as Zeng & Zhang's coefficients: ``c1 = rho S CD0 / 2``, ``c2 = 2 K W^2 / (rho S)``."""
        w = self.mass_kg * g_mps2
        return PowerCoefficients(0.5 * rho_kg_m3 * self.wing_area_m2 * self.cd0,
                                 2.0 * self.k_induced * w**2 / (rho_kg_m3 * self.wing_area_m2))


_PARAM_PROPERTIES = {
    "cd0": "uav/cd0",
    "k_induced": "uav/k-induced",
    "cl0": "uav/cl0",
    "cl_alpha_per_rad": "uav/cl-alpha-per-rad",
    "cl_max": "uav/cl-max",
    "alpha_stall_rad": "uav/alpha-stall-rad",
    "cd_brake_max": "uav/cd-brake-max",
    "kv_rpm_per_volt": "uav/motor-kv-rpm-per-volt",
    "resistance_ohm": "uav/motor-resistance-ohm",
    "noload_current_A": "uav/motor-noload-current-A",
    "max_volts": "uav/motor-max-volts",
}


class StateSample(NamedTuple):
    """The state a flight reads at each guidance tick, in SI, converted at this boundary.

    Field ``f`` is JSBSim's property ``STATE_CHANNELS[f][0]`` times ``STATE_CHANNELS[f][1]``
    (:meth:`JSBSimModel.state_reader`). ``t_s`` is JSBSim's clock (not the time since a flight's
    start), ``alt_m`` the geodetic height above mean sea level and ``agl_m`` above the terrain,
    velocities north/east/down of the ground, ``airspeed_mps`` the true airspeed, ``rho_kg_m3``
    the air density, powers those of ``aircraft/systems/uav_energy_meter.xml``, ``throttle`` and
    ``brake`` (the speed brake) in [0, 1], ``yaw_rate_rad_s`` the body yaw rate,
    ``wind_north_mps`` / ``wind_east_mps`` the total wind the aerodynamics saw (steady plus gusts
    and turbulence). :func:`state_columns` gives the same names over a log of samples, as arrays.
    """

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    airspeed_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    alpha_rad: float
    rho_kg_m3: float
    thrust_N: float
    thrust_power_W: float
    drag_power_W: float
    shaft_power_W: float
    brake_power_W: float
    throttle: float
    brake: float
    propeller_rpm: float
    agl_m: float
    yaw_rate_rad_s: float
    wind_north_mps: float
    wind_east_mps: float


#: Field of :class:`StateSample` -> (JSBSim property, factor from the property's unit to SI).
STATE_CHANNELS: dict[str, tuple[str, float]] = {
    "t_s": ("simulation/sim-time-sec", 1.0),
    "lat_deg": ("position/lat-geod-deg", 1.0),
    "lon_deg": ("position/long-gc-deg", 1.0),
    "alt_m": ("position/h-sl-ft", FT_TO_M),
    "vn_mps": ("velocities/v-north-fps", FT_TO_M),
    "ve_mps": ("velocities/v-east-fps", FT_TO_M),
    "vd_mps": ("velocities/v-down-fps", FT_TO_M),
    "airspeed_mps": ("velocities/vt-fps", FT_TO_M),
    "roll_rad": ("attitude/phi-rad", 1.0),
    "pitch_rad": ("attitude/theta-rad", 1.0),
    "yaw_rad": ("attitude/psi-rad", 1.0),
    "alpha_rad": ("aero/alpha-rad", 1.0),
    "rho_kg_m3": ("atmosphere/rho-slugs_ft3", SLUG_PER_FT3_TO_KG_PER_M3),
    "thrust_N": ("propulsion/engine[0]/thrust-lbs", LBF_TO_N),
    "thrust_power_W": ("energy/thrust-power-ftlbps", FTLBF_PER_S_TO_W),
    "drag_power_W": ("energy/drag-power-ftlbps", FTLBF_PER_S_TO_W),
    "shaft_power_W": ("energy/shaft-power-ftlbps", FTLBF_PER_S_TO_W),
    "brake_power_W": ("energy/brake-power-ftlbps", FTLBF_PER_S_TO_W),
    "throttle": ("fcs/throttle-pos-norm[0]", 1.0),
    "brake": ("fcs/speedbrake-pos-norm", 1.0),
    "propeller_rpm": ("propulsion/engine[0]/propeller-rpm", 1.0),
    "agl_m": ("position/h-agl-ft", FT_TO_M),
    "yaw_rate_rad_s": ("velocities/r-rad_sec", 1.0),
    "wind_north_mps": ("atmosphere/total-wind-north-fps", FT_TO_M),
    "wind_east_mps": ("atmosphere/total-wind-east-fps", FT_TO_M),
}
#: The JSBSim properties of :data:`STATE_CHANNELS`, in :class:`StateSample`'s field order.
STATE_PROPERTIES = tuple(prop for prop, _ in STATE_CHANNELS.values())


class EnergyReading(NamedTuple):
    """JSBSim's energy integrators (``aircraft/systems/uav_energy_meter.xml``) since its start [J]:
    the net and the positive thrust work, the drag work (speed brake included), the shaft work and
    the speed brake's share. Read by :meth:`JSBSimModel.energy_reader`."""

    thrust_J: float
    drag_J: float
    shaft_J: float
    brake_J: float
    thrust_positive_J: float


#: Field of :class:`EnergyReading` -> (JSBSim property, factor to SI).
ENERGY_CHANNELS: dict[str, tuple[str, float]] = {
    "thrust_J": ("energy/thrust-ftlb", FTLBF_TO_J),
    "drag_J": ("energy/drag-ftlb", FTLBF_TO_J),
    "shaft_J": ("energy/shaft-ftlb", FTLBF_TO_J),
    "brake_J": ("energy/brake-ftlb", FTLBF_TO_J),
    "thrust_positive_J": ("energy/thrust-positive-ftlb", FTLBF_TO_J),
}

if tuple(STATE_CHANNELS) != StateSample._fields or tuple(ENERGY_CHANNELS) != EnergyReading._fields:
    raise ImportError("jsbsim_boundary: STATE_CHANNELS / ENERGY_CHANNELS must name the fields of StateSample / EnergyReading in order")


def state_columns(samples: Sequence[StateSample]) -> StateSample:
    """Logged samples as columns: a :class:`StateSample` whose every field is an (M,) float array
    (M = ``len(samples)``, possibly 0), in SI as the samples are."""
    table = np.array(samples, dtype=float).reshape(-1, len(StateSample._fields))
    return StateSample._make(table.T)


def _reader(model: "JSBSimModel", channels: dict[str, tuple[str, float]], make: Callable[..., Any]) -> Callable[[], Any]:
    getters = [model.node(prop).get_double_value for prop, _ in channels.values()]
    factors = [factor for _, factor in channels.values()]
    pairs = list(zip(getters, factors))

    def read() -> Any:
        return make([get() * factor for get, factor in pairs])

    return read


def create_fdm(aircraft: str, root: str | Path = MODELS_ROOT, dt_s: float = DEFAULT_DT_S) -> "jsbsim.FGFDMExec":
    """An ``FGFDMExec`` with ``aircraft`` loaded from ``root/aircraft/aircraft/aircraft.xml``.

    JSBSim resolves paths relative to its root directory: aircraft in ``aircraft/``, engines in
    ``aircraft/NAME/Engines/`` (searched first) or ``aircraft/engine/``, systems in
    ``aircraft/NAME/Systems/`` or ``aircraft/systems/``. Raises :class:`FlightModelError` if
    the file is missing or JSBSim refuses it. Console output is silenced (debug level 0).
    """
    root = Path(root).resolve()
    xml = root / "aircraft" / aircraft / f"{aircraft}.xml"
    if not xml.is_file():
        raise FlightModelError(f"aircraft '{aircraft}': no model file {xml} (expected ROOT/aircraft/NAME/NAME.xml)")
    os.environ.setdefault("JSBSIM_DEBUG", "0")  # no start-up banner
    fdm = jsbsim.FGFDMExec(str(root))
    fdm.set_debug_level(0)
    fdm.set_aircraft_path("aircraft")
    fdm.set_engine_path("aircraft/engine")
    fdm.set_systems_path("aircraft/systems")
    try:
        ok = fdm.load_model(aircraft)
    except jsbsim.BaseError as exc:
        raise FlightModelError(f"aircraft '{aircraft}': JSBSim could not load {xml}: {exc}") from None
    if not ok:
        raise FlightModelError(f"aircraft '{aircraft}': JSBSim could not load {xml} (load_model returned False)")
    fdm.set_dt(dt_s)
    return fdm


class JSBSimModel:
    """A loaded airframe with SI accessors; used inside a worker process (see :func:`run_in_worker`).

    ``get(prop)`` / ``set(prop, value)`` work in JSBSim's own units through cached property
    nodes; ``set`` refuses a property that does not exist. The SI accessors convert.
    """

    def __init__(self, aircraft: str, root: str | Path = MODELS_ROOT, dt_s: float = DEFAULT_DT_S) -> None:
        self.aircraft = aircraft
        self.dt_s = dt_s
        self.fdm = create_fdm(aircraft, root, dt_s)
        self._pm = self.fdm.get_property_manager()
        self._nodes: dict[str, Any] = {}

    # -- property tree ---------------------------------------------------------------------
    def node(self, prop: str) -> Any:
        """The property node of ``prop``; raises :class:`FlightModelError` if it does not exist."""
        n = self._nodes.get(prop)
        if n is None:
            if not self._pm.hasNode(prop):
                raise FlightModelError(f"aircraft '{self.aircraft}': property '{prop}' does not exist (misspelled, or not declared by the model)")
            n = self._pm.get_node(prop)
            self._nodes[prop] = n
        return n

    def get(self, prop: str) -> float:
        """Value of an existing property, in JSBSim's unit (the one in its name)."""
        return self.node(prop).get_double_value()

    def set(self, prop: str, value: float) -> None:
        """Write an existing property (JSBSim would create a misspelled one silently)."""
        self.node(prop).set_double_value(float(value))

    def has(self, prop: str) -> bool:
        return bool(self._pm.hasNode(prop))

    # -- initial conditions and trim -------------------------------------------------------
    def set_initial_conditions(
        self, lat_deg: float, lon_deg: float, alt_msl_m: float, airspeed_mps: float, heading_rad: float,
        terrain_alt_m: float = 0.0,
    ) -> None:
        """Straight and level flight at a geodetic position, true airspeed and heading, in still air.

        ``heading_rad`` is the body heading from north, clockwise. No initial-condition wind:
        with jsbsim 1.3.3 writes to ``ic/vw-north-fps`` and ``ic/vw-east-fps`` are ignored (they
        read back 0) and ``ic/vw-mag-fps`` / ``ic/vw-dir-deg`` gave airspeeds and trims that did
        not match the requested wind (measured). Set the wind after trim instead
        (:meth:`set_wind_ned_mps`; ``run_ic()`` and trim reset it to the initial-condition wind).
        """
        self.set("ic/lat-geod-deg", lat_deg)
        self.set("ic/long-gc-deg", lon_deg)
        self.set("ic/terrain-elevation-ft", terrain_alt_m * M_TO_FT)
        self.set("ic/h-sl-ft", alt_msl_m * M_TO_FT)
        self.set("ic/vw-mag-fps", 0.0)
        self.set("ic/psi-true-deg", math.degrees(heading_rad))
        self.set("ic/vt-fps", airspeed_mps * M_TO_FT)
        self.set("ic/gamma-deg", 0.0)
        self.set("ic/phi-deg", 0.0)

    def run_ic(self) -> None:
        if not self.fdm.run_ic():
            raise FlightModelError(f"aircraft '{self.aircraft}': run_ic() failed")

    def trim(self, mode: int = 1) -> None:
        """JSBSim trim (``mode`` 1 = full, 0 = longitudinal); raises ``jsbsim.TrimFailureError``."""
        self.node("simulation/do_simple_trim")  # checked like every other write ...
        self.fdm["simulation/do_simple_trim"] = mode  # ... but written through FGFDMExec, which turns a trim failure into TrimFailureError

    def start_engines(self) -> None:
        self.fdm.get_propulsion().init_running(-1)

    def set_wind_ned_mps(self, wind_ned_mps: tuple[float, float, float]) -> None:
        """Steady wind (the direction it blows towards) in north-east-down [m/s].

        Call after ``run_ic()`` and trim: both reset the wind to the initial-condition wind.
        """
        n, e, d = wind_ned_mps
        self.set("atmosphere/wind-north-fps", n * M_TO_FT)
        self.set("atmosphere/wind-east-fps", e * M_TO_FT)
        self.set("atmosphere/wind-down-fps", d * M_TO_FT)

    def set_turbulence(self, seed: int, wind_speed_at_20ft_mps: float, severity: int = 3) -> None:
        """Dryden turbulence (MIL-F-8785C, JSBSim's ``turb-type`` 3) with a random seed.

        ``severity`` is the probability-of-exceedance index (1 light .. 7 severe); the low-altitude
        intensity follows the wind speed at 20 ft. Call after trim.
        """
        self.set("simulation/randomseed", float(seed))
        self.set("atmosphere/turb-type", 3.0)
        self.set("atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps", wind_speed_at_20ft_mps * M_TO_FT)
        self.set("atmosphere/turbulence/milspec/severity", float(severity))

    # -- physics as JSBSim computes it ------------------------------------------------------
    def gravity_mps2(self) -> float:
        """JSBSim's gravitational attraction here [m/s^2] (no centrifugal part)."""
        return self.get("accelerations/gravity-ft_sec2") * FT_TO_M

    def effective_gravity_mps2(self) -> float:
        """Gravity minus the vertical centrifugal part of the Earth's rotation [m/s^2].

        ``g_eff = g - omega^2 r cos^2(lat)``, r the distance from the Earth's centre; the weight
        an airframe must lift in the Earth-fixed frame.
        """
        lat = math.radians(self.get("position/lat-geod-deg"))
        r_m = self.get("position/radius-to-vehicle-ft") * FT_TO_M
        return self.gravity_mps2() - EARTH_ROTATION_RAD_PER_S**2 * r_m * math.cos(lat) ** 2

    def density_kg_m3(self) -> float:
        return self.get("atmosphere/rho-slugs_ft3") * SLUG_PER_FT3_TO_KG_PER_M3

    def mass_kg(self) -> float:
        return self.get("inertia/mass-slugs") * SLUG_TO_KG

    def airframe_params(self) -> AirframeParams:
        """The ``uav/*`` constants and metrics of the loaded airframe (see the module docstring)."""
        values = {field: self.get(prop) for field, prop in _PARAM_PROPERTIES.items()}
        return AirframeParams(
            name=self.aircraft,
            mass_kg=self.mass_kg(),
            wing_area_m2=self.get("metrics/Sw-sqft") * FT_TO_M**2,
            span_m=self.get("metrics/bw-ft") * FT_TO_M,
            **values,
        )

    def state_reader(self) -> Callable[[], StateSample]:
        """A function that reads the :data:`STATE_CHANNELS` now, as a :class:`StateSample` (SI),
        through nodes looked up once (it runs at every guidance tick)."""
        return _reader(self, STATE_CHANNELS, StateSample._make)

    def energy_reader(self) -> Callable[[], EnergyReading]:
        """A function that reads the :data:`ENERGY_CHANNELS` now, as an :class:`EnergyReading` [J]."""
        return _reader(self, ENERGY_CHANNELS, EnergyReading._make)


# -- worker processes -------------------------------------------------------------------------
def _worker_main(conn: Any, fn: Callable[..., Any], args: tuple, kwargs: dict, log: Any, parent_pid: int | None) -> None:
    die_with_parent(parent_pid)  # no worker outlives its caller, however the caller ends (SIGKILL too)
    # JSBSim writes to the C++ streams: send them to the parent's unnamed log file, quoted on failure.
    faulthandler.disable()  # an abort in JSBSim is reported by the parent, not as a traceback dump
    os.dup2(log.fileno(), 1)
    os.dup2(log.fileno(), 2)
    log.close()
    try:
        result = fn(*args, **kwargs)
        message: tuple = ("ok", result)
    except BaseException as exc:  # report everything: the parent decides what it means
        message = ("error", type(exc).__name__, str(exc), traceback.format_exc(), isinstance(exc, (jsbsim.BaseError, FlightModelError)))
    try:
        conn.send(message)
    except Exception as exc:  # an unpicklable result is a programming error; say so
        conn.send(("error", type(exc).__name__, f"result could not be sent to the parent: {exc}", traceback.format_exc(), False))
    conn.close()
    # Skip interpreter shutdown: destroying an FGFDMExec after a run-time error aborts (1.3.3).
    os._exit(0)


def _tail(log: IO[bytes], n_chars: int = 600) -> str:
    try:
        log.seek(0)
        text = log.read().decode(errors="replace")
    except (OSError, ValueError):
        return ""
    text = " | ".join(line.strip() for line in text.strip().splitlines() if line.strip())
    return text[-n_chars:]


def run_in_worker(fn: Callable[..., Any], *args: Any, timeout_s: float = 600.0, **kwargs: Any) -> Any:
    """Run ``fn(*args, **kwargs)`` in a fresh process and return its (picklable) result.

    The worker is forked (start method "fork", about 10 ms and no re-import of the caller's
    ``__main__``, so scripts need no ``if __name__ == "__main__"`` guard); set the environment
    variable ``UAVRELAY_WORKER_START`` to "forkserver" or "spawn" for a caller whose threads
    must not be forked (then ``fn`` must be importable and scripts need the guard). Create no
    ``FGFDMExec`` in the caller before forking. A JSBSim error, a worker that dies
    (abort, segfault) or one that exceeds ``timeout_s`` raises :class:`FlightModelError` with the
    worker's last console output; any other exception is re-raised as the same built-in type
    (``ValueError``, ``TypeError``, ...) with the worker's traceback in the message.
    """
    method = os.environ.get("UAVRELAY_WORKER_START", "fork")
    if method not in ("fork", "forkserver", "spawn"):
        raise InputError(f"UAVRELAY_WORKER_START = {method!r}, expected fork, forkserver or spawn")
    ctx = mp.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["numpy", "jsbsim", "pymap3d", "flight_sim.fly"])
    parent, child = ctx.Pipe(duplex=False)
    # The worker's console log has no name on disk (O_TMPFILE on Linux, else unlinked at once),
    # so nothing is left in the temporary directory even when caller and worker are both killed.
    # A Connection carries its descriptor to the worker (inherited by fork, passed by spawn).
    log_file = tempfile.TemporaryFile(prefix="uavrelay-jsbsim-", suffix=".log")
    log_end = mp.connection.Connection(os.dup(log_file.fileno()), readable=False)
    starter = None if method == "forkserver" else os.getpid()  # the worker's parent (a fork server's is not known here)
    proc = ctx.Process(target=_worker_main, args=(child, fn, args, kwargs, log_end, starter), daemon=True)
    try:
        proc.start()
        child.close()
        log_end.close()
        message = None
        answered = parent.poll(timeout_s)
        if answered:
            try:
                message = parent.recv()
            except EOFError:
                message = None
        proc.join(timeout=10.0 if answered else 0.0)
        _reap(proc)
        if message is None:
            code = proc.exitcode
            if not answered:
                how = f"did not finish within {timeout_s:.0f} s (killed)"
            elif code is not None and code < 0:
                how = f"was killed by signal {-code}"
            else:
                how = f"exited with status {code}"
            raise FlightModelError(f"JSBSim worker {how} without a result; last output: {_tail(log_file) or '(none)'}")
        if message[0] == "ok":
            return message[1]
        _, name, text, tb, is_model_error = message
        if is_model_error or name in ("RuntimeError", "BaseError", "TrimFailureError"):
            raise FlightModelError(f"{name}: {text} (JSBSim output: {_tail(log_file, 300) or 'none'})")
        exc_type = {"ValueError": ValueError, "TypeError": TypeError, "KeyError": KeyError,
                    "IndexError": IndexError, "AttributeError": AttributeError, "ZeroDivisionError": ZeroDivisionError,
                    "AssertionError": AssertionError, "NotImplementedError": NotImplementedError,
                    "FileNotFoundError": FileNotFoundError}.get(name, RuntimeError)
        raise exc_type(f"{name} in JSBSim worker: {text}\n{tb}")
    finally:
        _reap(proc)  # also when receiving raised (an unpicklable result, KeyboardInterrupt, ...)
        child.close()
        parent.close()
        log_end.close()
        log_file.close()


def _reap(proc: Any) -> None:
    """Kill the worker if it still runs and wait for it (no orphan, no zombie); a no-op once joined."""
    if proc.is_alive():
        proc.kill()
    if proc.pid is not None:
        proc.join()
