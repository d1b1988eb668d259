"""Digests of a sweep's numbers, to check that a refactor leaves results byte-identical.

Usage::

    python bench/digest.py mount2 OUT.yaml    # write the second mount's config
    python bench/digest.py DIR [DIR ...]      # digest the Parquet files of sweep DIRs
    python bench/digest.py --compare OLD NEW  # largest differences between two sweep DIRs

The second mount is the example with the lower guide refined to 24 pieces (same length
and rigidities EI = k l, GJ, EA) and joint stops on both guides, so that the digests also
cover the bounded search.

A digest is the sha256 of every numeric column's ``to_numpy()`` bytes, file by file and
column by column (sorted by name); the file bytes are not hashed, since they carry
timestamps and run ids. One line per file, then one overall digest per directory.

``--compare`` is for a change that may move round-off (a new predictor, say): per file and
column, the largest absolute and relative difference of numeric columns, and whether
every other column is equal; rows are matched by position, so both sweeps must have the
same rows. It exits 1 when the row counts or a non-numeric column differ.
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


def compare(old: Path, new: Path) -> int:
    """Print the largest differences between the Parquet files of two sweep directories."""
    status = 0
    for path in sorted(old.rglob("*.parquet")):
        name = path.relative_to(old)
        a, b = pd.read_parquet(path), pd.read_parquet(new / name)
        if len(a) != len(b) or sorted(a.columns) != sorted(b.columns):
            print(f"{name}: rows {len(a)} / {len(b)}, columns differ: "
                  f"{sorted(set(a.columns) ^ set(b.columns))}")
            status = 1
            continue
        worst = []
        for column in sorted(a.columns):
            x, y = a[column], b[column]
            numeric = pd.api.types.is_numeric_dtype(x) and not pd.api.types.is_bool_dtype(x)
            if numeric:
                u, v = x.to_numpy(dtype=float), y.to_numpy(dtype=float)
                if not np.array_equal(np.isnan(u), np.isnan(v)):
                    worst.append((np.inf, np.inf, column))
                    continue
                ok = ~np.isnan(u)
                diff = np.abs(u[ok] - v[ok])
                scale = np.maximum(np.abs(u[ok]), 1e-300)
                worst.append((float(diff.max(initial=0.0)),
                              float((diff / scale).max(initial=0.0)), column))
            elif not x.astype(str).equals(y.astype(str)):
                print(f"{name}: column {column} differs "
                      f"({int((x.astype(str) != y.astype(str)).sum())} rows)")
                status = 1
        worst.sort(key=lambda w: w[1], reverse=True)
        top = ", ".join(f"{c} {r:.2g} (abs {d:.2g})" for d, r, c in worst[:3] if d > 0)
        print(f"{name}: {len(a)} rows; largest relative differences: {top or 'none'}")
    return status


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "mount2":
        second_mount(Path(argv[1]))
        return 0
    if len(argv) == 3 and argv[0] == "--compare":
        return compare(Path(argv[1]), Path(argv[2]))
    if not argv:
        print(__doc__)
        return 2
    for name in argv:
        print(f"{directory_digest(Path(name))}  TOTAL {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
