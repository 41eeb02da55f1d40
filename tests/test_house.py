"""The structure of the house, checked on the source (AST) of every module of the packages.

1. **Floors.** ``sim/imu_models`` < ``sim`` < ``estimator`` < ``validation`` < the faces (``faces``,
   ``app``); ``baselines`` (benchmark references) is used by ``validation`` and the faces only. No
   import runs upward, including imports inside functions.
2. **No cycles** among module-level imports (what runs when a module is imported).
3. **No private names across modules**: no module imports an underscored name from another module
   (``from m import _x``, or ``m._x`` on an imported module), and a private module (``pkg/_m.py``) is
   imported only from inside its package. Tests are exempt: they may test private helpers.
4. **float64 in one place**: ``jax_enable_x64`` is set only in :mod:`sim.imu_models.x64`, and every
   module that imports JAX passes through it when imported.
5. No ``sys.path`` edits in the packages.
6. **No numpy or scipy in the numerical core** (``sim/imu_models``, ``estimator``, ``validation``),
   not even inside a function: numpy lives at the edges (files, MuJoCo in ``sim``, the faces), so
   the core stays JAX (jit-compiled, vmappable, float64, on any device). ``jax.numpy`` and
   ``jax.scipy`` are JAX.

The checks are plain functions of ``{module name: source}``, so the tests at the end feed them
small fake trees with a deliberate break and assert that it is reported.
"""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "estimator", "validation", "faces", "app", "baselines")

FLOOR_IMPORTS = {
    "sim.imu_models": {"sim.imu_models"},
    "sim": {"sim", "sim.imu_models"},
    "estimator": {"estimator", "sim", "sim.imu_models"},
    "baselines": {"baselines"},
    "validation": {"validation", "baselines", "estimator", "sim", "sim.imu_models"},
    "faces": {"faces", "app", "validation", "baselines", "estimator", "sim", "sim.imu_models"},
    "app": {"faces", "app", "validation", "baselines", "estimator", "sim", "sim.imu_models"},
}
"""For each floor, the floors its modules may import (the faces and the app are one top floor)."""

KNOWN_CYCLES: set[frozenset[str]] = set()
"""Module-level import cycles known and tolerated for now (each a frozenset of module names). Empty:
``app.results`` imports ``faces.fit_cmd`` / ``faces.plots`` only inside functions, so the app and the
faces form no module-level cycle. Keep it empty; a new entry needs a reason beside it."""

NO_ARRAY_MODULES = {"validation.timing", "validation.distributed"}
"""Modules that import JAX but make no array (they time or place what callers made, and every
caller has passed through :mod:`sim.imu_models.x64` already), so they need not import it."""

X64_MODULE = "sim.imu_models.x64"
CORE_FLOORS = ("sim.imu_models", "estimator", "validation")
"""The floors of the numerical core, which import neither numpy nor scipy (check 6)."""
EDGE_ONLY = ("numpy", "scipy")


@dataclass(frozen=True)
class Import:
    importer: str
    target: str  # the deepest project module (or package) the statement names
    line: int
    module_level: bool  # runs when the importer is imported (not inside a function)
    names: tuple[str, ...]  # the names taken by ``from target import ...`` (empty for ``import``)


def module_sources(root: Path = ROOT, packages=PACKAGES) -> tuple[dict[str, str], set[str]]:
    """``({module: source}, {package modules})`` of every ``.py`` file under the packages."""
    sources, pkgs = {}, set()
    for top in packages:
        for path in sorted((root / top).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
                pkgs.add(".".join(parts))
            sources[".".join(parts)] = path.read_text(encoding="utf-8")
    return sources, pkgs


@functools.cache
def _parse(source: str) -> ast.Module:
    return ast.parse(source)


def floor(module: str) -> str:
    return "sim.imu_models" if module == "sim.imu_models" or module.startswith("sim.imu_models.") else module.split(".")[0]


def _function_imports(tree: ast.AST) -> set[int]:
    """Ids of the import nodes inside a function body (they run when the function is called)."""
    inner = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import | ast.ImportFrom):
                    inner.add(id(sub))
    return inner


def imports_of(module: str, source: str, modules: set[str], packages: set[str]) -> list[Import]:
    """The imports of project modules in ``source``, resolved to module names."""
    tree = _parse(source)
    inner = _function_imports(tree)
    here = module if module in packages else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _deepest(alias.name, modules)
                if target:
                    out.append(Import(module, target, node.lineno, id(node) not in inner, ()))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(here.split(".")[: len(here.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            if _deepest(base, modules) is None:
                continue
            plain = []
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in modules:  # ``from pkg import module``
                    out.append(Import(module, sub, node.lineno, id(node) not in inner, ()))
                else:
                    plain.append(alias.name)
            if plain:
                out.append(Import(module, _deepest(base, modules), node.lineno, id(node) not in inner, tuple(plain)))
    return out


def _deepest(name: str, modules: set[str]) -> str | None:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        if ".".join(parts[:i]) in modules:
            return ".".join(parts[:i])
    return None


def graph(sources: dict[str, str], packages: set[str]) -> list[Import]:
    modules = set(sources)
    return [imp for mod, src in sources.items() for imp in imports_of(mod, src, modules, packages)]


def upward_imports(edges: list[Import]) -> list[str]:
    """Every import of a floor its importer may not import (see :data:`FLOOR_IMPORTS`)."""
    bad = []
    for e in edges:
        allowed = FLOOR_IMPORTS.get(floor(e.importer), set())
        if floor(e.target) not in allowed:
            where = "module level" if e.module_level else "inside a function"
            bad.append(f"{e.importer}:{e.line} imports {e.target} ({floor(e.importer)} -> {floor(e.target)}, {where})")
    return bad


def import_cycles(edges: list[Import]) -> list[frozenset[str]]:
    """The strongly connected components (more than one module) of the module-level import graph."""
    succ: dict[str, set[str]] = {}
    for e in edges:
        if e.module_level and e.target != e.importer:
            succ.setdefault(e.importer, set()).add(e.target)
            succ.setdefault(e.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    comps: list[frozenset[str]] = []

    def visit(v: str) -> None:  # Tarjan
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(succ[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(frozenset(comp))

    for v in sorted(succ):
        if v not in index:
            visit(v)
    return comps


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def private_imports(sources: dict[str, str], packages: set[str]) -> list[str]:
    """Underscored names taken from another module, and private modules used outside their package."""
    modules = set(sources)
    bad = []
    for mod, src in sources.items():
        pkg_of_mod = mod if mod in packages else mod.rpartition(".")[0]
        for e in imports_of(mod, src, modules, packages):
            if e.target != mod:
                bad += [f"{mod}:{e.line} imports {n} from {e.target}" for n in e.names if _private(n)]
            leaf = e.target.rpartition(".")[2]
            owner = e.target.rpartition(".")[0]
            if _private(leaf) and not (pkg_of_mod == owner or pkg_of_mod.startswith(owner + ".")):
                bad.append(f"{mod}:{e.line} imports the private module {e.target} from outside {owner}")
        # ``m._x`` where ``m`` names an imported project module
        tree = _parse(src)
        bound = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in modules:
                        bound[a.asname or a.name.split(".")[0]] = a.asname and a.name or a.name.split(".")[0]
            elif isinstance(node, ast.ImportFrom) and node.module:
                for a in node.names:
                    if f"{node.module}.{a.name}" in modules:
                        bound[a.asname or a.name] = f"{node.module}.{a.name}"
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in bound
                and _private(node.attr)
                and bound[node.value.id] != mod
            ):
                bad.append(f"{mod}:{node.lineno} uses {node.value.id}.{node.attr} of {bound[node.value.id]}")
    return bad


def _imports_jax(source: str) -> bool:
    """Whether ``source`` imports JAX at module level."""
    tree = _parse(source)
    inner = _function_imports(tree)
    for node in ast.walk(tree):
        if id(node) in inner:
            continue
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "jax" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "jax" and not node.level:
            return True
    return False


def x64_setters(sources: dict[str, str]) -> list[str]:
    """The modules that call ``jax.config.update("jax_enable_x64", ...)``."""
    out = []
    for mod, src in sources.items():
        for node in ast.walk(_parse(src)):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "update"
                and node.args
                and isinstance(node.args[0], ast.Constant)
                and node.args[0].value == "jax_enable_x64"
            ):
                out.append(mod)
    return out


def modules_missing_x64(sources: dict[str, str], packages: set[str]) -> list[str]:
    """The modules that import JAX at module level but do not import :data:`X64_MODULE` when imported
    (through their module-level imports and the ``__init__`` of every package above them)."""
    edges = graph(sources, packages)
    succ: dict[str, set[str]] = {m: set() for m in sources}
    for e in edges:
        if e.module_level:
            succ[e.importer].add(e.target)
    for m in sources:  # importing a.b.c runs a/__init__ and a/b/__init__ first
        parts = m.split(".")
        for i in range(1, len(parts)):
            parent = ".".join(parts[:i])
            if parent in sources:
                succ[m].add(parent)
    missing = []
    for m, src in sources.items():
        if m == X64_MODULE or m in NO_ARRAY_MODULES or not _imports_jax(src):
            continue
        seen, todo = set(), [m]
        while todo:
            v = todo.pop()
            if v not in seen:
                seen.add(v)
                todo += list(succ.get(v, ()))
        if X64_MODULE not in seen:
            missing.append(m)
    return missing


def sys_path_edits(sources: dict[str, str]) -> list[str]:
    out = []
    for mod, src in sources.items():
        for node in ast.walk(_parse(src)):
            if (
                isinstance(node, ast.Attribute)
                and node.attr == "path"
                and isinstance(node.value, ast.Name)
                and node.value.id == "sys"
            ):
                out.append(f"{mod}:{node.lineno}")
    return out


def core_edge_imports(sources: dict[str, str]) -> list[str]:
    """Every import of numpy or scipy (:data:`EDGE_ONLY`, at module level or inside a function) in a
    module of the numerical core (:data:`CORE_FLOORS`)."""
    bad = []
    for mod, src in sources.items():
        if floor(mod) not in CORE_FLOORS:
            continue
        for node in ast.walk(_parse(src)):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            else:
                continue
            bad += [f"{mod}:{node.lineno} imports {n}" for n in names if n.split(".")[0] in EDGE_ONLY]
    return bad


# ---------------------------------------------------------------------------------------------
# the house


SOURCES, PACKAGE_MODULES = module_sources()
EDGES = graph(SOURCES, PACKAGE_MODULES)


def test_the_tree_is_read():
    assert {"sim.imu_models.model", "estimator.gmwm", "validation.study", "faces.cli", "app.server"} <= set(SOURCES)
    assert any(e.importer == "estimator.gmwm" and e.target == "sim.imu_models" for e in EDGES)
    assert any(e.importer == "faces.cli" and not e.module_level for e in EDGES)


def test_no_import_runs_upward():
    assert upward_imports(EDGES) == []


def test_no_module_level_import_cycle():
    assert [sorted(c) for c in import_cycles(EDGES) if c not in KNOWN_CYCLES] == []


def test_no_private_name_crosses_a_module():
    assert private_imports(SOURCES, PACKAGE_MODULES) == []


def test_float64_is_switched_on_in_one_place_that_every_jax_module_passes_through():
    assert x64_setters(SOURCES) == [X64_MODULE]
    assert modules_missing_x64(SOURCES, PACKAGE_MODULES) == []


def test_no_sys_path_edits():
    assert sys_path_edits(SOURCES) == []


def test_the_numerical_core_imports_no_numpy_or_scipy():
    assert core_edge_imports(SOURCES) == []


def test_fresh_interpreters_get_float64_and_help_imports_no_jax():
    code = (
        "import importlib, sys\n"
        "importlib.import_module(sys.argv[1])\n"
        "import jax, jax.numpy as jnp\n"
        "assert jax.config.read('jax_enable_x64') and jnp.asarray(1.0).dtype == jnp.float64, sys.argv[1]\n"
    )
    subprocess.run([sys.executable, "-c", code, "estimator.chi2"], check=True, cwd=ROOT)  # x64 via estimator/__init__
    light = "import sys, faces.cli; faces.cli.build_parser(); print(sorted(m for m in sys.modules if m.startswith('jax')))"
    out = subprocess.run([sys.executable, "-c", light], check=True, cwd=ROOT, capture_output=True, text=True)
    assert out.stdout.strip() == "[]", "gmwm --help must not import JAX"


# ---------------------------------------------------------------------------------------------
# the checks catch a deliberate break


def _fake(tree: dict[str, str]) -> tuple[dict[str, str], set[str]]:
    pkgs = {m for m in tree if any(o.startswith(m + ".") for o in tree)}
    return tree, pkgs


def test_an_upward_import_is_reported_also_inside_a_function():
    src, pkgs = _fake(
        {
            "estimator": "",
            "estimator.gmwm": "from validation.study import run_study\n",
            "estimator.inference": "def f():\n    from faces import cli\n",
            "validation": "",
            "validation.study": "from estimator.gmwm import fit\n",
            "faces": "",
            "faces.cli": "",
            "sim": "",
            "sim.imu_models": "",
            "sim.imu_models.model": "from sim.scene import Scene\n",
            "sim.scene": "",
        }
    )
    bad = upward_imports(graph(src, pkgs))
    assert len(bad) == 3
    assert any(b.startswith("estimator.gmwm:1 imports validation.study") for b in bad)
    assert any("estimator.inference:2 imports faces.cli" in b and "inside a function" in b for b in bad)
    assert any(b.startswith("sim.imu_models.model:1 imports sim.scene") for b in bad)


def test_a_module_level_cycle_is_reported_but_not_one_through_a_function():
    src, pkgs = _fake(
        {
            "faces": "",
            "faces.a": "from faces.b import x\n",
            "faces.b": "import faces.c\n",
            "faces.c": "from faces import a\n",
            "faces.d": "from faces.e import y\n",
            "faces.e": "def g():\n    from faces.d import z\n",
        }
    )
    assert import_cycles(graph(src, pkgs)) == [frozenset({"faces.a", "faces.b", "faces.c"})]


def test_a_private_name_across_modules_is_reported():
    src, pkgs = _fake(
        {
            "estimator": "",
            "estimator.gmwm": "def _fit_core(): ...\n_y = _fit_core()\n",
            "estimator.inference": "from .gmwm import _fit_core, fit\n",
            "estimator.selection": "from estimator import gmwm\nz = gmwm._fit_core\n",
            "sim": "",
            "sim.backends": "from ._common import check_args\n",
            "sim.backends._common": "",
            "sim.backends.capi": "from . import check_args\n",
            "sim.noise": "from sim.backends._common import check_args\n",
        }
    )
    bad = private_imports(src, pkgs)
    assert len(bad) == 3, bad
    assert "estimator.inference:1 imports _fit_core from estimator.gmwm" in bad
    assert "estimator.selection:2 uses gmwm._fit_core of estimator.gmwm" in bad
    assert any(b.startswith("sim.noise:1 imports the private module sim.backends._common") for b in bad)


def test_a_second_x64_switch_and_a_module_that_skips_it_are_reported():
    src, pkgs = _fake(
        {
            "sim": "",
            "sim.imu_models": "from . import x64\n",
            "sim.imu_models.x64": "import jax\njax.config.update('jax_enable_x64', True)\n",
            "sim.imu_models.model": "import jax.numpy as jnp\n",
            "sim.scene": "def load():\n    import jax\n",
            "sim.signals": "import jax\njax.config.update('jax_enable_x64', True)\n",
            "estimator": "from sim.imu_models import x64\n",
            "estimator.chi2": "from jax.scipy.special import ndtri\n",
        }
    )
    assert sorted(x64_setters(src)) == ["sim.imu_models.x64", "sim.signals"]
    assert modules_missing_x64(src, pkgs) == ["sim.signals"]  # model and chi2 pass through their package


def test_a_sys_path_edit_is_reported():
    src, _ = _fake({"faces": "", "faces.bench_cmd": "import sys\nsys.path.insert(0, '.')\n"})
    assert sys_path_edits(src) == ["faces.bench_cmd:2"]


def test_numpy_or_scipy_in_the_core_is_reported_also_inside_a_function():
    src, _ = _fake(
        {
            "sim": "",
            "sim.scene": "import numpy as np\n",  # the MuJoCo edge: allowed
            "sim.imu_models": "",
            "sim.imu_models.model": "from scipy.special import erf\n",
            "estimator": "",
            "estimator.gmwm": "import jax.numpy as jnp\nfrom jax.scipy import linalg\n",  # JAX: allowed
            "estimator.chi2": "def f():\n    import scipy.stats\n",
            "validation": "",
            "validation.bench_x": "import os\nimport numpy\n",
            "faces": "",
            "faces.cli": "import numpy as np\n",  # a face: allowed
        }
    )
    assert sorted(core_edge_imports(src)) == [
        "estimator.chi2:2 imports scipy.stats",
        "sim.imu_models.model:1 imports scipy.special",
        "validation.bench_x:2 imports numpy",
    ]
