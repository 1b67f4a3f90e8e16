"""Executors: where the cases run. Both take the same (study, cases) and yield finished rows as they complete."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Protocol

from rv_rig.sweep.evaluate import evaluate_case
from rv_rig.sweep.study import Case, Study


class ExecutorError(RuntimeError):
    """The executor could not start: e.g. no Dask scheduler answers at the address given."""


class Executor(Protocol):
    name: str

    def run(self, study: Study, cases: list[Case]) -> Iterator[dict]:
        ...


class LocalExecutor:
    """A process pool over the cores (each case on one core; the kernel is single-threaded)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1
        # workers from a fresh server process, not forked from this one: a process with threads (numpy's BLAS pool,
        # a dask client, a ROS executor) forked can deadlock in the child (Python 3.12 warns of it; 3.14 makes
        # forkserver the default). Each worker then imports the library and loads the compiled kernel once.
        self.start_method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"

    def run(self, study: Study, cases: list[Case]) -> Iterator[dict]:
        if self.workers == 1:
            for c in cases:
                yield evaluate_case(study, c)
            return
        context = multiprocessing.get_context(self.start_method)
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=context) as pool:
            futures = [pool.submit(evaluate_case, study, c) for c in cases]
            for f in as_completed(futures):
                yield f.result()


class DaskExecutor:
    """A dask.distributed cluster at `address`, or a LocalCluster of `workers` single-threaded worker processes.
    A scheduler that does not answer within connect_timeout_s is an ExecutorError naming the address."""

    name = "dask"

    def __init__(self, address: str | None = None, workers: int = 2, connect_timeout_s: float = 20.0):
        self.address = address
        self.workers = workers
        self.connect_timeout_s = connect_timeout_s

    def run(self, study: Study, cases: list[Case]) -> Iterator[dict]:
        from dask.distributed import Client, LocalCluster, as_completed as dask_completed

        cluster = None
        if self.address:
            try:
                client = Client(self.address, timeout=self.connect_timeout_s)
            except Exception as exc:  # noqa: BLE001 - dask raises OSError, TimeoutError, or worse for a non-scheduler
                raise ExecutorError(f"no Dask scheduler answers at {self.address} (within "
                                    f"{self.connect_timeout_s:g} s): {type(exc).__name__}: {exc}") from None
        else:
            cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, host="127.0.0.1")
            client = Client(cluster)
        try:
            futures = client.map(evaluate_case, [study] * len(cases), cases, pure=False)
            for f in dask_completed(futures):
                yield f.result()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
