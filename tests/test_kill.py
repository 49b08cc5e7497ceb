"""Process hygiene (issue 12): SIGKILL, SIGINT and SIGTERM at seeded random points of a real
``uavrelay validate`` (Clarabel planning on the Dask workers, JSBSim flights in their worker
processes) leave no process of the run and no temporary file; SIGINT and SIGTERM stop it
within seconds with one line and exit 128 + the signal; a rerun into the same directory works.

Each run gets its own session (``start_new_session``), so every process it starts is found in
/proc by its session id (and by its parent chain, recorded while the run goes), and its own
temporary directory (``TMPDIR``), so anything it leaves there is its own.
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

#: The smallest scenario validate plans and flies end to end here (the out-and-back baseline
#: needs a horizon of at least 83 s at these legs): one airframe, 7 plans, 14 flights.
SCENARIO = 'preset = "paper"\nname = "kill"\n[mission]\nslots = 24\nhorizon_s = 90.0\n'
SEED = 12
STOP_S = 10.0       # SIGINT/SIGTERM: the command has exited within this [s] (about 1-2 s measured)
GONE_S = 10.0       # after the command exited, every process it started is gone within this [s]
PHASE_S = 240.0     # the point to signal at is reached within this [s] (planning on a loaded CI machine)
FLIGHT_DONE = re.compile(r"^done \S+-paper_uav-(tracking|mission):", re.M)
NOISE = ("Traceback", "Exception", "Warning:", "ERROR", "leaked")


@dataclass(frozen=True)
class Lab:
    scenario: Path
    out: Path
    tmp: Path
    env: dict


@dataclass(frozen=True)
class Outcome:
    what: str
    returncode: int
    stop_s: float           # signal to exit of the command [s]
    stderr: str
    stderr_at_signal: int   # characters of stderr written before the signal
    processes: int          # processes of the run seen besides the command itself
    left: list[str]         # processes still alive GONE_S after the exit
    temporary: list[str]    # what the run left in its TMPDIR


def _proc_table() -> dict[tuple[int, int], tuple[str, int, int]]:
    """(pid, start time) -> (state, ppid, session) of every process in /proc."""
    table = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # fields 3.. of proc(5): state, ppid, pgrp, session, ...
        table[(int(name), int(fields[19]))] = (fields[0], int(fields[1]), int(fields[3]))
    return table


def _members(root: int, known: set[tuple[int, int]]) -> set[tuple[int, int]]:
    """The processes of the run started as ``root``: its session, and the descendants of it and of
    ``known`` by their parent pids (a worker that left the session would still be found)."""
    table = _proc_table()
    found = {key for key, (_, _, sid) in table.items() if sid == root}
    pids = {root} | {pid for pid, _ in known | found}
    grew = True
    while grew:
        new = {key for key, (_, ppid, _) in table.items() if ppid in pids and key not in found}
        found |= new
        pids |= {pid for pid, _ in new}
        grew = bool(new)
    return found


def _alive(keys: set[tuple[int, int]]) -> list[str]:
    table = _proc_table()
    return [f"pid {pid} ({table[(pid, start)][0]})" for pid, start in keys
            if (pid, start) in table and table[(pid, start)][0] not in "ZX"]  # a zombie is dead, waiting for init


def _temporary(lab: Lab) -> list[str]:
    """What a run left in its TMPDIR: everything but Dask's shared scratch directory and its locks
    (a worker's own directory in it counts)."""
    left = []
    for path in sorted(lab.tmp.iterdir()):
        if path.name == "dask-scratch-space":
            left += [f"dask-scratch-space/{p.name}" for p in sorted(path.iterdir()) if not p.name.endswith(".lock")]
        else:
            left.append(path.name)
    return left


def _start(lab: Lab, err: Path) -> subprocess.Popen:
    with err.open("w") as stderr:
        return subprocess.Popen([sys.executable, "-m", "uavrelay", "validate", "--scenario", str(lab.scenario),
                                 "--aircraft", "paper_uav", "--out", str(lab.out)],
                                stdout=subprocess.DEVNULL, stderr=stderr, env=lab.env, start_new_session=True)


def _signal_at(lab: Lab, what: str, sig: int, ready, delay_s: float, *, group: bool = False) -> Outcome:
    """Start validate, wait until ``ready(stderr, processes)``, wait ``delay_s``, send ``sig`` (to its
    process group with ``group``: a terminal's Ctrl-C), then watch it and its processes end."""
    err = lab.tmp.parent / f"{what}.stderr"
    proc = _start(lab, err)
    seen: set[tuple[int, int]] = set()
    deadline = time.monotonic() + PHASE_S
    try:
        while True:
            seen |= _members(proc.pid, seen)
            assert proc.poll() is None, f"{what}: validate ended (status {proc.returncode}) before the point to signal at:\n{err.read_text()[-2000:]}"
            if ready(err.read_text(), seen):
                break
            assert time.monotonic() < deadline, f"{what}: the point to signal at was not reached in {PHASE_S:.0f} s"
            time.sleep(0.05)
        end = time.monotonic() + delay_s
        while time.monotonic() < end:
            seen |= _members(proc.pid, seen)
            time.sleep(0.05)
        seen |= _members(proc.pid, seen)
        at = len(err.read_text())
        sent = time.monotonic()
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        try:
            proc.wait(timeout=60.0)
        except subprocess.TimeoutExpired:
            pass
        stop_s = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    seen.discard(next((k for k in seen if k[0] == proc.pid), None))
    end = time.monotonic() + GONE_S
    while _alive(seen) and time.monotonic() < end:
        time.sleep(0.1)
    left = _alive(seen)
    for pid in (int(p.split()[1]) for p in left):  # never leave them running, whatever the test says
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return Outcome(what, proc.returncode, stop_s, err.read_text(), at, len(seen), left, _temporary(lab))


def _planning(rng: random.Random):
    """Planning: the bound is out and both Dask workers are up, then 0-2 s into their solves."""
    def ready(text: str, seen: set) -> bool:
        # running: the command, its two workers and multiprocessing's resource tracker
        return "bound:" in text and len(_alive(seen)) >= 4
    return ready, rng.uniform(0.0, 2.0)


def _flying(rng: random.Random):
    """Flying: after the k-th of the 14 flights (k in 1..4), 0.1-0.8 s into the next one."""
    k = rng.randint(1, 4)

    def ready(text: str, seen: set) -> bool:
        return len(FLIGHT_DONE.findall(text)) >= k
    return ready, rng.uniform(0.1, 0.8)


def _rerun(lab: Lab) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uavrelay", "validate", "--scenario", str(lab.scenario),
                           "--aircraft", "paper_uav", "--out", str(lab.out)],
                          capture_output=True, text=True, env=lab.env, timeout=900)


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Lab:
    root = tmp_path_factory.mktemp("kill")
    (root / "tmp").mkdir()
    scenario = root / "kill.toml"
    scenario.write_text(SCENARIO)
    env = dict(os.environ, TMPDIR=str(root / "tmp"), UAVRELAY_CACHE_DIR=str(root / "cache"))
    return Lab(scenario, root / "run", root / "tmp", env)


@pytest.fixture(scope="module")
def runs(lab: Lab) -> dict[str, object]:
    """The whole sequence, in order: signals while planning (empty plan cache), a rerun to the end
    (it fills the cache), signals while flying (plans from the cache), a last rerun. SIGINT and
    SIGTERM go to the command alone or (``group``, as a terminal's Ctrl-C or a service manager's
    stop) to every process of it."""
    rng = random.Random(SEED)
    done: dict[str, object] = {}
    done["SIGKILL planning"] = _signal_at(lab, "sigkill-planning", signal.SIGKILL, *_planning(rng))
    done["SIGINT planning"] = _signal_at(lab, "sigint-planning", signal.SIGINT, *_planning(rng))
    done["SIGTERM planning"] = _signal_at(lab, "sigterm-planning", signal.SIGTERM, *_planning(rng), group=True)
    done["rerun"] = _rerun(lab)
    done["rerun temporary"] = _temporary(lab)
    done["SIGTERM flying"] = _signal_at(lab, "sigterm-flying", signal.SIGTERM, *_flying(rng))
    done["SIGINT flying"] = _signal_at(lab, "sigint-flying", signal.SIGINT, *_flying(rng), group=True)
    done["SIGKILL flying"] = _signal_at(lab, "sigkill-flying", signal.SIGKILL, *_flying(rng))
    done["last rerun"] = _rerun(lab)
    done["last rerun temporary"] = _temporary(lab)
    return done


def _outcomes(runs: dict[str, object]) -> list[Outcome]:
    return [o for o in runs.values() if isinstance(o, Outcome)]


@pytest.mark.slow
def test_no_process_outlives_a_signalled_run(runs) -> None:
    for o in _outcomes(runs):
        assert o.processes >= 1, f"{o.what}: no worker process was seen, so nothing was tested"
        assert not o.left, f"{o.what}: still running {GONE_S:.0f} s after the command exited: {o.left}"


@pytest.mark.slow
def test_no_temporary_file_is_left(runs, lab: Lab) -> None:
    for o in _outcomes(runs):
        if o.returncode == -signal.SIGKILL:
            # a SIGKILLed Dask worker cannot remove its scratch directory; the next cluster purges it
            assert not [t for t in o.temporary if not t.startswith("dask-scratch-space/")], (o.what, o.temporary)
        else:
            assert not o.temporary, (o.what, o.temporary)
    assert not runs["rerun temporary"] and not runs["last rerun temporary"], runs
    assert not list(lab.out.rglob("*.tmp")), list(lab.out.rglob("*.tmp"))


@pytest.mark.slow
@pytest.mark.parametrize("what", ["SIGINT planning", "SIGTERM planning", "SIGTERM flying", "SIGINT flying"])
def test_interrupt_is_one_line_and_exit_128_plus_signal(runs, what: str) -> None:
    o = runs[what]
    name = what.split()[0]
    assert o.returncode == 128 + signal.Signals[name].value, (o.returncode, o.stderr[-2000:])
    assert o.stop_s <= STOP_S, f"{what}: took {o.stop_s:.1f} s to stop"
    after = o.stderr[o.stderr_at_signal:]
    assert after.strip().splitlines()[-1] == f"uavrelay validate: interrupted ({name})", after
    assert o.stderr.count("interrupted") == 1, after
    assert not [w for w in NOISE if w in after], after
    assert "Traceback" not in o.stderr


@pytest.mark.slow
def test_sigkill_ends_the_command_and_its_workers(runs) -> None:
    for what in ("SIGKILL planning", "SIGKILL flying"):
        assert runs[what].returncode == -signal.SIGKILL, runs[what]


@pytest.mark.slow
@pytest.mark.parametrize("what", ["rerun", "last rerun"])
def test_a_rerun_into_the_same_directory_works(runs, lab: Lab, what: str) -> None:
    proc = runs[what]
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    summary = json.loads((lab.out / "summary.json").read_text())
    assert len(summary["plans"]) == 7 and len(summary["flights"]) == 14


def _free_port_pair() -> int:
    import socket

    for _ in range(50):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        if port < 65535:
            with socket.socket() as a, socket.socket() as b:
                try:
                    a.bind(("127.0.0.1", port))
                    b.bind(("127.0.0.1", port + 1))
                    return port
                except OSError:
                    continue
    raise AssertionError("no two free neighbouring ports on 127.0.0.1")


@pytest.mark.slow
def test_sigkill_of_view_takes_its_viewer_along(runs, lab: Lab) -> None:
    """``uavrelay view --web`` runs the Rerun viewer in its own session; SIGKILL of uavrelay stops it."""
    import select

    proc = subprocess.Popen([sys.executable, "-m", "uavrelay", "view", "--web", "--port", str(_free_port_pair()),
                             str(lab.out / "recording.rrd")], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            env=dict(lab.env, DISPLAY="", WAYLAND_DISPLAY=""), text=True, start_new_session=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60.0)
        line = proc.stdout.readline() if ready else ""
        assert line.startswith("Rerun web viewer:"), line
        viewer = _members(proc.pid, set())
        assert viewer, "no viewer process found"
    finally:
        proc.kill()
        proc.wait()
    end = time.monotonic() + GONE_S
    while _alive(viewer) and time.monotonic() < end:
        time.sleep(0.1)
    left = _alive(viewer)
    for pid in (int(p.split()[1]) for p in left):
        os.kill(pid, signal.SIGKILL)
    assert not left, f"the viewer outlived uavrelay view by {GONE_S:.0f} s: {left}"


def test_a_killed_writers_temporary_file_goes_with_the_next_write(tmp_path: Path) -> None:
    """A writer SIGKILLed inside an atomic write leaves its temporary file; the next atomic write
    into that directory removes it, and keeps a live writer's."""
    from planner.files import atomic_write_text

    target = tmp_path / "summary.json"
    code = ("import os, signal, sys\nfrom planner.files import atomic_path\n"
            "with atomic_path(sys.argv[1]) as tmp:\n    tmp.write_text('half')\n    os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(target)], timeout=60)
    assert proc.returncode == -signal.SIGKILL
    stale = [p.name for p in tmp_path.iterdir()]
    assert len(stale) == 1 and stale[0].startswith(".summary.json.") and stale[0].endswith(".tmp"), stale
    live = tmp_path / f".flight.parquet.{os.getppid()}.abcd1234.tmp"  # a running process is writing it
    live.write_text("")
    atomic_write_text(tmp_path / "report.md", "x")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, "report.md"])



def _signal_and_wait(proc: subprocess.Popen, sig: int, timeout_s: float) -> float:
    """Send ``sig`` to ``proc`` and wait for it to end; the seconds that took."""
    sent = time.monotonic()
    proc.send_signal(sig)
    proc.wait(timeout=timeout_s)
    return time.monotonic() - sent


def _reap(proc: subprocess.Popen) -> None:
    """Kill ``proc`` if it still runs (a failed test leaves no process behind)."""
    if proc.poll() is None:
        proc.kill()
        proc.wait()

FINALIZER_RUN = """
import sys, time
from uavrelay import cli

def busy(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass

class Finalized:
    def __del__(self):
        busy(0.3)   # a signal raised in here would be printed and dropped by Python

def work(args):
    print("ready", file=sys.stderr, flush=True)
    for _ in range(100):
        Finalized()
        busy(0.1)
    print("not stopped", file=sys.stderr)
    return 0

cli._cmd_validate = work
sys.exit(cli.main(["validate"]))
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_finalizer_still_stops_the_command(tmp_path: Path, sig: int) -> None:
    """Python drops an exception raised in a ``__del__``; the CLI raises the signal's just after
    the finalizer instead, so the command stops with its one line, well before STOP_DEADLINE_S."""
    import select

    proc = subprocess.Popen([sys.executable, "-c", FINALIZER_RUN], stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        ready, _, _ = select.select([proc.stderr], [], [], 60.0)
        assert ready and proc.stderr.readline().strip() == "ready"
        time.sleep(1.0)
        stop_s = _signal_and_wait(proc, sig, 30.0)
    finally:
        _reap(proc)
    err = proc.stderr.read()
    assert proc.returncode == 128 + sig, err
    assert err.strip().splitlines() == [f"uavrelay validate: interrupted ({signal.Signals(sig).name})"], err
    assert stop_s < 2.0, stop_s


SLOW_PLANS = """
import sys, time
sys.path.insert(0, sys.argv[1])
from slow_plan import slow
from planner.parallel import plan_in_parallel

if __name__ == "__main__":
    print("ready", file=sys.stderr, flush=True)
    try:
        for _ in plan_in_parallel({"a": (slow, None), "b": (slow, None)}, jobs=2):
            pass
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr, flush=True)
"""


def test_an_interrupted_planning_pool_does_not_wait_for_its_running_plans(tmp_path: Path) -> None:
    """plan_in_parallel's own process pool (the Python API's, without an executor): Ctrl-C kills
    the running plans instead of letting the interpreter's exit wait for them (57 s here before)."""
    import select

    (tmp_path / "slow_plan.py").write_text("import time\n\ndef slow(scenario):\n    time.sleep(60.0)\n")
    script = tmp_path / "plans.py"
    script.write_text(SLOW_PLANS)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    workers: set[tuple[int, int]] = set()
    try:
        ready, _, _ = select.select([proc.stderr], [], [], 60.0)
        assert ready and proc.stderr.readline().strip() == "ready"
        end = time.monotonic() + 60.0
        while len(workers) < 3 and time.monotonic() < end:  # two workers and the resource tracker
            workers |= _members(proc.pid, workers)
            time.sleep(0.05)
        time.sleep(1.0)
        workers |= _members(proc.pid, workers)
        stop_s = _signal_and_wait(proc, signal.SIGINT, 90.0)
    finally:
        _reap(proc)
    assert proc.stderr.read().strip() == "interrupted"
    assert stop_s < 5.0, stop_s
    end = time.monotonic() + GONE_S
    while _alive(workers) and time.monotonic() < end:
        time.sleep(0.1)
    assert len(workers) >= 3 and not _alive(workers), (workers, _alive(workers))
