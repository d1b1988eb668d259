"""Study throughput: full sweeps per minute of ``feedload study`` on each backend.

Run from the repository root: ``python bench/study_bench.py [--variants N] [--coarse]``.
Prints one table on stdout (progress on stderr). :func:`study_throughput` returns the rows
for ``bench/bench.py``.

What is measured
----------------
- The example mount (configs/naval30.yaml) on its own 1 deg grid (361 x 96 cells; with
  ``--coarse`` a 2 deg grid), ``--vary chain.speed`` over ``variants`` values, paper model,
  ``--summary-only``, one variant per work unit.
- Wall time of :func:`feedload.workflows.study.run_study` from the call to study.parquet. *Cold*: a
  first study, which starts its workers (the loky process pool, 1 worker runs in-process;
  or a ``LocalCluster`` of single-threaded worker processes and its client), and every
  worker loads the numba kernels from the on-disk cache on its first variant. *Warm*: the
  same study again on workers that have run a variant (loky reuses its pool; for dask the
  bench starts one ``LocalCluster`` and passes its address, as ``--scheduler`` would).
- Throughput = variants / wall time x 60 (sweeps per minute); speed-up (warm) against 1
  worker.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CONFIG = ROOT / "configs" / "naval30.yaml"


def log(message):
    print(f"[study bench {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def _plan(variants, coarse, first=3.0):
    from feedload.config import load_config, parse_range
    from feedload.workflows import study
    grid = {}
    if coarse:
        grid = {"train": parse_range("-180:180:2", "--train"),
                "elevation": parse_range("-10:85:2", "--elev")}
    stop = first + 0.1 * (variants - 1)
    plan = study.plan_study(load_config(CONFIG), [f"chain.speed={first}:{stop:.10g}:0.1"],
                            **grid)
    assert len(plan.valid) == variants, len(plan.valid)
    return plan


def _study_wall(plan, backend, workers, scheduler=None) -> float:
    from feedload.workflows import study
    with tempfile.TemporaryDirectory() as directory:
        start = time.perf_counter()
        study.run_study(plan, Path(directory) / "study", backend=backend, workers=workers,
                        scheduler=scheduler, unit="variant", summary_only=True)
        return time.perf_counter() - start


def _cold_and_warm(backend, workers, variants, coarse) -> tuple[float, float]:
    """Wall time of a first study (workers started by it) and of a second one on the same,
    already started workers (loky reuses its process pool; dask a LocalCluster kept for both)."""
    plan, warm_up = _plan(variants, coarse), _plan(workers, coarse, first=2.0)
    if backend == "loky":
        cold = _study_wall(plan, backend, workers)
        _study_wall(warm_up, backend, workers)
        return cold, _study_wall(plan, backend, workers)
    cold = _study_wall(plan, backend, workers)  # run_study starts and stops a LocalCluster
    import logging

    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        _study_wall(warm_up, backend, workers, cluster.scheduler_address)
        warm = _study_wall(plan, backend, workers, cluster.scheduler_address)
    return cold, warm


def study_throughput(variants: int = 6, coarse: bool = False) -> list[dict]:
    """Sweeps per minute for 1 and 2 local (loky) workers and a 2-worker LocalCluster.

    Returns one dict per setup: ``setup``, ``workers``, ``variants``, ``cold_s`` (a first
    study, worker start-up included), ``warm_s`` (the same study again on started
    workers), ``sweeps_per_min`` and ``sweeps_per_min_cold``, and ``speedup`` (warm, against
    1 worker); the LocalCluster row is missing when dask.distributed is not installed.
    """
    setups = [("loky, 1 worker", "loky", 1), ("loky, 2 workers", "loky", 2)]
    if importlib.util.find_spec("distributed") is not None:
        setups.append(("dask LocalCluster, 2 workers", "dask", 2))
    else:
        log("dask.distributed not installed: no LocalCluster row (pip install 'feedload[dask]')")
    rows = []
    for label, backend, workers in setups:
        log(f"{label}: {variants} sweeps, cold then warm ...")
        cold, warm = _cold_and_warm(backend, workers, variants, coarse)
        rows.append({"setup": label, "workers": workers, "variants": variants,
                     "cold_s": cold, "warm_s": warm,
                     "sweeps_per_min": variants / warm * 60.0,
                     "sweeps_per_min_cold": variants / cold * 60.0})
    for row in rows:
        row["speedup"] = row["sweeps_per_min"] / rows[0]["sweeps_per_min"]
    return rows


def render(rows, grid) -> str:
    title = (f"study throughput, example mount, {grid} grid, paper model, --summary-only "
             f"({os.cpu_count()} cores)")
    lines = [title,
             ("| setup | variants | cold [s] | warm [s] | sweeps/min cold | sweeps/min warm "
              "| speed-up (warm) |"),
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for row in rows:
        lines.append(f"| {row['setup']} | {row['variants']} | {row['cold_s']:.1f} | "
                     f"{row['warm_s']:.1f} | {row['sweeps_per_min_cold']:.1f} | "
                     f"{row['sweeps_per_min']:.1f} | {row['speedup']:.2f} |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=6, help="sweeps per setup")
    parser.add_argument("--coarse", action="store_true", help="2 deg grid instead of 1 deg")
    args = parser.parse_args()
    rows = study_throughput(args.variants, args.coarse)
    print(render(rows, "2 deg (181 x 48)" if args.coarse else "1 deg (361 x 96)"))


if __name__ == "__main__":
    main()
