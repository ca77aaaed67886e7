"""The import graph of uavplan's three wings (core ``uavplan``, ``uavplan.io``, ``uavplan.fleet``), read from the
source tree: every import, function-local ones and those only for the type checker (under ``if TYPE_CHECKING:``)
included: a cycle that only the type checker sees is still two modules that cannot be understood apart.

    python -m tools.imports            # edges between wings, module counts, and any import cycle

Dependencies must point one way, fleet -> io -> core, and no set of modules may import each other in a cycle.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WINGS = {"uavplan": ROOT / "uavplan", "uavplan.io": ROOT / "io", "uavplan.fleet": ROOT / "fleet"}
ORDER = ("uavplan.fleet", "uavplan.io", "uavplan")
"""Wings from the top down: a wing may import only wings after it."""


def modules(wings: dict[str, Path] = WINGS) -> dict[str, Path]:
    """Every first-party module by dotted name (packages by their ``__init__``), from the three source folders."""
    out: dict[str, Path] = {}
    for prefix, folder in wings.items():
        for f in sorted(folder.rglob("*.py")):
            rel = f.relative_to(folder)
            if prefix == "uavplan" and rel.parts[0] in ("fleet", "io"):  # the links to the other two wings
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([prefix, *parts])] = f
    return out


def _imports(tree: ast.Module) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement of a module, at any depth (``if TYPE_CHECKING:`` blocks included)."""
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def import_graph(wings: dict[str, Path] = WINGS) -> dict[str, set[str]]:
    """module -> the first-party modules it imports (at run time or for the type checker)."""
    mods = modules(wings)
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in _imports(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join([*anchor, *([base] if base else [])])
                # "from P import N": the submodule P.N if there is one, else P itself
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            for t in targets:
                while t and t not in mods:  # "import uavplan.fleet.mission.adapter" names the module itself
                    t = t.rpartition(".")[0]
                if t and t != name:
                    graph[name].add(t)
    return graph


def wing(module: str) -> str:
    return next(w for w in ORDER if module == w or module.startswith(w + "."))


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on, stack, out = set(), [], []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph) + 100))
    for v in graph:
        if v not in index:
            visit(v)
    return out


def uphill(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Imports against the direction fleet -> io -> core."""
    return sorted((a, b) for a, bs in graph.items() for b in bs if ORDER.index(wing(b)) < ORDER.index(wing(a)))


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0]).parse_args(argv)
    g = import_graph()
    counts: dict[tuple[str, str], int] = {}
    for a, bs in g.items():
        for b in bs:
            if wing(a) != wing(b):
                counts[wing(a), wing(b)] = counts.get((wing(a), wing(b)), 0) + 1
    for w in ORDER:
        print(f"{w}: {sum(wing(m) == w for m in g)} modules")
    for (a, b), n in sorted(counts.items()):
        print(f"  {a} -> {b}: {n} imports")
    bad, loops = uphill(g), cycles(g)
    for a, b in bad:
        print(f"uphill: {a} imports {b}")
    for c in loops:
        print(f"cycle: {' <-> '.join(c)}")
    print("fleet -> io -> core holds, no import cycle" if not bad and not loops else
          f"{len(bad)} uphill imports, {len(loops)} cycles")
    return 0 if not bad and not loops else 1


if __name__ == "__main__":
    raise SystemExit(main())
