"""What weight costs: the 1 deg example sweep with heavy guides against the massless one.

Run from the repository root: ``python bench/heavy_bench.py`` (``make bench`` runs it).
Issue 29 asks that a heavy 1 deg example sweep, gravity vertical, cost at most 1.5 times the
massless one. Both sweeps run in this process through the library (``feedload.run_sweep``,
folds and envelope included, as the CLI's sweep), with the solve cache off, workers=1 so
that the two do not share cores, alternated over ``REPEATS`` pairs; the table gives the
medians and their ratio. The heavy mount is the example with both guides at 0.3 kg a piece
carrying the 18 kg/m belt (issue 29's numbers): about 10 times the lower guide's Euler load.
Results go to stdout and bench/heavy_results.md.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CONFIG = ROOT / "configs" / "naval30.yaml"
REPEATS = 3
TARGET_RATIO = 1.5
HEAVY = {"guides.lower.mass_per_piece": 0.3, "guides.lower.carries_belt_weight": True,
         "guides.upper.mass_per_piece": 0.3, "guides.upper.carries_belt_weight": True}


def log(message):
    print(f"[heavy {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def timed_sweep(config):
    """Wall time [s] of one sweep of ``config`` and its result."""
    from feedload import run_sweep
    start = time.perf_counter()
    result = run_sweep(config, workers=1)
    return time.perf_counter() - start, result


def main():
    os.environ["FEEDLOAD_NO_CACHE"] = "1"  # every sweep solves
    from feedload import load_config
    massless = load_config(CONFIG)
    heavy = massless.with_values(HEAVY)
    log("warming the compiled kernels")
    timed_sweep(massless.with_values({"grid.train.step": 30.0, "grid.elevation.step": 19.0}))
    times = {"massless": [], "heavy": []}
    results = {}
    for repeat in range(REPEATS):
        for label, config in (("massless", massless), ("heavy", heavy)):
            seconds, results[label] = timed_sweep(config)
            times[label].append(seconds)
            log(f"{label} sweep {repeat + 1}/{REPEATS}: {seconds:.2f} s")
    median = {label: statistics.median(values) for label, values in times.items()}
    ratio = median["heavy"] / median["massless"]
    cells = {label: int(result.loadmap["ok"].sum()) for label, result in results.items()}
    design = {label: result.summary["design_load"].get("load_N")
              for label, result in results.items()}
    rows = [
        "| sweep | median wall [s] | certified cells | design load [N] |",
        "| --- | --- | --- | --- |",
        *(f"| {label} | {median[label]:.2f} | {cells[label]} of {len(results[label].loadmap)} "
          f"| {design[label]} |" for label in ("massless", "heavy")),
        "",
        f"heavy / massless: {ratio:.3g}x (target <= {TARGET_RATIO:g}x: "
        f"{'PASS' if ratio <= TARGET_RATIO else 'FAIL'}); {REPEATS} alternated pairs, "
        "workers=1, no solve cache",
    ]
    text = "\n".join(rows)
    print(text)
    (HERE / "heavy_results.md").write_text(
        "# Heavy guides against massless: the 1 deg example sweep\n\n"
        f"Made by `python bench/heavy_bench.py` on {time.strftime('%Y-%m-%d')}.\n\n"
        + text + "\n")


if __name__ == "__main__":
    main()
