"""The belt-free parts of a guide's tables are built once per branch set, and dropped
with it (feedload.workflows.derived)."""

import gc
from types import SimpleNamespace

from feedload.solver import GuideBranches
from feedload.workflows import derived


def test_a_part_is_built_once_per_branch_set_and_dropped_with_it():
    problem = SimpleNamespace(name="lower")
    first, second = (GuideBranches(solutions=[], minima=[], folds=[]) for _ in range(2))
    builds = []

    def build(tag):
        builds.append(tag)
        return [tag]

    one = derived.per_branch_set(problem, first, "table", lambda: build("first"))
    again = derived.per_branch_set(problem, first, "table", lambda: build("not built"))
    other = derived.per_branch_set(problem, second, "table", lambda: build("second"))
    assert one is again and one == ["first"] and other == ["second"]
    assert builds == ["first", "second"]
    # another part of the same branch set, and the same part of the other guide, are apart
    assert derived.per_branch_set(problem, first, "reach", lambda: build("reach")) == ["reach"]
    upper = SimpleNamespace(name="upper")
    assert derived.per_branch_set(upper, first, "table", lambda: build("upper")) == ["upper"]
    held = len(derived._PARTS)
    del first
    gc.collect()
    # nothing outlives the branch set: a library caller's sweeps do not pile up
    assert len(derived._PARTS) == held - 2
