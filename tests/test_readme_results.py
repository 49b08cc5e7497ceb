"""uavrelay.readme_results: README.md's marked results rewritten from a run directory (a synthetic
validate run: tests/synthetic_run.py), every byte outside the markers kept, idempotent; and the
repository's README carries every marker the generator knows."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from synthetic_run import circle_plan, paper_scenario, validation_flight, validation_summary
from uavrelay import readme_results as rr
from uavrelay.report import PAPER_TABLE_I

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCK = re.compile(r"(<!-- results:([A-Za-z0-9_]+) -->\n)(.*?)(<!-- /results:\2 -->)", re.DOTALL)


def blocks_of(text: str) -> dict[str, str]:
    return {m.group(2): m.group(3) for m in BLOCK.finditer(text)}


def outside(text: str) -> str:
    """The text with every block's content removed (the markers stay)."""
    return BLOCK.sub(lambda m: m.group(1) + m.group(4), text)


def make_run(d: Path, **changes) -> Path:
    """A validate-shaped run directory: summary.json and the plans the generator reads."""
    sc = paper_scenario(40)
    plans = {"algorithm1": circle_plan(sc),
             "non_robust": circle_plan(sc, radius_m=95.0, algorithm="non_robust"),
             "circular": circle_plan(sc, center_m=(300.0, 100.0), radius_m=200.0, algorithm="circular"),
             "out_and_back": circle_plan(sc, center_m=(250.0, 0.0), radius_m=230.0, algorithm="out_and_back"),
             "zeng_ee": circle_plan(sc, radius_m=120.0, algorithm="zeng_ee"),
             "algorithm1_aerosonde": circle_plan(sc, radius_m=150.0, algorithm="algorithm1")}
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
    (d / "summary.json").write_text(json.dumps(s, indent=1))
    for name, traj in plans.items():
        traj.replace(algorithm=name).save(d / "plans" / f"{name}.json")
    return d


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("readme") / "run")


def test_the_repository_readme_has_every_marker_the_generator_knows():
    assert rr.marker_names(README.read_text(encoding="utf-8")) == list(rr.BLOCKS)


def test_every_block_is_rewritten_and_nothing_else(run, tmp_path):
    readme = tmp_path / "README.md"
    before = README.read_text(encoding="utf-8")
    readme.write_text(before, encoding="utf-8")
    assert rr.main([str(run), "--readme", str(readme)]) == 0
    after = readme.read_text(encoding="utf-8")
    assert outside(after) == outside(before), "text outside the markers must stay byte for byte"
    old, new = blocks_of(before), blocks_of(after)
    rendered = rr.render_blocks(rr.load_results(run))
    assert list(new) == list(rr.BLOCKS)
    for name in rr.BLOCKS:
        assert new[name] == rendered[name] + "\n", name
        assert new[name] != old[name], f"block {name} was not rewritten"
        assert "n/a" not in new[name], name
    # idempotent: a second run changes nothing, and --check agrees
    assert rr.main([str(run), "--readme", str(readme)]) == 0
    assert readme.read_text(encoding="utf-8") == after
    assert rr.rewrite(after, rendered) == after
    assert rr.main([str(run), "--readme", str(readme), "--check"]) == 0
    readme.write_text(before, encoding="utf-8")
    assert rr.main([str(run), "--readme", str(readme), "--check"]) == 1
    assert readme.read_text(encoding="utf-8") == before, "--check writes nothing"


def test_the_numbers_come_from_the_summary(run):
    res = rr.load_results(run)
    s = res.summary
    b = rr.render_blocks(res)
    assert ("(83 s, 72 s of it planning; 8 of 9 flights completed; zeng_ee-aerosonde-tracking failed: stalled at "
            "t = 12.0 s)") in b["run"].replace("\n", " ")
    assert "1.012 bit/s/Hz" in b["bound"] and "**9.88 kbit/J**" in b["bound"] and "below 100 W (at 30 m/s)" in b["bound"].replace("\n", " ")
    rows = [line for line in b["plans"].splitlines()[2:]]
    assert [r.split(" | ")[0].lstrip("| ") for r in rows[: len(s["plans"])]] == list(s["plans"])
    a1 = s["plans"]["algorithm1"]
    assert f"| algorithm1 | {a1['avg_speed_mps']:.2f} | {a1['avg_accel_mps2']:.2f} |" in b["plans"]
    for p in PAPER_TABLE_I.values():  # the paper's rows: its own numbers, in italics
        assert f"| *paper, {p.label}* | *{p.avg_speed_mps:.2f}* | *{p.avg_accel_mps2:.2f}* |" in b["plans"]
        assert f"*{p.ee_kbit_per_J:.2f}*" in b["plans"]
    flights = [line.split(" | ")[0].lstrip("| ") for line in b["flights"].splitlines()[2:]]
    assert flights == rr.readme_flights(s) == [
        "algorithm1-paper_uav-tracking", "circular-paper_uav-tracking", "algorithm1-paper_uav-mission",
        "algorithm1-aerosonde-tracking", "circular-aerosonde-tracking", "algorithm1_aerosonde-aerosonde-tracking"]
    prim = s["flight"]
    text = b["paper_model"].replace("\n", " ")
    assert f"needs {prim['measured_energy_J']['thrust_power'] / 1e3:.1f} kJ of thrust work" in text
    assert f"burn {prim['measured_energy_J']['brake'] / 1e3:.1f} kJ" in text
    assert f"({prim['energy_error_pct']:+.0f} %)" in text and f"by only {prim['energy_error_floored_pct']:+.0f} %" in text
    assert "within 0.4 %" in text  # max |error| of the smooth flights (-0.37 %, rounded up)
    air = b["airframes"].replace("\n", " ")
    assert "c1 = 0.0139 kg/m, c2 = 1278 kg m^3/s^4 and stalls at 16 m/s: 58 % of the paper plan's slots" in air
    assert "v_min = 1.3 x stall speed" in air and "(66 m RMS from the schedule)" in air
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
    (d / "summary.json").write_text(json.dumps(s))
    text = rr.run_paragraph(rr.load_results(d)).replace("\n", " ")
    assert "every plan from the plan cache" in text
    assert "7 of 9 flights completed; zeng_ee-paper_uav-tracking failed: stalled at t = 3.0 s, zeng_ee-aerosonde" in text


def test_bad_inputs_name_what_is_wrong(run, tmp_path):
    text = README.read_text(encoding="utf-8")
    blocks = rr.render_blocks(rr.load_results(run))
    with pytest.raises(rr.ReadmeResultsError, match="lacks the marker pair.*electrical"):
        rr.rewrite(text.replace("<!-- results:electrical -->\n", "").replace("<!-- /results:electrical -->", ""), blocks)
    with pytest.raises(rr.ReadmeResultsError, match="never closed"):
        rr.rewrite(text.replace("<!-- /results:electrical -->", ""), blocks)
    with pytest.raises(rr.ReadmeResultsError, match="mystery.*no generator"):
        rr.rewrite(text + "\n<!-- results:mystery -->\nx\n<!-- /results:mystery -->\n", blocks)
    old = make_run(tmp_path / "old")
    s = json.loads((old / "summary.json").read_text())
    del s["wall_seconds"]
    (old / "summary.json").write_text(json.dumps(s))
    with pytest.raises(rr.ReadmeResultsError, match="summary.wall_seconds"):
        rr.render_blocks(rr.load_results(old))
    readme = tmp_path / "README.md"
    readme.write_text(text)
    assert rr.main([str(old), "--readme", str(readme)]) == 2
    assert rr.main([str(tmp_path / "nowhere"), "--readme", str(readme)]) == 2
    assert readme.read_text() == text
