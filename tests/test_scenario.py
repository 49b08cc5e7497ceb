"""planner.scenario: presets, TOML round trip and every validation rule (each error names its field)."""

from __future__ import annotations

import math
import tomllib

import pytest

from planner.scenario import (
    PRESETS,
    Disk,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
)


def bad(over: dict, field: str, rule: str = "") -> None:
    """``over`` on top of the paper preset must raise a ScenarioError naming ``field`` (and ``rule``)."""
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict({"preset": "paper", **over})
    msg = str(exc.value)
    assert f"'{field}'" in msg, msg
    assert rule in msg, msg


# -- presets --------------------------------------------------------------------------------
def test_paper_preset_matches_model_md():
    s = load_scenario("paper")
    assert s.user_m == (0.0, 0.0) and s.bs_m == (650.0, 170.0)
    assert s.adversaries == (Disk((-200.0, 0.0), 60.0), Disk((0.0, 100.0), 30.0))
    assert (s.altitude_m, s.c1_kg_per_m, s.c2_kg_m3_per_s4) == (100.0, 9.26e-4, 2250.0)
    assert (s.horizon_s, s.slots, s.periodic, s.start_m) == (120.0, 200, True, (650.0, 170.0))
    assert s.dt_s == pytest.approx(0.6)
    # beta0 = -60 dB over -110 dBm = 1e-14 W: gamma = 1e8 m^2/W.
    assert s.gamma_m2_per_W == pytest.approx(1e8, rel=1e-12)


def test_zeng_preset_has_30_dB_snr_above_the_user():
    s = load_scenario("zeng2017")
    assert s.bs_m is None and not s.has_bs and s.adversaries == ()
    snr = s.gamma_m2_per_W * s.uav_peak_W / s.altitude_m**2
    assert 10 * math.log10(snr) == pytest.approx(30.0, abs=1e-9)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_round_trip_through_toml(name, tmp_path):
    s = load_scenario(name)
    text = scenario_to_toml(s)
    assert scenario_from_dict(tomllib.loads(text)) == s
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    assert load_scenario(path) == s
    assert scenario_from_dict(scenario_to_dict(s)) == s


def test_toml_override_of_a_preset(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('preset = "paper"\n[uav]\naltitude_m = 150.0\n[[adversary]]\ncenter_m = [300.0, 0.0]\nradius_m = 10.0\n')
    s = load_scenario(path)
    assert s.name == "mine" and s.altitude_m == 150.0
    assert s.adversaries == (Disk((300.0, 0.0), 10.0),)  # the list replaces the preset's
    assert s.c2_kg_m3_per_s4 == 2250.0  # untouched keys come from the preset


def test_non_robust_zeroes_radii_only():
    s = load_scenario("paper").non_robust()
    assert [d.radius_m for d in s.adversaries] == [0.0, 0.0]
    assert [d.center_m for d in s.adversaries] == [(-200.0, 0.0), (0.0, 100.0)]


# -- validation rules ----------------------------------------------------------------------
def test_v_min_above_v_max():
    bad({"uav": {"v_min_mps": 50.0, "v_max_mps": 40.0}}, "uav.v_min_mps", "must not exceed")


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_horizon(value):
    bad({"mission": {"horizon_s": value}}, "mission.horizon_s", "> 0")


@pytest.mark.parametrize("value", [0, -5, 2])
def test_too_few_slots(value):
    bad({"mission": {"slots": value}}, "mission.slots", ">= 3")


@pytest.mark.parametrize("key", ["uav_peak_W", "uav_avg_W", "bs_peak_W", "bs_avg_W"])
def test_negative_powers(key):
    bad({"power": {key: -0.1}}, f"power.{key}", ">= 0")


def test_average_above_peak():
    bad({"power": {"uav_avg_W": 2.0}}, "power.uav_avg_W", "must not exceed peak")
    bad({"power": {"bs_avg_W": 5.0}}, "power.bs_avg_W", "must not exceed peak")


def test_zero_uav_peak_power():
    bad({"power": {"uav_peak_W": 0.0, "uav_avg_W": 0.0}}, "power.uav_peak_W", "> 0")


def test_adversary_disk_covering_the_user():
    bad({"adversary": [{"center_m": [50.0, 0.0], "radius_m": 50.0}]}, "adversary[0].radius_m", "covers the user")


def test_negative_adversary_radius():
    bad({"adversary": [{"center_m": [500.0, 0.0], "radius_m": -1.0}]}, "adversary[0].radius_m", ">= 0")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_inf(value):
    bad({"uav": {"altitude_m": value}}, "uav.altitude_m", "finite")
    bad({"nodes": {"user_m": [value, 0.0]}}, "nodes.user_m", "finite")


def test_nan_in_a_toml_file(tmp_path):
    path = tmp_path / "nan.toml"
    path.write_text('preset = "paper"\n[channel]\nnoise_dBm = nan\n')
    with pytest.raises(ScenarioError, match=r"'channel.noise_dBm'.*finite"):
        load_scenario(path)


def test_nan_in_python_built_scenario():
    # with_changes skips the TOML parser: the validator itself must catch non-finite values.
    s = load_scenario("paper")
    with pytest.raises(ScenarioError, match=r"'mission.horizon_s'.*finite"):
        s.with_changes(horizon_s=math.inf)
    with pytest.raises(ScenarioError, match=r"'uav.g_mps2'"):
        s.with_changes(g_mps2=math.nan)


def test_unknown_keys():
    bad({"colour": "red"}, "colour", "unknown key")
    bad({"uav": {"wingspan_m": 3.0}}, "uav.wingspan_m", "unknown key")
    bad({"adversary": [{"center_m": [500.0, 0.0], "radius_m": 1.0, "speed_mps": 3.0}]}, "adversary[0].speed_mps", "unknown key")


def test_wrong_units_are_unknown_keys():
    bad({"uav": {"altitude_ft": 328.0}}, "uav.altitude_ft", "units are part of the name")
    bad({"mission": {"horizon_min": 2.0}}, "mission.horizon_min", "unknown key")


def test_wrong_types():
    bad({"uav": {"altitude_m": "100"}}, "uav.altitude_m", "must be a number")
    bad({"uav": {"altitude_m": True}}, "uav.altitude_m", "must be a number")
    bad({"mission": {"slots": 200.0}}, "mission.slots", "whole number")
    bad({"mission": {"periodic": 1}}, "mission.periodic", "true or false")
    bad({"nodes": {"user_m": [1.0]}}, "nodes.user_m", "pair")
    bad({"name": ""}, "name", "non-empty string")
    bad({"adversary": {"center_m": [1.0, 2.0]}}, "adversary", "array of tables")


def test_missing_fields_without_preset():
    with pytest.raises(ScenarioError, match="is required"):
        scenario_from_dict({"name": "x", "nodes": {"user_m": [0.0, 0.0], "bs": True}})
    d = scenario_to_dict(load_scenario("paper"))
    del d["uav"]["mass_kg"]
    with pytest.raises(ScenarioError, match="'mass_kg'.*is required"):
        scenario_from_dict(d)


def test_missing_adversary_key():
    bad({"adversary": [{"center_m": [500.0, 0.0]}]}, "adversary[0].radius_m", "is required")


def test_unreachable_user():
    # 100 m/s for 120 s: nothing farther than 6 km from the start can be reached and left.
    bad({"nodes": {"user_m": [7000.0, 170.0]}}, "nodes.user_m", "cannot reach it")


def test_home_latitude_range():
    bad({"home": {"lat_deg": 91.0}}, "home.lat_deg", "[-90, 90]")


def test_unknown_preset_and_unreadable_files(tmp_path):
    bad({"preset": "nope"}, "preset", "must be one of")
    with pytest.raises(ScenarioError, match="neither a preset"):
        load_scenario(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[uav\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(broken)
