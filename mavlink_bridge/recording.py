"""Rerun recordings of everything a run computed and flew (``DIR/recording.rrd``, CONTRACT.md).

What the recording holds (rerun-sdk 0.41; world frame east, north, up in metres, right-handed with
Z up: ``rr.ViewCoordinates.RIGHT_HAND_Z_UP``):

=====================================  ==========================================================
``/world/nodes/bs``, ``/world/nodes/user``     Points3D on the ground, labelled
``/world/adversaries/K``               the uncertainty disk as a circle (LineStrips3D) at z = 0,
                                       its centre as a point
``/world/plans/NAME``                  every plan as a closed line strip at its altitude
``/world/plans/NAME/uav``              the planned UAV pose over time (primary plan only):
                                       Transform3D series, heading along v, bank from a_normal
``/world/flights/NAME/path``           the flown path (east_m, north_m, up_m)
``/world/flights/NAME/uav``            the flown pose (roll, pitch, yaw of the log)
``/map/...``                           the same scene, plans and flown paths in 2D (east, -north:
                                       the 2D view's y axis points down, so north is up), for
                                       the map view beside the 3D one
``/speed/plans/NAME``                  planned speed |v| [m/s]
``/speed/flights/NAME/airspeed``       flown airspeed [m/s] (and ``groundspeed``)
``/power/plans/NAME/{model,floored}``  the plan's modelled propulsion power [W]
``/power/flights/NAME/...``            along the flight: ``model``, ``model_floored``,
                                       ``model_identified`` (flight_sim.modelled_power) and the measured
                                       ``thrust``, ``drag``, ``shaft``, ``electrical``, ``brake`` [W]
``/rates/NAME/{user,adversary,secrecy}``  per-slot rates of each plan [bit/s] (slot_rates)
``/buffer/NAME``                       the UAV's causality buffer before each slot [bit]
``/transmit_power/NAME/{uav,bs}``      planned transmit powers [W]
``/tracking/NAME/track_error``         track error of each flight [m]
``/bank/plans/NAME``, ``/bank/flights/NAME``  bank angle [deg]
``/optimiser/NAME/{ee,lower_bound}``   Algorithm history per iteration [bit/J]
``/optimiser/NAME/{energy,energy_bound}``   ... and the energies [J]
``/summary``                           summary.json as a markdown TextDocument
=====================================  ==========================================================

Time series live on the ``sim_time`` timeline (simulated seconds, a duration), the optimiser's
history on the ``iteration`` sequence timeline. Whole arrays go in with ``send_columns`` (one call
per series; row-by-row logging is about 500 times slower). The default blueprint (the 3D view and the 2D map
above each other beside the time series, tabs for the optimiser and the summary) is saved into the
same file. Labels only where they help: one per node, adversary disk, plan and flown path (static,
never per frame); the time series are split into panes of few series each (planned against flown
speed, the plans' power apart from the primary flight's measured and modelled power), with the
legend in a corner. The
file is written beside its target and renamed into place (planner.files.atomic_path, CONTRACT.md).

Reading back: :func:`read_recording` lists entity paths and row counts with ``rerun.chunk.RrdReader``
(``rerun.dataframe`` is gone in 0.41), :func:`read_column` returns one component's values
(positions come back as float32). Opening it in the viewer: mavlink_bridge.viewer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from planner.energy import propulsion_power_W, required_power_W
from planner.errors import InputError
from planner.evaluate import slot_rates
from planner.files import atomic_path
from planner.scenario import Scenario
from planner.trajectory import Trajectory

from .run_directory import FILE_NAMES, PRIMARY_FLIGHT

if TYPE_CHECKING:  # the summary types import flight_sim; a recording of plans alone does not need it
    from flight_sim.validation import FlightEntry

    from .run_summary import RunSummary

__all__ = [
    "RECORDING_FILE",
    "SIM_TIME",
    "ITERATION",
    "RecordingError",
    "EntityInfo",
    "RecordingContents",
    "write_recording",
    "write_run_recording",
    "read_recording",
    "body_attitude_enu",
    "quaternions_xyzw",
    "read_column",
    "resolve_recording",
]

RECORDING_FILE = FILE_NAMES["recording"]
SIM_TIME = "sim_time"
ITERATION = "iteration"
APPLICATION_ID = "uavrelay"

_PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
_DISK_SEGMENTS = 96
_BODY_SCALE_M = 8.0  # the UAV marker is drawn this large so it shows at mission scale


class RecordingError(InputError):
    """A recording cannot be written, found or opened; the message says which and why."""


# -- small helpers -----------------------------------------------------------------------------
def _rr():
    import rerun as rr

    return rr


def _color(k: int) -> tuple[int, int, int]:
    return _PALETTE[k % len(_PALETTE)]


def _entity_name(name: str) -> str:
    """An entity-path-safe part: letters, digits, ``_``, ``-`` (anything else becomes ``_``)."""
    out = "".join(c if c.isalnum() or c in "_-" else "_" for c in str(name))
    return out or "_"


def _column(log: Any, name: str) -> np.ndarray | None:
    """A flight-log column as float64, or None when the log lacks it (flight_sim.modelled_power)."""
    from flight_sim.modelled_power import log_column, log_columns

    return log_column(log, name) if name in log_columns(log) else None


def _series(rec: Any, entity: str, t_s: np.ndarray, values: np.ndarray, name: str, color: tuple[int, int, int],
            timeline: str = SIM_TIME, width: float = 1.5) -> None:
    """One scalar series: its static style and all its values in one ``send_columns`` call."""
    rr = _rr()
    values = np.asarray(values, dtype=float)
    keep = np.isfinite(values)
    rec.log(entity, rr.SeriesLines(names=name, colors=[color], widths=width), static=True)
    if timeline == SIM_TIME:
        index = rr.TimeColumn(SIM_TIME, duration=np.asarray(t_s, dtype=float)[keep])
    else:
        index = rr.TimeColumn(timeline, sequence=np.asarray(t_s, dtype=np.int64)[keep])
    rec.send_columns(entity, indexes=[index], columns=rr.Scalars.columns(scalars=values[keep]))


def _rotation_z(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _rotation_y(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def _rotation_x(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def quaternions_xyzw(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (M, 4), scalar last as Rerun takes them, of rotation matrices (M, 3, 3).

    Shepperd's method: of ``w, x, y, z`` the largest in magnitude is taken from the trace or a
    diagonal element, the others from the off-diagonal sums (stable for every rotation).
    """
    r = np.asarray(rot, dtype=float)
    m00, m11, m22 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=1)
    k = np.argmax(cand, axis=1)
    root = np.sqrt(np.maximum(cand[np.arange(len(r)), k], 1e-300))
    d21, d02, d10 = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    s21, s02, s10 = r[:, 2, 1] + r[:, 1, 2], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 0] + r[:, 0, 1]
    wxyz = np.select(
        [k[:, None] == 0, k[:, None] == 1, k[:, None] == 2, k[:, None] == 3],
        [np.stack([root * root, d21, d02, d10], 1), np.stack([d21, root * root, s10, s02], 1),
         np.stack([d02, s10, root * root, s21], 1), np.stack([d10, s02, s21, root * root], 1)],
    ) / (2.0 * root[:, None])
    wxyz /= np.linalg.norm(wxyz, axis=1, keepdims=True)
    return wxyz[:, [1, 2, 3, 0]]


def body_attitude_enu(roll_rad: np.ndarray, pitch_rad: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
    """Rotation matrices (M, 3, 3) from the body frame (x forward, y left, z up) to east-north-up.

    Inputs are the aerospace Euler angles of the flight log (JSBSim: yaw = heading clockwise from
    north, pitch nose up, roll right wing down): ``R = Rz(pi/2 - yaw) Ry(-pitch) Rx(roll)``.
    """
    return _rotation_z(np.pi / 2 - np.asarray(yaw_rad, float)) @ _rotation_y(-np.asarray(pitch_rad, float)) @ _rotation_x(np.asarray(roll_rad, float))


def planned_bank_rad(traj: Trajectory) -> np.ndarray:
    """Bank angle of a coordinated turn for the plan's normal acceleration, ``atan(-a_n / g)`` [rad].

    ``a_n = (v x a)_z / |v|`` is positive in a left turn, which banks left (negative roll).
    """
    v, a = traj.v_mps, traj.a_mps2
    a_n = (v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / np.hypot(v[:, 0], v[:, 1])
    return np.arctan(-a_n / traj.scenario.g_mps2)


def _body_strips() -> list[np.ndarray]:
    s = _BODY_SCALE_M
    return [np.array([[-0.8, 0, 0], [1.0, 0, 0]]) * s,               # fuselage
            np.array([[0.1, -1.2, 0], [0.1, 1.2, 0]]) * s,           # wing
            np.array([[-0.8, -0.4, 0], [-0.8, 0.4, 0]]) * s,         # tailplane
            np.array([[-0.8, 0, 0], [-0.8, 0, 0.4]]) * s]            # fin


def _log_pose(rec: Any, entity: str, t_s: np.ndarray, xyz_m: np.ndarray, rot: np.ndarray, color: tuple[int, int, int]) -> None:
    rr = _rr()
    rec.log(f"{entity}/body", rr.LineStrips3D(_body_strips(), colors=[color], radii=0.6), static=True)
    rec.send_columns(entity, indexes=[rr.TimeColumn(SIM_TIME, duration=np.asarray(t_s, float))],
                     columns=rr.Transform3D.columns(translation=np.asarray(xyz_m, float), quaternion=quaternions_xyzw(rot)))


def _summary_markdown(summary: RunSummary) -> str:
    """summary.json as markdown: the plans' key figures, the bound, the flights, then the JSON."""
    lines = ["# uavrelay run summary", ""]
    plans = summary.plans or {}
    if plans:
        lines += ["| plan | EE [kbit/J] | secrecy [Mbit] | energy [kJ] | avg speed [m/s] | avg power [W] | converged |",
                  "|---|---:|---:|---:|---:|---:|---|"]
        for name, e in plans.items():
            p = e.metrics

            def f(v: float, scale: float = 1.0, fmt: str = ".3f") -> str:
                return format(v * scale, fmt) if np.isfinite(v) else "-"
            lines.append(f"| {name} | {f(p.ee_bit_per_J, 1e-3)} | {f(p.secrecy_bits, 1e-6)} | {f(p.energy_J, 1e-3)} | "
                         f"{f(p.avg_speed_mps, 1, '.2f')} | {f(p.avg_power_W, 1, '.2f')} | {e.converged} |")
        lines.append("")
    if summary.bound is not None:
        lines += [f"Bound: worst-case secrecy <= {summary.bound.secrecy_se_max:.3f} bit/s/Hz, "
                  f"EE <= {summary.bound.ee_max_bit_per_J / 1e3:.3f} kbit/J.", ""]
    for fl in summary.all_flights:
        lines.append(f"- flight {fl.plan} / {fl.aircraft} / {fl.mode}: {fl.status}, model {fl.model_energy_J} J, "
                     f"measured thrust {fl.measured_energy_J.get('thrust_power')} J, error {fl.energy_error_pct} %")
    lines += ["", "```json", summary.to_json_text(), "```"]
    return "\n".join(lines)


def _blueprint(flight_names: list[str], has_history: bool) -> Any:
    """The layout: 3D scene over the 2D map on the left; tabs of time-series panes on the right,
    each pane a few series (``flight_names``: the flights' entity names, the first the primary)."""
    import rerun.blueprint as rrb

    def pane(origin: str, name: str) -> Any:
        return rrb.TimeSeriesView(origin=origin, name=name, plot_legend=rrb.PlotLegend(corner="RightBottom", visible=True))

    speed = [pane("/speed/plans", "planned speed [m/s]")]
    power = [pane("/power/plans", "planned propulsion power [W]")]
    if flight_names:
        speed.append(pane("/speed/flights", "flown air- and groundspeed [m/s]"))
        power.append(pane(f"/power/flights/{flight_names[0]}", f"flight {flight_names[0]}: measured and modelled power [W]"))
    tabs = [rrb.Vertical(*speed, *power, name="speed and power"),
            rrb.Vertical(pane("/rates", "rates [bit/s]"), pane("/buffer", "causality buffer [bit]"), name="rates")]
    flight_panes = [pane("/bank", "bank angle [deg]")]
    if flight_names:
        flight_panes.insert(0, pane("/tracking", "track error [m]"))
        if len(flight_names) > 1:
            flight_panes.append(pane("/power/flights", "every flight's power [W]"))
    tabs.append(rrb.Vertical(*flight_panes, name="tracking"))
    if has_history:
        tabs.append(pane("/optimiser", "optimiser (iteration timeline)"))
    tabs.append(pane("/transmit_power", "transmit power [W]"))
    tabs.append(rrb.TextDocumentView(origin="/summary", name="summary"))
    scene = rrb.Vertical(rrb.Spatial3DView(origin="/world", name="scene (east, north, up; m)"),
                         rrb.Spatial2DView(origin="/map", name="map (east right, north up; m)"), row_shares=[3, 2])
    return rrb.Blueprint(
        rrb.Horizontal(scene, rrb.Tabs(*tabs), column_shares=[3, 2]),
        rrb.TimePanel(timeline=SIM_TIME),
        collapse_panels=False,
    )


# -- writing -----------------------------------------------------------------------------------
def _log_scene(rec: Any, scenario: Scenario) -> None:
    rr = _rr()
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("/world/nodes/user", rr.Points3D([[*scenario.user_m, 0.0]], radii=6.0, colors=[(44, 160, 44)], labels=["user"]), static=True)
    if scenario.bs_m is not None:
        rec.log("/world/nodes/bs", rr.Points3D([[*scenario.bs_m, 0.0]], radii=8.0, colors=[(20, 20, 20)], labels=["base station"]), static=True)
    phi = np.linspace(0.0, 2.0 * np.pi, _DISK_SEGMENTS + 1)
    for k, d in enumerate(scenario.adversaries):
        ring = np.column_stack([d.center_m[0] + d.radius_m * np.cos(phi), d.center_m[1] + d.radius_m * np.sin(phi), np.zeros_like(phi)])
        rec.log(f"/world/adversaries/{k}", rr.LineStrips3D([ring], radii=1.0, colors=[(214, 39, 40)],
                                                           labels=[f"adversary {k + 1}: R = {d.radius_m:g} m"]), static=True)
        rec.log(f"/world/adversaries/{k}/centre", rr.Points3D([[*d.center_m, 0.0]], radii=4.0, colors=[(214, 39, 40)]), static=True)
        rec.log(f"/map/adversaries/{k}", rr.LineStrips2D([_map_xy(ring)], radii=1.0, colors=[(214, 39, 40)],
                                                         labels=[f"adversary {k + 1}: R = {d.radius_m:g} m"]), static=True)
    nodes = [("user", scenario.user_m, (44, 160, 44))] + ([("base station", scenario.bs_m, (20, 20, 20))] if scenario.bs_m is not None else [])
    rec.log("/map/nodes", rr.Points2D(_map_xy(np.array([p for _, p, _ in nodes], dtype=float)), radii=6.0,
                                      colors=[c for _, _, c in nodes], labels=[n for n, _, _ in nodes]), static=True)


def _map_xy(xyz: np.ndarray) -> np.ndarray:
    """East, north [m] of points (M, 2 or 3) as 2D-view coordinates (east, -north): the 2D view's
    y axis points down, so north is drawn up."""
    xyz = np.asarray(xyz, dtype=float)
    return np.column_stack([xyz[:, 0], -xyz[:, 1]])


def _log_plan(rec: Any, k: int, name: str, traj: Trajectory, primary: bool) -> None:
    rr = _rr()
    s = traj.scenario
    e, color = _entity_name(name), _color(k)
    q = traj.q_m
    strip = np.vstack([q, q[:1]]) if s.periodic else q
    xyz = np.column_stack([strip, np.full(len(strip), s.altitude_m)])
    rec.log(f"/world/plans/{e}", rr.LineStrips3D([xyz], radii=1.0, colors=[color], labels=[name]), static=True)
    rec.log(f"/map/plans/{e}", rr.LineStrips2D([_map_xy(strip)], radii=1.0, colors=[color], labels=[name]), static=True)

    t = traj.t_s
    speed = np.hypot(traj.v_mps[:, 0], traj.v_mps[:, 1])
    power = propulsion_power_W(traj.v_mps, traj.a_mps2, s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
    # Floored per slot as planner.energy.floored_energy_J integrates it.
    floored = np.maximum(required_power_W(traj.v_mps, traj.a_mps2, s.dt_s, s.c1_kg_per_m, s.c2_kg_m3_per_s4,
                                          s.g_mps2, s.mass_kg), 0.0)
    rates = slot_rates(s, traj.q_m, traj.p_b_W, traj.p_u_W)
    bw = s.bandwidth_Hz
    _series(rec, f"/speed/plans/{e}", t, speed, f"{name} planned", color)
    _series(rec, f"/power/plans/{e}/model", t, power, f"{name} planned P(v,a)", color)
    _series(rec, f"/power/plans/{e}/floored", t, floored, f"{name} planned, floored", color, width=0.8)
    _series(rec, f"/rates/{e}/user", t, bw * rates.r_u, f"{name} user", color)
    _series(rec, f"/rates/{e}/adversary", t, bw * rates.r_e, f"{name} worst adversary", color, width=0.8)
    _series(rec, f"/rates/{e}/secrecy", t, bw * rates.secrecy, f"{name} secrecy", color, width=2.5)
    if s.has_bs:
        _series(rec, f"/buffer/{e}", t, bw * s.dt_s * rates.buffer, f"{name} buffer", color)
        _series(rec, f"/transmit_power/{e}/bs", t, traj.p_b_W, f"{name} BS", color, width=0.8)
    _series(rec, f"/transmit_power/{e}/uav", t, traj.p_u_W, f"{name} UAV", color)
    bank = planned_bank_rad(traj)
    _series(rec, f"/bank/plans/{e}", t, np.degrees(bank), f"{name} planned", color)
    if traj.history:
        it = np.array([h.iteration for h in traj.history])
        for key, field, label in (("ee", "ee_bit_per_J", "exact EE [bit/J]"), ("lower_bound", "lower_bound", "lower bound [bit/J]"),
                                  ("energy", "energy_J", "exact energy [J]"), ("energy_bound", "energy_bound_J", "energy bound [J]")):
            vals = np.array([getattr(h, field) for h in traj.history], dtype=float)
            if np.any(np.isfinite(vals)):
                _series(rec, f"/optimiser/{e}/{key}", it, vals, f"{name} {label}", color, timeline=ITERATION)
    if primary:
        heading = np.arctan2(traj.v_mps[:, 1], traj.v_mps[:, 0])
        rot = _rotation_z(heading) @ _rotation_x(bank)
        _log_pose(rec, f"/world/plans/{e}/uav", t, np.column_stack([q, np.full(len(q), s.altitude_m)]), rot, color)


def _flight_entry(summary: RunSummary | None, name: str) -> FlightEntry | None:
    """The summary entry of flight ``name``: ``flight`` for the primary (``flight.parquet``), else
    the flight named ``name`` (``PLAN-AIRCRAFT-MODE``, the ``flights/NAME.parquet`` stem)."""
    if summary is None:
        return None
    return summary.flight if name == PRIMARY_FLIGHT else summary.find_flight(name)


_MEASURED = (("thrust", "thrust_power_W"), ("drag", "drag_power_W"), ("shaft", "shaft_power_W"),
             ("electrical", "electrical_power_W"), ("brake", "brake_power_W"))


def _log_flight(rec: Any, k: int, name: str, log: Any, scenario: Scenario, entry: FlightEntry | None) -> None:
    from flight_sim.flown_track import FlownTrack
    from flight_sim.modelled_power import modelled_power_along_flight

    rr = _rr()
    e, color = _entity_name(name), _color(k + 5)
    t = _column(log, "t_s")
    if t is None or len(t) < 2:
        raise RecordingError(f"flight '{name}': the log needs a 't_s' column with >= 2 rows (CONTRACT.md 'Flight log columns')")
    east, north, up = (_column(log, c) for c in ("east_m", "north_m", "up_m"))
    if east is None or north is None or up is None:
        raise RecordingError(f"flight '{name}': the log lacks east_m, north_m or up_m (CONTRACT.md 'Flight log columns')")
    xyz = np.column_stack([east, north, up])
    label = f"flown: {name}" + (f" ({entry.plan}, {entry.aircraft})" if entry is not None else "")
    rec.log(f"/world/flights/{e}/path", rr.LineStrips3D([xyz], radii=0.7, colors=[color], labels=[label]), static=True)
    rec.log(f"/map/flights/{e}", rr.LineStrips2D([_map_xy(xyz)], radii=0.7, colors=[color], labels=[label]), static=True)
    roll, pitch, yaw = (_column(log, c) for c in ("roll_rad", "pitch_rad", "yaw_rad"))
    if roll is not None and pitch is not None and yaw is not None:
        _log_pose(rec, f"/world/flights/{e}/uav", t, xyz, body_attitude_enu(roll, pitch, yaw), color)
        _series(rec, f"/bank/flights/{e}", t, np.degrees(roll), f"{name} flown roll", color)
    for col, sub in (("airspeed_mps", "airspeed"), ("groundspeed_mps", "groundspeed")):
        v = _column(log, col)
        if v is not None:
            _series(rec, f"/speed/flights/{e}/{sub}", t, v, f"{name} {sub}", color, width=1.5 if sub == "airspeed" else 0.8)
    identified = entry.identified.coefficients if entry is not None else None
    if _column(log, "ve_mps") is not None and _column(log, "vn_mps") is not None:
        model = modelled_power_along_flight(FlownTrack.from_log(log), scenario, identified)
        _series(rec, f"/power/flights/{e}/model", t, model.paper_W, f"{name} model (paper c1 c2)", (60, 60, 60))
        _series(rec, f"/power/flights/{e}/model_floored", t, model.floored_W, f"{name} model floored", (140, 140, 140))
        if model.identified_W is not None:
            _series(rec, f"/power/flights/{e}/model_identified", t, model.identified_W, f"{name} model identified", (148, 103, 189))
    for k2, (sub, col) in enumerate(_MEASURED):
        v = _column(log, col)
        if v is not None:
            _series(rec, f"/power/flights/{e}/{sub}", t, v, f"{name} measured {sub}", _color(k2 + 1))
    err = _column(log, "track_error_m")
    if err is not None:
        _series(rec, f"/tracking/{e}/track_error", t, err, f"{name} track error", color)


def _read_log(name: str, source: Any) -> Any:
    """A flight as a table: a Parquet path is read by flight_sim.flight_log.FlightLog.load (the
    one flight-log loader, CONTRACT.md columns checked); a Table, mapping or FlightLog as
    flight_sim.modelled_power.as_table takes it."""
    from flight_sim.modelled_power import as_table
    from flight_sim.flight_log import FlightLog, FlightLogError

    try:
        return as_table(FlightLog.load(source) if isinstance(source, (str, Path)) else source)
    except FlightLogError as exc:
        raise RecordingError(f"flight '{name}': {exc}") from None


def write_recording(
    rrd_path: str | Path,
    scenario: Scenario,
    plans: Mapping[str, Trajectory],
    *,
    flights: Mapping[str, Any] | None = None,
    summary: RunSummary | None = None,
    primary: str = "algorithm1",
    recording_id: str | None = None,
) -> Path:
    """Write the Rerun recording of a run to ``rrd_path`` (atomically) and return the path.

    ``scenario``: the run's scenario (nodes and disks of the scene). ``plans``: name -> plan
    (plans/NAME.json); the ``primary`` one (default ``algorithm1``, else the first) also gets a
    planned pose series. ``flights``: name -> flight log, a pyarrow Table with CONTRACT.md's
    columns or a path to its Parquet file (``flight`` for the primary flight, the file stem for
    ``flights/NAME.parquet``); the summary entry of each supplies its identified c1, c2.
    ``summary``: the run's summary (:class:`~mavlink_bridge.run_summary.RunSummary`), logged as a markdown document. No viewer is started.
    """
    rr = _rr()
    target = Path(rrd_path)
    primary_name = primary if primary in plans else next(iter(plans), None)
    has_history = any(p.history for p in plans.values())
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
    with atomic_path(target) as tmp:
        rec.save(str(tmp), default_blueprint=_blueprint([_entity_name(n) for n in flights or {}], has_history))
        try:
            rec.send_recording_name(f"uavrelay {scenario.name}")
            _log_scene(rec, scenario)
            for k, (name, traj) in enumerate(plans.items()):
                _log_plan(rec, k, name, traj, name == primary_name)
            for k, (name, source) in enumerate((flights or {}).items()):
                _log_flight(rec, k, name, _read_log(name, source), scenario, _flight_entry(summary, name))
            if summary is not None:
                rec.log("/summary", rr.TextDocument(_summary_markdown(summary), media_type=rr.MediaType.MARKDOWN), static=True)
            rec.flush()
        finally:
            rec.disconnect()   # also on a bad flight: the file sink is closed before the temporary file goes
    return target


def write_run_recording(run_dir: str | Path) -> Path:
    """Write ``run_dir/recording.rrd`` from a finished run directory's files
    (:meth:`mavlink_bridge.run_directory.RunDirectory.load`)."""
    from .run_directory import RunDirectory

    run = RunDirectory(Path(run_dir))
    c = run.load()
    return write_recording(run.recording_path, c.scenario, c.plans, flights=c.flights, summary=c.summary)


# -- reading back ------------------------------------------------------------------------------
@dataclass(frozen=True)
class EntityInfo:
    """One entity of a recording: rows on timelines and static rows (each summed over chunks),
    the data components and the timelines."""

    path: str
    rows: int
    static_rows: int
    components: tuple[str, ...]
    timelines: tuple[str, ...]

    @property
    def static(self) -> bool:
        """Only static data (no row on any timeline)."""
        return self.rows == 0


@dataclass(frozen=True)
class RecordingContents:
    """What a ``.rrd`` file holds: the recording's entities, its blueprint's entity count and the
    blueprint's views as (kind, origin, name) triples, kind e.g. ``3D``, ``TimeSeries``, ``TextDocument``."""

    path: Path
    application_id: str
    recording_id: str
    entities: dict[str, EntityInfo]
    blueprint_entities: int
    views: tuple[tuple[str, str, str], ...]

    @property
    def has_blueprint(self) -> bool:
        return self.blueprint_entities > 0

    def describe(self) -> str:
        """A few lines for a terminal: plans, flights, series and rows per timeline, the layout."""
        def names(prefix: str, depth: int) -> list[str]:
            return sorted({k.split("/")[depth] for k in self.under(prefix) if len(k.split("/")) > depth})

        rows: dict[str, int] = {}
        for info in self.entities.values():
            for tl in info.timelines:
                rows[tl] = rows.get(tl, 0) + info.rows
        series = sum(1 for e in self.entities.values() if "Scalars:scalars" in e.components)
        lines = [f"{self.path}: {len(self.entities)} entities, {series} time series",
                 f"  plans:   {', '.join(names('/world/plans', 3)) or '(none)'}",
                 f"  flights: {', '.join(names('/world/flights', 3)) or '(none)'}",
                 "  rows:    " + (", ".join(f"{n} on '{tl}'" for tl, n in sorted(rows.items())) or "(none)"),
                 f"  layout:  {len(self.views)} views" + (f" ({', '.join(sorted({k for k, _, _ in self.views}))})" if self.views else " (none: the viewer's default)")]
        return "\n".join(lines)

    def under(self, prefix: str) -> dict[str, EntityInfo]:
        """Entities at or below ``prefix`` (e.g. ``/world/plans``)."""
        p = prefix.rstrip("/")
        return {k: v for k, v in self.entities.items() if k == p or k.startswith(p + "/")}


def _reader(path: str | Path):
    """An ``RrdReader`` of a complete recording. A file without the footer (manifest) every
    finished rerun-sdk writer appends, i.e. a truncated one (a crash, a full disk, a copy cut
    short), is refused: the bindings would only warn and read up to its last complete message,
    so a recording missing most of its data was shown as if whole (issue 12)."""
    import warnings

    import rerun.chunk as rrc

    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"recording '{p}': not found")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            reader = rrc.RrdReader(p)
        except Exception as exc:  # the bindings raise their own error types for a corrupt file
            raise RecordingError(f"recording '{p}': not a readable .rrd file ({exc})") from None
    if any("no footer" in str(w.message) for w in caught):
        raise RecordingError(f"recording '{p}': truncated or incomplete (it has no footer/manifest, which every finished "
                             "writer appends); write it again (uavrelay validate, or uavrelay view FILE.tlog)")
    return reader


def read_recording(path: str | Path) -> RecordingContents:
    """Entity paths, row counts, components and timelines of a recording (``rerun.chunk.RrdReader``)."""
    reader = _reader(path)
    recs = reader.recordings()
    if not recs:
        raise RecordingError(f"recording '{path}': holds no recording store")
    acc: dict[str, dict[str, Any]] = {}
    for chunk in reader.stream(store=recs[0]):
        info = acc.setdefault(chunk.entity_path, {"rows": 0, "static_rows": 0, "components": set(), "timelines": set()})
        info["static_rows" if chunk.is_static else "rows"] += chunk.num_rows
        info["timelines"] |= set(chunk.timeline_names)
        schema = chunk.to_record_batch().schema
        for field in schema:
            meta = field.metadata or {}
            if meta.get(b"rerun:kind") == b"data":
                info["components"].add(field.name)
    blueprint_entities, views = 0, []
    for b in reader.blueprints():
        for chunk in reader.stream(store=b):
            blueprint_entities += 1
            batch = chunk.to_record_batch()
            if "ViewBlueprint:class_identifier" in batch.schema.names:
                def first(col: str) -> str:
                    if col not in batch.schema.names:
                        return ""
                    vals = batch.column(col).to_pylist()
                    return str(vals[0][0]) if vals and vals[0] else ""
                views.append((first("ViewBlueprint:class_identifier"), first("ViewBlueprint:space_origin"), first("ViewBlueprint:display_name")))
    entities = {k: EntityInfo(k, v["rows"], v["static_rows"], tuple(sorted(v["components"])), tuple(sorted(v["timelines"])))
                for k, v in sorted(acc.items())}
    return RecordingContents(Path(path), recs[0].application_id, recs[0].recording_id, entities, blueprint_entities, tuple(sorted(views)))


def _flatten(arr: Any) -> tuple[np.ndarray, int]:
    """Values of a (nested) list column, flattened to its primitive values, and the innermost fixed width."""
    import pyarrow as pa

    width = 1
    while pa.types.is_list(arr.type) or pa.types.is_large_list(arr.type) or pa.types.is_fixed_size_list(arr.type):
        if pa.types.is_fixed_size_list(arr.type):
            width = arr.type.list_size
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False), width


def read_column(path: str | Path, entity: str, component: str, timeline: str | None = None) -> tuple[np.ndarray | None, np.ndarray]:
    """One component of one entity, every row, in index order: ``(index, values)``.

    ``values`` holds every instance of every row, (K,) or (K, width) for fixed-size components
    (positions: (K, 3) float32). ``index`` (rows,) is the ``timeline`` value of each row (seconds
    for ``sim_time``, integers for ``iteration``) or None for static data / no timeline given.
    """
    import pyarrow as pa

    reader = _reader(path)
    key = "/" + entity.strip("/")
    batches = [c.to_record_batch() for c in reader.stream() if c.entity_path == key]
    batches = [b for b in batches if component in b.schema.names]
    if not batches:
        raise RecordingError(f"recording '{path}': entity '{key}' has no component '{component}'")
    index_parts, value_parts, width = [], [], 1
    for b in batches:
        vals, width = _flatten(b.column(component))
        value_parts.append(vals)
        if timeline is not None and timeline in b.schema.names:
            idx = b.column(timeline)
            if pa.types.is_duration(idx.type):
                index_parts.append(idx.cast(pa.int64()).to_numpy() / 1e9)
            else:
                index_parts.append(idx.cast(pa.int64()).to_numpy())
    values = np.concatenate(value_parts)
    if width > 1:
        values = values.reshape(-1, width)
    if not index_parts:
        return None, values
    index = np.concatenate(index_parts)
    if len(index) == len(values):
        order = np.argsort(index, kind="stable")
        return index[order], values[order]
    return index, values


# -- viewing -----------------------------------------------------------------------------------
def resolve_recording(target: str | Path) -> Path:
    """``RUN_DIR`` -> ``RUN_DIR/recording.rrd``; a ``.rrd`` file -> itself; else :class:`RecordingError`
    (also for a truncated or unreadable recording, :func:`_reader`)."""
    p = Path(target)
    if p.is_dir():
        rrd = p / RECORDING_FILE
        if not rrd.is_file():
            raise RecordingError(f"run directory '{p}': has no {RECORDING_FILE}; run 'uavrelay validate --out {p}' first")
        _reader(rrd)
        return rrd
    if p.is_file():
        if p.suffix != ".rrd":
            raise RecordingError(f"'{p}': not a Rerun recording (expected a run directory, a .rrd file or a MAVLink .tlog)")
        _reader(p)
        return p
    raise RecordingError(f"'{p}': no such run directory or .rrd file")
