"""c1, c2 identified from a flight log itself (issue 8, "The calibration loop").

The paper's propulsion model (Zeng & Zhang 2017 eq. (7); MODEL.md "Conventions") holds for
the power the airframe's drag takes. The work-energy theorem in the air-mass frame (still or
steady wind) turns the *measured thrust power* of any flight, steady or not, into that drag
power by removing the kinetic and potential power:

    P_T(t) - d/dt(m V^2 / 2) - m g dh/dt = c1 V^3 + (c2 / V) (1 + a_n^2 / g^2)       (1)

with ``V`` the airspeed [m/s] (the logged air-relative speed, so wind does not enter) and
``h`` the altitude [m]. (1) is linear in (c1, c2). Differentiating the logged speed and altitude
would amplify their noise, so (1) is integrated over short windows ``[t_a, t_b]`` of the log
(default :data:`DEFAULT_WINDOW_S`), where the kinetic and potential terms are *exact* differences
of the logged end values:

    (int P_T dt - m (V_b^2 - V_a^2) / 2 - m g (h_b - h_a)) / T
        = c1 <V^3> + c2 <(1 + a_n^2/g^2) / V>,          T = t_b - t_a                   (2)

``<.>`` the window mean (trapezoid rule on the log's samples, as ``int P_T dt``). One row of
(2) per window; weighted (by ``T``) linear least squares gives c1 [kg/m] and c2 [kg m^3/s^4].

Normal acceleration: ``1 + a_n^2/g^2`` is the squared load factor ``n^2``, the lift the wing
carries over the weight. It is taken from the track, as the part of the specific force normal to
the flight path:

    n^2 g^2 = |f|^2 - f_par^2,   f = dv/dt - g_vec,   f_par = dV/dt + g (-v_d) / V          (4)

with ``v`` the logged ground velocity (north, east, down), ``g_vec = (0, 0, g)`` and ``f_par``
the specific force along the air-relative path (the airspeed's rate and the climb's share of
gravity); ``dv/dt`` and ``dV/dt`` by centred differences over +-:data:`DIFF_HALF_S`. In level
flight (4) is ``1 + a_n^2/g^2`` with ``a_n`` the centripetal acceleration; it also counts the
pull-ups and the slow build-up of lift in a turn entry. It needs no wind estimate: in a steady
wind the ground and air accelerations are equal. On the JSBSim racetrack of tests/test_log_fit.py
(20 to 36 m/s, the autopilot's bank overshooting to over 50 deg in the turn entries) the logged
drag power per sample meets the drag polar's c1, c2 to about 1 W RMS with (4) and to about 55 W
with the bank (``a_n = g tan(roll)``: a steady coordinated turn, which the autopilot does not
fly); the test checks the ratio. A log without ground velocities falls back to the bank angle
(and says so in ``model``).

The drag polar (a simulator's log, with thrust ``T`` and angle of attack ``alpha``): ``m f``
normal to the path is the lift plus the thrust's share ``T sin(alpha)`` (the thrust line is the
body axis), so (1) with (4) is the airframe's power curve *as the planner's model sees it* (the
calibration's quantity), installation effect included, while

    (int P_T dt - Delta(m V^2/2) - Delta(m g h)) / T = c1 <V^3> + c2 <n_L^2 / V>,
    n_L = n - T sin(alpha) / (m g)                                                         (5)

is the drag polar itself (``rho S CD0 / 2`` and ``2 K W^2 / (rho S)``), to compare with the
trimmed drag-power fit of :mod:`flight_sim.identify`. The two differ where the thrust carries
weight: at high alpha (slow flight) and with much thrust (accelerating).

The electrical fit (a log with electrical power, or battery voltage and current): the motor and
propeller turn electrical power into thrust power with an efficiency ``eta``, plus a constant
draw ``p0`` (avionics, no-load motor current), so

    <P_el> = p0 + c1' <V^3> + c2' <(1 + a_n^2/g^2) / V> + k (Delta(m V^2/2) + Delta(m g h)) / T   (3)

with ``c1' = c1 / eta``, ``c2' = c2 / eta`` (the efficiency absorbed into the coefficients: the
``electrical`` c1, c2 are electrical-power coefficients) and ``k = 1 / eta`` fitted (reported
as ``eta`` in the model line). ``eta`` in truth varies with advance ratio and load
(MODEL.md "What the energy model leaves out"), so (3) is a looser fit than (1).

Samples the model cannot use are dropped before windows are cut (each counted once, under the
first reason that applies): non-finite values; airspeed below :data:`AIRSPEED_FLOOR_MPS` (on
the ground, taking off; ``c2/V`` diverges); bank beyond :data:`BANK_LIMIT_DEG` (beyond the
coordinated-turn model's range); speed brake deployed (drag the model has no term for; a log
with a ``brake`` column); throttle closed (a glide: the propeller windmills, the brake is often
out, and the motor's efficiency means nothing; a log with a throttle). Windows never span a
dropped sample or a gap in the log (an interval over :data:`GAP_FACTOR` x the median one).

Braking: a sample whose required thrust power (the fitted drag power ``c1 V^3 + c2 n^2 / V``
plus the kinetic and potential power, by centred differences over +-:data:`BRAKING_DIFF_HALF_S`;
for the electrical fit the same with its c1, c2 and ``k``) is negative sheds energy faster than
the drag alone can: a brake, flaps or a windmilling propeller the log does not show (a tlog
carries no brake), which neither (1) nor (3) describes (MODEL.md "Planning without free
braking"). Such samples are dropped (``braking``) and the windows cut again: first with the fit
of the windows that gain or hold energy, then with the fit between the braking samples, until
they stop changing. The thrust fit decides when the log has thrust power, else the electrical one.

Uncertainty: 95 % percentile intervals of c1, c2 from a moving-block bootstrap over the windows
(blocks of :data:`DEFAULT_BLOCK_S` of consecutive windows, since neighbouring windows are
correlated; :data:`DEFAULT_BOOTSTRAP` replicates; seeded, so a fit is reproducible).

Curve against data (``bins``): steady, near-level samples (bank below
:data:`STEADY_BANK_DEG`, ``|dV/dt|`` below :data:`STEADY_ACCEL_MPS2`, ``|dh/dt|`` below
:data:`STEADY_CLIMB_MPS`, centred differences over 1 s) in 1 m/s airspeed bins: the median
airspeed, the median measured power less its (small) kinetic and potential share (per sample,
centred differences over +-:data:`BRAKING_DIFF_HALF_S`, times the fitted ``1/eta`` for the
electrical fit), the median model power ``p0 + c1 V^3 + c2 n^2 / V`` on the same samples, and
the sample count (bins of at least :data:`BIN_MIN_SAMPLES`).

Gravity: the caller's (a uavrelay run's scenario ``g_mps2``), else :data:`DEFAULT_GRAVITY_MPS2`
= 9.81 m/s^2, the presets' value (MODEL.md: where JSBSim's gravity is 9.81); it only scales the
potential term and ``a_n``.

Readers: :func:`read_parquet_series` (a uavrelay flight.parquet, or any Parquet with its column
names), :func:`flight_log_series` (a FlightLog in memory); a MAVLink ``.tlog`` is read by :mod:`mavlink_bridge.tlog_reader` into the same
:class:`LogSeries`. (uavrelay.pipeline.run_mass finds the mass of a log in a uavrelay run directory.) numpy,
pyarrow for Parquet and planner.scenario: no JSBSim, no MAVLink here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from planner.errors import InputError

__all__ = [
    "AIRSPEED_FLOOR_MPS", "BANK_LIMIT_DEG", "DEFAULT_GRAVITY_MPS2", "DEFAULT_WINDOW_S", "DEFAULT_BLOCK_S",
    "DEFAULT_BOOTSTRAP", "MIN_WINDOWS",
    "LogFitError", "LogSeries", "PowerFit", "LogFit",
    "read_parquet_series", "flight_log_series", "usable_samples", "load_factor_sq", "fit_log",
]

AIRSPEED_FLOOR_MPS = 5.0
"""Samples slower than this are on the ground or taking off [m/s]."""
BANK_LIMIT_DEG = 60.0
"""Samples banked beyond this are outside the coordinated-turn model's range [deg]."""
THROTTLE_OFF = 0.02
"""A throttle (0..1) below this is a closed throttle: a glide."""
BRAKE_ON = 0.01
"""A speed brake (0..1) above this is deployed."""
GAP_FACTOR = 3.0
"""A sample interval over this multiple of the median interval is a gap in the log."""
EDGE_S = 0.5
"""A run of usable samples loses this much at an end next to a dropped sample or a gap [s]."""
DIFF_HALF_S = 0.1
"""Half-span of the centred differences of eq. (4) [s] (at least one sample interval is used)."""
DEFAULT_GRAVITY_MPS2 = 9.81
DEFAULT_WINDOW_S = 2.0
DEFAULT_BLOCK_S = 10.0
DEFAULT_BOOTSTRAP = 400
DEFAULT_SEED = 0
MIN_WINDOWS = 10
"""Fewer usable windows than this is too few samples to fit (and to bootstrap)."""
MAX_CONDITION = 1e8
"""A column-scaled design matrix worse conditioned than this cannot separate the coefficients."""
STEADY_BANK_DEG = 10.0
STEADY_ACCEL_MPS2 = 0.3
STEADY_CLIMB_MPS = 0.5
BIN_MIN_SAMPLES = 5
BRAKING_PASSES = 10
BRAKING_DIFF_HALF_S = 0.5
"""Half-span of the centred differences of the per-sample kinetic and potential power [s]."""

_DROP_REASONS = ("nonfinite", "slow", "bank", "brake", "throttle_off", "run_edges", "braking")


class LogFitError(InputError):
    """A log lacks what the fit needs (a field, enough usable samples) or cannot be read."""


def _frozen(a: Any, name: str, n: int | None) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        raise LogFitError(f"log series '{name}': shape {arr.shape}, expected ({n if n is not None else 'n'},)")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class LogSeries:
    """A flight log reduced to what the fit needs, on one time base; every array has shape (n,).

    ``t_s`` strictly increasing [s]; ``airspeed_mps`` [m/s]; ``alt_m`` any altitude [m] (only its
    changes matter); ``roll_rad`` bank [rad]; ``vn_mps, ve_mps, vd_mps`` the ground velocity
    north, east, down [m/s]; ``thrust_power_W`` and ``electrical_power_W`` [W], ``throttle`` and
    ``brake`` (0..1); ``thrust_N`` [N] and ``alpha_rad`` [rad] (a simulator's log: for the drag
    polar, eq. (5)); the optional ones are None when the log does not have them. ``file``: where it
    came from; ``format``: "parquet" or "tlog"; ``fields``: (quantity, field of the file) pairs,
    what was read for each quantity.
    """

    file: str
    format: str
    t_s: np.ndarray
    airspeed_mps: np.ndarray
    alt_m: np.ndarray
    roll_rad: np.ndarray
    vn_mps: np.ndarray | None = None
    ve_mps: np.ndarray | None = None
    vd_mps: np.ndarray | None = None
    thrust_power_W: np.ndarray | None = None
    electrical_power_W: np.ndarray | None = None
    throttle: np.ndarray | None = None
    brake: np.ndarray | None = None
    thrust_N: np.ndarray | None = None
    alpha_rad: np.ndarray | None = None
    fields: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        t = _frozen(self.t_s, "t_s", None)
        object.__setattr__(self, "t_s", t)
        n = t.shape[0]
        if n and not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            raise LogFitError(f"{self.file}: time stamps are not finite and strictly increasing")
        for name in ("airspeed_mps", "alt_m", "roll_rad", "vn_mps", "ve_mps", "vd_mps", "thrust_power_W",
                     "electrical_power_W", "throttle", "brake", "thrust_N", "alpha_rad"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _frozen(value, name, n))
        object.__setattr__(self, "fields", tuple((str(k), str(v)) for k, v in self.fields))
        given = [v is not None for v in (self.vn_mps, self.ve_mps, self.vd_mps)]
        if any(given) and not all(given):
            raise LogFitError(f"{self.file}: ground velocity needs all of vn_mps, ve_mps, vd_mps (or none)")

    @property
    def has_velocity(self) -> bool:
        return self.vn_mps is not None

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


@dataclass(frozen=True)
class PowerFit:
    """One fitted power model (eq. (2) thrust, or eq. (3) electrical), in SI units.

    ``c1`` [kg/m], ``c2`` [kg m^3/s^4], ``p0_W`` (0 for thrust), ``energy_factor`` the fitted
    ``k = 1/eta`` of eq. (3) (1 for thrust: eq. (1) is exact); ``fit_rms_W`` the RMS of the
    window residuals; ``mean_measured_W`` and ``mean_predicted_W`` the time means over the used
    windows of the logged power and of the model (kinetic and potential power included);
    ``c1_ci95``, ``c2_ci95`` the bootstrap intervals; ``model`` one line; ``bins`` rows
    ``(airspeed_mps, measured_median_W, predicted_W, samples)``.
    """

    c1: float
    c2: float
    p0_W: float
    energy_factor: float
    fit_rms_W: float
    mean_measured_W: float
    mean_predicted_W: float
    c1_ci95: tuple[float, float]
    c2_ci95: tuple[float, float]
    model: str
    bins: tuple[tuple[float, float, float, int], ...]

    def as_dict(self) -> dict[str, Any]:
        """CONTRACT.md "Log identification output": one of ``thrust`` / ``electrical``."""
        return {
            "c1": self.c1, "c2": self.c2, "p0_W": self.p0_W, "fit_rms_W": self.fit_rms_W,
            "mean_measured_W": self.mean_measured_W, "mean_predicted_W": self.mean_predicted_W,
            "c1_ci95": list(self.c1_ci95), "c2_ci95": list(self.c2_ci95), "model": self.model,
            "bins": [[float(v), float(m), float(p), int(k)] for v, m, p, k in self.bins],
        }


@dataclass(frozen=True)
class LogFit:
    """The log fit: where the data came from, what was kept, and the thrust, electrical and drag
    polar fits (each None when the log lacks what it needs). ``dropped`` maps each reason of the
    module docstring to its sample count."""

    file: str
    format: str
    samples_used: int
    samples_total: int
    windows: int
    window_s: float
    dropped: dict[str, int]
    fields: tuple[tuple[str, str], ...]
    mass_kg: float
    gravity_mps2: float
    mass_source: str
    thrust: PowerFit | None
    electrical: PowerFit | None
    drag: PowerFit | None = None

    def as_dict(self) -> dict[str, Any]:
        """The JSON of ``uavrelay identify --log`` (CONTRACT.md "Log identification output")."""
        out: dict[str, Any] = {
            "source": {
                "file": self.file, "format": self.format,
                "samples_used": self.samples_used, "samples_total": self.samples_total,
                "fields": dict(self.fields),
                "dropped": dict(self.dropped), "windows": self.windows, "window_s": self.window_s,
                "mass_kg": self.mass_kg, "mass_source": self.mass_source, "gravity_mps2": self.gravity_mps2,
            },
        }
        if self.thrust is not None:
            out["thrust"] = self.thrust.as_dict()
        if self.electrical is not None:
            out["electrical"] = self.electrical.as_dict()
        if self.drag is not None:
            out["drag"] = self.drag.as_dict()
        return out

    def summary_lines(self) -> list[str]:
        """A short human summary (what the CLI prints)."""
        dropped = ", ".join(f"{n} {reason.replace('_', ' ')}" for reason, n in self.dropped.items() if n) or "none"
        lines = [f"{self.file} ({self.format}): {self.samples_used} of {self.samples_total} samples used in "
                 f"{self.windows} windows of {self.window_s:g} s (dropped: {dropped}); "
                 f"mass {self.mass_kg:.3f} kg ({self.mass_source}), g {self.gravity_mps2:.4f} m/s^2"]
        for name, f in (("thrust", self.thrust), ("electrical", self.electrical), ("drag polar", self.drag)):
            if f is None:
                continue
            line = (f"  {name:11s} c1 = {f.c1:.5g} kg/m [{f.c1_ci95[0]:.5g}, {f.c1_ci95[1]:.5g}]   "
                    f"c2 = {f.c2:.5g} kg m^3/s^4 [{f.c2_ci95[0]:.5g}, {f.c2_ci95[1]:.5g}]")
            if name == "electrical":
                line += f"   p0 = {f.p0_W:.4g} W, eta = {1.0 / f.energy_factor:.3f}" if f.energy_factor > 0 else f"   p0 = {f.p0_W:.4g} W"
            line += (f"   rms {f.fit_rms_W:.3g} W, mean {f.mean_measured_W:.4g} W measured / "
                     f"{f.mean_predicted_W:.4g} W modelled")
            lines.append(line)
        return lines


# -- reading --------------------------------------------------------------------------------------
_PARQUET_REQUIRED = (("time", "t_s"), ("airspeed", "airspeed_mps"), ("altitude", "alt_m"), ("roll", "roll_rad"))
_PARQUET_OPTIONAL = (("velocity", "vn_mps"), ("velocity", "ve_mps"), ("velocity", "vd_mps"),
                     ("thrust_power", "thrust_power_W"), ("electrical_power", "electrical_power_W"),
                     ("throttle", "throttle"), ("brake", "brake"), ("thrust", "thrust_N"), ("alpha", "alpha_rad"))


def read_parquet_series(path: str | Path) -> LogSeries:
    """The fit's series from a Parquet flight log with CONTRACT.md's column names.

    Needs ``t_s, airspeed_mps, alt_m, roll_rad`` and at least one of ``thrust_power_W``,
    ``electrical_power_W``; uses ``vn_mps, ve_mps, vd_mps`` (all three), ``throttle``, ``brake``,
    ``thrust_N`` and ``alpha_rad`` when present. Raises
    :class:`LogFitError` naming a missing column, or for a file that is not readable Parquet.
    """
    import pyarrow as pa

    from .flight_log import read_parquet_table

    p = Path(path)
    table = read_parquet_table(p, LogFitError)
    def col(name: str) -> np.ndarray:
        try:
            return table.column(name).to_numpy(zero_copy_only=False).astype(float)
        except (pa.ArrowException, TypeError, ValueError) as exc:
            raise LogFitError(f"flight log '{p}': column '{name}' is not numeric ({exc})") from None

    return _series_from_columns(f"flight log '{p}'", str(p), "parquet", set(table.column_names), col)


def flight_log_series(log: Any, file: str = "flight log") -> LogSeries:
    """The fit's series of an in-memory :class:`flight_sim.flight_log.FlightLog` (a JSBSim flight
    just flown, e.g. by the calibration loop); ``file`` names it in the output."""
    from .flight_log import COLUMNS

    return _series_from_columns(file, file, "parquet", set(COLUMNS), lambda name: np.asarray(getattr(log, name), float))


def _series_from_columns(where: str, file: str, fmt: str, names: set[str], col) -> LogSeries:
    """A LogSeries from the columns ``names`` (CONTRACT.md names) read by ``col(name)``; a
    missing required column is a :class:`LogFitError` naming it."""
    for _, c in _PARQUET_REQUIRED:
        if c not in names:
            raise LogFitError(f"{where}: missing field '{c}' (the log fit needs "
                              f"{', '.join(c for _, c in _PARQUET_REQUIRED)})")
    if "thrust_power_W" not in names and "electrical_power_W" not in names:
        raise LogFitError(f"{where}: missing field 'thrust_power_W' (or 'electrical_power_W'): "
                          "the log fit needs a measured power")
    if not {"vn_mps", "ve_mps", "vd_mps"} <= names:
        names = names - {"vn_mps", "ve_mps", "vd_mps"}
    values = {c: col(c) for _, c in _PARQUET_REQUIRED + _PARQUET_OPTIONAL if c in names}
    fields: dict[str, str] = {}
    for quantity, c in _PARQUET_REQUIRED[1:] + _PARQUET_OPTIONAL:
        if c in names:
            fields[quantity] = f"{fields[quantity]}/{c}" if quantity in fields else c
    return LogSeries(
        file=file, format=fmt, t_s=values["t_s"], airspeed_mps=values["airspeed_mps"], alt_m=values["alt_m"],
        roll_rad=values["roll_rad"], vn_mps=values.get("vn_mps"), ve_mps=values.get("ve_mps"),
        vd_mps=values.get("vd_mps"), thrust_power_W=values.get("thrust_power_W"),
        electrical_power_W=values.get("electrical_power_W"), throttle=values.get("throttle"),
        brake=values.get("brake"), thrust_N=values.get("thrust_N"), alpha_rad=values.get("alpha_rad"),
        fields=tuple(fields.items()),
    )


# -- the fit --------------------------------------------------------------------------------------
def usable_samples(series: LogSeries) -> tuple[np.ndarray, dict[str, int]]:
    """Which samples the model can use (module docstring), and how many each reason dropped.

    Returns a bool array (n,) and ``{reason: count}`` (each sample under its first reason;
    ``run_edges``, the usable samples no window holds (run ends, runs shorter than a window), is
    counted by :func:`fit_log`, 0 here).
    """
    s = series
    finite = np.isfinite(s.airspeed_mps) & np.isfinite(s.alt_m) & np.isfinite(s.roll_rad)
    for p in (s.thrust_power_W, s.electrical_power_W, s.vn_mps, s.ve_mps, s.vd_mps, s.thrust_N, s.alpha_rad):
        if p is not None:
            finite &= np.isfinite(p)
    tests = [
        ("nonfinite", ~finite),
        ("slow", ~(s.airspeed_mps >= AIRSPEED_FLOOR_MPS)),
        ("bank", ~(np.abs(s.roll_rad) <= math.radians(BANK_LIMIT_DEG))),
        ("brake", (s.brake > BRAKE_ON) if s.brake is not None else np.zeros(len(s), bool)),
        ("throttle_off", (s.throttle < THROTTLE_OFF) if s.throttle is not None else np.zeros(len(s), bool)),
    ]
    keep = np.ones(len(s), dtype=bool)
    dropped = dict.fromkeys(_DROP_REASONS, 0)
    for reason, bad in tests:
        hit = keep & bad
        dropped[reason] = int(hit.sum())
        keep &= ~hit
    return keep, dropped


def _windows(t: np.ndarray, keep: np.ndarray, window_s: float) -> list[tuple[int, int]]:
    """Windows ``(a, b)`` (sample indices, inclusive) tiling each run of usable samples.

    A run is a stretch of kept samples with no gap (an interval over GAP_FACTOR x the median
    interval), less EDGE_S at each end that borders a dropped sample or a gap (a transient: the
    brake retracting, the throttle opening, a slower stream's sample still from the other side).
    A run of duration D >= window_s is cut into floor(D / window_s) windows of equal duration
    (boundaries at the nearest samples); a shorter run is not used.
    """
    if len(t) < 2:
        return []
    dt = np.diff(t)
    gap = dt > GAP_FACTOR * float(np.median(dt))
    # an interval i -> i+1 is usable when both ends are kept and it is not a gap
    ok = keep[:-1] & keep[1:] & ~gap
    out: list[tuple[int, int]] = []
    i, n = 0, len(ok)
    while i < n:
        if not ok[i]:
            i += 1
            continue
        j = i
        while j < n and ok[j]:
            j += 1
        a, b = i, j                       # samples a..b, intervals a..b-1 usable
        if a > 0:
            a = int(np.searchsorted(t, t[a] + EDGE_S - 1e-9))
        if b < n:
            b = int(np.searchsorted(t, t[b] - EDGE_S + 1e-9, side="right")) - 1
        i = j
        if b <= a:
            continue
        duration = t[b] - t[a]
        k = int(math.floor(duration / window_s + 1e-9))
        if k >= 1:
            targets = t[a] + duration * np.arange(k + 1) / k
            idx = np.clip(np.rint(np.interp(targets, t[a:b + 1], np.arange(a, b + 1))).astype(int), a, b)
            idx[0], idx[-1] = a, b
            for lo, hi in zip(idx[:-1], idx[1:]):
                if hi > lo:
                    out.append((int(lo), int(hi)))
    return out


def _cumulative(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Running trapezoid integral of ``f`` over ``t`` (0 at the first sample)."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])


def _solve(a: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted least squares ``a x ~ y`` with weights ``w`` (columns scaled for conditioning)."""
    sw = np.sqrt(w)
    aw = a * sw[:, None]
    scale = np.sqrt(np.mean(aw**2, axis=0))
    scale[scale == 0] = 1.0
    x, *_ = np.linalg.lstsq(aw / scale, y * sw, rcond=None)
    return x / scale


def _bootstrap(a: np.ndarray, y: np.ndarray, w: np.ndarray, block: int, replicates: int, seed: int) -> np.ndarray:
    """Moving-block bootstrap of :func:`_solve`: an array (replicates, columns)."""
    n = a.shape[0]
    block = max(1, min(block, n // 4 if n >= 8 else 1))
    starts_max = n - block + 1
    blocks_needed = int(math.ceil(n / block))
    rng = np.random.default_rng(seed)
    out = np.empty((replicates, a.shape[1]))
    offsets = np.arange(block)
    for r in range(replicates):
        starts = rng.integers(0, starts_max, size=blocks_needed)
        idx = (starts[:, None] + offsets[None, :]).ravel()[:n]
        out[r] = _solve(a[idx], y[idx], w[idx])
    return out


def _ci(samples: np.ndarray) -> tuple[float, float]:
    lo, hi = np.percentile(samples, [2.5, 97.5])
    return float(lo), float(hi)


def _centred_rate(t: np.ndarray, f: np.ndarray, half_s: float = 0.5) -> np.ndarray:
    """``(f(t + h) - f(t - h)) / (2 h)`` by linear interpolation (clamped at the ends)."""
    lo, hi = np.clip(t - half_s, t[0], t[-1]), np.clip(t + half_s, t[0], t[-1])
    span = np.where(hi > lo, hi - lo, 1.0)
    return (np.interp(hi, t, f) - np.interp(lo, t, f)) / span


def load_factor_sq(series: LogSeries, keep: np.ndarray | None = None,
                   gravity_mps2: float = DEFAULT_GRAVITY_MPS2) -> np.ndarray:
    """``n^2 = 1 + a_n^2 / g^2`` per sample, shape (n,): eq. (4) of the module docstring from the
    ground velocity, or ``1 / cos^2(roll)`` for a log without one. Samples outside ``keep``
    (default: all finite ones) get 1."""
    s = series
    keep = np.ones(len(s), dtype=bool) if keep is None else keep
    if not s.has_velocity:
        return np.where(keep, 1.0 / np.cos(np.where(keep, s.roll_rad, 0.0)) ** 2, 1.0)
    t, g = s.t_s, float(gravity_mps2)
    half = max(DIFF_HALF_S, float(np.median(np.diff(t)))) if len(t) > 1 else DIFF_HALF_S

    def rate(f: np.ndarray) -> np.ndarray:
        return _centred_rate(t, np.where(keep, f, 0.0), half)

    v = np.where(keep, s.airspeed_mps, 1.0)
    f_n, f_e, f_d = rate(s.vn_mps), rate(s.ve_mps), rate(s.vd_mps) - g
    f_par = rate(s.airspeed_mps) - g * np.where(keep, s.vd_mps, 0.0) / v
    n2 = (f_n**2 + f_e**2 + f_d**2 - f_par**2) / g**2
    return np.where(keep, np.maximum(n2, 0.0), 1.0)


def lift_load_factor_sq(series: LogSeries, keep: np.ndarray, mass_kg: float,
                        gravity_mps2: float = DEFAULT_GRAVITY_MPS2) -> np.ndarray:
    """``n_L^2`` of eq. (5), shape (n,): the lift over the weight, ``n_L = n - T sin(alpha) / (m g)``
    with ``n`` of eq. (4) (the thrust line is the body x axis, inclined by alpha to the path).
    Needs the series' ``thrust_N``, ``alpha_rad`` and ground velocity."""
    s = series
    n = np.sqrt(load_factor_sq(s, keep, gravity_mps2))
    share = np.where(keep, s.thrust_N * np.sin(np.where(keep, s.alpha_rad, 0.0)), 0.0) / (mass_kg * gravity_mps2)
    return np.where(keep, (n - share) ** 2, 1.0)


def _bins(series: LogSeries, keep: np.ndarray, power: np.ndarray, predicted: np.ndarray) -> tuple:
    """``(airspeed_mps, measured_median_W, predicted_W, samples)`` rows over the steady, near-level
    samples among ``keep`` (module docstring, "Curve against data"); ``power`` (the measured power
    less its kinetic and potential share) and ``predicted`` (n,) [W]."""
    s = series
    if len(s) < 2:
        return ()
    steady = (keep & (np.abs(s.roll_rad) < math.radians(STEADY_BANK_DEG))
              & (np.abs(_centred_rate(s.t_s, np.where(np.isfinite(s.airspeed_mps), s.airspeed_mps, 0.0))) < STEADY_ACCEL_MPS2)
              & (np.abs(_centred_rate(s.t_s, np.where(np.isfinite(s.alt_m), s.alt_m, 0.0))) < STEADY_CLIMB_MPS))
    v = s.airspeed_mps[steady]
    if v.size == 0:
        return ()
    which = np.floor(v).astype(int)
    rows = []
    for b in np.unique(which):
        sel = which == b
        if sel.sum() >= BIN_MIN_SAMPLES:
            rows.append((float(np.median(v[sel])), float(np.median(power[steady][sel])),
                         float(np.median(predicted[steady][sel])), int(sel.sum())))
    return tuple(rows)


def fit_log(series: LogSeries, mass_kg: float, gravity_mps2: float = DEFAULT_GRAVITY_MPS2, *,
            window_s: float = DEFAULT_WINDOW_S, block_s: float = DEFAULT_BLOCK_S,
            bootstrap: int = DEFAULT_BOOTSTRAP, seed: int = DEFAULT_SEED, mass_source: str = "given") -> LogFit:
    """Fit eqs. (2) (thrust power), (3) (electrical power) and (5) (drag polar) to a log.

    ``mass_kg`` [kg] and ``gravity_mps2`` [m/s^2] enter the kinetic and potential terms;
    ``window_s`` [s] is the energy window, ``block_s`` [s] the bootstrap block, ``bootstrap``
    the replicate count, ``seed`` its generator's seed; ``mass_source`` says where the mass came
    from (reported). Raises :class:`LogFitError` when the
    series has no power, too few usable samples (fewer than MIN_WINDOWS windows: the message
    says what was dropped and why), or speeds and load factors too alike to separate c1 from c2.
    """
    s = series
    for name, value in (("mass_kg", mass_kg), ("gravity_mps2", gravity_mps2), ("window_s", window_s),
                        ("block_s", block_s)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise LogFitError(f"log fit: {name} = {value!r}; must be finite and > 0")
    if bootstrap < 20:
        raise LogFitError(f"log fit: bootstrap = {bootstrap}; need at least 20 replicates for a 95 % interval")
    if s.thrust_power_W is None and s.electrical_power_W is None:
        raise LogFitError(f"{s.file}: missing field: no thrust power and no battery voltage and current in the log")

    usable, dropped = usable_samples(s)
    g, m = float(gravity_mps2), float(mass_kg)
    n2 = load_factor_sq(s, usable, g)
    n2_lift = (lift_load_factor_sq(s, usable, m, g)
               if s.thrust_power_W is not None and s.thrust_N is not None and s.alpha_rad is not None and s.has_velocity
               else None)
    # Braking (module docstring): per sample, the required thrust power from the fit of the
    # windows that gain or hold energy, then of the windows between the braking samples, until
    # the braking samples stop changing.
    braking = np.zeros(len(s), dtype=bool)
    v_ok, h_ok = np.where(usable, s.airspeed_mps, 0.0), np.where(usable, s.alt_m, 0.0)
    rate_W = (m * v_ok * _centred_rate(s.t_s, v_ok, BRAKING_DIFF_HALF_S)
              + m * g * _centred_rate(s.t_s, h_ok, BRAKING_DIFF_HALF_S))
    for attempt in range(BRAKING_PASSES):
        keep = usable & ~braking
        wins = _windows(s.t_s, keep, window_s)
        in_window = _samples_in(wins, len(s))
        dropped["braking"] = int(braking.sum())
        dropped["run_edges"] = int((keep & ~in_window).sum())
        _enough(s, wins, in_window, dropped, window_s)
        problems = _problems(s, keep, wins, m, g, n2, n2_lift, window_s)
        decide = problems[0]                   # thrust when the log has it, else electrical
        select = decide.energy_rate_W >= 0.0 if attempt == 0 else np.ones(len(wins), dtype=bool)
        if select.sum() < MIN_WINDOWS:
            select = np.ones(len(wins), dtype=bool)
        x = dict(zip(decide.columns, _solve(decide.matrix[select], (decide.measured - decide.known)[select],
                                            decide.duration_s[select])))
        v = np.where(usable, s.airspeed_mps, 1.0)
        required = x["c1"] * v**3 + x["c2"] * n2 / v + x.get("k", 1.0) * rate_W
        new = usable & (required < 0.0)
        if np.array_equal(new, braking):
            break
        braking = new

    job = _Job(s, keep, decide.duration_s, max(1, int(round(block_s / float(np.median(decide.duration_s))))),
               bootstrap, seed, rate_W)
    fits = {pr.name: job.fit(pr) for pr in problems}
    electrical = fits.get("electrical")
    if electrical is not None:
        k = electrical.energy_factor
        eta = (("eta = " f"{1.0 / k:.3f} fitted from the kinetic and potential power" if k > 0 else
                f"k = 1/eta = {k:.3g} fitted (not a physical efficiency)")
               if "k" in next(pr for pr in problems if pr.name == "electrical").columns else
               "eta not identifiable (no kinetic or potential power in the log)")
        electrical = dataclasses.replace(electrical, model=electrical.model.replace("{eta}", eta))
    return LogFit(
        file=s.file, format=s.format, samples_used=int(in_window.sum()), samples_total=len(s), windows=len(wins),
        window_s=float(window_s), dropped=dropped, fields=s.fields, mass_kg=m, gravity_mps2=g,
        mass_source=str(mass_source), thrust=fits.get("thrust"), electrical=electrical, drag=fits.get("drag"),
    )


@dataclass(frozen=True)
class _Problem:
    """One fit's least squares over the windows: ``matrix`` (w, k) of the named ``columns``
    (``p0``, ``c1``, ``c2``, ``k``), ``measured`` window-mean power (w,) [W], ``known`` the part
    of it not fitted (kinetic and potential for thrust), ``energy_rate_W`` (w,), durations (w,)
    [s]; ``power`` and ``n2`` per sample (n,), for the bins; ``model`` its one line."""

    name: str
    columns: tuple[str, ...]
    matrix: np.ndarray
    measured: np.ndarray
    known: np.ndarray
    energy_rate_W: np.ndarray
    duration_s: np.ndarray
    power: np.ndarray
    n2: np.ndarray
    model: str


def _problems(s: LogSeries, keep: np.ndarray, wins: list[tuple[int, int]], m: float, g: float, n2: np.ndarray,
              n2_lift: np.ndarray | None, window_s: float) -> list[_Problem]:
    """The rows of eqs. (2), (3), (5) over ``wins`` (the samples in ``keep``): thrust first when
    the log has thrust power, then the drag polar (with ``n2_lift``), then electrical."""
    t, v, h = s.t_s, s.airspeed_mps, s.alt_m
    safe_v = np.where(keep, v, 1.0)
    a_idx = np.array([a for a, _ in wins])
    b_idx = np.array([b for _, b in wins])
    duration = t[b_idx] - t[a_idx]

    def mean_over(f: np.ndarray) -> np.ndarray:
        c = _cumulative(t, np.where(keep, f, 0.0))
        return (c[b_idx] - c[a_idx]) / duration

    v3, induced = mean_over(safe_v**3), mean_over(n2 / safe_v)
    rate = (0.5 * m * (v[b_idx] ** 2 - v[a_idx] ** 2) + m * g * (h[b_idx] - h[a_idx])) / duration
    zero = np.zeros_like(duration)
    n_def = (("a_n the specific force normal to the path, from the ground velocity" if s.has_velocity else
              "a_n = g tan(roll) (no ground velocity in the log: coordinated level turns assumed)")
             + f", v the airspeed; fitted in energy form over {window_s:g} s windows")

    def problem(name: str, cols: dict[str, np.ndarray], measured: np.ndarray, known: np.ndarray, power: np.ndarray,
                n2_fit: np.ndarray, model: str) -> _Problem:
        return _Problem(name, tuple(cols), np.column_stack(list(cols.values())), measured, known, rate, duration,
                        power, n2_fit, model)

    out = []
    if s.thrust_power_W is not None:
        p_t = mean_over(s.thrust_power_W)
        out.append(problem("thrust", {"c1": v3, "c2": induced}, p_t, rate, s.thrust_power_W, n2,
                           f"thrust power = c1 v^3 + c2/v (1 + a_n^2/g^2) + kinetic + potential, {n_def}"))
        if n2_lift is not None:
            out.append(problem(
                "drag", {"c1": v3, "c2": mean_over(n2_lift / safe_v)}, p_t - rate, zero, s.thrust_power_W, n2_lift,
                "drag power = thrust power - kinetic - potential = c1 v^3 + c2/v n_L^2, n_L the lift load factor: the "
                "normal specific force less the thrust's share T sin(alpha), over g (the drag polar, comparable with "
                f"the trimmed drag-power fit); fitted in energy form over {window_s:g} s windows"))
    if s.electrical_power_W is not None:
        p_e = mean_over(s.electrical_power_W)
        cols = {"p0": np.ones_like(duration), "c1": v3, "c2": induced}
        if float(np.sqrt(np.mean(rate**2))) > 1e-3 * max(float(np.mean(np.abs(p_e))), 1e-9):
            cols["k"] = rate
        out.append(problem(
            "electrical", cols, p_e, zero, s.electrical_power_W, n2,
            "electrical power = p0 + (c1 v^3 + c2/v (1 + a_n^2/g^2) + kinetic + potential) / eta, the propeller and "
            "motor efficiency eta absorbed into c1, c2 (they are thrust-power coefficients / eta); {eta}; " + n_def))
    return out


def _samples_in(wins: list[tuple[int, int]], n: int) -> np.ndarray:
    out = np.zeros(n, dtype=bool)
    for a, b in wins:
        out[a:b + 1] = True
    return out


def _enough(s: LogSeries, wins: list, in_window: np.ndarray, dropped: dict[str, int], window_s: float) -> None:
    if len(wins) < MIN_WINDOWS:
        reasons = ", ".join(f"{n} {r.replace('_', ' ')}" for r, n in dropped.items() if n) or "none"
        raise LogFitError(f"{s.file}: too few usable samples: {int(in_window.sum())} of {len(s)} in {len(wins)} "
                          f"windows of {window_s:g} s, need at least {MIN_WINDOWS} windows (dropped: {reasons})")


@dataclass(frozen=True)
class _Job:
    """What every fit of one log shares: the series, its usable samples, the window durations
    (w,) [s], the bootstrap's block length (windows), replicate count and seed, and the kinetic
    and potential power per sample (n,) [W] (centred differences, for the bins)."""

    series: LogSeries
    keep: np.ndarray
    duration_s: np.ndarray
    block: int
    bootstrap: int
    seed: int
    rate_W: np.ndarray

    def fit(self, pr: _Problem) -> PowerFit:
        """Least squares of ``pr`` (eqs. (2), (3), (5)) with its bootstrap, means, residual and bins."""
        s, keep, w = self.series, self.keep, self.duration_s
        a = pr.matrix
        rms_cols = np.sqrt(np.mean(a**2, axis=0))
        cond = float(np.linalg.cond(a / np.where(rms_cols > 0, rms_cols, 1.0)))
        if not math.isfinite(cond) or cond > MAX_CONDITION:
            v = s.airspeed_mps[keep]
            raise LogFitError(f"{s.file}: the usable samples cannot separate c1 from c2 (airspeeds {v.min():.1f} to "
                              f"{v.max():.1f} m/s, condition number {cond:.3g} > {MAX_CONDITION:g}); fly a wider range of speeds")
        y = pr.measured - pr.known
        coef = _solve(a, y, w)
        x = dict(zip(pr.columns, coef))
        boot = _bootstrap(a, y, w, self.block, self.bootstrap, self.seed)
        predicted = a @ coef + pr.known
        total = float(w.sum())
        p0, c1, c2 = float(x.get("p0", 0.0)), float(x["c1"]), float(x["c2"])
        v = np.where(keep, s.airspeed_mps, 1.0)
        return PowerFit(
            c1=c1, c2=c2, p0_W=p0, energy_factor=float(x.get("k", 1.0)),
            fit_rms_W=float(np.sqrt(np.sum(w * (pr.measured - predicted) ** 2) / total)),
            mean_measured_W=float(np.sum(w * pr.measured) / total),
            mean_predicted_W=float(np.sum(w * predicted) / total),
            c1_ci95=_ci(boot[:, pr.columns.index("c1")]), c2_ci95=_ci(boot[:, pr.columns.index("c2")]),
            model=pr.model,
            bins=_bins(s, keep, pr.power - float(x.get("k", 1.0)) * self.rate_W, p0 + c1 * v**3 + c2 * pr.n2 / v),
        )
