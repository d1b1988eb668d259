"""YAML that would exhaust the reader (deep nesting, an alias inside its own anchor) is one
config error line.
"""

from __future__ import annotations

import pytest
from conftest import error_lines, invoke, no_traceback


@pytest.mark.parametrize("depth", [200, 1000, 100_000])
@pytest.mark.parametrize("kind", ["list", "mapping"])
def test_deeply_nested_yaml_is_one_line(tmp_path, depth, kind):
    text = ("[" * depth + "]" * depth) if kind == "list" else ("{a: " * depth + "1"
                                                                 + "}" * depth)
    path = tmp_path / "deep.yaml"
    path.write_text(text)
    result = invoke("validate", path)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "nested more than 32 levels deep" in line


def test_yaml_alias_inside_its_own_anchor_is_one_line(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text("chain: &a [*a]\n")
    result = invoke("validate", path)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "contains itself" in line
