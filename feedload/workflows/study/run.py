"""Running a study: the pending variants on the workers, their files as each finishes."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from feedload import arguments
from feedload.config import parse_config
from feedload.workflows.study.backends import Workers
from feedload.workflows.study.files import (
    StudyError,
    check_output,
    start_output,
    study_table,
    write_study_table,
    write_variant,
)
from feedload.workflows.study.plan import Plan
from feedload.workflows.study.table import max_load_text, values_text
from feedload.workflows.study.variant import solve_variant


@dataclass
class StudyOutcome:
    """What :func:`run_study` did: the ``table`` (study.parquet's rows), the ids ``ran`` now
    and ``reused`` from an earlier run, and ``errors`` {id: message}."""

    table: pd.DataFrame
    ran: list = field(default_factory=list)
    reused: list = field(default_factory=list)
    errors: dict = field(default_factory=dict)
    unit: str = ""
    workers: str = ""
    path: Path | None = None


#: a study of at most this many pending variants whose guides are all shared runs them in
#: its own process (unit 'auto', local workers): each is then a cache read, its loads and
#: its files (feedload.workflows.derived), and starting worker processes costs more
#: (measured in docs/performance.md)
SMALL_SHARED_STUDY = 64


def _shared_guides(plan, pending) -> tuple[list, bool]:
    """The guide solves ((problem, angles, options)) that two or more pending variants share
    (a study of fields that shape no guide, :meth:`Plan.shaped_guides`, shares them all),
    and whether every guide of every pending variant is among them. ([], False) without
    the solve cache. The solve cache's keys decide, so that variants share a guide's solve
    exactly when its problem is the same (with its pieces' weights)."""
    from feedload.io.cache import branches_key, enabled
    from feedload.workflows.sweep import guide_solves
    if not enabled() or len(pending) < 2:
        return [], False
    calls, users = {}, {}
    for variant in pending:
        config = variant.config if variant.config is not None else parse_config(
            variant.text, plan.config.source_path)
        for problem, angles, options in guide_solves(config, plan.train,
                                                     plan.elevation).values():
            key = branches_key(problem, angles, **options)
            calls[key] = (problem, angles, options)
            users[key] = users.get(key, 0) + 1
    shared = [calls[key] for key in calls if users[key] > 1]
    return shared, len(shared) == len(calls)


def _solve_shared_guides(shared, pool, echo):
    """Solve once, into the solve cache, the ``shared`` guides (:func:`_shared_guides`); the
    variants then read them."""
    from feedload.io.cache import cached_branches
    if shared:
        echo(f"solving {len(shared)} guide{'s' * (len(shared) != 1)} shared by several "
             "variants once")
    for problem, angles, options in shared:
        cached_branches(problem, angles, workers=pool.solver_workers(), **options)


def _auto_unit(pending, pool, all_shared) -> str:
    """The work unit 'auto' takes: 'sweep' (one variant at a time, in this process, its
    solver work on the workers) for a small study of shared guides on local workers
    (SMALL_SHARED_STUDY) or when fewer variants are pending than there are workers, else
    'variant'."""
    if pool.backend == "loky" and all_shared and len(pending) <= SMALL_SHARED_STUDY:
        return "sweep"
    return "variant" if len(pending) >= pool.n_jobs else "sweep"


def run_study(plan: Plan, out, *, backend="loky", scheduler=None, workers=None, unit="auto",
              summary_only=False, resume=False, overwrite=False, echo=None,
              progress=None) -> StudyOutcome:
    """Run every valid variant of ``plan`` not yet finished in ``out`` and write the study.

    Parameters
    ----------
    plan : Plan  From :func:`plan_study`
    out : path  Output directory
    backend : {'loky', 'dask'}
    scheduler : str or None  dask scheduler address; None starts a LocalCluster of
        ``workers`` single-threaded worker processes
    workers : int or None  Workers (None or -1: every local core; with a scheduler, every
        worker thread of the cluster)
    unit : {'auto', 'variant', 'sweep'}  Work unit: one variant per task, or one sweep at a
        time with its solver work spread over the workers; 'auto' takes 'variant' when at
        least as many variants are pending as there are workers
    summary_only : bool  Keep only each variant's row, not its maps
    resume : bool  Keep the finished variants of an earlier run of the same plan
    overwrite : bool  Delete an earlier study in ``out`` first
    echo : callable(str) or None  Progress lines
    progress : callable(done, total) or None  Called as each pending variant finishes

    Raises
    ------
    StudyError
    feedload.errors.ArgumentError  an argument of another type or out of its range
    """
    _study_arguments(plan, out, backend, scheduler, workers, unit, summary_only, resume,
                     overwrite, echo, progress)
    echo = echo or (lambda line: None)
    if not plan.valid:
        raise StudyError("no valid variant to run")
    from feedload.io.outdir import check_not_a_file, claim
    out = check_not_a_file(out)
    pool = Workers(backend, scheduler, workers)   # checks options before touching files
    check_output(out, plan, resume=resume, overwrite=overwrite, summary_only=summary_only)
    with claim(out, notify=echo):  # one study at a time in ``out``
        return _run_study(plan, out, pool, unit=unit, summary_only=summary_only,
                          resume=resume, overwrite=overwrite, echo=echo, progress=progress)


def _study_arguments(plan, out, backend, scheduler, workers, unit, summary_only, resume,
                     overwrite, echo, progress) -> None:
    """:func:`run_study`'s arguments checked (:mod:`feedload.arguments`), before any file
    is touched."""
    import os
    if not isinstance(plan, Plan):
        raise arguments.ArgumentError("plan", "must be a Plan (from plan_study), got "
                                      f"{type(plan).__name__}")
    if not isinstance(out, (str, os.PathLike)):
        raise arguments.ArgumentError("out", "must be a directory path (str or Path), got "
                                      f"{type(out).__name__}")
    arguments.choice(backend, "backend", ("loky", "dask"))
    if scheduler is not None and not isinstance(scheduler, str):
        raise arguments.ArgumentError("scheduler", "must be a dask scheduler address (str) "
                                      f"or None, got {type(scheduler).__name__}")
    arguments.workers(workers, none_ok=True)
    arguments.choice(unit, "unit", ("auto", "variant", "sweep"))
    for name, value in (("summary_only", summary_only), ("resume", resume),
                        ("overwrite", overwrite)):
        arguments.flag(value, name)
    if resume and overwrite:
        raise arguments.ArgumentError("resume", "excludes overwrite: keep an earlier run or "
                                      "delete it, not both")
    arguments.callback(echo, "echo")
    arguments.callback(progress, "progress")


def _run_study(plan, out, pool, *, unit, summary_only, resume, overwrite, echo,
               progress=None):
    done = check_output(out, plan, resume=resume, overwrite=overwrite,
                        summary_only=summary_only)
    pending = [v for v in plan.valid if v.id not in done]
    outcome = StudyOutcome(table=pd.DataFrame(), reused=[v.id for v in plan.valid
                                                         if v.id in done])
    if resume:
        echo(f"resume: {len(outcome.reused)} of {len(plan.valid)} variants finished earlier"
             + (f" ({', '.join(outcome.reused)})" if outcome.reused else "")
             + f"; running {len(pending)}")
    rows = dict(done)
    by_id = {v.id: v for v in plan.valid}

    def finish(result):
        variant = by_id[result["variant_id"]]
        if progress is not None:
            progress(len(outcome.ran) + len(outcome.errors) + 1, len(pending))
        if result["error"]:
            outcome.errors[variant.id] = result["error"]
            echo(f"  {variant.id}  {values_text(variant.values)}  ERROR {result['error']}")
            return
        rows[variant.id] = write_variant(out, variant, result)
        outcome.ran.append(variant.id)
        row = rows[variant.id]
        echo(f"  ran {variant.id}  {values_text(variant.values)}  "
             f"{max_load_text(row, result['models'])}  failed cells {row['failed_cells']}  "
             f"({row['wall_time_s']:.1f} s)")

    if not pending:
        start_output(out, plan, overwrite=overwrite, summary_only=summary_only)
    else:
        with pool:  # connect first: a cluster that is not there leaves no files
            start_output(out, plan, overwrite=overwrite, summary_only=summary_only)
            outcome.workers = pool.describe()
            shared, all_shared = _shared_guides(plan, pending)
            chosen = unit if unit != "auto" else _auto_unit(pending, pool, all_shared)
            outcome.unit = chosen
            echo(f"running {len(pending)} variant{'s' * (len(pending) != 1)} on "
                 f"{outcome.workers}, one {chosen} per work unit")
            common = {"source_path": plan.config.source_path, "train": plan.train,
                      "elevation": plan.elevation, "model": plan.model,
                      "keep_maps": not summary_only}
            booting = pool.start_workers() if chosen == "variant" else None
            _solve_shared_guides(shared, pool, echo)
            if booting is not None:
                booting.join()
            if chosen == "variant":
                # the cache setting goes with each task: a worker's environment (a dask
                # worker on another machine, a loky worker started earlier) is not this one
                from feedload.io.cache import setting
                calls = [((v.id, v.text), {**common, "workers": 1, "config": v.config,
                                           "cache_setting": setting()})
                         for v in pending]
                for result in pool.imap(solve_variant, calls):
                    finish(result)
            else:
                for v in pending:
                    finish(solve_variant(v.id, v.text, workers=pool.solver_workers(),
                                         config=v.config, **common))
    outcome.table = study_table(plan, rows)
    if len(outcome.table):
        outcome.path = write_study_table(out, plan, outcome.table)
    return outcome
