"""The engine that spreads work past one process: a Dask distributed cluster (docs/batch.md).

`connect(address)` joins a running cluster (`dask scheduler` and `dask worker` started by the
user, on one machine or many); `connect(None, workers=N)` starts a LocalCluster of N worker
processes here, one thread each, and stops it when the block ends. `Executor` is the small
hook that the database build (tracking, alignment) and the evaluation (folds) take:
`map_unordered(fn, items, **shared)` runs `fn(item, **shared)` for every item on the cluster
and yields the results as they finish; `shared` values are sent to every worker once. A task
whose worker dies is run again on another one (Dask reschedules it).

Dask is the optional extra `cluster`; it is imported only when a cluster is asked for.
"""

from __future__ import annotations

import contextlib
import os

from .errors import ToolError, UsageError

#: Seconds to wait for a scheduler to answer, and for the asked-for workers to join it.
CONNECT_TIMEOUT_S = 30.0


def require():
    """The `distributed` module, or a ToolError naming the extra that installs it."""
    try:
        import distributed
    except ImportError:
        raise ToolError("the cluster engine needs Dask distributed: pip install 'thinkhead-native[cluster]'") from None
    return distributed


def default_workers() -> int:
    """Worker processes of a local cluster: one per CPU this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@contextlib.contextmanager
def connect(address: str | None = None, workers: int | None = None, timeout: float = CONNECT_TIMEOUT_S):
    """A dask Client for the block.

    address: a scheduler's address (``tcp://host:8786``) or a scheduler file (``--scheduler-file``
    of ``dask scheduler``): join that cluster and, with `workers`, wait until that many workers
    have joined. None: a LocalCluster of `workers` processes (default one per CPU), one thread
    each, closed with the block."""
    distributed = require()
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    if address:
        kw = {"scheduler_file": address} if os.path.isfile(address) else {"address": address}
        try:
            client = distributed.Client(timeout=timeout, **kw)
        except (OSError, ValueError) as exc:  # a TimeoutError is an OSError
            raise ToolError(f"{address}: no Dask scheduler answered ({exc})") from None
        with client:
            if workers:
                try:
                    client.wait_for_workers(workers, timeout=timeout)
                except (OSError, TimeoutError):
                    have = len(client.scheduler_info().get("workers", {}))
                    raise ToolError(f"{address}: {have} workers joined in {timeout:g} s, {workers} asked for") from None
            yield client
        return
    cluster = distributed.LocalCluster(
        n_workers=workers or default_workers(), threads_per_worker=1, processes=True, dashboard_address=None
    )
    with cluster, distributed.Client(cluster) as client:
        yield client


class Executor:
    """Runs tasks on a Dask cluster: the hook of build.capture, build.alignment and evaluate."""

    def __init__(self, client):
        self.client = client

    def map_unordered(self, fn, items, **shared):
        """`fn(item, **shared)` for every item, yielded as they finish (any order). `shared` values
        are scattered to every worker once instead of travelling with each task."""
        distributed = require()
        items = list(items)
        if not items:
            return
        # Scattered as one-item lists: a list or dict itself would be scattered item by item.
        handles = {k: self.client.scatter([v], broadcast=True, hash=False)[0] for k, v in shared.items()}
        futures = [self.client.submit(fn, item, pure=False, **handles) for item in items]
        try:
            for fut in distributed.as_completed(futures):
                result = fut.result()
                fut.release()
                yield result
        finally:
            for fut in futures:
                fut.release()
            for h in handles.values():
                h.release()


@contextlib.contextmanager
def executor(address: str | None, workers: int | None = None):
    """An Executor on `connect(address, workers)` for the block; `address` "local" starts a LocalCluster."""
    with connect(None if address == "local" else address, workers) as client:
        yield Executor(client)
