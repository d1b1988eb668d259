"""The YAML a config is written in: PyYAML's safe loader with three rules of its own.

Duplicate keys are refused (PyYAML would keep the last one), exponent floats without a dot
such as ``5e5`` are numbers (YAML 1.2) instead of strings, and :func:`depth_problem` limits
the nesting (and refuses a node that holds itself) before a config's fields are walked.
"""

from __future__ import annotations

import re
from collections.abc import Hashable

import yaml


class StrictLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys and reads ``5e5`` as a float."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # '<<' merges may legitimately be overridden
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, Hashable):
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r}", key_node.start_mark
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


#: deepest nesting of mappings and lists accepted; a config needs 5 (guides.lower.limits...)
MAX_DEPTH = 32


def depth_problem(data) -> str | None:
    """Message when ``data`` nests deeper than MAX_DEPTH or holds itself (an alias inside
    its own anchor); walked without recursion, each shared (aliased) node once."""
    stack, seen = [(data, ())], set()
    while stack:
        node, ancestors = stack.pop()
        if not isinstance(node, (dict, list)):
            continue
        if id(node) in ancestors:
            return "invalid YAML: a node contains itself (an alias inside its own anchor)"
        if id(node) in seen:
            continue
        seen.add(id(node))
        if len(ancestors) >= MAX_DEPTH:
            return f"invalid YAML: nested more than {MAX_DEPTH} levels deep (a config needs 5)"
        children = node.values() if isinstance(node, dict) else node
        stack.extend((child, ancestors + (id(node),)) for child in children)
    return None
