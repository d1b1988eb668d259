"""The speed targets of issue 15, measured in one run, side by side with SLSQP.

Run from the repository root: ``python bench/targets.py`` (``make bench`` runs it after
bench.py). Prints one table and writes it to bench/targets_results.md. Every CLI timing
is a fresh subprocess (``python -m feedload``) with its own solve cache directory
(FEEDLOAD_CACHE_DIR), so "cold" means an empty solve cache (the numba cache is warm: the
first import in this script loads or compiles it) and "warm" means the same command again.

Rows
----
1. Dense sweep, per certified attitude: both example guides solved on the 1 deg and the
   0.1 deg grid (train -180..180, elevation -10..85; folds included, as a sweep does),
   workers=1, no cache. Marginal cost = extra time / extra attitudes (the issue's measure),
   mean cost = time / attitudes at 0.1 deg. SLSQP with analytic derivatives
   (bench/baselines.py) on the 10 points of bench.py, which lie on that grid, zero start.
2. ``feedload point --train 45 --elev 30`` cold and warm, and ``feedload --version``;
   the fixed cost of a process that loads the kernels, and the cold point's lower bound
   from its CPU time (:func:`lower_bound_row`).
3. The 1 deg example sweep (``feedload sweep configs/naval30.yaml``), cold and warm, and
   the cold sweep's lower bound.
4. Scaling: bench.py's helical guide at n = 25, 400, 1000 pieces, 41 angles (-20..20 deg,
   1 deg), searched over that range, 48 starts, no folds, workers=1: time per attitude and
   how many attitudes were certified.
5. A 9-variant study of chain.speed (3.0 ... 4.0 m/s) against one sweep, both cold
   (medians of 3 runs, alternated).
6. The stability test alone, O(n) against the dense reduced Hessian it replaced.

``python bench/targets.py --startup`` measures rows 2, 3 and 5 only (the command-line
targets: start-up, imports, writers), in about a minute, and writes no results file.
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

CONFIG = ROOT / "configs" / "naval30.yaml"
SCALING = (25, 400, 1000)
SCALING_ANGLES = np.arange(-20.0, 20.5, 1.0)
#: the marginal cost is a difference of two timings, each drifting with the machine: the
#: median of this many alternated (1 deg, 0.1 deg) pairs
DENSE_REPEATS = 3


def log(message):
    print(f"[targets {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


class Run(NamedTuple):
    wall: float  #: wall time [s]
    cpu: float   #: user + system CPU time of the process and its threads [s]
    rc: int      #: return code


def run(argv, cache_dir) -> Run:
    """``argv`` in a fresh process with its own solve cache directory, timed."""
    env = dict(os.environ, FEEDLOAD_CACHE_DIR=str(cache_dir),
               PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT),
                                                        os.environ.get("PYTHONPATH")])))
    env.pop("FEEDLOAD_NO_CACHE", None)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(list(map(str, argv)), check=False, cwd=ROOT, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode:
        log(f"  {' '.join(map(str, argv))}: rc {proc.returncode}: {proc.stderr[-300:]}")
    return Run(wall, cpu, proc.returncode)


def cli(args, cache_dir) -> Run:
    """``python -m feedload ARGS`` in a fresh process (:func:`run`)."""
    return run([sys.executable, "-m", "feedload", *args], cache_dir)


def median_cli(args, cache_dir, repeats=3):
    return statistics.median(cli(args, cache_dir).wall for _ in range(repeats))


#: what every solving process pays before its first search: the interpreter, numpy, numba
#: and the kernel module imported, and one (the smallest) cached kernel called, which sets
#: up numba's registries and loads scipy.linalg for BLAS
KERNELS_LOADED = ("import numpy as np; from feedload.solver import kernels; "
                  "kernels.same_shape(np.zeros((2, 4)), np.zeros((2, 4)), 1e-6)")


def lower_bound_row(target, cold: Run, floor: Run, goal, how) -> tuple:
    """The row of a cold command's lower bound on this machine: its fixed cost's wall plus
    the rest of its CPU over the cores, as if all of that ran on every core at once. The
    rest is mostly the search (and the further kernels' first calls), which cannot shrink
    while its results stay the same: each minimum's search support counts the starts that
    reached it, so every start must run to its end."""
    work = max(cold.cpu - floor.cpu, 0.0)
    bound = floor.wall + work / os.cpu_count()
    return (target, (f"{bound:.2f} s ({floor.wall:.2f} s fixed + {work:.2f} s CPU / "
                     f"{os.cpu_count()} cores)"), goal, "", how)


def median_run(runs) -> Run:
    """The median wall and the median CPU of ``runs`` (each on its own), the worst rc."""
    runs = list(runs)
    return Run(statistics.median(r.wall for r in runs), statistics.median(r.cpu for r in runs),
               max(r.rc for r in runs))


def guide_sweeps(step):
    """Both example guides on a ``step`` [deg] grid, workers=1, folds, no cache:
    (wall [s], attitudes certified, attitudes)."""
    from feedload.config import GridAxis, load_config
    from feedload.mount import problems, search_range
    from feedload.solver import solve_branches
    config = load_config(CONFIG)
    probs = problems(config)
    grids = {"lower": GridAxis(-180.0, 180.0, step).values(),
             "upper": GridAxis(-10.0, 85.0, step).values()}
    total, certified, count = 0.0, 0, 0
    for name, angles in grids.items():
        start = time.perf_counter()
        branches = solve_branches(probs[name], angles, workers=1,
                                  search_range_deg=search_range(config, name))
        total += time.perf_counter() - start
        certified += sum(s.success for s in branches.solutions)
        count += angles.size
    return total, certified, count


def slsqp_per_attitude():
    from baselines import slsqp_analytic

    from bench import POINTS_ALL
    from feedload.config import load_config
    from feedload.mount import problems
    probs = problems(load_config(CONFIG))
    times = [slsqp_analytic(probs[g], np.radians(a)).seconds for g, a in POINTS_ALL]
    return float(np.mean(times)), len(times)


def scaling():
    from bench import helical_guide
    from feedload.solver import solve_branches
    out = {}
    for n in SCALING:
        problem = helical_guide(n)
        start = time.perf_counter()
        branches = solve_branches(problem, SCALING_ANGLES, seeds=48, folds=False, workers=1,
                                  search_range_deg=(-20.0, 20.0))
        seconds = time.perf_counter() - start
        ok = sum(s.success for s in branches.solutions)
        out[n] = (seconds / SCALING_ANGLES.size, ok)
        log(f"  helix n={n}: {seconds / SCALING_ANGLES.size * 1e3:.1f} ms/att, "
            f"certified {ok}/{SCALING_ANGLES.size}")
    return out


def certificate_cost():
    """Per-call time [s] of the O(n) stability test and of the dense one it replaced, on
    equilibria of the helical guide (the march balances a given wrench): {n: (O(n), dense)}."""
    from bench import helical_guide
    from feedload.solver import kernels, stability
    out = {}
    for n in (25, 200, 1000):
        p = helical_guide(n)
        q = np.empty((p.n_joints, 4))
        lam = np.array([1.0, -2.0, 0.5, 0.3, -0.2, 0.1])
        kernels.march(p.arrays, lam, kernels.Target(p.end_R, p.end_r), q, np.empty(6),
                      np.empty((6, 6)), False)
        frames, centres = np.empty((n, 3, 3)), np.empty((n, 3))
        kernels.forward_kinematics(q, p.start_R, p.start_r, p.piece_length, frames, centres)
        N = q.size
        axes, pivots = np.empty((N, 3)), np.empty((N, 3))
        rot = np.empty(N, dtype=np.bool_)
        kernels.joint_screws(q, frames, centres, axes, pivots, rot)
        jac = np.empty((6, N))
        kernels.pose_jacobian(axes, pivots, rot, centres[-1], jac)
        lam[3:] += np.cross(p.end_r - centres[-1], lam[:3])  # moment about the end reached
        k = np.tile(p.stiffness, p.n_joints)
        held = np.zeros(N, dtype=np.bool_)
        fast = _per_call(stability.reduced_inertia, jac, lam, k, held)
        dense = float("nan")
        if n <= 200:  # at n = 1000 one dense call takes about a minute
            dense = _per_call(kernels.dense_stable, axes, pivots, rot, centres[-1], lam, k,
                              jac, held)
        out[n] = (fast, dense)
        log(f"  certificate n={n}: O(n) {fast * 1e6:.1f} us, dense {dense * 1e3:.2f} ms")
    return out


def _per_call(fn, *args, budget=0.5):
    fn(*args)
    calls, start = 0, time.perf_counter()
    while calls < 3 or time.perf_counter() - start < budget:
        fn(*args)
        calls += 1
    return (time.perf_counter() - start) / calls


def status(ok):
    return "PASS" if ok else "MISS"


def render(rows):
    header = ("target", "measured", "goal", "status", "how")
    table = [header] + rows
    widths = [max(len(r[c]) for r in table) for c in range(len(header))]

    def line(cells):
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"

    return "\n".join([line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
                     + [line(r) for r in rows])


def measure(startup_only=False) -> list[tuple]:
    """Every target's row: (target, measured, goal, status, how); with ``startup_only``
    the command-line rows only."""
    import feedload.solver.kernels  # noqa: F401 - load (or compile) the numba kernels first
    rows = []
    with tempfile.TemporaryDirectory(prefix="feedload-targets-") as tmp:
        tmp = Path(tmp)
        cli(["point", "--train", 45, "--elev", 30], tmp / "warmup")  # numba cache on disk
        version = median_cli(["--version"], tmp / "v")
        log(f"--version {version:.2f} s")
        floor = median_run(run([sys.executable, "-c", KERNELS_LOADED], tmp / "f")
                           for _ in range(3))
        log(f"kernels loaded {floor.wall:.2f} s ({floor.cpu:.2f} s CPU)")
        cold_point = median_run(cli(["point", "--train", 45, "--elev", 30], tmp / f"p{i}")
                                for i in range(3))
        cold = cold_point.wall
        warm = median_cli(["point", "--train", 45, "--elev", 30], tmp / "p0")
        log(f"point cold {cold:.2f} s ({cold_point.cpu:.2f} s CPU), warm {warm:.2f} s")
        rows.append(("point, warm cache / --version", (f"{warm / version:.2f}x "
                     f"({warm:.2f} s / {version:.2f} s)"), "<= 3x", status(warm <= 3 * version),
                     "feedload point --train 45 --elev 30, median of 3, fresh processes"))
        rows.append(("point, cold cache", f"{cold:.2f} s", "<= 1 s", status(cold <= 1.0),
                     "same command, empty FEEDLOAD_CACHE_DIR each time, median of 3"))
        rows.append(("a solving process's fixed cost", (f"{floor.wall:.2f} s "
                     f"({floor.cpu:.2f} s CPU)"), "", "",
                     ("fresh process: Python, numpy, numba, the kernel module imported and "
                      "one cached kernel called; median of 3")))
        rows.append(lower_bound_row(
            "point, cold cache: lower bound", cold_point, floor, "<= 1 s",
            ("its fixed cost, then the rest of its CPU on every core at once; the search's "
             "starts all run (their counts are results)")))
        sweep = ["sweep", CONFIG, "-o", tmp / "sweep", "--overwrite", "--quiet"]
        cold_sweep = cli(sweep, tmp / "s")
        sweep_cold = cold_sweep.wall
        sweep_warm = cli(sweep, tmp / "s").wall
        log(f"sweep cold {sweep_cold:.2f} s ({cold_sweep.cpu:.2f} s CPU), warm "
            f"{sweep_warm:.2f} s")
        rows.append(("1 deg example sweep, cold cache", f"{sweep_cold:.2f} s", "< 2 s",
                     status(sweep_cold < 2.0), ("feedload sweep configs/naval30.yaml, wall "
                     "with start-up; every core")))
        rows.append(lower_bound_row(
            "1 deg example sweep, cold cache: lower bound", cold_sweep, floor, "< 2 s",
            "as for the point (pandas, pyarrow and the files are in its CPU)"))
        rows.append(("1 deg example sweep, warm cache", f"{sweep_warm:.2f} s", "< 2 s",
                     status(sweep_warm < 2.0), "the same sweep again (solves read back)"))
        # alternated, each with an empty cache, median of 3 (one run varies by 20 %)
        ones, studies, rc = [], [], 0
        for i in range(3):
            ones.append(cli(sweep, tmp / f"one{i}").wall)
            wall, _, code = cli(["study", CONFIG, "--vary", "chain.speed=3.0:4.0:0.125", "-o",
                                 tmp / f"study{i}", "--quiet"], tmp / f"study-cache{i}")
            studies.append(wall)
            rc = rc or code
        one, study = statistics.median(ones), statistics.median(studies)
        log(f"study {study:.2f} s vs one sweep {one:.2f} s (medians of 3: "
            f"{', '.join(f'{x:.2f}' for x in studies)} / {', '.join(f'{x:.2f}' for x in ones)})")
        rows.append(("9-variant chain.speed study / one sweep", (f"{study / one:.2f}x "
                     f"({study:.2f} s / {one:.2f} s)"), "<= 1.3x",
                     status(rc == 0 and study <= 1.3 * one),
                     ("feedload study --vary chain.speed=3.0:4.0:0.125 vs feedload sweep, "
                     "both with an empty cache, medians of 3 alternated runs")))
    if startup_only:
        return rows
    log(f"dense sweeps (1 and 0.1 deg, workers=1; a sweep first to load the kernels, then "
        f"{DENSE_REPEATS} alternated pairs)")
    guide_sweeps(1.0)  # the first solve of a process loads the kernels: not in t(1 deg)
    marginals, means = [], []
    for _ in range(DENSE_REPEATS):
        coarse, _, coarse_count = guide_sweeps(1.0)
        dense, certified, count = guide_sweeps(0.1)
        means.append(dense / count)
        marginals.append((dense - coarse) / (count - coarse_count))
        log(f"  t(1 deg) {coarse:.2f} s, t(0.1 deg) {dense:.2f} s: marginal "
            f"{marginals[-1] * 1e3:.3f} ms/att")
    per_att, marginal = statistics.median(means), statistics.median(marginals)
    log(f"  medians: {per_att * 1e3:.3f} ms/att, marginal {marginal * 1e3:.3f} ms/att, "
        f"certified {certified}/{count}")
    log("SLSQP analytic")
    slsqp, points = slsqp_per_attitude()
    rows.insert(0, ("dense sweep, marginal cost per certified attitude vs SLSQP analytic",
                    f"{slsqp / marginal:.0f}x ({slsqp * 1e3:.0f} ms / {marginal * 1e3:.2f} ms)",
                    ">= 1000x", status(slsqp / marginal >= 1000),
                    (f"(t(0.1 deg) - t(1 deg)) / extra attitudes, both guides, workers=1, folds, "
                    f"no cache, kernels loaded, median of {DENSE_REPEATS} pairs; SLSQP on "
                    f"{points} points of the grid, same run")))
    rows.insert(1, ("dense sweep, mean cost per certified attitude vs SLSQP analytic",
                    f"{slsqp / per_att:.0f}x ({slsqp * 1e3:.0f} ms / {per_att * 1e3:.2f} ms)",
                    "", "", f"t(0.1 deg) / {count} attitudes ({certified} certified), median"))
    log("certificate alone")
    for n, (fast, dense) in certificate_cost().items():
        versus = (f"dense {dense * 1e3:.2f} ms, {dense / fast:.0f}x" if np.isfinite(dense)
                  else "dense not run: O(n^3), about a minute")
        rows.append((f"stability test alone, n={n}", f"{fast * 1e6:.1f} us ({versus})", "", "",
                     "stability.reduced_inertia vs kernels.dense_stable, same equilibrium"))
    log("scaling")
    scaled = scaling()
    base = scaled[SCALING[0]][0]
    for n in SCALING:
        per, ok = scaled[n]
        note = f"certified {ok}/{SCALING_ANGLES.size}"
        if n != SCALING[0]:
            note += f"; t({n})/t({SCALING[0]}) = {per / base:.1f}"
        rows.append((f"helix n={n}: time per attitude", f"{per * 1e3:.1f} ms",
                     "t(400) <= 20 t(25)" if n == 400 else "",
                     status(per <= 20 * base and ok == SCALING_ANGLES.size) if n == 400
                     else "", note + "; 48 starts, 41 angles, workers=1"))
    return rows


def main():
    start = time.perf_counter()
    startup_only = "--startup" in sys.argv[1:]
    rows = measure(startup_only)
    table = render(rows)
    print(table)
    if startup_only:
        return
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = os.getloadavg()[0]
    (HERE / "targets_results.md").write_text(
        f"# Issue 15 targets\n\n- date: {stamp}; `nproc` = {os.cpu_count()}; load average "
        f"{load:.2f} at the end (the machine is shared)\n- command: `python bench/targets.py`"
        f" ({time.perf_counter() - start:.0f} s)\n\n{table}\n")


if __name__ == "__main__":
    main()
