"""The planner's energy models (planner.energy.EnergyModel) and the flight-aware P2 bound.

MODEL.md "Planning without free braking": ``E_eta = sum_nj (1 - eta) max(E_nj, 0) + eta E_nj``
over k sub-slots per slot; ``eta = 1`` is the paper's model (free braking), ``eta = 0`` none.
Reference values are worked by hand below; the bound's properties (tight at the iterate, above
the exact energy elsewhere) are checked on random points with hypothesis, through P2's own
expressions (TrajectoryStepProblem.energy_bound_J). "Steady wind": speeds, drag power and the
kinetic term are air-relative.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from planner.algorithms import algorithm1
from planner.energy import EnergyModel, floored_energy_J, mission_energy_J, substep_energies_J
from planner.evaluate import evaluate
from planner.scenario import AirframeLimits, ScenarioError, airframe_scenario, load_scenario
from planner.trajectory import Trajectory
from planner.trajectory_step import TrajectoryStepProblem

C1, C2, M, G = 9.26e-4, 2250.0, 10.0, 9.81
REFERENCE = Path(__file__).parent / "data" / "algorithm1_paper_small_reference.json"


def small_paper(**changes):
    """The paper preset at N = 50 slots over 60 s (dt = 1.2 s): a plan in about a second."""
    return load_scenario("paper").with_changes(name="paper-small", slots=50, horizon_s=60.0, **changes)


def test_paper_model_is_the_mission_energy():
    rng = np.random.default_rng(1)
    v = rng.uniform(5, 30, (20, 2))
    a = rng.uniform(-3, 3, (20, 2))
    model = EnergyModel(C1, C2, M, G, eta=1.0)
    assert model.energy_J(v, a, 0.6) == mission_energy_J(v, a, 0.6, C1, C2, G, M)  # bit for bit


def test_one_braking_slot_by_hand():
    # One slot at 20 m/s straight east, braking at 4 m/s^2 for dt = 1 s: the speed runs 20 -> 16.
    v, a = np.array([[20.0, 0.0]]), np.array([[-4.0, 0.0]])
    drag_W = C1 * 20.0**3 + C2 / 20.0                      # along-track a: no induced rise; 119.9 W
    # four quarter-second sub-slots: speeds 20, 19, 18, 17, 16; kinetic increments m (b^2 - a^2) / 2
    kinetic = [0.5 * M * (b**2 - a_**2) for a_, b in ((20, 19), (19, 18), (18, 17), (17, 16))]
    sub = [0.25 * drag_W + k for k in kinetic]             # each about -165 J: every quarter brakes
    e = substep_energies_J(v, a, 1.0, C1, C2, G, M, substeps=4)
    assert e[0] == pytest.approx(sub, rel=1e-12)
    assert EnergyModel(C1, C2, M, G, eta=0.0).energy_J(v, a, 1.0) == 0.0   # nothing to pay, nothing back
    paper = drag_W - 0.5 * M * (20.0**2 - 16.0**2)         # -600 J: the paper books it as recovered
    assert EnergyModel(C1, C2, M, G, eta=1.0).energy_J(v, a, 1.0) == pytest.approx(paper, rel=1e-12)
    assert EnergyModel(C1, C2, M, G, eta=0.25).energy_J(v, a, 1.0) == pytest.approx(0.25 * paper, rel=1e-12)


def test_floor_per_sub_slot_catches_a_slot_that_brakes_then_thrusts():
    # A 2 s slot at 20 m/s that brakes while it turns (a = (-2, 4.58) m/s^2): the kinetic power
    # m a.v(t) = 10 (-40 + 25 t) W runs from -400 W to +100 W, against about 148 W of drag, so
    # the slot's required energy is negative (floored per slot: 0) while its last two half-second
    # sub-slots need energy that no recovery pays for.
    v, a = np.array([[20.0, 0.0]]), np.array([[-2.0, np.sqrt(21.0)]])
    drag_W = C1 * 20.0**3 + C2 / 20.0 * (1 + 21.0 / G**2)  # normal part |a_n|^2 = 25 - 2^2
    speed2 = [400.0 - 80.0 * t + 25.0 * t**2 for t in (0.0, 0.5, 1.0, 1.5, 2.0)]  # |v + a t|^2
    sub = [0.5 * drag_W + 0.5 * M * (b - a_) for a_, b in zip(speed2, speed2[1:])]
    assert sum(sub) < 0 < sub[2] and sub[3] > 0
    assert floored_energy_J(v, a, 2.0, C1, C2, G, M) == 0.0
    per_sub = EnergyModel(C1, C2, M, G, eta=0.0, substeps=4).energy_J(v, a, 2.0)
    assert per_sub == pytest.approx(sub[2] + sub[3], rel=1e-12)


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), eta=st.floats(0.0, 1.0))
def test_eta_interpolates_between_no_recovery_and_the_paper(seed, eta):
    # kinematically consistent slots (v[n+1] = v[n] + a[n] dt), as every plan's are: then the
    # paper's telescoped kinetic term equals the sum of the slots' own increments
    rng = np.random.default_rng(seed)
    a = rng.uniform(-5, 5, (12, 2))
    v = np.array([30.0, 0.0]) + rng.uniform(-5, 5, 2) + np.vstack([np.zeros(2), np.cumsum(0.6 * a[:-1], axis=0)])
    full, none = (EnergyModel(C1, C2, M, G, eta=x).energy_J(v, a, 0.6) for x in (1.0, 0.0))
    mixed = EnergyModel(C1, C2, M, G, eta=eta).energy_J(v, a, 0.6)
    assert mixed == pytest.approx(eta * full + (1 - eta) * none, rel=1e-9, abs=1e-6)
    assert none >= floored_energy_J(v, a, 0.6, C1, C2, G, M) - 1e-9  # sub-slot floors only add
    assert none >= full - 1e-9


@pytest.mark.parametrize("bad", [{"eta": 1.5}, {"eta": -0.1}, {"eta": float("nan")}, {"substeps": 0}, {"mass_kg": 0.0}])
def test_energy_model_rejects_bad_values(bad):
    kwargs = dict(c1_kg_per_m=C1, c2_kg_m3_per_s4=C2, mass_kg=M, g_mps2=G) | bad
    with pytest.raises(ValueError, match=next(iter(bad))):
        EnergyModel(**kwargs)


@pytest.mark.parametrize(("toml_changes", "field"), [
    ({"recovery_efficiency": 2.0}, "uav.recovery_efficiency"),
    ({"wind_en_mps": (120.0, 0.0)}, "wind"),
    ({"wind_en_mps": (float("nan"), 0.0)}, "wind"),
])
def test_scenario_rejects_bad_energy_model_and_wind(toml_changes, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        load_scenario("paper").with_changes(**toml_changes)


def test_airframe_scenario_sets_the_limits_in_one_call():
    base = load_scenario("paper")
    frame = AirframeLimits("frame", c1_kg_per_m=0.0139, c2_kg_m3_per_s4=1278.0, mass_kg=13.5, g_mps2=9.807,
                           stall_speed_mps=16.0, max_speed_mps=31.3, bank_limit_rad=np.radians(25.0))
    s = airframe_scenario(base, frame, recovery_efficiency=0.0)
    assert (s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.mass_kg, s.g_mps2) == (0.0139, 1278.0, 13.5, 9.807)
    assert s.v_min_mps == pytest.approx(1.3 * 16.0) and s.v_max_mps == 31.3
    assert s.a_max_mps2 == pytest.approx(9.807 * np.tan(np.radians(25.0)))  # the bank limit binds (4.57 < 5)
    assert s.recovery_efficiency == 0.0 and s.name == "paper-frame"
    assert airframe_scenario(base, frame).recovery_efficiency == base.recovery_efficiency
    with pytest.raises(ScenarioError, match="stall speed"):
        airframe_scenario(base, AirframeLimits("slow", C1, C2, M, G, stall_speed_mps=30.0, max_speed_mps=31.3))


def test_paper_model_reproduces_the_plan_of_the_previous_version_bit_for_bit():
    # The reference was planned by the version before energy models existed (same scenario, 8
    # iterations, the one-iteration stop rule); eta = 1 must build and solve the same problems.
    ref = Trajectory.load(REFERENCE)
    plan = algorithm1(small_paper(), max_iterations=8, stop_window=1, fast=False)  # the reference path
    for name in ("q_m", "v_mps", "a_mps2", "p_b_W", "p_u_W", "zeta"):
        np.testing.assert_array_equal(getattr(plan, name), getattr(ref, name), err_msg=name)


@pytest.fixture(scope="module")
def flight_aware_problem():
    """P2 with eta = 0 at the reference plan (a feasible iterate of the same scenario)."""
    s = small_paper(recovery_efficiency=0.0)
    ref = Trajectory.load(REFERENCE).replace(scenario=s)
    problem = TrajectoryStepProblem(s)
    problem.solve(ref.q_m, ref.v_mps, ref.p_b_W, ref.p_u_W, 0.0, a_mps2=ref.a_mps2)
    return problem, ref


def test_flight_aware_bound_is_tight_at_the_iterate(flight_aware_problem):
    problem, ref = flight_aware_problem
    s = ref.scenario
    model = s.energy_model
    # at the iterate the bound is the model's |a|^2-bound of the exact energy
    assert problem.energy_bound_J(ref.v_mps, ref.a_mps2) == pytest.approx(model.energy_J(ref.v_mps, ref.a_mps2, s.dt_s, bound=True), rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(0.05, 3.0))
def test_flight_aware_bound_is_above_the_exact_energy(flight_aware_problem, seed, scale):
    problem, ref = flight_aware_problem
    s = ref.scenario
    # a random point of P2's feasible set's kinematics: v[n+1] = v[n] + a[n] dt around the loop
    # (v[N+1] = v[1], so the accelerations sum to zero), where the kinetic terms telescope
    rng = np.random.default_rng(seed)
    a = ref.a_mps2 + scale * rng.normal(size=ref.a_mps2.shape)
    a -= a.mean(axis=0)
    v = ref.v_mps[0] + scale * rng.normal(size=2) + np.vstack([np.zeros(2), np.cumsum(s.dt_s * a[:-1], axis=0)])
    exact = s.energy_model.energy_J(v, a, s.dt_s)
    assert problem.energy_bound_J(v, a) >= exact - 1e-6 * abs(exact)


def test_flight_aware_plan_is_monotone_and_brakes_less():
    s0 = small_paper(recovery_efficiency=0.0)
    paper_plan = algorithm1(small_paper(), max_iterations=15)
    aware = algorithm1(s0, max_iterations=15)
    ee = np.array([h.ee_bit_per_J for h in aware.history])
    assert np.all(np.diff(ee) >= -1e-9 * ee[:-1])  # never accepts a worse iterate under eta = 0
    judged = evaluate(paper_plan.replace(scenario=s0))
    mine = evaluate(aware)
    assert mine.energy_J == mine.energy_floored_J  # its own model is the floored one
    assert mine.ee_bit_per_J > judged.ee_bit_per_J  # it beats the paper-model plan under eta = 0
    # and the paper model credits it less recovered energy than the paper-model plan
    assert mine.energy_floored_J - mine.energy_paper_J < judged.energy_floored_J - judged.energy_paper_J


def test_wind_makes_speeds_and_energy_air_relative():
    # A straight at 20 m/s ground speed east into a 5 m/s headwind: the airspeed is 25 m/s.
    s = load_scenario("paper").with_changes(slots=4, horizon_s=100.0, periodic=False, start_m=(0.0, -100.0),
                                            wind_en_mps=(-5.0, 0.0), v_max_mps=24.0)
    v, a = np.tile([20.0, 0.0], (4, 1)), np.zeros((4, 2))
    q = np.array([[20.0 * 25.0 * n, -100.0] for n in range(4)])
    zeros = np.zeros(4)
    m = evaluate(Trajectory("straight", s, q, v, a, zeros, zeros, zeros))
    assert m.energy_J == pytest.approx(100.0 * (C1 * 25.0**3 + C2 / 25.0), rel=1e-12)
    assert m.speed_violation_mps == pytest.approx(1.0)  # 25 m/s airspeed against v_max = 24
    assert m.avg_speed_mps == pytest.approx(20.0)        # the ground speed


def test_plan_in_wind_keeps_the_airspeed_limits():
    s = small_paper(wind_en_mps=(5.0, 0.0))
    plan = algorithm1(s, max_iterations=6)
    m = evaluate(plan)
    air = np.hypot(*(plan.v_mps - np.array([5.0, 0.0])).T)
    assert m.flight_violation < 1e-5 and air.min() >= s.v_min_mps - 1e-5
    calm = evaluate(plan.replace(scenario=small_paper()))
    assert calm.energy_J != pytest.approx(m.energy_J, rel=1e-3)  # the wind changes what it costs
