"""Importing feedload has no side effects and stays cheap (issue 14 item 6, issue 15).

Each check runs in a fresh interpreter, since this test process has imported everything.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

import feedload
from feedload.cli.group import main

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numba", "scipy", "pandas", "pyarrow", "joblib", "matplotlib")
THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: the modules that solve (or load the solver): feedload.viz imports none of them
SOLVING = ("feedload.solver", "feedload.workflows", "feedload.mount")
#: the solving modules loaded since ``before`` (``import feedload`` registers the solver's
#: heavy modules lazily: a module not yet loaded is a _LazyModule)
LOADED = (f"sorted(m for m in set(sys.modules) - before if (m == 'numba' or m.startswith("
          f"{SOLVING!r})) and type(sys.modules[m]).__name__ != '_LazyModule')")


def run_python(code, **env):
    """stdout of ``python -c code`` with this feedload first on the path, as JSON."""
    environment = dict(os.environ, **env)
    for variable in THREADS:
        environment.pop(variable, None)
    environment["PYTHONPATH"] = os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=environment, cwd=ROOT, check=False, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_import_feedload_is_cheap_and_changes_nothing():
    seen = run_python(f"""
import json, os, sys
before = dict(os.environ)
import feedload
print(json.dumps({{"heavy": [m for m in {HEAVY!r} if m in sys.modules],
                   "environ": [k for k in set(before) | set(os.environ)
                               if before.get(k) != os.environ.get(k)],
                   "file": feedload.__file__}}))
""")
    assert Path(seen["file"]).resolve() == ROOT / "feedload" / "__init__.py"
    assert seen["heavy"] == []
    assert seen["environ"] == []  # BLAS thread limits are the CLI's, not the library's


def test_public_api_resolves():
    for name in feedload.__all__:
        assert getattr(feedload, name) is not None, name
    assert set(feedload.__all__) <= set(dir(feedload))
    # the version is the project's, from the package metadata or pyproject.toml
    declared = re.search(r'^version = "([^"]+)"', (ROOT / "pyproject.toml").read_text(),
                         flags=re.MULTILINE).group(1)
    assert feedload.__version__ == declared
    assert "__version__" in feedload.__all__


def test_public_api_loads_lazily():
    seen = run_python("""
import json, sys
import feedload
first = [m for m in ("feedload.config", "feedload.workflows.sweep") if m in sys.modules]
config = feedload.load_config
print(json.dumps({"first": first, "config": "feedload.config" in sys.modules,
                  "sweep": "feedload.workflows.sweep" in sys.modules,
                  "same": config is sys.modules["feedload.config"].load_config}))
""")
    assert seen == {"first": [], "config": True, "sweep": False, "same": True}


def test_plots_leave_the_matplotlib_backend_alone(tmp_path, small_mount):
    out = tmp_path / "sweep"
    result = CliRunner().invoke(main, ["sweep", small_mount, "-o", str(out), "--quiet",
                                       "--jobs", "1",
                                       "--train", "-20:20:20", "--elev", "0:20:20"])
    assert result.exit_code == 0, result.output
    seen = run_python(f"""
import json, sys
import matplotlib
matplotlib.use("svg")          # a user's choice, e.g. a notebook's inline backend
import feedload
before = set(sys.modules)
import feedload.viz.plots as plots
from feedload.viz.report import write_report
after_import = matplotlib.get_backend()
written = plots.make_plots({str(out)!r})
write_report({str(out)!r})
pyplot = sys.modules.get("matplotlib.pyplot")
print(json.dumps({{"after_import": after_import, "after_plot": matplotlib.get_backend(),
                   "written": len(written),
                   "figures": pyplot.get_fignums() if pyplot else [],
                   "solving": LOADED}}))
""".replace("LOADED", LOADED))
    assert seen["after_import"] == "svg" and seen["after_plot"] == "svg"
    assert seen["written"] >= 3
    assert seen["figures"] == []  # no pyplot figure left open in the user's session
    assert seen["solving"] == []  # pictures and report of a stored sweep: no solver loaded


def test_viz_imports_nothing_that_solves():
    # the pictures draw what they are given, and read the sweep through feedload.reading:
    # the solves are feedload.workflows.attitude's
    readers = sorted((ROOT / "feedload" / "viz").glob("*.py")) + [ROOT / "feedload" / "reading.py"]
    for path in readers:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                modules, names = [alias.name for alias in node.names], []
            elif isinstance(node, ast.ImportFrom):
                modules, names = [node.module or ""], [alias.name for alias in node.names]
            else:
                continue
            assert not [m for m in modules if m.startswith(SOLVING)], (path.name, modules)
            assert not [n for n in names if n.startswith("solve")], (path.name, names)
    seen = run_python(f"""
import importlib, json, pkgutil, sys
import feedload
before = set(sys.modules)
import feedload.viz
for module in pkgutil.iter_modules(feedload.viz.__path__):
    importlib.import_module("feedload.viz." + module.name)
print(json.dumps({LOADED}))
""")
    assert seen == []


def test_point_from_the_cache_imports_no_solver(tmp_path):
    # a warm point answers from the solve cache: no numba, scipy, pandas, pyarrow, joblib
    code = f"""
import contextlib, io, json, sys
from feedload.__main__ import main
sys.argv = [sys.executable, "point", "--train", "45", "--elev", "30", "--json"]  # argv[0] unread
out = io.StringIO()
try:
    with contextlib.redirect_stdout(out):
        main()
except SystemExit as stop:
    code = stop.code
print(json.dumps({{"code": code, "total": json.loads(out.getvalue())["total_load_N"],
                   "heavy": [m for m in {HEAVY!r} if m in sys.modules]}}))
"""
    cache = {"FEEDLOAD_CACHE_DIR": str(tmp_path / "cache")}
    cold = run_python(code, **cache)
    warm = run_python(code, **cache)
    assert cold["code"] == warm["code"] == 0
    assert warm["total"] == cold["total"]  # the same answer, read back exactly
    assert "numba" in cold["heavy"]        # the cold run did solve
    assert warm["heavy"] == []


def test_the_workflows_import_without_the_compiled_solver():
    # the kernels, the stability test and the descent are numba code: a workflow module
    # (the path command's slew, the sweep) loads them on first use, not when imported
    seen = run_python("""
import json, sys
import feedload.workflows.slew, feedload.workflows.sweep, feedload.solver.equilibrium
print(json.dumps({"heavy": [m for m in ("numba",) if m in sys.modules]}))
""")
    assert seen["heavy"] == []


def _private_parts(dotted):
    """The leading-underscore parts of a dotted path (dunders excepted)."""
    return [part for part in dotted.split(".") if part.startswith("_")
            and not (part.startswith("__") and part.endswith("__"))]


def test_no_module_imports_another_packages_private_names():
    # a name (or module) with a leading underscore is private to its package: another
    # package reaches it only through a public name
    import ast
    from pathlib import Path

    import feedload
    root = Path(feedload.__file__).resolve().parent
    found = []
    for path in sorted(root.rglob("*.py")):
        module = "feedload." + ".".join(path.relative_to(root).with_suffix("").parts)
        package = module.rsplit(".", 1)[0] if path.name != "__init__.py" \
            else module.removesuffix(".__init__")
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or not (node.module or "").startswith(
                    "feedload"):
                continue
            for alias in node.names:
                source = f"{node.module}.{alias.name}"
                private = _private_parts(source)
                if not private:
                    continue
                owner = source[:source.index(private[0])].rstrip(".")
                if not (package == owner or package.startswith(owner + ".")):
                    found.append(f"{path.relative_to(root)}:{node.lineno} imports {source}")
    assert not found, found
