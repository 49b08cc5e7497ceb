"""flight_sim.flown_track.FlownTrack (what a flight log says about how the airframe moved) and
planner.energy.PowerCoefficients (the one typed c1, c2).

Reference values are analytic: a circle of radius r flown at ground speed V has the normal
acceleration V^2 / r towards its centre (positive: turning left, anticlockwise) and no
along-track acceleration; the air-relative velocity is the ground velocity minus the wind.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight_sim.flight_log import FlightLogError
from flight_sim.flown_track import FlownTrack
from planner.energy import EnergyModel, PowerCoefficients
from planner.errors import InputError

RADIUS_M, SPEED_MPS, DT_S = 150.0, 20.0, 0.05


def circle_log(n: int = 400, wind_en_mps: tuple[float, float] = (0.0, 0.0), **extra: np.ndarray) -> dict:
    """An anticlockwise circle flown at constant ground speed, as a mapping of log columns."""
    t = np.arange(n) * DT_S
    th = SPEED_MPS / RADIUS_M * t
    cols = {"t_s": t, "east_m": RADIUS_M * np.cos(th), "north_m": RADIUS_M * np.sin(th), "up_m": np.full(n, 100.0),
            "ve_mps": -SPEED_MPS * np.sin(th), "vn_mps": SPEED_MPS * np.cos(th),
            "wind_east_mps": np.full(n, wind_en_mps[0]), "wind_north_mps": np.full(n, wind_en_mps[1])}
    cols.update(extra)
    return cols


def test_a_circle_turns_left_at_v_squared_over_r():
    track = FlownTrack.from_log(circle_log())
    assert len(track) == 400 and track.acceleration_mps2.shape == (399, 2) and track.position_enu_m.shape == (400, 3)
    # A forward difference over a step turns the velocity by dtheta = V dt / r: the chord
    # v_{k+1} - v_k has a normal part V sin(dtheta) and an along part -2 V sin^2(dtheta / 2), so
    # a_n = V sin(dtheta) / dt (V^2/r to O(dtheta^2)) and a_t = -2 V sin^2(dtheta/2) / dt.
    dtheta = SPEED_MPS * DT_S / RADIUS_M
    np.testing.assert_allclose(track.normal_acceleration_mps2, SPEED_MPS * math.sin(dtheta) / DT_S, rtol=1e-9)
    np.testing.assert_allclose(track.normal_acceleration_mps2, SPEED_MPS**2 / RADIUS_M, rtol=1e-4)
    np.testing.assert_allclose(track.along_acceleration_mps2, -2 * SPEED_MPS * math.sin(dtheta / 2) ** 2 / DT_S, rtol=1e-6)
    # still air: air-relative = ground; no airspeed column: the horizontal air-relative speed
    np.testing.assert_array_equal(track.air_velocity_mps, track.ground_velocity_mps)
    np.testing.assert_allclose(track.airspeed_mps, SPEED_MPS, rtol=1e-12)
    np.testing.assert_allclose(track.groundspeed_mps, SPEED_MPS, rtol=1e-12)
    np.testing.assert_array_equal(track.step_air_velocity_mps, track.air_velocity_mps[:-1])


def test_the_wind_is_taken_off_the_ground_velocity():
    wind = (3.0, -4.0)
    track = FlownTrack.from_log(circle_log(wind_en_mps=wind, airspeed_mps=np.full(400, 17.5)))
    np.testing.assert_allclose(track.air_velocity_mps, track.ground_velocity_mps - np.array(wind), rtol=0, atol=1e-12)
    np.testing.assert_allclose(track.wind_mps, np.tile(wind, (400, 1)))
    # the ground velocity's acceleration does not depend on a steady wind
    np.testing.assert_array_equal(track.acceleration_mps2, FlownTrack.from_log(circle_log()).acceleration_mps2)
    assert np.all(track.airspeed_mps == 17.5)   # a logged airspeed is kept as logged


def test_a_log_without_wind_columns_is_still_air_and_bad_logs_are_one_error():
    cols = circle_log()
    del cols["wind_east_mps"], cols["wind_north_mps"], cols["east_m"]
    track = FlownTrack.from_log(cols)
    assert np.all(track.wind_mps == 0.0) and track.position_enu_m is None
    with pytest.raises(FlightLogError, match="'vn_mps' is missing"):
        FlownTrack.from_log({k: v for k, v in cols.items() if k != "vn_mps"})
    backwards = circle_log(n=5)
    backwards["t_s"] = backwards["t_s"][::-1].copy()
    with pytest.raises(FlightLogError, match="must increase strictly"):
        FlownTrack.from_log(backwards)
    assert len(FlownTrack.from_log(circle_log(n=0))) == 0   # an empty log (a flight that failed at once)


def test_power_coefficients_are_checked_and_shared_by_the_energy_model():
    pc = PowerCoefficients(9.26e-4, 2250)
    assert pc.c2_kg_m3_per_s4 == 2250.0 and isinstance(pc.c2_kg_m3_per_s4, float)
    model = EnergyModel(9.26e-4, 2250.0, 10.0, 9.81)
    assert model.coefficients == pc
    for bad in (0.0, -1e-3, math.nan, math.inf, "x", None):
        with pytest.raises(InputError, match="c1_kg_per_m"):
            PowerCoefficients(bad, 2250.0)
