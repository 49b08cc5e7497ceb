"""Generated bad values for every option of every subcommand (issue 12's fuzz suite, the CLI part).

tests/test_cli_bad_options.py holds one hand-picked table; here hypothesis generates the values:
numbers outside each option's documented range (and NaN, inf, text that is no number), names and
choices that do not exist, URLs without a scheme, and input files that are missing or hold
random bytes. Every case must be refused the way the README promises: exit status 2, exactly one
line on stderr, no traceback, and nothing written to the working directory or ``--out``.
Each case runs the command line's ``main`` in this process, so an exception that escapes it (the
traceback a user would see) fails the case.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from test_cli_bad_options import BAD, FLAGS, NEEDS, _options, _subparsers

SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

NOT_A_NUMBER = st.sampled_from(["nan", "inf", "-inf", "1e999", "", "x", "1,5", "0x1G", "--", "1e", "½", " "])


def _below(limit: int | float, *, integer: bool) -> st.SearchStrategy[str]:
    nums = st.integers(max_value=int(limit) - 1) if integer else st.floats(max_value=limit, exclude_max=True, allow_nan=False)
    return nums.map(str)


def _above(limit: int | float, *, integer: bool) -> st.SearchStrategy[str]:
    nums = st.integers(min_value=int(limit) + 1) if integer else st.floats(min_value=limit, exclude_min=True, allow_nan=False)
    return nums.map(lambda x: repr(x) if isinstance(x, float) else str(x))


def _wind() -> st.SearchStrategy[str]:
    """Three components, one not finite or all of them 40 m/s or more together (MAX_WIND_MPS)."""
    finite = st.floats(-1e3, 1e3)
    strong = st.tuples(finite, finite, finite).filter(lambda v: math.hypot(*v) >= 40.0)
    bad_one = st.tuples(st.sampled_from(["nan", "inf", "-inf", "x"]), finite, finite)
    return st.one_of(strong, bad_one).map(lambda v: " ".join(str(x) for x in v))


# option -> values it must refuse (documented ranges: README "Reliability", uavrelay/cli.py).
NUMERIC: dict[str, st.SearchStrategy[str]] = {
    "--jobs": st.one_of(NOT_A_NUMBER, _below(1, integer=True)),
    "--workers": st.one_of(NOT_A_NUMBER, _below(1, integer=True)),
    "--iterations": st.one_of(NOT_A_NUMBER, _below(1, integer=True)),
    "--laps": st.one_of(NOT_A_NUMBER, _below(1, integer=True)),
    "--port": st.one_of(NOT_A_NUMBER, _below(0, integer=True), _above(65535, integer=True)),
    "--turbulence-seed": st.one_of(NOT_A_NUMBER, _below(0, integer=True), _above(2**31 - 1, integer=True)),
    "--mass-kg": st.one_of(NOT_A_NUMBER, _below(0.0, integer=False), st.just("0")),
    "--speed": st.one_of(NOT_A_NUMBER, _below(0.0, integer=False), st.just("0")),
    "--duration": st.one_of(NOT_A_NUMBER, _below(0.0, integer=False)),
    "--tolerance-m": st.one_of(NOT_A_NUMBER, _below(0.0, integer=False), st.just("0")),
    "--bank-limit-deg": st.one_of(NOT_A_NUMBER, _below(0.0, integer=False), st.floats(min_value=90.0, max_value=1e300).map(repr)),
    "--wind-ned-mps": _wind(),
}
_NAME_CHARS = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00")
UNKNOWN_NAME = st.text(_NAME_CHARS, min_size=1, max_size=20).filter(
    lambda t: not t.startswith("-") and t.strip() == t and t not in ("paper", "paper_uav", "aerosonde", "small")
    and not Path(t).exists())
NAMES = {"--scenario", "--aircraft", "--algorithm"}
CHOICES = {"--format", "--flavour", "--mode", "--braking"}
URLS = {"--listen", "--upload", "--scheduler"}
# Input files (and directories for serve, view): missing, or a file of random bytes.
FILES = {"trajectory", "source", "--log", "--signing-key", "target", "sweep", "run_dir"}
SUFFIXES = st.sampled_from(["", ".json", ".plan", ".waypoints", ".txt", ".tlog", ".parquet", ".toml", ".rrd", ".key"])


def _value_strategy(option: str) -> st.SearchStrategy[tuple[str, bytes | None]]:
    """(value, bytes to write to the file the value names or None)."""
    if option in NUMERIC:
        return NUMERIC[option].map(lambda v: (v, None))
    if option in NAMES:
        return UNKNOWN_NAME.map(lambda v: (v, None))
    if option in CHOICES:
        return UNKNOWN_NAME.map(lambda v: (v, None))
    if option in URLS:
        return st.text(_NAME_CHARS, min_size=1, max_size=30).filter(
            lambda t: ":" not in t and not t.startswith("-") and t.strip() == t).map(lambda v: (v, None))
    if option in FILES:
        missing = st.tuples(st.just("missing"), SUFFIXES).map(lambda t: (f"{{tmp}}/{t[0]}{t[1]}", None))
        # "{[" first: never a valid JSON, TOML, mission, key or log file, whatever follows (an empty
        # file is a valid sweep: one case of the defaults)
        garbage = st.tuples(SUFFIXES, st.binary(max_size=300)).map(lambda t: (f"{{tmp}}/garbage{t[0]}", b"{[" + t[1]))
        if option in ("run_dir",):
            return missing
        return st.one_of(missing, garbage)
    raise AssertionError(f"no generator for {option}")


def _generated_cases():
    for command, sp in _subparsers().items():
        for option in _options(sp):
            if option in FLAGS or option == "--out":
                continue  # flags take no value; --out is the hand-written table's (a file where a directory goes)
            yield pytest.param(command, option, id=f"{command} {option}")


def test_every_value_taking_option_has_a_generator():
    for command, sp in _subparsers().items():
        for option in _options(sp):
            if option not in FLAGS and option != "--out":
                assert option in BAD[command], (command, option)
                _value_strategy(option)


@pytest.mark.parametrize(("command", "option"), list(_generated_cases()))
def test_generated_bad_values_are_one_line_and_exit_2(command: str, option: str, tmp_path_factory: pytest.TempPathFactory,
                                                      capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch):
    from uavrelay.cli import main

    inputs = tmp_path_factory.mktemp("inputs")
    valid_plan = inputs / "plan.json"
    from planner.circular import circular_plan
    from planner.scenario import load_scenario

    circular_plan(load_scenario("paper")).save(valid_plan)
    (inputs / "empty_dir").mkdir()
    fills = {"{plan}": str(valid_plan), "{dir}": str(inputs / "empty_dir")}

    @SETTINGS
    @given(case=_value_strategy(option))
    def check(case: tuple[str, bytes | None]) -> None:
        value, content = case
        work = tmp_path_factory.mktemp("work")
        monkeypatch.chdir(work)  # a default output directory (runs/...) would land here
        value = value.replace("{tmp}", str(work / "in"))
        if content is not None:
            (work / "in").mkdir(exist_ok=True)
            Path(value).write_bytes(content)
        out = work / "out"
        args = [command]
        needed = [fills[a] for a in NEEDS.get(command, [])]
        if option.startswith("--"):
            args += needed + [option, *value.split(" ")] if option == "--wind-ned-mps" else needed + [option, value]
        else:
            args += [value]
        if "--out" in BAD[command]:
            args += ["--out", str(out)]
        capsys.readouterr()
        try:
            code = main(args)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if line.strip()]
        assert code == 2, (args, code, err)
        assert len(lines) == 1 and "Traceback" not in err, (args, err)
        written = sorted(str(p.relative_to(work)) for p in work.rglob("*") if not str(p.relative_to(work)).startswith("in"))
        assert written == [], (args, written)

    check()
