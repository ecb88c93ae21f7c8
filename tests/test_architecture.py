"""The package keeps its shape: read from the source with ``ast`` (nothing imported), imports
inside functions included.

Layers only look down (ARCHITECTURE.md): ``core`` imports nothing else of the package; kernels
(``model``, ``loads``, ``drive``, ``verify``) import no orchestration (``pipeline``, ``loop``,
``study``, ``device``, ``benchmark76``, ``hybrid``, ``jobs``) and no presentation (``present``,
any ``figures`` module); nothing outside ``cli`` imports ``cli``; no import cycle. And the sizes a
newcomer can read: no module over 700 lines, at most five functions over eight parameters (the
public front doors), no library string naming a command-line flag, the rig's limit keys spelled
in at most three library modules (the job schema, the limits type, the command file's header).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "shakerdesign"
PKG = "shakerdesign"
KERNELS = ("model", "loads", "drive", "verify")
ORCHESTRATION = ("pipeline", "loop", "study", "device", "benchmark76", "hybrid", "jobs")
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]+")
LIMIT_KEY = re.compile(r"max_(stroke|force|accel|velocity|rate)")


def _modules() -> dict[str, Path]:
    mods = {}
    for path in SRC.rglob("*.py"):
        parts = path.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = path
    return mods


MODULES = _modules()
TREES = {name: ast.parse(path.read_text(encoding="utf-8")) for name, path in MODULES.items()}


def _imports(name: str) -> set[str]:
    """The package's modules ``name`` imports (a ``from a import b`` of a submodule counts b)."""
    out = set()
    is_pkg = MODULES[name].name == "__init__.py"
    for node in ast.walk(TREES[name]):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            cands = [target] + [f"{target}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            cands = [a.name for a in node.names]
        else:
            continue
        out.update(c for c in cands if c in MODULES and c != name)
    return out


GRAPH = {name: _imports(name) for name in MODULES}


def _layer(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def _is_figures(name: str) -> bool:
    return _layer(name) == "present" or name.endswith(".figures")


def test_there_is_no_import_cycle():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def related(a: str, b: str) -> bool:  # a package importing its own submodule is no cycle
        return a.startswith(b + ".") or b.startswith(a + ".")

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if related(v, w):
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in MODULES:
        if v not in index:
            visit(v)
    assert cycles == []


def test_core_imports_nothing_above_it():
    bad = [f"{m} -> {t}" for m in MODULES if _layer(m) == "core"
           for t in GRAPH[m] if _layer(t) not in ("core", "")]
    assert bad == []


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_kernel_imports_no_orchestration_presentation_or_cli(kernel):
    bad = [f"{m} -> {t}" for m in MODULES if _layer(m) == kernel for t in GRAPH[m]
           if _layer(t) in ORCHESTRATION or _layer(t) == "cli" or _is_figures(t)]
    assert bad == []


def test_only_the_cli_imports_the_cli():
    bad = [f"{m} -> {t}" for m in MODULES if _layer(m) != "cli" and m != f"{PKG}.__main__"
           for t in GRAPH[m] if _layer(t) == "cli"]
    assert bad == []


def test_no_module_is_over_700_lines():
    big = {m: p.read_text(encoding="utf-8").count("\n") + 1 for m, p in MODULES.items()}
    assert {m: n for m, n in big.items() if n > 700} == {}


def test_at_most_five_functions_take_more_than_eight_parameters():
    many = []
    for m, tree in TREES.items():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs
                         if x.arg not in ("self", "cls")]
                if len(names) > 8:
                    many.append(f"{m}.{node.name} ({len(names)})")
    assert len(many) <= 5, many


def _library_strings():
    for m, tree in TREES.items():
        if _layer(m) == "cli" or m == f"{PKG}.__main__":
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                yield m, node.value


def test_no_library_string_names_a_command_line_flag():
    flags = [f"{m}: {s[:60]!r}" for m, s in _library_strings() if FLAG.search(s)]
    assert flags == []


def test_the_limit_keys_are_spelled_in_at_most_three_library_modules():
    mods = sorted({m for m, s in _library_strings() if LIMIT_KEY.search(s)})
    assert len(mods) <= 3, mods
