"""The config layer is light: validating a scenario, ``flowfleet schema`` and ``flowfleet show``
load neither numba, SciPy nor JSBSim (nor networkx, xarray, matplotlib).

Each check runs in a fresh interpreter and lists the heavy packages that were imported
after start-up. The lazy re-exports of the domain packages (:mod:`flowfleet.core.lazy`)
keep every public name importable from its package, checked below against the
packages' ``TYPE_CHECKING`` imports.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import json
import os
import subprocess
import sys

import pytest

from flowfleet.config.scenarios import scenario_text
from tests.helpers import SRC

#: What validating a scenario must not load.
HEAVY = ("numba", "scipy", "jsbsim", "networkx", "xarray", "matplotlib")

#: The packages whose re-exports are lazy.
LAZY_PACKAGES = ("flowfleet.laws", "flowfleet.models.flows", "flowfleet.targets")

# Runs the code in argv[1] (or the module argv[1] as __main__ with the rest as its
# arguments) and prints, at exit, the heavy top-level packages imported after start-up.
_PROBE = """
import atexit, json, runpy, sys
before = set(sys.modules)
heavy = {heavy!r}
def report():
    new = {{m.partition(".")[0] for m in set(sys.modules) - before}}
    sys.stderr.write("\\nLOADED " + json.dumps(sorted(new & set(heavy))) + "\\n")
atexit.register(report)
if sys.argv[1] == "-m":
    sys.argv = sys.argv[2:]
    runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
else:
    exec(sys.argv[1])
"""


def _probe(*argv: str) -> tuple[list[str], subprocess.CompletedProcess]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(SRC)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
    proc = subprocess.run([sys.executable, "-c", _PROBE.format(heavy=HEAVY), *argv],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    line = [x for x in proc.stderr.splitlines() if x.startswith("LOADED ")][-1]
    return json.loads(line[len("LOADED "):]), proc


def test_validating_a_scenario_and_the_schema_load_no_heavy_package():
    loaded, _ = _probe(
        "import json\n"
        "import flowfleet.config as config\n"
        "from flowfleet.config.scenarios import load_scenario\n"
        "cfg = load_scenario('fig3.2')\n"
        "assert config.parse_scenario(cfg.to_document()) == cfg\n"
        "json.dumps(config.scenario_json_schema())\n")
    assert loaded == []


@pytest.mark.parametrize("argv", [("show", "fig3.2"), ("schema",)])
def test_cli_show_and_schema_load_no_heavy_package(argv):
    loaded, proc = _probe("-m", "flowfleet.cli", *argv)
    assert loaded == []
    if argv[0] == "show":
        assert proc.stdout == scenario_text("fig3.2")
    else:
        assert json.loads(proc.stdout)["title"] == "flowfleet scenario"


def _static_exports(package: str) -> dict[str, tuple[str, str]]:
    """name -> (module, attribute) of the imports in the package's ``if TYPE_CHECKING:``."""
    tree = ast.parse(inspect.getsource(importlib.import_module(package)))
    out = {}
    for node in tree.body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom)
                for alias in imp.names:
                    out[alias.asname or alias.name] = (imp.module, alias.name)
    return out


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_lazy_reexports_are_the_modules_objects(package):
    pkg = importlib.import_module(package)
    static = _static_exports(package)
    assert sorted(static) == sorted(pkg.__all__)
    for name, (module, attribute) in static.items():
        assert getattr(pkg, name) is getattr(importlib.import_module(module), attribute), name
    assert set(pkg.__all__) <= set(dir(pkg))
    namespace: dict[str, object] = {}
    exec(f"from {package} import *", namespace)
    assert set(pkg.__all__) <= set(namespace)
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        pkg.no_such_name  # noqa: B018


def test_a_module_of_a_lazy_package_is_its_attribute():
    import flowfleet.laws

    assert flowfleet.laws.steering is importlib.import_module("flowfleet.laws.steering")
    from flowfleet.laws import feasibility

    assert feasibility is importlib.import_module("flowfleet.laws.feasibility")
