"""The Aerosonde airframe (aircraft/aerosonde) against its published data.

Source of every expected number: Beard & McLain, "Small Unmanned Aircraft: Theory and Practice"
(2012), Appendix E, Table E.2 (Aerosonde): m = 13.5 kg, S = 0.55 m^2, b = 2.8956 m,
C_D_p = 0.0437, e = 0.9, C_L_0 = 0.28, C_L_alpha = 3.45 /rad, lift blending M = 50,
alpha_0 = 0.4712 rad (eqs. 4.9-4.11); the propeller fit of the McLain addendum
(C_T(J) = 0.09357 - 0.06044 J - 0.1079 J^2, zero thrust at J = 0.692).
The expected c1, c2 are computed here from those published numbers, not read from the model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight_sim.identify import Identification
from flight_sim.jsbsim_boundary import FT_TO_M, LBF_TO_N, PSF_TO_PA, JSBSimModel, run_in_worker
from planner.scenario import Home

# Beard & McLain (2012) Table E.2
MASS_KG = 13.5
S_M2 = 0.55
SPAN_M = 2.8956
CD_P = 0.0437
OSWALD_E = 0.9
CL_0, CL_ALPHA, M_BLEND, ALPHA_0 = 0.28, 3.45, 50.0, 0.4712
J_ZERO_THRUST = 0.692  # root of the addendum's C_T(J)
CRUISE_MPS = 25.0      # Beard & McLain trim the Aerosonde at V_a = 25 m/s (chapter 5)


def _bm_cl(alpha: np.ndarray) -> np.ndarray:
    """Beard & McLain eq. 4.9-4.10: the blended lift coefficient."""
    a = np.asarray(alpha, dtype=float)
    e1, e2 = np.exp(-M_BLEND * (a - ALPHA_0)), np.exp(M_BLEND * (a + ALPHA_0))
    sigma = (1 + e1 + e2) / ((1 + e1) * (1 + e2))
    return (1 - sigma) * (CL_0 + CL_ALPHA * a) + sigma * 2 * np.sign(a) * np.sin(a) ** 2 * np.cos(a)


@pytest.fixture(scope="module")
def ident(aerosonde_identification) -> Identification:
    return aerosonde_identification  # conftest: identified once per test run


# -- worker functions (module level: they run in a JSBSim worker process) ------------------------
def _trimmed_model(airspeed_mps: float) -> JSBSimModel:
    home = Home()
    m = JSBSimModel("aerosonde")
    m.set_initial_conditions(home.lat_deg, home.lon_deg, home.alt_m + 100.0, airspeed_mps, 0.0, terrain_alt_m=home.alt_m)
    m.run_ic()
    m.start_engines()
    m.trim(1)
    return m


def _cruise_state(airspeed_mps: float) -> dict[str, float]:
    m = _trimmed_model(airspeed_mps)
    p = m.airframe_params()
    return {
        "airspeed_mps": m.get("velocities/vt-fps") * FT_TO_M,
        "throttle": m.get("fcs/throttle-cmd-norm"),
        "alpha_rad": m.get("aero/alpha-rad"),
        "elevator_rad": m.get("fcs/elevator-pos-rad"),
        "aileron_rad": m.get("fcs/left-aileron-pos-rad"),
        "rudder_rad": m.get("fcs/rudder-pos-rad"),
        "advance_ratio": m.get("propulsion/engine[0]/advance-ratio"),
        "thrust_N": m.get("propulsion/engine[0]/thrust-lbs") * LBF_TO_N,
        "drag_N": m.get("forces/fwx-aero-lbs") * LBF_TO_N,
        "mass_kg": p.mass_kg, "wing_area_m2": p.wing_area_m2, "span_m": p.span_m, "elevator_max_rad": m.get("uav/elevator-max-rad"),
        "contacts": m.get("gear/num-units"),
    }


def _open_loop(airspeed_mps: float, seconds: float, throttle: float | None, brake: float) -> dict[str, float]:
    """Trim, then hold the trimmed controls (optionally a new throttle and brake) for ``seconds``."""
    m = _trimmed_model(airspeed_mps)
    h0 = m.get("position/h-sl-ft") * FT_TO_M
    if throttle is not None:
        m.set("fcs/throttle-cmd-norm", throttle)
    m.set("fcs/speedbrake-cmd-norm", brake)
    g = m.effective_gravity_mps2()
    e0 = 0.5 * (m.get("velocities/vt-fps") * FT_TO_M) ** 2
    v, h = [], []
    for _ in range(int(round(seconds / m.dt_s))):
        m.fdm.run()
        v.append(m.get("velocities/vt-fps") * FT_TO_M)
        h.append(m.get("position/h-sl-ft") * FT_TO_M - h0)
    return {
        "v_min": min(v), "v_max": max(v), "v_end": v[-1], "dh_max": max(abs(x) for x in h),
        "finite": all(math.isfinite(x) for x in v + h),
        # mechanical energy per unit mass lost per second [W/kg], over the flight speed: the
        # deceleration that would shed that energy in level flight [m/s^2]
        "equivalent_decel_mps2": (e0 - 0.5 * v[-1] ** 2 - g * h[-1]) / seconds / (0.5 * (v[0] + v[-1])),
        "thrust_N": m.get("propulsion/engine[0]/thrust-lbs") * LBF_TO_N,
        "advance_ratio": m.get("propulsion/engine[0]/advance-ratio"),
        "brake_N": m.get("aero/force/D_brake") * LBF_TO_N,
        "qbar_S_N": m.get("aero/qbar-psf") * PSF_TO_PA * S_M2,
        "brake_pos": m.get("fcs/speedbrake-pos-norm"),
    }


# -- identification against the published coefficients ---------------------------------------------
def test_jsbsim_density_is_the_1976_standard_atmosphere_at_588_m(ident):
    t = 288.15 - 0.0065 * 588.0
    rho = 101325.0 * (t / 288.15) ** 5.255877 / (287.05287 * t)
    assert ident.altitude_msl_m == pytest.approx(588.0)
    assert ident.density_kg_m3 == pytest.approx(rho, rel=1e-3)


def test_identified_c1_c2_match_the_published_polar(ident):
    rho, w = ident.density_kg_m3, MASS_KG * ident.gravity_mps2
    k = 1.0 / (math.pi * OSWALD_E * SPAN_M**2 / S_M2)
    c1_expected = rho * S_M2 * CD_P / 2.0       # 0.01391 kg/m
    c2_expected = 2.0 * k * w**2 / (rho * S_M2)  # 1278 kg m^3/s^4
    # The model's drag is exactly CD_p + K CL^2 in the total lift coefficient (aerosonde.xml,
    # deviation 1), so the drag-power fit with the measured lift load factor recovers it; 1 %
    # still catches any coefficient mistyped by more than that.
    assert ident.c1 == pytest.approx(c1_expected, rel=0.01)
    assert ident.c2 == pytest.approx(c2_expected, rel=0.01)
    # Thrust power sees the thrust's share of lift (T sin(alpha) up to 2 % of W at the slowest
    # sweep point, so induced drag up to 4 % lower): within 5 %, c2 below the polar's.
    assert ident.thrust_c1 == pytest.approx(c1_expected, rel=0.05)
    assert ident.thrust_c2 == pytest.approx(c2_expected, rel=0.05)
    assert ident.thrust_c2 < c2_expected
    # physically sensible and very unlike the paper's airframe (c1 = 9.26e-4, c2 = 2250)
    assert ident.c1 > 10 * 9.26e-4 and ident.c2 < 2250.0


def test_stall_speed_is_the_published_lift_models_and_in_the_published_range(ident):
    alpha = np.linspace(0.0, 0.6, 60001)
    cl_max = float(np.max(_bm_cl(alpha)))  # 1.632 at alpha = 0.412 rad
    v_s = math.sqrt(2 * MASS_KG * ident.gravity_mps2 / (ident.density_kg_m3 * S_M2 * cl_max))
    assert ident.stall_speed_mps == pytest.approx(v_s, rel=5e-3)
    # Published range: below the Aerosonde's lowest published operating speed, 18 m/s (cruise
    # 18-32 m/s, Holland et al., BAMS 82(5), 2001), and above the 14.1 m/s a CLmax of 2.1 (an
    # upper bound for a wing without flaps) would give.
    assert 14.1 < ident.stall_speed_mps < 18.0
    # JSBSim's trim loses the aircraft close to that speed
    assert 0.9 * v_s < ident.min_trim_speed_mps < 1.1 * v_s


def test_level_sweep_and_turn_check(ident):
    v = ident.level.airspeed_mps
    assert len(v) >= 8 and np.all(np.diff(v) > 0)
    assert v[0] == pytest.approx(1.15 * ident.stall_speed_mps, rel=1e-3)
    assert 28.0 < v[-1] < 36.0  # top of the published cruise range (32 m/s), full throttle
    tc = ident.turn_check
    np.testing.assert_allclose(tc.factor_measured, tc.factor_predicted, rtol=0.04)
    np.testing.assert_allclose(tc.factor_measured, tc.load_factor_sq, rtol=1e-3)


# -- the airframe itself ---------------------------------------------------------------------------
def test_aerosonde_trims_in_level_flight_at_cruise():
    s = run_in_worker(_cruise_state, CRUISE_MPS, timeout_s=120)
    assert s["mass_kg"] == pytest.approx(MASS_KG, rel=1e-6)
    assert s["wing_area_m2"] == pytest.approx(S_M2, rel=1e-6)
    assert s["span_m"] == pytest.approx(SPAN_M, rel=1e-6)
    assert s["contacts"] == 4  # nose, tail, two wing tips
    assert s["airspeed_mps"] == pytest.approx(CRUISE_MPS, rel=1e-3)
    assert 0.4 < s["throttle"] < 0.95
    # C_L = W / (qbar S) = 0.665 needs alpha of about 0.10 rad with the published C_L(alpha)
    assert 0.07 < s["alpha_rad"] < 0.13
    assert abs(s["elevator_rad"]) < 0.6 * s["elevator_max_rad"]
    assert abs(s["aileron_rad"]) < 0.05 and abs(s["rudder_rad"]) < 0.05
    assert 0.3 < s["advance_ratio"] < J_ZERO_THRUST  # positive thrust
    assert s["thrust_N"] == pytest.approx(s["drag_N"] / math.cos(s["alpha_rad"]), rel=1e-3)


@pytest.mark.parametrize("airspeed_mps", [19.0, 30.0])
def test_trimmed_aerosonde_holds_its_state_open_loop(airspeed_mps):
    """Integration stability at both ends of the envelope: 10 s with the trimmed controls held."""
    r = run_in_worker(_open_loop, airspeed_mps, 10.0, None, 0.0, timeout_s=120)
    assert r["finite"]
    assert r["dh_max"] < 5.0
    assert airspeed_mps - 1.0 < r["v_min"] and r["v_max"] < airspeed_mps + 1.0


def test_closed_throttle_windmills_and_speed_brake_adds_its_drag():
    r = run_in_worker(_open_loop, 30.0, 3.0, 0.0, 1.0, timeout_s=120)
    assert r["finite"]
    assert r["advance_ratio"] > J_ZERO_THRUST and r["thrust_N"] < 0.0  # the propeller brakes
    assert r["brake_pos"] == pytest.approx(1.0)
    assert r["brake_N"] == pytest.approx(0.30 * r["qbar_S_N"], rel=1e-3)  # Delta C_D = 0.30
    # held pitch trim lets it dive, so judge by energy: brake drag 0.30 qbar S at about 28 m/s
    # alone is 75 N, 5.5 m/s^2 for 13.5 kg; the clean airframe with the propeller windmilling
    # sheds about 1.3 m/s^2 (airframe drag 14 N plus the propeller's negative thrust)
    assert r["equivalent_decel_mps2"] > 4.0
    clean = run_in_worker(_open_loop, 30.0, 3.0, 0.0, 0.0, timeout_s=120)
    assert clean["thrust_N"] < 0.0
    assert 0.5 < clean["equivalent_decel_mps2"] < 0.35 * r["equivalent_decel_mps2"]


def test_the_shared_autopilot_flies_the_aerosonde(ident):
    """Same systems, same control properties: a racetrack at Aerosonde speeds (22 to 28 m/s,
    turns of 120 m radius: 22 deg of bank) flown in tracking mode by flight_sim.fly."""
    from flight_sim.fly import fly
    from racetracks import racetrack_trajectory
    from planner.scenario import load_scenario

    plan = racetrack_trajectory(load_scenario("paper"), straight_m=300.0, radius_m=120.0,
                                fast_mps=28.0, slow_mps=22.0, accel_mps2=1.0)
    r = fly(plan, aircraft="aerosonde", mode="tracking", identified=ident.coefficients)
    assert r.ok, r.status
    s = r.summary_dict()
    assert s["track_error_rms_m"] < 5.0
    # the identified model predicts the measured thrust-power energy far better than the
    # paper's c1, c2 do (an airframe with 15 times the paper's c1)
    measured = s["measured_energy_J"]["thrust_power"]
    assert abs(s["model_energy_identified_J"] / measured - 1.0) < 0.25
    assert abs(s["model_energy_J"] / measured - 1.0) > 0.4


def test_a_turn_too_tight_for_the_aerosonde_is_flown_degraded_not_stalled():
    """Envelope protection: a racetrack with 25 m turns at 19 m/s (a 56 deg bank, n = 1.8, where
    the stall-aware bank limit allows about 30 deg at that speed) cannot be followed by an
    airframe that stalls at 16 m/s. Before the alpha limiter had priority over the pitch loop
    (aircraft/systems/uav_autopilot.xml) this flight departed in an accelerated stall (alpha
    33 deg at 18 m/s, like the paper's non_robust plan at alpha 42 deg, 21.5 m/s); now it flies
    wide turns at a safe angle of attack, so far from the plan that it is reported as not
    tracked (measured: 321 m RMS from the schedule). Bounds: alpha below the stall angle (23.6
    deg, the peak of the published lift model) and a bounded height loss (measured: alpha 19.3
    deg, at most 17 m below the commanded 100 m)."""
    from flight_sim.fly import fly
    from racetracks import racetrack_trajectory
    from planner.scenario import load_scenario

    plan = racetrack_trajectory(load_scenario("paper"), straight_m=150.0, radius_m=25.0,
                                fast_mps=22.0, slow_mps=19.0, accel_mps2=1.5)
    r = fly(plan, aircraft="aerosonde", mode="tracking", laps=2)
    assert r.finished and r.status.startswith("not tracked"), r.status
    assert float(np.degrees(r.log.alpha_rad).max()) < 23.6
    assert float(r.log.up_m.min()) > 70.0
    # the same plan without the envelope protection (plain loops, no alpha limiter) stalls
    plain = fly(plan, aircraft="aerosonde", mode="tracking", laps=2, stall_protection=False)
    assert plain.status.startswith("failed: stall") or plain.status.startswith("failed: spin"), plain.status
