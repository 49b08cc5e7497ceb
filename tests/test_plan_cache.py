"""The plan cache (planner.plan_cache) and its use by ``run_plan`` and the CLI: keys that change
with everything a plan depends on, hits that are the stored plan bit for bit, corrupt entries
that are misses, and a second run that plans nothing. Real plans (Clarabel solves), no mocks."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from planner.algorithms import algorithm1, algorithm2
from planner.circular import circular_plan, constant_power_step
from planner.plan_cache import (CACHE_ENV, PlanCache, PlanCacheError, cache_dir, code_fingerprint, function_identity,
                                plan_key, trajectory_hash)
from planner.scenario import ScenarioError, load_scenario, scenario_from_dict, scenario_to_dict
from planner.trajectory import Trajectory
from uavrelay.pipeline import ALGORITHMS, Reporter, run_plan

ARRAYS = ("q_m", "v_mps", "a_mps2", "p_b_W", "p_u_W", "zeta")


@pytest.fixture
def cache_env(tmp_path, monkeypatch) -> Path:
    """An empty cache of this test's own (conftest.py already keeps the session off the user's cache)."""
    d = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(d))
    return d


def small():
    """The paper's geometry over 24 s in 40 slots: Algorithm 1 converges in a fraction of a second."""
    return load_scenario("paper").with_changes(slots=40, horizon_s=24.0)


def assert_identical(a: Trajectory, b: Trajectory) -> None:
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype == np.float64 and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), f"{name} differs in its bits"
    assert a.scenario == b.scenario
    assert a.to_json_dict() == b.to_json_dict()  # history, status, converged, seconds (NaN as null)


# --------------------------------------------------------------------------------------------
# Keys


def _leaves(d, path=()):
    """(path, value) of every leaf of scenario_to_dict's layout; a position pair is one leaf."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(d, list) and d and isinstance(d[0], dict):
        for i, v in enumerate(d):
            yield from _leaves(v, (*path, i))
    else:
        yield path, d


def _perturbations(value):
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, int):
        return [value + 1, value - 1]
    if isinstance(value, float):
        return [value * 1.01 + 0.01, value * 0.99 - 0.01, value + 1e-6]
    if isinstance(value, str):
        return [value + "x"]
    if isinstance(value, list):
        return [[value[0] + 1.0, *value[1:]], [value[0] - 1.0, *value[1:]]]
    raise AssertionError(f"no perturbation for {value!r}")


def _set(d, path, value):
    d = copy.deepcopy(d)
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return d


def test_key_changes_with_every_scenario_field():
    """Walks every field scenario_to_dict writes (so fields added later are covered too) and
    changes each to a valid neighbouring value: every one changes the key."""
    base = load_scenario("paper")
    base_dict = scenario_to_dict(base)
    assert scenario_from_dict(base_dict) == base
    key0 = plan_key("algorithm1", algorithm1, base)
    untested = []
    count = 0
    for path, value in _leaves(base_dict):
        for new in _perturbations(value):
            try:
                changed = scenario_from_dict(_set(base_dict, path, new))
            except ScenarioError:
                continue
            assert changed != base, path
            assert plan_key("algorithm1", algorithm1, changed) != key0, f"the key ignores scenario field {path}"
            count += 1
            break
        else:
            untested.append(path)
    assert not untested, f"no valid change found for {untested}"
    assert count >= 20


def test_key_changes_with_name_algorithm_options_and_start():
    s = small()
    power = partial(circular_plan, power_step=ALGORITHMS["circular"].keywords["power_step"])
    keys = {
        plan_key("algorithm1", algorithm1, s),
        plan_key("algorithm1_other", algorithm1, s),
        plan_key("algorithm1", algorithm2, s),
        plan_key("algorithm1", partial(algorithm1, tol=1e-4), s),
        plan_key("algorithm1", partial(algorithm1, tol=1e-6), s),
        plan_key("algorithm1", partial(algorithm1, tol=1e-6, max_iterations=10), s),
        plan_key("circular", power, s),
        plan_key("circular", partial(circular_plan, power_step=constant_power_step), s),
        plan_key("circular", partial(circular_plan, constant_power_step), s),
    }
    assert len(keys) == 9
    start = circular_plan(s)
    moved = start.replace(q_m=start.q_m + np.array([1e-9, 0.0]))
    with_start = {plan_key("algorithm1", algorithm1, s, start=start), plan_key("algorithm1", algorithm1, s, start=moved),
                  plan_key("algorithm1", partial(algorithm1, initial=start), s),
                  plan_key("algorithm1", partial(algorithm1, initial=moved), s)}
    assert len(with_start) == 4 and not with_start & keys
    # equal values give equal keys, whatever the object
    assert plan_key("a", partial(algorithm1, tol=1e-6), s) == plan_key("a", partial(algorithm1, tol=1e-6), small())
    assert plan_key("a", algorithm1, s, start=start) == plan_key("a", algorithm1, s, start=Trajectory.from_json_dict(start.to_json_dict()))
    assert trajectory_hash(start) != trajectory_hash(moved)


def test_function_identity_names_functions_and_partials():
    assert function_identity(algorithm1) == "planner.algorithms.algorithm1"
    text = function_identity(partial(circular_plan, power_step=constant_power_step))
    assert "planner.circular.circular_plan" in text and "planner.circular.constant_power_step" in text
    with pytest.raises(PlanCacheError, match="stable name"):
        function_identity(lambda s: s)
    with pytest.raises(PlanCacheError, match="no stable encoding"):
        function_identity(partial(algorithm1, initial=object()))


def test_key_is_the_same_in_another_process():
    """Keys must not depend on the process (hash randomisation, object addresses)."""
    code = ("from uavrelay.pipeline import ALGORITHMS; from planner.plan_cache import plan_key; "
            "from planner.scenario import load_scenario; "
            "print(plan_key('circular', ALGORITHMS['circular'], load_scenario('paper')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == plan_key("circular", ALGORITHMS["circular"], load_scenario("paper"))


def test_code_fingerprint_covers_every_planner_source():
    import planner

    sources = sorted(Path(planner.__file__).parent.glob("*.py"))
    assert Path(planner.__file__).parent / "plan_cache.py" in sources and len(sources) > 10
    assert len(code_fingerprint()) == 64


def test_cache_dir_resolution(tmp_path):
    home = Path.home()
    assert cache_dir({CACHE_ENV: str(tmp_path), "XDG_CACHE_HOME": "/elsewhere"}) == tmp_path
    assert cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == tmp_path / "uavrelay" / "plans"
    assert cache_dir({"XDG_CACHE_HOME": "relative/dir"}) == home / ".cache" / "uavrelay" / "plans"  # not absolute: ignored
    assert cache_dir({}) == home / ".cache" / "uavrelay" / "plans"
    assert cache_dir({CACHE_ENV: ""}) == home / ".cache" / "uavrelay" / "plans"


def test_the_session_does_not_use_the_real_cache():
    import os

    assert os.environ.get(CACHE_ENV), "tests/conftest.py sets the cache directory for the whole session"
    assert not Path(os.environ[CACHE_ENV]).resolve().is_relative_to(Path.home() / ".cache")


# --------------------------------------------------------------------------------------------
# Entries


def test_a_hit_is_the_stored_plan_bit_for_bit(tmp_path):
    store = PlanCache(tmp_path)
    s = small()
    plan = algorithm1(s).replace(algorithm="algorithm1")
    key = plan_key("algorithm1", algorithm1, s)
    assert store.get(key) is None
    path = store.put(key, plan)
    assert path == tmp_path / f"{key}.json"
    assert_identical(store.get(key), plan)


def test_json_keeps_every_float64_exactly(tmp_path):
    """Arrays of awkward doubles (subnormals, -0.0, 1e-300, 0.1 + 0.2, full-mantissa randoms) come
    back from the trajectory JSON with the same bits: Python's float repr is the shortest text
    that reads back to the same double."""
    s = small()
    plan = circular_plan(s)
    rng = np.random.default_rng(7)
    n = s.slots
    awkward = np.array([5e-324, -0.0, 1e-300, 0.1 + 0.2, 1 / 3, np.nextafter(1.0, 2.0), 2.0**-1074 * 3, 1.7976931348623157e308])
    # Powers and rates random over 24 decades; positions, velocities and accelerations stay the
    # plan's own full-mantissa doubles, since a loaded trajectory's kinematics must be consistent
    # (planner.trajectory.KINEMATICS_TOLERANCE), which random arrays are not.
    arrays = {name: rng.standard_normal(getattr(plan, name).shape) * 10.0 ** rng.integers(-12, 12, getattr(plan, name).shape)
              for name in ("p_b_W", "p_u_W", "zeta")}
    arrays["zeta"][: len(awkward)] = awkward
    weird = plan.replace(**arrays, seconds=0.1 + 0.7)
    PlanCache(tmp_path).put("k", weird)
    assert_identical(PlanCache(tmp_path).get("k"), weird)
    assert n == len(weird.zeta)


@pytest.mark.parametrize("content", [b"", b"{not json", b'{"format": "uavrelay.trajectory/1"}', b'["a list"]',
                                     b"\xff\xfe binary", b'{"format": "something/else"}'])
def test_a_corrupt_entry_is_a_miss_and_is_replaced(tmp_path, content):
    store = PlanCache(tmp_path)
    s = small()
    key = plan_key("circular", ALGORITHMS["circular"], s)
    store.path(key).write_bytes(content)
    assert store.get(key) is None
    assert not store.path(key).exists(), "the corrupt entry is removed"
    plan = ALGORITHMS["circular"](s)
    store.put(key, plan)
    assert_identical(store.get(key), plan)


def test_an_unreadable_entry_is_a_miss(tmp_path):
    store = PlanCache(tmp_path)
    store.path("k").mkdir(parents=True)  # a directory where the file should be
    assert store.get("k") is None
    truncated = json.dumps(circular_plan(small()).to_json_dict())[:-200]
    store.path("t").write_text(truncated)
    assert store.get("t") is None


# --------------------------------------------------------------------------------------------
# run_plan and the CLI

PLANNED: list[str] = []


def counted_circular(scenario):
    """A module-level planning function (a stable cache identity) that counts its calls."""
    PLANNED.append(scenario.name)
    return ALGORITHMS["circular"](scenario)


class Recorder(Reporter):
    def __init__(self) -> None:
        self.done_messages: dict[str, str] = {}
        self.notes: list[str] = []

    def done(self, name: str, message: str) -> None:
        self.done_messages[name] = message

    def note(self, message: str) -> None:
        self.notes.append(message)


def test_run_plan_twice_plans_once(tmp_path, cache_env):
    s = small()
    algorithms = ("algorithm1", "circular")  # (out_and_back cannot close its racetrack in 24 s)
    extra = {"counted": (counted_circular, s)}
    PLANNED.clear()
    first_rep, second_rep = Recorder(), Recorder()
    first = run_plan(s, tmp_path / "one", algorithms, first_rep, jobs=1, extra=extra)
    assert PLANNED == [s.name]
    assert len(list(cache_env.glob("*.json"))) == 3
    second = run_plan(s, tmp_path / "two", algorithms, second_rep, jobs=1, extra=extra)
    assert PLANNED == [s.name], "the second run planned again"

    one = json.loads((tmp_path / "one" / "summary.json").read_text())
    two = json.loads((tmp_path / "two" / "summary.json").read_text())
    names = [*algorithms, "counted"]
    assert list(two["plans"]) == names
    for name in names:
        assert one["plans"][name]["cached"] is False and two["plans"][name]["cached"] is True
        assert two["plans"][name]["seconds"] == one["plans"][name]["seconds"], "seconds stays the original planning time"
        assert {k: v for k, v in two["plans"][name].items() if k != "cached"} == \
               {k: v for k, v in one["plans"][name].items() if k != "cached"}
        assert_identical(second.plans[name], first.plans[name])
        assert (tmp_path / "two" / "plans" / f"{name}.json").read_bytes() == (tmp_path / "one" / "plans" / f"{name}.json").read_bytes()
        key = plan_key(name, (ALGORITHMS.get(name) or counted_circular), s)
        assert second_rep.done_messages[name].startswith(f"cached {key[:12]}: "), second_rep.done_messages[name]
        assert not first_rep.done_messages[name].startswith("cached")
    assert (tmp_path / "two" / "trajectory.json").read_bytes() == (tmp_path / "one" / "trajectory.json").read_bytes()
    assert first.plans["algorithm1"].iterations >= 2, "a real Algorithm 1 run, not a trivial one"

    third = run_plan(s, tmp_path / "three", ("circular",), jobs=1, extra=extra, cache=False)
    assert PLANNED == [s.name, s.name], "cache=False plans again"
    assert json.loads((tmp_path / "three" / "summary.json").read_text())["plans"]["counted"]["cached"] is False
    assert_identical(third.plans["counted"], first.plans["counted"])


def test_run_plan_plans_an_unkeyable_task_without_the_cache(tmp_path, cache_env):
    s = small()
    rep = Recorder()
    run = run_plan(s, tmp_path / "run", ("circular",), rep, jobs=1, extra={"mine": (lambda sc: ALGORITHMS["circular"](sc), s)})
    assert set(run.plans) == {"circular", "mine"}
    assert any("mine without the cache" in n for n in rep.notes), rep.notes
    assert len(list(cache_env.glob("*.json"))) == 1


def test_cli_plan_uses_the_cache_and_no_cache_skips_it(tmp_path, cache_env):
    def plan(out: str, *more: str) -> dict:
        proc = subprocess.run([sys.executable, "-m", "uavrelay", "plan", "--algorithm", "circular", "--algorithm", "out_and_back",
                               "--out", str(tmp_path / out), *more], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        return json.loads((tmp_path / out / "summary.json").read_text())["plans"]

    assert not any(e["cached"] for e in plan("a").values())
    assert all(e["cached"] for e in plan("b").values())
    assert not any(e["cached"] for e in plan("c", "--no-cache").values())
    assert len(list(cache_env.glob("*.json"))) == 2
