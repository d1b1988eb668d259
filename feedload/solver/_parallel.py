"""The runner of a stage's independent work items, in threads or through a map-like callable
(docs/solver.md, "Search": the result does not depend on how the items are shared out).
"""

from __future__ import annotations

import threading

from feedload.solver.options import thread_count


def _call(task):
    return task()


def run_tasks(tasks, workers, report=None):
    """Run independent tasks, in order: in threads when ``workers`` is an int (the kernels
    release the GIL), or through ``workers(function, tasks)`` when it is a map-like
    callable, as scipy.optimize's ``workers``.

    The threads are a ``concurrent.futures`` pool, which is cheap to set up, since a point
    makes many of these calls.

    ``report(done, total)`` is called as each task finishes (for a progress bar).
    """
    if report is not None:
        lock = threading.Lock()
        done = [0]

        def counted(task):
            def run():
                result = task()
                with lock:
                    done[0] += 1
                    report(done[0], len(tasks))
                return result
            return run

        tasks = [counted(task) for task in tasks]
    if callable(workers):
        return list(workers(_call, tasks))
    if workers == 1 or len(tasks) <= 1:
        return [task() for task in tasks]
    threads = min(thread_count(workers), len(tasks))
    if threads == 1:
        return [task() for task in tasks]
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(_call, tasks))
