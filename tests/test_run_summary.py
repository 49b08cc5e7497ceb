"""The typed run summary (mavlink_bridge.run_summary): summary.json read and written by one codec,
keys and values unchanged, and a file that is not this version's summary refused in one line."""

from __future__ import annotations

import copy
import json

import pytest

from mavlink_bridge.run_summary import FORMAT, RunSummary, SummaryError
from synthetic_run import (calibration_summary, circle_plan, complete_summary, paper_scenario, summary_dict,
                           validation_summary)


@pytest.fixture(scope="module")
def validate_like() -> dict:
    sc = paper_scenario(40)
    plans = {name: circle_plan(sc, algorithm=name) for name in
             ("algorithm1", "circular", "zeng_ee", "flight_aware_paper_uav", "flight_aware_aerosonde")}
    return complete_summary(validation_summary(plans))


def test_a_summary_reads_and_writes_back_key_for_key(validate_like):
    """Every key and value of a validate-shaped summary (breakdowns, stall checks, timing,
    airframes, re-plans with deceleration profiles, rankings) and of a calibrate summary survives
    the typed form; the derived values (a segment's gap, a stall check's ok, a flight's name) are
    written from the fields they derive from."""
    for data in (validate_like, complete_summary(calibration_summary())):
        s = RunSummary.from_json_text(json.dumps(data), "summary 'x.json'")
        back = json.loads(s.to_json_text())
        assert back == json.loads(json.dumps(data))
        assert list(back) == [k for k in ("format", "scenario", "aircraft", "mode", "bound", "plans", "planning_wall_seconds",
                                          "airframes", "replanned", "rankings", "flight", "flights", "calibration",
                                          "calibration_converged", "wall_seconds") if k in data]
    s = RunSummary.from_json(validate_like, "summary")
    e = s.find_flight("algorithm1-aerosonde-tracking")
    assert e is not None and e.name == "algorithm1-aerosonde-tracking" and e.breakdown.aircraft == "aerosonde"
    assert e.breakdown.segment("turn").gap_J == pytest.approx(validate_like["flights"][4]["breakdown"]["segments"]["turn"]["gap_J"])
    assert s.rankings["paper_uav-tracking"].plan("algorithm1").status == "ok"


def test_parts_a_command_did_not_produce_are_absent_not_null():
    sc = paper_scenario(40)
    plan_only = complete_summary(summary_dict({"algorithm1": circle_plan(sc)}, with_flights=False))
    s = RunSummary.from_json(plan_only, "summary")
    assert s.flights is None and s.airframes is None and s.calibration is None
    assert set(json.loads(s.to_json_text())) == {"format", "plans", "bound"}
    assert "ratio_to_bound" in json.loads(s.to_json_text())["plans"]["algorithm1"]
    assert "energy_model" not in json.loads(s.to_json_text())["plans"]["algorithm1"]  # a paper-model plan


@pytest.mark.parametrize("text, message", [
    ("{", "summary 'runs/x/summary.json': line 1 column 2: not valid JSON"),
    ('{"format": "uavrelay.summary/0"}', "summary 'runs/x/summary.json': format 'uavrelay.summary/0', expected 'uavrelay.summary/1'"),
    ("[1, 2]", "summary 'runs/x/summary.json': expected a JSON object, got list"),
])
def test_not_this_versions_summary_is_one_line(text, message):
    with pytest.raises(SummaryError) as err:
        RunSummary.from_json_text(text, "summary 'runs/x/summary.json'")
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_a_wrong_type_or_an_unknown_key_names_its_path(validate_like):
    bad = copy.deepcopy(validate_like)
    bad["flights"][3]["status"] = 5
    with pytest.raises(SummaryError, match=r"^summary 'x': flights\[3\]\.status: expected str, got 5$"):
        RunSummary.from_json(bad, "summary 'x'")
    bad = copy.deepcopy(validate_like)
    bad["replanned"]["aerosonde"]["deceleration"]["algorithm1"]["braking_kJ"] = 1.0
    with pytest.raises(SummaryError, match=r"replanned\.aerosonde\.deceleration\.algorithm1\.braking_kJ: unknown key"):
        RunSummary.from_json(bad, "summary 'x'")
    assert RunSummary().format == FORMAT
