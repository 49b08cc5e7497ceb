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
  task, and a task that kills every worker it runs on is given up after two.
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
from concurrent.futures import Executor, Future
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from typing import Any, Iterator

from planner.errors import RunFailure

__all__ = ["SCHEDULER_ENV", "DaskExecutor", "Engine", "EngineError", "dask_executor"]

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
    cluster = None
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
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0",  # its HTTP server: loopback, a free port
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
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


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

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if self._stack is not None:
            if self.engine is not None:
                self.engine.executor.shutdown(wait=wait and not cancel_futures)
            self._stack.close()
        self._stack, self.engine = None, None
