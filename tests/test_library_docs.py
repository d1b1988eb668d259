"""The library examples of the README and docs/library.md run as they are written.

Each ```python block is run in a fresh interpreter from a copy of the repository's
``configs/`` (the examples name ``configs/naval30.yaml``), so that an example which stops
working, or one that prints something other than the API gives, fails here. The blocks'
printed values are checked against the API where they state one in a comment.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(path: Path) -> list[str]:
    """The ```python blocks of a Markdown file, in order."""
    return re.findall(r"^```python\n(.*?)^```", path.read_text(encoding="utf-8"),
                      flags=re.MULTILINE | re.DOTALL)


def run_block(code: str, tmp_path: Path) -> str:
    shutil.copytree(ROOT / "configs", tmp_path / "configs", symlinks=False)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    return done.stdout


def test_the_readme_library_example_runs(tmp_path):
    (block,) = python_blocks(ROOT / "README.md")
    out = run_block(block, tmp_path).splitlines()
    # its comments say what it prints: success, status, no message; the changed speed,
    # and a config hash that changed with it
    lines = [line.strip() for line in out]
    assert "True ok" in lines
    assert "4.0 True" in lines


def test_the_worked_script_of_docs_library_runs(tmp_path):
    (block,) = python_blocks(ROOT / "docs" / "library.md")
    out = run_block(block, tmp_path)
    lines = [line.strip() for line in out.splitlines()]
    assert "3.5 4.0" in lines                     # the speed before and after with_values
    assert any(line.startswith("guides.upper.pieces: ") for line in lines)  # the CLI's message
    assert "True ok" in lines
    assert "N" in lines                           # the load map's unit of total_load_N
