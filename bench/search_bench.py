"""Search cost against piece count (issue 13): ``python bench/search_bench.py [--400]``.

The example's lower guide (configs/naval30.yaml) cut into n = 25, 49, 97, 193 (and 400
with ``--400``) pieces at the same length and rigidity (k scaled by (n-1)/24), solved at
train 45 deg over a +-15 deg search range (three anchors), single-threaded. For each n:
wall time with the coarse twins (the default search) and without them (the direct
multi-start alone, as before issue 13), the lowest energy each reports, and the search
support. Prints a table and writes it to bench/search_results.md.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from feedload.config import load_config
from feedload.mount import problems
from feedload.solver import solve_branches
from feedload.solver.resolution import coarse_twin

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / "configs" / "naval30.yaml"
ANGLE = 45.0
SIZES = (25, 49, 97, 193)


def solve(problem, coarse):
    options = {} if coarse else {"coarse_seeds": 0}
    start = time.perf_counter()
    solution = solve_branches(problem, [ANGLE], search_range_deg=(ANGLE - 15, ANGLE + 15),
                              folds=False, **options).solutions[0]
    return solution, time.perf_counter() - start


def main():
    sizes = SIZES + ((400,) if "--400" in sys.argv else ())
    lower = problems(load_config(CONFIG))["lower"]
    solve(dataclasses.replace(lower), True)  # load the numba kernels before timing
    rows = []
    for n in sizes:
        problem = coarse_twin(lower, n - 1)
        with_twins, t_twins = solve(problem, True)
        direct, t_direct = solve(problem, False)
        rows.append((n, t_twins, with_twins, t_direct, direct))
        print(f"n={n}: {t_twins:.1f} s, {with_twins.energy_J:.6f} J; direct only "
              f"{t_direct:.1f} s, {direct.energy_J:.6f} J", file=sys.stderr)
    lines = [("| pieces | search with coarse twins [s] | lowest E [J] | support | agree "
             "| direct search only [s] | its lowest E [J] | its support |"),
             "|---|---|---|---|---|---|---|---|"]
    for n, t_twins, s, t_direct, d in rows:
        lines.append(f"| {n} | {t_twins:.2f} | {s.energy_J:.6f} | {s.search_support} | "
                     f"{s.search_agree} | {t_direct:.2f} | {d.energy_J:.6f} | "
                     f"{d.search_support} |")
    growth = np.polyfit(np.log([r[0] for r in rows]), np.log([r[1] for r in rows]), 1)[0]
    lines.append("")
    lines.append(f"cost grows as n^{growth:.2f} (least-squares slope, with coarse twins); "
                 f"lower guide at train {ANGLE:g} deg, +-15 deg search range, 1 thread")
    text = "\n".join(lines)
    print(text)
    (HERE / "search_results.md").write_text(
        "# Search cost against piece count\n\n`python bench/search_bench.py"
        + (" --400" if 400 in sizes else "") + "`\n\n" + text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
