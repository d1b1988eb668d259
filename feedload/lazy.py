"""Package namespaces whose public names are imported from their modules on first use.

``import feedload`` and ``import feedload.solver`` stay cheap this way (no numba, scipy,
pandas or matplotlib until a name that needs them is used), and a process answered from
the solve cache never loads the compiled kernels.
"""

from __future__ import annotations

import importlib
import sys


def lazy_names(package, exports):
    """``__getattr__`` and ``__dir__`` for the package named ``package``, whose public
    names ``exports`` (name -> module under the package) are imported on first use.

    The import is a plain one, safe across threads; once imported, a name is an ordinary
    attribute of the package.
    """

    def __getattr__(name):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
