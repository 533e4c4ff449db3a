"""The package's import graph and its layers (the layout below), as a test and as ``make lint`` runs it.

Every import in ``hero_sumo/`` counts, function-local ones too (a lazy import still ties two
modules), except those under ``if TYPE_CHECKING:``. Layers, lowest first; a module may import
only from its own layer or from a lower one, and no modules may import each other in a circle:

    _bullet, _cli, rundir  <  vehicle_dynamics  <  sim  <  task  <  envs  <  learn  <  deploy, analysis  <  experiments
                   <  commands (train, evaluate, benchmark, compare, export, bench, render, scenario)  <  __main__ (hero-sumo)

``deploy`` and ``analysis`` are side by side (neither imports the other); a command imports no
other command (``__main__`` reaches them by name, through importlib).

    python -m tests.support.layers       prints the layers and every violation; exit 1 if there is one
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[2] / "hero_sumo"
COMMANDS = {"train", "evaluate", "benchmark", "compare", "export", "bench", "render", "scenario"}
RANKS = {"_bullet": -1, "_cli": -1, "rundir": -1, "vehicle_dynamics": 0, "sim": 1, "task": 2, "envs": 3, "learn": 4, "deploy": 5, "analysis": 5,
         "experiments": 6, **{c: 7 for c in COMMANDS}, "__main__": 8}


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The package's modules that ``path`` imports (``from X import name`` counts X.name where that
    is a module)."""
    me = module_name(path)
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()

    def visit(node):
        if isinstance(node, ast.If) and _type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = me.split(".") if is_pkg else me.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            found.update(f"{target}.{a.name}" for a in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(), str(path)))
    return {m for m in found if m in modules and m != me}


def graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in PKG.rglob("*.py")}
    return {m: imports_of(p, set(files)) for m, p in sorted(files.items())}


def layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None  # None: the package face itself


def upward_imports(g: dict[str, set[str]]) -> list[str]:
    bad = []
    for m, deps in g.items():
        lm = layer(m)
        for d in sorted(deps):
            ld = layer(d)
            if lm is None or ld is None or lm == ld:
                continue
            if lm in COMMANDS and ld in COMMANDS:
                bad.append(f"{m} -> {d}: a command imports another command")
            elif RANKS[ld] >= RANKS[lm]:
                bad.append(f"{m} -> {d}: {lm} (layer {RANKS[lm]}) may not import {ld} (layer {RANKS[ld]})")
    return bad


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                strong(w)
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

    sys.setrecursionlimit(10_000)
    for v in g:
        if v not in index:
            strong(v)
    return out


def unknown_layers(g: dict[str, set[str]]) -> list[str]:
    return sorted({layer(m) for m in g if layer(m) is not None and layer(m) not in RANKS})


if __name__ == "__main__":
    g = graph()
    problems = [f"{x}: not in any layer (add it to RANKS)" for x in unknown_layers(g)]
    problems += upward_imports(g) + [" <-> ".join(c) + ": an import cycle" for c in cycles(g)]
    by_layer: dict[int, list[str]] = {}
    for name, rank in RANKS.items():
        by_layer.setdefault(rank, []).append(name)
    for rank in sorted(by_layer):
        print(f"layer {rank}: {', '.join(sorted(by_layer[rank]))}")
    print(f"{len(g)} modules, {sum(len(v) for v in g.values())} imports inside the package")
    print("\n".join(problems) if problems else "no upward import, no cycle")
    raise SystemExit(1 if problems else 0)
