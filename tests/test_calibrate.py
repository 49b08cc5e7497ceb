"""``uavrelay calibrate`` (uavrelay.pipeline.run_calibrate): plan -> fly -> fit c1, c2 to the flight's
own log -> re-plan, on the paper scenario with N = 60 slots (dt = 2 s) so that each round is a few
seconds of planning and two minutes of simulated flight. Clarabel plans and JSBSim flies for real."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from planner.scenario import load_scenario
from uavrelay.pipeline import run_calibrate

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory):
    scenario = load_scenario("paper").with_changes(name="paper-coarse", slots=60)
    out = tmp_path_factory.mktemp("calibrate")
    return run_calibrate(scenario, out, aircraft="aerosonde", iterations=3), scenario


def test_calibration_moves_from_the_papers_coefficients_to_the_airframes(calibrated):
    run, scenario = calibrated
    first = run.iterations[0]
    # iteration 0 plans with the scenario's (the paper's) coefficients ...
    assert (first.c1_kg_per_m, first.c2_kg_m3_per_s4) == (scenario.c1_kg_per_m, scenario.c2_kg_m3_per_s4)
    assert all(r.status == "ok" for r in run.iterations)
    # ... whose model, 15 times below the Aerosonde's c1, misses its thrust work by far (-43 % when
    # measured); the fit from the flight log lands near the trimmed identification (c1 = 0.0139
    # kg/m; measured 0.0140) and the next plan, made with it, is priced far closer to its flight.
    # (At this coarse slot length the eta = 0 model on the flown log over-counts by about 12 %:
    # the altitude hold trades speed for height, which a horizontal model floors; at N = 200
    # validate measures 1-2 %.)
    assert first.own_model_error_pct < -25.0
    fitted = first.fitted
    assert 0.011 < fitted.c1_kg_per_m < 0.017
    assert fitted.c1_ci95[0] <= fitted.c1_kg_per_m <= fitted.c1_ci95[1]
    second = run.iterations[1]
    assert second.c1_kg_per_m == fitted.c1_kg_per_m and second.c2_kg_m3_per_s4 == fitted.c2_kg_m3_per_s4
    assert abs(second.own_model_error_pct) < abs(first.own_model_error_pct) / 2
    # the flown EE gains by half, then settles (less than 1 % change) within the 3 rounds
    assert second.flown_ee_bit_per_J > 1.3 * first.flown_ee_bit_per_J
    assert run.converged


def test_calibration_is_written_to_the_summary_and_the_report(calibrated):
    run, _ = calibrated
    summary = json.loads((run.out_dir / "summary.json").read_text())
    cal = summary["calibration"]
    assert len(cal) == len(run.iterations) and summary["calibration_converged"] == run.converged
    for r in cal:  # CONTRACT.md "Flight-aware plans": summary.calibration
        assert {"c1_kg_per_m", "c2_kg_m3_per_s4", "plan_ee_bit_per_J", "flown_ee_bit_per_J", "own_model_error_pct"} <= set(r)
    report = (run.out_dir / "report.md").read_text()
    for r in cal:
        assert f"{r['flown_ee_bit_per_J']:.1f}" in report
    assert {p.stem for p in (run.out_dir / "plans").glob("*.json")} == {f"calibration_{k}" for k in range(len(cal))}


def test_calibrate_rejects_bad_options_in_one_line(tmp_path: Path):
    for args in (["--iterations", "0"], ["--aircraft", "no_such_plane"], ["--scenario", str(tmp_path / "none.toml")]):
        proc = subprocess.run([sys.executable, "-m", "uavrelay", "calibrate", *args, "--out", str(tmp_path / "x")],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
        assert not (tmp_path / "x").exists()
