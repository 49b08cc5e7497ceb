"""Tests of planner.bound: the secrecy map, its maximiser and the EE upper bound (MODEL.md item 11)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.bound import best_secrecy_point, ee_upper_bound, min_propulsion_power, ratio_to_bound, secrecy_se_map
from planner.channel import squared_distance_m2, worst_case_squared_distance_m2
from planner.scenario import Disk, load_scenario


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def paper_bound(paper):
    return ee_upper_bound(paper)


def test_map_matches_hand_formula_at_one_point(paper):
    # Hand computation at (0, -70) m: D_u = 70^2 + 100^2; the disk (0, 100) R 30 is 140 m away
    # horizontally, the disk (-200, 0) R 60 is hypot(200, 70) - 60 m away; gamma P = 1e8 m^2.
    d_u = 70.0**2 + 100.0**2
    d_a = min(140.0**2, (math.hypot(200.0, 70.0) - 60.0) ** 2) + 100.0**2
    expected = math.log2(1 + 1e8 / d_u) - math.log2(1 + 1e8 / d_a)
    assert secrecy_se_map(paper, 0.0, -70.0) == pytest.approx(expected, rel=1e-12)
    assert secrecy_se_map(paper, 0.0, -70.0, math.inf) == pytest.approx(math.log2(d_a / d_u), rel=1e-12)


def test_map_is_zero_inside_an_adversary_disk(paper):
    # Over the centre of a disk the worst-case eavesdropper is right below: D_a = H^2 <= D_u.
    assert secrecy_se_map(paper, -200.0, 0.0) == 0.0
    assert secrecy_se_map(paper, 0.0, 100.0, math.inf) == 0.0


def test_paper_bound_in_expected_range(paper_bound):
    # MODEL.md item 11: about 1 bit/s/Hz just south of the user, about (0, -70) m; P_min about
    # 100 W at about 30 m/s, so the cap is near 10 kbit/J (B = 1 MHz, T = 120 s).
    b = paper_bound
    assert 0.95 < b.secrecy_se_max < 1.05
    assert abs(b.point_m[0]) < 5.0 and -80.0 < b.point_m[1] < -60.0
    assert b.secrecy_se_sup >= b.secrecy_se_max
    assert b.min_power_W == pytest.approx(100.0, rel=1e-3)
    assert b.min_power_speed_mps == pytest.approx(30.0, rel=1e-3)
    assert 9000.0 < b.ee_max_bit_per_J < 10500.0
    assert b.ee_max_power_free_bit_per_J >= b.ee_max_bit_per_J
    assert ratio_to_bound(b.ee_max_bit_per_J / 2, b) == pytest.approx(0.5)


@pytest.mark.parametrize("power", [None, math.inf])
def test_no_sampled_point_beats_the_maximum(paper, power):
    point, h_max = best_secrecy_point(paper, power)
    rng = np.random.default_rng(7)
    # Wide uniform samples plus a dense cloud around the maximiser.
    wide = rng.uniform(-2000.0, 2000.0, size=(20000, 2))
    local = point + rng.normal(scale=20.0, size=(20000, 2))
    for pts in (wide, local):
        h = secrecy_se_map(paper, pts[:, 0], pts[:, 1], power)
        assert h.max() <= h_max + 1e-9
    assert secrecy_se_map(paper, point[0], point[1], power) == pytest.approx(h_max)


def test_map_with_brute_force_channel_per_adversary(paper):
    # The map equals R_u - max_a R_e computed per disk with the channel functions, point by point.
    rng = np.random.default_rng(3)
    pts = rng.uniform(-400.0, 800.0, size=(500, 2))
    g = paper.gamma_m2_per_W * paper.uav_peak_W
    r_u = np.log2(1 + g / squared_distance_m2(pts, paper.user_m, paper.altitude_m))
    r_e = np.max(
        [np.log2(1 + g / worst_case_squared_distance_m2(pts, d.center_m, d.radius_m, paper.altitude_m)) for d in paper.adversaries],
        axis=0,
    )
    np.testing.assert_allclose(secrecy_se_map(paper, pts[:, 0], pts[:, 1]), np.maximum(r_u - r_e, 0.0), rtol=1e-12)


def test_min_power_closed_form_against_dense_speed_grid(paper):
    v = np.linspace(paper.v_min_mps, paper.v_max_mps, 200001)
    p = paper.c1_kg_per_m * v**3 + paper.c2_kg_m3_per_s4 / v
    p_min, v_star = min_propulsion_power(paper)
    assert p_min == pytest.approx(p.min(), rel=1e-9)
    assert v_star == pytest.approx(v[np.argmin(p)], abs=1e-2)
    # Clipped when the unconstrained optimum is outside the limits.
    slow = paper.with_changes(v_min_mps=40.0)
    assert min_propulsion_power(slow)[1] == 40.0


def test_bound_holds_for_constant_loiter_at_best_point(paper, paper_bound):
    # An ideal (kinematically impossible) plan sitting at the best point at v*: it reaches the bound's
    # secrecy rate and the least power, so its EE equals the bound up to the first slot and buffer.
    s = paper
    b = paper_bound
    ee_ideal = s.bandwidth_Hz * b.forwarding_time_s * float(secrecy_se_map(s, *b.point_m)) / (s.horizon_s * b.min_power_W)
    assert ee_ideal == pytest.approx(b.ee_max_bit_per_J, rel=1e-9)


def test_bigger_disk_lowers_the_bound(paper, paper_bound):
    # MODEL.md item 10: a larger uncertainty radius lowers the worst case.
    wider = paper.with_changes(adversaries=(Disk((-200.0, 0.0), 60.0), Disk((0.0, 100.0), 60.0)))
    assert ee_upper_bound(wider).ee_max_bit_per_J < paper_bound.ee_max_bit_per_J


def test_no_adversary_supremum_is_infinite_but_peak_bound_finite():
    z = load_scenario("zeng2017")
    b = ee_upper_bound(z)
    assert math.isinf(b.secrecy_se_sup) and b.as_dict()["secrecy_se_sup"] is None
    # Straight above the user at 10 dBm: SNR 30 dB, log2(1 + 1000).
    assert b.secrecy_se_max == pytest.approx(math.log2(1001.0), rel=1e-9)
    np.testing.assert_allclose(b.point_m, [0.0, 0.0], atol=1e-3)


def test_open_mission_energy_bound_allows_the_last_slot_to_brake(paper):
    # Non-periodic: E = dt sum P + m (|v_end|^2 - |v[1]|^2) / 2 with v_end = v[N] + a[N] dt, which no
    # speed limit constrains. A plan launched at v_max whose last slot runs at v_min and brakes at
    # a_max ends at max(v_min - a_max dt, 0) = 0 m/s (paper: 3 - 5 * 0.6): its kinetic term, read
    # off planner.energy, is exactly the one the bound must allow (not m (v_min^2 - v_max^2) / 2).
    from planner.energy import mission_energy_J, propulsion_power_W

    s = paper.with_changes(periodic=False)
    b = ee_upper_bound(s)
    v = np.zeros((s.slots, 2))
    v[:, 0] = s.v_min_mps
    v[0, 0] = s.v_max_mps
    a = np.zeros((s.slots, 2))
    a[-1, 0] = -s.a_max_mps2
    args = (s.c1_kg_per_m, s.c2_kg_m3_per_s4, s.g_mps2)
    e = mission_energy_J(v, a, s.dt_s, *args, s.mass_kg)
    kinetic = e - s.dt_s * float(np.sum(propulsion_power_W(v, a, *args)))
    assert kinetic == pytest.approx(-0.5 * s.mass_kg * s.v_max_mps**2, rel=1e-12)
    assert b.min_energy_J == pytest.approx(s.horizon_s * b.min_power_W + kinetic, rel=1e-12)
