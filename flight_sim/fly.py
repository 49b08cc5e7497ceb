"""Fly a plan in JSBSim: tracking mode (keep to the plan's schedule) or mission mode (waypoints).

:func:`fly` runs the whole flight in a worker process (:func:`flight_sim.jsbsim_boundary.run_in_worker`)
and returns a :class:`FlightResult`. A flight that goes wrong (a NaN state, ground contact, a
stall or spin, a trim failure, a model that will not load or that JSBSim aborts on) is not an
exception: the result's ``status`` is ``"failed: REASON"`` and the log holds what was flown
before it (empty when the worker died). A flight that ran to its end but far from its plan
(track error RMS above :data:`TRACKING_LIMIT_RMS_M` in tracking mode, path error RMS above
:data:`MISSION_LIMIT_RMS_M` in mission mode) has the status ``"not tracked: ..."``: its energies
are real measurements, but of another trajectory than the plan's. Exceptions are for programming errors only (bad
arguments, a mission mode without waypoints, ...).

The simulation steps at 120 Hz in a tight loop; guidance (:mod:`flight_sim.guidance`) and the
log run every ``steps_per_guidance`` steps (default 6: 20 Hz; 5 gives 24 Hz). The inner loops and the energy
integrators are JSBSim systems (aircraft/systems/), so they run at the full rate in C++.

Wind: a steady wind vector (north, east, down; the direction it blows towards) and optional
Dryden turbulence with a seed. ``run_ic()`` and trimming reset the wind to the initial-condition
wind, and jsbsim 1.3.3's initial-condition wind did not do what it was asked (see
:meth:`flight_sim.jsbsim_boundary.JSBSimModel.set_initial_conditions`), so the flight is trimmed
in still air at the plan's ground velocity and the wind is ramped in linearly over
``WIND_RAMP_S`` = 5 s after trim (a step would change the airspeed at once by the wind speed).
That ramp happens before the plan starts: a flight in wind is trimmed ``WIND_LEAD_IN_S`` = 10 s
before the plan's start point and flies a straight lead-in into it (tracking mode: at the plan's
start velocity, :class:`flight_sim.guidance.LeadInPath`; mission mode: along the first leg at
its airspeed), neither logged nor measured, so that at the plan's t = 0 the aircraft flies in a
steady wind: the ramp is no part of the plan (flown at its start, it cost a flight-aware plan
in 5 m/s of wind 0.7 kJ, 3 % of its positive thrust work, and 4 m RMS of track error).
The turbulence is switched on after trim. The log records the wind that acted at each step
(JSBSim's total wind, steady plus turbulence), and the model energies are evaluated on the
air-relative velocities it gives (MODEL.md "Steady wind").
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pymap3d

from planner.energy import PowerCoefficients
from planner.errors import InputError, RunFailure
from planner.scenario import Scenario
from planner.trajectory import Trajectory
from planner.waypoints import WaypointPlan

from .autopilot import InnerLoops
from .energy_meter import MeasuredEnergy, electrical_power_W, predict_energies, trapezoid_J
from .flight_log import FlightLog
from .flown_track import FlownTrack
from .guidance import (AIRSPEED_FLOOR_MARGIN, AircraftState, GuidanceCommand, LeadInPath, MissionGuidance, ReferencePath,
                       TrackingGuidance)
from .jsbsim_boundary import (
    DEFAULT_DT_S,
    FT_TO_M,
    MODELS_ROOT,
    EnergyReading,
    FlightModelError,
    JSBSimModel,
    StateSample,
    run_in_worker,
    state_columns,
)

__all__ = ["FlightResult", "fly", "MODES", "BRAKING", "NOT_TRACKED",
           "TRACKING_LIMIT_RMS_M", "MISSION_LIMIT_RMS_M"]

MODES = ("tracking", "mission")
BRAKING = ("speed_brake", "propeller")
STALL_ALPHA_MARGIN_RAD = 0.05   # deeper than the stall angle by this much ...
STALL_PERSIST_S = 0.5           # ... for this long is a stall
SPIN_YAW_RATE_RAD_S = 1.5       # a stall with this yaw rate is a spin
GROUND_CLEARANCE_M = 0.3
CONTACT_CHECK_AGL_M = 10.0 * FT_TO_M  # contact points are polled only this close to the ground
WIND_RAMP_S = 5.0               # the steady wind grows from 0 over this long after trim
WIND_LEAD_IN_S = 10.0           # a flight in wind starts this long before its plan (module docstring)
NOT_TRACKED = "not tracked"     # the status prefix of a finished flight that did not fly its plan
#: Tracking mode: a track error (distance to the scheduled point) RMS above this [m] is not
#: tracking. 15 m is one slot of the paper's plan (0.6 s) at 25 m/s: further off, the flight no
#: longer flies the plan's slots. Measured (tracking mode): flights that keep to their plan stay
#: at 0.2-1.2 m in still air, 4-6.5 m in 5 m/s of wind, 6-14 m in severity-3 turbulence; the
#: ones that do not are far above it (the Aerosonde on the paper plan, 58 % of whose slots are
#: below its stall margin: 66 m; Algorithm 2 on paper_uav, which loiters at 3 m/s: 351 m;
#: turbulent flights that lost the schedule: 79 and 140 m).
TRACKING_LIMIT_RMS_M = 15.0
#: Mission mode: a path error (distance to the nearest point of the planned path; a mission has
#: no schedule) RMS above this [m] is not tracking. Mission guidance flies straight legs between
#: thinned waypoints and cuts their corners: measured 6.2 m for the Algorithm 1 plan on paper_uav,
#: 6-7 m in wind or turbulence, 13-15 m for the hardest plans (Algorithm 2, the Aerosonde on the
#: paper plan); 30 m, twice the worst of those and the radius of the paper's smaller adversary
#: disk, is a path the plan's geometry no longer describes.
MISSION_LIMIT_RMS_M = 30.0


@dataclass(frozen=True)
class FlightResult:
    """One flight: its log, how it ended, and its energies measured and predicted.

    ``status`` is ``"ok"``, ``"not tracked: track error X m RMS > LIMIT m"`` (finished, but far
    from the plan: module docstring; mission mode says "path error") or ``"failed: REASON"``;
    :attr:`ok` is True only for "ok", :attr:`finished` for both finished kinds. Energies in J; ``measured_energy_J`` has the
    CONTRACT.md keys ``thrust_power, drag_power, shaft, electrical, brake`` and ``thrust_positive``
    (the thrust work's positive part; ``thrust_power`` is net: a windmilling propeller's braking
    counts negative; so is ``electrical``: energy regenerated by a windmilling propeller counts negative; ``regenerated_J`` is that part). ``model_energy_J``
    is the paper's model on the flown air-relative velocities (paper c1, c2; the logged ground
    velocity minus the logged wind, :func:`flight_sim.energy_meter.predict_energies`), ``model_energy_floored_J`` its
    no-recovery form, ``model_energy_identified_J`` the model with the given identified c1, c2
    (None when none were given). Track errors, stall speed and gravity are None when the flight
    failed before it started (no NaN placeholders: the summary is JSON). ``energy_error_pct`` compares the model with the measured
    thrust-power energy (a finding, not a target). ``energy_balance_residual_J`` is the energy
    meter's closure error (thrust work - drag work - change of kinetic and potential energy,
    ``kinetic_change_J`` and ``potential_change_J``) from ``balance_start_s`` to the end: the start
    in still air or after a wind lead-in, the end of the wind's ramp-in when it is flown without one
    (``wind_lead_in_s`` = 0 of :func:`fly`; while the air mass accelerates, the
    air-relative work-energy balance does not hold); the measured energies are the whole flight's.
    It closes only in a steady wind: turbulence keeps the air mass accelerating.
    ``path_error_*_m`` is the distance to the nearest point of the planned path (the schedule
    aside; in mission mode it equals the track error), ``timing_slip_max_s`` the largest lag or
    lead of the tracking reference once the schedule was out of reach (0 when it never was).
    The split by straight flight, turns, accelerations and decelerations is
    :func:`flight_sim.validation.energy_breakdown` of the result.
    """

    aircraft: str
    plan: str
    mode: str
    status: str
    log: FlightLog
    flight_seconds: float
    sim_wall_seconds: float
    track_error_rms_m: float | None
    track_error_max_m: float | None
    measured_energy_J: dict[str, float]
    model_energy_J: float
    model_energy_floored_J: float
    model_energy_identified_J: float | None
    energy_error_pct: float | None
    energy_error_floored_pct: float | None
    energy_balance_residual_J: float
    kinetic_change_J: float
    potential_change_J: float
    stall_speed_mps: float | None
    gravity_mps2: float | None
    laps: int
    wind_ned_mps: tuple[float, float, float]
    turbulence_seed: int | None
    sim_steps: int
    guidance_rate_Hz: float
    waypoints_reached: int = 0
    braking: str = "speed_brake"
    regenerated_J: float = 0.0
    path_error_rms_m: float | None = None
    path_error_max_m: float | None = None
    timing_slip_max_s: float = 0.0
    balance_start_s: float = 0.0

    @property
    def ok(self) -> bool:
        """The flight ran to its end and flew its plan (status "ok")."""
        return self.status == "ok"

    @property
    def finished(self) -> bool:
        """The flight ran to its end, tracked or not: its log and energies are whole measurements."""
        return self.ok or self.status.startswith(NOT_TRACKED)

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second of the flight loop."""
        return self.flight_seconds / self.sim_wall_seconds if self.sim_wall_seconds > 0 else 0.0

    def summary_dict(self) -> dict[str, Any]:
        """The CONTRACT.md ``flight`` keys this module knows (the identification adds its own), with
        the steady wind it was flown in, ``wind_ned_mps`` [north, east, down] [m/s], and the
        turbulence seed (None: no turbulence)."""
        return {
            "aircraft": self.aircraft, "plan": self.plan, "mode": self.mode, "status": self.status,
            "flight_seconds": self.flight_seconds, "sim_wall_seconds": self.sim_wall_seconds,
            "track_error_rms_m": self.track_error_rms_m, "track_error_max_m": self.track_error_max_m,
            "model_energy_J": self.model_energy_J, "model_energy_floored_J": self.model_energy_floored_J,
            "model_energy_identified_J": self.model_energy_identified_J,
            "measured_energy_J": dict(self.measured_energy_J),
            "energy_error_pct": self.energy_error_pct, "energy_error_floored_pct": self.energy_error_floored_pct,
            "wind_ned_mps": list(self.wind_ned_mps), "turbulence_seed": self.turbulence_seed,
        }


@dataclass(frozen=True)
class _Spec:
    trajectory: Trajectory
    aircraft: str
    mode: str
    waypoints: WaypointPlan | None
    wind_ned_mps: tuple[float, float, float]
    turbulence_seed: int | None
    turbulence_wind_20ft_mps: float
    turbulence_severity: int
    laps: int
    identified: PowerCoefficients | None
    root: str
    dt_s: float
    steps_per_guidance: int
    stall_protection: bool
    max_seconds: float | None
    braking: str
    wind_lead_in_s: float

    @property
    def tick_s(self) -> float:
        """Guidance (and log) period [s]: ``steps_per_guidance`` simulation steps."""
        return self.dt_s * self.steps_per_guidance


def fly(
    trajectory: Trajectory,
    aircraft: str = "paper_uav",
    mode: str = "tracking",
    waypoints: WaypointPlan | None = None,
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0),
    turbulence_seed: int | None = None,
    laps: int = 1,
    *,
    identified: PowerCoefficients | None = None,
    turbulence_wind_20ft_mps: float = 5.0,
    turbulence_severity: int = 3,
    root: str | Path = MODELS_ROOT,
    dt_s: float = DEFAULT_DT_S,
    steps_per_guidance: int = 6,
    stall_protection: bool = True,
    max_seconds: float | None = None,
    braking: str = "speed_brake",
    timeout_s: float = 900.0,
    wind_lead_in_s: float = WIND_LEAD_IN_S,
) -> FlightResult:
    """Fly ``trajectory`` on ``aircraft`` in JSBSim and measure its energy.

    ``mode`` "tracking" follows the plan's schedule for ``laps`` laps; "mission" flies the
    waypoint plan ``waypoints`` (:class:`planner.waypoints.WaypointPlan`; when None it is made
    with :func:`planner.waypoints.thin_trajectory`) for ``laps`` laps. ``wind_ned_mps`` is the
    steady wind [m/s], ``turbulence_seed`` switches on Dryden turbulence (low-altitude intensity
    from ``turbulence_wind_20ft_mps``, probability-of-exceedance index ``turbulence_severity``).
    ``identified`` (an identification's :class:`planner.energy.PowerCoefficients`, e.g.
    :attr:`flight_sim.identify.Identification.coefficients`) gives ``model_energy_identified_J``. ``root`` is the directory holding
    ``aircraft/`` (for models outside the repository). ``stall_protection`` False turns off the
    envelope protection: the stall-aware bank limit, the airspeed floor and the inner loops'
    alpha limiter (a plain autopilot; for experiments and tests).
    ``max_seconds`` cuts the flight short. ``braking`` "speed_brake" (default) decelerates with
    the airframe's speed brake; "propeller" disables it (``uav/cd-brake-max`` = 0), so the only
    brake is the windmilling propeller at closed throttle, whose shaft power the motor turns into
    electrical power (negative: regeneration). ``timeout_s`` bounds the worker's wall time.
    ``wind_lead_in_s`` [s]: in wind, the lead-in flown before the plan's t = 0 (module docstring;
    0 or at least ``WIND_RAMP_S``); 0 ramps the wind in during the plan's first ``WIND_RAMP_S``,
    which the log then shows (the energy balance starts after it). Still air has no lead-in.
    """
    if braking not in BRAKING:
        raise InputError(f"fly: braking = {braking!r}, expected one of {BRAKING}")
    if mode not in MODES:
        raise InputError(f"fly: mode = {mode!r}, expected one of {MODES}")
    if laps < 1:
        raise InputError(f"fly: laps = {laps}, expected >= 1")
    if laps > 1 and not trajectory.scenario.periodic:
        raise InputError(f"fly: laps = {laps} needs a periodic plan")
    if len(wind_ned_mps) != 3 or not all(math.isfinite(w) for w in wind_ned_mps):
        raise InputError(f"fly: wind_ned_mps = {wind_ned_mps!r}, expected three finite numbers (north, east, down) [m/s]")
    if steps_per_guidance < 1:
        raise InputError(f"fly: steps_per_guidance = {steps_per_guidance}, expected >= 1")
    guidance_hz = 1.0 / (dt_s * steps_per_guidance)
    if not 20.0 <= guidance_hz <= 50.0:
        raise InputError(f"fly: guidance at {guidance_hz:.1f} Hz (dt {dt_s} s x {steps_per_guidance} steps), expected 20 to 50 Hz")
    if mode == "mission" and waypoints is None:
        from planner.waypoints import thin_trajectory

        waypoints = thin_trajectory(trajectory)
    if not (math.isfinite(wind_lead_in_s) and (wind_lead_in_s == 0.0 or wind_lead_in_s >= WIND_RAMP_S)):
        raise InputError(f"fly: wind_lead_in_s = {wind_lead_in_s!r}, expected 0 or at least the wind's ramp, {WIND_RAMP_S} s")
    spec = _Spec(trajectory, aircraft, mode, waypoints, tuple(float(w) for w in wind_ned_mps), turbulence_seed,
                 turbulence_wind_20ft_mps, turbulence_severity, laps, identified, str(root), dt_s,
                 steps_per_guidance, stall_protection, max_seconds, braking, float(wind_lead_in_s))
    try:
        return run_in_worker(_fly_worker, spec, timeout_s=timeout_s)
    except FlightModelError as exc:
        return _failed_result(spec, f"failed: model: {exc}")


# -- the worker ---------------------------------------------------------------------------------
def _failed_result(spec: _Spec, status: str, log: FlightLog | None = None) -> FlightResult:
    return FlightResult(
        aircraft=spec.aircraft, plan=spec.trajectory.algorithm, mode=spec.mode, status=status,
        log=log if log is not None else FlightLog.empty(), flight_seconds=0.0, sim_wall_seconds=0.0,
        track_error_rms_m=None, track_error_max_m=None,
        measured_energy_J=MeasuredEnergy(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).contract_dict(),
        model_energy_J=0.0, model_energy_floored_J=0.0, model_energy_identified_J=None,
        energy_error_pct=None, energy_error_floored_pct=None, energy_balance_residual_J=0.0,
        kinetic_change_J=0.0, potential_change_J=0.0, stall_speed_mps=None, gravity_mps2=None,
        laps=spec.laps, wind_ned_mps=spec.wind_ned_mps, turbulence_seed=spec.turbulence_seed, sim_steps=0,
        guidance_rate_Hz=1.0 / spec.tick_s, braking=spec.braking,
    )


def _start_state(spec: _Spec) -> tuple[float, float, float, float]:
    """Initial east, north [m], ground velocity east, north [m/s]."""
    if spec.mode == "tracking":
        q, v = spec.trajectory.q_m[0], spec.trajectory.v_mps[0]
        return float(q[0]), float(q[1]), float(v[0]), float(v[1])
    wps = spec.waypoints.waypoints
    a, b = wps[0], wps[1]
    heading = math.atan2(b.north_m - a.north_m, b.east_m - a.east_m)
    speed = b.airspeed_mps
    return a.east_m, a.north_m, speed * math.cos(heading), speed * math.sin(heading)


def _lead_in_start(spec: _Spec, east_m: float, north_m: float, ve_mps: float, vn_mps: float,
                   lead_s: float) -> tuple[float, float]:
    """Where a flight in wind is trimmed [m] to reach the start point (``east_m``, ``north_m``)
    after a lead-in of ``lead_s`` [s] at the start velocity (``ve``, ``vn``) [m/s] (module docstring).

    Tracking mode holds that ground velocity through the wind's ramp: ``lead_s`` of it back along
    it. Mission mode holds the first leg's airspeed ``V`` along the leg (unit ``u``), so its ground
    speed grows linearly over the ramp from ``V`` to the steady ``gs = w.u + sqrt(V^2 - (w x u)^2)``:
    ``gs lead_s - (gs - V) WIND_RAMP_S / 2`` back along the leg.
    """
    if spec.mode == "tracking":
        return east_m - ve_mps * lead_s, north_m - vn_mps * lead_s
    speed = math.hypot(ve_mps, vn_mps)
    ux, uy = ve_mps / speed, vn_mps / speed
    wn, we, _ = spec.wind_ned_mps
    across = we * uy - wn * ux
    gs = we * ux + wn * uy + math.sqrt(max(speed * speed - across * across, 0.0))
    back = gs * lead_s - (gs - speed) * WIND_RAMP_S / 2.0
    return east_m - ux * back, north_m - uy * back


# -- the parts of a flight that fly() and flight_sim.live share ------------------------------------
class TrimFailure(RunFailure):
    """JSBSim could not trim the airframe at the start state (the message says at what airspeed)."""


def trimmed_model(aircraft: str, root: str | Path | None, dt_s: float, braking: str, home: Any, up_m: float,
                  east_m: float, north_m: float, ve_mps: float, vn_mps: float) -> tuple[JSBSimModel, Any, float]:
    """A loaded airframe trimmed straight and level at (east, north, ``up_m`` above ``home``) [m]
    with ground velocity (ve, vn) [m/s], in still air, engines running: ``(model, params, airspeed_mps)``.

    A start below ``AIRSPEED_FLOOR_MARGIN`` times the stall speed starts at that speed instead,
    as a launch would. ``braking`` "propeller" disables the speed brake (``uav/cd-brake-max`` = 0).
    ``root`` None: the airframes of this repository. Raises :class:`TrimFailure` when JSBSim's trim fails.
    """
    model = JSBSimModel(aircraft, root, dt_s) if root is not None else JSBSimModel(aircraft, dt_s=dt_s)
    if braking == "propeller":
        model.set("uav/cd-brake-max", 0.0)
    params = model.airframe_params()
    lat0, lon0, _ = pymap3d.enu2geodetic(east_m, north_m, up_m, home.lat_deg, home.lon_deg, home.alt_m)
    # Trimmed in still air at the plan's ground velocity; the wind is ramped in after trim (see
    # FlightLoop), so the ground velocity stays the plan's and the airspeed moves to |v - w|.
    airspeed0 = max(math.hypot(ve_mps, vn_mps), 1.0)
    heading0 = math.atan2(ve_mps, vn_mps)  # from north, clockwise
    for attempt in range(2):
        model.set_initial_conditions(float(lat0), float(lon0), home.alt_m + up_m, airspeed0, heading0,
                                     terrain_alt_m=home.alt_m)
        model.run_ic()
        # A plan that starts below the stall speed (plus margin) starts at that speed instead,
        # as a launch would; the guidance then slows down as far as it is allowed to.
        v_start = AIRSPEED_FLOOR_MARGIN * params.stall_speed_mps(model.density_kg_m3(), model.effective_gravity_mps2())
        if airspeed0 >= v_start:
            break
        airspeed0 = v_start
    model.start_engines()
    try:
        model.trim(1)
    except Exception as exc:  # jsbsim.TrimFailureError and friends
        raise TrimFailure(f"trim at {airspeed0:.1f} m/s: {exc}") from None
    return model, params, airspeed0


def inner_loops(model: JSBSimModel, home_alt_m: float, v_stall_mps: float, stall_protection: bool) -> InnerLoops:
    """The XML inner loops of ``model`` (not engaged yet), with the airspeed floor at
    ``AIRSPEED_FLOOR_MARGIN`` times the 1 g stall speed, or no floor and no alpha limiter without
    ``stall_protection``."""
    loops = InnerLoops(model, home_alt_m)
    loops.set_airspeed_floor(AIRSPEED_FLOOR_MARGIN * v_stall_mps if stall_protection else 0.0)
    if not stall_protection:
        loops.disable_alpha_limiter()
    return loops


class FlightLoop:
    """One flight's guidance-rate loop, shared by :func:`fly` (to the end of a plan) and
    :class:`flight_sim.live.LiveFlight` (in pace with a wall clock).

    Each tick :meth:`observe` ramps the steady wind in (``ramp_ticks`` ticks after trim, linearly;
    module docstring), reads the state (:class:`flight_sim.jsbsim_boundary.StateSample`), runs
    ``guidance.update`` on it (east/north from a local linearisation of pymap3d's geodesy about
    home; the log recomputes positions exactly), records the row and the command, and checks for
    a NaN state, ground contact, and a stall or spin (alpha above the stall angle plus
    ``STALL_ALPHA_MARGIN_RAD`` for ``STALL_PERSIST_S``); :meth:`act` hands the command to the
    inner loops and runs ``steps`` simulation steps. A failure sets :attr:`status` to
    ``"failed: REASON"``. ``guidance`` may be replaced between ticks (the live vehicle's modes).
    ``start_en_m`` (east, north) [m] is the position the first command is computed at (the trim
    position; default: the linearised position of the first state).
    """

    def __init__(self, model: JSBSimModel, params: Any, loops: InnerLoops, guidance: Any, home: Any, up_m: float,
                 steps: int, v_stall_mps: float, wind_ned_mps: tuple[float, float, float], ramp_ticks: int,
                 start_en_m: tuple[float, float] | None = None) -> None:
        self.model, self.params, self.loops, self.guidance = model, params, loops, guidance
        self.steps = steps
        self.v_stall = v_stall_mps
        self.wind_ned_mps = wind_ned_mps
        self.wind_on = any(w != 0.0 for w in wind_ned_mps)
        self.ramp_ticks = ramp_ticks if self.wind_on else 0
        # Local linearisation of geodetic -> east/north for guidance (the log uses pymap3d exactly).
        d = 1e-4
        e_lat, n_lat, _ = pymap3d.geodetic2enu(home.lat_deg + d, home.lon_deg, home.alt_m + up_m, home.lat_deg, home.lon_deg, home.alt_m)
        e_lon, n_lon, _ = pymap3d.geodetic2enu(home.lat_deg, home.lon_deg + d, home.alt_m + up_m, home.lat_deg, home.lon_deg, home.alt_m)
        self._k = (float(e_lon) / d, float(n_lon) / d, float(e_lat) / d, float(n_lat) / d)
        self._hlat, self._hlon = home.lat_deg, home.lon_deg
        self.energies = model.energy_reader()
        """The energy integrators now (:class:`flight_sim.jsbsim_boundary.EnergyReading`, J)."""
        self._contact_nodes = [model.node(f"contact/unit[{i}]/WOW") for i in range(int(model.get("gear/num-units")))]
        self._run = model.fdm.run
        self._stall_limit = params.alpha_stall_rad + STALL_ALPHA_MARGIN_RAD
        self._stall_ticks_limit = max(1, int(round(STALL_PERSIST_S / (model.dt_s * steps))))
        self._stall_ticks = 0
        self.rows: list[StateSample] = []
        self.cmds: list[tuple] = []
        self.status = "ok"
        self.sim_steps = 0
        self.tick = 0
        first = loops.read_state()
        # engaged on the first state, at the start position it was trimmed at (if given)
        loops.engage(guidance.update(loops.state(first, *start_en_m) if start_en_m is not None else self.state(first)))
        self.e_start = self.energies()
        self.v_air_start, self.h_start = first.airspeed_mps, first.alt_m
        self.t_start = first.t_s
        # moved to the end of the wind ramp by observe()
        self.balance = _BalanceStart(0.0, self.e_start, self.v_air_start, self.h_start)
        # The energy balance starts at the first logged step whose preceding simulation steps all ran
        # in the full wind (the wind is set at the start of a tick, so one tick after the ramp's last;
        # without a ramp, a flight that starts in the wind already: at once).
        self._balance_tick = self.ramp_ticks + 1 if self.ramp_ticks else 0

    def state(self, sample: StateSample) -> AircraftState:
        """The guidance state of a :meth:`InnerLoops.read_state` sample."""
        k_ee, k_ne, k_en, k_nn = self._k
        # The longitude difference wrapped into [-180, 180): JSBSim reports longitudes in
        # [-180, 180], so a flight across the antimeridian would otherwise jump by 360 deg
        # (a home at 179.9999 deg flew 62 m RMS off its plan and was reported ok; issue 12).
        # Wrapped only when out of range: (x + 180) % 360 - 180 rounds x anew, which moved every
        # flight by up to 1e-9 m per step and sent the chaotic ones (Algorithm 2's) elsewhere.
        dlat = sample.lat_deg - self._hlat
        dlon = sample.lon_deg - self._hlon
        if not -180.0 <= dlon < 180.0:
            dlon = (dlon + 180.0) % 360.0 - 180.0
        return self.loops.state(sample, k_ee * dlon + k_en * dlat, k_ne * dlon + k_nn * dlat)

    def observe(self) -> GuidanceCommand | None:
        """Read, guide, record, check this tick; the command, or None when the flight failed."""
        tick = self.tick
        if self.wind_on and tick <= self.ramp_ticks:
            f = tick / self.ramp_ticks if self.ramp_ticks else 1.0
            wn, we, wd = self.wind_ned_mps
            self.model.set_wind_ned_mps((wn * f, we * f, wd * f))
        s = self.loops.read_state()
        t_start = self.t_start
        if tick == self._balance_tick and tick > 0:
            self.balance = _BalanceStart(s.t_s - t_start, self.energies(), s.airspeed_mps, s.alt_m)
        cmd = self.guidance.update(self.state(s))
        self.rows.append(s)
        self.cmds.append(cmd)
        if s.airspeed_mps != s.airspeed_mps or s.lat_deg != s.lat_deg or s.roll_rad != s.roll_rad:
            self.status = f"failed: NaN state at t = {s.t_s - t_start:.2f} s"
            return None
        if s.agl_m < CONTACT_CHECK_AGL_M and (s.agl_m < GROUND_CLEARANCE_M
                                              or any(c.get_double_value() > 0.5 for c in self._contact_nodes)):
            self.status = f"failed: ground contact at t = {s.t_s - t_start:.2f} s"
            return None
        if s.alpha_rad > self._stall_limit:
            self._stall_ticks += 1
            if self._stall_ticks >= self._stall_ticks_limit:
                kind = "spin" if abs(s.yaw_rate_rad_s) > SPIN_YAW_RATE_RAD_S else "stall"
                self.status = (f"failed: {kind} at t = {s.t_s - t_start:.2f} s (alpha {math.degrees(s.alpha_rad):.1f} deg, "
                               f"airspeed {s.airspeed_mps:.1f} m/s, stall speed {self.v_stall:.1f} m/s)")
                return None
        else:
            self._stall_ticks = 0
        return cmd

    def act(self, cmd: GuidanceCommand) -> bool:
        """Command the inner loops and run one tick of simulation steps; False when JSBSim stopped
        (:attr:`status` says so) or raised (the caller catches and reports it)."""
        self.loops.command(cmd)
        run = self._run
        for k in range(self.steps):
            if not run():
                self.sim_steps += k
                self.status = f"failed: JSBSim stopped at t = {self.model.fdm.get_sim_time() - self.t_start:.2f} s"
                return False
        self.sim_steps += self.steps
        self.tick += 1
        return True

    def error_status(self, exc: Exception) -> str:
        """The status of a run-time error inside the model (e.g. a bad XML function)."""
        return f"failed: JSBSim error at t = {self.model.fdm.get_sim_time() - self.t_start:.2f} s: {exc}"


def _fly_worker(spec: _Spec) -> FlightResult:
    scen: Scenario = spec.trajectory.scenario
    home = scen.home
    e0, n0, ve0, vn0 = _start_state(spec)
    wn, we, wd = spec.wind_ned_mps
    wind_on = any(w != 0.0 for w in spec.wind_ned_mps)
    lead_ticks = int(round(spec.wind_lead_in_s / spec.tick_s)) if wind_on else 0
    lead_s = lead_ticks * spec.tick_s
    start_en = _lead_in_start(spec, e0, n0, ve0, vn0, lead_s) if lead_ticks else (e0, n0)
    try:
        model, params, _airspeed0 = trimmed_model(spec.aircraft, spec.root, spec.dt_s, spec.braking, home,
                                                  scen.altitude_m, *start_en, ve0, vn0)
    except TrimFailure as exc:
        return _failed_result(spec, f"failed: {exc}")
    if spec.turbulence_seed is not None:
        model.set_turbulence(spec.turbulence_seed, spec.turbulence_wind_20ft_mps, spec.turbulence_severity)

    g = model.effective_gravity_mps2()
    rho = model.density_kg_m3()
    v_stall = params.stall_speed_mps(rho, g)
    protect = v_stall if spec.stall_protection else None

    if spec.mode == "tracking":
        ref = ReferencePath(spec.trajectory, spec.laps)
        guidance: TrackingGuidance | MissionGuidance = TrackingGuidance(
            LeadInPath(ref, lead_s) if lead_ticks else ref, params, g, scen.altitude_m, wind_en_mps=(we, wn),
            stall_speed_1g_mps=protect)
        duration = ref.duration_s
    else:
        ref = ReferencePath(spec.trajectory, 1)
        guidance = MissionGuidance(spec.waypoints, params, g, laps=spec.laps, stall_speed_1g_mps=protect)
        duration = 3.0 * ref.lap_s * spec.laps + 60.0  # a generous cap: a mission has no schedule
    if spec.max_seconds is not None:
        duration = min(duration, spec.max_seconds)

    loops = inner_loops(model, home.alt_m, v_stall, spec.stall_protection)
    ramp_ticks = int(round(WIND_RAMP_S / spec.tick_s)) if wind_on else 0
    if lead_ticks:  # the wind's ramp, then steady wind, before the plan's t = 0: neither logged nor measured
        lead = FlightLoop(model, params, loops, guidance, home, scen.altitude_m, spec.steps_per_guidance, v_stall,
                          spec.wind_ned_mps, ramp_ticks, start_en_m=start_en)
        try:
            for _ in range(lead_ticks):
                cmd = lead.observe()
                if cmd is None or not lead.act(cmd):
                    break
        except Exception as exc:  # a run-time error inside the model (e.g. a bad XML function)
            lead.status = lead.error_status(exc)
        if lead.status != "ok":
            return _failed_result(spec, lead.status.replace("failed: ", "failed: wind lead-in: ", 1))
        ramp_ticks = 0
    flight = FlightLoop(model, params, loops, guidance, home, scen.altitude_m, spec.steps_per_guidance, v_stall,
                        spec.wind_ned_mps, ramp_ticks, start_en_m=None if lead_ticks else (e0, n0))
    n_ticks = int(math.ceil(duration / spec.tick_s - 1e-9))
    is_mission = isinstance(guidance, MissionGuidance)
    wall0 = time.perf_counter()
    try:
        for tick in range(n_ticks + 1):
            cmd = flight.observe()
            if cmd is None:
                break
            if is_mission and guidance.done:
                break
            if tick == n_ticks:
                if is_mission:
                    flight.status = f"failed: mission not completed within {duration:.0f} s ({guidance.reached} waypoints reached)"
                break
            if not flight.act(cmd):
                break
    except Exception as exc:  # a run-time error inside the model (e.g. a bad XML function)
        flight.status = flight.error_status(exc)
    wall = time.perf_counter() - wall0
    e_end = flight.energies()
    return _assemble(spec, params, flight.rows, flight.cmds, ref, flight.status, wall, flight.sim_steps, g, v_stall,
                     flight.e_start, e_end, flight.v_air_start, flight.h_start, flight.t_start, flight.balance,
                     guidance.reached if is_mission else 0, 0.0 if is_mission else guidance.max_slip_s)


class _BalanceStart(NamedTuple):
    """Where the energy balance starts: time since the flight's start [s], the energy integrators
    [J], airspeed [m/s] and geodetic altitude [m] there."""

    t_s: float
    energies: EnergyReading
    airspeed_mps: float
    alt_m: float


def rows_enu_m(cols: StateSample, home: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """East, north, up [m] of home (pymap3d, exact) of logged states (:func:`state_columns`'s arrays)."""
    east, north, up = pymap3d.geodetic2enu(cols.lat_deg, cols.lon_deg, cols.alt_m, home.lat_deg, home.lon_deg, home.alt_m)
    return np.asarray(east, float), np.asarray(north, float), np.asarray(up, float)


def log_from_rows(cols: StateSample, t_start: float, home: Any, params: Any, ref_east_m: np.ndarray,
                  ref_north_m: np.ndarray) -> FlightLog:
    """The flight log (CONTRACT.md's columns, SI) of logged states (:func:`flight_sim.jsbsim_boundary.state_columns`'s
    (M,) arrays), times from ``t_start`` [s], with the given reference points [m]; the track
    error is the horizontal distance to them, the electrical power the motor model's
    (:func:`flight_sim.energy_meter.electrical_power_W`)."""
    east, north, up = rows_enu_m(cols, home)
    return FlightLog(
        t_s=cols.t_s - t_start, east_m=east, north_m=north, up_m=up, lat_deg=cols.lat_deg, lon_deg=cols.lon_deg,
        alt_m=cols.alt_m, airspeed_mps=cols.airspeed_mps, groundspeed_mps=np.hypot(cols.vn_mps, cols.ve_mps),
        vn_mps=cols.vn_mps, ve_mps=cols.ve_mps, vd_mps=cols.vd_mps,
        roll_rad=cols.roll_rad, pitch_rad=cols.pitch_rad, yaw_rad=cols.yaw_rad, alpha_rad=cols.alpha_rad,
        thrust_N=cols.thrust_N, thrust_power_W=cols.thrust_power_W, drag_power_W=cols.drag_power_W,
        shaft_power_W=cols.shaft_power_W,
        electrical_power_W=electrical_power_W(cols.shaft_power_W, cols.propeller_rpm, params),
        brake_power_W=cols.brake_power_W, throttle=cols.throttle, brake=cols.brake,
        ref_east_m=ref_east_m, ref_north_m=ref_north_m, track_error_m=np.hypot(east - ref_east_m, north - ref_north_m),
        wind_east_mps=cols.wind_east_mps, wind_north_mps=cols.wind_north_mps,  # the total wind the aerodynamics used
    )


def measured_energy(e_start: EnergyReading, e_end: EnergyReading, log: FlightLog, window: np.ndarray, mass_kg: float,
                    g_mps2: float, airspeed_start_mps: float, alt_start_m: float) -> MeasuredEnergy:
    """The energies measured between two readings of the integrators [J], the electrical energy
    the trapezoid of the logged power over ``window`` (a boolean mask of the log's rows), and the
    kinetic ``m (V_end^2 - V_start^2) / 2`` and potential ``m g (h_end - h_start)`` changes to the
    log's last row (its start values without rows)."""
    de = EnergyReading._make(b - a for a, b in zip(e_start, e_end))
    v_end = log.airspeed_mps[-1] if len(log) else airspeed_start_mps
    h_end = log.alt_m[-1] if len(log) else alt_start_m
    return MeasuredEnergy(
        thrust_power_J=de.thrust_J, thrust_positive_J=de.thrust_positive_J, drag_power_J=de.drag_J, shaft_J=de.shaft_J,
        brake_J=de.brake_J,
        electrical_J=trapezoid_J(log.t_s[window], log.electrical_power_W[window]),
        kinetic_change_J=0.5 * mass_kg * (v_end**2 - airspeed_start_mps**2),
        potential_change_J=mass_kg * g_mps2 * (h_end - alt_start_m),
    )


def _assemble(spec: _Spec, params: Any, rows: list, cmds: list, ref: ReferencePath, status: str, wall: float,
              sim_steps: int, g: float, v_stall: float, e_start: EnergyReading, e_end: EnergyReading, v_air_start: float,
              h_start: float, t_start: float, balance: _BalanceStart, reached: int, max_slip_s: float) -> FlightResult:
    scen = spec.trajectory.scenario
    home = scen.home
    r = state_columns(rows)
    c = np.array(cmds, dtype=float).reshape(-1, len(GuidanceCommand._fields))
    east, north, _up = rows_enu_m(r, home)
    near_e, near_n = _nearest_on_path(ref.dense(0.05), east, north)
    path_err = np.hypot(east - near_e, north - near_n)
    if spec.mode == "tracking":
        ref_e, ref_n = c[:, GuidanceCommand._fields.index("ref_east_m")], c[:, GuidanceCommand._fields.index("ref_north_m")]
    else:
        ref_e, ref_n = near_e, near_n
    log = log_from_rows(r, t_start, home, params, ref_e, ref_n)
    t, err, elec_W = log.t_s, log.track_error_m, log.electrical_power_W
    track_rms = float(np.sqrt(np.mean(err**2))) if len(err) else None
    path_rms = float(np.sqrt(np.mean(path_err**2))) if len(path_err) else None
    if status == "ok":
        status = _tracking_status(spec.mode, track_rms, path_rms)
    mass = params.mass_kg
    measured = measured_energy(e_start, e_end, log, np.ones(len(t), bool), mass, g, v_air_start, h_start)
    # The work-energy balance over [balance.t_s, end]: in a steady (or no) wind the air mass is an
    # inertial frame there; while the wind ramps in it accelerates and the balance cannot close.
    window = t >= balance.t_s - 1e-9
    balanced = measured_energy(balance.energies, e_end, log, window, mass, g, balance.airspeed_mps, balance.alt_m)
    pred = predict_energies(FlownTrack.from_log(log), scen, spec.identified)

    def pct(model_J: float) -> float | None:
        return 100.0 * (model_J - measured.thrust_power_J) / measured.thrust_power_J if measured.thrust_power_J > 0 else None

    return FlightResult(
        aircraft=spec.aircraft, plan=spec.trajectory.algorithm, mode=spec.mode, status=status, log=log,
        flight_seconds=float(t[-1]) if len(t) else 0.0, sim_wall_seconds=wall,
        track_error_rms_m=track_rms,
        track_error_max_m=float(err.max()) if len(err) else None,
        measured_energy_J=measured.contract_dict(),
        model_energy_J=pred.model_J, model_energy_floored_J=pred.floored_J, model_energy_identified_J=pred.identified_J,
        energy_error_pct=pct(pred.model_J), energy_error_floored_pct=pct(pred.floored_J),
        energy_balance_residual_J=balanced.balance_residual_J, kinetic_change_J=balanced.kinetic_change_J,
        potential_change_J=balanced.potential_change_J, balance_start_s=balance.t_s, stall_speed_mps=v_stall, gravity_mps2=g, laps=spec.laps,
        wind_ned_mps=spec.wind_ned_mps, turbulence_seed=spec.turbulence_seed, sim_steps=sim_steps,
        guidance_rate_Hz=1.0 / spec.tick_s, waypoints_reached=reached,
        braking=spec.braking, regenerated_J=-trapezoid_J(t, np.minimum(elec_W, 0.0)),
        path_error_rms_m=path_rms,
        path_error_max_m=float(path_err.max()) if len(path_err) else None,
        timing_slip_max_s=float(max_slip_s),
    )


def _tracking_status(mode: str, track_rms_m: float | None, path_rms_m: float | None) -> str:
    """"ok", or "not tracked: ..." when the finished flight's error is beyond the mode's limit
    (tracking: track error RMS > :data:`TRACKING_LIMIT_RMS_M`; mission: path error RMS >
    :data:`MISSION_LIMIT_RMS_M`)."""
    what, rms, limit = (("track", track_rms_m, TRACKING_LIMIT_RMS_M) if mode == "tracking"
                        else ("path", path_rms_m, MISSION_LIMIT_RMS_M))
    if rms is not None and rms > limit:
        return f"{NOT_TRACKED}: {what} error {rms:.1f} m RMS > {limit:.0f} m"
    return "ok"


def _nearest_on_path(path: np.ndarray, east: np.ndarray, north: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each logged point, the nearest point of the densely sampled planned path (M, 2) (a k-d tree query)."""
    from scipy.spatial import cKDTree

    if len(east) == 0:
        return np.empty(0), np.empty(0)
    _, idx = cKDTree(path).query(np.column_stack([east, north]))
    return path[idx, 0], path[idx, 1]


# -- a test pattern --------------------------------------------------------------------------------
