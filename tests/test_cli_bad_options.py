"""Every subcommand with a bad value for each of its options: one line on stderr, exit status 2,
no exception, nothing written to ``--out`` (CONTRACT.md "Command line"; issue 9's bad-option test).

The table below names bad values for every option the parser has; a test checks that it covers
all of them, so an option added without a case here fails the suite. Values are rejected before
any work starts; each case runs the command line's ``main`` in this process (an exception that
escaped it would be the traceback a user sees, and fails the case).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from uavrelay.cli import _parser

MISSING = "/nonexistent/uavrelay-input"

# command -> option (or positional dest) -> bad values. "{plan}" is a valid trajectory file,
# "{file}" an existing regular file (bad where a directory is expected), "{dir}" a directory.
BAD: dict[str, dict[str, list[str]]] = {
    "plan": {"--scenario": [MISSING], "--algorithm": ["no_such_algorithm"], "--out": ["{file}"],
             "--jobs": ["0", "-1", "two"], "--no-cache": [], "--force": []},
    "identify": {"--aircraft": ["no_such_plane", "../paper_uav"], "--log": [MISSING], "--mass-kg": ["0", "-1", "nan", "inf"],
                 "--out": ["{dir}"]},
    "mission": {"trajectory": [MISSING, "{file}"], "--format": ["kml"], "--flavour": ["inav"], "--out": ["{dir}"],
                "--upload": ["nonsense:nowhere"], "--takeoff": [], "--no-loop": [], "--aircraft": ["no_such_plane"],
                "--bank-limit-deg": ["0", "-5", "95", "nan"], "--tolerance-m": ["0", "-1", "nan", "inf"],
                "--allow-deviation": [], "--signing-key": [MISSING]},
    "serve": {"run_dir": [MISSING], "--aircraft": ["no_such_plane"], "--listen": ["nonsense:nowhere", "udpin:127.0.0.1:99999"],
              "--speed": ["0", "-1", "inf", "nan"], "--duration": ["-1", "nan", "inf"], "--out": ["{file}"],
              "--wind-ned-mps": ["nan 0 0", "0 500 0"], "--replay": [], "--signing-key": [MISSING], "--force": []},
    "view": {"target": [MISSING, "{file}"], "--web": [], "--port": ["-1", "65536", "x"]},
    "sweep": {"sweep": [MISSING, "{file}"], "--scheduler": ["nonsense"], "--workers": ["0", "-1"], "--out": ["{file}"],
              "--dashboard": [], "--no-cache": [], "--force": []},
    "figures": {"--scenario": [MISSING], "--jobs": ["0", "x"], "--out": ["{file}"], "--force": []},
    "validate": {"--scenario": [MISSING], "--aircraft": ["no_such_plane"], "--out": ["{file}"],
                 "--wind-ned-mps": ["nan 0 0", "0 inf 0", "0 500 0"], "--turbulence-seed": ["-1", "4294967297"],
                 "--jobs": ["0"], "--no-cache": [], "--force": []},
    "calibrate": {"--scenario": [MISSING], "--aircraft": ["no_such_plane"], "--iterations": ["0", "-2"],
                  "--mode": ["hover"], "--out": ["{file}"], "--wind-ned-mps": ["nan 0 0"], "--turbulence-seed": ["-1"],
                  "--force": []},
    "fly": {"source": [MISSING], "--aircraft": ["no_such_plane"], "--mode": ["hover"], "--scenario": [MISSING],
            "--laps": ["0", "-1"], "--braking": ["anchor"], "--out": ["{file}"], "--wind-ned-mps": ["nan 0 0"],
            "--turbulence-seed": ["-1", "4294967297"], "--force": []},
}
# Positional arguments a case needs besides the one it breaks.
NEEDS = {"mission": ["{plan}"], "serve": ["{dir}"], "view": ["{dir}"], "fly": ["{plan}"]}
# Flags (no value): nothing to break.
FLAGS = {"--no-cache", "--takeoff", "--no-loop", "--web", "--allow-deviation", "--replay", "--dashboard", "--force"}


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _options(sp: argparse.ArgumentParser) -> list[str]:
    return [a.option_strings[0] if a.option_strings else a.dest for a in sp._actions
            if not isinstance(a, argparse._HelpAction) and a.dest != "rest"]


def test_the_table_covers_every_option_of_every_subcommand():
    for name, sp in _subparsers().items():
        assert name in BAD, f"no bad-value cases for 'uavrelay {name}'"
        missing = [o for o in _options(sp) if o not in BAD[name]]
        assert not missing, f"'uavrelay {name}': no bad-value cases for {missing}"
        flags_without_cases = [o for o, v in BAD[name].items() if not v and o not in FLAGS]
        assert not flags_without_cases, f"'uavrelay {name}': options without bad values: {flags_without_cases}"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """A valid plan file (the circular baseline, planned once), a regular file and a directory."""
    from planner.circular import circular_plan
    from planner.scenario import load_scenario

    d = tmp_path_factory.mktemp("inputs")
    plan = d / "circular.json"
    circular_plan(load_scenario("paper")).save(plan)
    regular = d / "regular.txt"
    regular.write_text("not what was asked for\n")
    (d / "empty_dir").mkdir()
    return {"{plan}": str(plan), "{file}": str(regular), "{dir}": str(d / "empty_dir")}


def _cases():
    for command, options in BAD.items():
        for option, values in options.items():
            for value in values:
                yield pytest.param(command, option, value, id=f"{command} {option} {value}")


def _fill(text: str, inputs: dict[str, str]) -> str:
    for key, path in inputs.items():
        text = text.replace(key, path)
    return text


@pytest.mark.parametrize(("command", "option", "value"), list(_cases()))
def test_bad_value_is_one_line_and_exit_2(command: str, option: str, value: str, inputs: dict[str, str], tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch):
    """The real command line (uavrelay.cli.main) in this process: every case is refused before work starts."""
    from uavrelay.cli import main

    monkeypatch.chdir(tmp_path)  # a default output directory (runs/...) would land here
    out = tmp_path / "out"
    args = [command]
    needed = [_fill(a, inputs) for a in NEEDS.get(command, [])]
    if not option.startswith("--"):
        args += [_fill(value, inputs)]
    else:
        args += needed + [option, *_fill(value, inputs).split(" ")]
    if option != "--out" and "--out" in BAD[command]:
        args += ["--out", str(out)]
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, (args, code, err[-1500:])
    assert len(lines) == 1, (args, err)
    assert lines[0].startswith(f"uavrelay {command}: error: "), lines[0]
    assert not out.exists(), f"{args}: wrote {sorted(p.name for p in out.rglob('*'))}"
    assert not (tmp_path / "runs").exists(), f"{args}: wrote runs/"
