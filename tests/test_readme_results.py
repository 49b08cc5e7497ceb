"""uavrelay.readme_results: README.md's marked results rewritten from a run directory (a synthetic
validate run and a synthetic calibrate run: tests/synthetic_run.py), every byte outside the
markers kept, idempotent, the calibration block kept without a calibration directory; and the
repository's README carries every marker the generator knows."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from synthetic_run import IDENTIFIED, calibration_summary, complete_summary, circle_plan, paper_scenario, validation_flight, validation_summary
from uavrelay import readme_results as rr
from uavrelay.report import PAPER_TABLE_I

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCK = re.compile(r"(<!-- results:([A-Za-z0-9_]+) -->\n)(.*?)(<!-- /results:\2 -->)", re.DOTALL)


def blocks_of(text: str) -> dict[str, str]:
    return {m.group(2): m.group(3) for m in BLOCK.finditer(text)}


def outside(text: str) -> str:
    """The text with every block's content removed (the markers stay)."""
    return BLOCK.sub(lambda m: m.group(1) + m.group(4), text)


def flight_aware_scenario(sc, aircraft: str):
    """The paper scenario priced as a flight-aware plan for ``aircraft``: eta = 0, its identified c1, c2, mass."""
    ident, _, mass_kg = IDENTIFIED[aircraft]
    return sc.with_changes(name=f"{sc.name}-{aircraft}", recovery_efficiency=0.0, c1_kg_per_m=ident["c1"],
                           c2_kg_m3_per_s4=ident["c2"], mass_kg=mass_kg)


def make_run(d: Path, **changes) -> Path:
    """A validate-shaped run directory (this version's: flight-aware plans): summary.json and the
    plans the generator reads."""
    sc = paper_scenario(40)
    plans = {"algorithm1": circle_plan(sc),
             "non_robust": circle_plan(sc, radius_m=95.0, algorithm="non_robust"),
             "circular": circle_plan(sc, center_m=(300.0, 100.0), radius_m=200.0, algorithm="circular"),
             "out_and_back": circle_plan(sc, center_m=(250.0, 0.0), radius_m=230.0, algorithm="out_and_back"),
             "zeng_ee": circle_plan(sc, radius_m=120.0, algorithm="zeng_ee"),
             "flight_aware_paper_uav": circle_plan(flight_aware_scenario(sc, "paper_uav"), iterations=9),  # algorithm1's secrecy, less energy
             "flight_aware_aerosonde": circle_plan(flight_aware_scenario(sc, "aerosonde"), radius_m=150.0, iterations=8)}
    s = validation_summary(plans)
    oab = validation_flight("out_and_back", "paper_uav", scale=0.5, track_rms_m=0.4, min_speed_mps=29.0)
    oab["energy_error_pct"] = -0.37
    s["flights"].insert(2, oab)
    next(e for e in s["flights"] if e["name"] == "circular-paper_uav-tracking")["energy_error_pct"] = 0.21  # smooth: on the model
    s["bound"].update(min_power_W=100.02, min_power_speed_mps=30.01)
    s["wall_seconds"], s["planning_wall_seconds"] = 83.4, 71.9
    for name in plans:
        s["plans"][name]["cached"] = False
    s.update(changes)
    d.mkdir(parents=True, exist_ok=True)
    (d / "summary.json").write_text(json.dumps(complete_summary(s), indent=1))
    for name, traj in plans.items():
        traj.replace(algorithm=name).save(d / "plans" / f"{name}.json")
    return d


def make_calibration(d: Path, **changes) -> Path:
    """A calibrate-shaped run directory: summary.json with ``calibration``."""
    s = calibration_summary()
    s.update(changes)
    d.mkdir(parents=True, exist_ok=True)
    (d / "summary.json").write_text(json.dumps(complete_summary(s), indent=1))
    return d


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("readme") / "run")


@pytest.fixture(scope="module")
def cal(tmp_path_factory) -> Path:
    return make_calibration(tmp_path_factory.mktemp("readme") / "cal")


def test_the_repository_readme_has_every_marker_the_generator_knows():
    assert rr.marker_names(README.read_text(encoding="utf-8")) == list(rr.BLOCKS)


def test_every_block_is_rewritten_and_nothing_else(run, cal, tmp_path):
    readme = tmp_path / "README.md"
    before = README.read_text(encoding="utf-8")
    readme.write_text(before, encoding="utf-8")
    args = [str(run), "--calibration", str(cal), "--readme", str(readme)]
    assert rr.main(args) == 0
    after = readme.read_text(encoding="utf-8")
    assert outside(after) == outside(before), "text outside the markers must stay byte for byte"
    old, new = blocks_of(before), blocks_of(after)
    rendered = rr.render_blocks(rr.load_results(run, cal))
    assert list(new) == list(rr.BLOCKS)
    for name in rr.BLOCKS:
        assert new[name] == rendered[name] + "\n", name
        assert new[name] != old[name], f"block {name} was not rewritten"
        assert "n/a" not in new[name], name
    # idempotent: a second run changes nothing, and --check agrees
    assert rr.main(args) == 0
    assert readme.read_text(encoding="utf-8") == after
    assert rr.rewrite(after, rendered) == after
    assert rr.main([*args, "--check"]) == 0
    readme.write_text(before, encoding="utf-8")
    assert rr.main([*args, "--check"]) == 1
    assert readme.read_text(encoding="utf-8") == before, "--check writes nothing"


def test_without_a_calibration_run_the_calibration_block_is_kept(run, cal, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(README.read_text(encoding="utf-8"), encoding="utf-8")
    assert rr.main([str(run), "--calibration", str(cal), "--readme", str(readme)]) == 0
    with_cal = readme.read_text(encoding="utf-8")
    other = make_run(tmp_path / "other", wall_seconds=99.6)  # a later validate run, no calibrate run with it
    assert rr.main([str(other), "--readme", str(readme)]) == 0
    after = readme.read_text(encoding="utf-8")
    assert blocks_of(after)["calibration"] == blocks_of(with_cal)["calibration"], "the calibration block must stay"
    assert blocks_of(after)["run"] != blocks_of(with_cal)["run"] and "(100 s," in blocks_of(after)["run"]
    assert rr.render_blocks(rr.load_results(other))["calibration"] is None
    assert rr.main([str(other), "--readme", str(readme), "--check"]) == 0  # up to date: the kept block is not stale


def test_the_numbers_come_from_the_summary(run):
    res = rr.load_results(run)
    s = res.summary.to_json()  # the file's values, by key
    b = rr.render_blocks(res)
    run_text = b["run"].replace("\n", " ")
    assert ("(83 s, 72 s of it planning; 12 of 13 flights completed; zeng_ee-aerosonde-tracking failed: stalled at "
            "t = 12.0 s)") in run_text
    assert "2 of the flights finished too far from their plan to count as tracking it (status `not tracked`)" in run_text
    assert "1.012 bit/s/Hz" in b["bound"] and "**9.88 kbit/J**" in b["bound"] and "below 100 W (at 30 m/s)" in b["bound"].replace("\n", " ")
    rows = [line for line in b["plans"].splitlines()[2:]]
    assert [r.split(" | ")[0].lstrip("| ") for r in rows[: len(s["plans"])]] == list(s["plans"])
    a1 = s["plans"]["algorithm1"]
    assert f"| algorithm1 | {a1['avg_speed_mps']:.2f} | {a1['avg_accel_mps2']:.2f} |" in b["plans"]
    for p in PAPER_TABLE_I.values():  # the paper's rows: its own numbers, in italics
        assert f"| *paper, {p.label}* | *{p.avg_speed_mps:.2f}* | *{p.avg_accel_mps2:.2f}* |" in b["plans"]
        assert f"*{p.ee_kbit_per_J:.2f}*" in b["plans"]
    for name in ("flight_aware_paper_uav", "flight_aware_aerosonde"):  # own-model plans: no ratio to the paper bound
        assert f"| {name} | {s['plans'][name]['avg_speed_mps']:.2f} |" in b["plans"]
        assert next(line for line in b["plans"].splitlines() if line.startswith(f"| {name} |")).split(" | ")[6] == "-"
    note = b["plans"].replace("\n", " ")
    assert "`flight_aware_paper_uav`, `flight_aware_aerosonde`: priced with their own energy model (eta = 0" in note
    its = [s["plans"][n]["iterations"] for n in ("flight_aware_paper_uav", "flight_aware_aerosonde", "algorithm1")]
    assert its[0] > its[2] and its[1] > its[2]
    assert f"Pricing braking costs iterations: {its[0]} and {its[1]} against algorithm1's {its[2]}" in note
    flights = [line.split(" | ")[0].lstrip("| ") for line in b["flights"].splitlines()[2:]]
    assert flights == rr.readme_flights(res.summary) == [
        "algorithm1-paper_uav-tracking", "circular-paper_uav-tracking", "flight_aware_paper_uav-paper_uav-tracking",
        "algorithm1-paper_uav-mission", "algorithm1-aerosonde-tracking", "circular-aerosonde-tracking",
        "flight_aware_aerosonde-aerosonde-tracking"]
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in b["flights"].splitlines()[2:]}
    assert rows["algorithm1-aerosonde-tracking"][1] == "66.1 / 165.2 (not tracked)"  # measured, so its numbers are shown
    assert rows["algorithm1-paper_uav-tracking"][-1] == "= paper model |"
    fa = next(e for e in s["flights"] if e["name"] == "flight_aware_paper_uav-paper_uav-tracking")
    assert rows["flight_aware_paper_uav-paper_uav-tracking"][-1] == f"{fa['own_model_energy_J'] / 1e3:.1f} (+1.7 %), eta 0 |"
    # with the thrust work the own model is compared with (positive at eta = 0), the cell names it
    s1 = json.loads((run / "summary.json").read_text())
    fa1 = next(e for e in s1["flights"] if e["name"] == "flight_aware_paper_uav-paper_uav-tracking")
    fa1["own_model_measured_J"] = fa1["own_model_energy_J"] / 1.0169
    table = rr.flights_table(rr.load_results(make_run(run.parent / "matched_flights", flights=s1["flights"])))
    assert (f"| {fa1['own_model_energy_J'] / 1e3:.1f} vs {fa1['own_model_measured_J'] / 1e3:.1f} (+1.7 %), eta 0 |"
            in table)
    prim = s["flight"]
    text = b["paper_model"].replace("\n", " ")
    assert f"needs {prim['measured_energy_J']['thrust_power'] / 1e3:.1f} kJ of thrust work" in text
    assert f"burn {prim['measured_energy_J']['brake'] / 1e3:.1f} kJ" in text
    assert f"({prim['energy_error_pct']:+.0f} %)" in text and f"by only {prim['energy_error_floored_pct']:+.0f} %" in text
    assert "within 0.4 %" in text  # max |error| of the smooth flights (-0.37 %, rounded up)
    assert "up to 4.9 m/s^2, where the airframe's drag alone sheds 0.6 m/s^2" in text  # replanned.paper_uav.deceleration
    air = b["airframes"].replace("\n", " ")
    assert "c1 = 0.0139 kg/m, c2 = 1278 kg m^3/s^4 and stalls at 16 m/s: 58 % of the paper plan's slots" in air
    assert ("cannot follow the paper plan: in tracking mode it flies 66 m RMS from its schedule (at most 165 m), so the "
            "flight is reported `not tracked` and kept out of the EE ranking") in air
    assert "v_min = 1.3 x stall speed, a_max = 5.0 m/s^2, recovery efficiency eta = 0)" in air
    assert "it tracks to 0.6 m RMS whose energy its own model gets within 0.9 %" in air  # own_model_error_pct 0.81
    robust, naive = s["plans"]["algorithm1"]["ee_bit_per_J"], s["plans"]["non_robust"]["ee_bit_per_J"]
    assert f"({robust / 1e3:.3f} against {naive / 1e3:.3f} kbit/J)" in b["baselines"].replace("\n", " ")
    assert "r = 158 m, V = 25.19 m/s" in b["baselines"].replace("\n", " ")  # zeng2017, planner/circular.py


def test_a_changed_number_changes_its_block_only(run, tmp_path):
    s = json.loads((run / "summary.json").read_text())
    s["flight"]["track_error_rms_m"] = 7.25
    s["flights"][0]["track_error_rms_m"] = 7.25
    changed = rr.render_blocks(rr.load_results(make_run(tmp_path / "changed", flight=s["flight"], flights=s["flights"])))
    base = rr.render_blocks(rr.load_results(run))
    assert {n for n in base if base[n] != changed[n]} == {"paper_model", "flights"}
    assert "tracked to 7.2 m RMS" in changed["paper_model"].replace("\n", " ")


def test_cached_plans_and_failed_flights_are_said(tmp_path):
    d = make_run(tmp_path / "run")
    s = json.loads((d / "summary.json").read_text())
    for e in s["plans"].values():
        e["cached"] = True
    s["flights"][3]["status"] = "failed: stalled at t = 3.0 s"
    (d / "summary.json").write_text(json.dumps(complete_summary(s)))
    text = rr.run_paragraph(rr.load_results(d)).replace("\n", " ")
    assert "every plan from the plan cache" in text
    assert "11 of 13 flights completed; zeng_ee-paper_uav-tracking failed: stalled at t = 3.0 s, zeng_ee-aerosonde" in text


def test_the_flight_aware_paragraph_follows_the_numbers(run, tmp_path):
    """The headline numbers are the comparison's (report.flight_aware_comparisons): the gain on the
    primary airframe, the own-model errors against the 3 % goal, the deceleration profiles, the brake."""
    res = rr.load_results(run)
    s = res.summary.to_json()  # the file's values, by key
    table, text = rr.flight_aware_block(res).split("\n\n", 1)
    text = text.replace("\n", " ")
    flown = {k: s["rankings"]["paper_uav-tracking"]["plans"][k]["flown_ee_bit_per_J"] for k in ("algorithm1", "flight_aware_paper_uav")}
    gain = 100 * (flown["flight_aware_paper_uav"] / flown["algorithm1"] - 1)
    rows = {tuple(line.split(" | ")[:2]): line.split(" | ") for line in table.splitlines()[2:]}
    assert list(rows) == [("| paper_uav", "tracking"), ("| paper_uav", "mission"), ("| aerosonde", "tracking"), ("| aerosonde", "mission")]
    assert rows[("| paper_uav", "tracking")][2:5] == [f"{flown['algorithm1']:.0f}", f"{flown['flight_aware_paper_uav']:.0f}", f"{gain:+.1f} %"]
    assert rows[("| aerosonde", "tracking")][2] == "not tracked: track error 66.1 m RMS > 15 m"
    assert rows[("| aerosonde", "tracking")][4] == "not ranked"
    assert (f"flies at {flown['flight_aware_paper_uav']:.0f} bit/J (planned: {s['plans']['flight_aware_paper_uav']['ee_bit_per_J']:.0f}) "
            f"against {flown['algorithm1']:.0f} bit/J for the paper-model plan ({gain:+.0f} %)") in text
    assert text.startswith("**Planning with the energy the airframe will really spend pays in flight.**") == (gain > 0)
    assert gain > 0 and ", and +" in text  # the mission-mode gain follows
    assert "On `aerosonde` the paper plan is not tracked in either mode, so there is no flown EE to compare with" in text
    assert "within 1.7 % on the tracking flights of every airframe (the goal, 3 %, is met) and within 2.9 % in mission mode" in text
    assert "up to 4.9 m/s^2 where drag alone sheds 0.62 m/s^2" in text and "must take 9.1 kJ per lap" in text
    assert "decelerates at most 0.7 m/s^2, and its brakes must take 12 J per lap" in text  # J, not "0.0 kJ"
    assert "meets the measured thrust work within" in text
    # flights that record the work their own model is compared with (positive thrust work at eta = 0) say so
    s1 = json.loads((run / "summary.json").read_text())
    for e in s1["flights"]:
        e["own_model_measured_J"] = e["measured_energy_J"]["thrust_power"]
    text = rr.flight_aware_block(rr.load_results(make_run(tmp_path / "matched", flights=s1["flights"]))).replace("\n", " ")
    assert "meets the measured positive thrust work (what a model without recovery predicts) within 1.7 %" in text
    # a worse own model and a losing plan are said as such
    s2 = json.loads((run / "summary.json").read_text())
    next(e for e in s2["flights"] if e["name"] == "flight_aware_aerosonde-aerosonde-tracking")["own_model_error_pct"] = -4.25
    s2["rankings"]["paper_uav-tracking"]["plans"]["flight_aware_paper_uav"]["flown_ee_bit_per_J"] = 0.5 * flown["algorithm1"]
    text = rr.flight_aware_block(rr.load_results(make_run(tmp_path / "worse", flights=s2["flights"], rankings=s2["rankings"])))
    text = text.replace("\n", " ")
    assert "does not pay in flight here" in text and "(-50 %)" in text
    assert "within 4.3 % on the tracking flights of every airframe (the goal, 3 %, is not met)" in text
    # the primary airframe's flight-aware flight not tracked: no gain to state, and it says why
    s3 = json.loads((run / "summary.json").read_text())
    fa = next(e for e in s3["flights"] if e["name"] == "flight_aware_paper_uav-paper_uav-tracking")
    fa["status"] = "not tracked: track error 20.5 m RMS > 15 m"
    s3["rankings"]["paper_uav-tracking"]["plans"]["flight_aware_paper_uav"]["flown_ee_bit_per_J"] = None
    text = rr.flight_aware_block(rr.load_results(make_run(tmp_path / "lost", flights=s3["flights"], rankings=s3["rankings"])))
    text = text.replace("\n", " ")
    assert ("this run cannot compare the flight-aware plan with the paper-model plan in flight:** `flight_aware_paper_uav` "
            "not tracked: track error 20.5 m RMS > 15 m.") in text
    assert "pays in flight" not in text and "Elsewhere the flight-aware plan gains +" in text


def test_the_calibration_block_holds_every_iteration(run, cal, tmp_path):
    res = rr.load_results(run, cal)
    block = rr.calibration_block(res)
    records = res.calibration.to_json()["calibration"]
    rows = [line for line in block.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [r.split(" | ")[0].lstrip("| ") for r in rows] == [str(r["iteration"]) for r in records]
    for row, r in zip(rows, records):
        assert f"| {r['plan_ee_bit_per_J']:.1f} | {r['flown_ee_bit_per_J']:.1f} | {r['own_model_error_pct']:+.1f} % |" in row
        assert f"{r['fitted']['c2_kg_m3_per_s4']:.1f} [{r['fitted']['c2_ci95'][0]:.1f}, {r['fitted']['c2_ci95'][1]:.1f}]" in row
    text = block.split("\n\n", 1)[1].replace("\n", " ")
    assert "starts from the scenario's coefficients, c1 = 9.26e-4 kg/m and c2 = 2250 kg m^3/s^4" in text
    assert "flies at 1141 bit/J, and its model misses the measured thrust work by -53 %" in text
    assert "gives c1 = 0.01395 kg/m and c2 = 1236 kg m^3/s^4" in text
    change = 100 * (records[2]["flown_ee_bit_per_J"] / records[1]["flown_ee_bit_per_J"] - 1)
    assert f"settled in 3 plan-fly-fit rounds: iteration 2 (planned with c1 = 0.01411 kg/m" in text and f"{change:+.2f} %" in text
    flown = res.summary.to_json()["rankings"]["aerosonde-tracking"]["plans"]["flight_aware_aerosonde"]["flown_ee_bit_per_J"]
    assert f"`flight_aware_aerosonde`, planned with the trim identification's c1, c2, flies at {flown:.0f} bit/J" in text
    unsettled = make_calibration(tmp_path / "unsettled", calibration_converged=False)
    text = rr.calibration_block(rr.load_results(run, unsettled)).replace("\n", " ")
    assert "did not settle within the 3 rounds run" in text and "settled in" not in text


def test_bad_inputs_name_what_is_wrong(run, tmp_path):
    text = README.read_text(encoding="utf-8")
    blocks = rr.render_blocks(rr.load_results(run))
    with pytest.raises(rr.ReadmeResultsError, match="lacks the marker pair.*electrical"):
        rr.rewrite(text.replace("<!-- results:electrical -->\n", "").replace("<!-- /results:electrical -->", ""), blocks)
    with pytest.raises(rr.ReadmeResultsError, match="never closed"):
        rr.rewrite(text.replace("<!-- /results:calibration -->", ""), blocks)
    with pytest.raises(rr.ReadmeResultsError, match="opens inside block 'electrical'"):
        rr.rewrite(text.replace("<!-- /results:electrical -->", ""), blocks)
    with pytest.raises(rr.ReadmeResultsError, match="mystery.*no generator"):
        rr.rewrite(text + "\n<!-- results:mystery -->\nx\n<!-- /results:mystery -->\n", blocks)
    old = make_run(tmp_path / "old")
    s = json.loads((old / "summary.json").read_text())
    del s["wall_seconds"]
    (old / "summary.json").write_text(json.dumps(complete_summary(s)))
    with pytest.raises(rr.ReadmeResultsError, match="summary.wall_seconds"):
        rr.render_blocks(rr.load_results(old))
    s = json.loads((run / "summary.json").read_text())
    del s["replanned"]["paper_uav"]["deceleration"]
    with pytest.raises(rr.ReadmeResultsError, match=r"summary.replanned.paper_uav.deceleration.algorithm1: missing"):
        rr.render_blocks(rr.load_results(make_run(tmp_path / "nodecel", replanned=s["replanned"])))
    with pytest.raises(rr.ReadmeResultsError, match=f"calibration directory '{run}': its summary.json has no 'calibration' list"):
        rr.load_results(run, run)  # a validate run given as the calibration run
    readme = tmp_path / "README.md"
    readme.write_text(text)
    assert rr.main([str(run), "--calibration", str(tmp_path / "nowhere"), "--readme", str(readme)]) == 2
    assert rr.main([str(old), "--readme", str(readme)]) == 2
    assert rr.main([str(tmp_path / "nowhere"), "--readme", str(readme)]) == 2
    assert readme.read_text() == text
