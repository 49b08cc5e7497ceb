"""The paper's own plan (Algorithm 1 on the `paper` preset) flown by paper_uav.

Bounds: tracking mode at most 5 m RMS (issue 3; the prototype reached 1.3 m RMS, 2.5 m max);
mission mode flies thinned waypoints without a schedule: within 20 m of the planned path.
The energy figures are findings, asserted only for their direction (MODEL.md "What the energy
model leaves out"): the plan decelerates faster than drag alone allows, so the airframe brakes,
and the measured thrust work exceeds the model's E, which assumes the shed kinetic energy comes
back; the floored prediction (no recovery) is closer.
"""

from __future__ import annotations

import pytest

from flight_sim.fly import fly
from flight_sim.validation import energy_breakdown

algorithms = pytest.importorskip("planner.algorithms")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def paper_plan(paper_algorithm1):
    return paper_algorithm1[0]  # conftest: Algorithm 1 on paper, computed once per test run


@pytest.fixture(scope="module")
def tracked(paper_plan):
    return fly(paper_plan, mode="tracking")


def test_tracking_mode_on_the_paper_plan(tracked, paper_plan):
    assert tracked.status == "ok"
    assert tracked.flight_seconds == pytest.approx(paper_plan.scenario.horizon_s, abs=0.1)
    assert tracked.track_error_rms_m <= 5.0


def test_the_paper_plan_needs_braking_the_model_assumes_free(tracked, paper_plan):
    e = tracked.measured_energy_J
    assert e["brake"] > 0.05 * e["thrust_power"]
    assert tracked.model_energy_J < e["thrust_power"]
    assert abs(tracked.model_energy_floored_J - e["thrust_power"]) < abs(tracked.model_energy_J - e["thrust_power"])
    assert abs(tracked.energy_balance_residual_J) < 0.005 * e["thrust_power"]
    # With the throttle closed before each brake the windmilling propeller brakes too: negative
    # thrust work, so the positive thrust work (what the propulsion supplied) exceeds the net
    # (measured: 28.9 against 27.7 kJ, 1.2 kJ of windmilling braking).
    assert e["thrust_positive"] - e["thrust_power"] > 0.02 * e["thrust_power"]
    # Where the gap is: in the decelerations the model's required power is negative (it assumes
    # the kinetic energy comes back) while the airframe dissipates it in the brake.
    dec = energy_breakdown(tracked, paper_plan.scenario).segment("decelerating")
    assert dec.model_J < 0.0 < dec.measured_J["brake"]


def test_mission_mode_on_the_paper_plan(paper_plan):
    result = fly(paper_plan, mode="mission")
    assert result.status == "ok"
    assert result.track_error_max_m <= 20.0
