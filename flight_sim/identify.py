"""Identification of an airframe's propulsion-power coefficients c1, c2 from trimmed flight.

The paper's model (Zeng & Zhang 2017 eq. (7); MODEL.md "Conventions") is, in steady level
flight and in a coordinated turn at bank ``phi``,

    P(v) = c1 v^3 + (c2 / v) n^2,    n^2 = 1 + a_n^2 / g^2 = 1 / cos^2(phi)       (1)

with ``c1 = rho S CD0 / 2`` [kg/m = W s^3/m^3] and ``c2 = 2 K W^2 / (rho S)``
[kg m^3/s^4 = W m/s] for a drag polar ``CD = CD0 + K CL^2``. (1) is linear in (c1, c2), so both
are least-squares fits (``numpy.linalg.lstsq``) of trimmed JSBSim flights:

- the **drag-power fit** (the airframe's aerodynamics): ``P_D = D V`` against ``v^3`` and
  ``n_L^2 / v``, where ``n_L = L / W`` is the lift the wing actually carries. For a polar airframe
  this recovers ``rho S CD0 / 2`` and ``2 K W^2 / (rho S)`` exactly; ``n_L`` differs from 1 in
  level flight because the thrust line, inclined by the angle of attack, carries
  ``T sin(alpha)`` of the weight (MODEL.md "What the energy model leaves out");
- the **thrust-power fit** (what the model, which knows only the speed, sees): thrust power
  ``P_T = T u_aero`` (the thrust vector dotted with the air-relative velocity, the definition
  of ``aircraft/systems/uav_energy_meter.xml``) against ``v^3`` and ``1 / v``. Its c1, c2 differ
  from the drag polar's by the installation effect above: reported, not tuned away.

Also measured: the stall speed ``V_s = sqrt(2 m g / (rho S CLmax))`` from the airframe's
declared ``uav/cl-max`` and JSBSim's weight and density, the lowest speed that still trims
(bisection), and a check of the turn term of (1): the induced-power factor measured in
coordinated-turn trims against ``1 / cos^2(phi)``.

The **electrical fit** (what the battery delivers, for mission energy budgets): at every level
and turn trim the motor's input power ``flight_sim.energy_meter.electrical_power_W(shaft, rpm)``
is fitted, by least squares over all trims, as

    P_el(v, n) = p0 + e1 v^3 + e2 n^2 / v,    n^2 = 1 + a_n^2 / g^2                   (2)

(``p0`` [W] the motor's speed-independent losses, e1 [kg/m], e2 [kg m^3/s^4] the propulsion
curve seen through the propeller and motor efficiency): :class:`ElectricalPowerModel`.

Where: trims sit at the scenario's default home (:class:`planner.scenario.Home`), 100 m above
its ground, in JSBSim's standard atmosphere; weight uses JSBSim's effective gravity there
(:meth:`flight_sim.jsbsim_boundary.JSBSimModel.effective_gravity_mps2`, 9.807 m/s^2), so the
same ``g`` enters the weight, the fit and the analytic comparison (MODEL.md: gravity depends on
latitude). JSBSim runs in a worker process (:func:`flight_sim.jsbsim_boundary.run_in_worker`),
so a broken model is a :class:`~flight_sim.jsbsim_boundary.FlightModelError`, not a crash.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import jsbsim
import numpy as np

from flight_sim.energy_meter import electrical_power_W
from flight_sim.jsbsim_boundary import (
    FT_TO_M,
    FTLBF_PER_S_TO_W,
    LBF_TO_N,
    MODELS_ROOT,
    FlightModelError,
    JSBSimModel,
    run_in_worker,
)
from planner.energy import PowerCoefficients
from planner.errors import InputError
from planner.scenario import Home

__all__ = [
    "DEFAULT_BANK_ANGLES_DEG",
    "DEFAULT_ALTITUDE_AGL_M",
    "TrimmedFlights",
    "TurnCheck",
    "Identification",
    "IdentificationError",
    "fit_power_curve",
    "ElectricalPowerModel",
    "fit_electrical_power",
    "identify",
]

DEFAULT_BANK_ANGLES_DEG: tuple[float, ...] = (15.0, 30.0, 45.0)
DEFAULT_ALTITUDE_AGL_M = 100.0
#: Level sweep from this multiple of the stall speed (a stall margin) ...
LOW_SPEED_FACTOR = 1.15
#: ... to this fraction of the fastest speed that trims with the throttle at most full.
HIGH_SPEED_FRACTION = 0.97
#: Default number of level-flight speeds (the issue asks for eight or more).
DEFAULT_SPEED_COUNT = 10
#: Coordinated turns are trimmed at this multiple of the stall speed (stall in a 45 deg turn is
#: at 1.19 V_s, in a 60 deg turn at 1.41 V_s).
TURN_SPEED_FACTOR = 1.6
#: Upper end of the search for the fastest trimmable speed, as a multiple of the stall speed.
MAX_SPEED_SEARCH_FACTOR = 5.0
#: JSBSim trim modes (FGTrim): full (6 DOF, wings level) and coordinated turn.
_TRIM_FULL = 1
_TRIM_TURN = 5


class IdentificationError(InputError):
    """The requested identification cannot be done (bad input, or points that do not trim)."""


@dataclass(frozen=True)
class TrimmedFlights:
    """Trimmed steady flights, one entry per point; every array has shape (n,).

    ``load_factor`` is the aerodynamic one, ``L / W`` (lift over weight, W = m g_eff);
    ``thrust_power_W = T u_aero``; ``drag_power_W = D V`` (D the aerodynamic drag, JSBSim's
    ``forces/fwx-aero-lbs``); ``shaft_power_W`` is the power the propeller absorbs;
    ``electrical_power_W`` the motor's input power for it (energy_meter.electrical_power_W).
    """

    airspeed_mps: np.ndarray
    bank_rad: np.ndarray
    alpha_rad: np.ndarray
    throttle: np.ndarray
    load_factor: np.ndarray
    thrust_N: np.ndarray
    drag_N: np.ndarray
    drag_power_W: np.ndarray
    thrust_power_W: np.ndarray
    shaft_power_W: np.ndarray
    electrical_power_W: np.ndarray

    def __len__(self) -> int:
        return int(self.airspeed_mps.shape[0])


@dataclass(frozen=True)
class TurnCheck:
    """The turn term of eq. (1): measured against predicted induced-power factor, shape (m,).

    ``factor_measured = (P_D,turn - c1 v^3) / (c2 / v)`` with the drag-power fit's c1, c2;
    ``factor_predicted = 1 / cos^2(phi) = 1 + a_n^2 / g^2`` (a_n = g tan(phi), the model's
    centripetal acceleration); ``load_factor_sq`` is the measured ``(L / W)^2``.
    """

    bank_deg: np.ndarray
    airspeed_mps: np.ndarray
    factor_measured: np.ndarray
    factor_predicted: np.ndarray
    load_factor_sq: np.ndarray

    @property
    def relative_error(self) -> np.ndarray:
        """``factor_measured / factor_predicted - 1`` per bank angle."""
        return self.factor_measured / self.factor_predicted - 1.0


@dataclass(frozen=True)
class ElectricalPowerModel:
    """Electrical (battery) power of steady flight, eq. (2) of the module docstring:
    ``P_el = p0_W + c1 v^3 + c2 n^2 / v`` [W] with v the airspeed [m/s] and n^2 = 1 + a_n^2/g^2;
    ``fit_rms_W`` the fit's RMS residual over the trims it came from. For speed changes, the
    airframe's ``mass_kg`` and its thrust-power fit ``P_T = thrust_c1 v^3 + thrust_c2 n^2 / v``
    (0: unknown), so that a kinetic energy change can be costed at ``P_el / P_T`` per joule of
    thrust work (:meth:`electrical_per_thrust`)."""

    p0_W: float
    c1: float
    c2: float
    fit_rms_W: float
    mass_kg: float = 0.0
    thrust_c1: float = 0.0
    thrust_c2: float = 0.0

    def thrust_power_W(self, airspeed_mps, load_factor_sq=1.0):
        """The thrust-power fit ``thrust_c1 v^3 + thrust_c2 n^2 / v`` [W] (0 when not known)."""
        v = np.asarray(airspeed_mps, dtype=float)
        p = self.thrust_c1 * v**3 + self.thrust_c2 * np.asarray(load_factor_sq, dtype=float) / v
        return float(p) if np.ndim(p) == 0 else p

    def electrical_per_thrust(self, airspeed_mps: float) -> float:
        """Electrical energy per joule of thrust work in level flight at ``airspeed_mps``:
        ``P_el(v) / P_T(v)`` [-] (motor and propeller losses together); 0 if P_T is not known."""
        pt = self.thrust_power_W(airspeed_mps)
        return float(self.power_W(airspeed_mps)) / pt if pt > 0 else 0.0

    def power_W(self, airspeed_mps, load_factor_sq=1.0):
        """Eq. (2) [W]; ``airspeed_mps`` > 0 (scalar or array), ``load_factor_sq`` = n^2 >= 1."""
        v = np.asarray(airspeed_mps, dtype=float)
        if np.any(~(v > 0)):
            raise IdentificationError(f"electrical power: airspeed_mps = {v.tolist()}; must be > 0")
        p = self.p0_W + self.c1 * v**3 + self.c2 * np.asarray(load_factor_sq, dtype=float) / v
        return float(p) if np.ndim(p) == 0 else p

    def to_summary(self) -> dict[str, float]:
        return {"p0_W": float(self.p0_W), "c1": float(self.c1), "c2": float(self.c2), "fit_rms_W": float(self.fit_rms_W)}


def fit_electrical_power(airspeed_mps: np.ndarray, load_factor_sq: np.ndarray, power_W: np.ndarray, *,
                         mass_kg: float = 0.0, thrust_c1: float = 0.0, thrust_c2: float = 0.0) -> ElectricalPowerModel:
    """Least-squares eq. (2) over trims: (n,) airspeeds [m/s], n^2 and electrical powers [W], n >= 3;
    ``mass_kg`` and the thrust fit are carried into the model (for speed changes)."""
    v, n2, p = (np.asarray(x, dtype=float) for x in (airspeed_mps, load_factor_sq, power_W))
    if v.ndim != 1 or not v.shape == n2.shape == p.shape or v.shape[0] < 3 or np.any(v <= 0) or not np.all(np.isfinite(p)):
        raise IdentificationError(f"fit_electrical_power: need >= 3 trims with positive speeds and finite powers; got v = {v.tolist()}, P = {p.tolist()}")
    a = np.column_stack([np.ones_like(v), v**3, n2 / v])
    coef, *_ = np.linalg.lstsq(a, p, rcond=None)
    rms = float(np.sqrt(np.mean((a @ coef - p) ** 2)))
    return ElectricalPowerModel(float(coef[0]), float(coef[1]), float(coef[2]), rms, float(mass_kg), float(thrust_c1),
                                float(thrust_c2))


@dataclass(frozen=True)
class Identification:
    """c1, c2 of an airframe identified from trimmed JSBSim flights (see the module docstring).

    Units: c1 in kg/m (W s^3/m^3), c2 in kg m^3/s^4 (W m/s), powers in W, speeds in m/s.
    ``c1, c2, fit_rms_W``: drag-power fit with the measured lift load factor (eq. (1)).
    ``thrust_c1, thrust_c2, thrust_fit_rms_W``: thrust-power fit against speed alone.
    ``drag_plain_c1, drag_plain_c2``: the drag-power fit against speed alone (n = 1), to show how
    much of the thrust fit's shift is the thrust's share of lift.
    ``analytic_c1, analytic_c2``: ``rho S CD0 / 2`` and ``2 K W^2 / (rho S)`` from the airframe's
    declared ``uav/cd0`` and ``uav/k-induced``, at the same density and gravity.
    ``stall_speed_mps``: ``sqrt(2 m g / (rho S CLmax))``; ``min_trim_speed_mps``: the lowest
    level speed that trims (bisection to ``0.05 m/s``). ``electrical``: eq. (2) fitted to the
    level and turn trims' electrical power (with n^2 = 1 / cos^2(bank), the model's a_n).
    """

    aircraft: str
    c1: float
    c2: float
    fit_rms_W: float
    stall_speed_mps: float
    min_trim_speed_mps: float
    thrust_c1: float
    thrust_c2: float
    thrust_fit_rms_W: float
    drag_plain_c1: float
    drag_plain_c2: float
    analytic_c1: float
    analytic_c2: float
    mass_kg: float
    gravity_mps2: float
    density_kg_m3: float
    altitude_msl_m: float
    level: TrimmedFlights
    turns: TrimmedFlights
    turn_check: TurnCheck
    electrical: ElectricalPowerModel

    @property
    def coefficients(self) -> PowerCoefficients:
        """The drag-power fit's c1, c2 (eq. (1)): what the identified prediction and the re-plan use."""
        return PowerCoefficients(self.c1, self.c2)

    def to_summary(self) -> dict[str, dict[str, float]]:
        """The CONTRACT.md summary parts: ``identified`` (drag-power fit), ``identified_thrust`` and
        ``identified_electrical`` (eq. (2): p0_W, c1, c2, fit_rms_W)."""
        return {
            "identified": {
                "c1": float(self.c1),
                "c2": float(self.c2),
                "fit_rms_W": float(self.fit_rms_W),
                "stall_speed_mps": float(self.stall_speed_mps),
            },
            "identified_thrust": {
                "c1": float(self.thrust_c1),
                "c2": float(self.thrust_c2),
                "fit_rms_W": float(self.thrust_fit_rms_W),
            },
            "identified_electrical": self.electrical.to_summary(),
        }


def fit_power_curve(
    airspeed_mps: np.ndarray, power_W: np.ndarray, load_factor: np.ndarray | None = None
) -> tuple[float, float, float]:
    """Least-squares ``(c1, c2, rms_W)`` of ``P = c1 v^3 + c2 n^2 / v`` (eq. (1)).

    ``airspeed_mps``, ``power_W`` and (optional, default 1) ``load_factor`` have shape (n,),
    n >= 2. Returns c1 [kg/m], c2 [kg m^3/s^4] and the RMS residual [W].
    """
    v = np.asarray(airspeed_mps, dtype=float)
    p = np.asarray(power_W, dtype=float)
    n = np.ones_like(v) if load_factor is None else np.asarray(load_factor, dtype=float)
    if v.ndim != 1 or v.shape != p.shape or v.shape != n.shape:
        raise IdentificationError(f"fit_power_curve: speeds, powers and load factors must be equal-length 1-D arrays; got shapes {v.shape}, {p.shape}, {n.shape}")
    if v.shape[0] < 2 or np.any(v <= 0) or not np.all(np.isfinite(p)):
        raise IdentificationError(f"fit_power_curve: need >= 2 points with positive speeds and finite powers; got v = {v.tolist()}, P = {p.tolist()}")
    a = np.column_stack([v**3, n**2 / v])
    (c1, c2), *_ = np.linalg.lstsq(a, p, rcond=None)
    rms = float(np.sqrt(np.mean((a @ np.array([c1, c2]) - p) ** 2)))
    return float(c1), float(c2), rms


# --------------------------------------------------------------------------------------------
# Worker side: everything below runs inside a JSBSim worker process.

_MEASURED = ("airspeed_mps", "bank_rad", "alpha_rad", "throttle", "load_factor", "thrust_N", "drag_N",
             "drag_power_W", "thrust_power_W", "shaft_power_W", "electrical_power_W")


class _Refused(Exception):
    """Raised inside the worker for an identification that cannot be done; sent back as text."""


class _Trimmer:
    """Trims one loaded airframe at a fixed place; returns measurements in SI units."""

    def __init__(self, aircraft: str, root: str, home: Home, altitude_agl_m: float) -> None:
        self.model = JSBSimModel(aircraft, root)
        self.home = home
        self.altitude_msl_m = home.alt_m + altitude_agl_m
        # Density and gravity at the trim altitude, as JSBSim computes them (a run_ic suffices).
        self._set_ic(20.0, 0.0)
        self.model.run_ic()
        self.density_kg_m3 = self.model.density_kg_m3()
        self.gravity_mps2 = self.model.effective_gravity_mps2()
        self.mass_kg = self.model.mass_kg()
        self.params = self.model.airframe_params()

    def _set_ic(self, airspeed_mps: float, bank_deg: float) -> None:
        m = self.model
        m.set_initial_conditions(self.home.lat_deg, self.home.lon_deg, self.altitude_msl_m, airspeed_mps, 0.0,
                                 terrain_alt_m=self.home.alt_m)
        m.set("ic/phi-deg", bank_deg)
        for cmd in ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm",
                    "fcs/pitch-trim-cmd-norm", "fcs/speedbrake-cmd-norm"):
            if m.has(cmd):
                m.set(cmd, 0.0)
        if m.has("ap/engaged"):
            m.set("ap/engaged", 0.0)

    def trim(self, airspeed_mps: float, bank_deg: float = 0.0) -> dict[str, float] | None:
        """Trim at ``airspeed_mps`` and ``bank_deg``; the measurements, or None if it does not trim."""
        m = self.model
        self._set_ic(airspeed_mps, bank_deg)
        m.run_ic()
        m.start_engines()
        try:
            m.trim(_TRIM_TURN if bank_deg != 0.0 else _TRIM_FULL)
        except jsbsim.TrimFailureError:  # no steady flight here; any other error propagates
            return None
        v = m.get("velocities/vt-fps") * FT_TO_M
        thrust = m.get("propulsion/engine[0]/thrust-lbs") * LBF_TO_N
        drag = m.get("forces/fwx-aero-lbs") * LBF_TO_N  # positive: JSBSim reports drag as +x wind force
        lift = m.get("forces/fwz-aero-lbs") * LBF_TO_N
        u_aero = m.get("velocities/u-aero-fps") * FT_TO_M
        values = {
            "airspeed_mps": v,
            "bank_rad": math.radians(m.get("attitude/phi-deg")),
            "alpha_rad": m.get("aero/alpha-rad"),
            "throttle": m.get("fcs/throttle-cmd-norm"),
            "load_factor": lift / (self.mass_kg * self.gravity_mps2),
            "thrust_N": thrust,
            "drag_N": drag,
            "drag_power_W": drag * v,
            "thrust_power_W": thrust * u_aero,
            "shaft_power_W": m.get("propulsion/engine[0]/propeller-power-ftlbps") * FTLBF_PER_S_TO_W,
        }
        values["electrical_power_W"] = float(electrical_power_W(values["shaft_power_W"], m.get("propulsion/engine[0]/propeller-rpm"),
                                                                self.params))
        if not all(math.isfinite(x) for x in values.values()):
            raise FlightModelError(f"aircraft '{m.aircraft}': trim at {airspeed_mps:.2f} m/s, bank {bank_deg:.0f} deg "
                                   f"reported success but gave non-finite values {values}")
        if values["throttle"] > 1.0 + 1e-6:
            return None
        return values

    def bisect(self, ok_mps: float, bad_mps: float, tol_mps: float) -> float:
        """The boundary between a speed that trims (``ok_mps``) and one that does not."""
        while abs(bad_mps - ok_mps) > tol_mps:
            mid = 0.5 * (ok_mps + bad_mps)
            if self.trim(mid) is None:
                bad_mps = mid
            else:
                ok_mps = mid
        return ok_mps


def _identify_worker(*args: Any) -> dict[str, Any]:
    """Worker entry point: the identification's raw numbers, or ``{"refused": message}``."""
    try:
        return _identify_points(*args)
    except _Refused as exc:
        return {"refused": str(exc)}


def _identify_points(aircraft: str, root: str, home: Home, altitude_agl_m: float,
                     speeds_mps: Sequence[float] | None, bank_angles_deg: Sequence[float],
                     turn_speed_mps: float | None, speed_count: int) -> dict[str, Any]:
    t = _Trimmer(aircraft, root, home, altitude_agl_m)
    p = t.params
    v_stall = p.stall_speed_mps(t.density_kg_m3, t.gravity_mps2)
    v_low = LOW_SPEED_FACTOR * v_stall

    # Lowest speed that trims: bisection between well below the stall speed and the sweep's start.
    if t.trim(v_low) is None:
        raise _Refused(f"aircraft '{aircraft}': does not trim in level flight at {v_low:.2f} m/s "
                                  f"({LOW_SPEED_FACTOR} x the stall speed {v_stall:.2f} m/s from uav/cl-max = {p.cl_max})")
    v_floor = 0.5 * v_stall
    min_trim = v_floor if t.trim(v_floor) is not None else t.bisect(v_low, v_floor, 0.05)

    if speeds_mps is None:
        v_cap = MAX_SPEED_SEARCH_FACTOR * v_stall
        v_max = v_cap if t.trim(v_cap) is not None else t.bisect(v_low, v_cap, 0.1)
        v_high = HIGH_SPEED_FRACTION * v_max
        if v_high <= v_low * 1.2:
            raise _Refused(f"aircraft '{aircraft}': level flight trims only between {v_low:.2f} and {v_max:.2f} m/s; too narrow an envelope to fit c1, c2")
        speeds = np.linspace(v_low, v_high, speed_count)
    else:
        speeds = np.asarray(speeds_mps, dtype=float)

    level, failed = [], []
    for v in speeds:
        r = t.trim(float(v))
        (failed if r is None else level).append(float(v) if r is None else r)
    if failed:
        raise _Refused(f"aircraft '{aircraft}': level flight does not trim at {', '.join(f'{v:.2f}' for v in failed)} m/s "
                                  f"(stall speed {v_stall:.2f} m/s, lowest trim {min_trim:.2f} m/s); choose speeds inside the envelope")

    v_turn = TURN_SPEED_FACTOR * v_stall if turn_speed_mps is None else float(turn_speed_mps)
    turns, failed = [], []
    for phi in bank_angles_deg:
        r = t.trim(v_turn, float(phi))
        (failed if r is None else turns).append(float(phi) if r is None else r)
    if failed:
        raise _Refused(f"aircraft '{aircraft}': coordinated turn does not trim at {v_turn:.2f} m/s with bank "
                                  f"{', '.join(f'{phi:.0f}' for phi in failed)} deg")

    analytic = p.power_coefficients(t.density_kg_m3, t.gravity_mps2)
    return {
        "level": {k: [r[k] for r in level] for k in _MEASURED},
        "turns": {k: [r[k] for r in turns] for k in _MEASURED},
        "turn_bank_deg": [float(phi) for phi in bank_angles_deg],
        "stall_speed_mps": v_stall,
        "min_trim_speed_mps": min_trim,
        "analytic_c1": analytic.c1_kg_per_m,
        "analytic_c2": analytic.c2_kg_m3_per_s4,
        "mass_kg": t.mass_kg,
        "gravity_mps2": t.gravity_mps2,
        "density_kg_m3": t.density_kg_m3,
        "altitude_msl_m": t.altitude_msl_m,
    }


# --------------------------------------------------------------------------------------------
def _flights(d: dict[str, list[float]]) -> TrimmedFlights:
    return TrimmedFlights(**{k: np.asarray(d[k], dtype=float) for k in _MEASURED})


def identify(
    aircraft: str,
    *,
    speeds_mps: Sequence[float] | None = None,
    bank_angles_deg: Sequence[float] = DEFAULT_BANK_ANGLES_DEG,
    turn_speed_mps: float | None = None,
    speed_count: int = DEFAULT_SPEED_COUNT,
    home: Home = Home(),
    altitude_agl_m: float = DEFAULT_ALTITUDE_AGL_M,
    root: str | Path = MODELS_ROOT,
    timeout_s: float = 300.0,
) -> Identification:
    """Identify c1, c2 of ``aircraft`` (``root/aircraft/NAME/NAME.xml``) from trimmed JSBSim flight.

    ``speeds_mps``: level-flight speeds [m/s]; by default ``speed_count`` (>= 8) speeds evenly
    from 1.15 x the stall speed to 0.97 x the fastest speed that trims. ``bank_angles_deg``:
    coordinated turns (JSBSim's turn trim) at ``turn_speed_mps`` (default 1.6 x the stall speed).
    Trims are at ``home`` (ground at ``home.alt_m``) and ``altitude_agl_m`` above it.
    Returns an :class:`Identification` (eq. (1) of the module docstring). Raises
    :class:`IdentificationError` for bad input or points that do not trim, and
    :class:`~flight_sim.jsbsim_boundary.FlightModelError` if the model will not load or run.
    """
    if speeds_mps is not None:
        speeds = [float(v) for v in speeds_mps]
        if len(speeds) < 2 or any(not math.isfinite(v) or v <= 0 for v in speeds):
            raise IdentificationError(f"identify: speeds_mps must hold >= 2 positive finite speeds; got {list(speeds_mps)}")
        speeds_arg: list[float] | None = speeds
    else:
        speeds_arg = None
        if speed_count < 8:
            raise IdentificationError(f"identify: speed_count = {speed_count}; the fit needs at least 8 level speeds")
    banks = [float(b) for b in bank_angles_deg]
    if any(not (0.0 < b < 80.0) for b in banks):
        raise IdentificationError(f"identify: bank_angles_deg must lie in (0, 80) deg; got {list(bank_angles_deg)}")
    if not (altitude_agl_m > 0):
        raise IdentificationError(f"identify: altitude_agl_m = {altitude_agl_m}; must be > 0 (the ground is at home.alt_m)")

    raw = run_in_worker(_identify_worker, aircraft, str(root), home, float(altitude_agl_m), speeds_arg, banks,
                        turn_speed_mps, int(speed_count), timeout_s=timeout_s)
    if "refused" in raw:
        raise IdentificationError(raw["refused"])
    level, turns = _flights(raw["level"]), _flights(raw["turns"])

    c1, c2, rms = fit_power_curve(level.airspeed_mps, level.drag_power_W, level.load_factor)
    tc1, tc2, trms = fit_power_curve(level.airspeed_mps, level.thrust_power_W)
    pc1, pc2, _ = fit_power_curve(level.airspeed_mps, level.drag_power_W)

    v = turns.airspeed_mps
    check = TurnCheck(
        bank_deg=np.asarray(raw["turn_bank_deg"], dtype=float),
        airspeed_mps=v,
        factor_measured=(turns.drag_power_W - c1 * v**3) / (c2 / v),
        factor_predicted=1.0 / np.cos(turns.bank_rad) ** 2,
        load_factor_sq=turns.load_factor**2,
    )
    both = [np.concatenate([level.airspeed_mps, turns.airspeed_mps]),
            np.concatenate([np.ones(len(level)), 1.0 / np.cos(turns.bank_rad) ** 2]),
            np.concatenate([level.electrical_power_W, turns.electrical_power_W])]
    return Identification(
        aircraft=aircraft, c1=c1, c2=c2, fit_rms_W=rms,
        stall_speed_mps=float(raw["stall_speed_mps"]), min_trim_speed_mps=float(raw["min_trim_speed_mps"]),
        thrust_c1=tc1, thrust_c2=tc2, thrust_fit_rms_W=trms, drag_plain_c1=pc1, drag_plain_c2=pc2,
        analytic_c1=float(raw["analytic_c1"]), analytic_c2=float(raw["analytic_c2"]),
        mass_kg=float(raw["mass_kg"]), gravity_mps2=float(raw["gravity_mps2"]),
        density_kg_m3=float(raw["density_kg_m3"]), altitude_msl_m=float(raw["altitude_msl_m"]),
        level=level, turns=turns, turn_check=check, electrical=fit_electrical_power(*both, mass_kg=float(raw["mass_kg"]), thrust_c1=tc1, thrust_c2=tc2),
    )
