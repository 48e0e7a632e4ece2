"""The shape of the code, read from the source (nothing is imported or run).

In ``core/`` and ``blender_quadmesh/``: no function body (its docstring aside) over
``MAX_FUNCTION`` lines, no module over ``MAX_MODULE`` lines, no import cycle (function-level
imports count; imports under ``if TYPE_CHECKING:`` do not), no ``_private`` name of one module
used by another, no module-level state that code changes (``global``, or a module-level name
assigned into or mutated inside a function), no return annotation that is one type or another
(``A | B`` with neither None), and no top-level function or class of the core that nothing
uses.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("core", "blender_quadmesh")
MAX_FUNCTION = 80
MAX_MODULE = 600
MUTATORS = {"append", "extend", "update", "add", "pop", "clear", "setdefault", "insert"}
MUTATORS |= {"remove", "discard", "popitem"}


def _modules(package: str) -> dict[str, Path]:
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts)
        out[name.removesuffix(".__init__")] = path
    return out


def _parsed(package: str) -> dict[str, ast.Module]:
    return {name: ast.parse(path.read_text()) for name, path in _modules(package).items()}


def _type_only(tree: ast.Module) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:``."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for sub in node.body:
                out.update(id(inner) for inner in ast.walk(sub))
    return out


def _target(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(package: str):
    """Per module: the modules of the package it imports at run time, and the names it
    imports from each, with the local names bound to a module of the package."""
    mods = _modules(package)
    trees = _parsed(package)
    edges, names, bound = {}, [], {}
    for module, tree in trees.items():
        is_package = mods[module].name == "__init__.py"
        skip = _type_only(tree)
        local = bound.setdefault(module, {})
        for node in ast.walk(tree):
            if id(node) in skip or not isinstance(node, ast.ImportFrom | ast.Import):
                continue
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in mods:
                        edges.setdefault(module, set()).add(a.name)
                        local[a.asname or a.name] = a.name
                continue
            target = _target(module, node, is_package)
            for a in node.names:
                full = f"{target}.{a.name}"
                if full in mods:
                    edges.setdefault(module, set()).add(full)
                    local[a.asname or a.name] = full
                elif target in mods:
                    edges.setdefault(module, set()).add(target)
                    names.append((module, target, a.name))
    return trees, edges, names, bound


def _function_lengths(tree: ast.Module):
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                body = body[1:]
            if body:
                yield node.name, body[-1].end_lineno - body[0].lineno + 1


@pytest.mark.parametrize("package", PACKAGES)
def test_functions_and_modules_are_short(package):
    long = []
    for module, tree in _parsed(package).items():
        long += [f"{module}.{f} ({n})" for f, n in _function_lengths(tree) if n > MAX_FUNCTION]
    big = [
        f"{m} ({len(p.read_text().splitlines())})"
        for m, p in _modules(package).items()
        if len(p.read_text().splitlines()) > MAX_MODULE
    ]
    assert not long, f"function bodies over {MAX_FUNCTION} lines: {long}"
    assert not big, f"modules over {MAX_MODULE} lines: {big}"


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle(package):
    _, edges, _, _ = _imports(package)
    edges = {m: {t for t in ts if t not in (m, package)} for m, ts in edges.items()}

    def reaches(start, goal, seen):
        for nxt in edges.get(start, ()):
            if nxt == goal:
                return True
            if nxt not in seen:
                seen.add(nxt)
                if reaches(nxt, goal, seen):
                    return True
        return False

    cycles = sorted(m for m in edges if reaches(m, m, set()))
    assert not cycles, f"modules on an import cycle: {cycles}"


@pytest.mark.parametrize("package", PACKAGES)
def test_no_private_name_crosses_a_module(package):
    trees, _, names, bound = _imports(package)
    private = [f"{m} imports {t}.{n}" for m, t, n in names if n.startswith("_") and t != m]
    for module, tree in trees.items():
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)):
                continue
            target = bound[module].get(node.value.id)
            attr = node.attr
            if target and target != module and attr.startswith("_") and not attr.startswith("__"):
                private.append(f"{module} uses {target}.{attr}")
    assert not private, private


@pytest.mark.parametrize("package", PACKAGES)
def test_no_module_level_state_is_changed(package):
    changed = []
    for module, tree in _parsed(package).items():
        top = {
            name.id
            for n in tree.body
            if isinstance(n, ast.Assign | ast.AnnAssign)
            for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
            for name in ast.walk(t)
            if isinstance(name, ast.Name)
        }
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Global):
                    changed.append(f"{module}.{fn.name}: global {', '.join(node.names)}")
                elif isinstance(node, ast.Assign | ast.AugAssign):
                    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                    for t in targets:
                        base = t.value if isinstance(t, ast.Subscript | ast.Attribute) else None
                        if isinstance(base, ast.Name) and base.id in top:
                            changed.append(f"{module}.{fn.name}: assigns into {base.id}")
                elif (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Attribute)
                    and isinstance(node.func.value, ast.Name)
                    and node.func.value.id in top
                    and node.func.attr in MUTATORS
                ):
                    changed.append(f"{module}.{fn.name}: {node.func.value.id}.{node.func.attr}")
    assert not changed, changed


@pytest.mark.parametrize("package", PACKAGES)
def test_no_either_or_return_annotation(package):
    either = []
    for module, tree in _parsed(package).items():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns:
                parts = [p.strip() for p in ast.unparse(node.returns).split("|")]
                if len([p for p in parts if p != "None"]) > 1:
                    either.append(f"{module}.{node.name} -> {ast.unparse(node.returns)}")
    assert not either, either


def test_no_dead_code_in_the_core():
    """Every top-level function and class of ``core/`` is used somewhere in the project."""
    sources = {
        p: p.read_text()
        for d in ("core", "blender_quadmesh", "tests", "tools", "samples")
        for p in (ROOT / d).rglob("*.py")
    }
    words = {}
    for path, text in sources.items():
        for node in ast.walk(ast.parse(text)):
            name = node.id if isinstance(node, ast.Name) else getattr(node, "attr", None)
            if isinstance(node, ast.Name | ast.Attribute):
                words.setdefault(name, set()).add(path)
            elif isinstance(node, ast.alias):
                words.setdefault(node.name, set()).add(path)
    unused = []
    for module, path in _modules("core").items():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef | ast.ClassDef) and not words.get(node.name):
                unused.append(f"{module}.{node.name}")
    assert not unused, f"defined but never used: {unused}"
