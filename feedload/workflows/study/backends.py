"""The joblib backends a study runs on: local processes (loky) or a dask cluster."""

from __future__ import annotations

import contextlib
import logging
import os

from feedload.workflows.study.files import StudyError
from feedload.workflows.study.variant import import_variant_modules


class Workers:
    """The joblib backend a study runs on: ``loky`` or ``dask`` (see :func:`run_study`)."""

    def __init__(self, backend="loky", scheduler=None, n_jobs=None):
        if backend not in ("loky", "dask"):
            raise StudyError(f"--backend: must be loky or dask, got {backend!r}")
        if scheduler and backend != "dask":
            raise StudyError("--scheduler needs --backend dask")
        if n_jobs is not None and n_jobs != -1 and n_jobs < 1:
            raise StudyError(f"--jobs: must be >= 1 (or -1 for every core), got {n_jobs}")
        self.backend, self.scheduler = backend, scheduler
        self.requested = None if n_jobs in (None, -1) else int(n_jobs)
        self.n_jobs = self.requested or (os.cpu_count() or 1)
        self._stack = contextlib.ExitStack()
        self.client = None
        if backend == "dask":
            import importlib.util
            if importlib.util.find_spec("distributed") is None:
                raise StudyError("--backend dask needs dask.distributed: "
                                 "pip install 'feedload[dask]'")

    def __enter__(self):
        if self.backend == "dask":
            try:
                from dask.distributed import Client, LocalCluster
            except ImportError:
                raise StudyError("--backend dask needs dask.distributed: "
                                 "pip install 'feedload[dask]'") from None
            try:
                if self.scheduler:
                    self.client = self._stack.enter_context(Client(self.scheduler,
                                                                   timeout="10s"))
                else:
                    cluster = self._stack.enter_context(LocalCluster(
                        n_workers=self.n_jobs, threads_per_worker=1, processes=True,
                        dashboard_address=None, silence_logs=logging.ERROR))
                    self.client = self._stack.enter_context(Client(cluster))
            except OSError as err:
                self._stack.close()
                raise StudyError(f"--scheduler {self.scheduler}: cannot connect: {err}") \
                    from None
            threads = sum(self.client.nthreads().values())
            self.n_jobs = min(self.requested, threads) if self.requested else max(threads, 1)
        return self

    def __exit__(self, *exc):
        self._stack.close()
        return False

    def describe(self) -> str:
        if self.backend == "loky":
            return f"loky, {self.n_jobs} local worker{'s' * (self.n_jobs != 1)}"
        where = self.scheduler or "a LocalCluster"
        return f"dask on {where}, {self.n_jobs} worker thread{'s' * (self.n_jobs != 1)}"

    def solver_workers(self):
        """What a sweep's own work items run on, as its ``workers``: for loky the job
        count (local threads), for dask a map over the cluster's tasks."""
        if self.backend != "dask":
            return self.n_jobs
        n_jobs = self.n_jobs

        def on_cluster(function, items):
            import joblib
            from joblib import Parallel, delayed
            with joblib.parallel_config(backend="dask"):
                return Parallel(n_jobs=n_jobs)(delayed(function)(item) for item in items)

        return on_cluster

    def start_workers(self):
        """Start the local worker processes now, in the background: they import what a
        variant needs while the parent solves the shared guides. Returns a thread to join
        before the first :meth:`imap` (None for dask, whose workers are up already)."""
        if self.backend != "loky" or self.n_jobs < 2:
            return None
        import threading

        from joblib import Parallel, delayed

        def boot():
            Parallel(n_jobs=self.n_jobs, backend="loky")(
                delayed(import_variant_modules)() for _ in range(self.n_jobs))

        thread = threading.Thread(target=boot, name="feedload-study-workers", daemon=True)
        thread.start()
        return thread

    def imap(self, function, calls):
        """``function(*args, **kwargs)`` for each ``(args, kwargs)``, results as they finish."""
        import joblib
        from joblib import Parallel, delayed
        major, minor = (int(p) for p in joblib.__version__.split(".")[:2])
        order = "generator_unordered" if (major, minor) >= (1, 4) else "generator"
        tasks = (delayed(function)(*args, **kwargs) for args, kwargs in calls)
        if self.backend == "dask":
            with joblib.parallel_config(backend="dask"):
                yield from Parallel(n_jobs=self.n_jobs, return_as=order)(tasks)
        else:
            yield from Parallel(n_jobs=self.n_jobs, backend="loky", return_as=order)(tasks)
