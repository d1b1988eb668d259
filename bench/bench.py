"""feedload benchmark: speed against honest baselines, sweeps, and scaling in n.

Run from the repository root: ``python bench/bench.py`` (``make bench``). Prints one table
on stdout (progress goes to stderr) and writes it, with the machine, versions and a
per-point detail table, to bench/results.md. Budget: under 10 minutes on 2 cores.

What is measured
----------------
- The same angles of the example mount (configs/naval30.yaml) for every method: lower
  guide at train -150, -90, -30, 30, 90, 150 deg and upper guide at elevation -10, 20, 50,
  80 deg. SLSQP with analytic derivatives runs on all 10; SLSQP with finite-difference
  derivatives on 4 of them and penalty + BFGS on 2 of those (they are slow), see POINTS_*.
- feedload: ``solve_guide`` on each guide's angles as one call (per attitude = wall /
  number of angles), and ``solve_guide`` on one angle at a time (the single-point cost),
  with the solver's default 48 starts and with the 192 that ``feedload point`` uses.
  Single-threaded (workers=1), like the baselines. Numba kernels are loaded before timing.
- Ratios are per-attitude baseline time / per-attitude feedload time on the same points.
- Every method starts from the straight guide (all joints 0) at every point.
- Sweeps run the CLI in a subprocess under /usr/bin/time -v (wall, peak RSS), with a solve
  cache of their own (FEEDLOAD_CACHE_DIR, empty at the start); the 1 deg sweep runs first
  (numba cache as found, no solves cached) and again (its solves read back).
- Scaling: a helical test guide of fixed length 2 m, n = 10 ... 200 pieces, stiffness
  k = EI/l, 12 angles each.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from baselines import penalty_bfgs, slsqp_analytic, slsqp_fd

from feedload.config import load_config
from feedload.mount import problems
from feedload.solver import GuideProblem, solve_guide
from feedload.solver.options import DEFAULT_OPTIONS

CONFIG = ROOT / "configs" / "naval30.yaml"
ANGLES = {"lower": [-150.0, -90.0, -30.0, 30.0, 90.0, 150.0],
          "upper": [-10.0, 20.0, 50.0, 80.0]}
POINTS_ALL = [(g, a) for g in ("lower", "upper") for a in ANGLES[g]]
POINTS_FD = [("lower", -90.0), ("lower", 30.0), ("upper", 20.0), ("upper", 80.0)]
POINTS_PENALTY = [("lower", 30.0), ("upper", 20.0)]
SCALING_N = (10, 25, 50, 100, 200)
SCALING_ANGLES = np.linspace(-20.0, 20.0, 12)
POSE_TOL = 1e-9          # docs/model.md section 4 [m], [rad]
SAME_JOINTS = 1e-5       # same minimum: no joint coordinate differs by more [rad] or [m]
SAME_BASIN = 1e-2        # penalty result near a minimum (it misses the end pose) [rad]
BUDGET_FOR_MORE_STARTS_S = 480.0  # the POINT_SEEDS scaling run only starts before this [s]
POINT_SEEDS = DEFAULT_OPTIONS.seeds  # the starts per anchor of one direction's solve
TARGETS = {"sweep1_s": 3.0, "sweep01_s": 20.0, "sweep01_GiB": 2.0, "ratio_1000": 1000.0,
           "scaling": 30.0}


def log(message):
    print(f"[bench {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def median_time(fn, repeats):
    """Median wall time [s], median CPU time of this process [s], and the last result."""
    times, cpus, result = [], [], None
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        result = fn()
        times.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return statistics.median(times), statistics.median(cpus), result


def library_stamp():
    """Modification times of the library's sources: a change means numba recompiles."""
    return {p.name: p.stat().st_mtime for p in sorted((ROOT / "feedload").glob("*.py"))}


def changed_files(before, after):
    return sorted(name for name in set(before) | set(after) if before.get(name) != after.get(name))


def fmt_time(seconds):
    if seconds >= 1.0:
        return f"{seconds:.3g} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.3g} ms"
    return f"{seconds * 1e6:.3g} us"


def fmt_rate(seconds_per_attitude):
    return f"{1.0 / seconds_per_attitude:.4g} att/s ({fmt_time(seconds_per_attitude)}/att)"


def status(ok):
    return "PASS" if ok else "MISS"


# ------------------------------------------------------------------------------ machine


def machine_info():
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        # nproc honours OMP_NUM_THREADS, which the feedload CLI sets to 1
        env = {k: v for k, v in os.environ.items()
               if k not in ("OMP_NUM_THREADS", "OMP_THREAD_LIMIT")}
        nproc = subprocess.run(["nproc"], check=False, capture_output=True, text=True,
                               env=env).stdout.strip()
    except OSError:
        nproc = str(len(os.sched_getaffinity(0)))
    versions = {}
    for name in ("numpy", "numba", "scipy", "pandas"):
        module = __import__(name)
        versions[name] = module.__version__

    def git(*args):
        try:
            out = subprocess.run(["git", *args], check=False, cwd=ROOT, capture_output=True,
                                 text=True)
            return out.stdout
        except OSError:
            return ""

    dirty = [line[3:] for line in git("status", "--porcelain").splitlines() if len(line) > 3]
    return {"date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "nproc": nproc, "cpu": cpu, "python": platform.python_version(),
            "versions": versions, "commit": git("rev-parse", "--short", "HEAD").strip(),
            "dirty": dirty}


# ------------------------------------------------------------------------------ sweeps


def feedload_command():
    script = Path(sys.executable).parent / "feedload"
    if script.exists():
        return [str(script)]
    found = shutil.which("feedload")
    if found:
        return [found]
    return [sys.executable, "-c", "from feedload.cli import main; main()"]


def startup_time(repeats=3):
    """Wall time [s] of a fresh interpreter importing what `feedload sweep` imports."""
    command = [sys.executable, "-c",
               "import feedload.cli, feedload.workflows.sweep, feedload.io, feedload.solver.kernels"]
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=False, cwd=ROOT, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run_sweep(extra):
    """One CLI sweep in a subprocess: wall [s], peak RSS [bytes], in-process solve time [s]."""
    with tempfile.TemporaryDirectory(prefix="feedload-bench-") as out:
        command = feedload_command() + ["sweep", str(CONFIG), "-o", out, "--overwrite",
                                        "--quiet", *extra]
        use_time = Path("/usr/bin/time").exists()
        if use_time:
            command = ["/usr/bin/time", "-v", *command]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        stamp = library_stamp()
        start = time.perf_counter()
        proc = subprocess.run(command, check=False, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        changed = changed_files(stamp, library_stamp())
        peak = None
        if use_time:
            match = re.search(r"Maximum resident set size \(kbytes\):\s*(\d+)", proc.stderr)
            peak = int(match.group(1)) * 1024 if match else None
        if peak is None:  # RUSAGE_CHILDREN: largest child so far, kB on Linux
            peak = after.ru_maxrss * 1024
        solve_s = None
        summary = Path(out) / "summary.json"
        if summary.exists():
            solve_s = json.loads(summary.read_text()).get("wall_time_s")
        tail = proc.stderr.strip().splitlines()[-3:] if proc.returncode else []
        return {"wall": wall, "peak": peak, "solve": solve_s, "rc": proc.returncode,
                "cpu": cpu, "changed": changed,
                "error": " / ".join(tail), "tool": "/usr/bin/time -v" if use_time else "getrusage"}


# ------------------------------------------------------------------------------ feedload


def time_feedload(probs, repeats):
    """Batch (one call per guide) and single-point timings of solve_guide, workers=1."""
    batch = {}
    for guide, angles in ANGLES.items():
        seconds, cpu, sols = median_time(lambda g=guide, a=angles: solve_guide(probs[g], a),
                                         repeats)
        batch[guide] = {"seconds": seconds, "per_att": seconds / len(angles),
                        "cpu_per_att": cpu / len(angles),
                        "solutions": dict(zip(angles, sols))}
    single = {}
    for guide, angle in POINTS_ALL:
        entry = {}
        for label, seeds in (("48", 48), ("192", POINT_SEEDS)):
            seconds, cpu, sols = median_time(
                lambda g=guide, a=angle, s=seeds: solve_guide(probs[g], [a], seeds=s), repeats)
            entry[label] = {"seconds": seconds, "cpu": cpu, "solution": sols[0]}
        single[(guide, angle)] = entry
    return batch, single


def feedload_per_att(batch, points, key="per_att"):
    """Per-attitude batch time of feedload on ``points`` (each point at its guide's rate)."""
    return float(np.mean([batch[g][key] for g, _ in points]))


def single_per_att(single, points, seeds="48", key="seconds"):
    return float(np.mean([single[p][seeds][key] for p in points]))


def single_vs_batch(single, feed, seeds):
    """How the single-point solves compare with the batch: text 'same a, lower b, ...'."""
    counts = {"same": 0, "lower": 0, "higher": 0, "failed": 0}
    for p in POINTS_ALL:
        solution, reference = single[p][seeds]["solution"], feed[p]
        if not solution.success:
            counts["failed"] += 1
        elif abs(solution.energy_J - reference.energy_J) <= 1e-9 * abs(reference.energy_J):
            counts["same"] += 1
        elif solution.energy_J < reference.energy_J:
            counts["lower"] += 1
        else:
            counts["higher"] += 1
    return (f"vs the batch's lowest minimum: same at {counts['same']}/{len(POINTS_ALL)}, "
            f"lower (batch missed it) at {counts['lower']}, higher at {counts['higher']}, "
            f"failed at {counts['failed']}")


# ------------------------------------------------------------------------------ scaling


def helical_guide(n, length=2.0, radius=0.4, turn_deg=90.0, slack=0.95,
                  EI=(2.4, 6.4), GJ=2.0, EA=4.0e4) -> GuideProblem:
    """Test guide of ``n`` pieces and fixed centre-line length ``length`` [m].

    Start and end poses (at angle 0) are the two ends of a quarter turn of a helix of
    radius 0.4 m about the z axis whose arc length is ``slack`` x ``length``, so the guide
    is forced to bow; each piece's x axis is the helix's principal normal. The end turns
    about the helix axis (z through the origin). Stiffness is the continuum's: bending
    k = EI / l (EI about y then x [N m^2]), twist GJ / l, axial EA / l, with l = length /
    (n - 1), so the energy converges as n grows (about 2.98 J at -20 deg).
    """
    pitch_angle = np.radians(turn_deg)
    b = np.sqrt((slack * length / pitch_angle) ** 2 - radius**2)

    def pose(t):
        tangent = np.array([-radius * np.sin(t), radius * np.cos(t), b])
        tangent /= np.linalg.norm(tangent)
        normal = np.array([-np.cos(t), -np.sin(t), 0.0])
        frame = np.column_stack([normal, np.cross(tangent, normal), tangent])
        return frame, np.array([radius * np.cos(t), radius * np.sin(t), b * t])

    start_R, start_r = pose(0.0)
    end_R, end_r = pose(pitch_angle)
    piece = length / (n - 1)
    stiffness = np.array([EI[0] / piece, EI[1] / piece, GJ / piece, EA / piece])
    return GuideProblem(name=f"helix-{n}", n_pieces=n, piece_length=piece, stiffness=stiffness,
                        lower=np.full(4, -np.inf), upper=np.full(4, np.inf),
                        start_R=start_R, start_r=start_r, end_R=end_R, end_r=end_r,
                        axis_point=np.zeros(3), axis_direction=np.array([0.0, 0.0, 1.0]))


def time_scaling(seeds, sizes=SCALING_N):
    out = {}
    for n in sizes:
        problem = helical_guide(n)
        seconds, cpu, sols = median_time(
            lambda p=problem: solve_guide(p, SCALING_ANGLES, seeds=seeds), 1)
        if seconds < 2.0:
            seconds, cpu, sols = median_time(
                lambda p=problem: solve_guide(p, SCALING_ANGLES, seeds=seeds), 3)
        ok = sum(s.success for s in sols)
        energy = sols[0].energy_J if sols[0].success else float("nan")
        out[n] = {"per_att": seconds / SCALING_ANGLES.size, "ok": ok, "energy": energy,
                  "cpu_per_att": cpu / SCALING_ANGLES.size,
                  "minima": sols[0].n_minima}
        log(f"  scaling seeds={seeds} n={n}: {fmt_time(seconds / SCALING_ANGLES.size)}/att, "
            f"ok {ok}/{SCALING_ANGLES.size}, E(-20)={energy:.5g} J")
    return out


# ------------------------------------------------------------------------------ baselines


def run_baseline(fn, probs, points, label):
    results = {}
    for guide, angle in points:
        cpu = time.process_time()
        result = fn(probs[guide], np.radians(angle))
        result.cpu = time.process_time() - cpu
        results[(guide, angle)] = result
        log(f"  {label} {guide} {angle:+.0f}: {fmt_time(result.seconds)}, ok={result.success}, "
            f"E={result.energy_J:.10g}, residual={result.residual:.2g}")
    return results


def compare(results, feed, same_tol):
    """Per point: same minimum as feedload? relative energy difference; feedload higher?"""
    rows = {}
    for point, result in results.items():
        ref = feed[point]
        same = (ref.success and np.isfinite(result.energy_J)
                and np.abs(result.joints - ref.joints).max() <= same_tol)
        rel = (result.energy_J - ref.energy_J) / abs(ref.energy_J)
        rank = None
        for k, energy in enumerate(ref.minima_J):
            if abs(result.energy_J - energy) <= 1e-8 * abs(energy):
                rank = k + 1
        rows[point] = {"same": bool(same), "rel": rel, "rank": rank,
                       "feed_higher": bool(result.success and rel < -1e-9)}
    return rows


# ------------------------------------------------------------------------------ table


def render(rows, header=("#", "measurement", "value", "target", "status", "note")):
    table = [header] + [(str(i + 1), *row) for i, row in enumerate(rows)]
    widths = [max(len(r[c]) for r in table) for c in range(len(header))]

    def line(cells):
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"

    out = [line(table[0]), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    out += [line(r) for r in table[1:]]
    return "\n".join(out)


def points_text(points):
    return ", ".join(f"{g} {a:+.0f}" for g, a in points)


def build_rows(repeats, batch, single, feed, an, fd, pen, sweeps, scaling, scaling_192):
    """The rows of the one table: (measurement, value, target, status, note)."""
    rows = []
    n_all = len(POINTS_ALL)
    fb_all = feedload_per_att(batch, POINTS_ALL)
    fs_all = single_per_att(single, POINTS_ALL)
    fs192_all = single_per_att(single, POINTS_ALL, "192")
    agree48 = single_vs_batch(single, feed, "48")
    agree192 = single_vs_batch(single, feed, "192")
    lower_att = fmt_time(batch["lower"]["per_att"])
    upper_att = fmt_time(batch["upper"]["per_att"])
    fb_cpu = feedload_per_att(batch, POINTS_ALL, "cpu_per_att")
    fs_cpu = single_per_att(single, POINTS_ALL, key="cpu")
    rows.append(("feedload batch: attitudes/s", fmt_rate(fb_all), "", "",
                 f"solve_guide, 1 call per guide ({len(ANGLES['lower'])} lower + "
                 + f"{len(ANGLES['upper'])} upper angles), workers=1, median of {repeats}; "
                 + f"lower {lower_att}/att, upper {upper_att}/att; CPU {fmt_time(fb_cpu)}/att"))
    rows.append(("feedload single point (48 starts): att/s", fmt_rate(fs_all), "", "",
                 f"solve_guide(problem, [angle]) per angle; {agree48}; "
                 + f"CPU {fmt_time(fs_cpu)}/att"))
    rows.append((f"feedload single point ({POINT_SEEDS} starts): att/s", fmt_rate(fs192_all),
                 "", "", f"seeds={POINT_SEEDS} as SolverOptions.seeds; {agree192}"))
    for label, results, points in (("SLSQP analytic", an, POINTS_ALL),
                                   ("SLSQP finite-diff", fd, POINTS_FD),
                                   ("penalty + BFGS (numerical grad)", pen, POINTS_PENALTY)):
        per = float(np.mean([results[p].seconds for p in points]))
        per_cpu = float(np.mean([results[p].cpu for p in points]))
        fb, fs = feedload_per_att(batch, points), single_per_att(single, points)
        fb_c = feedload_per_att(batch, points, "cpu_per_att")
        ok = sum(results[p].success for p in points)
        rows.append((f"{label}: attitudes/s", fmt_rate(per), "", "",
                     f"{len(points)} points ({points_text(points)}), zero start; "
                     + f"meets the end pose at {ok}/{len(points)}; CPU {fmt_time(per_cpu)}/att"))
        rows.append((f"{label} / feedload, per attitude", f"{per / fb:.4g}x vs batch", "", "",
                     f"{per / fs:.4g}x vs single point (48 starts), same points; "
                     + f"CPU-time ratio vs batch {per_cpu / fb_c:.4g}x"))
    an_per = float(np.mean([an[p].seconds for p in POINTS_ALL]))
    an_cpu = float(np.mean([an[p].cpu for p in POINTS_ALL]))
    rows.append(("SLSQP analytic / feedload batch (1000x)", f"{an_per / fb_all:.4g}x",
                 ">= 1000x", status(an_per / fb_all >= 1000),
                 f"vs single point (48 starts): {an_per / fs_all:.4g}x "
                 + f"({status(an_per / fs_all >= 1000)}); CPU-time ratios "
                 + f"{an_cpu / fb_cpu:.4g}x batch, {an_cpu / fs_cpu:.4g}x single"))

    # certificates side by side
    feed_res = max(feed[p].constraint_residual for p in POINTS_ALL)
    feed_ok = sum(feed[p].success for p in POINTS_ALL)
    rows.append(("end-pose residual, feedload (max)", f"{feed_res:.2g}", "<= 1e-9",
                 status(feed_res <= POSE_TOL), f"{feed_ok}/{n_all} certified stable minima"))
    for label, results in (("SLSQP analytic", an), ("SLSQP finite-diff", fd)):
        good = [r.residual for r in results.values() if r.success]
        worst = max(r.residual for r in results.values())
        value = f"{max(good):.2g}" if good else "none converged"
        rows.append((f"end-pose residual, {label} (max)", value, "<= 1e-9",
                     status(bool(good) and max(good) <= POSE_TOL),
                     f"over its {len(good)} converged points; {len(results) - len(good)} "
                     + f"failed (worst residual {worst:.2g})"))
    pen_res = max(r.residual for r in pen.values())
    rows.append(("end-pose residual, penalty + BFGS (max)", f"{pen_res:.2g}", "<= 1e-9",
                 status(pen_res <= POSE_TOL), "weights 1e2..1e8, warm-started"))

    # energies
    cmp_an = compare(an, feed, SAME_JOINTS)
    cmp_fd = compare(fd, feed, SAME_JOINTS)
    cmp_pen = compare(pen, feed, SAME_BASIN)
    matched = [p for p in POINTS_ALL if an[p].success and cmp_an[p]["same"]]
    higher = [p for p in POINTS_ALL if an[p].success and not cmp_an[p]["same"]]
    failed = n_all - sum(r.success for r in an.values())
    worst_rel = max((abs(cmp_an[p]["rel"]) for p in matched), default=float("nan"))
    higher_text = ", ".join(f"{g} {a:+.0f}: {100 * cmp_an[(g, a)]['rel']:+.2f}%"
                            for g, a in higher)
    rows.append(("max |E_SLSQP - E_feedload| / E, same minimum", f"{worst_rel:.2g}", "", "",
                 f"SLSQP analytic on feedload's minimum at {len(matched)}/{n_all} points; "
                 + f"on another minimum at {len(higher)} ({higher_text or '-'}); "
                 + f"failed at {failed}"))
    feed_higher = [p for p in an if cmp_an[p]["feed_higher"]]
    feed_higher += [p for p in fd if cmp_fd[p]["feed_higher"]]
    checked_an = sum(r.success for r in an.values())
    checked_fd = sum(r.success for r in fd.values())
    rows.append(("feedload energy above a converged SLSQP one", f"{len(feed_higher)} points",
                 "0", status(not feed_higher),
                 f"checked at {checked_an} SLSQP-analytic + {checked_fd} SLSQP-FD converged "
                 + "points, tolerance 1e-9 relative"
                 + (f": {points_text(feed_higher)}" if feed_higher else "")))
    fd_same = [p for p in fd if fd[p].success and cmp_fd[p]["same"]]
    fd_rel = max((abs(cmp_fd[p]["rel"]) for p in fd_same), default=float("nan"))
    rows.append(("max |E_SLSQP-FD - E_feedload| / E, same minimum", f"{fd_rel:.2g}", "", "",
                 f"on feedload's minimum at {len(fd_same)}/{len(fd)} points"))
    basin = ", ".join(f"{g} {a:+.0f}: {'yes' if cmp_pen[(g, a)]['same'] else 'no'}"
                      for g, a in POINTS_PENALTY)
    rows.append(("(E_penalty - E_feedload) / E",
                 ", ".join(f"{cmp_pen[p]['rel']:+.2g}" for p in POINTS_PENALTY), "", "",
                 f"near feedload's minimum (1e-2 rad): {basin}; "
                 + "can be < 0 because the penalty leaves the end pose open"))

    # sweeps
    for key, label, target in (("1a", "sweep 1 deg, first run", TARGETS["sweep1_s"]),
                               ("1b", "sweep 1 deg, second run", TARGETS["sweep1_s"]),
                               ("01", "sweep 0.1 deg", TARGETS["sweep01_s"])):
        s = sweeps[key]
        note = f"CLI subprocess, start-up included; CPU (user+sys) {s['cpu']:.2f} s"
        if s["solve"] is not None:
            note += f"; summary.json wall_time_s {s['solve']:.2f} s"
        if s["changed"]:
            note += ("; library source changed during the run (numba recompiles): "
                     + ", ".join(s["changed"]))
        if s["rc"]:
            note += f"; FAILED rc={s['rc']}: {s['error']}"
        rows.append((f"{label}: wall", f"{s['wall']:.2f} s", f"< {target:g} s",
                     status(s["rc"] == 0 and s["wall"] < target), note))
        limit = TARGETS["sweep01_GiB"] if key == "01" else None
        rows.append((f"{label}: peak memory", f"{s['peak'] / 2**20:.0f} MiB",
                     f"< {limit:g} GiB" if limit else "",
                     status(s["peak"] < limit * 2**30) if limit else "",
                     f"max RSS from {s['tool']}"))

    rows.append(("CLI start-up: python + feedload imports", f"{sweeps['startup']:.2f} s", "", "",
                 "fresh interpreter importing feedload.cli, workflows.sweep, io and solver.kernels, median of 3; "
                 + "part of every sweep's wall time"))

    # scaling; the energy converges with n (discretisations differ by < 3%), so an energy
    # far above the lowest at any n means the search missed the lowest minimum
    energies = [s["energy"] for s in (*scaling.values(), *scaling_192.values())
                if np.isfinite(s["energy"])]
    best = min(energies, default=float("nan"))
    for n in SCALING_N:
        s = scaling[n]
        note = f"48 starts: ok {s['ok']}/12, E(-20)={s['energy']:.4g} J"
        if s["energy"] > 1.05 * best:
            note += f" (missed the lowest minimum: ~{best:.4g} J)"
        note += f", CPU {fmt_time(s['cpu_per_att'])}/att"
        if n in scaling_192:
            s192 = scaling_192[n]
            note += (f"; {POINT_SEEDS} starts: {fmt_time(s192['per_att'])}/att, "
                     + f"ok {s192['ok']}/12, E(-20)={s192['energy']:.4g} J")
        rows.append((f"scaling helix n={n}: time/attitude", fmt_time(s["per_att"]), "", "",
                     note))
    ratio = scaling[200]["per_att"] / scaling[10]["per_att"]
    ratio192 = scaling_192[200]["per_att"] / scaling_192[10]["per_att"]
    ratio_cpu = scaling[200]["cpu_per_att"] / scaling[10]["cpu_per_att"]
    note = f"48 starts, n=200 ok {scaling[200]['ok']}/12"
    if scaling[200]["ok"] < SCALING_ANGLES.size:
        note += " (the time of a failed search)"
    note += (f"; CPU-time ratio {ratio_cpu:.3g}; {POINT_SEEDS} starts: {ratio192:.3g} "
             + f"({status(ratio192 <= TARGETS['scaling'])})")
    rows.append(("scaling t(200)/t(10)", f"{ratio:.3g}", f"<= {TARGETS['scaling']:g}",
                 status(ratio <= TARGETS["scaling"]), note))
    return rows


def main():
    quick = "--quick" in sys.argv
    repeats = 1 if quick else 3
    bench_start = time.perf_counter()
    info = machine_info()
    load_before = os.getloadavg()
    stamp_before = library_stamp()
    log(f"machine: {info['nproc']} cpu, {info['cpu']}; load {load_before[0]:.2f}")

    # sweeps first, so that the first one sees the numba cache as the repository left it;
    # their solve cache is this run's own, so that "first run" solves
    solve_cache = tempfile.mkdtemp(prefix="feedload-bench-cache-")
    os.environ["FEEDLOAD_CACHE_DIR"] = solve_cache
    sweeps = {}
    log("sweep 1 deg (first run)")
    sweeps["1a"] = run_sweep([])
    log(f"  {sweeps['1a']['wall']:.2f} s, {sweeps['1a']['peak'] / 2**20:.0f} MiB")
    log("sweep 1 deg (second run)")
    sweeps["1b"] = run_sweep([])
    log(f"  {sweeps['1b']['wall']:.2f} s, {sweeps['1b']['peak'] / 2**20:.0f} MiB")
    log("sweep 0.1 deg")
    sweeps["01"] = run_sweep(["--train", "-180:180:0.1", "--elev", "-10:85:0.1"])
    log(f"  {sweeps['01']['wall']:.2f} s, {sweeps['01']['peak'] / 2**20:.0f} MiB")
    sweeps["startup"] = startup_time()

    probs = problems(load_config(CONFIG))
    start = time.perf_counter()
    for guide in ANGLES:  # load (or compile) the numba kernels before timing
        solve_guide(probs[guide], [ANGLES[guide][0]], seeds=4)
    cold = time.perf_counter() - start
    log(f"feedload warm-up {cold:.2f} s; timing batch and single-point solves")
    batch, single = time_feedload(probs, repeats)
    feed = {(g, a): batch[g]["solutions"][a] for g, a in POINTS_ALL}
    log(f"  batch lower {fmt_time(batch['lower']['per_att'])}/att, "
        f"upper {fmt_time(batch['upper']['per_att'])}/att")

    log("SLSQP analytic, all points")
    an = run_baseline(slsqp_analytic, probs, POINTS_ALL, "SLSQP-analytic")
    log("SLSQP finite-difference, 4 points")
    fd = run_baseline(slsqp_fd, probs, POINTS_FD, "SLSQP-FD")
    log("penalty + BFGS, 2 points")
    pen = run_baseline(penalty_bfgs, probs, POINTS_PENALTY, "penalty+BFGS")

    log("scaling, helical guide")
    scaling = time_scaling(48)
    if time.perf_counter() - bench_start < BUDGET_FOR_MORE_STARTS_S:
        scaling_192 = time_scaling(POINT_SEEDS, (SCALING_N[0], SCALING_N[-1]))
    else:  # keep the whole run under 10 minutes
        log("  skipping the 192-start scaling run (time budget)")
        nan = {"per_att": float("nan"), "cpu_per_att": float("nan"), "ok": 0,
               "energy": float("nan"), "minima": 0}
        scaling_192 = {n: nan for n in (SCALING_N[0], SCALING_N[-1])}

    # ----------------------------------------------------------------------- the table
    rows = build_rows(repeats, batch, single, feed, an, fd, pen, sweeps, scaling, scaling_192)
    rows.insert(3, ("feedload first call in this process", fmt_time(cold), "", "",
                    "numba kernels loaded from cache, or compiled if the source changed; "
                    + "in no other figure"))
    shutil.rmtree(solve_cache, ignore_errors=True)
    changed = changed_files(stamp_before, library_stamp())
    total = time.perf_counter() - bench_start
    rows.append(("benchmark total wall time", f"{total:.0f} s", "< 600 s", status(total < 600),
                 f"load average {load_before[0]:.2f} at start, "
                 + f"{os.getloadavg()[0]:.2f} at end, {info['nproc']} cores"))
    table = render(rows)
    print(table)

    # ----------------------------------------------------------------------- results.md
    def energy(result):
        return f"{result.energy_J:.10g}" if result.success else "fail"

    cmp_an = compare(an, feed, SAME_JOINTS)
    detail = []
    for p in POINTS_ALL:
        f = feed[p]
        s48, s192 = single[p]["48"]["solution"], single[p]["192"]["solution"]
        a = an[p]
        c = cmp_an[p]
        detail.append((
            f"{p[0]} {p[1]:+.0f}", f"{f.energy_J:.10g}", str(f.n_minima),
            f"{f.energy_gap_J:.4g}" if f.energy_gap_J is not None else "-",
            f"{f.constraint_residual:.1e}",
            f"{energy(s48)} ({fmt_time(single[p]['48']['seconds'])})",
            f"{energy(s192)} ({fmt_time(single[p]['192']['seconds'])})",
            (f"{a.energy_J:.10g}" if a.success else f"fail: {a.message[:40]}")
            + f" ({fmt_time(a.seconds)})"
            + (f" [minimum #{c['rank']}]" if a.success and c["rank"] else ""),
            f"{a.residual:.1e}",
            (f"{fd[p].energy_J:.10g} ({fmt_time(fd[p].seconds)}) res {fd[p].residual:.1e}"
             if p in fd else "-") + ("" if p not in fd or fd[p].success else " fail"),
            (f"{pen[p].energy_J:.10g} ({fmt_time(pen[p].seconds)}) res {pen[p].residual:.1e}"
             if p in pen else "-"),
        ))
    detail_table = render(detail, header=(
        "#", "point", "feedload E [J]", "minima", "gap [J]", "residual",
        "single 48 E (time)", f"single {POINT_SEEDS} E (time)", "SLSQP analytic E (time)",
        "SLSQP res", "SLSQP FD", "penalty+BFGS"))
    versions = ", ".join(f"{k} {v}" for k, v in info["versions"].items())
    dirty = ", ".join(info["dirty"]) or "none"
    text = f"""# feedload benchmark results

- date: {info['date']}
- machine: `nproc` = {info['nproc']}, CPU: {info['cpu']}
- python {info['python']}, {versions}
- commit {info['commit']}; files modified or untracked at run time: {dirty}
- library sources changed while the benchmark ran: {', '.join(changed) or 'none'}
- load average: {load_before[0]:.2f} at start, {os.getloadavg()[0]:.2f} at end (other work
  shares this machine; timings are wall clock)
- command: `python bench/bench.py` from the repository root{' (--quick)' if quick else ''};
  total {total:.0f} s; feedload numba warm-up in-process {cold:.2f} s (not in any timing)

Method: every solver starts from the straight guide (all joints 0) and runs single-threaded;
feedload with `solve_guide` (workers=1). "batch" = one call per guide on all its angles,
per attitude = wall / number of angles; "single point" = one call per angle. Ratios are
per-attitude times on the same points. Sweeps: CLI subprocess, default threads (every core).
Scaling: helical test guide (bench.py `helical_guide`: length 2 m, quarter turn of radius
0.4 m, 5% slack, k = EI/l), 12 angles from -20 to 20 deg.

{table}

## Per-point detail (example mount)

feedload E is the batch result (lowest certified minimum, number of distinct minima and
gap to the next). SLSQP "minimum #k" means it converged to feedload's k-th lowest minimum.

{detail_table}
"""
    (HERE / "results.md").write_text(text)
    log(f"wrote {HERE / 'results.md'} ({total:.0f} s)")


if __name__ == "__main__":
    main()
