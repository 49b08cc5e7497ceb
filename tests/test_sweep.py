"""uavrelay sweep (issue 10): the sweep file, cases on a real dask LocalCluster (2 worker processes),
per-case files and resume, failed cases as rows, the report.

Small cases: the paper geometry at N = 40 slots; plan-only cases over a 60 s horizon (Algorithm 1
in about 1.5 s), flown cases over 90 s (the shortest horizon at N = 40 whose flight-aware plan
for paper_uav exists: at 60 s no loop through the start fits paper_uav's speed range, which the
solver-failure test uses).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import cloudpickle
import numpy as np
import pytest

from uavrelay.cli import main
from uavrelay.sweep import (SweepError, SweepReporter, expand_cases, load_sweep, read_results, run_case, run_sweep)

# The case function below kills its worker process; dask's workers import this module by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

CONTRACT_COLUMNS = ("case_id", "plan", "status", "reason", "ee_bit_per_J", "energy_paper_J", "energy_floored_J",
                    "bound_ee_bit_per_J", "aircraft", "mode", "flown_ee_bit_per_J", "measured_energy_J",
                    "energy_error_pct", "energy_error_floored_pct", "own_model_error_pct", "brake_J",
                    "track_error_rms_m", "plan_seconds", "fly_seconds")


def _write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


PLAN_ONLY = """
base = "paper"
algorithms = ["algorithm1"]
aircraft = []
[axes]
"adversary.0.radius_m" = {radii}
"mission.slots" = [40]
"mission.horizon_s" = [60.0]
"""


@pytest.fixture(scope="module")
def engine():
    from uavrelay.engine import dask_executor

    with dask_executor(workers=2) as eng:
        yield eng


# -- the sweep file ---------------------------------------------------------------------------
@pytest.mark.parametrize("body, expected", [
    ('[axes]\n"uav.wingspan_m" = [1.0]\n', "sweep axis 'uav.wingspan_m': unknown field"),
    ('[axes]\n"adversary.0.radius_m" = []\n', "sweep axis 'adversary.0.radius_m' = []: an empty axis"),
    # adversary 0 is centred 200 m from the user: a 250 m disk covers the user
    ('[axes]\n"adversary.0.radius_m" = [30.0, 250.0]\n', "sweep axis 'adversary.0.radius_m' = 250: scenario field 'adversary[0].radius_m' = 250.0"),
    ('[axes]\n"mission.slots" = [40.5]\n', "sweep axis 'mission.slots' = 40.5: must be a whole number"),
    ('[sample]\nn = 0\n"nodes.user_m" = { low = [-10.0, -10.0], high = [10.0, 10.0] }\n', "sweep sample 'n' = 0"),
    ('algorithms = ["algorithm9"]\n', "sweep key 'algorithms': unknown 'algorithm9'"),
    ('colour = "red"\n', "sweep key 'colour': unknown"),
])
def test_a_bad_sweep_file_is_one_line_before_any_work(tmp_path: Path, capsys, body: str, expected: str) -> None:
    path = _write(tmp_path, 'base = "paper"\n' + body)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert expected in err
    assert not out.exists()  # nothing was started or written


def test_cases_are_the_grid_times_the_seeded_geometries(tmp_path: Path) -> None:
    text = """
base = "paper"
[axes]
"adversary.0.radius_m" = [0.0, 60.0]
"uav.c1_scale" = [1.0, 2.0]
"wind.speed_mps" = [3.0]
"wind.towards_deg" = [90.0]
[sample]
n = 3
seed = 7
include_base = true
"adversary.1.center_m" = { low = [-150.0, 40.0], high = [150.0, 260.0] }
"""
    spec = load_sweep(_write(tmp_path, text))
    cases = expand_cases(spec)
    assert len(cases) == 4 * (1 + 3)
    assert len({c.key for c in cases}) == len(cases)
    assert [c.sample_index for c in cases[:4]] == [None] * 4 and cases[4].sample_index == 0
    c = cases[3]  # radius 60, c1 x 2, base geometry
    assert c.scenario.adversaries[0].radius_m == 60.0
    assert c.scenario.c1_kg_per_m == pytest.approx(2 * 9.26e-4)
    assert c.scenario.wind_en_mps == pytest.approx((3.0, 0.0), abs=1e-12)  # towards 90 deg = east
    assert c.scenario.adversaries[1].center_m == (0.0, 100.0)  # the base's own
    drawn = {cases[i].scenario.adversaries[1].center_m for i in range(4, 16)}
    assert len(drawn) == 3 and all(-150 <= x <= 150 and 40 <= y <= 260 for x, y in drawn)
    # the same seed draws the same cases (and keys); another seed others
    assert [k.key for k in expand_cases(load_sweep(_write(tmp_path, text)))] == [k.key for k in cases]
    other = expand_cases(load_sweep(_write(tmp_path, text.replace("seed = 7", "seed = 8"), "b.toml")))
    assert {k.key for k in other[4:]}.isdisjoint({k.key for k in cases[4:]})


def test_the_default_sweep_is_valid() -> None:
    spec = load_sweep(None)
    cases = expand_cases(spec)
    assert {"adversary.0.radius_m", "uav.recovery_efficiency"} <= set(spec.columns)
    assert set(spec.aircraft) == {"paper_uav", "aerosonde"} and spec.flight_aware
    assert len({c.sample_index for c in cases}) >= 2  # the paper geometry and random ones


# -- on a LocalCluster ------------------------------------------------------------------------
def test_a_flown_sweep_writes_rows_cases_and_the_report(tmp_path: Path, engine) -> None:
    text = """
base = "paper"
algorithms = ["algorithm1"]
aircraft = ["paper_uav"]
modes = ["tracking"]
[axes]
"adversary.0.radius_m" = [30.0, 60.0]
"mission.slots" = [40]
"mission.horizon_s" = [90.0]
"""
    spec = load_sweep(_write(tmp_path, text))
    run = run_sweep(spec, tmp_path / "out", executor=engine.executor, engine=engine.description)
    assert (run.cases, run.computed, run.resumed, run.failed) == (2, 2, 0, ())
    rows = read_results(run.results_path)
    assert set(CONTRACT_COLUMNS) <= set(rows[0]) and "adversary.0.radius_m" in rows[0]
    for radius in (30.0, 60.0):
        rs = [r for r in rows if r["adversary.0.radius_m"] == radius]
        planned = {r["plan"]: r for r in rs if r["aircraft"] is None}
        flown = {r["plan"]: r for r in rs if r["aircraft"] == "paper_uav"}
        assert set(planned) == set(flown) == {"algorithm1", "flight_aware_paper_uav"}
        assert all(r["status"] == "ok" and r["ee_bit_per_J"] > 0 for r in planned.values())
        assert 0 < planned["algorithm1"]["ee_bit_per_J"] <= planned["algorithm1"]["bound_ee_bit_per_J"]
        for r in flown.values():
            assert r["mode"] == "tracking" and r["status"] in ("ok", "not tracked")
            assert r["measured_energy_J"] > 0 and r["brake_J"] >= 0 and r["fly_seconds"] > 0
            # the model error is the paper model's energy on the flown track against the thrust work
            assert -100 < r["energy_error_pct"] < 100 and r["own_model_error_pct"] is not None
            assert r["ee_bit_per_J"] == planned[r["plan"]]["ee_bit_per_J"]
        assert flown["flight_aware_paper_uav"]["plan_eta"] == 0.0 and planned["algorithm1"]["plan_eta"] == 1.0
    # one file per case, and results.parquet is their union
    files = sorted((tmp_path / "out" / "cases").glob("*.parquet"))
    assert len(files) == 2 and sum(len(read_results(f)) for f in files) == len(rows)
    report = (tmp_path / "out" / "sweep_report.md").read_text()
    assert "paper_uav-tracking" in report and "## Robust against non-robust" in report
    for stem in ("sweep_model_error", "sweep_ee_vs_bound"):
        assert (tmp_path / "out" / "figures" / f"{stem}.png").stat().st_size > 0
        assert (tmp_path / "out" / "figures" / f"{stem}.svg").stat().st_size > 0


class _StopAfterFirst(SweepReporter):
    """Ctrl-C after the first finished case (as the CLI would see it)."""

    def case_done(self, case, failed, message) -> None:
        raise KeyboardInterrupt


def test_an_interrupted_sweep_resumes_without_recomputing(tmp_path: Path, engine) -> None:
    spec = load_sweep(_write(tmp_path, PLAN_ONLY.format(radii="[0.0, 20.0, 40.0, 60.0]")))
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor=engine.executor, reporter=_StopAfterFirst())
    first = list((out / "cases").glob("*.parquet"))
    assert len(first) == 1 and not (out / "results.parquet").exists()
    stamp = first[0].stat().st_mtime_ns
    run = run_sweep(spec, out, executor=engine.executor)
    assert (run.cases, run.resumed, run.computed, run.failed) == (4, 1, 3, ())
    assert first[0].stat().st_mtime_ns == stamp  # the finished case was not recomputed
    rows = read_results(run.results_path)
    assert sorted(r["adversary.0.radius_m"] for r in rows) == [0.0, 20.0, 40.0, 60.0]
    assert all(r["status"] == "ok" for r in rows)
    again = run_sweep(spec, out, executor=engine.executor)
    assert (again.resumed, again.computed) == (4, 0)


def killing_case(case):
    """The test-only hook: the second case ends its worker process (as a JSBSim abort or the OOM
    killer would), every other case runs normally."""
    if case.index == 1:
        os._exit(3)
    return run_case(case)


def test_a_case_that_kills_its_worker_is_a_failed_row_and_the_sweep_goes_on(tmp_path: Path, engine) -> None:
    spec = load_sweep(_write(tmp_path, PLAN_ONLY.format(radii="[0.0, 30.0, 60.0]")))
    out = tmp_path / "out"
    run = run_sweep(spec, out, executor=engine.executor, case_fn=killing_case)
    cases = expand_cases(spec)
    assert run.failed == (cases[1].case_id,) and run.computed == 3
    rows = read_results(run.results_path)
    dead = [r for r in rows if r["case_id"] == cases[1].case_id]
    assert len(dead) == 1 and dead[0]["plan"] is None and dead[0]["status"] == "failed"
    assert dead[0]["reason"].startswith("worker killed") and dead[0]["adversary.0.radius_m"] == 30.0
    assert all(r["status"] == "ok" for r in rows if r["case_id"] != cases[1].case_id)
    assert not (out / "cases" / f"{cases[1].key}.parquet").exists()  # so the next run tries it again
    assert "worker killed" in (out / "sweep_report.md").read_text()
    rerun = run_sweep(spec, out, executor=engine.executor)
    assert (rerun.resumed, rerun.computed, rerun.failed) == (2, 1, ())


def test_a_solver_failure_is_a_row_and_the_command_exits_1(tmp_path: Path, capsys) -> None:
    """At T = 60 s no loop through the start fits paper_uav's speed range (v >= 1.3 x stall), so
    its flight-aware plan fails; Algorithm 1 plans and flies."""
    path = _write(tmp_path, """
base = "paper"
algorithms = ["algorithm1"]
aircraft = ["paper_uav"]
[axes]
"mission.slots" = [40]
"mission.horizon_s" = [60.0]
""")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 1
    err = capsys.readouterr().err
    assert "1 of 1 cases failed" in err
    rows = read_results(out / "results.parquet")
    fa = [r for r in rows if r["plan"] == "flight_aware_paper_uav"]
    assert len(fa) == 1 and fa[0]["status"] == "failed" and fa[0]["reason"].startswith("planning:")
    flown = [r for r in rows if r["plan"] == "algorithm1" and r["aircraft"] == "paper_uav"]
    assert len(flown) == 1 and flown[0]["measured_energy_J"] > 0
    assert len(list((out / "cases").glob("*.parquet"))) == 1  # a finished case, failures and all: not re-run


def test_sweep_error_is_an_input_error() -> None:
    from planner.errors import InputError

    assert issubclass(SweepError, InputError)


def test_a_case_plans_through_the_plan_cache(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("UAVRELAY_CACHE_DIR", str(tmp_path / "cache"))
    spec = load_sweep(_write(tmp_path, PLAN_ONLY.format(radii="[45.0]")))
    case, = expand_cases(spec)
    first, second = run_case(case), run_case(case)
    assert [r["plan_cached"] for r in first.rows] == [False] and [r["plan_cached"] for r in second.rows] == [True]
    assert second.rows[0]["ee_bit_per_J"] == first.rows[0]["ee_bit_per_J"]
    uncached, = expand_cases(spec, cache=False)
    assert uncached.key == case.key and run_case(uncached).rows[0]["plan_cached"] is False


def test_figures_and_validate_plan_on_the_same_dask_engine(tmp_path: Path) -> None:
    """planner.parallel.plan_in_parallel takes any Executor; uavrelay's DaskExecutor starts its
    LocalCluster at the first task and gives the plans planning in this process gives."""
    from planner.algorithms import algorithm1
    from planner.scenario import load_scenario
    from uavrelay.engine import DaskExecutor
    from uavrelay.figures import run_plans, with_radius

    base = load_scenario("paper").with_changes(slots=40, horizon_s=60.0)
    scenarios = {f"r{r:g}": with_radius(base, r) for r in (15.0, 35.0)}
    executor = DaskExecutor(workers=2)
    assert executor.engine is None  # nothing started yet
    with executor:
        on_dask = run_plans(algorithm1, scenarios, executor=executor)
        assert executor.engine is not None and "LocalCluster of 2" in executor.engine.description
    assert executor.engine is None
    here = run_plans(algorithm1, scenarios, jobs=1)
    assert list(on_dask) == list(scenarios)
    for key in scenarios:
        assert on_dask[key].iterations == here[key].iterations
        np.testing.assert_allclose(on_dask[key].q_m, here[key].q_m, rtol=1e-9, atol=1e-9)


def test_the_command_runs_on_an_existing_scheduler(tmp_path: Path, engine, monkeypatch, capsys) -> None:
    """The cluster form: $DASK_SCHEDULER_ADDRESS (here the fixture's LocalCluster) instead of a new cluster."""
    address = engine.client.scheduler.address
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)
    path = _write(tmp_path, PLAN_ONLY.format(radii="[25.0]"))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "2"]) == 2  # its own workers
    assert "--workers with a scheduler" in capsys.readouterr().err
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 0
    assert f"the Dask scheduler at {address}" in capsys.readouterr().err
    rows = read_results(tmp_path / "out" / "results.parquet")
    assert [(r["plan"], r["status"]) for r in rows] == [("algorithm1", "ok")]


def test_the_report_pairs_flight_aware_with_the_paper_model_plan_only() -> None:
    from uavrelay.sweep_report import distribution, flight_aware_pairs, robust_by_radius

    d = distribution([5.0, 1.0, None, 3.0, 2.0, 4.0, float("nan")])
    assert (d["n"], d["median"], d["min"], d["max"]) == (5, 3.0, 1.0, 5.0)
    assert d["p10"] == pytest.approx(1.4)  # numpy's linear interpolation: 1 + 0.4 (2 - 1)

    def flown(case, plan, eta, ee):
        return {"case_id": case, "plan": plan, "aircraft": "paper_uav", "mode": "tracking", "plan_eta": eta,
                "status": "ok", "flown_ee_bit_per_J": ee}

    rows = [flown("a", "algorithm1", 1.0, 100.0), flown("a", "flight_aware_paper_uav", 0.0, 120.0),
            flown("b", "algorithm1", 0.0, 110.0), flown("b", "flight_aware_paper_uav", 0.0, 120.0),  # eta 0: not paired
            flown("c", "algorithm1", 1.0, None), flown("c", "flight_aware_paper_uav", 0.0, 130.0)]   # not tracked
    assert flight_aware_pairs(rows) == {"paper_uav-tracking": [(100.0, 120.0)]}
    planned = [{"case_id": "a", "plan": p, "aircraft": None, "status": "ok", "ee_bit_per_J": ee, "adversary.0.radius_m": 30.0}
               for p, ee in (("algorithm1", 105.0), ("non_robust", 100.0))]
    assert robust_by_radius(planned, "adversary.0.radius_m") == {30.0: [(100.0, 105.0)]}


def test_dashboard_is_served_on_loopback():
    """``--dashboard``: a LocalCluster's dashboard answers on 127.0.0.1 (and only there)."""
    import urllib.parse
    import urllib.request

    from uavrelay.engine import dask_executor

    with dask_executor(None, workers=1, dashboard=True) as engine:
        link = engine.dashboard_link
        assert link is not None, "no dashboard (is bokeh installed?)"
        url = urllib.parse.urlparse(link)
        assert url.hostname == "127.0.0.1"
        with urllib.request.urlopen(link, timeout=30) as page:
            assert page.status == 200
