"""c1, c2 from a flight log itself (flight_sim.log_fit, ``uavrelay identify --log``).

The JSBSim flight: a racetrack on paper_uav from 20 m/s in the turns to 36 m/s on the 700 m
straights, accelerating and braking at 1.2 m/s^2 (one lap, 70 s of flight; well under a second
of simulation). Above 20 m/s the trimmed thrust-power fit and the drag-power fit of
flight_sim.identify agree within 0.3 % (alpha is small, so the thrust carries almost none of the
weight), which is why this flight and not a slower one: below 15 m/s the full-range thrust fit
is 10 % off the drag polar in c1 (the installation effect), and a log fit then sees a mixture
that depends on the speeds flown.

Reference values: ``identify("paper_uav")`` (trimmed flight). Tolerances: the issue's 2 % for the
drag polar (eq. (5), measured -0.9 % on c1 and +0.2 % on c2). The thrust fit (eq. (1), what the
planner's model sees) measured c2 -0.3 % and c1 +4.5 % off the drag fit: in the accelerations
the thrust (18 N, 4 x the cruise thrust) at negative alpha pulls the wing down, so the lift and
the induced drag are higher than the model's load factor says; the drag-polar fit removes it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from pymavlink.dialects.v10 import ardupilotmega as mavlink1

from flight_sim.fly import fly
from racetracks import racetrack_trajectory
from flight_sim.log_fit import (LogFitError, fit_log, flight_log_series, load_factor_sq, read_parquet_series,
                                usable_samples)
from mavlink_bridge.tlog import write_tlog
from mavlink_bridge.tlog_reader import TlogError, tlog_series
from planner.scenario import load_scenario, scenario_to_toml
from tlog_builder import TlogBuilder

CONTRACT_FIT_KEYS = {"c1", "c2", "p0_W", "fit_rms_W", "mean_measured_W", "mean_predicted_W", "c1_ci95", "c2_ci95",
                     "model", "bins"}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uavrelay", *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def trims(paper_uav_identification):
    return paper_uav_identification  # conftest: identified once per test run


@pytest.fixture(scope="module")
def flight():
    traj = racetrack_trajectory(load_scenario("paper"), straight_m=700.0, radius_m=60.0, slow_mps=20.0,
                                fast_mps=36.0, accel_mps2=1.2)
    result = fly(traj, mode="tracking")
    assert result.status == "ok", result.status
    return result


@pytest.fixture(scope="module")
def flight_parquet(flight, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("log_fit") / "flight.parquet"
    flight.log.save(path)
    return path


@pytest.fixture(scope="module")
def parquet_fit(flight_parquet, trims):
    return fit_log(read_parquet_series(flight_parquet), trims.mass_kg, trims.gravity_mps2)


def test_log_fit_recovers_the_trimmed_drag_fit(parquet_fit, trims, flight):
    fit = parquet_fit
    assert fit.drag is not None and fit.thrust is not None and fit.electrical is not None
    # The criterion: the drag polar within 2 % of the trimmed drag-power fit.
    assert fit.drag.c1 == pytest.approx(trims.c1, rel=0.02)
    assert fit.drag.c2 == pytest.approx(trims.c2, rel=0.02)
    # The thrust fit: c2 as the drag fit; c1 carries the thrust's pull on the wing in the
    # accelerations (module docstring), so it is above the drag polar's and below the
    # full-range thrust fit's.
    assert fit.thrust.c2 == pytest.approx(trims.c2, rel=0.02)
    assert trims.c1 < fit.thrust.c1 < trims.thrust_c1
    assert fit.thrust.c1 == pytest.approx(trims.c1, rel=0.08)
    # It reproduces the flight it was fitted to: mean power to 0.1 %, windows to 1 % RMS.
    assert fit.thrust.mean_predicted_W == pytest.approx(fit.thrust.mean_measured_W, rel=1e-3)
    assert fit.thrust.fit_rms_W < 0.01 * fit.thrust.mean_measured_W
    # Intervals: ordered, around the estimate, and narrow on this noise-free log.
    for f in (fit.thrust, fit.drag, fit.electrical):
        assert f.c1_ci95[0] <= f.c1 <= f.c1_ci95[1] and f.c2_ci95[0] <= f.c2 <= f.c2_ci95[1]
    assert fit.drag.c2_ci95[1] - fit.drag.c2_ci95[0] < 0.01 * fit.drag.c2
    # Bookkeeping: the racetrack brakes before every turn, and every sample is accounted for.
    assert fit.dropped["brake"] > 0.2 * fit.samples_total
    assert fit.samples_used + sum(fit.dropped.values()) == fit.samples_total == len(flight.log)
    # The electrical fit has the propeller and motor in it: an efficiency between 0.3 and 1.
    assert 0.3 < 1.0 / fit.electrical.energy_factor < 1.0
    assert fit.electrical.mean_predicted_W == pytest.approx(fit.electrical.mean_measured_W, rel=1e-3)


def test_load_factor_from_the_track_beats_the_bank_angle(flight_parquet, flight, trims):
    """Eq. (4) against ``1/cos^2(roll)`` on the logged drag power (JSBSim's meter, which the fit
    never reads): the autopilot's turn entries overshoot the bank, the track sees the lift."""
    series = read_parquet_series(flight_parquet)
    keep, _ = usable_samples(series)
    v = series.airspeed_mps

    def rms_W(n2: np.ndarray) -> float:
        residual = flight.log.drag_power_W - (trims.c1 * v**3 + trims.c2 * n2 / v)
        return float(np.sqrt(np.mean(residual[keep] ** 2)))

    track, bank = rms_W(load_factor_sq(series, keep, trims.gravity_mps2)), rms_W(1.0 / np.cos(series.roll_rad) ** 2)
    assert track < 0.02 * float(np.mean(flight.log.drag_power_W[keep]))   # measured 1.2 W of 139 W
    assert bank > 10 * track                                                # measured 56 W


def test_log_fit_is_reproducible_and_its_json_is_the_contracts(parquet_fit, flight_parquet, flight, trims):
    again = fit_log(flight_log_series(flight.log, file=str(flight_parquet)), trims.mass_kg, trims.gravity_mps2)
    assert again.as_dict() == parquet_fit.as_dict()   # seeded bootstrap; the in-memory log reads as its file
    d = parquet_fit.as_dict()
    src = d["source"]
    assert src["format"] == "parquet" and src["file"] == str(flight_parquet)
    assert src["samples_used"] == parquet_fit.samples_used and src["samples_total"] == parquet_fit.samples_total
    assert src["fields"]["airspeed"] == "airspeed_mps" and src["fields"]["thrust_power"] == "thrust_power_W"
    for key in ("thrust", "electrical", "drag"):
        assert CONTRACT_FIT_KEYS <= set(d[key])
    assert d["thrust"]["p0_W"] == 0.0
    assert "efficiency" in d["electrical"]["model"] and "absorbed into c1, c2" in d["electrical"]["model"]
    json.dumps(d, allow_nan=False)


def test_uavrelay_tlog_gives_an_electrical_fit(flight, flight_parquet, parquet_fit, trims, tmp_path):
    """The same flight as a tlog (mavlink_bridge.tlog: BATTERY_STATUS carries the measured
    electrical power at 2 Hz, no brake, no thrust): only the electrical fit, braking windows
    found from the data, coefficients within the parquet fit's intervals' reach."""
    tlog = tmp_path / "flight.tlog"
    write_tlog(flight_parquet, tlog)
    fit = fit_log(tlog_series(tlog), trims.mass_kg, trims.gravity_mps2)
    assert fit.thrust is None and fit.drag is None and fit.electrical is not None
    assert fit.dropped["throttle_off"] + fit.dropped["braking"] > 0.2 * fit.samples_total   # the braking, without a brake channel
    ref, got = parquet_fit.electrical, fit.electrical
    assert got.c2_ci95[0] < ref.c2_ci95[1] and ref.c2_ci95[0] < got.c2_ci95[1]   # the intervals overlap
    assert got.c2 == pytest.approx(ref.c2, rel=0.2)
    assert 1.0 / got.energy_factor == pytest.approx(1.0 / ref.energy_factor, rel=0.1)
    assert got.mean_measured_W == pytest.approx(ref.mean_measured_W, rel=0.05)

    out = tmp_path / "fit.json"
    proc = run_cli("identify", "--log", str(tlog), "--mass-kg", f"{trims.mass_kg!r}", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    d = json.loads(out.read_text())
    assert "thrust" not in d and "drag" not in d and CONTRACT_FIT_KEYS <= set(d["electrical"])
    assert d["source"]["format"] == "tlog"
    assert d["source"]["fields"]["electrical_power"] == "BATTERY_STATUS.voltages x BATTERY_STATUS.current_battery"
    assert d["source"]["samples_used"] < d["source"]["samples_total"]
    assert "electrical" in proc.stdout and "samples used" in proc.stdout


def test_mass_comes_from_the_run_directory(flight_parquet, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "flight.parquet").write_bytes(flight_parquet.read_bytes())
    scenario = load_scenario("paper")
    (run / "scenario.toml").write_text(scenario_to_toml(scenario))
    from synthetic_run import circle_plan, paper_scenario, typed_summary, validation_summary
    from uavrelay.pipeline import run_mass

    found = run_mass(run / "flight.parquet")
    assert found is not None and found.mass_kg == scenario.mass_kg and found.source.endswith("uav.mass_kg")
    # summary.json names the flown airframe's own mass; it wins over the planning model's.
    sc = paper_scenario(40)
    summary = validation_summary({name: circle_plan(sc, algorithm=name) for name in
                                  ("algorithm1", "circular", "zeng_ee", "flight_aware_paper_uav", "flight_aware_aerosonde")})
    assert summary["flight"]["aircraft"] == "paper_uav"
    summary["airframes"]["paper_uav"]["mass_kg"] = 9.5
    (run / "summary.json").write_text(typed_summary(summary).to_json_text())
    out = tmp_path / "fit.json"
    proc = run_cli("identify", "--log", str(run / "flight.parquet"), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    src = json.loads(out.read_text())["source"]
    assert src["mass_kg"] == 9.5 and "airframes.paper_uav.mass_kg" in src["mass_source"]
    assert src["gravity_mps2"] == scenario.g_mps2


# -- a tlog that uavrelay did not write ------------------------------------------------------------
# A synthetic flight whose electrical power follows eq. (3) exactly, sent as MAVLink 1 frames by
# pymavlink's own encoder from system 7 (with a ground station's heartbeats from 255): SYS_STATUS
# battery only, VFR_HUD, ATTITUDE and GLOBAL_POSITION_INT at 10 Hz. 10 s on the ground, 20 s of
# throttle-off glide in the middle, the rest powered, with an unreported brake wherever the
# flight decelerates faster than its drag allows.
TRUE = {"p0": 30.0, "c1": 0.0015, "c2": 3500.0, "eta": 0.6}
MASS_KG, G = 12.0, 9.81


def synthetic_flight(duration_s: float = 240.0, dt: float = 0.001) -> dict[str, np.ndarray]:
    t = np.arange(0.0, duration_s, dt)
    v = 22.0 + 8.0 * np.sin(2 * np.pi * t / 50.0)                    # airspeed [m/s]
    h = 100.0 + 3.0 * np.sin(2 * np.pi * t / 45.0)                   # altitude [m]
    climb = np.gradient(h, t)
    omega = 0.15 * np.sin(2 * np.pi * t / 37.0)                      # turn rate [rad/s]
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * dt)])
    v_h = np.sqrt(v**2 - climb**2)
    vn, ve, vd = v_h * np.cos(psi), v_h * np.sin(psi), -climb
    f = np.column_stack([np.gradient(vn, t), np.gradient(ve, t), np.gradient(vd, t) - G])
    f_par = np.gradient(v, t) + G * climb / v
    n2 = (np.sum(f**2, axis=1) - f_par**2) / G**2                    # eq. (4), exactly
    energy_rate = MASS_KG * v * np.gradient(v, t) + MASS_KG * G * climb
    required = TRUE["c1"] * v**3 + TRUE["c2"] * n2 / v + energy_rate   # thrust power the flight needs
    # No regeneration: where the flight sheds energy faster than its drag can, a brake (that no
    # message reports) does the rest and the motor idles at p0.
    power = TRUE["p0"] + np.maximum(required, 0.0) / TRUE["eta"]
    roll = np.arctan(v_h * omega / G)
    return {"t": t, "v": v, "h": h, "vn": vn, "ve": ve, "vd": vd, "roll": roll, "power": power,
            "braking": required < 0.0}


def write_foreign_tlog(path: Path, *, battery: bool = True) -> None:
    d = synthetic_flight()
    vehicle = mavlink1.MAVLink(None, srcSystem=7, srcComponent=1)
    gcs = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
    log = TlogBuilder(1_700_000_000_000_000, vehicle)
    put = log.put

    ground_s, glide = 10.0, (120.0, 140.0)
    voltage = 22.2
    step = 100                                                       # 10 Hz from the 1 kHz truth
    for k, i in enumerate(range(0, len(d["t"]), step)):
        t = float(d["t"][i])
        boot = int(t * 1000)
        on_ground = t < ground_s
        gliding = glide[0] <= t < glide[1]
        v = 0.0 if on_ground else float(d["v"][i])
        throttle = 0 if (on_ground or gliding) else 55
        if k % 10 == 0:
            put(t, mavlink1.MAVLink_heartbeat_message(mavlink1.MAV_TYPE_FIXED_WING, mavlink1.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                      0, 10, mavlink1.MAV_STATE_ACTIVE, 3))
            put(t + 0.003, mavlink1.MAVLink_heartbeat_message(mavlink1.MAV_TYPE_GCS, mavlink1.MAV_AUTOPILOT_INVALID,
                                                              0, 0, 0, 3), gcs)
        put(t, mavlink1.MAVLink_vfr_hud_message(v, v, 0, throttle, float(d["h"][i]), float(-d["vd"][i])))
        j = i + 2                                                    # each message a few ms later, its own values
        put(d["t"][j], mavlink1.MAVLink_attitude_message(boot, float(d["roll"][j]), 0.0, 0.0, 0.0, 0.0, 0.0))
        j = i + 4
        put(d["t"][j], mavlink1.MAVLink_global_position_int_message(
            boot, 473977420, 85455940, int(d["h"][j] * 1000), int((d["h"][j] - 100.0) * 1000),
            int(round(d["vn"][j] * 100)), int(round(d["ve"][j] * 100)), int(round(d["vd"][j] * 100)), 0))
        if battery and k % 2 == 0:                                   # 5 Hz
            j = i + 6
            power = 5.0 if (on_ground or gliding) else float(d["power"][j])
            current_cA = int(round(power / voltage * 100))
            put(d["t"][j], mavlink1.MAVLink_sys_status_message(0, 0, 0, 500, int(voltage * 1000), current_cA, 80,
                                                               0, 0, 0, 0, 0, 0))
    log.write(path)


@pytest.fixture(scope="module")
def foreign_tlog(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("foreign") / "other_autopilot.tlog"
    write_foreign_tlog(path)
    return path


def test_foreign_tlog_recovers_the_electrical_model(foreign_tlog):
    series = tlog_series(foreign_tlog)
    assert series.format == "tlog" and series.has_velocity and series.thrust_power_W is None
    assert dict(series.fields)["electrical_power"] == "SYS_STATUS.voltage_battery x SYS_STATUS.current_battery"
    fit = fit_log(series, MASS_KG, G)
    e = fit.electrical
    # eq. (3): c1' = c1/eta, c2' = c2/eta, k = 1/eta. Tolerance 1 %: the frames quantise the
    # current to 10 mA (0.2 W) and the velocity to 1 cm/s, and the power is sampled at 5 Hz.
    assert e.c1 == pytest.approx(TRUE["c1"] / TRUE["eta"], rel=0.01)
    assert e.c2 == pytest.approx(TRUE["c2"] / TRUE["eta"], rel=0.01)
    assert e.p0_W == pytest.approx(TRUE["p0"], rel=0.03)
    assert 1.0 / e.energy_factor == pytest.approx(TRUE["eta"], rel=0.01)
    assert e.c1_ci95[0] <= TRUE["c1"] / TRUE["eta"] * 1.01 and TRUE["c1"] / TRUE["eta"] * 0.99 <= e.c1_ci95[1]
    # The ground (10 s at 10 Hz) and the throttle-off glide (20 s) were dropped, and counted; the
    # hidden brake was found from the data (the 10 Hz samples where the truth needs no thrust).
    assert fit.dropped["slow"] == pytest.approx(100, abs=2)
    assert fit.dropped["throttle_off"] == pytest.approx(200, abs=2)
    truth = synthetic_flight()
    flying = (truth["t"] >= 10.0) & ((truth["t"] < 120.0) | (truth["t"] >= 140.0))
    hidden_brake = int(np.sum((truth["braking"] & flying)[::100]))
    assert hidden_brake > 100
    assert fit.dropped["braking"] == pytest.approx(hidden_brake, rel=0.1)
    # Steady, near-level bins: the model's curve on the data to 1 %.
    assert len(e.bins) >= 2
    for v, measured, predicted, n in e.bins:
        assert n >= 5 and predicted == pytest.approx(measured, rel=0.01)


# -- bad input: one line, exit 2 ---------------------------------------------------------------------
def one_line_exit_2(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_missing_airspeed_column(flight_parquet, tmp_path):
    table = pq.read_table(flight_parquet).drop_columns(["airspeed_mps"])
    path = tmp_path / "no_airspeed.parquet"
    pq.write_table(table, path)
    one_line_exit_2(run_cli("identify", "--log", str(path), "--mass-kg", "10"), "missing field 'airspeed_mps'")


def test_no_mass_for_a_log_outside_a_run(foreign_tlog):
    one_line_exit_2(run_cli("identify", "--log", str(foreign_tlog)), "--mass-kg is required")
    one_line_exit_2(run_cli("identify", "--log", str(foreign_tlog), "--mass-kg", "-3"), "--mass-kg -3")


def test_corrupt_files(tmp_path, flight_parquet):
    noise = tmp_path / "noise.tlog"
    noise.write_bytes(np.random.default_rng(1).integers(0, 256, 20000, dtype=np.uint8).tobytes())
    one_line_exit_2(run_cli("identify", "--log", str(noise), "--mass-kg", "10"), "no MAVLink message")
    broken = tmp_path / "broken.parquet"
    broken.write_bytes(flight_parquet.read_bytes()[:5000])
    one_line_exit_2(run_cli("identify", "--log", str(broken), "--mass-kg", "10"), "not a readable Parquet file")
    one_line_exit_2(run_cli("identify", "--log", str(tmp_path / "absent.tlog"), "--mass-kg", "10"), "not found")
    # A column of text where a number belongs (the reader's own error path: it named pyarrow's module wrongly).
    table = pq.read_table(flight_parquet)
    texts = table.set_column(table.column_names.index("airspeed_mps"), "airspeed_mps",
                             pa.array(["fast"] * table.num_rows))
    wordy = tmp_path / "wordy.parquet"
    pq.write_table(texts, wordy)
    one_line_exit_2(run_cli("identify", "--log", str(wordy), "--mass-kg", "10"), "column 'airspeed_mps' is not numeric")


def test_too_few_samples_and_missing_battery(flight_parquet, tmp_path):
    table = pq.read_table(flight_parquet)
    short = tmp_path / "short.parquet"
    pq.write_table(table.slice(0, 200), short)                      # 10 s: 5 windows of 2 s
    one_line_exit_2(run_cli("identify", "--log", str(short), "--mass-kg", "10"), "too few usable samples", "need at least 10")
    no_battery = tmp_path / "no_battery.tlog"
    write_foreign_tlog(no_battery, battery=False)
    one_line_exit_2(run_cli("identify", "--log", str(no_battery), "--mass-kg", "10"), "missing field battery voltage and current")
    with pytest.raises(TlogError, match="missing field battery"):
        tlog_series(no_battery)
    with pytest.raises(LogFitError, match="too few usable samples"):
        fit_log(read_parquet_series(short), 10.0)
