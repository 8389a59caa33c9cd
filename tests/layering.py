"""The project's import graph, read with `ast` (every import, function-local ones included), for
tests/test_layering.py.

Modules are those of the layered packages; an import resolves to the longest project module its dotted
name starts with (`from a.b import c` is `a.b.c` when that is a module, else `a.b`). Relative imports
are resolved against the importing module's package.
"""

from __future__ import annotations

import ast
from pathlib import Path

# Bottom to top (docs ARCHITECTURE.md, "Data flow, one way"); `tacsim.cli` is the top layer, the one
# place that may import every package.
LAYERS = ("assets", "tacsim", "tasks", "randomization", "policy", "experiments", "tacsim.cli")
PACKAGES = LAYERS[:-1]


def project_modules(root: Path) -> dict[str, Path]:
    """{dotted module name: file} of every module of the layered packages under `root`."""
    mods = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = f.relative_to(root).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return mods


def layer(module: str) -> int:
    """Index in LAYERS of the layer `module` belongs to."""
    if module == "tacsim.cli" or module.startswith("tacsim.cli."):
        return LAYERS.index("tacsim.cli")
    return LAYERS.index(module.split(".")[0])


def _resolve(name: str, mods: dict) -> str | None:
    while name and name not in mods:
        name = name.rpartition(".")[0]
    return name or None


def import_graph(root: Path) -> dict[str, dict[str, int]]:
    """{module: {imported project module: line of the first such import}}, self-imports left out."""
    mods = project_modules(root)
    graph = {}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        edges: dict[str, int] = {}
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[:len(package.split(".")) - node.level + 1]
                    base = ".".join(base + ([node.module] if node.module else []))
                else:
                    base = node.module
                names = [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            for name in names:
                target = _resolve(name, mods)
                if target is not None and target != mod:
                    edges.setdefault(target, node.lineno)
        graph[mod] = edges
    return graph


def cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The import cycles: strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(graph[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(graph[w])))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return sorted(found)


def upward_imports(graph: dict[str, dict[str, int]]) -> list[tuple[str, str, int]]:
    """(module, imported module, line) for every import of a higher layer."""
    return sorted((m, t, line) for m, edges in graph.items() for t, line in edges.items() if layer(t) > layer(m))
