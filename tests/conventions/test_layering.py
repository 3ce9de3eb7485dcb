"""The package's layering: every import points down the layer order, and no modules import each other in a loop.

The layer order is declared here, once (:data:`LAYERS`), and described in ``docs/architecture.md``.
The import graph is read from the code with ``ast`` and nothing is run: every ``import`` and
``from ... import``, including those inside functions and under ``if TYPE_CHECKING:`` (an import
inside a function closes a loop just as well, it only hides it at import time).  A name imported from a
package's ``__init__`` is followed to the module that defines it, so ``from .. import solve`` is an
import of ``mtlmilp.solvers.api``.  Imports made by ``importlib`` from strings (the method registry's
``"module:function"`` targets, the old paths of :mod:`mtlmilp._moved`) are not read.
"""

from __future__ import annotations

import ast
import importlib
import sys
import warnings
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"

#: The layers, bottom first: a module may import its own layer and the layers below it, never one above.
#: An entry is a module or package of ``mtlmilp`` ("" is the package's face, ``mtlmilp/__init__.py``).
#: The order is the order of a solve: the words of a problem, the problem, its encodings and the
#: verified result, the reductions between problem and method, the methods, then what runs them.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "status", "report", "_moved", "bundled"),   # no mtlmilp imports at all
    ("objective", "geometry"),
    ("logic",),
    ("systems",),
    ("continuous", "team", "plotting"),         # continuous: dense robustness of a trajectory; plotting draws what it is handed
    ("problem",),
    ("encoding", "diagnose"),
    ("result",),
    ("reductions",),
    ("solvers",),
    ("control.records", "control.plants", "control.brake"),   # the controller's parts, bottom first:
    ("control.world",),                                         # the changing world,
    ("control.past", "control.policy"),                        # the fixed past of a step, a kept policy,
    ("control.fallbacks",),                                     # what a step applies without a plan,
    ("control", "scenarios"),                                   # and the loop (control/rhc.py)
    ("serve", "campaign"),
    ("bench",),
    ("cli", "__main__", ""),
)

#: The one loop allowed: a formula node prints itself through the printer, which knows every node.
ALLOWED_CYCLES = (frozenset({"mtlmilp.logic.ast", "mtlmilp.logic.printer"}),)


def modules(src: Path, package: str = "mtlmilp") -> dict[str, Path]:
    """Dotted module name -> file, for every module of ``package`` under ``src``."""
    out = {}
    for path in sorted((src / package).rglob("*.py")):
        parts = path.relative_to(src).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _absolute(module: str, path: Path, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    parts = package.split(".")
    base = parts[: len(parts) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _reexports(mods: dict[str, Path]) -> dict[tuple[str, str], str]:
    """``(package, name) -> module`` for the names a package's ``__init__`` imports at its top level."""
    out = {}
    for name, path in mods.items():
        if path.name != "__init__.py":
            continue
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.ImportFrom):
                base = _absolute(name, path, node)
                for alias in node.names:
                    out[(name, alias.asname or alias.name)] = f"{base}.{alias.name}" if f"{base}.{alias.name}" \
                        in mods else base
    return out


def import_edges(mods: dict[str, Path]) -> dict[str, dict[str, int]]:
    """Importer -> {imported module: first line}, every import of the tree (inside functions too)."""
    faces = _reexports(mods)

    def resolve(target: str, name: str | None) -> str | None:
        if name is not None and f"{target}.{name}" in mods:
            return f"{target}.{name}"
        seen = set()
        while name is not None and (target, name) in faces and (target, name) not in seen:
            seen.add((target, name))
            target = faces[(target, name)]
            if f"{target}.{name}" in mods:
                return f"{target}.{name}"
        return target if target in mods else None

    edges: dict[str, dict[str, int]] = {m: {} for m in mods}
    for module, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.ImportFrom):
                base = _absolute(module, path, node)
                targets = [resolve(base, alias.name) for alias in node.names]
            elif isinstance(node, ast.Import):
                targets = [alias.name if alias.name in mods else None for alias in node.names]
            for target in targets:
                if target is not None and target != module:
                    edges[module].setdefault(target, node.lineno)
    return edges


def layer_of(module: str, layers=LAYERS, package: str = "mtlmilp") -> int | None:
    """The index in ``layers`` of the longest entry that ``module`` is or lies in."""
    rel = module[len(package) + 1:] if module.startswith(package + ".") else ("" if module == package else None)
    if rel is None:
        return None
    best, where = -1, None
    for i, layer in enumerate(layers):
        for entry in layer:
            if (rel == entry or (entry and rel.startswith(entry + "."))) and len(entry) > best:
                best, where = len(entry), i
    return where


def upward_imports(edges, layers=LAYERS, package: str = "mtlmilp") -> list[str]:
    found = []
    for src, targets in sorted(edges.items()):
        for dst, line in sorted(targets.items()):
            a, b = layer_of(src, layers, package), layer_of(dst, layers, package)
            if a is not None and b is not None and b > a:
                found.append(f"{src} (layer {a}) imports {dst} (layer {b}) at line {line}")
    return found


def cycles(edges) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in edges:
                    continue
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(frozenset(comp))
    return out


MODS = modules(SRC)
EDGES = import_edges(MODS)


def test_every_module_has_a_layer():
    homeless = sorted(m for m in MODS if layer_of(m) is None)
    assert not homeless, f"place these modules in LAYERS (tests/conventions/test_layering.py): {homeless}"


def test_no_import_runs_up_the_layers():
    up = upward_imports(EDGES)
    assert not up, "imports that run back up the layer order:\n  " + "\n  ".join(up)


def test_no_modules_import_each_other_in_a_loop():
    loops = [sorted(c) for c in cycles(EDGES) if c not in ALLOWED_CYCLES]
    assert not loops, f"modules that import each other in a loop: {loops}"


def test_the_graph_is_read_whole():
    """The reader sees imports inside functions, relative imports, and names re-exported by a face."""
    assert "mtlmilp.logic.printer" in EDGES["mtlmilp.logic.ast"]          # inside Formula.__str__
    assert "mtlmilp.solvers.api" in EDGES["mtlmilp.solvers.explain"]     # from .api import solve
    assert "mtlmilp.logic.monitor" in EDGES["mtlmilp.problem"]           # from .logic import Monitor
    assert "mtlmilp.solvers.api" in EDGES["mtlmilp.bench.scaling"]       # from .. import solve, in a function
    assert sum(len(t) for t in EDGES.values()) > 300


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def test_the_checks_find_an_upward_import_and_a_loop(tmp_path):
    """On a made-up package: an import up from inside a function, and a loop through a package face."""
    _write(tmp_path, {
        "pkg/__init__.py": "from .low import f\n",
        "pkg/low.py": "def f():\n    from .high import g\n    return g\n",
        "pkg/high.py": "from . import f\n\ndef g():\n    return f\n",
        "pkg/mid/__init__.py": "from .a import x\n",
        "pkg/mid/a.py": "from ..low import f as x\n",
    })
    layers = (("low",), ("mid",), ("high", ""))
    mods = modules(tmp_path, "pkg")
    edges = import_edges(mods)
    assert edges["pkg.high"] == {"pkg.low": 1}                           # followed through the face
    assert upward_imports(edges, layers, "pkg") == ["pkg.low (layer 0) imports pkg.high (layer 2) at line 2"]
    assert cycles(edges) == [frozenset({"pkg.low", "pkg.high"})]
    assert layer_of("pkg.mid.a", layers, "pkg") == 1 and layer_of("pkg", layers, "pkg") == 2


def _fresh(name: str):
    sys.modules.pop(name, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        module = importlib.import_module(name)
    return module, caught


@pytest.mark.parametrize("old", sorted(importlib.import_module("mtlmilp._moved").MOVED))
def test_an_old_import_path_is_the_moved_module(old):
    from mtlmilp._moved import MOVED

    module, caught = _fresh(old)
    assert module is importlib.import_module(MOVED[old])
    assert module.__spec__.name == MOVED[old]                           # its own spec, not the alias's
    assert any(issubclass(w.category, DeprecationWarning) and MOVED[old] in str(w.message) for w in caught)
    assert not (SRC / Path(*old.split("."))).with_suffix(".py").exists()  # gone, so git follows the rename


def test_the_split_diagnosis_answers_at_its_old_path():
    from mtlmilp.diagnose import explain_infeasible
    from mtlmilp.solvers.explain import conflicting_parts

    old, _ = _fresh("mtlmilp.solvers.diagnose")
    assert old.explain_infeasible is explain_infeasible and old.conflicting_parts is conflicting_parts
    with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
        old.nothing_here  # noqa: B018
