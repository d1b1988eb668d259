"""What a guide's branch set alone determines, built once while the branch set lives.

A sweep's tables and envelope mix two kinds of value: those of the guide's shapes
(joint angles, centres, branches, which branches the assembly reaches) and those of the
belt's loads (``chain``, ``gravity``, ``load_model``). The variants of a study that vary
only fields that shape no guide (:func:`feedload.mount.guides_shaped_by`: for a massless
mount the belt's, as before guides had weight; ``chain.linear_density`` shapes a guide
that carries the belt, ``gravity`` and ``ship`` one with mass) share one GuideBranches per
guide (:func:`feedload.io.cache.remembered_entries`), so each variant need build only the
loads' part; :func:`per_branch_set` keeps the other. It is keyed by the branch set itself,
whose solve cache key holds the pieces' weights, so variants whose weights differ never
share a part.
"""

from __future__ import annotations

import threading
import weakref

_PARTS: dict = {}
_LOCK = threading.Lock()


def per_branch_set(problem, branches, part, build):
    """``build()``, a value that depends on ``branches`` (a GuideBranches of guide
    ``problem``) and on ``part`` alone, not on the belt: built on the first call for this
    branch set and part, and the same object returned while the branch set lives.

    What this returns is shared: copy it before changing it. A DataFrame's ``copy()``
    still shares the Python objects in its cells (the ``minima_J`` lists): nothing in a
    sweep changes those in place.
    """
    key = (id(branches), problem.name)
    with _LOCK:
        parts = _PARTS.get(key)
        if parts is None:
            parts = _PARTS[key] = {}
            # dropped with the branch set, so that its id is not met again while it lasts
            weakref.finalize(branches, _PARTS.pop, key, None)
    if part not in parts:
        parts[part] = build()
    return parts[part]
