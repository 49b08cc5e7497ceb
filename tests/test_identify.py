"""Identification of c1, c2 from trimmed JSBSim flight (flight_sim/identify.py).

Reference values and why each tolerance is what it is:
- paper_uav is built so that its drag polar reproduces the paper's c1 = 9.26e-4 kg/m and
  c2 = 2250 kg m^3/s^4 (aircraft/paper_uav/paper_uav.xml header: CD0 and K derived at JSBSim's
  588 m density, weight with g = 9.81). The drag-power fit must match within 1 % (issue 3); the
  remaining known difference is g = 9.81 in the design against JSBSim's effective 9.8067 at the
  home latitude (0.07 % in c2).
- The thrust-power fit sees the installation effect (thrust along the body axis carries part of
  the weight at angle of attack): the issue's prototype measured c1 about +12 % and c2 about
  -3.5 %; we assert the direction and a generous band, and that it is the thrust's share of lift
  (the plain drag fit shows the same shift), not a fitting artefact.
- Turn check: the model's induced factor 1/cos^2(phi) against the measured one; they differ by
  the same thrust share of lift (a few %), and the measured factor must equal (L/W)^2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight_sim.identify import (
    DEFAULT_BANK_ANGLES_DEG,
    Identification,
    IdentificationError,
    fit_power_curve,
    identify,
)
from flight_sim.jsbsim_boundary import FlightModelError

PAPER_C1 = 9.26e-4   # kg/m, the paper's (and Zeng & Zhang 2017's) value
PAPER_C2 = 2250.0    # kg m^3/s^4


@pytest.fixture(scope="module")
def paper(paper_uav_identification) -> Identification:
    return paper_uav_identification  # conftest: identified once per test run


# -- the least-squares fit on its own --------------------------------------------------------
def test_fit_recovers_exact_coefficients_from_synthetic_curve():
    v = np.linspace(8.0, 40.0, 9)
    n = np.array([1.0, 1.0, 1.2, 1.0, 1.5, 1.0, 1.0, 2.0, 1.0])
    p = PAPER_C1 * v**3 + PAPER_C2 * n**2 / v
    c1, c2, rms = fit_power_curve(v, p, n)
    assert c1 == pytest.approx(PAPER_C1, rel=1e-10)
    assert c2 == pytest.approx(PAPER_C2, rel=1e-10)
    assert rms < 1e-9


def test_fit_reports_residual_of_a_curve_it_cannot_represent():
    v = np.linspace(8.0, 40.0, 9)
    p = PAPER_C1 * v**3 + PAPER_C2 / v + 5.0 * np.sin(v)  # not of the form c1 v^3 + c2 / v
    _, _, rms = fit_power_curve(v, p)
    assert 1.0 < rms < 5.0


@pytest.mark.parametrize("v, p", [([10.0], [100.0]), ([10.0, -1.0], [1.0, 2.0]), ([10.0, 20.0], [1.0, np.nan])])
def test_fit_rejects_bad_input(v, p):
    with pytest.raises(IdentificationError):
        fit_power_curve(np.array(v), np.array(p))


# -- paper_uav --------------------------------------------------------------------------------
def test_paper_uav_drag_fit_matches_the_paper_within_one_percent(paper):
    assert len(paper.level) >= 8
    assert paper.c1 == pytest.approx(PAPER_C1, rel=0.01)
    assert paper.c2 == pytest.approx(PAPER_C2, rel=0.01)
    # and the airframe's own declared polar at JSBSim's density and gravity (same formula)
    assert paper.c1 == pytest.approx(paper.analytic_c1, rel=1e-3)
    assert paper.c2 == pytest.approx(paper.analytic_c2, rel=1e-3)
    assert paper.fit_rms_W < 0.01 * float(np.min(paper.level.drag_power_W))


def test_paper_uav_sweep_spans_the_envelope(paper):
    v = paper.level.airspeed_mps
    assert v.min() == pytest.approx(1.15 * paper.stall_speed_mps, rel=1e-3)
    assert v.max() > 3.0 * paper.stall_speed_mps
    assert np.all(paper.level.throttle <= 1.0)
    # the design target: stall about 8 m/s (wing loading 55 N/m^2, CLmax 1.4)
    assert 7.0 < paper.stall_speed_mps < 9.0
    assert paper.min_trim_speed_mps < 1.15 * paper.stall_speed_mps


def test_paper_uav_thrust_fit_shows_the_installation_effect(paper):
    dc1 = paper.thrust_c1 / paper.c1 - 1.0
    dc2 = paper.thrust_c2 / paper.c2 - 1.0
    # direction and size (prototype: +12 %, -3.5 %)
    assert 0.03 < dc1 < 0.25
    assert -0.10 < dc2 < -0.01
    # steady flight: thrust power T u_aero equals drag power D V (force balance along the path),
    # so the whole shift is the thrust's share of lift, visible in the plain drag fit too
    np.testing.assert_allclose(paper.level.thrust_power_W, paper.level.drag_power_W, rtol=2e-3)
    assert paper.drag_plain_c1 == pytest.approx(paper.thrust_c1, rel=5e-3)
    assert paper.drag_plain_c2 == pytest.approx(paper.thrust_c2, rel=5e-3)
    assert paper.level.load_factor[0] < 0.97  # at the slowest point thrust carries > 3 % of W


def test_paper_uav_turn_term(paper):
    tc = paper.turn_check
    np.testing.assert_allclose(tc.bank_deg, DEFAULT_BANK_ANGLES_DEG)
    np.testing.assert_allclose(tc.factor_predicted, 1.0 / np.cos(np.radians(tc.bank_deg)) ** 2, rtol=1e-3)
    # the induced power really grows with the bank, close to the model's 1/cos^2(phi) ...
    assert np.all(np.diff(tc.factor_measured) > 0)
    np.testing.assert_allclose(tc.factor_measured, tc.factor_predicted, rtol=0.06)
    # ... and below it by the thrust's share of lift: the measured factor is (L/W)^2
    assert np.all(tc.factor_measured < tc.factor_predicted)
    np.testing.assert_allclose(tc.factor_measured, tc.load_factor_sq, rtol=1e-3)


def test_summary_has_the_contract_keys(paper):
    s = paper.to_summary()
    assert set(s) == {"identified", "identified_thrust", "identified_electrical"}
    assert set(s["identified_electrical"]) == {"p0_W", "c1", "c2", "fit_rms_W"}
    assert set(s["identified"]) == {"c1", "c2", "fit_rms_W", "stall_speed_mps"}
    assert set(s["identified_thrust"]) == {"c1", "c2", "fit_rms_W"}
    assert s["identified"]["c1"] == paper.c1 and s["identified_thrust"]["c2"] == paper.thrust_c2
    assert all(isinstance(x, float) and math.isfinite(x) for part in s.values() for x in part.values())


def test_paper_uav_electrical_fit(paper):
    """Eq. (2) fitted to the trims' motor input power: the motor draws more than the propeller
    absorbs; the three-term fit misses the propeller's falling efficiency near the stall (-18 %
    at 1.15 V_s) but holds every trim above 1.5 V_s within 10 %; the turn costs more."""
    e = paper.electrical
    for f in (paper.level, paper.turns):
        assert np.all(f.electrical_power_W > f.shaft_power_W) and np.all(f.shaft_power_W > 0)
    v = np.concatenate([paper.level.airspeed_mps, paper.turns.airspeed_mps])
    n2 = np.concatenate([np.ones(len(paper.level)), 1 / np.cos(paper.turns.bank_rad) ** 2])
    measured = np.concatenate([paper.level.electrical_power_W, paper.turns.electrical_power_W])
    err = e.power_W(v, n2) / measured - 1
    assert np.all(np.abs(err) < 0.2) and np.all(np.abs(err[v > 1.5 * paper.stall_speed_mps]) < 0.1), err
    assert e.fit_rms_W < 0.15 * measured.mean()
    assert e.c1 > 0 and e.c2 > 0
    assert e.power_W(15.0, 2.0) > e.power_W(15.0)
    with pytest.raises(IdentificationError, match="airspeed_mps"):
        e.power_W(0.0)


# -- input and failure paths ------------------------------------------------------------------
def test_speeds_below_stall_are_refused_with_the_speeds_named():
    with pytest.raises(IdentificationError, match=r"does not trim at 3\.00"):
        identify("paper_uav", speeds_mps=[3.0, 12.0, 20.0])


@pytest.mark.parametrize("kwargs", [{"speed_count": 5}, {"bank_angles_deg": (30.0, 90.0)}, {"speeds_mps": [12.0]},
                                    {"altitude_agl_m": 0.0}])
def test_bad_arguments_are_refused(kwargs):
    with pytest.raises(IdentificationError):
        identify("paper_uav", **kwargs)


def test_missing_and_broken_models_are_errors_not_crashes(tmp_path):
    with pytest.raises(FlightModelError, match="no model file"):
        identify("no_such_aircraft", root=tmp_path)
    broken = tmp_path / "aircraft" / "broken"
    broken.mkdir(parents=True)
    (broken / "broken.xml").write_text('<?xml version="1.0"?>\n<fdm_config name="broken" version="2.0">\n'
                                       '<metrics><wingarea unit="M2">1</wingarea></metrics>\n</fdm_config>\n')
    with pytest.raises(FlightModelError):
        identify("broken", root=tmp_path)
