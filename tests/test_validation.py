"""flight_sim.validation: the analysis ``uavrelay validate`` reports, on synthetic logs and real flights.

Synthetic logs (exact kinematics written here) check the segment classification, the energy
bookkeeping identities of the module docstring (per-step model energies sum to
planner.energy.mission_energy_J / floored_energy_J; floored - model = credited) and the timing
error against a known lag. Real JSBSim flights (racetracks of about 40 s on paper_uav, under a
second each; the paper's Algorithm 1 plan in the slow test) check the breakdown against the
flight's own totals, the flown secrecy against the planned one, and the contract entry.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flight_sim.fly import FlightResult, fly
from racetracks import racetrack_trajectory
from flight_sim.flight_log import COLUMNS, FlightLog
from flight_sim.validation import (
    SEGMENTS,
    ValidationError,
    airframe_scenario,
    classify_segments,
    ee_ranking,
    energy_breakdown,
    flight_entry,
    flown_kinematics,
    flown_secrecy_bits,
    kendall_tau,
    matched_thrust_work_J,
    stall_check,
    supplied_energy_J,
    timing_error,
)
from planner.energy import PowerCoefficients, floored_energy_J, mission_energy_J
from planner.evaluate import evaluate
from planner.power_step import solve_power_step
from planner.scenario import load_scenario

DT = 0.05  # the log step of flight_sim.fly (20 Hz guidance)


def to_json_entry(*args, **kwargs) -> dict:
    """flight_entry's summary.json form (its keys and JSON values)."""
    from planner.records import to_json

    return to_json(flight_entry(*args, **kwargs))


# -- synthetic flights ------------------------------------------------------------------------
def _phases():
    """Straight 10 s at 15 m/s east, accelerate 5 s at +1 m/s^2, a 10 s left turn at 20 m/s on
    R = 100 m (a_n = 4 m/s^2), decelerate 5 s at -1 m/s^2: (name, start, end) and the state at t."""
    phases = [("straight", 0.0, 10.0), ("accelerating", 10.0, 15.0), ("turn", 15.0, 25.0), ("decelerating", 25.0, 30.0)]
    R, v_turn = 100.0, 20.0
    x_acc = 15.0 * 10.0
    x_turn = x_acc + 15.0 * 5.0 + 0.5 * 5.0**2

    def state(t: float) -> tuple[float, float, float, float]:
        """east, north, ve, vn."""
        if t < 10.0:
            return 15.0 * t, 0.0, 15.0, 0.0
        if t < 15.0:
            tau = t - 10.0
            return x_acc + 15.0 * tau + 0.5 * tau**2, 0.0, 15.0 + tau, 0.0
        if t < 25.0:
            phi = v_turn * (t - 15.0) / R
            return x_turn + R * math.sin(phi), R * (1 - math.cos(phi)), v_turn * math.cos(phi), v_turn * math.sin(phi)
        phi_end = v_turn * 10.0 / R
        e0, n0 = x_turn + R * math.sin(phi_end), R * (1 - math.cos(phi_end))
        tau = t - 25.0
        s = v_turn * tau - 0.5 * tau**2
        speed = v_turn - tau
        return e0 + s * math.cos(phi_end), n0 + s * math.sin(phi_end), speed * math.cos(phi_end), speed * math.sin(phi_end)

    return phases, state


def _log(t: np.ndarray, state, lag_s: float = 0.0, power_W: float = 100.0) -> FlightLog:
    cols = {c: np.zeros(len(t)) for c in COLUMNS}
    ref = np.array([state(x) for x in t])
    flown = np.array([state(max(x - lag_s, 0.0)) for x in t])
    cols.update(t_s=t, east_m=flown[:, 0], north_m=flown[:, 1], ve_mps=flown[:, 2], vn_mps=flown[:, 3],
                ref_east_m=ref[:, 0], ref_north_m=ref[:, 1],
                track_error_m=np.hypot(flown[:, 0] - ref[:, 0], flown[:, 1] - ref[:, 1]),
                thrust_power_W=np.full(len(t), power_W), drag_power_W=np.full(len(t), 0.8 * power_W),
                brake_power_W=np.full(len(t), 0.1 * power_W), shaft_power_W=np.full(len(t), 1.4 * power_W),
                electrical_power_W=np.full(len(t), 1.8 * power_W))
    return FlightLog(**cols)


def _result(log: FlightLog, mode: str = "tracking", laps: int = 1) -> FlightResult:
    """A FlightResult around a synthetic log; the meter's totals are the log's trapezoids."""
    from flight_sim.energy_meter import trapezoid_J
    from flight_sim.validation import MEASURED_KEYS

    measured = {k: trapezoid_J(log.t_s, getattr(log, col)) for k, col in MEASURED_KEYS.items()}
    measured["thrust_positive"] = trapezoid_J(log.t_s, np.maximum(log.thrust_power_W, 0.0))
    return FlightResult(
        aircraft="synthetic", plan="synthetic", mode=mode, status="ok", log=log, flight_seconds=float(log.t_s[-1]),
        sim_wall_seconds=1.0, track_error_rms_m=float(np.sqrt(np.mean(log.track_error_m**2))),
        track_error_max_m=float(log.track_error_m.max()), measured_energy_J=measured, model_energy_J=0.0,
        model_energy_floored_J=0.0, model_energy_identified_J=None, energy_error_pct=None,
        energy_error_floored_pct=None, energy_balance_residual_J=0.0, kinetic_change_J=0.0, potential_change_J=0.0,
        stall_speed_mps=8.0, gravity_mps2=9.81, laps=laps, wind_ned_mps=(0.0, 0.0, 0.0), turbulence_seed=None,
        sim_steps=0, guidance_rate_Hz=20.0,
    )


@pytest.fixture(scope="module")
def synthetic():
    phases, state = _phases()
    t = np.arange(0.0, 30.0 + 1e-9, DT)
    return phases, state, t, _result(_log(t, state))


def test_segments_of_a_synthetic_log_are_the_phases_it_was_built_from(synthetic):
    phases, _, t, res = synthetic
    dt, v, a = flown_kinematics(res.log)
    seg = classify_segments(v, a, dt)
    expected = np.empty(len(seg), dtype=int)
    for name, t0, t1 in phases:
        expected[(t[:-1] >= t0 - 1e-9) & (t[:-1] < t1 - 1e-9)] = SEGMENTS.index(name)
    wrong = np.flatnonzero(seg != expected)
    # Only within the smoothing window (0.5 s = 10 steps) of the three phase changes.
    boundaries = np.array([10.0, 15.0, 25.0])
    assert len(wrong) <= 3 * 10
    assert np.all(np.min(np.abs(t[wrong][:, None] - boundaries[None, :]), axis=1) <= 0.5)
    # Without smoothing the classification is exact except at the steps that span a change.
    raw = classify_segments(v, a, dt, smooth_s=0.0)
    assert np.count_nonzero(raw != expected) <= 3


def test_breakdown_of_a_synthetic_log_sums_and_matches_the_models(synthetic):
    phases, _, t, res = synthetic
    s = load_scenario("paper")
    b = energy_breakdown(res, s, identified=PowerCoefficients(2e-3, 1500.0))
    # Time shares follow the phases (10, 5, 10, 5 s of 30 s) within the smoothing window.
    for name, t0, t1 in phases:
        assert b.segment(name).time_share == pytest.approx((t1 - t0) / 30.0, abs=0.02)
    # Segments add up to the total, every quantity.
    for key in b.total.measured_J:
        assert sum(x.measured_J[key] for x in b.segments) == pytest.approx(b.total.measured_J[key], rel=1e-12)
    for attr in ("model_J", "floored_J", "identified_J", "credited_J", "time_s"):
        assert sum(getattr(x, attr) for x in b.segments) == pytest.approx(getattr(b.total, attr), rel=1e-12)
    assert sum(x.steps for x in b.segments) == len(t) - 1
    # Measured: constant 100 W thrust for 30 s.
    assert b.total.measured_J["thrust_power"] == pytest.approx(3000.0, rel=1e-12)
    assert b.log_vs_meter_pct == pytest.approx(0.0, abs=1e-9)
    # The per-step model is the planner's energy on the same kinematics (module docstring).
    dt, v, a = flown_kinematics(res.log)
    vel = np.column_stack([res.log.ve_mps, res.log.vn_mps])
    args = (s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2, s.mass_kg)
    assert b.total.model_J == pytest.approx(mission_energy_J(v, a, dt, *args, v_end_mps=vel[-1]), rel=1e-10)
    assert b.total.floored_J == pytest.approx(floored_energy_J(v, a, dt, *args), rel=1e-10)
    assert b.total.credited_J == pytest.approx(b.total.floored_J - b.total.model_J, rel=1e-10)
    # Decelerating at 1 m/s^2 near 17 m/s needs -170 W of kinetic power against about 135 W of
    # drag power (paper c1, c2, m = 10 kg): only there does the model credit recovered energy
    # (and in the few decelerating steps the smoothing window hands to the turn before them).
    dec = b.segment("decelerating").credited_J
    assert dec > 0.5 * 5.0 * 20.0
    assert b.segment("straight").credited_J == 0.0 and b.segment("accelerating").credited_J == 0.0
    assert b.segment("turn").credited_J < 0.1 * dec
    # 100 W is less than the model asks for: a negative gap has no shares.
    assert b.gap_J == pytest.approx(3000.0 - b.total.model_J) and b.gap_J < 0
    assert b.credited_share is None and b.brake_share is None
    more = energy_breakdown(_result(_log(t, synthetic[1], power_W=300.0)), s)
    assert more.gap_J == pytest.approx(9000.0 - b.total.model_J) and more.gap_J > 0
    assert more.credited_share == pytest.approx(b.credited_J / more.gap_J)
    assert more.brake_share == pytest.approx(900.0 / more.gap_J)
    assert more.residual_J == pytest.approx(9000.0 - b.total.floored_J)


def test_timing_error_recovers_a_known_lag(synthetic):
    _, state, t, _ = synthetic
    late = _result(_log(t, state, lag_s=2.0))
    te = timing_error(late)
    # On the straight at constant speed the along-track gap is exactly v * 2 s.
    straight = (t >= 2.5) & (t < 9.5)
    assert np.allclose(te.lag_s[straight], 2.0, atol=1e-6)
    # In the turn (R = 100 m, 20 m/s) the gap is the chord's along-track part, R sin(v 2 s / R) / v.
    turn = (t >= 17.5) & (t < 24.5)
    assert np.allclose(te.lag_s[turn], 100.0 * math.sin(0.4) / 20.0, rtol=1e-3)
    assert 1.8 < te.lag_mean_s < 2.0 and 1.8 < te.lag_rms_s < 2.0
    on_time = timing_error(_result(_log(t, state)))
    assert on_time.lag_max_abs_s < 1e-6
    assert timing_error(_result(_log(t, state), mode="mission")) is None


def test_kendall_tau():
    assert kendall_tau(["a", "b", "c"], ["a", "b", "c"]) == 1.0
    assert kendall_tau(["a", "b", "c"], ["c", "b", "a"]) == -1.0
    assert kendall_tau(["a", "b", "c"], ["b", "a", "c"]) == pytest.approx(1 / 3)
    assert kendall_tau(["a"], ["a"]) is None
    with pytest.raises(ValidationError):
        kendall_tau(["a", "b"], ["a", "c"])


# -- stall check ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def racetrack(scenario):
    """A racetrack where the worst-case secrecy peaks (just south of the user), with P1's powers;
    300 m straights, so that it cruises at 20 m/s between speeding up from and slowing to 14 m/s."""
    traj = racetrack_trajectory(scenario, straight_m=300.0, centre_m=(0.0, -70.0), algorithm="racetrack_near")
    sol = solve_power_step(traj.scenario, traj.q_m)
    return traj.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)


def test_stall_check_finds_the_slow_turns_of_a_racetrack(racetrack):
    speed = np.hypot(*racetrack.v_mps.T)
    assert speed.min() == pytest.approx(14.0, abs=0.05)   # turns at slow_mps = 14
    # 1 g limit 1.3 x 12 = 15.6 m/s: the turns and the slow ends of the straights.
    chk = stall_check(racetrack, 12.0)
    assert chk.limit_mps == pytest.approx(15.6)
    assert set(chk.slots_below) == set(np.flatnonzero(speed < 15.6).tolist())
    assert 0.3 < chk.fraction_below < 0.9
    assert chk.time_below_s == pytest.approx(len(chk.slots_below) * racetrack.dt_s)
    assert chk.min_speed_mps == pytest.approx(speed.min()) and chk.min_speed_slot == int(np.argmin(speed))
    assert not chk.ok
    # Limit 13.8 m/s: no slot is below it in 1 g, but a 14 m/s turn on R = 40 m pulls
    # n = sqrt(1 + (4.9/9.81)^2) = 1.118, raising the limit by sqrt(n) = 1.057 to 14.6 m/s.
    chk = stall_check(racetrack, 13.8 / 1.3)
    assert chk.slots_below == ()
    turning = np.flatnonzero(np.hypot(*racetrack.a_mps2.T) > 4.0)
    assert set(turning.tolist()) <= set(chk.slots_below_turning)
    assert not chk.ok
    assert stall_check(racetrack, 10.0).ok
    # The other edge: the straights reach 20 m/s.
    fast = stall_check(racetrack, 10.0, max_speed_mps=19.0)
    assert set(fast.slots_above) == set(np.flatnonzero(speed > 19.0).tolist()) and fast.slots_above
    assert fast.max_speed_mps == pytest.approx(speed.max()) and not fast.ok
    with pytest.raises(ValidationError):
        stall_check(racetrack, 0.0)
    with pytest.raises(ValidationError):
        stall_check(racetrack, 10.0, margin=0.9)


# -- airframe scenario ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def identified(paper_uav_identification, aerosonde_identification):
    return {"paper_uav": paper_uav_identification, "aerosonde": aerosonde_identification}


def test_airframe_scenario_carries_the_identified_airframe(scenario, identified):
    for name, ident in identified.items():
        s = airframe_scenario(scenario, ident)
        assert s.name == f"paper-{name}"
        assert (s.c1_kg_per_m, s.c2_kg_m3_per_s4) == (ident.c1, ident.c2)
        assert s.v_min_mps == pytest.approx(1.3 * ident.stall_speed_mps)
        assert s.v_max_mps == pytest.approx(min(scenario.v_max_mps, ident.level.airspeed_mps.max()))
        assert s.v_max_mps < scenario.v_max_mps  # neither airframe trims anywhere near 100 m/s
        assert s.mass_kg == pytest.approx(ident.mass_kg) and s.g_mps2 == pytest.approx(ident.gravity_mps2)
        # Everything else is the scenario's.
        assert (s.user_m, s.bs_m, s.adversaries, s.slots, s.horizon_s) == (
            scenario.user_m, scenario.bs_m, scenario.adversaries, scenario.slots, scenario.horizon_s)
        assert s.with_changes() == s  # validates
    # The realistic airframe stalls at twice the speed of the paper's.
    assert identified["aerosonde"].stall_speed_mps > 1.5 * identified["paper_uav"].stall_speed_mps
    assert airframe_scenario(scenario, identified["aerosonde"], never_exceed_mps=25.0).v_max_mps == 25.0
    with pytest.raises(ValidationError, match="v_min"):
        airframe_scenario(scenario, identified["aerosonde"], margin=3.0)


# -- real flights -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def far_racetrack(scenario):
    """The same racetrack far from the user (and nearer an adversary's disk): much less secrecy."""
    traj = racetrack_trajectory(scenario, straight_m=300.0, centre_m=(-250.0, 250.0), algorithm="racetrack_far")
    sol = solve_power_step(traj.scenario, traj.q_m)
    return traj.replace(p_b_W=sol.p_b_W, p_u_W=sol.p_u_W, zeta=sol.zeta)


@pytest.fixture(scope="module")
def flights(racetrack, far_racetrack, identified):
    c = identified["paper_uav"]
    return {p.algorithm: fly(p, "paper_uav", "tracking", identified=c.coefficients) for p in (racetrack, far_racetrack)}


def test_breakdown_of_a_real_flight_matches_its_meter(flights, racetrack, identified):
    res = flights["racetrack_near"]
    assert res.ok
    b = energy_breakdown(res, racetrack.scenario, identified=identified["paper_uav"].coefficients)
    # A racetrack has all four kinds of flight.
    for name in SEGMENTS:
        assert b.segment(name).time_s > 1.0, name
    # Segments sum to the total; the log's 20 Hz trapezoid is within 1 % of JSBSim's 120 Hz meter.
    for key in b.total.measured_J:
        assert sum(x.measured_J[key] for x in b.segments) == pytest.approx(b.total.measured_J[key], rel=1e-9)
        assert b.total.measured_J[key] == pytest.approx(res.measured_energy_J[key], rel=0.01, abs=5.0)
    # The same predictions as the flight's own (both on the flown velocities at the log rate).
    assert b.total.model_J == pytest.approx(res.model_energy_J, rel=1e-9)
    assert b.total.floored_J == pytest.approx(res.model_energy_floored_J, rel=1e-9)
    assert b.total.identified_J == pytest.approx(res.model_energy_identified_J, rel=1e-9)
    # Braking at 1 m/s^2 before each turn: brake energy and model credit live in the decelerations.
    dec = b.segment("decelerating")
    assert dec.measured_J["brake"] > 0.5 * b.brake_J
    assert dec.credited_J > 0.5 * b.credited_J
    # The flight kept to its schedule.
    te = timing_error(res)
    assert te.lag_rms_s < 0.5


def test_flown_secrecy_and_ranking_of_two_plans(flights, racetrack, far_racetrack):
    plans = {"racetrack_near": racetrack, "racetrack_far": far_racetrack}
    for name, plan in plans.items():
        # Tracking within a few metres: the flown secrecy is the planned one within 3 %.
        assert flown_secrecy_bits(plan, flights[name]) == pytest.approx(evaluate(plan).secrecy_bits, rel=0.03)
    r = ee_ranking(plans, flights)
    assert r.model_order == ("racetrack_near", "racetrack_far")
    assert r.flown_order == r.model_order and r.agree and r.kendall_tau == 1.0
    near = r.plans[0]
    # flown EE divides by what the propulsion supplied: the positive thrust work
    assert near.measured_energy_J == supplied_energy_J(flights["racetrack_near"])
    assert near.flown_ee_bit_per_J == pytest.approx(near.flown_secrecy_bits / flights["racetrack_near"].measured_energy_J["thrust_positive"])
    assert near.planned_secrecy_flown_ee_bit_per_J == pytest.approx(near.planned_secrecy_bits / near.measured_energy_J)
    from planner.records import to_json

    assert set(json.loads(json.dumps(to_json(r)))["plans"]) == {p.plan for p in r.plans}
    with pytest.raises(ValidationError, match="no flight"):
        ee_ranking({**plans, "other": racetrack}, flights)


_CONTRACT_FLIGHT_KEYS = {
    "aircraft": str, "plan": str, "mode": str, "status": str, "flight_seconds": float, "sim_wall_seconds": float,
    "track_error_rms_m": float, "track_error_max_m": float, "model_energy_J": float, "model_energy_floored_J": float,
    "model_energy_identified_J": float, "measured_energy_J": dict, "energy_error_pct": float,
    "energy_error_floored_pct": float, "identified": dict, "identified_thrust": dict,
}


def test_flight_entry_has_every_contract_key(flights, racetrack, identified):
    res = flights["racetrack_near"]
    ident = identified["paper_uav"]
    b = energy_breakdown(res, racetrack.scenario, identified=ident.coefficients)
    entry = to_json_entry(res, "racetrack_near", "paper_uav", "tracking", identification=ident, breakdown=b,
                         stall=stall_check(racetrack, ident.stall_speed_mps))
    for key, kind in _CONTRACT_FLIGHT_KEYS.items():
        assert isinstance(entry[key], kind), (key, type(entry[key]))
    assert set(entry["measured_energy_J"]) == {"thrust_power", "drag_power", "shaft", "electrical", "brake", "thrust_positive"}
    assert all(isinstance(x, float) for x in entry["measured_energy_J"].values())
    assert entry["identified"] == pytest.approx({"c1": ident.c1, "c2": ident.c2, "fit_rms_W": ident.fit_rms_W,
                                                 "stall_speed_mps": ident.stall_speed_mps})
    assert set(entry["identified_thrust"]) == {"c1", "c2", "fit_rms_W"}
    assert entry["name"] == "racetrack_near-paper_uav-tracking"
    assert entry["wind_ned_mps"] == [0.0, 0.0, 0.0] and entry["turbulence_seed"] is None
    assert isinstance(entry["timing_error_s"], float) and entry["timing_error_s"] < 0.5
    assert entry["breakdown"]["segments"].keys() == set(SEGMENTS)
    assert "stall_check" in entry
    json.dumps(entry, allow_nan=False)
    # Without an identification the identified values are null, and the identified prediction
    # is computed here when the flight lacks it (the paper's c1, c2 on paper_uav: same numbers).
    bare = to_json_entry(res, "racetrack_near", "paper_uav", "tracking")
    assert set(_CONTRACT_FLIGHT_KEYS) <= set(bare)
    assert bare["identified"]["c1"] is None and bare["identified"]["stall_speed_mps"] == pytest.approx(res.stall_speed_mps)
    json.dumps(bare, allow_nan=False)


def test_own_model_error_compares_with_the_thrust_work_that_matches_the_model(flights, racetrack):
    """``own_model_error_pct`` compares a model of recovery efficiency eta with W+ + eta W-
    (W+ the positive thrust work, W- the negative: the windmilling propeller's braking on this
    racetrack's 1 m/s^2 decelerations). eta = 1 is the net thrust work, and the paper-model
    plan's own error is then its energy_error_pct; eta = 0 compares with the positive thrust work,
    which such a model predicts (it never books braking as work)."""
    res = flights["racetrack_near"]
    m = res.measured_energy_J
    net, positive = m["thrust_power"], m["thrust_positive"]
    assert positive > net
    assert matched_thrust_work_J(m, 1.0) == net and matched_thrust_work_J(m, 0.0) == positive
    assert matched_thrust_work_J(m, 0.25) == pytest.approx(positive + 0.25 * (net - positive), rel=1e-12)
    paper = to_json_entry(res, "racetrack_near", "paper_uav", "tracking", scenario=racetrack.scenario)
    assert paper["own_model_eta"] == 1.0 and paper["own_model_measured_J"] == net
    assert paper["own_model_energy_J"] == pytest.approx(res.model_energy_J, rel=1e-9)
    assert paper["own_model_error_pct"] == pytest.approx(res.energy_error_pct, rel=1e-9)
    no_recovery = racetrack.scenario.with_changes(recovery_efficiency=0.0)
    own = to_json_entry(res, "racetrack_near", "paper_uav", "tracking", scenario=no_recovery)
    assert own["own_model_eta"] == 0.0 and own["own_model_measured_J"] == positive
    assert own["own_model_error_pct"] == pytest.approx(100.0 * (own["own_model_energy_J"] / positive - 1.0), rel=1e-12)
    assert supplied_energy_J(res) == positive


def test_a_failed_flight_still_gets_an_entry_and_is_not_ranked(flights, racetrack, far_racetrack, tmp_path):
    broken = fly(racetrack, "no_such_airframe", "tracking", root=tmp_path)
    assert broken.status.startswith("failed")
    entry = to_json_entry(broken, "racetrack_near", "no_such_airframe", "tracking")
    assert set(_CONTRACT_FLIGHT_KEYS) <= set(entry) and entry["status"] == broken.status
    assert entry["timing_error_s"] is None
    json.dumps(entry, allow_nan=False)
    with pytest.raises(ValidationError, match="rows"):
        energy_breakdown(broken, racetrack.scenario)
    r = ee_ranking({"racetrack_near": racetrack, "racetrack_far": far_racetrack},
                   {"racetrack_near": broken, "racetrack_far": flights["racetrack_far"]})
    assert r.model_order == r.flown_order == ("racetrack_far",) and r.kendall_tau is None
    assert r.plans[0].flown_ee_bit_per_J is None and r.plans[0].status == broken.status


# -- the paper's plan --------------------------------------------------------------------------
@pytest.mark.slow
def test_the_paper_plan_breakdown_and_stall_check(scenario, identified):
    """Algorithm 1's plan on paper_uav (tracking): most of the model's miss is braking it assumed
    free (the prototype: credited about 85 % of the gap, brake energy about the whole gap); the
    Aerosonde cannot fly more than half of its slots above 1.3 x its stall speed."""
    from planner.algorithms import algorithm1

    plan = algorithm1(scenario)
    res = fly(plan, "paper_uav", "tracking")
    assert res.ok
    b = energy_breakdown(res, scenario, identified=identified["paper_uav"].coefficients)
    assert b.gap_J > 0.2 * b.total.measured_J["thrust_power"]
    assert 0.5 < b.credited_share < 1.0
    assert b.brake_share > 0.5
    assert abs(b.residual_J) < 0.5 * b.gap_J
    assert stall_check(plan, identified["paper_uav"].stall_speed_mps).ok
    aero = stall_check(plan, identified["aerosonde"].stall_speed_mps)
    assert aero.fraction_below > 0.4 and aero.min_speed_mps < aero.limit_mps
