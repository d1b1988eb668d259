"""One variant's sweep and metrics, run in a worker."""

from __future__ import annotations

import os
import time
import traceback

from feedload.config import parse_config
from feedload.workflows.study.metrics import variant_metrics


def import_variant_modules() -> None:
    """What a worker needs to run a variant, imported (the study's workers start with it)."""
    import feedload.io.sweepdir  # noqa: F401
    import feedload.workflows.sweep  # noqa: F401


def solve_variant(variant_id, text, source_path=None, train=None, elevation=None, model=None,
                  keep_maps=True, workers=1, config=None, cache_setting=None) -> dict:
    """Run one variant's sweep (in a worker) and return its metrics, and its tables if
    ``keep_maps``. ``config``: ``text`` parsed, when the caller has it (else it is parsed
    here). ``cache_setting``: the solve cache to use (:func:`feedload.io.cache.setting` of
    the process that sent the work; None: this process's environment). An exception comes
    back as ``{'variant_id', 'error'}``, not raised."""
    from feedload.io.cache import using
    with using(cache_setting):
        return _solve_variant(variant_id, text, source_path, train, elevation, model,
                              keep_maps, workers, config)


def _solve_variant(variant_id, text, source_path, train, elevation, model, keep_maps,
                   workers, config) -> dict:
    start = time.perf_counter()
    try:
        from feedload.io.cache import remembered_entries
        from feedload.workflows.sweep import run_metadata, run_sweep
        if config is None:
            config = parse_config(text, source_path)
        with remembered_entries():  # the variants share guides: check each entry once
            result = run_sweep(config, train=train, elevation=elevation, model=model,
                               workers=workers, with_attitudes=keep_maps)
        metrics = variant_metrics(result)
        result.summary.update(run_metadata(
            config, train, elevation,
            config_name=f"variants/{variant_id}/config.yaml (a variant of "
                        f"{os.path.abspath(source_path) if source_path else 'a config'})"))
    except Exception as exc:  # noqa: BLE001 - reported per variant; the study goes on
        return {"variant_id": variant_id, "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc()}
    out = {"variant_id": variant_id, "error": None, "metrics": metrics,
           "wall_time_s": round(time.perf_counter() - start, 3),
           "models": list(result.models), "summary": result.summary,
           "run_id": result.run_id}
    if keep_maps:
        from feedload.io.sweepdir import sweep_tables
        out["tables"] = sweep_tables(result)
    return out
