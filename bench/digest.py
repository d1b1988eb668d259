"""Digests of a sweep's numbers, to check that a refactor leaves results byte-identical.

Usage::

    python bench/digest.py mount2 OUT.yaml    # write the second mount's config
    python bench/digest.py DIR [DIR ...]      # digest the Parquet files of sweep DIRs

The second mount is the example with the lower guide refined to 24 pieces (same length
and rigidities EI = k l, GJ, EA) and joint stops on both guides, so that the digests also
cover the bounded search.

A digest is the sha256 of every numeric column's ``to_numpy()`` bytes, file by file and
column by column (sorted by name); the file bytes are not hashed, since they carry
timestamps and run ids. One line per file, then one overall digest per directory.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

EXAMPLE = Path(__file__).resolve().parents[1] / "feedload" / "data" / "naval30.yaml"

#: joint stops of the second mount [deg], axial [m]
STOPS = {"lower": {"bend_x": 20.0, "bend_y": 20.0, "twist": 25.0, "axial": [-0.001, 0.001]},
         "upper": {"bend_x": 14.4, "bend_y": 13.2, "twist": 20.0, "axial": [-0.001, 0.001]}}


def second_mount(path: Path) -> None:
    """Write the second mount's config to ``path``."""
    data = yaml.safe_load(EXAMPLE.read_text())
    lower = data["guides"]["lower"]
    pieces = 24
    factor = (pieces - 1) / (lower["pieces"] - 1)
    lower["pieces"] = pieces
    lower["piece_length"] = lower["piece_length"] / factor
    lower["stiffness"] = {k: float(v) * factor for k, v in lower["stiffness"].items()}
    for guide, limits in STOPS.items():
        data["guides"][guide]["limits"] = limits
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def file_digest(path: Path) -> tuple[str, int]:
    """sha256 over the numeric columns of one Parquet file, and the number of rows."""
    frame = pd.read_parquet(path)
    digest = hashlib.sha256()
    for name in sorted(frame.columns):
        column = frame[name]
        if pd.api.types.is_numeric_dtype(column) or pd.api.types.is_bool_dtype(column):
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(column.to_numpy()).tobytes())
    return digest.hexdigest(), len(frame)


def directory_digest(directory: Path) -> str:
    """Print one line per Parquet file under ``directory``; return the overall digest."""
    overall = hashlib.sha256()
    for path in sorted(directory.rglob("*.parquet")):
        digest, rows = file_digest(path)
        print(f"{digest}  {rows:5d}  {path.relative_to(directory)}")
        overall.update(str(path.relative_to(directory)).encode())
        overall.update(digest.encode())
    return overall.hexdigest()


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "mount2":
        second_mount(Path(argv[1]))
        return 0
    if not argv:
        print(__doc__)
        return 2
    for name in argv:
        print(f"{directory_digest(Path(name))}  TOTAL {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
