"""Figures: valid PNGs of the documented size that are not blank, and sweeps that judge correctly.

The planning callable here is analytic (a circle whose radius grows with the adversaries'
uncertainty radius, tests/synthetic_run.py), so the parallel sweep is checked against the same
plans made in-process, and the judging against the evaluator directly; the worker processes are
real (concurrent.futures, spawn).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from flight_sim.flown_track import FlownTrack
from flight_sim.modelled_power import FlightLogError, modelled_power_along_flight, planned_power_at
from planner.energy import PowerCoefficients
from planner.evaluate import evaluate
from uavrelay.figures import (
    DPI,
    FIGSIZE_IN,
    FIGURE_FILES,
    RadiusSweep,
    paper_figures,
    plot_convergence,
    plot_ee_vs_radius,
    plot_energy_convergence,
    plot_energy_predicted_vs_measured,
    plot_power_along_flight,
    plot_secrecy_vs_radius,
    radius_sweep,
    run_figures,
    run_plans,
    with_radius,
)
from synthetic_run import circle_plan, flight_log, paper_scenario, summary_dict, typed_summary

N = 40
EXPECTED_PX = (round(FIGSIZE_IN[0] * DPI), round(FIGSIZE_IN[1] * DPI))


def plan_for(scenario):
    """Module-level (picklable) planning callable: a circle south of the user, wider for larger disks."""
    r = max((d.radius_m for d in scenario.adversaries), default=0.0)
    return circle_plan(scenario, radius_m=60.0 + 0.5 * r, algorithm="synthetic")


def assert_png(path: Path) -> None:
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    width, height = struct.unpack(">II", data[16:24])  # IHDR
    assert (width, height) == EXPECTED_PX, f"{path}: {width}x{height}, expected {EXPECTED_PX}"
    gray = np.asarray(Image.open(path).convert("L"), dtype=float)
    # Not blank: a white canvas has variance 0; axes, text and curves give a spread well above 100.
    assert gray.var() > 100.0, f"{path}: pixel variance {gray.var():.1f}, looks blank"
    assert np.mean(gray < 250) > 0.01, f"{path}: under 1 % of the pixels are drawn"


@pytest.fixture(scope="module")
def scenario():
    return paper_scenario(N)


def test_run_figures(scenario, tmp_path):
    plans = {"algorithm1": circle_plan(scenario), "circular": circle_plan(scenario, center_m=(300.0, 100.0), radius_m=200.0)}
    paths = run_figures(tmp_path, scenario, plans)
    assert [p.name for p in paths] == [FIGURE_FILES[k] for k in ("trajectories", "convergence_ee", "convergence_energy", "transmit_power")]
    for p in paths:
        assert_png(p)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temporary files


def test_convergence_needs_history(scenario, tmp_path):
    bare = circle_plan(scenario, iterations=0)
    with pytest.raises(ValueError, match="no iteration history"):
        plot_convergence(bare, tmp_path / "c.png")
    with pytest.raises(ValueError, match="no iteration history"):
        plot_energy_convergence(bare, tmp_path / "e.png")
    assert run_figures(tmp_path, scenario, {"algorithm1": bare})[-1].name == FIGURE_FILES["transmit_power"]


def test_radius_sweep_judges_under_the_true_worst_case(scenario, tmp_path):
    radii = (60.0, 30.0, 0.0)
    sweep = radius_sweep(scenario, plan_for, radii, jobs=1)
    np.testing.assert_array_equal(sweep.radii_m, radii)
    non_robust = plan_for(with_radius(scenario, 0.0))
    for k, r in enumerate(radii):
        truth = with_radius(scenario, r)
        assert sweep.robust[k] == evaluate(plan_for(truth), truth)
        assert sweep.non_robust[k] == evaluate(non_robust, truth)
    # The same plan judged under a larger disk can only lose secrecy (D_a shrinks as R grows).
    ee = sweep.column("non_robust", "ee_bit_per_J")
    assert np.all(np.diff(ee) >= 0) and ee[0] < ee[-1]
    assert sweep.robust[-1] == sweep.non_robust[-1]  # at R = 0 the two coincide
    for fn, name in ((plot_ee_vs_radius, "ee.png"), (plot_secrecy_vs_radius, "wcsr.png")):
        assert_png(fn(sweep, tmp_path / name))


def test_parallel_plans_match_in_process(scenario):
    scenarios = {f"r{r:g}": with_radius(scenario, r) for r in (60.0, 45.0, 30.0)}
    seen = []
    parallel = run_plans(plan_for, scenarios, jobs=2, progress=lambda key, traj: seen.append(key))
    assert list(parallel) == list(scenarios) and sorted(seen) == sorted(scenarios)
    for key, sc in scenarios.items():
        np.testing.assert_array_equal(parallel[key].q_m, plan_for(sc).q_m)
    with pytest.raises(ValueError, match="cannot be sent to worker processes"):
        run_plans(lambda s: plan_for(s), scenarios, jobs=2)


@pytest.mark.slow
def test_paper_figures_in_worker_processes(scenario, tmp_path):
    paths = paper_figures(scenario, plan_for, tmp_path, jobs=2, radii_m=(60.0, 45.0, 30.0, 0.0))
    names = {p.name for p in paths}
    assert names == set(FIGURE_FILES.values())
    for p in paths:
        assert_png(p)
    # every optimisation is kept: 4 radii and 2 peak powers
    assert len(list((tmp_path / "plans").glob("*.json"))) == 6


def test_radius_sweep_shape_check(scenario):
    m = evaluate(circle_plan(scenario))
    with pytest.raises(ValueError, match="2 radii but 1 robust"):
        RadiusSweep(np.array([1.0, 2.0]), (m,), (m, m))


def test_modelled_power_along_a_steady_turn(scenario):
    """In a steady coordinated turn the model is constant: c1 V^3 + c2/V (1 + (V^2/r)^2 / g^2)."""
    speed, radius = 20.0, 150.0
    log = flight_log(scenario, radius_m=radius, speed_mps=speed, duration_s=10.0)
    model = modelled_power_along_flight(log, scenario, PowerCoefficients(2e-3, 1000.0))
    g, c1, c2 = scenario.g_mps2, scenario.c1_kg_per_m, scenario.c2_kg_m3_per_s4
    expected = c1 * speed**3 + c2 / speed * (1 + (speed**2 / radius) ** 2 / g**2)
    inner = slice(1, -1)  # central differences are exact to O(dt^2) inside, one-sided at the ends
    np.testing.assert_allclose(model.paper_W[inner], expected, rtol=1e-3)
    np.testing.assert_allclose(model.floored_W[inner], expected, rtol=1e-3)  # a.v = 0: nothing to floor
    np.testing.assert_allclose(model.identified_W[inner], 2e-3 * speed**3 + 1000.0 / speed * (1 + (speed**2 / radius) ** 2 / g**2), rtol=1e-3)
    with pytest.raises(FlightLogError, match="'vn_mps' is missing"):
        modelled_power_along_flight(log.drop(["vn_mps"]), scenario)


def test_modelled_power_integrates_to_the_flight_energies(scenario):
    """The power series and flight_sim.energy_meter.predict_energies agree: step sums = its energies."""
    energy_meter = pytest.importorskip("flight_sim.energy_meter")
    log = flight_log(scenario, duration_s=10.0)
    t = log["t_s"].to_numpy()
    # a speed change, so that the kinetic term and the floor both matter
    speed = 20.0 + 4.0 * np.sin(0.5 * t)
    ve, vn = log["ve_mps"].to_numpy() * speed / 20.0, log["vn_mps"].to_numpy() * speed / 20.0
    log = log.set_column(log.column_names.index("ve_mps"), "ve_mps", [ve]).set_column(log.column_names.index("vn_mps"), "vn_mps", [vn])
    model = modelled_power_along_flight(log, scenario, PowerCoefficients(2e-3, 1000.0))
    pred = energy_meter.predict_energies(FlownTrack.from_log(log), scenario, PowerCoefficients(2e-3, 1000.0))
    dt = np.diff(t)
    kinetic = 0.5 * scenario.mass_kg * (speed[-1] ** 2 - speed[0] ** 2)
    assert np.sum(model.paper_W[:-1] * dt) + kinetic == pytest.approx(pred.model_J, rel=1e-9)
    assert np.sum(model.floored_W[:-1] * dt) == pytest.approx(pred.floored_J, rel=1e-9)
    assert np.sum(model.identified_W[:-1] * dt) + kinetic == pytest.approx(pred.identified_J, rel=1e-9)


def test_planned_power_repeats_each_lap(scenario):
    plan = circle_plan(scenario)
    t = np.array([0.0, scenario.dt_s * 3.5, scenario.horizon_s + scenario.dt_s * 3.5])
    p = planned_power_at(plan, t)
    assert p[1] == p[2]


def test_flight_figures(scenario, tmp_path):
    plan = circle_plan(scenario)
    log = flight_log(scenario, duration_s=15.0)
    summary = typed_summary(summary_dict({"algorithm1": plan}))
    assert_png(plot_power_along_flight(log, scenario, tmp_path / "flight_power.png", plan=plan, identified=summary.flight.identified.coefficients))
    assert_png(plot_energy_predicted_vs_measured(summary.flights, tmp_path / "flight_energy.png"))
    with pytest.raises(ValueError, match="no flights"):
        plot_energy_predicted_vs_measured([], tmp_path / "none.png")


def test_envelope_keeps_the_extremes():
    from uavrelay.figures import envelope

    t = np.linspace(0.0, 120.0, 6000)
    y = np.sin(t)
    y[1234] = 50.0  # a one-sample spike
    y[4321] = -50.0
    tk, yk = envelope(t, y, max_points=1500)
    assert len(tk) <= 1500 + 3 and np.all(np.diff(tk) > 0)
    assert yk.max() == 50.0 and yk.min() == -50.0 and tk[0] == t[0] and tk[-1] == t[-1]
    short_t, short_y = envelope(t[:100], y[:100])
    np.testing.assert_array_equal(short_y, y[:100])


# -- layout: no text over text, no legend over data ----------------------------------------------
def _drawn_texts(fig):
    """Every visible, non-empty Text the canvas drew, as (text, window bbox): titles, axis labels,
    annotations, legend entries and the tick labels of ticks inside the view limits."""
    from matplotlib.text import Text

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    tick_labels, shown = set(), []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            pad = 1e-9 * max(1.0, abs(hi - lo))
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                for label in (tick.label1, tick.label2):
                    tick_labels.add(id(label))
                    if label.get_visible() and label.get_text().strip() and lo - pad <= tick.get_loc() <= hi + pad:
                        shown.append(label)
    shown += [t for t in fig.findobj(Text) if id(t) not in tick_labels and t.get_visible() and t.get_text().strip()]
    return [(t, t.get_window_extent(renderer)) for t in shown]


def _overlapping_texts(fig, tol_px: float = 1.0):
    """Pairs of drawn texts whose boxes overlap by more than ``tol_px``, and texts (or legends)
    that reach past the figure's edge (cut off), as (text, "off the figure")."""
    boxes = _drawn_texts(fig)
    w_px, h_px = fig.bbox.width, fig.bbox.height
    renderer = fig.canvas.get_renderer()
    edges = [(t.get_text(), b) for t, b in boxes]
    edges += [("legend", ax.get_legend().get_window_extent(renderer)) for ax in fig.axes if ax.get_legend()]
    bad = [(text, "off the figure") for text, b in edges
           if b.x0 < -tol_px or b.y0 < -tol_px or b.x1 > w_px + tol_px or b.y1 > h_px + tol_px]
    for i, (ta, a) in enumerate(boxes):
        for tb, b in boxes[i + 1:]:
            w = min(a.x1, b.x1) - max(a.x0, b.x0)
            h = min(a.y1, b.y1) - max(a.y0, b.y0)
            if w > tol_px and h > tol_px:
                bad.append((ta.get_text(), tb.get_text()))
    return bad


def _densified(xy, joined: bool, step_px: float = 2.0):
    """Display points of a line: its vertices, and for a drawn line points every ``step_px``
    along each segment too (an axhline has only its two ends as vertices)."""
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if not joined or len(xy) < 2:
        return xy
    parts = [xy]
    for a, b in zip(xy[:-1], xy[1:]):
        n = int(np.hypot(*(b - a)) // step_px)
        if n > 1:
            parts.append(a + (b - a) * np.linspace(0, 1, n)[:, None])
    return np.vstack(parts)


def _legend_over_data(fig):
    """(legend, what it covers) for each legend whose box holds a drawn data point or bar."""
    from matplotlib.patches import Rectangle

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    bad = []
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        box = leg.get_window_extent(renderer)
        for line in ax.get_lines():
            xy = _densified(line.get_transform().transform(line.get_xydata()), line.get_linestyle() not in ("None", "", " "))
            inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
            if inside.any():
                bad.append((ax.get_title(), line.get_label(), int(inside.sum())))
        for patch in ax.patches:
            if isinstance(patch, Rectangle) and patch.get_height() > 0:
                bb = patch.get_window_extent(renderer)
                if min(bb.x1, box.x1) - max(bb.x0, box.x0) > 1 and min(bb.y1, box.y1) - max(bb.y0, box.y0) > 1:
                    bad.append((ax.get_title(), patch.get_label(), 1))
    return bad


@pytest.fixture
def drawn(monkeypatch):
    """The figures the plot functions save, captured as they are written (files still written)."""
    import uavrelay.figures as figures

    figs = {}
    real = figures.save_figure

    def keep(fig, path):
        figs[Path(path).name] = fig
        return real(fig, path)

    monkeypatch.setattr(figures, "save_figure", keep)
    return figs


def test_every_figure_is_legible_png_and_svg(scenario, tmp_path, drawn):
    """Each figure of a run, on a realistic summary (16 flights, two airframes, a failed and a
    not-tracked one): no two drawn text boxes overlap, no legend covers a data point or a bar,
    and each is written as a 200 dpi PNG and an SVG beside it."""
    from synthetic_run import add_flight_aware, validation_summary

    plans = {"algorithm1": circle_plan(scenario), "circular": circle_plan(scenario, center_m=(300.0, 100.0), radius_m=200.0),
             "zeng_ee": circle_plan(scenario, radius_m=120.0, algorithm="zeng_ee"),
             "flight_aware_paper_uav": circle_plan(scenario, radius_m=90.0, algorithm="flight_aware_paper_uav"),
             "flight_aware_aerosonde": circle_plan(scenario, radius_m=100.0, algorithm="flight_aware_aerosonde")}
    summary = typed_summary(validation_summary(plans))
    assert len(summary.flights) >= 10
    run_figures(tmp_path, scenario, plans)
    sweep = radius_sweep(scenario, plan_for, (60.0, 45.0, 30.0, 0.0), jobs=1)
    plot_ee_vs_radius(sweep, tmp_path / FIGURE_FILES["ee_vs_radius"])
    plot_secrecy_vs_radius(sweep, tmp_path / FIGURE_FILES["secrecy_vs_radius"])
    from uavrelay.figures import plot_transmit_power

    plot_transmit_power({"UAV peak 1 W": plans["algorithm1"], "UAV peak 3 W": plans["circular"]}, tmp_path / "transmit_two.png")
    log = flight_log(scenario, duration_s=15.0)
    plot_power_along_flight(log, scenario, tmp_path / "flight_power.png", plan=plans["algorithm1"],
                            identified=summary.flight.identified.coefficients)
    plot_energy_predicted_vs_measured(summary.flights, tmp_path / "flight_energy.png")
    assert len(drawn) == 9, sorted(drawn)
    problems = {name: (_overlapping_texts(fig), _legend_over_data(fig)) for name, fig in drawn.items()}
    assert not {k: v for k, v in problems.items() if v[0] or v[1]}, "overlapping texts, or a legend over data"
    for name in drawn:
        assert_png(tmp_path / name)
        svg = (tmp_path / name).with_suffix(".svg").read_text()
        assert svg.lstrip().startswith("<?xml") and "<svg" in svg


def test_the_overlap_check_sees_overlaps(scenario, tmp_path):
    """The checks above can fail: two labels at one spot, a legend in the middle of a curve."""
    from uavrelay.figures import new_figure

    fig, ax = new_figure()
    ax.plot([0, 1, 2], [0, 1, 0], label="a curve")
    ax.text(1.0, 0.5, "one label")
    ax.text(1.0, 0.5, "another label")
    ax.legend(loc="center")
    assert ("one label", "another label") in _overlapping_texts(fig)
    ax.plot(np.linspace(0, 2, 101), np.full(101, 0.5))
    assert _legend_over_data(fig)
