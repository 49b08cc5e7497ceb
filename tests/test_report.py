"""report.md: its tables hold the numbers of summary.json (parsed back and compared), the paper's
Table I appears only as the paper's claims, and every figure is embedded with a working link."""

from __future__ import annotations

import copy
import math
import re

import pytest

from uavrelay.report import PAPER_TABLE_I, PLAN_COLUMNS, render_report, write_report
from synthetic_run import circle_plan, paper_scenario, summary_dict


@pytest.fixture(scope="module")
def summary():
    sc = paper_scenario(40)
    plans = {"algorithm1": circle_plan(sc), "circular": circle_plan(sc, center_m=(300.0, 100.0), radius_m=200.0, algorithm="circular"),
             "algorithm2": circle_plan(sc, radius_m=70.0, algorithm="algorithm2")}
    return summary_dict(plans)


def tables(md: str) -> dict[str, list[dict[str, str]]]:
    """Every markdown table under each '## ' heading, as a list of {header: cell} rows."""
    out: dict[str, list[dict[str, str]]] = {}
    section, header = "", None
    for line in md.splitlines():
        if line.startswith("## "):
            section, header = line[3:].strip(), None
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
    md = write_report(tmp_path, summary).read_text()
    rows = tables(md)["Plans (the paper's Table I, computed)"]
    assert [r["plan"] for r in rows] == list(summary["plans"])
    for r in rows:
        entry = summary["plans"][r["plan"]]
        for col in PLAN_COLUMNS:
            assert close(r[col.header], entry[col.key] * col.scale, col.fmt), (r["plan"], col.header)
        assert close(r["EE / bound"], entry["ee_bit_per_J"] / summary["bound"]["ee_max_bit_per_J"], ".3f")


def test_paper_rows_are_labelled_claims_beside_ours(summary):
    rows = tables(render_report(summary))["The paper's Table I beside ours"]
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
    md = render_report(other)
    row = tables(md)["Plans (the paper's Table I, computed)"][0]
    assert row["avg power [W]"] == "123.46"
    assert "**12.345 kbit/J**" in md


def test_flight_table(summary):
    rows = tables(render_report(summary))["Flight validation"]
    assert len(rows) == len(summary["flights"])
    for r, e in zip(rows, summary["flights"]):
        assert r["status"] == e["status"] and r["plan"] == e["plan"]
        assert close(r["model [kJ]"], e["model_energy_J"] / 1e3, ".3f")
        assert close(r["model floored [kJ]"], e["model_energy_floored_J"] / 1e3, ".3f")
        assert close(r["measured thrust [kJ]"], e["measured_energy_J"]["thrust_power"] / 1e3, ".3f")
        assert close(r["electrical [kJ]"], e["measured_energy_J"]["electrical"] / 1e3, ".3f")
        assert close(r["model error [%]"], e["energy_error_pct"], ".2f")
    no_flights = {k: v for k, v in summary.items() if k not in ("flight", "flights")}
    assert "This run has no flights" in render_report(no_flights)


def test_figures_embedded_with_links_that_resolve(summary, tmp_path):
    figs = tmp_path / "figures"
    figs.mkdir()
    paths = [figs / "trajectories.png", figs / "flight_energy.png"]
    for p in paths:
        p.write_bytes(b"\x89PNG\r\n\x1a\n")
    md = write_report(tmp_path, summary, paths).read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert links == ["figures/trajectories.png", "figures/flight_energy.png"]
    assert all((tmp_path / link).is_file() for link in links)
    assert "README.md" in md and "Deviations from the paper" in md


def test_missing_numbers_are_dashes_not_zeros(summary):
    other = copy.deepcopy(summary)
    other["plans"]["algorithm1"]["user_rate_bps"] = None  # summary.json writes null for NaN
    row = tables(render_report(other))["Plans (the paper's Table I, computed)"][0]
    assert row["user rate [Mbit/s]"] == "–"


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
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    out = write_run_outputs(tmp_path)
    names = [p.name for p in out.figures]
    assert names == ["trajectories.png", "convergence_ee.png", "convergence_energy.png", "transmit_power.png",
                     "flight_power.png", "flight_energy.png"]
    assert all(p.is_file() for p in out.figures)
    md = out.report.read_text()
    assert all(f"(figures/{n})" in md for n in names)
    assert "/world/flights/flight/path" in read_recording(out.recording).entities
