"""Independent optimisations in worker processes (the machine's cores are the only speed-up
an SCA loop of sequential convex solves can get)."""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import time
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Callable, Iterator, Mapping

from .scenario import Scenario
from .trajectory import Trajectory
from .errors import InputError, RunFailure

__all__ = ["PlanFn", "die_with_parent", "plan_in_parallel"]

PlanFn = Callable[[Scenario], Trajectory]

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_ORPHAN_POLL_S = 0.5


def die_with_parent(parent_pid: int | None = None, *, sig: int = signal.SIGKILL, parent_handles_signals: bool = True) -> None:
    """Call first thing in a worker process: it then dies when the process that started it dies,
    however that one ends (SIGKILL included), so no worker outlives the command.

    Linux: ``prctl(PR_SET_PDEATHSIG, sig)`` (the kernel sends ``sig``, default SIGKILL, when the
    thread that started this process ends; every starter here keeps that thread until the worker
    is reaped; it survives ``exec``, so a ``preexec_fn`` can give it to a program).
    The parent may have died before that call: ``parent_pid``, the pid that started this
    process, is then compared with :func:`os.getppid` and the worker exits at once if they
    differ (None: not checked, for a worker whose parent is a fork server). Elsewhere a daemon
    thread polls :func:`os.getppid` every 0.5 s. ``parent_handles_signals``: SIGINT, SIGTERM and
    SIGHUP are ignored here. A terminal's Ctrl-C, or a service manager's stop, reaches the whole
    process group; the parent decides what it means and stops its workers (or they die with
    it), so a worker neither reports a KeyboardInterrupt of its own nor dies first and is
    reported as a failed task.
    """
    if parent_handles_signals:
        for stop in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(stop, signal.SIG_IGN)
    armed = False
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            armed = ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if parent_pid is None:
        parent_pid = os.getppid()
    elif os.getppid() != parent_pid:  # the parent is already gone (this process was re-parented)
        os._exit(1)
    if not armed:
        def watch() -> None:
            while os.getppid() == parent_pid:
                time.sleep(_ORPHAN_POLL_S)
            os._exit(1)

        threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def plan_in_parallel(tasks: Mapping[str, tuple[PlanFn, Scenario]], jobs: int = 1, *,
                     executor: Executor | None = None) -> Iterator[tuple[str, Trajectory]]:
    """Run ``fn(scenario)`` for every ``key -> (fn, scenario)``; yield ``(key, plan)`` as each finishes.

    ``executor``: any :class:`concurrent.futures.Executor` to submit the tasks to (uavrelay passes
    its Dask engine's, :mod:`uavrelay.engine`; the planner imports no engine); ``jobs`` is then
    not used, every ``fn`` must be picklable for it, and one plan's exception cancels the
    others' futures and propagates. Without one:
    ``jobs = 1`` (or a single task) plans in this process, in order. Otherwise ``jobs`` worker
    processes are started with the ``spawn`` method (no forked solver, viewer or progress
    threads), so every ``fn`` must be picklable: a module-level function. A worker that dies
    (spawned workers re-import the main module: run from a file or the ``uavrelay`` command, not
    from stdin) is a RuntimeError; one plan's exception cancels the others and propagates. The
    workers die with this process, whatever ends it (:func:`die_with_parent`).
    """
    if executor is not None:
        futures = {executor.submit(fn, scenario): key for key, (fn, scenario) in tasks.items()}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:  # one plan failed or Ctrl-C: the others are not waited for
            for fut in futures:
                fut.cancel()
            raise
        return
    if jobs < 1:
        raise InputError(f"plan_in_parallel: jobs = {jobs}, expected >= 1")
    if jobs == 1 or len(tasks) <= 1:
        for key, (fn, scenario) in tasks.items():
            yield key, fn(scenario)
        return
    for key, (fn, _) in tasks.items():
        try:
            pickle.dumps(fn)
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            raise InputError(f"plan_in_parallel: the function for '{key}' ({fn!r}) cannot be sent to worker "
                             f"processes ({exc}); pass a module-level function or use jobs=1") from None
    with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=get_context("spawn"),
                             initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(fn, scenario): key for key, (fn, scenario) in tasks.items()}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BrokenProcessPool as exc:
            pool.shutdown(wait=False, cancel_futures=True)
            raise RunFailure(f"a planning worker process died ({exc}); spawned workers re-import the main "
                               "module, so run from a file or the uavrelay command, not from stdin, or use one job") from None
        except BaseException:  # one plan failed or Ctrl-C: do not wait for the others
            _kill_workers(pool)
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """Kill ``pool``'s worker processes: ``shutdown(wait=False)`` alone lets each finish its
    running plan, and the interpreter's exit then waits for them (minutes for a long SCA loop)."""
    kill = getattr(pool, "kill_workers", None)  # Python 3.14
    if kill is not None:
        kill()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.kill()
        except (OSError, ValueError):  # already gone
            pass
