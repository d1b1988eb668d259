"""Design studies: many full sweeps of one mount, with some config fields varied.

A study takes a base config and one or more ``--vary FIELD=VALUES`` options:

- ``FIELD`` is a dotted config path (``chain.speed``, ``guides.lower.pieces``,
  ``guides.upper.stiffness.bend_y``; a component of a vector field by its index,
  ``gravity.1``). It must exist in the base config, or be one of the optional fields
  (:data:`feedload.config.OPTIONAL_FIELDS`: ``chain.fixed_guide_force``, ``load_model``,
  ``gravity``, ``assembly.*``, ``guides.*.limits.*``).
  ``guides.*.pieces`` takes integers, ``load_model`` and ``guides.*.moves_with`` take their
  names, every other field takes numbers.
- ``VALUES`` is ``START:STOP:STEP`` (inclusive, like the grid ranges) or a comma list.

Several options form their Cartesian product, in the order given, the last varying fastest
(:func:`plan_study`). With ``sample=N`` a Latin hypercube of N points is drawn instead
(``scipy.stats.qmc.LatinHypercube(d, rng=seed)``): a range field takes continuous values in
``[START, STOP]`` (the step is ignored, ``START:STOP`` suffices; drawn values are rounded to
6 significant digits), integer fields and comma lists take one of their values, the
hypercube's coordinate picking the value's stratum.

Every variant is the base YAML with the varied fields replaced, validated by
:func:`feedload.config.parse_config` and by the reach check of ``feedload validate`` before
anything runs; an invalid one is reported with its reason and skipped.

Variant ids are ``v<index>-<hash>``: the index in the product (or sample) order, zero-padded
to at least 4 digits, and the first 6 hex digits of the SHA-1 of the varied values as JSON
(``[[field, value], ...]``). The same command gives the same ids, and ids sort in plan order.

Each variant runs a full sweep (:func:`feedload.workflows.sweep.run_sweep`). The work goes through
joblib on one of two backends, ``loky`` (local processes) or ``dask`` (a
``dask.distributed`` cluster), in one of two units: a whole *variant* per task (each sweep
single-threaded in its worker), or a *sweep* at a time with the solver's own work items
(the multi-starts at the anchor angles and the continuation walks, see
:mod:`feedload.solver.equilibrium`) spread over the workers, so that one large sweep also uses the
whole cluster. The solver's result does not depend on how its items are shared out, so the
results are identical for every backend, unit and worker count.

Files under the output directory ``DIR`` (all written atomically):

- ``study.json``: the plan (base config, varied fields, grid, model, every variant with
  its values, the invalid ones with their reasons);
- ``variants/<id>/``: ``config.yaml`` (the variant's config), the sweep's files
  ``loadmap.parquet lower.parquet upper.parquet attitudes.parquet branches.parquet
  summary.json`` (not with
  ``summary_only``), and ``row.json``, the variant's study row, written last: a variant is
  finished when its ``row.json`` exists, and a resumed study runs only the others. A
  variant's files are written as one set (:func:`feedload.io.atomic_set`) and carry one
  run id; a resume refuses a variant whose files disagree;
- ``study.parquet``: one row per valid variant, sorted by ``index`` (see
  :data:`METRIC_DOC` for the columns), written when every variant has finished;
- ``.feedload-lock`` while the study runs (:mod:`feedload.io.outdir`): a second study into
  ``DIR`` is refused.

The package, one module per job (each imports only those above it):

- :mod:`.fields`: dotted config paths, their kind (:func:`field_kind`) and
  :func:`set_field`;
- :mod:`.vary`: one ``--vary`` parsed (:class:`Vary`, :func:`parse_vary`);
- :mod:`.plan`: the variants, each validated (:class:`Plan`, :func:`plan_study`);
- :mod:`.metrics`: a variant's row from its sweep (:func:`variant_metrics`,
  :data:`METRIC_DOC`);
- :mod:`.variant`: one variant's sweep in a worker (:func:`solve_variant`);
- :mod:`.files`: the output directory, the variants' files and study.parquet;
- :mod:`.backends`: the loky or dask workers (:class:`Workers`);
- :mod:`.table`: the study as text (:func:`format_table`, and which guides' shapes the
  varied fields change, :func:`shaping_text`);
- :mod:`.run`: :func:`run_study`;
- :mod:`.weight_folds`: where a guide's lowest branch folds as its ``mass_per_piece``
  grows (:func:`weight_folds`, :func:`weight_fold_text`).

The study's picture is :func:`feedload.viz.study.plot_study`.
"""

from __future__ import annotations

from feedload.workflows.study.backends import Workers
from feedload.workflows.study.fields import OPTION, field_kind, set_field, vary_error
from feedload.workflows.study.files import (
    VARIANT_FILES,
    StudyError,
    check_output,
    finished_rows,
    start_output,
    study_table,
    write_study_table,
    write_variant,
)
from feedload.workflows.study.metrics import METRIC_DOC, variant_metrics
from feedload.workflows.study.plan import (
    MAX_VARIANTS,
    SAMPLE_DIGITS,
    Plan,
    Variant,
    plan_study,
    variant_id,
)
from feedload.workflows.study.run import SMALL_SHARED_STUDY, StudyOutcome, run_study
from feedload.workflows.study.table import (
    format_table,
    max_load_text,
    shaping_text,
    values_text,
)
from feedload.workflows.study.variant import import_variant_modules, solve_variant
from feedload.workflows.study.vary import MAX_VALUES, Vary, parse_vary
from feedload.workflows.study.weight_folds import (
    WeightFold,
    mass_fields,
    weight_fold_text,
    weight_folds,
)

__all__ = [
    "MAX_VALUES", "MAX_VARIANTS", "METRIC_DOC", "OPTION", "SAMPLE_DIGITS",
    "SMALL_SHARED_STUDY", "VARIANT_FILES", "Plan", "StudyError", "StudyOutcome", "Variant",
    "Vary", "Workers", "check_output", "field_kind", "finished_rows", "format_table",
    "import_variant_modules", "max_load_text", "parse_vary", "plan_study", "run_study",
    "set_field", "shaping_text", "solve_variant", "start_output", "study_table",
    "values_text",
    "variant_id", "variant_metrics", "vary_error", "write_study_table", "write_variant",
    "WeightFold", "mass_fields", "weight_fold_text", "weight_folds",
]
