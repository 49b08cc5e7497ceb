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

from planner.out_and_back import closed_loop_kinematics
from planner.scenario import Scenario
from planner.trajectory import Trajectory
from planner.waypoints import WaypointPlan

from .autopilot import STATE_PROPERTIES, InnerLoops
from .energy_meter import MeasuredEnergy, electrical_power_W, predict_energies, trapezoid_J
from .flight_log import FlightLog
from .guidance import AIRSPEED_FLOOR_MARGIN, GuidanceCommand, MissionGuidance, ReferencePath, TrackingGuidance
from .jsbsim_boundary import (
    DEFAULT_DT_S,
    FT_TO_M,
    FTLBF_PER_S_TO_W,
    FTLBF_TO_J,
    LBF_TO_N,
    REPO_ROOT,
    FlightModelError,
    JSBSimModel,
    run_in_worker,
)

__all__ = ["FlightResult", "fly", "racetrack_trajectory", "MODES", "BRAKING", "NOT_TRACKED",
           "TRACKING_LIMIT_RMS_M", "MISSION_LIMIT_RMS_M"]

MODES = ("tracking", "mission")
BRAKING = ("speed_brake", "propeller")
STALL_ALPHA_MARGIN_RAD = 0.05   # deeper than the stall angle by this much ...
STALL_PERSIST_S = 0.5           # ... for this long is a stall
SPIN_YAW_RATE_RAD_S = 1.5       # a stall with this yaw rate is a spin
GROUND_CLEARANCE_M = 0.3
CONTACT_CHECK_AGL_FT = 10.0     # contact points are polled only this close to the ground
WIND_RAMP_S = 5.0               # the steady wind grows from 0 over this long after trim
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
    CONTRACT.md keys ``thrust_power, drag_power, shaft, electrical, brake`` (``electrical`` is net:
    energy regenerated by a windmilling propeller counts negative; ``regenerated_J`` is that part). ``model_energy_J``
    is the paper's model on the flown air-relative velocities (paper c1, c2; the logged ground
    velocity minus the logged wind, :func:`flight_sim.energy_meter.predict_energies`), ``model_energy_floored_J`` its
    no-recovery form, ``model_energy_identified_J`` the model with the given identified c1, c2
    (None when none were given). Track errors, stall speed and gravity are None when the flight
    failed before it started (no NaN placeholders: the summary is JSON). ``energy_error_pct`` compares the model with the measured
    thrust-power energy (a finding, not a target). ``energy_balance_residual_J`` is the energy
    meter's closure error (thrust work - drag work - change of kinetic and potential energy,
    ``kinetic_change_J`` and ``potential_change_J``) from ``balance_start_s`` to the end: the start
    in still air, the end of the wind's ramp-in otherwise (while the air mass accelerates, the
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
    identified_c1_c2: tuple[float, float] | None
    root: str
    dt_s: float
    steps_per_guidance: int
    stall_protection: bool
    max_seconds: float | None
    braking: str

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
    identified_c1_c2: tuple[float, float] | None = None,
    turbulence_wind_20ft_mps: float = 5.0,
    turbulence_severity: int = 3,
    root: str | Path = REPO_ROOT,
    dt_s: float = DEFAULT_DT_S,
    steps_per_guidance: int = 6,
    stall_protection: bool = True,
    max_seconds: float | None = None,
    braking: str = "speed_brake",
    timeout_s: float = 900.0,
) -> FlightResult:
    """Fly ``trajectory`` on ``aircraft`` in JSBSim and measure its energy.

    ``mode`` "tracking" follows the plan's schedule for ``laps`` laps; "mission" flies the
    waypoint plan ``waypoints`` (:class:`planner.waypoints.WaypointPlan`; when None it is made
    with :func:`planner.waypoints.thin_trajectory`) for ``laps`` laps. ``wind_ned_mps`` is the
    steady wind [m/s], ``turbulence_seed`` switches on Dryden turbulence (low-altitude intensity
    from ``turbulence_wind_20ft_mps``, probability-of-exceedance index ``turbulence_severity``).
    ``identified_c1_c2`` gives ``model_energy_identified_J``. ``root`` is the directory holding
    ``aircraft/`` (for models outside the repository). ``stall_protection`` False turns off the
    envelope protection: the stall-aware bank limit, the airspeed floor and the inner loops'
    alpha limiter (a plain autopilot; for experiments and tests).
    ``max_seconds`` cuts the flight short. ``braking`` "speed_brake" (default) decelerates with
    the airframe's speed brake; "propeller" disables it (``uav/cd-brake-max`` = 0), so the only
    brake is the windmilling propeller at closed throttle, whose shaft power the motor turns into
    electrical power (negative: regeneration). ``timeout_s`` bounds the worker's wall time.
    """
    if braking not in BRAKING:
        raise ValueError(f"fly: braking = {braking!r}, expected one of {BRAKING}")
    if mode not in MODES:
        raise ValueError(f"fly: mode = {mode!r}, expected one of {MODES}")
    if laps < 1:
        raise ValueError(f"fly: laps = {laps}, expected >= 1")
    if laps > 1 and not trajectory.scenario.periodic:
        raise ValueError(f"fly: laps = {laps} needs a periodic plan")
    if len(wind_ned_mps) != 3 or not all(math.isfinite(w) for w in wind_ned_mps):
        raise ValueError(f"fly: wind_ned_mps = {wind_ned_mps!r}, expected three finite numbers (north, east, down) [m/s]")
    if steps_per_guidance < 1:
        raise ValueError(f"fly: steps_per_guidance = {steps_per_guidance}, expected >= 1")
    guidance_hz = 1.0 / (dt_s * steps_per_guidance)
    if not 20.0 <= guidance_hz <= 50.0:
        raise ValueError(f"fly: guidance at {guidance_hz:.1f} Hz (dt {dt_s} s x {steps_per_guidance} steps), expected 20 to 50 Hz")
    if mode == "mission" and waypoints is None:
        from planner.waypoints import thin_trajectory

        waypoints = thin_trajectory(trajectory)
    spec = _Spec(trajectory, aircraft, mode, waypoints, tuple(float(w) for w in wind_ned_mps), turbulence_seed,
                 turbulence_wind_20ft_mps, turbulence_severity, laps, identified_c1_c2, str(root), dt_s,
                 steps_per_guidance, stall_protection, max_seconds, braking)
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
        measured_energy_J=MeasuredEnergy(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).contract_dict(),
        model_energy_J=0.0, model_energy_floored_J=0.0, model_energy_identified_J=None,
        energy_error_pct=None, energy_error_floored_pct=None, energy_balance_residual_J=0.0,
        kinetic_change_J=0.0, potential_change_J=0.0, stall_speed_mps=None, gravity_mps2=None,
        laps=spec.laps, wind_ned_mps=spec.wind_ned_mps, turbulence_seed=spec.turbulence_seed, sim_steps=0,
        guidance_rate_Hz=1.0 / spec.tick_s, braking=spec.braking,
    )


_ENERGY_PROPS = ("energy/thrust-ftlb", "energy/drag-ftlb", "energy/shaft-ftlb", "energy/brake-ftlb")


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


def _fly_worker(spec: _Spec) -> FlightResult:
    scen: Scenario = spec.trajectory.scenario
    home = scen.home
    model = JSBSimModel(spec.aircraft, spec.root, spec.dt_s)
    if spec.braking == "propeller":
        model.set("uav/cd-brake-max", 0.0)
    params = model.airframe_params()
    wn, we, wd = spec.wind_ned_mps

    e0, n0, ve0, vn0 = _start_state(spec)
    lat0, lon0, _ = pymap3d.enu2geodetic(e0, n0, scen.altitude_m, home.lat_deg, home.lon_deg, home.alt_m)
    # Trimmed in still air at the plan's ground velocity; the wind is ramped in after trim (see
    # _ramp_wind), so the ground velocity stays the plan's and the airspeed moves to |v - w|.
    airspeed0 = max(math.hypot(ve0, vn0), 1.0)
    heading0 = math.atan2(ve0, vn0)  # from north, clockwise
    for attempt in range(2):
        model.set_initial_conditions(float(lat0), float(lon0), home.alt_m + scen.altitude_m, airspeed0, heading0,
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
        return _failed_result(spec, f"failed: trim at {airspeed0:.1f} m/s: {exc}")
    wind_on = any(w != 0.0 for w in spec.wind_ned_mps)
    if spec.turbulence_seed is not None:
        model.set_turbulence(spec.turbulence_seed, spec.turbulence_wind_20ft_mps, spec.turbulence_severity)

    g = model.effective_gravity_mps2()
    rho = model.density_kg_m3()
    v_stall = params.stall_speed_mps(rho, g)
    protect = v_stall if spec.stall_protection else None

    if spec.mode == "tracking":
        ref = ReferencePath(spec.trajectory, spec.laps)
        guidance: TrackingGuidance | MissionGuidance = TrackingGuidance(
            ref, params, g, scen.altitude_m, wind_en_mps=(we, wn), stall_speed_1g_mps=protect)
        duration = ref.duration_s
    else:
        ref = ReferencePath(spec.trajectory, 1)
        guidance = MissionGuidance(spec.waypoints, params, g, laps=spec.laps, stall_speed_1g_mps=protect)
        duration = 3.0 * ref.lap_s * spec.laps + 60.0  # a generous cap: a mission has no schedule
    if spec.max_seconds is not None:
        duration = min(duration, spec.max_seconds)

    # Local linearisation of geodetic -> east/north for guidance (the log uses pymap3d exactly).
    d = 1e-4
    e_lat, n_lat, _ = pymap3d.geodetic2enu(home.lat_deg + d, home.lon_deg, home.alt_m + scen.altitude_m, home.lat_deg, home.lon_deg, home.alt_m)
    e_lon, n_lon, _ = pymap3d.geodetic2enu(home.lat_deg, home.lon_deg + d, home.alt_m + scen.altitude_m, home.lat_deg, home.lon_deg, home.alt_m)
    k_ee, k_ne = float(e_lon) / d, float(n_lon) / d
    k_en, k_nn = float(e_lat) / d, float(n_lat) / d
    hlat, hlon = home.lat_deg, home.lon_deg

    loops = InnerLoops(model, home.alt_m)
    loops.set_airspeed_floor(AIRSPEED_FLOOR_MARGIN * v_stall if spec.stall_protection else 0.0)
    if not spec.stall_protection:
        loops.disable_alpha_limiter()
    energy_nodes = [model.node(p) for p in _ENERGY_PROPS]
    contact_nodes = [model.node(f"contact/unit[{i}]/WOW") for i in range(int(model.get("gear/num-units")))]
    fdm = model.fdm
    run = fdm.run

    raw = loops.read_raw()
    st = loops.state(raw, e0, n0)
    loops.engage(guidance.update(st))
    e_start = [nd.get_double_value() for nd in energy_nodes]
    v_air_start, h_start = raw[7] * FT_TO_M, raw[3] * FT_TO_M
    t_start = raw[0]
    balance = _BalanceStart(0.0, e_start, v_air_start, h_start)  # moved to the end of the wind ramp below

    rows: list[list[float]] = []
    cmds: list[tuple] = []
    steps = spec.steps_per_guidance
    ramp_ticks = int(round(WIND_RAMP_S / spec.tick_s)) if wind_on else 0
    # The energy balance starts at the first logged step whose preceding simulation steps all ran
    # in the full wind (the wind is set at the start of a tick, so one tick after the ramp's last).
    balance_tick = ramp_ticks + 1 if wind_on else 0
    n_ticks = int(math.ceil(duration / spec.tick_s - 1e-9))
    stall_limit = params.alpha_stall_rad + STALL_ALPHA_MARGIN_RAD
    stall_ticks_limit = max(1, int(round(STALL_PERSIST_S / spec.tick_s)))
    stall_ticks = 0
    status = "ok"
    sim_steps = 0
    is_mission = isinstance(guidance, MissionGuidance)
    wall0 = time.perf_counter()
    try:
        for tick in range(n_ticks + 1):
            if tick <= ramp_ticks and wind_on:
                f = tick / ramp_ticks if ramp_ticks else 1.0
                model.set_wind_ned_mps((wn * f, we * f, wd * f))
            raw = loops.read_raw()
            if tick == balance_tick and tick > 0:
                balance = _BalanceStart(raw[0] - t_start, [nd.get_double_value() for nd in energy_nodes],
                                        raw[7] * FT_TO_M, raw[3] * FT_TO_M)
            dlat, dlon = raw[1] - hlat, raw[2] - hlon
            st = loops.state(raw, k_ee * dlon + k_en * dlat, k_ne * dlon + k_nn * dlat)
            cmd = guidance.update(st)
            rows.append(raw)
            cmds.append(cmd)
            if raw[7] != raw[7] or raw[1] != raw[1] or raw[8] != raw[8]:
                status = f"failed: NaN state at t = {raw[0] - t_start:.2f} s"
                break
            if raw[21] < CONTACT_CHECK_AGL_FT and (raw[21] * FT_TO_M < GROUND_CLEARANCE_M
                                                   or any(c.get_double_value() > 0.5 for c in contact_nodes)):
                status = f"failed: ground contact at t = {raw[0] - t_start:.2f} s"
                break
            if raw[11] > stall_limit:
                stall_ticks += 1
                if stall_ticks >= stall_ticks_limit:
                    kind = "spin" if abs(raw[22]) > SPIN_YAW_RATE_RAD_S else "stall"
                    status = (f"failed: {kind} at t = {raw[0] - t_start:.2f} s (alpha {math.degrees(raw[11]):.1f} deg, "
                              f"airspeed {raw[7] * FT_TO_M:.1f} m/s, stall speed {v_stall:.1f} m/s)")
                    break
            else:
                stall_ticks = 0
            if is_mission and guidance.done:
                break
            if tick == n_ticks:
                if is_mission:
                    status = f"failed: mission not completed within {duration:.0f} s ({guidance.reached} waypoints reached)"
                break
            loops.command(cmd)
            for k in range(steps):
                if not run():
                    sim_steps += k
                    status = f"failed: JSBSim stopped at t = {fdm.get_sim_time() - t_start:.2f} s"
                    break
            else:
                sim_steps += steps
                continue
            break
    except Exception as exc:  # a run-time error inside the model (e.g. a bad XML function)
        status = f"failed: JSBSim error at t = {fdm.get_sim_time() - t_start:.2f} s: {exc}"
    wall = time.perf_counter() - wall0
    e_end = [nd.get_double_value() for nd in energy_nodes]
    return _assemble(spec, params, rows, cmds, ref, status, wall, sim_steps, g, v_stall,
                     e_start, e_end, v_air_start, h_start, t_start, balance,
                     guidance.reached if is_mission else 0, 0.0 if is_mission else guidance.max_slip_s)


class _BalanceStart(NamedTuple):
    """Where the energy balance starts: time since the flight's start [s], the energy integrators
    (``_ENERGY_PROPS``, JSBSim's ft lbf), airspeed [m/s] and geodetic altitude [m] there."""

    t_s: float
    energies: list
    airspeed_mps: float
    alt_m: float


def _assemble(spec: _Spec, params: Any, rows: list, cmds: list, ref: ReferencePath, status: str, wall: float,
              sim_steps: int, g: float, v_stall: float, e_start: list, e_end: list, v_air_start: float,
              h_start: float, t_start: float, balance: _BalanceStart, reached: int, max_slip_s: float) -> FlightResult:
    scen = spec.trajectory.scenario
    home = scen.home
    r = np.array(rows, dtype=float).reshape(-1, len(STATE_PROPERTIES))
    c = np.array(cmds, dtype=float).reshape(-1, len(GuidanceCommand._fields))
    t = r[:, 0] - t_start
    lat, lon, alt = r[:, 1], r[:, 2], r[:, 3] * FT_TO_M
    east, north, up = pymap3d.geodetic2enu(lat, lon, alt, home.lat_deg, home.lon_deg, home.alt_m)
    east, north, up = np.asarray(east, float), np.asarray(north, float), np.asarray(up, float)
    vn, ve, vd = r[:, 4] * FT_TO_M, r[:, 5] * FT_TO_M, r[:, 6] * FT_TO_M
    airspeed = r[:, 7] * FT_TO_M
    wind_n, wind_e = r[:, 23] * FT_TO_M, r[:, 24] * FT_TO_M  # the total wind the aerodynamics used
    shaft_W = r[:, 16] * FTLBF_PER_S_TO_W
    elec_W = electrical_power_W(shaft_W, r[:, 20], params)
    near_e, near_n = _nearest_on_path(ref.dense(0.05), east, north)
    path_err = np.hypot(east - near_e, north - near_n)
    if spec.mode == "tracking":
        ref_e, ref_n = c[:, GuidanceCommand._fields.index("ref_east_m")], c[:, GuidanceCommand._fields.index("ref_north_m")]
    else:
        ref_e, ref_n = near_e, near_n
    err = np.hypot(east - ref_e, north - ref_n)
    track_rms = float(np.sqrt(np.mean(err**2))) if len(err) else None
    path_rms = float(np.sqrt(np.mean(path_err**2))) if len(path_err) else None
    if status == "ok":
        status = _tracking_status(spec.mode, track_rms, path_rms)
    log = FlightLog(
        t_s=t, east_m=east, north_m=north, up_m=up, lat_deg=lat, lon_deg=lon, alt_m=alt,
        airspeed_mps=airspeed, groundspeed_mps=np.hypot(vn, ve), vn_mps=vn, ve_mps=ve, vd_mps=vd,
        roll_rad=r[:, 8], pitch_rad=r[:, 9], yaw_rad=r[:, 10], alpha_rad=r[:, 11],
        thrust_N=r[:, 13] * LBF_TO_N, thrust_power_W=r[:, 14] * FTLBF_PER_S_TO_W,
        drag_power_W=r[:, 15] * FTLBF_PER_S_TO_W, shaft_power_W=shaft_W, electrical_power_W=elec_W,
        brake_power_W=r[:, 17] * FTLBF_PER_S_TO_W, throttle=r[:, 18], brake=r[:, 19],
        ref_east_m=ref_e, ref_north_m=ref_n, track_error_m=err,
        wind_east_mps=wind_e, wind_north_mps=wind_n,
    )
    de = [(b - a) * FTLBF_TO_J for a, b in zip(e_start, e_end)]
    mass = params.mass_kg
    v_end = airspeed[-1] if len(airspeed) else v_air_start
    h_end = alt[-1] if len(alt) else h_start
    measured = MeasuredEnergy(
        thrust_power_J=de[0], drag_power_J=de[1], shaft_J=de[2], brake_J=de[3],
        electrical_J=trapezoid_J(t, elec_W),
        kinetic_change_J=0.5 * mass * (v_end**2 - v_air_start**2),
        potential_change_J=mass * g * (h_end - h_start),
    )
    # The work-energy balance over [balance.t_s, end]: in a steady (or no) wind the air mass is an
    # inertial frame there; while the wind ramps in it accelerates and the balance cannot close.
    window = t >= balance.t_s - 1e-9
    e_bal = [(b - a) * FTLBF_TO_J for a, b in zip(balance.energies, e_end)]
    balanced = MeasuredEnergy(
        thrust_power_J=e_bal[0], drag_power_J=e_bal[1], shaft_J=e_bal[2], brake_J=e_bal[3],
        electrical_J=trapezoid_J(t[window], elec_W[window]),
        kinetic_change_J=0.5 * mass * (v_end**2 - balance.airspeed_mps**2),
        potential_change_J=mass * g * (h_end - balance.alt_m),
    )
    pred = predict_energies(t, ve, vn, scen, spec.identified_c1_c2, wind_east_mps=wind_e, wind_north_mps=wind_n)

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
def racetrack_trajectory(scenario: Scenario, straight_m: float = 200.0, radius_m: float = 40.0,
                         fast_mps: float = 20.0, slow_mps: float = 14.0, accel_mps2: float = 1.0,
                         centre_m: tuple[float, float] = (0.0, 0.0), algorithm: str = "racetrack") -> Trajectory:
    """A closed racetrack with speed changes, as a periodic plan with exact slot kinematics.

    Two straights of ``straight_m`` (east-west, centred on ``centre_m``) joined by semicircles of
    ``radius_m``, flown anticlockwise; speed ``slow_mps`` in the turns, speeding up to at most
    ``fast_mps`` on the straights with at most ``accel_mps2`` (and braking with it before the next
    turn). The scenario's horizon and slot count are replaced by one lap at its slot length
    (kinematics from :func:`planner.out_and_back.closed_loop_kinematics`).
    """
    L, R = straight_m, radius_m
    lap = 2 * L + 2 * math.pi * R
    s_grid = np.linspace(0.0, lap, 4001)

    def path(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.mod(s, lap)
        pos = np.empty((len(s), 2))
        tan = np.empty((len(s), 2))
        cx, cy = centre_m
        for i, si in enumerate(s):
            if si < L:                          # bottom straight, eastwards
                pos[i] = (cx - L / 2 + si, cy - R)
                tan[i] = (1.0, 0.0)
            elif si < L + math.pi * R:          # east turn, anticlockwise
                phi = (si - L) / R
                pos[i] = (cx + L / 2 + R * math.sin(phi), cy - R * math.cos(phi))
                tan[i] = (math.cos(phi), math.sin(phi))
            elif si < 2 * L + math.pi * R:      # top straight, westwards
                pos[i] = (cx + L / 2 - (si - L - math.pi * R), cy + R)
                tan[i] = (-1.0, 0.0)
            else:                               # west turn
                phi = (si - 2 * L - math.pi * R) / R
                pos[i] = (cx - L / 2 - R * math.sin(phi), cy + R * math.cos(phi))
                tan[i] = (-math.cos(phi), -math.sin(phi))
        return pos, tan

    # Speed profile along the arc: slow in turns, accelerate/brake at accel_mps2 on the straights.
    def speed(s: np.ndarray) -> np.ndarray:
        s = np.mod(s, lap)
        within = np.where(s < L, s, np.where((s >= L + math.pi * R) & (s < 2 * L + math.pi * R), s - L - math.pi * R, -1.0))
        v = np.full_like(s, slow_mps)
        on = within >= 0
        x = within[on]
        v_up = np.sqrt(slow_mps**2 + 2 * accel_mps2 * x)
        v_down = np.sqrt(slow_mps**2 + 2 * accel_mps2 * (L - x))
        v[on] = np.minimum(np.minimum(v_up, v_down), fast_mps)
        return v

    inv_v = 1.0 / speed(s_grid)
    t_grid = np.concatenate([[0.0], np.cumsum(0.5 * (inv_v[1:] + inv_v[:-1]) * np.diff(s_grid))])
    dt = scenario.dt_s
    n = int(round(t_grid[-1] / dt))
    scen = scenario.with_changes(horizon_s=n * dt, slots=n, periodic=True, start_m=tuple(path(np.array([0.0]))[0][0]))
    # Arc length at each slot start, scaled so that the lap closes in exactly n slots.
    t_slots = np.arange(n) * dt * (t_grid[-1] / (n * dt))
    s_slots = np.interp(t_slots, t_grid, s_grid)
    pos, tan = path(s_slots)
    vel = speed(s_slots)[:, None] * tan
    q, v, a = closed_loop_kinematics(pos[0], vel, dt)
    zeros = np.zeros(n)
    return Trajectory(algorithm=algorithm, scenario=scen, q_m=q, v_mps=v, a_mps2=a, p_b_W=zeros, p_u_W=zeros, zeta=zeros)
