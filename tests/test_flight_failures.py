"""Failure paths: a flight that goes wrong ends with status "failed: REASON", never takes the
caller down, and keeps the log of what was flown.

- a broken model in a temporary directory: a misspelled property inside an XML function loads
  in jsbsim 1.3.3, raises at run time and aborts the process when the simulator object is
  destroyed (measured); the flight runs in a worker process, so the caller sees a status;
- a model that does not exist;
- a forced stall: a plan at 7 m/s (below paper_uav's 8.2 m/s stall speed) flown without the
  stall protection (a plain autopilot);
- a trim failure (3 m/s).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from planner.scenario import load_scenario
from flight_sim.fly import fly
from racetracks import racetrack_trajectory
from flight_sim.jsbsim_boundary import MODELS_ROOT, FlightModelError, JSBSimModel, run_in_worker


def _copy_airframe(tmp_path, name: str, edit) -> None:
    src = MODELS_ROOT / "aircraft"
    dst = tmp_path / "aircraft"
    shutil.copytree(src / "systems", dst / "systems")
    shutil.copytree(src / "paper_uav" / "Engines", dst / name / "Engines")
    text = (src / "paper_uav" / "paper_uav.xml").read_text()
    (dst / name / f"{name}.xml").write_text(edit(text))


@pytest.fixture(scope="module")
def racetrack():
    return racetrack_trajectory(load_scenario("paper"))


def _load_and_step(aircraft: str, root: str) -> float:
    m = JSBSimModel(aircraft, root)
    m.set_initial_conditions(47.397742, 8.545594, 588.0, 15.0, 0.0, terrain_alt_m=488.0)
    m.run_ic()
    for _ in range(10):
        m.fdm.run()
    return m.get("velocities/vt-fps")


def test_a_misspelled_property_in_the_model_is_a_model_error_not_a_crash(tmp_path, racetrack):
    _copy_airframe(tmp_path, "broken", lambda t: t.replace(
        "<property> aero/coefficient/CL_alpha </property>\n        </product>\n      </function>\n    </axis>\n\n    <axis name=\"ROLL\">",
        "<property> aero/coefficient/CL_alpha_misspelled </property>\n        </product>\n      </function>\n    </axis>\n\n    <axis name=\"ROLL\">"))
    assert "CL_alpha_misspelled" in (tmp_path / "aircraft" / "broken" / "broken.xml").read_text()
    with pytest.raises(FlightModelError):
        run_in_worker(_load_and_step, "broken", str(tmp_path))
    result = fly(racetrack, aircraft="broken", root=tmp_path)
    assert result.status.startswith("failed: ")
    assert len(result.log) == 0 or np.all(np.isfinite(result.log.t_s))
    # The caller is alive and can still fly the good model.
    assert run_in_worker(_load_and_step, "paper_uav", str(MODELS_ROOT)) > 0


def test_a_missing_model_fails_with_its_path(tmp_path, racetrack):
    result = fly(racetrack, aircraft="no_such_plane", root=tmp_path)
    assert result.status.startswith("failed: model:")
    assert "no_such_plane" in result.status
    assert len(result.log) == 0


def _write_misspelled() -> None:
    JSBSimModel("paper_uav").set("ap/vt-cmd-fsp", 1.0)


def test_a_property_write_to_a_misspelled_name_raises():
    with pytest.raises(FlightModelError, match="ap/vt-cmd-fsp"):
        run_in_worker(_write_misspelled)


def test_a_programming_error_in_the_worker_keeps_its_type():
    with pytest.raises(ValueError, match="in JSBSim worker"):
        run_in_worker(int, "not a number")


def test_forced_stall_without_stall_protection(racetrack):
    slow = racetrack_trajectory(load_scenario("paper"), fast_mps=7.5, slow_mps=7.0, radius_m=30.0, straight_m=100.0)
    result = fly(slow, stall_protection=False)
    assert result.status.startswith("failed: stall") or result.status.startswith("failed: spin"), result.status
    assert len(result.log) > 0  # the partial log is kept
    assert result.flight_seconds < slow.scenario.horizon_s


def test_stall_protection_keeps_the_same_plan_flying():
    slow = racetrack_trajectory(load_scenario("paper"), fast_mps=7.5, slow_mps=7.0, radius_m=30.0, straight_m=100.0)
    result = fly(slow)
    # It cannot keep to a schedule below the stall speed (measured: 33 m RMS from it, so the
    # status says not tracked), but it flies to the end and does not stall.
    assert result.finished and result.status.startswith("not tracked: track error"), result.status
    # Below the 1.2 V_s floor it trades height for speed; it may dip under the 1 g stall speed
    # briefly (the alpha limiter keeps the wing flying) but never far.
    assert float(result.log.airspeed_mps.min()) > 0.85 * result.stall_speed_mps
    assert float(np.degrees(result.log.alpha_rad).max()) < 25.0
    # Flying faster than the plan, it gets ahead of the schedule: the reference is re-timed
    # (the timing error), and the aircraft follows the planned path rather than circling back.
    assert result.timing_slip_max_s > 1.0
    assert result.path_error_rms_m < 15.0 < result.track_error_rms_m


def test_trim_failure_is_a_status(tmp_path, racetrack):
    """A motor of 2 V instead of 25 V cannot hold level flight at any speed: trim fails."""
    _copy_airframe(tmp_path, "weak", lambda t: t)
    motor = tmp_path / "aircraft" / "weak" / "Engines" / "paper_uav_motor.xml"
    motor.write_text(motor.read_text().replace("<maxvolts> 25.2 </maxvolts>", "<maxvolts> 2.0 </maxvolts>"))
    result = fly(racetrack, aircraft="weak", root=tmp_path)
    assert result.status.startswith("failed: trim"), result.status
    assert len(result.log) == 0


def _sleep(seconds: float) -> None:
    import time

    time.sleep(seconds)


def test_a_worker_that_hangs_is_killed_after_its_timeout():
    with pytest.raises(FlightModelError, match="did not finish within"):
        run_in_worker(_sleep, 30.0, timeout_s=0.5)


def test_ground_contact_is_a_failure_with_its_time():
    """A plan 0.25 m above the ground starts inside the 0.3 m clearance of the contact points."""
    low = racetrack_trajectory(load_scenario("paper").with_changes(altitude_m=0.25))
    result = fly(low)
    assert result.status.startswith("failed: ground contact at t = 0.00 s"), result.status
    assert len(result.log) >= 1
