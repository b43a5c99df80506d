"""The import layers of ``docs/architecture.md``, checked on the source.

Every module under ``src/vind`` is parsed with :mod:`ast` and every ``import`` / ``from ...
import`` is collected at any depth: a function-level ("lazy") import is a dependency like any
other, it only moves the failure to run time. The checker then reports four kinds of violation:

- ``cycle``: an edge on an import cycle, between modules or between packages. Imports under
  ``if TYPE_CHECKING:`` never run, so they are left out of the cycle search (and only there:
  they must still respect the layers and privacy);
- ``upward``: an import of a module on a higher layer than the importer, or on the same layer
  in another package (the packages of one layer are independent of each other);
- ``private``: a private module (``_x``) or a private name imported from another package;
- ``io``: a math module (geometry, models, filters, fusion, observers, calibration's solver)
  that imports middleware or file/format code, or calls ``open()``/``print()`` or a path's
  read/write methods;
- ``owner``: the generated protobuf code, middleware or a file-format library imported outside
  the packages that own it (:data:`OWNERS`: ``vind.v1`` in the data layer only, protobuf in the
  data layer and the transport, zmq in the transport and the node, matplotlib in the plotting
  modules, ...);
- ``eager``: a module of a lazily importing package (the CLI, :data:`LAZY`) that imports more
  than the standard library and its few allowed modules at module level.

Violations that live in code owned elsewhere on this branch are listed in
:data:`KNOWN_VIOLATIONS`; the test fails on any other violation and on any entry that no longer
matches a violation, so the list can only shrink.
"""

from __future__ import annotations

import ast
import functools
import sys
from collections import defaultdict
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"

#: The layers, bottom up: a module may import its own package and the packages of lower
#: layers, nothing else. Each entry is a module-name prefix; the longest matching prefix gives a
#: module its layer (so calibration's I/O modules sit above its math). docs/architecture.md
#: explains each layer.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("vind.errors", "vind.layouts")),
    ("root", ("vind",)),  # the package itself (version, error root): only ``vind/__init__``
    ("geometry", ("vind.geometry",)),
    ("configuration", ("vind.config",)),
    ("models", ("vind.models",)),
    ("filters", ("vind.filters",)),
    ("wire schema", ("vind.v1",)),
    ("messages", ("vind.msg",)),
    ("estimation", ("vind.fusion", "vind.observers", "vind.calibration")),
    ("edges", ("vind.transport", "vind.interop", "vind.sim")),
    ("analysis", ("vind.tools",)),
    ("nodes and calibration I/O", ("vind.node", "vind.calibration.io")),
    ("apps", ("vind.apps",)),
    ("cli", ("vind.cli",)),
    ("entry point", ("vind.__main__",)),
)

#: Modules that are mathematics: no middleware, no file formats, no file or console I/O.
MATH = (
    "vind.geometry",
    "vind.models",
    "vind.filters",
    "vind.fusion",
    "vind.observers",
    "vind.calibration",
)
#: ... except these, which are the I/O boundary of a math package (calibration's files and
#: reports; fusion's plan, which reads a configuration).
MATH_EXCEPT = ("vind.calibration.io", "vind.fusion.plan")

#: What a math module may not import (prefixes of module names).
IO_MODULES = (
    "zmq",
    "google.protobuf",
    "vind.v1",
    # the data layer's message types (numpy) are what fusion consumes; its protobuf
    # conversion, wire codec and schema registry are not
    "vind.msg.proto",
    "vind.msg.wire",
    "vind.msg.registry",
    "vind.msg.directory",
    "vind.transport",
    "vind.config",
    "vind.interop",
    "vind.node",
    "vind.sim",
    "vind.tools",
    "vind.apps",
    "vind.cli",
    "ruamel",
    "yaml",
    "json",
    "pickle",
    "csv",
    "h5py",
    "scipy.io",
    "rosbags",
    "mcap",
    "matplotlib",
    "socket",
    "subprocess",
    "sqlite3",
)
#: Generated code, middleware and format libraries, and the only packages that may import them.
OWNERS: dict[str, tuple[str, ...]] = {
    # the data layer is the one place that knows the generated code
    "vind.v1": ("vind.v1", "vind.msg"),
    # msg is the numpy <-> protobuf conversion; the transport's schema decoder and inspection
    # tools read the descriptors the directory serves (types unknown to this build)
    "google.protobuf": ("vind.v1", "vind.msg", "vind.transport"),
    "zmq": ("vind.transport", "vind.node"),
    "matplotlib": ("vind.tools", "vind.calibration.io", "vind.apps"),
    "ruamel": ("vind.config", "vind.calibration.io", "vind.interop"),
    "rosbags": ("vind.interop",),
    "scipy.io": ("vind.interop",),
    "h5py": ("vind.interop",),
    "hdf5storage": ("vind.interop",),
    "mcap": ("vind.interop",),
    "foxglove": ("vind.apps",),
    "cyclonedds": ("vind.interop",),
}

#: Packages that import the library lazily (inside the functions that need it), so that starting
#: them stays light: at module level they import the standard library and these modules only.
LAZY: dict[str, tuple[str, ...]] = {
    "vind.cli": ("vind", "vind.errors", "vind.cli"),
}

#: Calls a math module may not make: builtins, and methods that read or write files.
IO_CALLS = frozenset({"open", "print", "input"})
IO_METHODS = frozenset(
    {"read_text", "write_text", "read_bytes", "write_bytes", "savetxt", "loadtxt", "savez"}
)


@dataclass(frozen=True, order=True)
class Import:
    """One import statement's target, as written in ``importer`` at ``line``."""

    importer: str
    imported: str  # the deepest module that exists (``from a import b``: ``a.b`` if a module)
    name: str | None  # the attribute imported from ``imported``, if not a module
    line: int
    type_only: bool = False  # under ``if TYPE_CHECKING:``
    lazy: bool = False  # inside a function: runs when the function is called


@dataclass(frozen=True, order=True)
class Violation:
    kind: str  # cycle | upward | private | io | owner | eager
    importer: str
    imported: str
    detail: str = ""

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.kind, self.importer, self.imported)


#: (kind, importer, imported, owner): violations in code this branch does not own. Each must
#: still be a violation (the test fails on a stale entry); the owners remove theirs.
KNOWN_VIOLATIONS: tuple[tuple[str, str, str, str], ...] = ()


# -- the checker -----------------------------------------------------------------------------


def module_files(src: Path, top: str) -> dict[str, Path]:
    """Every module of package ``top`` under ``src``, by dotted name."""
    found: dict[str, Path] = {}
    for path in sorted((src / top).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


@functools.cache
def _parse(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def imports_of(module: str, path: Path, modules: Mapping[str, Path]) -> Iterator[Import]:
    """Every import in one module's source, at any depth."""
    tree = _parse(path)
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    for node, typing_only, lazy in _import_statements(tree.body, False, False):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(module, alias.name, None, node.lineno, typing_only, lazy)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package[: len(package) - node.level + 1]
                base = ".".join([*base_parts, *([node.module] if node.module else [])])
            else:
                base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in modules:
                    yield Import(module, sub, None, node.lineno, typing_only, lazy)
                else:
                    yield Import(module, base, alias.name, node.lineno, typing_only, lazy)


def _import_statements(
    body: Sequence[ast.stmt], type_only: bool, lazy: bool
) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool, bool]]:
    """Every import statement in ``body`` and the statements nested in it (functions, classes,
    if/try/with/loops), with whether it sits under ``if TYPE_CHECKING:`` and whether inside a
    function. Imports are statements, so the expressions are not walked."""
    for stmt in body:
        if isinstance(stmt, ast.Import | ast.ImportFrom):
            yield stmt, type_only, lazy
            continue
        if isinstance(stmt, ast.If) and _is_type_checking(stmt.test):
            yield from _import_statements(stmt.body, True, lazy)
            yield from _import_statements(stmt.orelse, type_only, lazy)
            continue
        inner_lazy = lazy or isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef)
        for field in ("body", "orelse", "finalbody"):
            inner = getattr(stmt, field, None)
            if isinstance(inner, list):
                yield from _import_statements(inner, type_only, inner_lazy)
        for handler in getattr(stmt, "handlers", ()):
            yield from _import_statements(handler.body, type_only, lazy)
        for case in getattr(stmt, "cases", ()):
            yield from _import_statements(case.body, type_only, lazy)


def _is_type_checking(test: ast.expr) -> bool:
    if isinstance(test, ast.Name):
        return test.id == "TYPE_CHECKING"
    return isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"


def io_calls_of(path: Path) -> Iterator[tuple[str, int]]:
    """Calls of ``open()``/``print()`` and of file read/write methods in one module."""
    tree = _parse(path)
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        if isinstance(node.func, ast.Name) and node.func.id in IO_CALLS:
            yield f"{node.func.id}()", node.lineno
        elif isinstance(node.func, ast.Attribute) and node.func.attr in IO_METHODS:
            yield f".{node.func.attr}()", node.lineno


def _matches(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str, layers: Sequence[tuple[str, tuple[str, ...]]]) -> tuple[int, str]:
    """(layer index, the prefix that placed it): the longest prefix that matches wins. A
    top-level package name (no dot) places only the package's ``__init__``, so that a module
    no layer names is an error rather than silently on the root's layer."""
    best: tuple[int, int, str] | None = None
    for index, (_name, prefixes) in enumerate(layers):
        for prefix in prefixes:
            hit = module == prefix if "." not in prefix else _matches(module, prefix)
            if hit and (best is None or len(prefix) > best[0]):
                best = (len(prefix), index, prefix)
    if best is None:
        raise LookupError(f"{module}: on no layer; add it to LAYERS and docs/architecture.md")
    return best[1], best[2]


def package_of(module: str, top: str) -> str:
    """``vind.geometry.so3`` -> ``vind.geometry``; ``vind.errors`` -> itself; ``vind`` -> itself."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == top and len(parts) > 1 else parts[0]


def _private(part: str) -> bool:
    return part.startswith("_") and not part.startswith("__")


def _strongly_connected(graph: Mapping[str, set[str]]) -> list[set[str]]:
    """Tarjan's strongly connected components (iterative, so deep graphs do not recurse)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[set[str]] = []
    counter = 0
    nodes = sorted(set(graph) | {b for targets in graph.values() for b in targets})
    for root in nodes:
        if root in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component: set[str] = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                components.append(component)
    return components


def _cycles(edges: Iterable[tuple[str, str]], group: dict[str, str]) -> set[tuple[str, str]]:
    """The (importer, imported) module edges that lie on a cycle of the graph grouped by
    ``group`` (module -> node of the graph)."""
    edges = list(edges)
    graph: dict[str, set[str]] = defaultdict(set)
    for a, b in edges:
        if group[a] != group[b] or a == b:
            graph[group[a]].add(group[b])
    on_cycle: set[tuple[str, str]] = set()
    for component in _strongly_connected(graph):
        looped = len(component) > 1 or any(n in graph.get(n, ()) for n in component)
        if not looped:
            continue
        for a, b in edges:
            if group[a] in component and group[b] in component and group[a] != group[b]:
                on_cycle.add((a, b))
    return on_cycle


def check(
    src: Path,
    top: str = "vind",
    *,
    layers: Sequence[tuple[str, tuple[str, ...]]] = LAYERS,
    math: Sequence[str] = MATH,
    math_except: Sequence[str] = MATH_EXCEPT,
    io_modules: Sequence[str] = IO_MODULES,
    owners: Mapping[str, tuple[str, ...]] = OWNERS,
    lazy: Mapping[str, tuple[str, ...]] = LAZY,
    allowed: Iterable[tuple[str, str, str]] = (),
) -> list[Violation]:
    """Every layering violation of package ``top`` under ``src``, except the ``allowed`` ones
    (``(kind, importer, imported)``; an allowed cycle edge is left out of the cycle search)."""
    allowed_keys = set(allowed)
    modules = module_files(src, top)
    every = [imp for module, path in modules.items() for imp in imports_of(module, path, modules)]
    internal = [imp for imp in every if _matches(imp.imported, top)]
    found: set[Violation] = set()

    def add(v: Violation) -> None:
        if v.key not in allowed_keys:
            found.add(v)

    # cycles, between modules and between packages; each module's own package node is its
    # __init__, which is a module of the graph too
    targets = {imp.imported for imp in internal if imp.imported in modules}
    edge_list = sorted(
        {
            (imp.importer, imp.imported)
            for imp in internal
            if imp.imported in targets
            and not imp.type_only
            and ("cycle", imp.importer, imp.imported) not in allowed_keys
        }
    )
    for a, b in _cycles(edge_list, {m: m for m in modules}):
        add(Violation("cycle", a, b, "modules import each other"))
    for a, b in _cycles(edge_list, {m: package_of(m, top) for m in modules}):
        add(Violation("cycle", a, b, f"{package_of(a, top)} <-> {package_of(b, top)}"))

    for imp in internal:
        a_pkg, b_pkg = package_of(imp.importer, top), package_of(imp.imported, top)
        a_layer, _ = layer_of(imp.importer, layers)
        b_layer, _ = layer_of(imp.imported, layers)
        if b_layer > a_layer or (b_layer == a_layer and a_pkg != b_pkg):
            add(
                Violation(
                    "upward",
                    imp.importer,
                    imp.imported,
                    f"line {imp.line}: layer {layers[a_layer][0]!r} imports "
                    f"layer {layers[b_layer][0]!r}",
                )
            )
        if a_pkg != b_pkg:
            private = [p for p in imp.imported.split(".") if _private(p)]
            if imp.name is not None and _private(imp.name):
                private.append(imp.name)
            if private:
                add(
                    Violation(
                        "private",
                        imp.importer,
                        imp.imported,
                        f"line {imp.line}: {', '.join(private)}",
                    )
                )

    def is_math(module: str) -> bool:
        return any(_matches(module, m) for m in math) and not any(
            _matches(module, m) for m in math_except
        )

    for imp in every:
        if is_math(imp.importer) and any(_matches(imp.imported, p) for p in io_modules):
            add(Violation("io", imp.importer, imp.imported, f"line {imp.line}: imports it"))
    for imp in every:
        for library, owned_by in owners.items():
            if _matches(imp.imported, library) and not any(
                _matches(imp.importer, owner) for owner in owned_by
            ):
                add(Violation("owner", imp.importer, imp.imported, f"line {imp.line}"))
    for imp in every:
        if imp.lazy or imp.type_only or imp.imported.split(".")[0] in sys.stdlib_module_names:
            continue
        for package, eager_ok in lazy.items():
            if _matches(imp.importer, package) and not any(
                imp.imported == m or (m != top and _matches(imp.imported, m)) for m in eager_ok
            ):
                add(Violation("eager", imp.importer, imp.imported, f"line {imp.line}"))
    for module, path in modules.items():
        if is_math(module):
            for call, line in io_calls_of(path):
                add(Violation("io", module, call, f"line {line}: calls it"))
    return sorted(found)


def stale_entries(
    known: Iterable[tuple[str, str, str, str]], src: Path, top: str = "vind", **options: Any
) -> list[tuple[str, str, str, str]]:
    """The ``known`` entries that are no longer violations (their code was fixed)."""
    everything = {v.key for v in check(src, top, **options)}
    return [entry for entry in known if entry[:3] not in everything]


def _report(violations: Iterable[Violation]) -> str:
    return "\n".join(f"  {v.kind:8} {v.importer} -> {v.imported}  ({v.detail})" for v in violations)


# -- the tests -------------------------------------------------------------------------------


def test_every_module_is_on_a_layer() -> None:
    for module in module_files(SRC, "vind"):
        layer_of(module, LAYERS)


def test_the_library_keeps_its_layers() -> None:
    known = {entry[:3] for entry in KNOWN_VIOLATIONS}
    violations = check(SRC, allowed=known)
    assert not violations, "import layer violations (docs/architecture.md):\n" + _report(violations)


def test_every_known_violation_is_still_one() -> None:
    stale = stale_entries(KNOWN_VIOLATIONS, SRC)
    assert not stale, f"fixed, remove from KNOWN_VIOLATIONS: {stale}"


def test_known_violations_are_unique_and_owned() -> None:
    keys = [entry[:3] for entry in KNOWN_VIOLATIONS]
    assert len(keys) == len(set(keys))
    assert all(entry[3] for entry in KNOWN_VIOLATIONS)


def _tree(root: Path, files: Mapping[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root


SYNTHETIC_LAYERS = (
    ("base", ("pkg.errors",)),
    ("root", ("pkg",)),
    ("math", ("pkg.math",)),
    ("io", ("pkg.io", "pkg.app")),
)


def test_the_checker_reports_a_cycle_a_private_import_and_io_in_math(tmp_path: Path) -> None:
    src = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/errors.py": "",
            "pkg/math/__init__.py": "from pkg.math.core import solve\n",
            # a lazy import of the I/O package: a cycle, an upward import and I/O in math
            "pkg/math/core.py": "def solve():\n    from pkg.io import reader\n    open('x')\n",
            "pkg/io/__init__.py": "",
            # a private module of another package
            "pkg/io/reader.py": "from pkg.math import _tables\nfrom pkg.math.core import solve\n",
            "pkg/math/_tables.py": "",
            # a private name of another package, through a relative import inside its own
            "pkg/app/__init__.py": "from ..math.core import _helper\nfrom . import run\n",
            "pkg/app/run.py": "import json\n",
        },
    )
    options: dict[str, Any] = {
        "layers": SYNTHETIC_LAYERS,
        "math": ("pkg.math",),
        "io_modules": ("json", "pkg.io"),
    }
    got = {v.key for v in check(src, "pkg", **options)}
    assert got == {
        # math.core -> io.reader -> math.core, found although the first import is lazy; every
        # edge between the two packages is on their package cycle
        ("cycle", "pkg.math.core", "pkg.io.reader"),
        ("cycle", "pkg.io.reader", "pkg.math.core"),
        ("cycle", "pkg.io.reader", "pkg.math._tables"),
        ("upward", "pkg.math.core", "pkg.io.reader"),
        ("io", "pkg.math.core", "pkg.io.reader"),
        ("io", "pkg.math.core", "open()"),
        ("private", "pkg.io.reader", "pkg.math._tables"),
        ("private", "pkg.app", "pkg.math.core"),
    }
    # allowing the cycle's edge removes the cycle (both its edges) but not the other findings
    allowed = {("cycle", "pkg.math.core", "pkg.io.reader")}
    left = {v.key for v in check(src, "pkg", **options, allowed=allowed)}
    assert left == got - {
        ("cycle", "pkg.math.core", "pkg.io.reader"),
        ("cycle", "pkg.io.reader", "pkg.math.core"),
        ("cycle", "pkg.io.reader", "pkg.math._tables"),
    }


def test_the_checker_reports_a_module_cycle_inside_a_package(tmp_path: Path) -> None:
    src = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/math/__init__.py": "",
            "pkg/math/a.py": "from pkg.math.b import x\n",
            "pkg/math/b.py": "def f():\n    from pkg.math import a\n",
        },
    )
    got = check(src, "pkg", layers=SYNTHETIC_LAYERS, math=())
    assert {v.key for v in got} == {
        ("cycle", "pkg.math.a", "pkg.math.b"),
        ("cycle", "pkg.math.b", "pkg.math.a"),
    }


def test_a_library_imported_outside_its_owners(tmp_path: Path) -> None:
    src = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/io/__init__.py": "import json\n",
            "pkg/app/__init__.py": "def dump():\n    import json.decoder\n",
        },
    )
    got = check(src, "pkg", layers=SYNTHETIC_LAYERS, math=(), owners={"json": ("pkg.io",)})
    assert {v.key for v in got} == {("owner", "pkg.app", "json.decoder")}


def test_the_cli_imports_the_library_lazily(tmp_path: Path) -> None:
    src = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/errors.py": "",
            "pkg/io/__init__.py": "",
            "pkg/app/__init__.py": (
                "import argparse\n"
                "from pkg.errors import E\n"
                "from pkg.io import heavy\n"
                "import numpy\n"
                "def run():\n"
                "    from pkg.io import fine\n"
            ),
        },
    )
    layers = (
        ("base", ("pkg.errors",)),
        ("root", ("pkg",)),
        ("io", ("pkg.io",)),
        ("app", ("pkg.app",)),
    )
    got = check(src, "pkg", layers=layers, math=(), lazy={"pkg.app": ("pkg", "pkg.errors")})
    assert {v.key for v in got} == {("eager", "pkg.app", "pkg.io"), ("eager", "pkg.app", "numpy")}


def test_a_fixed_violation_is_a_stale_entry(tmp_path: Path) -> None:
    files = {
        "pkg/__init__.py": "",
        "pkg/math/__init__.py": "",
        "pkg/math/_tables.py": "",
        "pkg/io/__init__.py": "",
        "pkg/io/reader.py": "from pkg.math import _tables\n",
    }
    entry = ("private", "pkg.io.reader", "pkg.math._tables", "someone")
    options: dict[str, Any] = {"layers": SYNTHETIC_LAYERS, "math": ()}
    assert stale_entries([entry], _tree(tmp_path / "before", files), "pkg", **options) == []
    fixed = {**files, "pkg/io/reader.py": "from pkg.math import tables\n", "pkg/math/tables.py": ""}
    after = _tree(tmp_path / "after", fixed)
    assert stale_entries([entry], after, "pkg", **options) == [entry]


def test_type_only_imports_close_no_cycle_but_keep_the_layers(tmp_path: Path) -> None:
    src = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/math/__init__.py": "",
            "pkg/math/a.py": "from pkg.math.b import x\n",
            "pkg/math/b.py": (
                "from typing import TYPE_CHECKING\n"
                "if TYPE_CHECKING:\n"
                "    from pkg.math.a import y\n"
                "    from pkg.io import z\n"
            ),
            "pkg/io/__init__.py": "",
        },
    )
    got = check(src, "pkg", layers=SYNTHETIC_LAYERS, math=())
    assert {v.key for v in got} == {("upward", "pkg.math.b", "pkg.io")}


def test_a_module_on_no_layer_is_an_error() -> None:
    with pytest.raises(LookupError, match="on no layer"):
        layer_of("elsewhere.thing", LAYERS)
