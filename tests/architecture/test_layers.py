"""The package's imports run one way (the layer order below) and form no cycle.

Every ``import`` and ``from ... import`` in ``src/quadsim`` counts, including those inside
functions (a lazy import is still a dependency). A module may import its own layer and the
layers below it; the package root ``quadsim`` (the lazy public names) only from the top.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "quadsim"

#: Bottom to top; the README's "Layout of the code" explains the order.
LAYERS = (
    ("_version", "_inputs", "inline"),
    ("model",),
    ("integrate",),
    ("control", "traj"),
    ("sim",),
    ("analysis",),
    ("io", "flightlog"),
    ("assemble",),
    ("run",),
    ("viz",),
    ("sweep", "ident", "gym"),
    ("benchmark", "cli"),
)
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}
ROOT_LAYER = len(LAYERS) - 1  # `import quadsim` / `from quadsim import X`: the public names, top only


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in SRC.rglob("*.py")}


def _resolve(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str, path: Path, known: set[str]) -> set[str]:
    """quadsim modules that ``module`` imports (a ``from pkg import name`` of a submodule counts as it)."""
    out: set[str] = set()
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, path.name == "__init__.py", node)
            names = [f"{target}.{a.name}" if f"{target}.{a.name}" in known else target for a in node.names]
        else:
            continue
        for name in names:
            if name == "quadsim" or name.startswith("quadsim."):
                while name not in known and "." in name:
                    name = name.rsplit(".", 1)[0]
                out.add(name)
    out.discard(module)
    return out


def _layer(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1:
        return ROOT_LAYER
    return LAYER[parts[1]]


GRAPH = {m: _imports(m, p, set(_modules())) for m, p in _modules().items()}


def test_every_top_level_module_has_a_layer():
    unknown = sorted({m.split(".")[1] for m in GRAPH if "." in m} - set(LAYER))
    assert not unknown, f"give these a place in LAYERS: {unknown}"


def test_no_import_against_the_layer_order():
    upward = sorted(f"{m} (layer {_layer(m)}) imports {d} (layer {_layer(d)})"
                    for m, deps in GRAPH.items() if m != "quadsim" for d in deps
                    if _layer(d) > _layer(m) and not (d == "quadsim" and _layer(m) == ROOT_LAYER))
    assert not upward, "\n".join(upward)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    # a package's __init__ re-exporting its submodules is not a cycle of logic: leave those edges out
    graph = {m: {d for d in deps if not (m.startswith(d + ".") and GRAPH_IS_PKG[d])} for m, deps in GRAPH.items()}
    cycles = _cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


GRAPH_IS_PKG = {m: p.name == "__init__.py" for m, p in _modules().items()}


@pytest.mark.parametrize("bad, expected", [({"a": {"b"}, "b": {"a"}}, [["a", "b"]]), ({"a": {"b"}, "b": set()}, [])])
def test_the_cycle_finder_finds_cycles(bad, expected):
    assert _cycles(bad) == expected


def test_every_public_name_resolves():
    import quadsim

    for name in quadsim.__all__:
        assert getattr(quadsim, name) is not None, name
