"""The engine that runs uavrelay's independent tasks: dask.distributed behind the standard
:class:`concurrent.futures.Executor` interface (``Client.get_executor()``), so the same code runs
on this machine's cores and on a cluster.

- No address (and no ``$DASK_SCHEDULER_ADDRESS``): a :class:`distributed.LocalCluster` of worker
  processes, one per core (or ``workers``), one thread each (an SCA loop or a JSBSim flight is
  single-threaded; two in one process would only contend for the GIL and the BLAS), scheduler and
  dashboard on 127.0.0.1 only. Worker processes are not daemonic
  (``distributed.worker.daemon = False``): a JSBSim flight runs in a child process of its worker
  (:func:`flight_sim.jsbsim_boundary.run_in_worker`), which a daemonic process may not start. Each
  worker has a memory limit (``memory_limit``, default an equal share of the machine's memory); the
  nanny restarts a worker that dies (a JSBSim abort, the limit), and the scheduler gives the task
  it was running one more try on a fresh worker before it fails it with ``KilledWorker``
  (``distributed.scheduler.allowed-failures = 1``), and a worker is sent only the one task it
  runs (``distributed.scheduler.worker-saturation = 1.0``), so a killed worker loses only its
  task, and a task that kills every worker it runs on is given up after two. The workers die
  with the process that started the cluster, however it ends (SIGKILL too: this module is their
  preload, :func:`dask_setup` calls :func:`planner.parallel.die_with_parent`).
- An address (``tcp://HOST:8786``, or ``$DASK_SCHEDULER_ADDRESS``): a client of that scheduler;
  its workers are whatever the cluster started (README "Sweeps": ``dask scheduler`` /
  ``dask worker``, or dask-jobqueue on Slurm and PBS). They must have uavrelay installed and run
  with ``DASK_DISTRIBUTED__WORKER__DAEMON=False`` for flights.

planner/ never imports this module (nor dask): :func:`planner.parallel.plan_in_parallel` takes any
``Executor``, and uavrelay passes this one.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from concurrent.futures import Executor, Future
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from typing import Any, Iterator

from planner.errors import RunFailure

__all__ = ["SCHEDULER_ENV", "DaskExecutor", "Engine", "EngineError", "dask_executor", "dask_setup"]

#: The environment variable naming an existing scheduler (Dask's own name for it).
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"
#: Tries of a task whose worker died, beyond the first, before it fails with KilledWorker.
ALLOWED_FAILURES = 1


class EngineError(RunFailure):
    """The engine could not start or reach its scheduler; the message says which and how to fix it."""


@dataclass
class Engine:
    """A running engine: the executor to submit to, its client, what it is (for progress lines)
    and the dashboard address (None when there is none)."""

    executor: Any
    client: Any
    description: str
    dashboard_link: str | None
    workers: int


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, run in each LocalCluster worker process as it starts: the worker dies
    when this machine's uavrelay process (its nanny's, which started it) dies, however that ends,
    and leaves a terminal's Ctrl-C to that process (:func:`planner.parallel.die_with_parent`)."""
    import multiprocessing

    from planner.parallel import die_with_parent

    parent = multiprocessing.parent_process()
    die_with_parent(parent.pid if parent is not None else None)
    # A task's error reaches the caller as its exception (a failed row, a one-line error); what the
    # worker would log itself is shutdown chatter when its command stops (a heartbeat to a closed
    # scheduler, with a traceback), which would break the command's one-line rule.
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    if hasattr(signal, "pthread_sigmask"):  # started by a thread that held them (_stop_signals_held)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})


def _dashboard_available() -> bool:
    try:
        import bokeh  # noqa: F401  (the Dask dashboard is drawn with bokeh)
    except ImportError:
        return False
    return True


@contextmanager
def dask_executor(scheduler: str | None = None, *, workers: int | None = None, memory_limit: str | float = "auto",
                  dashboard: bool = False) -> Iterator[Engine]:
    """An :class:`Engine` for the ``with`` block (module docstring); closed, with its cluster, at the end.

    ``scheduler``: an address, else ``$DASK_SCHEDULER_ADDRESS``, else a LocalCluster of ``workers``
    processes (default: one per core). ``dashboard``: serve the Dask dashboard (LocalCluster: on
    127.0.0.1, a free port; it needs bokeh, else ``dashboard_link`` stays None).
    """
    import dask
    from distributed import Client, LocalCluster

    address = scheduler or os.environ.get(SCHEDULER_ENV) or None
    cluster = client = None
    scratch: set[str] = set()  # the scratch directories of workers killed by _stop_workers_now
    dask_log = logging.getLogger("distributed")
    log_level: int | None = None  # Dask's own log level while its workers are killed on purpose
    # worker-saturation 1: a worker holds only the task it runs (with the default 1.1 a one-thread
    # worker is sent a second task to queue, and when the first kills the worker the queued one is
    # counted as having died with it, so it could fail too)
    dask.config.set({"distributed.worker.daemon": False, "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                     "distributed.scheduler.worker-saturation": 1.0})
    try:
        if address is None:
            n = (os.cpu_count() or 1) if workers is None else workers
            if n < 1:
                raise EngineError(f"workers = {n}: expected at least 1 worker process")
            with _stop_signals_held():
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address="127.0.0.1:0",  # its HTTP server: loopback, a free port
                                       preload=[__name__],  # dask_setup below, in every worker process
                                       memory_limit=memory_limit, silence_logs=logging.ERROR)
                client = Client(cluster)
            description = f"a LocalCluster of {n} worker process{'es' if n > 1 else ''}"
        else:
            try:
                client = Client(address, timeout="10s")
            except (OSError, TimeoutError) as exc:
                given = "--scheduler" if scheduler else f"${SCHEDULER_ENV}"
                raise EngineError(f"no Dask scheduler at {address} ({exc}); start one there with 'dask scheduler', "
                                  f"or drop {given} for a LocalCluster on this machine") from None
            n = len(client.scheduler_info().get("workers", {}))
            description = f"the Dask scheduler at {address} ({n} workers now)"
        link = client.dashboard_link if dashboard and _dashboard_available() else None
        engine = Engine(client.get_executor(pure=False), client, description, link, n)
        try:
            yield engine
        except BaseException:  # a failure or a signal (uavrelay.cli.Interrupted): do not wait for running tasks
            if cluster is not None:
                # The workers are killed on purpose: the scheduler's "task marked as failed because
                # 2 workers died" is not an error to print beside the command's own one line.
                log_level = dask_log.level
                dask_log.setLevel(logging.CRITICAL)
                scratch = _stop_workers_now(cluster)
            raise
    finally:
        try:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
                _purge_scratch(scratch)
        finally:
            if log_level is not None:
                dask_log.setLevel(log_level)


@contextmanager
def _stop_signals_held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP while a LocalCluster starts (a second or two): one raised
    half-way through its start leaves nannies Dask can neither use nor close (its exit hook then
    prints a traceback). A signal that came meanwhile is delivered when the block ends, and the
    cluster, now whole, is closed by the usual clean-up. Main thread only (the only one Python
    runs signal handlers in); elsewhere, and without ``pthread_sigmask``, a no-op."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


#: How long a LocalCluster worker is given to stop when the engine's block failed or was
#: interrupted [s] before its nanny kills it (Dask's default, 5 s, waits for the running task).
STOP_NOW_TIMEOUT_S = 0.5


def _stop_workers_now(cluster: Any) -> set[str]:
    """Close every nanny of ``cluster`` with :data:`STOP_NOW_TIMEOUT_S`: a worker busy in a solve
    or a flight is killed instead of finishing it, so an interrupted command stops within a
    second or two; ``cluster.close()`` then finds them closed. Returns the nannies' scratch
    directories, where a killed worker leaves its own (:func:`_purge_scratch`)."""
    import asyncio

    nannies = list(cluster.workers.values())

    async def close_all() -> None:
        await asyncio.gather(*(nanny.close(timeout=STOP_NOW_TIMEOUT_S) for nanny in nannies), return_exceptions=True)

    try:
        cluster.sync(close_all)
    except Exception:  # the cluster is already going down: cluster.close() still runs
        pass
    return {str(nanny.local_directory) for nanny in nannies if getattr(nanny, "local_directory", None)}


def _purge_scratch(directories: set[str]) -> None:
    """Remove the work directories that killed workers left in ``directories`` (Dask's own purge
    of stale worker directories, which the next worker started there would otherwise run)."""
    if not directories:
        return
    try:
        from distributed.diskutils import WorkSpace

        for directory in directories:
            WorkSpace(directory)._purge_leftovers()
    except Exception:  # best effort: a later cluster purges them anyway
        pass


class DaskExecutor(Executor):
    """A :class:`concurrent.futures.Executor` on :func:`dask_executor`'s engine, started at the
    first :meth:`submit` (a command whose every plan comes from the plan cache starts no cluster)
    and closed by :meth:`shutdown` (or the end of a ``with`` block). ``uavrelay figures``,
    ``plan`` and ``validate`` plan on it (:func:`planner.parallel.plan_in_parallel`), as
    ``uavrelay sweep`` runs its cases, so every command uses the one engine.
    """

    def __init__(self, scheduler: str | None = None, *, workers: int | None = None, memory_limit: str | float = "auto") -> None:
        self._options = dict(scheduler=scheduler, workers=workers, memory_limit=memory_limit)
        self._stack: ExitStack | None = None
        self.engine: Engine | None = None

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future:
        if self.engine is None:
            stack = ExitStack()
            opts = dict(self._options)
            self.engine = stack.enter_context(dask_executor(opts.pop("scheduler"), **opts))
            self._stack = stack
        return self.engine.executor.submit(fn, *args, **kwargs)

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        """Close the engine; when the block raised (a failure, Ctrl-C, a signal), its workers are
        stopped at once instead of finishing their tasks (:func:`_stop_workers_now`)."""
        if exc_type is None or self._stack is None:
            self.shutdown(wait=True)
            return False
        stack, engine = self._stack, self.engine
        self._stack, self.engine = None, None
        if engine is not None:
            engine.executor.shutdown(wait=False)
        stack.__exit__(exc_type, exc, tb)
        return False

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if self._stack is not None:
            if self.engine is not None:
                self.engine.executor.shutdown(wait=wait and not cancel_futures)
            self._stack.close()
        self._stack, self.engine = None, None
