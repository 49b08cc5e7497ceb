"""``uavrelay validate`` and ``uavrelay fly`` end to end, through the real console entry point:
Clarabel plans, JSBSim flies, the run directory holds every CONTRACT.md file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

CONTRACT_PLAN_KEYS = {"ee_bit_per_J", "secrecy_bits", "energy_J", "energy_bound_J", "avg_speed_mps", "avg_accel_mps2",
                      "avg_power_W", "user_rate_bps", "adversary_rate_bps", "icc_max_violation_bits", "converged",
                      "iterations", "seconds"}
CONTRACT_FLIGHT_KEYS = {"aircraft", "plan", "mode", "status", "flight_seconds", "sim_wall_seconds", "track_error_rms_m",
                        "track_error_max_m", "model_energy_J", "model_energy_floored_J", "model_energy_identified_J",
                        "measured_energy_J", "energy_error_pct", "energy_error_floored_pct", "identified",
                        "identified_thrust"}
CONTRACT_COLUMNS = ("t_s east_m north_m up_m lat_deg lon_deg alt_m airspeed_mps groundspeed_mps vn_mps ve_mps vd_mps "
                    "roll_rad pitch_rad yaw_rad alpha_rad thrust_N thrust_power_W drag_power_W shaft_power_W "
                    "electrical_power_W brake_power_W throttle brake ref_east_m ref_north_m track_error_m").split()


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uavrelay", *args], capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess]:
    """The paper preset with 80 slots (a quarter of the planning time), on both default airframes."""
    d = tmp_path_factory.mktemp("validate")
    scenario = d / "small.toml"
    scenario.write_text('preset = "paper"\nname = "small"\n[mission]\nslots = 80\n')
    out = d / "run"
    return out, run_cli("validate", "--scenario", str(scenario), "--out", str(out))


@pytest.mark.slow
def test_validate_writes_the_whole_run_directory(small_run) -> None:
    out, proc = small_run
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("scenario.toml", "trajectory.json", "summary.json", "flight.parquet", "mission.plan",
                 "mission.waypoints", "flight.tlog", "recording.rrd", "report.md"):
        assert (out / name).is_file(), name
    assert {p.stem for p in (out / "plans").glob("*.json")} == {"algorithm1", "algorithm2", "non_robust", "zeng_ee",
                                                              "circular", "out_and_back", "flight_aware_paper_uav",
                                                              "flight_aware_aerosonde"}
    assert list((out / "figures").glob("*.png"))
    # (6 plans + the airframe's own flight-aware plan) x 2 airframes x 2 modes; the primary flight
    # is flight.parquet, the others under flights/
    assert len(list((out / "flights").glob("*.parquet"))) == 27
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_validate_summary_holds_the_contract_keys(small_run) -> None:
    out, proc = small_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == "uavrelay.summary/1"
    # the typed summary reads the file and writes it back key for key (mavlink_bridge.run_summary)
    from mavlink_bridge.run_summary import RunSummary

    assert json.loads(RunSummary.from_json_text((out / "summary.json").read_text()).to_json_text()) == summary
    for name, entry in summary["plans"].items():
        assert CONTRACT_PLAN_KEYS <= set(entry), name
    assert {"secrecy_se_max", "ee_max_bit_per_J"} <= set(summary["bound"])
    flight = summary["flight"]
    assert CONTRACT_FLIGHT_KEYS <= set(flight)
    assert (flight["plan"], flight["aircraft"], flight["mode"]) == ("algorithm1", "paper_uav", "tracking")
    assert flight["status"] == "ok"
    assert set(flight["measured_energy_J"]) == {"thrust_power", "drag_power", "shaft", "electrical", "brake", "thrust_positive"}
    assert flight["track_error_rms_m"] <= 5.0
    # The finding MODEL.md predicts: the model, crediting the energy shed in decelerations, under-predicts.
    assert flight["model_energy_J"] < flight["measured_energy_J"]["thrust_power"]
    assert abs(flight["energy_error_floored_pct"]) < abs(flight["energy_error_pct"])
    assert len(summary["flights"]) == 28
    # Each airframe gets a flight-aware plan: its own identified coefficients, stall margin, no free braking.
    for ac in ("paper_uav", "aerosonde"):
        replan = summary["replanned"][ac]
        identified = summary["airframes"][ac]["identified"]
        assert replan["plan"] == f"flight_aware_{ac}" and replan["eta"] == 0.0
        assert replan["c1_kg_per_m"] == pytest.approx(identified["c1"])
        assert replan["v_min_mps"] == pytest.approx(1.3 * identified["stall_speed_mps"])
        model = summary["plans"][f"flight_aware_{ac}"]["energy_model"]
        assert model["eta"] == 0.0 and model["c1_kg_per_m"] == pytest.approx(identified["c1"])
        # flown on its airframe in tracking mode, its own model meets the measured thrust work
        own = next(f for f in summary["flights"] if f["name"] == f"flight_aware_{ac}-{ac}-tracking")
        assert own["status"] == "ok" and abs(own["own_model_error_pct"]) < 5.0, own["own_model_error_pct"]
        # and it flies a higher EE than the paper-model plan (which the aerosonde cannot even track)
        ranking = summary["rankings"][f"{ac}-tracking"]["plans"]
        assert ranking[f"flight_aware_{ac}"]["flown_ee_bit_per_J"] > (ranking["algorithm1"]["flown_ee_bit_per_J"] or 0.0)
    for entry in summary["plans"].values():
        assert set(entry["energy_by_model_J"]) == {"paper", "floored"}
    assert set(summary["rankings"]) == {"paper_uav-tracking", "paper_uav-mission", "aerosonde-tracking", "aerosonde-mission"}
    assert all(CONTRACT_FLIGHT_KEYS <= set(f) for f in summary["flights"])
    table = pq.read_table(out / "flight.parquet")
    assert set(CONTRACT_COLUMNS) <= set(table.column_names)
    assert table.num_rows > 100
    # The printed headline is computed from the same summary.
    assert f"{flight['energy_error_pct']:+.1f} %" in proc.stdout


@pytest.mark.slow
def test_fly_a_mission_file_written_by_validate(small_run, tmp_path: Path) -> None:
    out, _ = small_run
    proc = run_cli("fly", str(out / "mission.plan"), "--out", str(tmp_path / "fly"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    entry = json.loads((tmp_path / "fly" / "flight.json").read_text())
    assert entry["mode"] == "mission" and entry["status"] == "ok"
    assert entry["track_error_rms_m"] < 20.0
    assert pq.read_table(tmp_path / "fly" / "flight.parquet").num_rows > 100


def test_fly_rejects_a_corrupt_mission_in_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.plan"
    bad.write_text('{"fileType": "Plan", "mission": ')
    proc = run_cli("fly", str(bad), "--out", str(tmp_path / "x"))
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "bad.plan" in proc.stderr
    assert not (tmp_path / "x").exists()
