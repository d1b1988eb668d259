"""A sweep's directory as one set of files: written as a whole, read back only when whole.

``write_sweep`` writes ``loadmap.parquet lower.parquet upper.parquet attitudes.parquet
branches.parquet summary.json`` (and any extra member a caller adds) with
:func:`feedload.io.atomic_set`: a failed write leaves the complete earlier set, a finished
one the complete new set. Every member carries the sweep's *run id* (Parquet: the
``run_id`` of the ``feedload`` schema metadata; ``summary.json``: its ``run_id`` field),
the digest of what the results depend on (feedload version, config text, grid, load model,
options): equal ids mean the same inputs and so the same results. ``summary.json`` comes
last, sealed (:func:`feedload.io.seal`) and with the SHA-256 of every other member.
``read_sweep`` reads the set back and refuses, in one line naming the files, a directory
whose members disagree, a member that does not parse, and one changed since it was
written.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from feedload import io
from feedload.errors import UsageProblem

GUIDES = ("lower", "upper")
TABLES = ("loadmap", "lower", "upper", "attitudes", "branches")
SUMMARY = "summary.json"
#: member -> its table in feedload.io.schema (units, dtypes and docs of its columns)
SCHEMA_TABLE = {"loadmap": "loadmap", "lower": "guide", "upper": "guide",
                "attitudes": "attitudes", "branches": "branches"}
#: the members of a sweep's set, in the order they are written
SWEEP_FILES = tuple(f"{name}.parquet" for name in TABLES) + (SUMMARY,)
#: files drawn from a sweep's set: deleted when a new set replaces it (they describe the
#: old one); ``feedload plot`` and ``report`` draw them again
DERIVED = ("report.html",)
#: the folder of the pictures drawn from a sweep's set (``feedload plot``)
PLOTS = "plots"
#: the names of the pictures feedload draws into :data:`PLOTS` (other files there are not
#: feedload's and are left alone)
PICTURES = ("loadmap.png", "envelope.png", "*_vs_train.png", "*_vs_elevation.png",
            "attitude_T*_E*.png")
#: the slew to the worst envelope cell (feedload.workflows.envelope): a plain CSV that
#: ``feedload path --trajectory`` reads, part of the set but without a run id
WITNESS = "witness_slew.csv"


class SweepDirError(UsageProblem):
    """A directory that holds no complete, readable sweep (one line naming the file)."""


def run_id(key: dict) -> str:
    """The run id of a sweep made with ``key`` (see the module docstring)."""
    return io.digest(key)[:16]


def sweep_tables(result) -> dict:
    """{name: table} of a :class:`feedload.workflows.sweep.SweepResult`, in :data:`TABLES` order."""
    tables = {"loadmap": result.loadmap, **result.guides, "attitudes": result.attitudes}
    if result.branches is not None:
        tables["branches"] = result.branches
    return tables


def stage_sweep(staged, tables: dict, summary: dict, model: str, config_text: str,
                identity: str, extra=None) -> None:
    """Write a sweep's ``tables``, then the ``extra`` members ({name: callable(path)}), then
    ``summary`` into ``staged`` (an open :func:`feedload.io.atomic_set`), each carrying the
    run id ``identity``.

    The summary is written last and sealed (:func:`feedload.io.seal`), with the SHA-256 of
    every member staged before it (``file_digests``): :func:`read_sweep` then refuses a
    member changed after it was written."""
    meta = io.file_metadata(model, config_text, None, {"run_id": identity})
    for name, frame in tables.items():
        io.write_table(frame, staged.path(f"{name}.parquet"), meta, table=SCHEMA_TABLE[name])
    for name, write in (extra or {}).items():
        write(staged.path(name))
    digests = {name: io.file_digest(staged.staging / name) for name in staged.names
               if (staged.staging / name).is_file()}
    io.write_json(io.seal({**summary, "run_id": identity, "file_digests": digests}),
                  staged.path(SUMMARY))


def write_sweep(directory, result, extra=None) -> Path:
    """Write the set of a :class:`~feedload.workflows.sweep.SweepResult` into ``directory``,
    replacing an earlier set as a whole; :func:`read_sweep` reads it back.

    Parameters
    ----------
    directory : str or path-like  Created when missing
    result : SweepResult  From :func:`feedload.run_sweep`
    extra : dict or None  {name: callable(path)} further members written into the same
        set after the sweep's own (e.g. a cache, a table of witnesses)

    Returns
    -------
    pathlib.Path  The directory

    Raises
    ------
    feedload.errors.ArgumentError  ``directory`` that is no path, ``result`` that is no
        SweepResult, ``extra`` not of its form, before anything is written
    feedload.errors.OutputError  When a write fails; ``directory`` then keeps its earlier set
    """
    from feedload import arguments
    directory = arguments.path(directory, "directory")
    # a SweepResult by what it holds (io sits below the workflows and does not import them)
    if not all(hasattr(result, name) for name in ("models", "loadmap", "guides", "attitudes",
                                                   "summary", "run_id", "config")):
        raise arguments.ArgumentError("result", "must be a SweepResult (run_sweep's), got "
                                      f"{arguments.shown(result)}")
    if extra is not None and not (isinstance(extra, dict) and all(
            isinstance(name, str) and name and Path(name).name == name and name not in
            SWEEP_FILES and callable(write) for name, write in extra.items())):
        raise arguments.ArgumentError("extra", "must be None or a dict of plain file names "
                                      "(not a sweep member's) to callables write(path), got "
                                      f"{arguments.shown(extra)}")
    model = "both" if len(result.models) > 1 else result.models[0]
    # the config stored is the one solved: its canonical text, which the run id digests
    config_text = result.config.canonical_text
    directory = Path(directory)
    members = {}
    if getattr(result, "witness", None) is not None:
        members[WITNESS] = lambda path: io.write_table(result.witness, path, {},
                                                       table="witness")
    members.update(extra or {})
    drawn = tuple(f"{PLOTS}/{name}" for name in drawn_pictures(directory))
    with io.atomic_set(directory, replaces=SWEEP_FILES + (WITNESS,) + DERIVED + drawn) \
            as staged:
        stage_sweep(staged, sweep_tables(result), result.summary, model, config_text,
                    result.run_id, extra=members)
    return directory


def drawn_pictures(directory) -> list[str]:
    """The names of the pictures in ``directory/plots/`` that feedload draws (see
    :data:`PICTURES`): they describe one set, and a new set or a new set of pictures
    replaces them all."""
    folder = Path(directory) / PLOTS
    if not folder.is_dir():
        return []
    return sorted({path.name for pattern in PICTURES for path in folder.glob(pattern)
                   if path.is_file()})


# ----------------------------------------------------------------------------- reading


def _reason(err) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


def read_table(path) -> pd.DataFrame:
    """A Parquet member as the sweep made it: list columns as lists, its units in
    ``attrs['units']``; or :class:`SweepDirError` naming it."""
    try:
        frame = pd.read_parquet(path)
    except (OSError, ValueError, pa.ArrowException) as err:
        raise SweepDirError(f"{path} is not a readable Parquet file ({_reason(err)}); "
                            "run the sweep again to write it") from None
    for name in frame.columns:
        if frame[name].dtype == object and len(frame) and any(
                isinstance(value, np.ndarray) for value in frame[name]):
            frame[name] = [value.tolist() if isinstance(value, np.ndarray) else value
                           for value in frame[name]]
    frame.attrs["units"] = table_metadata(path).get("units", {})
    return frame


def table_metadata(path) -> dict:
    """The ``feedload`` metadata of a Parquet member ({} when it has none), or
    :class:`SweepDirError` when the file does not parse."""
    try:
        schema = pq.read_schema(path)
    except (OSError, ValueError, pa.ArrowException) as err:
        raise SweepDirError(f"{path} is not a readable Parquet file ({_reason(err)}); "
                            "run the sweep again to write it") from None
    raw = (schema.metadata or {}).get(io.METADATA_KEY)
    if raw is None:
        return {}
    try:
        meta = json.loads(raw)
    except ValueError as err:
        raise SweepDirError(f"{path} has damaged feedload metadata ({_reason(err)})") \
            from None
    return meta if isinstance(meta, dict) else {}


def read_json(path) -> dict:
    """A JSON member (an object), or :class:`SweepDirError` naming it."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise SweepDirError(f"{path} is not readable JSON ({_reason(err)}); run the "
                            "sweep again to write it") from None
    if not isinstance(data, dict):
        raise SweepDirError(f"{path} is not a JSON object; run the sweep again to write it")
    if not io.seal_holds(data):
        raise changed_since_written(path)
    return data


def changed_since_written(path, how="its checksum does not match") -> SweepDirError:
    """The error for a member whose content is not what feedload wrote (``how`` says how
    that is known)."""
    return SweepDirError(f"{path} was changed after feedload wrote it ({how}); run the "
                         "sweep again to write it")


def check_digests(directory, summary: dict) -> None:
    """:class:`SweepDirError` naming the first member whose bytes are not those the sealed
    ``summary`` recorded (changed, damaged or missing since the set was written)."""
    for name, expected in (summary.get("file_digests") or {}).items():
        path = Path(directory) / name
        if not path.is_file():
            raise SweepDirError(f"{path} is missing from the set summary.json lists; run "
                                "the sweep again to write it")
        if io.file_digest(path) != expected:
            raise changed_since_written(path, "its SHA-256 is not the one summary.json "
                                        "records")


def check_run_ids(directory, ids: dict) -> str | None:
    """The run id that every member in ``ids`` {file name: id or None} carries, or
    :class:`SweepDirError` naming the files of each run when they differ."""
    groups = {}
    for name, identity in ids.items():
        groups.setdefault(identity, []).append(name)
    if len(groups) > 1:
        parts = [f"{', '.join(names)} ({identity or 'no run id'})"
                 for identity, names in groups.items()]
        raise SweepDirError(f"{directory} holds files of different runs: "
                            + " vs ".join(parts) + "; run the sweep again with --overwrite")
    return next(iter(groups), None)


def member_run_ids(directory, names=SWEEP_FILES) -> dict:
    """{name: run id or None} of the set's members present in ``directory``."""
    directory = Path(directory)
    ids = {}
    for name in names:
        path = directory / name
        if not path.is_file():
            continue
        if name.endswith(".parquet"):
            ids[name] = table_metadata(path).get("run_id")
        elif name.endswith(".json"):
            ids[name] = read_json(path).get("run_id")
    return ids


@dataclass
class SweepData:
    """The files of one sweep directory, read once."""

    directory: Path
    loadmap: pd.DataFrame
    guides: dict
    summary: dict
    metadata: dict
    attitudes: pd.DataFrame | None = None
    branches: pd.DataFrame | None = None
    run_id: str | None = None
    _config: object = field(default=None, repr=False)

    @property
    def model(self) -> str:
        return self.metadata.get("load_model") or ",".join(self.summary.get("models", []))

    @property
    def models(self) -> tuple:
        """The load models the sweep ran: ('paper',), ('capstan',) or ('paper', 'capstan')."""
        if self.summary.get("models"):
            return tuple(self.summary["models"])
        model = self.metadata.get("load_model") or "paper"
        return ("paper", "capstan") if model == "both" else (model,)

    @property
    def config(self):
        """The sweep's config, re-parsed from the Parquet metadata (None if it holds none).

        Raises SweepDirError when the stored config does not parse: the file is damaged."""
        if self._config is None and self.metadata.get("config"):
            from feedload.config import ConfigError, parse_config
            try:
                self._config = parse_config(self.metadata["config"])
            except ConfigError as err:
                raise SweepDirError(
                    f"{self.directory / 'loadmap.parquet'} has damaged feedload metadata "
                    f"(its config does not parse: {err}); run the sweep again to write "
                    "it") from None
        return self._config

    def moves_with(self, name) -> str:
        """'train' or 'elevation': the angle guide ``name`` follows."""
        config = self.config
        if config is not None:
            return config.guides[name].moves_with
        return "train" if name == "lower" else "elevation"


def read_sweep(directory) -> SweepData:
    """Read the output of ``feedload sweep`` in ``directory``.

    Raises
    ------
    SweepDirError
        When ``loadmap.parquet`` or a guide table is missing, a member does not parse, or
        the members carry different run ids.
    """
    from feedload import arguments
    directory = Path(arguments.path(directory, "directory"))
    io.finish_set(directory)  # a commit that a kill cut short
    for name in ("loadmap",) + GUIDES:
        if not (directory / f"{name}.parquet").is_file():
            raise SweepDirError(f"{directory / (name + '.parquet')} not found: "
                                "is this a directory written by `feedload sweep`?")
    ids = member_run_ids(directory)
    identity = check_run_ids(directory, ids)
    metadata = table_metadata(directory / "loadmap.parquet")
    summary_path = directory / SUMMARY
    summary = read_json(summary_path) if summary_path.is_file() else {}
    check_digests(directory, summary)
    optional = {}
    for name in ("attitudes", "branches"):
        path = directory / f"{name}.parquet"
        optional[name] = read_table(path) if path.is_file() else None
    return SweepData(directory=directory, loadmap=read_table(directory / "loadmap.parquet"),
                     guides={name: read_table(directory / f"{name}.parquet")
                             for name in GUIDES},
                     summary=summary, metadata=metadata, run_id=identity, **optional)
