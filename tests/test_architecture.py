"""The package's shape: stages in layers, no import cycles, small modules.

The import graph is read from the source (AST), function-local imports included, so a
lazy import cannot hide a cycle. Imports under ``if TYPE_CHECKING:`` are not runtime
edges and are left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "dadbench"

#: The stages, lowest first: a module may import from its own layer and the ones before it.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("core", ("dadbench.errors", "dadbench.registry", "dadbench.paths", "dadbench.fileio",
              "dadbench.progress", "dadbench.arrays", "dadbench.threads", "dadbench.budget",
              "dadbench.seeding",
              "dadbench._version")),
    ("tasks", ("dadbench.tasks",)),
    ("sim", ("dadbench.sim",)),
    ("data", ("dadbench.data",)),
    ("model", ("dadbench.model",)),
    ("learners", ("dadbench.learners",)),
    ("control", ("dadbench.control",)),
    ("results", ("dadbench.results",)),
    ("api", ("dadbench.api",)),
    ("viz, envs", ("dadbench.viz", "dadbench.envs")),
    ("cli", ("dadbench.cli", "dadbench.cli_types", "dadbench")),
]

#: Modules allowed to import dadbench modules inside functions, and why.
LAZY_INTERNAL = {
    "dadbench": "``import dadbench`` stays light: LearnedDynamicsEnv loads gymnasium",
    "dadbench.cli": "each command imports only its own stage, so --help and list start fast",
    "dadbench.results.catalogue": "a cached listing is read without importing mujoco or "
                                  "scikit-learn; the tasks and learners load on a miss only",
}
MAX_LINES = 400


def _modules() -> dict[str, Path]:
    mods = {}
    for p in PKG.rglob("*.py"):
        name = ".".join(p.relative_to(PKG.parent).with_suffix("").parts)
        mods[name.removesuffix(".__init__")] = p
    return mods


MODS = _modules()


def _targets(cur: str, node) -> list[str]:
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            parts = cur.split(".")
            is_pkg = MODS[cur].name == "__init__.py"
            parts = parts[: len(parts) - node.level + (1 if is_pkg else 0)]
            base = ".".join(parts + ([base] if base else []))
        names = [f"{base}.{a.name}" for a in node.names] or [base]
        names = [n if n.rpartition(".")[0] and n in MODS else base for n in names]
    out = []
    for n in names:
        while n and n not in MODS:
            n = n.rpartition(".")[0]
        if n and n != cur:
            out.append(n)
    return out


def _edges() -> dict[str, dict[str, bool]]:
    """module -> {imported module: imported inside a function?}"""
    edges: dict[str, dict[str, bool]] = {m: {} for m in MODS}
    for m, p in MODS.items():
        tree = ast.parse(p.read_text(encoding="utf-8"))
        skip = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                skip.update(id(n) for b in node.body for n in ast.walk(b))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if id(node) in skip or not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for t in _targets(m, node):
                edges[m][t] = edges[m].get(t, False) or id(node) not in top
    return edges


EDGES = _edges()


def _layer(mod: str) -> int:
    best, layer = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for pre in prefixes:
            if (mod == pre or mod.startswith(pre + ".")) and len(pre) > best:
                best, layer = len(pre), i
    assert layer is not None, f"{mod} is in no layer: add it to LAYERS"
    return layer


def _cycles(edges: dict[str, dict[str, bool]]) -> list[list[str]]:
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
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

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return out


def test_no_import_cycles():
    assert _cycles(EDGES) == []


def test_the_checker_sees_a_lazy_cycle():
    """The cycle check is not vacuous: a function-local back-edge is found."""
    fake = {m: dict(e) for m, e in EDGES.items()}
    fake["dadbench.errors"]["dadbench.cli"] = True  # errors -> cli -> errors
    assert any("dadbench.errors" in c and "dadbench.cli" in c for c in _cycles(fake))


@pytest.mark.parametrize("mod", sorted(MODS))
def test_imports_follow_the_layers(mod):
    here = _layer(mod)
    back = [t for t in EDGES[mod] if _layer(t) > here]
    assert not back, (f"{mod} (layer {LAYERS[here][0]}) imports a later stage: "
                      + ", ".join(f"{t} ({LAYERS[_layer(t)][0]})" for t in back))


@pytest.mark.parametrize("mod", sorted(MODS))
def test_internal_imports_are_at_module_level(mod):
    lazy = [t for t, inside in EDGES[mod].items() if inside]
    if mod in LAZY_INTERNAL:
        return
    assert not lazy, (f"{mod} imports {', '.join(lazy)} inside a function: import at module "
                      "level (lazy imports are for optional heavy dependencies only)")


@pytest.mark.parametrize("mod", sorted(MODS))
def test_modules_stay_small(mod):
    n = len(MODS[mod].read_text(encoding="utf-8").splitlines())
    assert n <= MAX_LINES, f"{MODS[mod].relative_to(PKG.parent)} has {n} lines (> {MAX_LINES})"
