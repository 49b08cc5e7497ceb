"""planner.evaluate (and the channel and energy models under it) against small hand-computed cases.

Every expected number below is written out from MODEL.md's formulas with plain ``math`` on
scalars, slot by slot, independently of the vectorised code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.channel import worst_case_squared_distance_m2
from planner.evaluate import evaluate, greedy_forwarding, slot_rates
from planner.scenario import scenario_from_dict
from planner.trajectory import Trajectory

GAMMA = 1e8  # beta0 -60 dB over noise -110 dBm
H = 100.0
C1, C2, G, M = 9.26e-4, 2250.0, 9.81, 10.0


def small_scenario(periodic: bool = False, slots: int = 4):
    """User at the origin, BS 100 m east, one disk 300 m south (R 100 m), dt = 1 s."""
    return scenario_from_dict({
        "preset": "paper",
        "name": "hand",
        "nodes": {"user_m": [0.0, 0.0], "bs_m": [100.0, 0.0], "bs": True},
        "adversary": [{"center_m": [0.0, -300.0], "radius_m": 100.0}],
        "mission": {"horizon_s": float(slots), "slots": slots, "periodic": periodic, "start_m": [0.0, 0.0]},
    })


def straight(scn, v0: float, accel: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eastward flight from the origin, exact kinematics: speed v0 + accel t."""
    n, dt = scn.slots, scn.dt_s
    t = np.arange(n) * dt
    q = np.column_stack([v0 * t + accel * t**2 / 2, np.zeros(n)])
    v = np.column_stack([v0 + accel * t, np.zeros(n)])
    a = np.column_stack([np.full(n, accel), np.zeros(n)])
    return q, v, a


def make(scn, q, v, a, p_b, p_u, zeta=None):
    zeta = np.zeros(scn.slots) if zeta is None else np.asarray(zeta, float)
    return Trajectory("hand", scn, q, v, a, np.asarray(p_b, float), np.asarray(p_u, float), zeta)


def test_rates_causality_and_secrecy_by_hand():
    scn = small_scenario()
    q, v, a = straight(scn, 10.0, 0.0)  # x = 0, 10, 20, 30 m
    # Powers chosen so the SNRs are round at the first slots: p_u = 3e-4 W gives SNR 3 over the user.
    p_b = [2e-4, 1e-3, 0.0, 2.0]        # the last is ignored (the BS is silent in slot N)
    p_u = [1.0, 3e-4, 3e-4, 1e-3]       # the first is ignored (nothing to forward yet)
    traj = make(scn, q, v, a, p_b, p_u)
    r = slot_rates(scn, q, p_b, p_u)

    xs = [0.0, 10.0, 20.0, 30.0]
    d_b = [(x - 100.0) ** 2 + H**2 for x in xs]
    d_u = [x**2 + H**2 for x in xs]
    d_a = [(math.hypot(x, 300.0) - 100.0) ** 2 + H**2 for x in xs]
    r_b = [math.log2(1 + GAMMA * 2e-4 / d_b[0]), math.log2(1 + GAMMA * 1e-3 / d_b[1]), 0.0, 0.0]
    assert r_b[0] == pytest.approx(1.0)  # SNR 1 at 100 m east, 100 m up
    r_u = [0.0] + [math.log2(1 + GAMMA * p_u[k] / d_u[k]) for k in (1, 2, 3)]
    r_e = [0.0] + [math.log2(1 + GAMMA * p_u[k] / d_a[k]) for k in (1, 2, 3)]
    # Greedy by hand: slot 1 buffer 0; slot 2 holds r_b[0]; slot 3 holds what is left plus r_b[1]; ...
    zeta, held = [], 0.0
    for k in range(4):
        zeta.append(min(r_u[k], held))
        held += r_b[k] - zeta[k]
    np.testing.assert_allclose(r.r_b, r_b, rtol=1e-12)
    np.testing.assert_allclose(r.r_u, r_u, rtol=1e-12)
    np.testing.assert_allclose(r.r_e, r_e, rtol=1e-12)
    np.testing.assert_allclose(r.zeta, zeta, rtol=1e-12)
    # The numbers are such that causality binds in slots 2 and 4 but not in slot 3.
    assert r.zeta[1] == pytest.approx(1.0) and r.zeta[1] < r.r_u[1] - 0.5
    assert r.zeta[2] == pytest.approx(r.r_u[2])
    assert r.zeta[3] < r.r_u[3] - 0.5
    secrecy = [max(zeta[k] - r_e[k], 0.0) for k in range(4)]
    np.testing.assert_allclose(r.secrecy, secrecy, rtol=1e-12, atol=1e-15)
    m = evaluate(traj)
    assert m.secrecy_bits == pytest.approx(1e6 * 1.0 * sum(secrecy), rel=1e-12)
    assert m.user_rate_bps == pytest.approx(1e6 * sum(r_u) / 4, rel=1e-12)
    assert m.adversary_rate_bps == pytest.approx(1e6 * sum(r_e) / 4, rel=1e-12)


def test_greedy_forwarding_buffer_hand_case():
    # R_b = 3, 1, 0, 0 and R_u = 0, 2, 2, 2: forwards 0, 2, 2, 0 (slot 4 finds the buffer empty).
    zeta, buffer = greedy_forwarding(np.array([3.0, 1.0, 0.0, 0.0]), np.array([0.0, 2.0, 2.0, 2.0]))
    np.testing.assert_allclose(zeta, [0.0, 2.0, 2.0, 0.0])
    np.testing.assert_allclose(buffer, [0.0, 3.0, 2.0, 0.0])


def test_icc_violation_of_the_plans_own_schedule():
    scn = small_scenario()
    q, v, a = straight(scn, 10.0, 0.0)
    p_b = [4.0, 0.0, 0.0, 0.0]
    r_b0 = math.log2(1 + GAMMA * 4.0 / (100.0**2 + H**2))
    # The plan claims to forward 2 r_b0 in slot 2 though only r_b0 has arrived.
    traj = make(scn, q, v, a, p_b, [0.0, 1.0, 0.0, 0.0], zeta=[0.0, 2 * r_b0, 0.0, 0.0])
    assert evaluate(traj).icc_max_violation_bits == pytest.approx(1e6 * 1.0 * r_b0, rel=1e-12)
    ok = make(scn, q, v, a, p_b, [0.0, 1.0, 0.0, 0.0], zeta=[0.0, r_b0, 0.0, 0.0])
    assert evaluate(ok).icc_max_violation_bits == 0.0


def test_energy_constant_speed_by_hand():
    scn = small_scenario()
    q, v, a = straight(scn, 10.0, 0.0)
    m = evaluate(make(scn, q, v, a, [1.0] * 4, [0.5] * 4))
    p = C1 * 10.0**3 + C2 / 10.0  # 0.926 + 225 W
    assert m.energy_J == pytest.approx(4 * p, rel=1e-12)
    assert m.energy_bound_J == pytest.approx(4 * p, rel=1e-12)
    assert m.energy_floored_J == pytest.approx(4 * p, rel=1e-12)
    assert m.kinematics_residual < 1e-12 and m.avg_speed_mps == pytest.approx(10.0)


def test_energy_with_kinetic_term_and_bound_by_hand():
    scn = small_scenario()
    q, v, a = straight(scn, 10.0, 1.0)  # speeds 10, 11, 12, 13; after the last slot 14
    m = evaluate(make(scn, q, v, a, [1.0] * 4, [0.5] * 4))
    speeds = [10.0, 11.0, 12.0, 13.0]
    exact = sum(C1 * u**3 + C2 / u for u in speeds)                  # along-track a: no induced rise
    kinetic = 0.5 * M * (14.0**2 - 10.0**2)                         # not divided by dt
    bound = sum(C1 * u**3 + C2 / u * (1 + 1.0 / G**2) for u in speeds)
    assert m.energy_J == pytest.approx(exact + kinetic, rel=1e-12)
    assert m.energy_bound_J == pytest.approx(bound + kinetic, rel=1e-12)
    # Thrust power stays positive, so the floored energy equals the model's: the slot's m a.v
    # integrates to the kinetic-energy change, m a (v + a dt / 2) dt.
    floored = sum(C1 * u**3 + C2 / u + M * 1.0 * (u + 0.5) for u in speeds)
    assert m.energy_floored_J == pytest.approx(floored, rel=1e-12)
    assert m.energy_floored_J == pytest.approx(m.energy_J, rel=1e-12)


def test_floored_energy_when_decelerating_hard():
    scn = small_scenario()
    q, v, a = straight(scn, 40.0, -5.0)  # 40, 35, 30, 25 m/s; sheds kinetic energy quickly
    m = evaluate(make(scn, q, v, a, [1.0] * 4, [0.5] * 4))
    speeds = [40.0, 35.0, 30.0, 25.0]
    required = [C1 * u**3 + C2 / u + M * (-5.0) * (u - 2.5) for u in speeds]
    assert all(p < 0 for p in required)  # every slot would need reverse thrust
    assert m.energy_floored_J == 0.0
    assert m.energy_J == pytest.approx(sum(C1 * u**3 + C2 / u for u in speeds) + 0.5 * M * (20.0**2 - 40.0**2), rel=1e-12)
    assert m.energy_J < m.energy_floored_J


def test_exact_vs_bound_power_in_a_turn():
    # Normal acceleration only: exact and bound agree; a tangential part only raises the bound.
    scn = small_scenario(periodic=False)
    n = scn.slots
    v = np.tile([20.0, 0.0], (n, 1))
    normal = np.tile([0.0, 3.0], (n, 1))
    tangential = np.tile([2.0, 3.0], (n, 1))
    q = np.zeros((n, 2))
    base = C1 * 20.0**3 + C2 / 20.0 * (1 + 9.0 / G**2)
    for acc, bound in ((normal, base), (tangential, base + C2 / 20.0 * 4.0 / G**2)):
        m = evaluate(make(scn, q, v, acc, [1.0] * n, [0.5] * n))
        v_end_sq = float(np.sum((v[-1] + acc[-1]) ** 2))
        kinetic = 0.5 * M * (v_end_sq - 400.0)
        assert m.energy_J == pytest.approx(n * base + kinetic, rel=1e-12)
        assert m.energy_bound_J == pytest.approx(n * bound + kinetic, rel=1e-12)


def test_periodic_mission_has_no_kinetic_term():
    scn = small_scenario(periodic=True)
    q, v, a = straight(scn, 10.0, 1.0)
    m = evaluate(make(scn, q, v, a, [1.0] * 4, [0.5] * 4))
    assert m.energy_J == pytest.approx(sum(C1 * u**3 + C2 / u for u in (10.0, 11.0, 12.0, 13.0)), rel=1e-12)
    assert m.kinematics_residual > 1.0  # this straight line does not close the loop, and it is reported


def test_violations_are_reported():
    scn = small_scenario()
    q, v, a = straight(scn, 120.0, 6.0)  # above v_max = 100 and a_max = 5
    # BS: 5 W in slot 1 breaks the 4 W peak by 1 W (its 1..N-1 average, 5/3 W, by 2/3 W).
    m = evaluate(make(scn, q, v, a, [5.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.5, 0.5]))
    # The worst speed is the end velocity v[N] + a[N] dt = 120 + 4 * 6 (non-periodic mission).
    assert m.speed_violation_mps == pytest.approx(120.0 + 24.0 - 100.0)
    assert m.accel_violation_mps2 == pytest.approx(1.0)
    assert m.flight_violation == pytest.approx(120.0 + 24.0 - 100.0)  # the largest of the three
    assert m.power_violation_W == pytest.approx(1.0)
    m = evaluate(make(scn, q, v, a, [1.0, 1.0, 1.0, 0.0], [0.0, 1.0, 0.5, 0.5]))
    assert m.power_violation_W == pytest.approx(2.0 / 3.0 - 0.5)  # UAV average over slots 2..N


@pytest.mark.parametrize("v0, accel, expected", [(10.0, -2.0, 1.0), (94.0, 2.0, 2.0)])
def test_end_speed_alone_breaks_the_limit(v0, accel, expected):
    # Slot speeds v0 + accel t (t = 0..3 s) all within [v_min, v_max] = [3, 100] m/s; only the end
    # velocity v[N] + a[N] dt = v0 + 4 accel (2 m/s, 102 m/s) is outside, and it is reported for an
    # open mission (it sets the kinetic term of E). A loop ends at v[1], so nothing more to check.
    scn = small_scenario(periodic=False)
    q, v, a = straight(scn, v0, accel)
    speeds = np.hypot(v[:, 0], v[:, 1])
    assert speeds.min() >= scn.v_min_mps and speeds.max() <= scn.v_max_mps
    m = evaluate(make(scn, q, v, a, [1.0] * 4, [0.5] * 4))
    assert m.speed_violation_mps == pytest.approx(expected, rel=1e-12)
    assert m.flight_violation == pytest.approx(expected, rel=1e-12)
    loop = evaluate(make(small_scenario(periodic=True), q, v, a, [1.0] * 4, [0.5] * 4))
    assert loop.speed_violation_mps == 0.0


def test_judging_under_another_scenario():
    # A plan judged under the non-robust view sees a weaker eavesdropper (R_a = 0).
    scn = small_scenario()
    q, v, a = straight(scn, 10.0, 0.0)
    traj = make(scn, q, v, a, [4.0, 4.0, 4.0, 0.0], [0.0, 1.0, 1.0, 1.0])
    assert evaluate(traj, scn.non_robust()).secrecy_bits > evaluate(traj).secrecy_bits


@settings(max_examples=150, deadline=None)
@given(
    qx=st.floats(-500, 500), qy=st.floats(-500, 500),
    cx=st.floats(-300, 300), cy=st.floats(-300, 300),
    radius=st.floats(0.0, 200.0), altitude=st.floats(10.0, 300.0),
)
def test_worst_case_distance_against_brute_force_disk_sampling(qx, qy, cx, cy, radius, altitude):
    # Sample the disk on a polar grid that includes the boundary; the sampled minimum of the 3-D
    # squared distance is never below the formula and exceeds it by at most the grid's spacing.
    radial = np.linspace(0.0, radius, 60)
    angle = np.linspace(0.0, 2 * np.pi, 1441)
    px = cx + radial[:, None] * np.cos(angle)[None, :]
    py = cy + radial[:, None] * np.sin(angle)[None, :]
    sampled = float(np.min((px - qx) ** 2 + (py - qy) ** 2)) + altitude**2
    exact = float(worst_case_squared_distance_m2(np.array([qx, qy]), (cx, cy), radius, altitude))
    assert sampled >= exact * (1 - 1e-12) - 1e-9
    spacing = radius / 59 + radius * np.pi / 1440
    horizontal = math.sqrt(max(exact - altitude**2, 0.0))
    assert math.sqrt(max(sampled - altitude**2, 0.0)) <= horizontal + spacing + 1e-6
