"""paper_uav's level-flight power curve, measured in flight by the energy meter.

Straight level legs at constant ground speed (no wind) from 10 to 40 m/s (40 m/s is VNE, where the
120 Hz integration of the pitch damping is closest to its stability limit). The aerodynamic drag
power must follow the paper's ``P = c1 V^3 + c2 / V`` (c1 = 9.26e-4, c2 = 2250): the airframe's
polar was derived from them at the flight altitude's density (aircraft/paper_uav/paper_uav.xml).

Two checks, with their reasons:
- exact: with the thrust line along body x, the wing carries ``L = W - T sin(alpha)`` (level,
  steady), so ``D V = c1 V^3 + (c2 / V) (L / W)^2``: within 1 % (the legs are not perfectly
  steady; JSBSim's effective gravity is 9.807 against the paper's 9.81 m/s^2, 0.07 % in c2);
- shape: against the paper's curve itself, within 4 % from 12 m/s up; below it at 10 m/s,
  where the thrust's share of lift (alpha about 11 deg) is largest: the installation effect.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.scenario import load_scenario
from planner.trajectory import Trajectory
from flight_sim.fly import fly

SPEEDS = (10.0, 12.0, 16.0, 20.0, 25.0, 30.0, 35.0, 40.0)
C1, C2, MASS, G = 9.26e-4, 2250.0, 10.0, 9.81


def _straight(speed: float, seconds: float = 14.0) -> Trajectory:
    scen = load_scenario("paper")
    dt = scen.dt_s
    n = int(round(seconds / dt))
    sc = scen.with_changes(horizon_s=n * dt, slots=n, periodic=False, start_m=(0.0, 0.0))
    t = np.arange(n) * dt
    q = np.column_stack([speed * t, np.zeros(n)])
    z = np.zeros(n)
    return Trajectory("level", sc, q, np.tile([speed, 0.0], (n, 1)), np.zeros((n, 2)), z, z, z)


@pytest.fixture(scope="module")
def curve():
    rows = []
    for v in SPEEDS:
        r = fly(_straight(v))
        assert r.ok, r.status
        steady = r.log.t_s > 6.0
        log = r.log
        rows.append((
            float(np.mean(log.airspeed_mps[steady])),
            float(np.mean(log.drag_power_W[steady])),
            float(np.mean(log.thrust_N[steady] * np.sin(log.alpha_rad[steady]))),
        ))
    return np.array(rows)


def test_drag_power_matches_the_polar_at_the_lift_flown(curve):
    v, p_drag, thrust_lift = curve.T
    w = MASS * G
    expected = C1 * v**3 + (C2 / v) * ((w - thrust_lift) / w) ** 2
    np.testing.assert_allclose(p_drag, expected, rtol=0.01)


def test_drag_power_has_the_papers_shape(curve):
    v, p_drag, _ = curve.T
    paper = C1 * v**3 + C2 / v
    fast = v >= 12.0
    np.testing.assert_allclose(p_drag[fast], paper[fast], rtol=0.04)
    deficit = 1.0 - p_drag / paper
    assert deficit[0] > 0.05                  # 10 m/s: thrust carries part of the weight
    assert deficit[0] > deficit[-1]           # and much less so at 35 m/s
    # The minimum-power speed of c1 V^3 + c2 / V is (c2 / (3 c1))^(1/4) = 30 m/s: the curve
    # falls to it and rises after it.
    assert p_drag[v.argmin()] > p_drag[np.argmin(np.abs(v - 30.0))] < p_drag[v.argmax()]
