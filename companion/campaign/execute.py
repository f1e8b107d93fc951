"""Flying a list of runs: local worker processes (``--workers N``, every core by default) or
a Dask cluster (``--scheduler tcp://HOST:8786``; dask is imported only then). Each finished
run's row goes to ``on_row`` as it comes back, in completion order. When a worker dies
(killed, out of memory) the runs in flight are flown again by new workers, and one that was
in flight at two such deaths is recorded as failed; a run never stops the campaign.
"""

from __future__ import annotations

import itertools
import os
import signal
from collections.abc import Callable, Iterable, Iterator

from companion.campaign.flight import failure_row, fly_row
from companion.campaign.plan import RunSpec

IN_FLIGHT_PER_WORKER = 2  # queued per worker: enough to keep it busy, little lost on a kill
CONNECT_TIMEOUT_S = 15.0  # to reach a Dask scheduler


def default_workers() -> int:
    """Every core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _quiet_worker() -> None:
    """A worker ignores Ctrl-C (the campaign's process stops the pool: the runs in flight
    are lost, nothing else) and loads the simulator once, before its first run."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import companion.tools.sim  # noqa: F401


class WorkersFailed(OSError):
    """The worker processes died before any run came back: nothing to do with a run."""


def _fly_on(pool, queue: Iterator[RunSpec], on_row: Callable[[dict], None],
            in_flight: int, first: bool) -> list[RunSpec] | None:
    """Fly runs from ``queue`` on ``pool`` until it is empty (None), or until the pool
    breaks (a worker died): then the runs that were in flight, not recorded. The ``first``
    pool breaking before any run came back raises WorkersFailed."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    pending: dict = {}

    def submit_next() -> None:
        run = next(queue, None)
        if run is not None:
            pending[pool.submit(fly_row, run)] = run

    for _ in range(in_flight):
        submit_next()
    came_back = 0
    while pending:
        done, _ = wait(pending, return_when=FIRST_COMPLETED)
        lost = []
        for future in done:
            run = pending.pop(future)
            try:
                row = future.result()
            except BrokenProcessPool:
                lost.append(run)
                continue
            except Exception as exc:  # e.g. a result that would not pickle
                row = failure_row(run, f"error: {type(exc).__name__}: {exc}")
            came_back += 1
            on_row(row)
        if lost and first and not came_back:
            raise WorkersFailed(
                "the worker processes died before any run came back: they could not start "
                "(a script that calls run_campaign needs the if __name__ == '__main__': "
                "guard where workers are spawned) or the first runs killed them; see the "
                "workers' own errors above")
        if lost:
            return lost + list(pending.values())
        for _ in done:
            submit_next()
    return None


def run_local(runs: Iterable[RunSpec], on_row: Callable[[dict], None], workers: int) -> None:
    """Fly ``runs`` on ``workers`` local processes. When a worker dies the pool breaks: the
    runs in flight go first to a new pool, and one in flight at two breaks is recorded as
    failed."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    rest: Iterator[RunSpec] = iter(runs)
    retry: list[RunSpec] = []
    breaks: dict[str, int] = {}
    context = multiprocessing.get_context()  # the platform's default start method
    while True:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                   initializer=_quiet_worker)
        try:
            lost = _fly_on(pool, itertools.chain(retry, rest), on_row,
                           workers * IN_FLIGHT_PER_WORKER, first=not breaks)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=lost is None)
        if lost is None:
            return
        retry = []
        for run in lost:
            breaks[run.key] = breaks.get(run.key, 0) + 1
            if breaks[run.key] >= 2:
                on_row(failure_row(run, "error: a worker process died while this run was in "
                                   "flight, twice"))
            else:
                retry.append(run)


def run_dask(runs: Iterable[RunSpec], on_row: Callable[[dict], None], scheduler: str,
             timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Fly ``runs`` on the Dask cluster whose scheduler is at ``scheduler`` (reached within
    ``timeout_s``). The cluster's workers need this package installed (the same version:
    they unpickle the runs)."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ValueError("--scheduler needs dask.distributed: pip install "
                         "'geometric-companion[campaign]'") from None
    try:
        client = Client(scheduler, timeout=f"{timeout_s:g}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {scheduler} ({exc})"
                         ) from None
    try:
        slots = max(1, sum(client.nthreads().values()))
        queue = iter(runs)
        pending: dict = {}
        futures = as_completed(loop=client.loop)

        def submit_next() -> None:
            run = next(queue, None)
            if run is not None:
                future = client.submit(fly_row, run, key=f"campaign-run-{run.key}", pure=False)
                pending[future.key] = run
                futures.add(future)

        for _ in range(slots * IN_FLIGHT_PER_WORKER):
            submit_next()
        for future in futures:
            run = pending.pop(future.key)
            try:
                row = future.result()
            except Exception as exc:  # the cluster lost it, or it would not unpickle
                row = failure_row(run, f"error: on the cluster: {type(exc).__name__}: {exc}")
            future.release()
            on_row(row)
            submit_next()
    finally:
        client.close()
