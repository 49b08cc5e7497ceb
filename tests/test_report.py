"""report.md: its tables hold the numbers of summary.json (parsed back and compared), the paper's
Table I appears only as the paper's claims, every figure is embedded with a working link, the
opening sentences carry the percentages computed from the summary, and partial summaries (older
runs, failed flights without a breakdown) render with n/a instead of crashing."""

from __future__ import annotations

import copy
import math
import re

import pytest

from uavrelay.report import PAPER_TABLE_I, PLAN_COLUMNS, render_report, write_report
from synthetic_run import circle_plan, complete_summary, paper_scenario, summary_dict, typed_summary


@pytest.fixture(scope="module")
def summary():
    sc = paper_scenario(40)
    plans = {"algorithm1": circle_plan(sc), "circular": circle_plan(sc, center_m=(300.0, 100.0), radius_m=200.0, algorithm="circular"),
             "algorithm2": circle_plan(sc, radius_m=70.0, algorithm="algorithm2")}
    return summary_dict(plans)


def tables(md: str) -> dict[str, list[dict[str, str]]]:
    """Every markdown table under each '## ' or '### ' heading, as a list of {header: cell} rows."""
    out: dict[str, list[dict[str, str]]] = {}
    section, header = "", None
    for line in md.splitlines():
        if line.startswith(("## ", "### ")):
            section, header = line.split(" ", 1)[1].strip(), None
        elif line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if header is None:
                header = cells
            elif not all(re.fullmatch(r":?-+:?", c) for c in cells):
                out.setdefault(section, []).append(dict(zip(header, cells)))
        else:
            header = None
    return out


def close(cell: str, value: float, fmt: str) -> bool:
    """The cell shows ``value`` rounded as ``fmt`` (so it is within half a unit of the last digit)."""
    decimals = int(re.search(r"\.(\d+)", fmt).group(1))
    return math.isclose(float(cell), value, abs_tol=0.5 * 10**-decimals + 1e-12)


def test_plans_table_holds_the_summary(summary, tmp_path):
    md = write_report(tmp_path, typed_summary(summary)).read_text()
    rows = tables(md)["Plans (the paper's Table I, computed)"]
    assert [r["plan"] for r in rows] == list(summary["plans"])
    for r in rows:
        entry = summary["plans"][r["plan"]]
        for col in PLAN_COLUMNS:
            assert close(r[col.header], entry[col.key] * col.scale, col.fmt), (r["plan"], col.header)
        assert close(r["EE / bound"], entry["ee_bit_per_J"] / summary["bound"]["ee_max_bit_per_J"], ".3f")


def test_paper_rows_are_labelled_claims_beside_ours(summary):
    rows = tables(render_report(typed_summary(summary)))["The paper's Table I beside ours"]
    by_label = {r["row"]: r for r in rows}
    claim = by_label["Algorithm 1: paper's claim"]
    assert claim["EE [kbit/J]"] == "74.550" and claim["avg power [W]"] == "116.98"
    ours = by_label["algorithm1: uavrelay"]
    assert close(ours["EE [kbit/J]"], summary["plans"]["algorithm1"]["ee_bit_per_J"] / 1e3, ".3f")
    assert "zeng_ee: not computed in this run" in by_label  # the summary has no zeng_ee plan
    assert len([r for r in rows if r["row"].endswith("paper's claim")]) == len(PAPER_TABLE_I)


def test_numbers_follow_the_summary(summary):
    """Nothing is pasted: change the summary and the report changes with it."""
    other = copy.deepcopy(summary)
    other["plans"]["algorithm1"]["avg_power_W"] = 123.456
    other["bound"]["ee_max_bit_per_J"] = 12345.0
    md = render_report(typed_summary(other))
    row = tables(md)["Plans (the paper's Table I, computed)"][0]
    assert row["avg power [W]"] == "123.46"
    assert "**12.345 kbit/J**" in md


def test_flight_table(summary):
    rows = tables(render_report(typed_summary(summary)))["Flight validation"]
    assert len(rows) == len(summary["flights"])
    for r, e in zip(rows, summary["flights"]):
        assert r["status"] == e["status"] and r["plan"] == e["plan"]
        assert close(r["model [kJ]"], e["model_energy_J"] / 1e3, ".3f")
        assert close(r["model floored [kJ]"], e["model_energy_floored_J"] / 1e3, ".3f")
        assert close(r["measured thrust [kJ]"], e["measured_energy_J"]["thrust_power"] / 1e3, ".3f")
        assert close(r["electrical [kJ]"], e["measured_energy_J"]["electrical"] / 1e3, ".3f")
        assert close(r["model error [%]"], e["energy_error_pct"], ".2f")
    no_flights = {k: v for k, v in summary.items() if k not in ("flight", "flights")}
    assert "This run has no flights" in render_report(typed_summary(no_flights))


def test_figures_embedded_with_links_that_resolve(summary, tmp_path):
    figs = tmp_path / "figures"
    figs.mkdir()
    paths = [figs / "trajectories.png", figs / "flight_energy.png"]
    for p in paths:
        p.write_bytes(b"\x89PNG\r\n\x1a\n")
    md = write_report(tmp_path, typed_summary(summary), paths).read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert links == ["figures/trajectories.png", "figures/flight_energy.png"]
    assert all((tmp_path / link).is_file() for link in links)
    assert "README.md" in md and "Deviations from the paper" in md


def test_missing_numbers_are_na_not_zeros(summary):
    other = copy.deepcopy(summary)
    other["plans"]["algorithm1"]["user_rate_bps"] = None  # summary.json writes null for NaN
    row = tables(render_report(typed_summary(other)))["Plans (the paper's Table I, computed)"][0]
    assert row["user rate [Mbit/s]"] == "n/a"


def test_run_outputs_from_a_run_directory(tmp_path):
    """The whole looking-at stage from files: recording, figures (with the flight ones), report."""
    import json

    import pyarrow.parquet as pq

    from mavlink_bridge.recording import read_recording
    from planner.scenario import scenario_to_toml
    from synthetic_run import flight_log
    from uavrelay.report import write_run_outputs

    sc = paper_scenario(40)
    plans = {"algorithm1": circle_plan(sc), "circular": circle_plan(sc, center_m=(300.0, 100.0), radius_m=200.0, algorithm="circular")}
    (tmp_path / "scenario.toml").write_text(scenario_to_toml(sc))
    for name, traj in plans.items():
        traj.save(tmp_path / "plans" / f"{name}.json")
    pq.write_table(flight_log(sc, duration_s=10.0), tmp_path / "flight.parquet")
    summary = summary_dict(plans)
    (tmp_path / "summary.json").write_text(json.dumps(complete_summary(summary)))
    from mavlink_bridge.run_directory import RunDirectory

    run = RunDirectory(tmp_path)
    out = write_run_outputs(run, run.load())
    names = [p.name for p in out.figures]
    assert names == ["trajectories.png", "convergence_ee.png", "convergence_energy.png", "transmit_power.png",
                     "flight_power.png", "flight_energy.png"]
    assert all(p.is_file() for p in out.figures)
    md = out.report.read_text()
    assert all(f"(figures/{n})" in md for n in names)
    assert "/world/flights/flight/path" in read_recording(out.recording).entities


# --------------------------------------------------------------------------------------------
# The validation sections, on a summary shaped like `uavrelay validate`'s (synthetic_run.validation_summary)

from uavrelay.report import BREAKDOWN_COLUMNS, findings  # noqa: E402
from synthetic_run import IDENTIFIED, failed_flight, validation_summary  # noqa: E402


@pytest.fixture(scope="module")
def vsummary():
    sc = paper_scenario(40)
    plans = {"algorithm1": circle_plan(sc),
             "circular": circle_plan(sc, center_m=(300.0, 100.0), radius_m=200.0, algorithm="circular"),
             "zeng_ee": circle_plan(sc, radius_m=120.0, algorithm="zeng_ee"),
             "algorithm1_aerosonde": circle_plan(sc, radius_m=150.0, algorithm="algorithm1")}
    return validation_summary(plans)


def flight(summary, name):
    return next(e for e in summary["flights"] if e["name"] == name)


def sig_close(cell: str, value: float, digits: int = 3) -> bool:
    """The cell shows ``value`` to ``digits`` significant digits."""
    return math.isclose(float(cell), value, rel_tol=0.5 * 10 ** (1 - digits))


def test_opening_sentences_carry_the_computed_percentages(vsummary):
    md = render_report(typed_summary(vsummary))
    said = md.split("## What the flights say\n\n", 1)[1].split("\n\n", 1)[0]
    prim = vsummary["flight"]
    b = prim["breakdown"]
    thrust = prim["measured_energy_J"]["thrust_power"]
    assert f"measured {thrust / 1e3:.1f} kJ of thrust work" in said
    assert f"predicts {prim['model_energy_J'] / 1e3:.1f} kJ ({prim['energy_error_pct']:+.1f} %)" in said
    assert f"{prim['model_energy_floored_J'] / 1e3:.1f} kJ ({prim['energy_error_floored_pct']:+.1f} %)" in said
    # the shares of the gap, computed here from the breakdown's energies
    assert f"({100 * b['credited_J'] / b['gap_J']:.1f} %)" in said
    assert f"({100 * b['brake_J'] / b['gap_J']:.1f} % of the gap)" in said
    # the realistic airframe: its stall check on the primary plan, and that it cannot fly the slow loops
    sc = flight(vsummary, "algorithm1-aerosonde-tracking")["stall_check"]
    assert f"in {100 * sc['fraction_below']:.1f} % of its slots" in said
    assert "the aerosonde cannot fly the paper's slow loops" in said
    assert f"{flight(vsummary, 'algorithm1-aerosonde-tracking')['track_error_rms_m']:.1f} m RMS" in said
    # its re-plan: identified c1, c2, v_min, the plan's EE and how it fared in flight
    rp = vsummary["replanned"]["aerosonde"]
    re_e = flight(vsummary, "algorithm1_aerosonde-aerosonde-tracking")
    assert f"c1 = {rp['c1_kg_per_m']:.4g} kg/m" in said and f"v_min = {rp['v_min_mps']:.1f} m/s" in said
    assert f"promises {vsummary['plans']['algorithm1_aerosonde']['ee_bit_per_J']:.0f} bit/J" in said
    assert f"({re_e['energy_error_pct']:+.1f} %)" in said
    flown = vsummary["rankings"]["aerosonde-tracking"]["plans"]["algorithm1_aerosonde"]["flown_ee_bit_per_J"]
    assert f"reached {flown:.0f} bit/J" in said
    assert "1 of 8 flights failed: zeng_ee-aerosonde-tracking (failed: stalled at t = 12.0 s)" in said
    # the paper's airframe flies the primary plan above its stall limit: no "cannot fly" about it
    assert "the paper_uav cannot fly" not in said


def test_opening_sentences_follow_the_numbers(vsummary):
    """Change the credited energy and the brake share and the sentence changes with them (nothing pasted)."""
    other = copy.deepcopy(vsummary)
    total = other["flight"]["breakdown"]["total"]
    total["credited_J"] = 0.25 * total["gap_J"]  # the breakdown's credited energy and share derive from its total
    said = " ".join(findings(typed_summary(other)))
    assert "(25.0 %) is energy it books as recovered" in said
    other["flights"][4]["stall_check"]["fraction_below"] = 0.0
    said = " ".join(findings(typed_summary(other)))
    assert "the aerosonde can fly it as planned" in said and "cannot fly" not in said


#: The breakdown columns the report must show: header -> (key path into a segment entry, scale, format); written
#: out here rather than read from the module's BREAKDOWN_COLUMNS so that a wrong path or unit there fails.
BREAKDOWN_EXPECTED = {
    "time [s]": (("time_s",), 1.0, ".2f"), "time share [%]": (("time_share",), 100.0, ".1f"),
    "measured thrust [kJ]": (("measured_J", "thrust_power"), 1e-3, ".3f"), "measured drag [kJ]": (("measured_J", "drag_power"), 1e-3, ".3f"),
    "brake [kJ]": (("measured_J", "brake"), 1e-3, ".3f"), "electrical [kJ]": (("measured_J", "electrical"), 1e-3, ".3f"),
    "model [kJ]": (("model_J",), 1e-3, ".3f"), "floored [kJ]": (("floored_J",), 1e-3, ".3f"),
    "identified [kJ]": (("identified_J",), 1e-3, ".3f"), "credited [kJ]": (("credited_J",), 1e-3, ".3f"),
    "gap [kJ]": (("gap_J",), 1e-3, ".3f"),
}


def test_breakdown_tables_hold_the_summary(vsummary):
    assert [c.header for c in BREAKDOWN_COLUMNS] == list(BREAKDOWN_EXPECTED)
    t = tables(render_report(typed_summary(vsummary)))
    for name in ("algorithm1-paper_uav-tracking", "algorithm1-aerosonde-tracking", "algorithm1_aerosonde-aerosonde-tracking"):
        b = flight(vsummary, name)["breakdown"]
        rows = {r["segment"]: r for r in t[name]}
        expected = {**b["segments"], "total": b["total"], **{k.replace("turn_", "turn: "): v for k, v in b["turn_detail"].items()}}
        assert list(rows) == list(expected), name
        for label, seg in expected.items():
            for header, (path, scale, fmt) in BREAKDOWN_EXPECTED.items():
                value = seg
                for k in path:
                    value = value[k]
                assert close(rows[label][header], value * scale, fmt), (name, label, header)
    # the totals are the segments' sums (the synthetic breakdown keeps flight_sim.validation's identities)
    rows = {r["segment"]: r for r in t["algorithm1-paper_uav-tracking"]}
    parts = sum(float(rows[s]["gap [kJ]"]) for s in ("straight", "turn", "accelerating", "decelerating"))
    assert math.isclose(parts, float(rows["total"]["gap [kJ]"]), abs_tol=3e-3)


def test_flight_table_has_timing_beside_track_error(vsummary):
    rows = tables(render_report(typed_summary(vsummary)))["Flight validation"]
    assert len(rows) == len(vsummary["flights"])
    for r, e in zip(rows, vsummary["flights"]):
        rms, mx = (c.strip() for c in r["timing lag rms / max [s]"].split(" / "))
        if e["timing_error_s"] is None:
            assert (rms, mx) == ("n/a", "n/a"), e["name"]
        else:
            assert close(rms, e["timing_error_s"], ".3f") and close(mx, e["timing_error"]["lag_max_abs_s"], ".3f")


def test_airframes_table_shows_both_fits_with_significant_digits(vsummary):
    rows = {r["airframe"]: r for r in tables(render_report(typed_summary(vsummary)))["Airframes: identified c1, c2"]}
    assert list(rows) == list(vsummary["airframes"])
    for name, a in vsummary["airframes"].items():
        r = rows[name]
        assert sig_close(r["drag fit rms [W]"], a["identified"]["fit_rms_W"])  # 5.86e-12, not 0.00
        assert sig_close(r["thrust fit rms [W]"], a["identified_thrust"]["fit_rms_W"])
        assert sig_close(r["drag fit c1 [kg/m]"], a["identified"]["c1"], 5) and sig_close(r["thrust fit c1 [kg/m]"], a["identified_thrust"]["c1"], 5)
        assert close(r["thrust fit c2 [kg m^3/s^4]"], a["identified_thrust"]["c2"], ".1f")
        assert close(r["stall speed [m/s]"], a["identified"]["stall_speed_mps"], ".2f")
    assert rows["paper_uav"]["drag fit rms [W]"] == "5.86e-12"


def test_stall_table_and_replan_hold_the_summary(vsummary):
    t = tables(md := render_report(typed_summary(vsummary)))
    rows = {(r["airframe"], r["plan"]): r for r in t["Stall check"]}
    for e in vsummary["flights"]:
        sc, r = e["stall_check"], rows[(e["aircraft"], e["plan"])]
        assert close(r["limit [m/s]"], sc["limit_mps"], ".2f") and close(r["min planned speed [m/s]"], sc["min_speed_mps"], ".2f")
        assert close(r["slots below [%]"], 100 * sc["fraction_below"], ".1f")
        assert close(r["below, with load factor [%]"], 100 * sc["fraction_below_turning"], ".1f")
    assert rows[("aerosonde", "algorithm1")]["verdict"] == "below the limit"
    assert rows[("paper_uav", "algorithm1")]["verdict"] == "ok"
    assert rows[("aerosonde", "algorithm1_aerosonde")]["verdict"] == "below in turns"  # at the 1 g limit, not above it in turns
    assert "- aerosonde: 2 of 4 plans ask for speeds below the limit" in md  # zeng_ee (failed) and algorithm1
    assert "the aerosonde cannot fly the paper's slow loops as planned" in md
    (row,) = t["Re-planned for the airframe"]
    rp = vsummary["replanned"]["aerosonde"]
    assert row["plan"] == rp["plan"] and row["scenario"] == rp["scenario"]
    assert sig_close(row["c1 [kg/m]"], rp["c1_kg_per_m"], 5) and close(row["c2 [kg m^3/s^4]"], rp["c2_kg_m3_per_s4"], ".1f")
    assert close(row["v_min [m/s]"], rp["v_min_mps"], ".2f") and close(row["v_max [m/s]"], rp["v_max_mps"], ".2f")
    assert close(row["v_min / stall speed"], rp["v_min_mps"] / vsummary["airframes"]["aerosonde"]["identified"]["stall_speed_mps"], ".2f")
    assert close(row["model EE [bit/J]"], vsummary["plans"][rp["plan"]]["ee_bit_per_J"], ".1f")
    flown = vsummary["rankings"]["aerosonde-tracking"]["plans"][rp["plan"]]["flown_ee_bit_per_J"]
    assert close(row["flown EE, tracking [bit/J]"], flown, ".1f")
    sc = flight(vsummary, "algorithm1_aerosonde-aerosonde-tracking")["stall_check"]
    assert (f"slowest planned speed {sc['min_speed_mps']:.2f} m/s against a 1 g limit of {sc['limit_mps']:.2f} m/s; "
            f"{100 * sc['fraction_below']:.1f} % of its slots below it, {100 * sc['fraction_below_turning']:.1f} % below it "
            "with the load factor") in md


def test_ranking_tables_hold_the_summary(vsummary):
    md = render_report(typed_summary(vsummary))
    t = tables(md)
    for key, r in vsummary["rankings"].items():
        rows = {row["plan"]: row for row in t[key]}
        assert list(rows) == list(r["plans"])
        for plan, p in r["plans"].items():
            row = rows[plan]
            assert row["status"] == p["status"]
            assert close(row["model EE [bit/J]"], p["model_ee_bit_per_J"], ".1f")
            if p["flown_ee_bit_per_J"] is None:
                assert row["flown EE [bit/J]"] == "n/a" and row["flown rank"] == "n/a" and row["model rank"] == "n/a"
            else:
                assert close(row["flown EE [bit/J]"], p["flown_ee_bit_per_J"], ".1f")
                assert int(row["model rank"]) == r["model_order"].index(plan) + 1
                assert int(row["flown rank"]) == r["flown_order"].index(plan) + 1
        assert f"Kendall tau = {r['kendall_tau']:.3f}" in md
        assert f"Model order: {', '.join(r['model_order'])}." in md
    assert t["aerosonde-tracking"][[row["plan"] for row in t["aerosonde-tracking"]].index("zeng_ee")]["status"].startswith("failed")


def test_failed_flight_without_breakdown_renders(vsummary):
    """The realistic airframe's primary flight failed at once: no breakdown, None everywhere; a re-plan failed too."""
    other = copy.deepcopy(vsummary)
    i = next(k for k, e in enumerate(other["flights"]) if e["name"] == "algorithm1-aerosonde-tracking")
    other["flights"][i] = failed_flight("algorithm1", "aerosonde", status="failed: trim failed at 12.5 m/s")
    other["flights"][i]["stall_check"] = None
    ranked = other["rankings"]["aerosonde-tracking"]["plans"]["algorithm1"]
    ranked.update(status="failed: trim failed at 12.5 m/s", track_error_rms_m=None, flown_secrecy_bits=None,
                  measured_energy_J=None, flown_ee_bit_per_J=None, planned_secrecy_flown_ee_bit_per_J=None)
    other["replanned"]["extra_uav"] = {"status": "failed: airframe_scenario: v_min above v_max"}
    md = render_report(typed_summary(other))
    t = tables(md)
    failed = {r["flight"]: r["status"] for r in t["Failed flights"]}
    assert failed["algorithm1-aerosonde-tracking"] == "failed: trim failed at 12.5 m/s"
    assert failed["zeng_ee-aerosonde-tracking"] == "failed: stalled at t = 12.0 s"
    assert failed["re-plan for extra_uav"] == "failed: airframe_scenario: v_min above v_max"
    section = md.split("### algorithm1-aerosonde-tracking\n", 1)[1].split("###", 1)[0]
    assert "No energy breakdown for this flight (status: failed: trim failed at 12.5 m/s): n/a." in section
    row = next(r for r in t["Flight validation"] if r["plan"] == "algorithm1" and r["aircraft"] == "aerosonde" and r["mode"] == "tracking")
    assert row["model [kJ]"] == "n/a" and row["measured thrust [kJ]"] == "n/a" and row["track error rms / max [m]"] == "n/a / n/a"
    assert f"| algorithm1 | failed: trim failed at 12.5 m/s | {ranked['model_ee_bit_per_J']:.1f} | n/a | n/a |" in md  # not ranked
    assert "Re-planning for the extra_uav did not happen" not in md  # extra_uav never flew: no sentence about it


def test_a_not_tracked_flight_is_shown_measured_and_not_counted_as_failed(vsummary):
    """A flight that finished far from its plan (flight_sim.fly's "not tracked" status) keeps its
    numbers in the flight table and its stall sentence, is listed with why, and is no failure."""
    other = copy.deepcopy(vsummary)
    e = flight(other, "algorithm1-aerosonde-tracking")
    e["status"] = f"not tracked: track error {e['track_error_rms_m']:.1f} m RMS > 15 m"
    md = render_report(typed_summary(other))
    said = md.split("## What the flights say\n\n", 1)[1].split("\n\n", 1)[0]
    assert f"its track error was {e['track_error_rms_m']:.1f} m RMS" in said
    assert "reported as not tracked and left out of the EE ranking" in said
    assert "1 of 8 flights failed: zeng_ee-aerosonde-tracking (failed: stalled at t = 12.0 s)." in said
    assert f"1 finished far from their plan (measured, not ranked): algorithm1-aerosonde-tracking ({e['status']})." in said
    t = tables(md)
    assert {r["flight"]: r["status"] for r in t["Failed flights"]}["algorithm1-aerosonde-tracking"] == e["status"]
    assert "1 failure(s) and 1 flight(s) not tracked" in md
    row = next(r for r in t["Flight validation"] if r["plan"] == "algorithm1" and r["aircraft"] == "aerosonde" and r["mode"] == "tracking")
    assert row["status"] == e["status"] and row["measured thrust [kJ]"] != "n/a"


def test_a_summary_without_the_validation_parts_renders_and_a_partial_entry_is_refused(summary, vsummary):
    """A summary with plans and flights but no breakdowns, rankings, airframes or re-plans renders
    without those sections; an entry with keys missing is not this version's summary: reading it is
    one line naming the path, not a report of n/a."""
    from mavlink_bridge.run_summary import SummaryError

    md = render_report(typed_summary(summary))
    assert "## What the flights say" in md and "## Failed flights" in md
    assert "## EE ranking" not in md and "## Stall check" not in md and "## Airframes" not in md
    partial = copy.deepcopy(vsummary)
    partial["flights"][1] = {"aircraft": "aerosonde", "plan": "algorithm1", "mode": "tracking", "status": "ok"}
    with pytest.raises(SummaryError, match=r"^synthetic summary: flights\[1\]\.flight_seconds: missing"):
        typed_summary(partial)


def test_mission_energy_table_holds_the_csv(tmp_path, monkeypatch):
    """report.md's mission energy budget shows mission_energy.csv's legs and total, no more than
    MISSION_ENERGY_ROWS legs, and names the airframe whose model predicted it."""
    import csv

    from flight_sim.identify import ElectricalPowerModel
    from mavlink_bridge.mission_export import write_run_outputs as write_mavlink_outputs
    import uavrelay.report as report
    from uavrelay.report import render_report

    monkeypatch.setattr(report, "MISSION_ENERGY_ROWS", 4)
    MISSION_ENERGY_ROWS = 4

    sc = paper_scenario(40)
    circle_plan(sc, radius_m=150.0).save(tmp_path / "trajectory.json")
    assert "Mission energy budget" not in render_report(typed_summary(summary_dict({"algorithm1": circle_plan(sc)})), run_dir=tmp_path)
    write_mavlink_outputs(tmp_path, energy_model=ElectricalPowerModel(40.0, 2e-3, 3000.0, 7.5))
    rows = list(csv.DictReader(open(tmp_path / "mission_energy.csv")))
    summary = summary_dict({"algorithm1": circle_plan(sc)})
    ident, ident_thrust, mass_kg = IDENTIFIED["paper_uav"]
    summary["airframes"] = {"paper_uav": {"identified": ident, "identified_thrust": ident_thrust, "mass_kg": mass_kg,
                                          "identified_electrical": {"p0_W": 40.0, "c1": 2e-3, "c2": 3000.0, "fit_rms_W": 7.5}}}
    md = render_report(typed_summary(summary), run_dir=tmp_path)
    section = md.split("## Mission energy budget", 1)[1].split("\n## ", 1)[0]
    assert "paper_uav" in section and "RMS 7.5 W" in section
    lines = [ln for ln in section.splitlines() if ln.startswith("| ")][2:]
    legs = rows[:-1]
    assert len(legs) > MISSION_ENERGY_ROWS   # the circle has more legs than the table shows
    assert len(lines) == MISSION_ENERGY_ROWS + 2 and f"{len(legs) - MISSION_ENERGY_ROWS} more" in lines[-2]
    first = [c.strip() for c in lines[0].strip("|").split("|")]
    assert first[5] == f"{float(legs[0]['energy_Wh']):.2f}" and first[6] == f"{float(legs[0]['battery_pct']):.2f}"
    total = [c.strip() for c in lines[-1].strip("|").split("|")]
    assert total[5] == f"{float(rows[-1]['energy_Wh']):.2f}"
