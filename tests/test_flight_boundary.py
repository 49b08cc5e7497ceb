"""The JSBSim boundary: units, the model's constants, gravity and density where the plans fly,
and the energy meter's helper functions.

Reference values: unit definitions are exact (NIST SP 811: 1 ft = 0.3048 m, 1 lbf =
4.4482216152605 N); the 1976 standard atmosphere at 588 m gives 1.15734 kg/m^3 (the density the
paper_uav polar was derived at); WGS84 normal gravity at 47.4 deg is 9.8078 m/s^2 at sea level,
about 9.806 at 588 m; the paper uses 9.81.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight_sim.energy_meter import electrical_power_W, energy_balance_residual_J, predict_energies, trapezoid_J
from flight_sim.flown_track import FlownTrack
from flight_sim.jsbsim_boundary import (
    FT_TO_M,
    FTLBF_TO_J,
    LBF_TO_N,
    SLUG_PER_FT3_TO_KG_PER_M3,
    SLUG_TO_KG,
    STATE_CHANNELS,
    STATE_PROPERTIES,
    EnergyReading,
    JSBSimModel,
    StateSample,
    run_in_worker,
    state_columns,
)
from planner.energy import PowerCoefficients
from planner.scenario import load_scenario


def test_unit_constants():
    assert FT_TO_M == 0.3048
    assert LBF_TO_N == pytest.approx(4.4482216152605, rel=1e-15)
    assert SLUG_TO_KG == pytest.approx(14.593902937, rel=1e-9)
    assert FTLBF_TO_J == pytest.approx(1.3558179483, rel=1e-9)
    assert SLUG_PER_FT3_TO_KG_PER_M3 == pytest.approx(515.378818, rel=1e-8)


def _home_figures() -> dict:
    m = JSBSimModel("paper_uav")
    m.set_initial_conditions(47.397742, 8.545594, 588.0, 15.0, 0.0, terrain_alt_m=488.0)
    m.run_ic()
    p = m.airframe_params()
    return {"g": m.gravity_mps2(), "g_eff": m.effective_gravity_mps2(), "rho": m.density_kg_m3(),
            "params": p, "agl": m.get("position/h-agl-ft") * FT_TO_M}


@pytest.fixture(scope="module")
def home():
    return run_in_worker(_home_figures)


def _state_at_home() -> tuple:
    m = JSBSimModel("paper_uav")
    m.set_initial_conditions(47.397742, 8.545594, 588.0, 15.0, math.radians(90.0), terrain_alt_m=488.0)
    m.run_ic()
    read = m.state_reader()
    return read(), read(), m.energy_reader()(), m.density_kg_m3()


def test_the_state_is_read_by_name_and_in_si():
    """StateSample's fields come from STATE_CHANNELS in order and arrive converted: the initial
    conditions set in SI (588 m MSL, 100 m above the terrain, 15 m/s due east) read back in SI."""
    assert tuple(STATE_CHANNELS) == StateSample._fields
    assert STATE_PROPERTIES == tuple(prop for prop, _ in STATE_CHANNELS.values())
    s, again, energy, rho = run_in_worker(_state_at_home)
    assert isinstance(s, StateSample) and isinstance(energy, EnergyReading)
    assert s.alt_m == pytest.approx(588.0, abs=1e-6) and s.agl_m == pytest.approx(100.0, abs=0.05)
    assert s.airspeed_mps == pytest.approx(15.0, rel=1e-9)
    assert s.ve_mps == pytest.approx(15.0, rel=1e-9) and s.vn_mps == pytest.approx(0.0, abs=1e-9)
    assert s.rho_kg_m3 == rho and s.lat_deg == pytest.approx(47.397742, abs=1e-9)
    assert all(math.isfinite(e) for e in energy) and energy.thrust_positive_J >= energy.thrust_J  # positive part >= net
    cols = state_columns([s, again])
    assert cols.alt_m.shape == (2,) and cols.airspeed_mps[1] == again.airspeed_mps
    assert state_columns([]).t_s.shape == (0,)


def test_gravity_and_density_at_the_home(home):
    assert home["g"] == pytest.approx(9.822, abs=2e-3)            # WGS84 attraction, no centrifugal part
    assert home["g_eff"] == pytest.approx(9.81, rel=1e-3)         # what the airframe lifts
    assert home["rho"] == pytest.approx(1.157343, rel=1e-5)
    assert home["agl"] == pytest.approx(100.0, abs=0.05)


def test_paper_uav_polar_reproduces_the_papers_coefficients(home):
    p = home["params"]
    polar = p.power_coefficients(home["rho"], 9.81)
    assert polar.c1_kg_per_m == pytest.approx(9.26e-4, rel=1e-3)
    assert polar.c2_kg_m3_per_s4 == pytest.approx(2250.0, rel=1e-3)
    assert p.mass_kg == pytest.approx(10.0, rel=1e-6)
    assert p.stall_speed_mps(home["rho"], 9.81) == pytest.approx(8.2, abs=0.05)
    assert p.span_m**2 / p.wing_area_m2 == pytest.approx(1.6, abs=0.01)  # the odd aspect ratio the paper forces


def test_electrical_power_signs(home):
    p = home["params"]
    # Motoring: input power exceeds shaft power (copper and no-load losses).
    assert electrical_power_W(np.array([200.0]), np.array([3500.0]), p)[0] > 200.0
    # Windmilling hard enough: the motor returns power (negative).
    assert electrical_power_W(np.array([-200.0]), np.array([3500.0]), p)[0] < 0.0
    # Ideal motor limit: P_el = E I + I^2 R with I = Q / Kt + I0.
    rpm, shaft = 3000.0, 150.0
    omega = rpm * 2 * math.pi / 60
    kt = 60 / (2 * math.pi * p.kv_rpm_per_volt)
    i = shaft / omega / kt + p.noload_current_A
    assert electrical_power_W(np.array([shaft]), np.array([rpm]), p)[0] == pytest.approx(
        (rpm / p.kv_rpm_per_volt + i * p.resistance_ohm) * i)


def test_energy_helpers():
    assert trapezoid_J(np.array([0.0, 1.0, 2.0]), np.array([0.0, 10.0, 10.0])) == 15.0
    assert energy_balance_residual_J(100.0, 70.0, 20.0, 5.0) == 5.0
    # The model on a steady circle-free straight line: dt sum P, no kinetic change.
    scen = load_scenario("paper")
    t = np.arange(0.0, 10.0, 0.05)
    track = FlownTrack.from_log({"t_s": t, "ve_mps": np.full_like(t, 20.0), "vn_mps": np.zeros_like(t)})
    e = predict_energies(track, scen, identified=PowerCoefficients(1e-3, 2000.0))
    p20 = 9.26e-4 * 20**3 + 2250 / 20
    assert e.model_J == pytest.approx(p20 * (t[-1] - t[0]), rel=1e-9)
    assert e.floored_J == pytest.approx(e.model_J, rel=1e-9)
    assert e.identified_J == pytest.approx((1e-3 * 8000 + 100) * (t[-1] - t[0]), rel=1e-9)


def _motor_params(aircraft: str):
    return JSBSimModel(aircraft).airframe_params()


@pytest.mark.parametrize("aircraft", ["paper_uav", "aerosonde"])
def test_motor_constants_repeated_as_uav_properties_equal_the_engine_file(aircraft):
    """The electrical power uses Kv, R, I0 and the voltage from ``uav/motor-*`` (JSBSim does not
    expose its motor's constants); each aircraft file repeats them from its engine file, so the
    two copies must agree (source: ``aircraft/NAME/Engines/*_motor.xml``, read here as XML)."""
    import xml.etree.ElementTree as ET

    from flight_sim.jsbsim_boundary import MODELS_ROOT

    folder = MODELS_ROOT / "aircraft" / aircraft
    engine = ET.parse(folder / f"{aircraft}.xml").getroot().find("propulsion/engine").get("file")
    motor = ET.parse(folder / "Engines" / f"{engine}.xml").getroot()
    p = run_in_worker(_motor_params, aircraft)
    for tag, value in [("velocityconstant", p.kv_rpm_per_volt), ("coilresistance", p.resistance_ohm),
                       ("noloadcurrent", p.noload_current_A), ("maxvolts", p.max_volts)]:
        assert float(motor.find(tag).text) == pytest.approx(value, rel=1e-12), tag
