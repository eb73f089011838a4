"""Where independent runs go: one process, a Dask ``LocalCluster`` on this machine, or a
running Dask scheduler elsewhere (the same code either way).

Workers of a remote scheduler need rrps installed (the same version): each task is
shipped as a pickled call into rrps.
"""

from __future__ import annotations

from contextlib import contextmanager

from rrps.errors import BadValue

__all__ = ["MAX_WORKERS", "dask_client"]

#: the most local worker processes a LocalCluster is started with
MAX_WORKERS = 64


@contextmanager
def dask_client(workers: int = 1, scheduler: str | None = None):
    """A ``distributed.Client`` for the duration of the block, or None for one process.

    Parameters
    ----------
    workers : int
        With no scheduler: 1 for one process (None is yielded), more to start a
        LocalCluster of that many single-threaded worker processes (spawned: JAX and
        numba are not fork-safe; their statistical profiler off), closed when the block
        ends.
    scheduler : str, optional
        The address of a running Dask scheduler, ``tcp://host:8786``.

    Returns
    -------
    contextmanager of distributed.Client or None

    Raises
    ------
    rrps.errors.BadValue
        A malformed or unreachable scheduler address, or workers out of range.
    """
    if scheduler is None and workers == 1:
        yield None
        return
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:
        if not (isinstance(scheduler, str) and "://" in scheduler and len(scheduler) < 200):
            raise BadValue("scheduler", scheduler, "a Dask scheduler address, tcp://host:port")
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise BadValue(
                "scheduler", scheduler, f"a running Dask scheduler ({exc!s:.60})"
            ) from None
        with client:
            yield client
        return
    if not (1 <= workers <= MAX_WORKERS):
        raise BadValue("workers", workers, f"1 to {MAX_WORKERS}")
    import dask

    # the dashboard on a free port (":0"): a fixed one (8787) makes a second cluster on the
    # machine warn, and fail where warnings are errors. The workers' statistical profiler
    # (the dashboard's Profile page, sampling every thread's stack each 10 ms) is off: in
    # a profile of the test suite it held a noticeable share of the workers' CPU; on a
    # sweep its cost is below the run-to-run spread (``python benchmarks/bench_cluster.py``)
    with (
        dask.config.set({"distributed.worker.profile.enabled": False}),
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client
