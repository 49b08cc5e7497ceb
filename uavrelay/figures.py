"""The figures of a run: the paper's, remade from the computed plans, and the flight figures
(modelled against measured power and energy), drawn with matplotlib (the application's layer:
planner/ and flight_sim/ compute, and never import matplotlib).

Every paper figure is drawn from computed plans (:class:`planner.trajectory.Trajectory`) and judged by
the one evaluator (planner.evaluate); nothing is read off the paper. The figures and the paper's
counterparts (seed LaTeX, Section VI):

=========================  ====================================================================
``trajectories.png``       "The UAV optimal trajectory design": every plan, nodes and disks.
``ee_vs_radius.png``       "Effect of the uncertain circular region ... on energy efficiency":
                           robust (planned for R) against non-robust (planned for R = 0), both
                           judged under the true worst case of radius R (MODEL.md item 10).
``convergence_ee.png``     "Convergence of algorithms": exact EE and its convex lower bound per
                           iteration of Algorithm 1 (``Trajectory.history``).
``convergence_energy.png`` "Convergence of PEC minimization": exact energy against the
                           planner's upper bound per iteration.
``transmit_power.png``     "UAV transmit power for flight time", peak powers 1 W and 3 W.
``secrecy_vs_radius.png``  "Effect of the uncertain circular region ... on WCSR": worst-case
                           secrecy rate against the radius, robust and non-robust.
=========================  ====================================================================

The flight figures (:func:`plot_power_along_flight`, :func:`plot_energy_predicted_vs_measured`)
draw flight_sim.modelled_power's series of a flight log (CONTRACT.md's columns) and
``summary.json``'s ``flights`` entries.

The sweeps (radius, peak power) need one optimisation per point; :func:`run_plans` runs them in
parallel worker processes (:mod:`planner.parallel`), :func:`paper_figures`
runs every one the figures need in one pool and writes all figures.

Figures are drawn on matplotlib's Agg canvas through the object API (no pyplot, no global
backend state, so they are safe in worker processes), 9.6 x 5.4 in, each written atomically as
PNG at 200 dpi (1920 x 1080 px) and as SVG beside it (same stem). Legends sit outside the data
(beside or below the axes) wherever a plot has many series, so no legend covers a curve or a bar.
"""

from __future__ import annotations

import io
import math
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from flight_sim.flown_track import FlownTrack
from flight_sim.validation import FlightEntry
from flight_sim.modelled_power import as_table, log_column, log_columns, modelled_power_along_flight, planned_power_at
from mavlink_bridge.run_directory import RunDirectory
from planner.energy import PowerCoefficients
from planner.errors import InputError
from planner.evaluate import PlanMetrics, evaluate
from planner.files import atomic_write_bytes
from planner.parallel import PlanFn, plan_in_parallel
from planner.scenario import Disk, Scenario
from planner.trajectory import Trajectory

__all__ = [
    "FIGSIZE_IN",
    "DPI",
    "PAPER_RADII_M",
    "PAPER_PEAK_POWERS_W",
    "FIGURE_FILES",
    "RadiusSweep",
    "new_figure",
    "legend_below",
    "legend_beside",
    "envelope",
    "save_figure",
    "with_radius",
    "run_plans",
    "radius_sweep",
    "plot_trajectories",
    "plot_ee_vs_radius",
    "plot_secrecy_vs_radius",
    "plot_convergence",
    "plot_energy_convergence",
    "plot_transmit_power",
    "run_figures",
    "paper_figures",
    "plot_power_along_flight",
    "plot_energy_predicted_vs_measured",
]

#: Figure size [in] and the PNG resolution [dot/in]: every PNG is 1920 x 1080 pixels.
FIGSIZE_IN = (9.6, 5.4)
DPI = 200

#: The paper's uncertainty radii (same radius for both adversaries; 0 is the non-robust case) [m].
PAPER_RADII_M = (60.0, 45.0, 30.0, 0.0)
#: The paper's UAV peak transmit powers for the transmit-power figure [W].
PAPER_PEAK_POWERS_W = (1.0, 3.0)

#: File name of each figure in a run's ``figures/`` directory.
FIGURE_FILES = {
    "trajectories": "trajectories.png",
    "ee_vs_radius": "ee_vs_radius.png",
    "convergence_ee": "convergence_ee.png",
    "convergence_energy": "convergence_energy.png",
    "transmit_power": "transmit_power.png",
    "secrecy_vs_radius": "secrecy_vs_radius.png",
}


# -- drawing helpers ---------------------------------------------------------------------------
#: Fixed subplot margins (figure fractions). Matplotlib's automatic layouts ("constrained",
#: "tight") double the drawing time of these figures (measured: bench/recording.py).
MARGINS = {"left": 0.075, "right": 0.985, "bottom": 0.1, "top": 0.93, "wspace": 0.25, "hspace": 0.12}


def new_figure(nrows: int = 1, ncols: int = 1, *, margins: Mapping[str, float] | None = None, **subplot_kw: Any):
    """A (figure, axes) pair on an Agg canvas, :data:`FIGSIZE_IN` at :data:`DPI`, fixed margins
    (:data:`MARGINS`, updated with ``margins``); ``subplot_kw`` goes to ``Figure.subplots``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE_IN, dpi=DPI)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(**{**MARGINS, **(margins or {})})
    return fig, fig.subplots(nrows, ncols, **subplot_kw)


def legend_below(ax: Any, ncols: int, fontsize: float = 8, centre_x: float | None = None) -> Any:
    """The axes' legend under it, at the bottom edge of the figure, centred on the axes (or on
    ``centre_x``, a figure fraction), so it covers no data (the figure's bottom margin leaves it
    room below the x label)."""
    box = ax.get_position()
    x = (box.x0 + box.x1) / 2 if centre_x is None else centre_x
    return ax.legend(loc="lower center", bbox_to_anchor=(x, 0.005), bbox_transform=ax.figure.transFigure,
                     ncols=ncols, fontsize=fontsize)


def legend_beside(ax: Any, fontsize: float = 7) -> Any:
    """The axes' legend to the right of it, top-aligned (the figure's right margin leaves it room)."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=fontsize, borderaxespad=0.0)


def save_figure(fig: Any, path: str | Path) -> Path:
    """Render ``fig`` as PNG at :data:`DPI` to ``path`` and as SVG to the same stem with ``.svg``,
    each written atomically (planner.files); returns the PNG's path.

    zlib level 1: about 4 times faster to encode than the default 6, files about 20 % larger.
    The SVG keeps its text as text (``svg.fonttype = none``) and carries no date, so the same
    figure gives the same file.
    """
    import matplotlib

    target = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, pil_kwargs={"compress_level": 1})
    atomic_write_bytes(target, buf.getvalue())
    svg = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "uavrelay"}):
        fig.savefig(svg, format="svg", metadata={"Date": None})
    atomic_write_bytes(target.with_suffix(".svg"), svg.getvalue())
    return target


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """Thin a long series for drawing without losing its extremes: per bucket of consecutive
    samples keep the first, the smallest and the largest (in time order), at most about
    ``max_points`` points in all. A 50 Hz, 120 s flight (6000 samples) drawn 960 pixels wide
    loses nothing visible, and drawing time falls with the point count. Returns (t, y) kept.
    """
    t, y = np.asarray(t), np.asarray(y, dtype=float)
    n = len(t)
    if n <= max_points:
        return t, y
    k = int(np.ceil(3 * n / max_points))
    m = n // k
    blocks = y[: m * k].reshape(m, k)
    base = np.arange(m) * k
    finite = np.isfinite(blocks)  # NaN and infinite samples are never a bucket's extreme
    lo = base + np.argmin(np.where(finite, blocks, np.inf), axis=1)
    hi = base + np.argmax(np.where(finite, blocks, -np.inf), axis=1)
    idx = np.unique(np.concatenate([base, lo, hi, np.arange(m * k, n)]))
    return t[idx], y[idx]


def _draw_scene(ax: Any, scenario: Scenario) -> None:
    """BS, user and adversary disks on an east/north axes [m]."""
    from matplotlib.patches import Circle

    for i, d in enumerate(scenario.adversaries):
        ax.add_patch(Circle(d.center_m, d.radius_m, fc="tab:red", ec="tab:red", alpha=0.18, lw=1.0))
        ax.plot(*d.center_m, "x", color="tab:red", ms=7, label="adversary (disk centre, radius)" if i == 0 else None)
        ax.annotate(f"R = {d.radius_m:g} m", d.center_m, textcoords="offset points", xytext=(6, -12), fontsize=7, color="tab:red")
    ax.plot(*scenario.user_m, "*", color="tab:green", ms=13, label="user")
    if scenario.bs_m is not None:
        ax.plot(*scenario.bs_m, "^", color="k", ms=10, label="base station")


def _closed(q_m: np.ndarray, periodic: bool) -> np.ndarray:
    return np.vstack([q_m, q_m[:1]]) if periodic else q_m


# -- the sweeps --------------------------------------------------------------------------------
def with_radius(scenario: Scenario, radius_m: float) -> Scenario:
    """The scenario with every adversary's uncertainty radius set to ``radius_m`` [m].

    The paper's radius figures use "the same radius for both adversaries"; ``radius_m = 0`` is the
    non-robust planner's view (the estimated positions taken as exact).
    """
    return scenario.with_changes(
        adversaries=tuple(Disk(d.center_m, float(radius_m)) for d in scenario.adversaries),
        name=f"{scenario.name}-r{radius_m:g}",
    )


def run_plans(plan_fn: PlanFn, scenarios: Mapping[str, Scenario], jobs: int = 1,
              progress: Callable[[str, Trajectory], None] | None = None,
              executor: Executor | None = None) -> dict[str, Trajectory]:
    """Plan every scenario with ``plan_fn``, independent optimisations in ``jobs`` worker processes
    or on ``executor`` (:func:`planner.parallel.plan_in_parallel`: ``plan_fn`` must be a
    module-level function when ``jobs > 1`` or with an executor). ``progress(key, trajectory)`` is
    called as each plan finishes. Returns key -> plan, in the order of ``scenarios``.
    """
    done: dict[str, Trajectory] = {}
    for key, traj in plan_in_parallel({key: (plan_fn, sc) for key, sc in scenarios.items()}, jobs, executor=executor):
        done[key] = traj
        if progress is not None:
            progress(key, traj)
    return {key: done[key] for key in scenarios}


@dataclass(frozen=True)
class RadiusSweep:
    """Robust against non-robust plans over uncertainty radii, judged under the true worst case.

    ``radii_m`` (K,) [m]; ``robust[k]`` is the plan made for radius ``radii_m[k]`` judged at that
    radius, ``non_robust[k]`` the plan made for R = 0 judged at radius ``radii_m[k]``
    (planner.evaluate with the true scenario, MODEL.md item 10).
    """

    radii_m: np.ndarray
    robust: tuple[PlanMetrics, ...]
    non_robust: tuple[PlanMetrics, ...]

    def __post_init__(self) -> None:
        k = len(self.radii_m)
        if len(self.robust) != k or len(self.non_robust) != k:
            raise InputError(f"RadiusSweep: {k} radii but {len(self.robust)} robust and {len(self.non_robust)} non-robust results")

    @staticmethod
    def from_plans(scenario: Scenario, robust_plans: Mapping[float, Trajectory], non_robust_plan: Trajectory) -> "RadiusSweep":
        """Judge each robust plan and the one non-robust plan at each radius of ``robust_plans``."""
        radii = np.array(sorted(robust_plans, reverse=True), dtype=float)
        truths = [with_radius(scenario, r) for r in radii]
        return RadiusSweep(
            radii_m=radii,
            robust=tuple(evaluate(robust_plans[r], t) for r, t in zip(radii, truths)),
            non_robust=tuple(evaluate(non_robust_plan, t) for t in truths),
        )

    def column(self, which: str, field: str) -> np.ndarray:
        """One metric over the radii, ``which`` in {"robust", "non_robust"}, e.g. ``ee_bit_per_J``."""
        return np.array([getattr(m, field) for m in getattr(self, which)], dtype=float)


def _radius_key(r: float) -> str:
    return f"radius_{r:g}m"


def _peak_key(p: float) -> str:
    return f"uav_peak_{p:g}W"


def radius_sweep(scenario: Scenario, plan_fn: PlanFn, radii_m: Sequence[float] = PAPER_RADII_M, jobs: int = 1,
                 progress: Callable[[str, Trajectory], None] | None = None) -> RadiusSweep:
    """Plan for each radius (and for R = 0) in parallel and judge them (see :class:`RadiusSweep`)."""
    return _sweep_of(scenario, run_plans(plan_fn, _radius_scenarios(scenario, radii_m), jobs, progress), radii_m)


def _sweep_radii(radii_m: Sequence[float]) -> list[float]:
    """The radii a sweep plans for: those of ``radii_m`` and R = 0 (the non-robust plan), largest first [m]."""
    return sorted({float(r) for r in radii_m} | {0.0}, reverse=True)


def _radius_scenarios(scenario: Scenario, radii_m: Sequence[float]) -> dict[str, Scenario]:
    """One scenario per radius of :func:`_sweep_radii`, keyed as the sweep's plans are saved."""
    return {_radius_key(r): with_radius(scenario, r) for r in _sweep_radii(radii_m)}


def _sweep_of(scenario: Scenario, plans: Mapping[str, Trajectory], radii_m: Sequence[float]) -> RadiusSweep:
    """The :class:`RadiusSweep` of the plans made for :func:`_radius_scenarios` (key -> plan)."""
    return RadiusSweep.from_plans(scenario, {float(r): plans[_radius_key(float(r))] for r in radii_m},
                                  plans[_radius_key(0.0)])


# -- figures -----------------------------------------------------------------------------------
def plot_trajectories(scenario: Scenario, plans: Mapping[str, Trajectory], path: str | Path) -> Path:
    """Every plan's horizontal path with the BS, the user and the adversary disks (east/north, m)."""
    if not plans:
        raise InputError("plot_trajectories: no plans given")
    fig, ax = new_figure(margins={"right": 0.74})
    _draw_scene(ax, scenario)
    for name, traj in plans.items():
        q = _closed(traj.q_m, traj.scenario.periodic)
        (line,) = ax.plot(q[:, 0], q[:, 1], lw=1.4, label=name)
        ax.plot(q[::10, 0], q[::10, 1], ".", color=line.get_color(), ms=3)  # every 10th slot: spacing shows speed
        ax.plot(*q[0], "o", color=line.get_color(), ms=5, mfc="none")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(f"UAV trajectories at H = {scenario.altitude_m:g} m (dots every 10 slots, circle: start)")
    legend_beside(ax, fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def _plot_pair(x: np.ndarray, first: np.ndarray, second: np.ndarray, labels: tuple[str, str], xlabel: str,
               ylabel: str, title: str, path: str | Path, *, tick_every_x: bool = False) -> Path:
    """Two (K,) series over the same (K,) ``x``: ``first`` as circles on a solid line, ``second``
    as squares on a dashed one (robust against non-robust, an exact value against its bound);
    ``tick_every_x`` puts a labelled tick at every x."""
    fig, ax = new_figure(margins={"bottom": 0.19})
    ax.plot(x, first, "o-", label=labels[0])
    ax.plot(x, second, "s--", label=labels[1])
    if tick_every_x:
        ax.set_xticks(x, [f"{v:g}" for v in x])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    legend_below(ax, ncols=2)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def _plot_radius_metric(sweep: RadiusSweep, field: str, scale: float, ylabel: str, title: str, path: str | Path) -> Path:
    r = sweep.radii_m
    order = np.argsort(r)
    return _plot_pair(r[order], sweep.column("robust", field)[order] * scale,
                      sweep.column("non_robust", field)[order] * scale,
                      ("robust: planned for radius R", "non-robust: planned for R = 0"),
                      "uncertainty radius R of both adversaries [m]", ylabel, title, path, tick_every_x=True)


def plot_ee_vs_radius(sweep: RadiusSweep, path: str | Path) -> Path:
    """Worst-case EE [kbit/J] against the radius, robust and non-robust, judged at the true radius."""
    return _plot_radius_metric(sweep, "ee_bit_per_J", 1e-3, "worst-case energy efficiency [kbit/J]",
                               "EE under the true worst case against the uncertainty radius", path)


def plot_secrecy_vs_radius(sweep: RadiusSweep, path: str | Path) -> Path:
    """Average worst-case secrecy rate [kbit/s] against the radius, robust and non-robust."""
    return _plot_radius_metric(sweep, "secrecy_rate_bps", 1e-3, "worst-case secrecy rate [kbit/s]",
                               "Worst-case secrecy rate against the uncertainty radius", path)


def _history(traj: Trajectory, fields: Sequence[str]) -> tuple[np.ndarray, list[np.ndarray]]:
    if not traj.history:
        raise InputError(f"plan '{traj.algorithm}' has no iteration history (Trajectory.history is empty): nothing to plot")
    it = np.array([h.iteration for h in traj.history], dtype=float)
    cols = [np.array([getattr(h, f) for h in traj.history], dtype=float) for f in fields]
    return it, cols


def plot_convergence(traj: Trajectory, path: str | Path) -> Path:
    """Exact EE and its convex lower bound per iteration [kbit/J] (Trajectory.history)."""
    it, (ee, lb) = _history(traj, ("ee_bit_per_J", "lower_bound"))
    return _plot_pair(it, ee * 1e-3, lb * 1e-3,
                      ("exact EE (evaluator, true worst case)", "lower bound (the convex surrogate's value)"),
                      "iteration", "energy efficiency [kbit/J]", f"Convergence of {traj.algorithm}", path)


def plot_energy_convergence(traj: Trajectory, path: str | Path) -> Path:
    """Exact propulsion energy against the planner's upper bound per iteration [kJ]."""
    it, (e, eb) = _history(traj, ("energy_J", "energy_bound_J"))
    if not np.any(np.isfinite(e)):
        raise InputError(f"plan '{traj.algorithm}': its history records no energies (energy_J is missing): nothing to plot")
    return _plot_pair(it, e * 1e-3, eb * 1e-3,
                      ("exact energy, Zeng & Zhang eq. (7)", "upper bound the planner minimises (|a|^2 term)"),
                      "iteration", "propulsion energy [kJ]", f"Convergence of the energy of {traj.algorithm}", path)


def plot_transmit_power(plans: Mapping[str, Trajectory], path: str | Path) -> Path:
    """UAV (and BS) transmit power over the flight time, one panel per plan (label -> plan) [W]."""
    if not plans:
        raise InputError("plot_transmit_power: no plans given")
    fig, axes = new_figure(1, len(plans), sharey=False, squeeze=False, margins={"bottom": 0.24})
    for ax, (label, traj) in zip(axes[0], plans.items()):
        s = traj.scenario
        t = traj.t_s
        ax.step(t, traj.p_u_W, where="post", color="tab:blue", label="UAV p_u")
        ax.axhline(s.uav_peak_W, color="tab:blue", ls=":", lw=0.8, label=f"UAV peak {s.uav_peak_W:g} W")
        ax.axhline(s.uav_avg_W, color="tab:blue", ls="--", lw=0.8, label=f"UAV average limit {s.uav_avg_W:g} W")
        if s.has_bs:
            ax.step(t, traj.p_b_W, where="post", color="0.4", lw=0.8, label="BS p_b")
        ax.set_xlabel("flight time [s]")
        ax.set_ylabel("transmit power [W]")
        ax.set_title(label, fontsize=10)
        legend_below(ax, ncols=2, fontsize=7)
        ax.grid(alpha=0.3)
    return save_figure(fig, path)


def _convergence_figures(traj: Trajectory, out: Path) -> list[Path]:
    """The EE and energy convergence figures of ``traj`` under ``out``, as far as its history holds them."""
    if not traj.history:
        return []
    written = [plot_convergence(traj, out / FIGURE_FILES["convergence_ee"])]
    if any(math.isfinite(h.energy_J) for h in traj.history):
        written.append(plot_energy_convergence(traj, out / FIGURE_FILES["convergence_energy"]))
    return written


def run_figures(out_dir: str | Path, scenario: Scenario, plans: Mapping[str, Trajectory], primary: str = "algorithm1") -> list[Path]:
    """The figures a single run can make from its own plans (``uavrelay validate``).

    Trajectories of all plans; the convergence of ``primary`` (EE and energy, when its history
    holds them); its transmit power. Returns the PNG paths written under ``out_dir``.
    """
    out = Path(out_dir)
    written = [plot_trajectories(scenario, plans, out / FIGURE_FILES["trajectories"])]
    main = plans.get(primary)
    if main is not None:
        written += _convergence_figures(main, out)
        written.append(plot_transmit_power({f"{primary}, UAV peak {main.scenario.uav_peak_W:g} W": main},
                                           out / FIGURE_FILES["transmit_power"]))
    return written


def paper_figures(scenario: Scenario, plan_fn: PlanFn, out_dir: str | Path, jobs: int = 1,
                  radii_m: Sequence[float] = PAPER_RADII_M, peak_powers_W: Sequence[float] = PAPER_PEAK_POWERS_W,
                  progress: Callable[[str, Trajectory], None] | None = None,
                  plans: Mapping[str, Trajectory] | None = None, executor: Executor | None = None) -> list[Path]:
    """Every figure of the paper, with all the optimisations it needs run in one pool of ``jobs``
    (or on ``executor``: :func:`run_plans`).

    One plan per radius (both adversaries the same radius; R = 0 is the non-robust plan) and one
    per UAV peak power (the scenario's other fields unchanged), each saved as
    ``out_dir/plans/KEY.json``; then the radius figures, the transmit-power figure, the
    convergence figures of the plan for the scenario's own peak power, and the trajectories of
    ``plans`` (default: the sweep's plans). Returns the PNG paths.
    """
    out = Path(out_dir)
    scenarios = _radius_scenarios(scenario, radii_m)
    for p in peak_powers_W:
        scenarios[_peak_key(p)] = scenario.with_changes(uav_peak_W=float(p), uav_avg_W=min(scenario.uav_avg_W, float(p)),
                                                        name=f"{scenario.name}-peak{p:g}W")
    computed = run_plans(plan_fn, scenarios, jobs, progress, executor=executor)
    for key, traj in computed.items():
        RunDirectory(out).write_plan(key, traj)
    sweep = _sweep_of(scenario, computed, radii_m)
    written = [plot_ee_vs_radius(sweep, out / FIGURE_FILES["ee_vs_radius"]),
               plot_secrecy_vs_radius(sweep, out / FIGURE_FILES["secrecy_vs_radius"])]
    written.append(plot_transmit_power({f"UAV peak {p:g} W": computed[_peak_key(p)] for p in peak_powers_W},
                                       out / FIGURE_FILES["transmit_power"]))
    own = next((computed[_peak_key(p)] for p in peak_powers_W if math.isclose(p, scenario.uav_peak_W)), None)
    if own is not None:
        written += _convergence_figures(own, out)
    shown = dict(plans) if plans else {f"R = {r:g} m": computed[_radius_key(r)] for r in _sweep_radii(radii_m)}
    written.append(plot_trajectories(scenario, shown, out / FIGURE_FILES["trajectories"]))
    return written


# -- flight figures ----------------------------------------------------------------------------
#: Measured power columns of the flight log, with the legend label each gets.
MEASURED_POWER_COLUMNS = {
    "thrust_power_W": "measured thrust power T.v",
    "drag_power_W": "measured drag power (incl. brake)",
    "shaft_power_W": "measured shaft power",
    "electrical_power_W": "measured electrical power",
    "brake_power_W": "measured brake share",
}


def plot_power_along_flight(
    log: Any,
    scenario: Scenario,
    path: str | Path,
    *,
    plan: Trajectory | None = None,
    identified: PowerCoefficients | None = None,
    title: str = "",
) -> Path:
    """Modelled against measured power along a flight (PNG, 960 x 540 px).

    Upper panel: the measured thrust, drag, shaft and electrical power of the log (those present)
    and the model on the flown velocities (paper c1, c2; floored; identified c1, c2), plus the
    plan's own modelled power when ``plan`` is given. Lower panel: flown airspeed. All in W, m/s.
    ``identified``: the airframe's identified c1, c2 (the summary flight entry's
    ``identified.coefficients``) or None.
    """
    log = as_table(log)
    track = FlownTrack.from_log(log)
    model = modelled_power_along_flight(track, scenario, identified)
    names = log_columns(log)
    fig, (ax, ax_v) = new_figure(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]}, margins={"right": 0.72})
    t = model.t_s

    def line(y: np.ndarray, *args: Any, **kw: Any) -> None:
        ax.plot(*envelope(t, y), *args, **kw)

    for col, label in MEASURED_POWER_COLUMNS.items():
        if col in names and col != "brake_power_W":
            line(log_column(log, col), lw=1.0, label=label)
    line(model.paper_W, "k--", lw=1.2, label="model P(v, a), paper c1 c2 (m a.v apart)")
    line(model.floored_W, "k:", lw=1.4, label="model P + m a.v, floored at 0 (no recovery)")
    if model.identified_W is not None:
        line(model.identified_W, color="tab:purple", ls="-.", lw=1.2, label="model, identified c1 c2")
    if plan is not None:
        slots = np.arange(t[0], t[-1] + plan.dt_s, plan.dt_s)  # one step per slot, repeated each lap
        ax.step(slots, planned_power_at(plan, slots), where="post", color="0.5", lw=0.8, label=f"plan {plan.algorithm}: P(v, a)")
    ax.set_ylabel("power [W]")
    ax.set_title(title or "Modelled against measured propulsion power along the flight")
    legend_beside(ax)
    ax.grid(alpha=0.3)
    ax_v.plot(*envelope(t, track.airspeed_mps), color="tab:blue", lw=1.0)
    ax_v.set_ylabel("airspeed [m/s]")
    ax_v.set_xlabel("simulated time [s]")
    ax_v.grid(alpha=0.3)
    return save_figure(fig, path)


def _label(entry: FlightEntry, index: int) -> str:
    """Two lines: the plan, then airframe and mode (``flight N`` when the entry names none)."""
    rest = ", ".join(v for v in (entry.aircraft, entry.mode) if v)
    return "\n".join(p for p in (entry.plan, rest) if p) or f"flight {index + 1}"


def _text_width_px(fig: Any, text: str, fontsize: float) -> float:
    """Width [px] ``text`` takes on ``fig``'s canvas at ``fontsize`` [pt] (laid out, not drawn)."""
    probe = fig.text(0, 0, text, fontsize=fontsize)
    width = probe.get_window_extent(fig.canvas.get_renderer()).width
    probe.remove()
    return width


def _num(x: Any) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(float(x)) else math.nan


def plot_energy_predicted_vs_measured(flights: Sequence[FlightEntry], path: str | Path) -> Path:
    """Energy of each flight predicted (model, floored, identified) against measured (PNG and SVG).

    ``flights``: the summary's flight entries (:class:`flight_sim.validation.FlightEntry`). Grouped horizontal bars per
    flight, in kJ, first flight on top: ``model_energy_J``, ``model_energy_floored_J``,
    ``model_energy_identified_J`` and the measured ``thrust_power`` and ``drag_power`` energies; a
    failed or not-tracked flight is drawn hatched and labelled so. Flights are rows (their
    two-line names sit beside the bars, not under each other) and the legend is under the axes.
    """
    if not flights:
        raise InputError("plot_energy_predicted_vs_measured: no flights given (summary 'flights' is empty)")
    series = [
        ("model (paper c1, c2)", lambda e: e.model_energy_J, "0.25"),
        ("model floored", lambda e: e.model_energy_floored_J, "0.55"),
        ("model identified", lambda e: e.model_energy_identified_J, "tab:purple"),
        ("measured thrust power", lambda e: e.measured_energy_J.get("thrust_power"), "tab:orange"),
        ("measured drag power", lambda e: e.measured_energy_J.get("drag_power"), "tab:red"),
    ]
    margins = {"left": 0.2, "bottom": 0.16, "top": 0.94}
    fig, ax = new_figure(margins=margins)
    y = np.arange(len(flights))
    height = 0.8 / len(series)
    for k, (label, get, color) in enumerate(series):
        values = np.array([_num(get(e)) for e in flights]) / 1e3
        bars = ax.barh(y + (k - (len(series) - 1) / 2) * height, np.nan_to_num(values), height, label=label, color=color)
        for bar, e in zip(bars, flights):
            if not e.ok:
                bar.set_hatch("//")

    def mark(e: FlightEntry) -> str:
        return "" if e.ok else " (not tracked)" if e.finished else " (failed)"

    def name(e: FlightEntry, i: int) -> str:
        first, _, rest = _label(e, i).partition("\n")
        return first + mark(e) + ("\n" + rest if rest else "")

    # Two label lines per row: the font [pt] shrinks with the rows so neighbouring names never touch.
    row_px = (margins["top"] - margins["bottom"]) * FIGSIZE_IN[1] * DPI / len(flights)
    fontsize = float(np.clip(0.85 * row_px / (2 * 1.25 * DPI / 72), 4.0, 8.0))
    names = [name(e, i) for i, e in enumerate(flights)]
    ax.set_yticks(y, names, fontsize=fontsize)
    widest_px = max(_text_width_px(fig, n, fontsize) for n in names)  # the widest name sets the left margin
    fig.subplots_adjust(left=min(0.5, (widest_px + 0.2 * DPI) / (FIGSIZE_IN[0] * DPI)))
    ax.set_ylim(len(flights) - 0.5, -0.5)  # the first flight on top
    ax.set_xlabel("energy over the flight [kJ]")
    ax.set_title("Propulsion energy: the paper's model against the JSBSim measurement")
    legend_below(ax, ncols=len(series), centre_x=0.5)
    ax.grid(axis="x", alpha=0.3)
    return save_figure(fig, path)
