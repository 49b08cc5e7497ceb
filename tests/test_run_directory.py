"""The run directory (mavlink_bridge.run_directory): one layout, a lock, and no mixing of runs
(issue 12: "A run directory that refuses to mix"; issue 9: "One run-directory type")."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavlink_bridge.run_directory import OWNER_FILE, RunDirectory, RunDirectoryError, RunInUseError


def _fake_run(d: Path, command: str | None) -> None:
    """A finished run's files (and, when ``command`` is given, its owner record)."""
    (d / "plans").mkdir(parents=True)
    (d / "plans" / "algorithm1.json").write_text("{}")
    (d / "summary.json").write_text('{"format": "uavrelay.summary/1", "plans": {"a": {}, "b": {}}}')
    (d / "report.md").write_text("# report\n")
    if command is not None:
        (d / OWNER_FILE).write_text(json.dumps({"format": "uavrelay.run/1", "command": command}))


def test_a_new_directory_is_claimed_and_records_its_owner(tmp_path: Path):
    with RunDirectory.claim(tmp_path / "new", "plan") as run:
        assert run.owner() == "plan" and run.run_files() == []
        assert run.plan_path("algorithm1") == tmp_path / "new" / "plans" / "algorithm1.json"
        assert run.flight_path("x", primary=True).name == "flight.parquet"


def test_another_commands_run_is_refused_and_left_as_it_was(tmp_path: Path):
    _fake_run(tmp_path, "validate")
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    with pytest.raises(RunDirectoryError, match=r"holds a 'uavrelay validate' run .*--force.*--out"):
        with RunDirectory.claim(tmp_path, "plan"):
            pass
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file() and p.name != ".uavrelay.lock"} == before


def test_run_files_without_an_owner_are_refused_too(tmp_path: Path):
    _fake_run(tmp_path, None)
    with pytest.raises(RunDirectoryError, match="earlier or unknown command"):
        with RunDirectory.claim(tmp_path, "validate"):
            pass


def test_force_and_the_same_command_replace_the_whole_run_but_nothing_else(tmp_path: Path):
    _fake_run(tmp_path, "validate")
    (tmp_path / "notes.txt").write_text("mine")  # not part of the layout: never touched
    with RunDirectory.claim(tmp_path, "plan", force=True) as run:
        assert run.run_files() == [] and run.owner() == "plan"
        run.write_text(run.report_path, "new")
    _fake_run_again = tmp_path / "summary.json"
    _fake_run_again.write_text("{}")
    with RunDirectory.claim(tmp_path, "plan") as run:  # the same command: its previous run is replaced
        assert not run.summary_path.exists() and not run.report_path.exists()
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_sweep_resumes_its_own_directory(tmp_path: Path):
    with RunDirectory.claim(tmp_path, "sweep") as run:
        run.cases_dir.mkdir()
        (run.cases_dir / "k.parquet").write_bytes(b"x")
    with RunDirectory.claim(tmp_path, "sweep") as run:
        assert (run.cases_dir / "k.parquet").exists()


def test_plan_and_flight_names_are_file_names(tmp_path: Path):
    run = RunDirectory(tmp_path)
    for bad in ("../escape", "/abs", "a/b", "", "..", "nul\x00"):
        with pytest.raises(RunDirectoryError, match="must be a file name"):
            run.plan_path(bad)
        with pytest.raises(RunDirectoryError, match="must be a file name"):
            run.flight_path(bad)


_HOLDER = """
import sys, time
from mavlink_bridge.run_directory import RunDirectory
with RunDirectory.claim(sys.argv[1], "validate"):
    print("held", flush=True)
    time.sleep(60)
"""


def test_the_lock_refuses_a_second_writer_and_dies_with_its_process(tmp_path: Path):
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(tmp_path)], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RunInUseError, match=rf"uavrelay validate \(pid {holder.pid}\) is writing it now"):
            with RunDirectory.claim(tmp_path, "validate"):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)  # no clean-up runs: the kernel drops the flock
        holder.wait(10)
    deadline = time.monotonic() + 5
    with RunDirectory.claim(tmp_path, "validate") as run:
        assert run.owner() == "validate" and time.monotonic() < deadline


def test_cli_plan_into_a_validate_run_is_one_line_exit_2_and_force_replaces_it(tmp_path: Path,
                                                                                capsys: pytest.CaptureFixture[str]):
    from uavrelay.cli import main

    _fake_run(tmp_path, "validate")
    summary = (tmp_path / "summary.json").read_text()
    assert main(["plan", "--algorithm", "circular", "--out", str(tmp_path), "--no-cache"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "uavrelay validate" in err[0] and "--force" in err[0], err
    assert (tmp_path / "summary.json").read_text() == summary and (tmp_path / "report.md").exists()
    assert main(["plan", "--algorithm", "circular", "--out", str(tmp_path), "--no-cache", "--force"]) == 0
    loaded = json.loads((tmp_path / "summary.json").read_text())
    assert list(loaded["plans"]) == ["circular"]
    assert not (tmp_path / "report.md").exists()  # the old run's report is gone with it: nothing disagrees
    assert RunDirectory(tmp_path).owner() == "plan"


def test_loading_lists_the_layout(tmp_path: Path):
    from planner.circular import circular_plan
    from planner.scenario import load_scenario

    plan = circular_plan(load_scenario("paper"))
    with RunDirectory.claim(tmp_path, "plan") as run:
        run.write_scenario(plan.scenario)
        run.write_plan("circular", plan)
        run.write_plan("algorithm1", plan, primary=True)
    run = RunDirectory(tmp_path).require()
    assert list(run.load_plans()) == ["algorithm1", "circular"]  # Algorithm 1 first
    assert run.trajectory_path.is_file() and run.load_scenario().name == plan.scenario.name
    assert run.flight_logs() == {} and run.mission_file() is None
    with pytest.raises(RunDirectoryError, match="not found"):
        RunDirectory(tmp_path / "nothing").require()


def test_serve_refuses_to_write_over_the_run_it_flies(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    """``serve RUN --out RUN`` (even with --force) would replace the run whose mission it serves."""
    from uavrelay.cli import main

    _fake_run(tmp_path, "validate")
    assert main(["serve", str(tmp_path), "--out", str(tmp_path), "--force", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is RUN_DIR itself" in err[0], err
    assert (tmp_path / "summary.json").is_file() and RunDirectory(tmp_path).owner() == "validate"
