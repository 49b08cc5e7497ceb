"""The command line's edges: bad input is one clear line on stderr and a non-zero exit."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uavrelay", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.mark.parametrize(
    ("toml", "field"),
    [
        ('preset = "paper"\n[uav]\nv_min_mps = 120.0\n', "uav.v_min_mps"),
        ('preset = "paper"\n[uav]\naltitude_ft = 300.0\n', "uav.altitude_ft"),
        ('preset = "paper"\n[power]\nuav_avg_W = 2.0\n', "power.uav_avg_W"),
        ('preset = "paper"\n[mission]\nslots = 0\n', "mission.slots"),
        ('preset = "paper"\n[uav]\nmass_kg = nan\n', "mass_kg"),
        ('preset = "paper"\n[[adversary]]\ncenter_m = [10.0, 0.0]\nradius_m = 20.0\n', "adversary[0].radius_m"),
        ('preset = "paper"\n[uav\n', "not valid TOML"),
    ],
)
def test_bad_scenario_is_one_line_and_exit_2(tmp_path: Path, toml: str, field: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    out = tmp_path / "run"
    proc = run_cli("plan", "--scenario", str(path), "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert field in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists(), "nothing is written for a scenario that fails validation"


def test_unknown_preset(tmp_path: Path) -> None:
    proc = run_cli("plan", "--scenario", "no-such-preset", "--out", str(tmp_path / "x"))
    assert proc.returncode == 2
    assert "neither a preset" in proc.stderr


def test_unknown_algorithm(tmp_path: Path) -> None:
    proc = run_cli("plan", "--algorithm", "gradient_magic", "--out", str(tmp_path / "x"))
    assert proc.returncode == 2
    assert "unknown algorithm 'gradient_magic'" in proc.stderr


def test_every_command_has_help() -> None:
    for command in ("plan", "validate", "fly", "identify", "mission", "serve", "view", "figures", "sweep"):
        proc = run_cli(command, "--help")
        assert proc.returncode == 0, (command, proc.stderr)
        assert "usage: uavrelay" in proc.stdout
