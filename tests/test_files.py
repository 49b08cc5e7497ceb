"""planner.files: the one atomic-write implementation (CONTRACT.md: no half-written files)."""

from __future__ import annotations

import pytest

from planner.files import atomic_path, atomic_write_bytes, atomic_write_text


def test_atomic_writes_replace_whole_files_and_leave_no_temporaries(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    atomic_write_text(target, "first")
    atomic_write_bytes(target, b"second")
    assert target.read_bytes() == b"second"
    with atomic_path(target) as tmp:        # a writer that wants a file name (rerun's save)
        assert tmp.parent == target.parent and tmp != target
        tmp.write_bytes(b"third")
        assert target.read_bytes() == b"second"   # not replaced before the block ends
    assert target.read_bytes() == b"third"
    assert [p.name for p in target.parent.iterdir()] == ["a.txt"]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError, match="writer failed"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("writer failed")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


# -- the trajectory file (planner.trajectory, CONTRACT.md "Trajectory JSON") ----------------------
def _saved_plan(tmp_path):
    import json

    import numpy as np

    from planner.scenario import load_scenario
    from planner.trajectory import IterationRecord, Trajectory

    s = load_scenario("paper")
    z, z2 = np.zeros(s.slots), np.zeros((s.slots, 2))
    plan = Trajectory("hand", s, z2, z2, z2, z, z, z, history=(IterationRecord(0, 1.0, float("nan"), 0.5),))
    path = tmp_path / "plan.json"
    plan.save(path)
    return plan, path, json.loads(path.read_text())


def test_trajectory_file_round_trip(tmp_path):
    from planner.trajectory import Trajectory

    plan, path, _ = _saved_plan(tmp_path)
    back = Trajectory.load(path)
    assert back.scenario == plan.scenario and back.history[0].iteration == 0
    assert back.history[0].lower_bound != back.history[0].lower_bound  # NaN survives as null


@pytest.mark.parametrize("field, value, says", [
    ("scenario", 5, "field 'scenario' is a int"),
    ("history", 5, "field 'history' is a int"),
    ("history", [1], "field 'history[0]' = 1"),
    ("history", [{"iteration": 0}], "field 'history[0]'"),
    ("seconds", None, "field 'seconds' = None"),
    ("x", None, "field 'x' is not an array"),
    ("y", [0.0] * 3, "field 'y' is not an array of numbers of length N = 200"),
    ("zeta", [float("nan")] * 200, "field 'zeta': holds NaN"),
])
def test_malformed_trajectory_fields_are_named(tmp_path, field, value, says):
    # Every malformed field is a TrajectoryError (a ValueError) that names it, once, after its source.
    import json

    from planner.trajectory import Trajectory, TrajectoryError

    _, path, data = _saved_plan(tmp_path)
    path.write_text(json.dumps({**data, field: value}))
    with pytest.raises(TrajectoryError) as err:
        Trajectory.load(path)
    assert says in str(err.value) and str(err.value).count("trajectory file") == 1
