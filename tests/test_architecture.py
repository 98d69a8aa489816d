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
    # results: the shared layer (records, record_read, grids), then running, then
    # reporting; reporting imports no running module (test_reporting_runs_nothing)
    ("results", ("dadbench.results",)),
    ("results.running", ("dadbench.results.running",)),
    ("results.reporting", ("dadbench.results.reporting",)),
    ("api", ("dadbench.api",)),
    ("viz, envs", ("dadbench.viz", "dadbench.envs")),
    ("cli", ("dadbench.cli", "dadbench.cli_types", "dadbench")),
]

#: Modules allowed to import dadbench modules inside functions, and why.
LAZY_INTERNAL = {
    "dadbench": "``import dadbench`` stays light: LearnedDynamicsEnv loads gymnasium",
    "dadbench.cli": "each command imports only its own stage, so --help and list start fast",
    "dadbench.results.reporting.catalogue": "a cached listing is read without importing mujoco or "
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


def back_edges(edges: dict[str, dict[str, bool]], mod: str) -> list[str]:
    """The modules ``mod`` imports from a later layer than its own."""
    return [t for t in edges[mod] if _layer(t) > _layer(mod)]


@pytest.mark.parametrize("mod", sorted(MODS))
def test_imports_follow_the_layers(mod):
    back = back_edges(EDGES, mod)
    assert not back, (f"{mod} (layer {LAYERS[_layer(mod)][0]}) imports a later stage: "
                      + ", ".join(f"{t} ({LAYERS[_layer(t)][0]})" for t in back))


RUNNING, REPORTING = "dadbench.results.running", "dadbench.results.reporting"


def _inside(mod: str, pkg: str) -> bool:
    return mod == pkg or mod.startswith(pkg + ".")


def running_imports_of_reporting(edges: dict[str, dict[str, bool]]) -> list[str]:
    """``reporting -> running`` edges: the one back-and-forth the layer order allows."""
    return [f"{m} -> {t}" for m, targets in edges.items() if _inside(m, REPORTING)
            for t in targets if _inside(t, RUNNING)]


def test_reporting_runs_nothing():
    """Reporting reads records and grids (the shared layer), never a running module: a
    report needs no run. (Running importing reporting is a back-edge of the layers.)"""
    found = running_imports_of_reporting(EDGES)
    assert not found, ("reporting imports running: " + "; ".join(found) + ": move what "
                       "both need down into dadbench.results (records, grids)")


def test_the_results_checks_see_a_crossing():
    """Neither check is vacuous: running -> reporting is a back-edge, and
    reporting -> running is found by the independence check."""
    fake = {m: dict(e) for m, e in EDGES.items()}
    fake["dadbench.results.running.runner"]["dadbench.results.reporting.report"] = True
    fake["dadbench.results.reporting.rows"]["dadbench.results.running.sweep"] = False
    assert back_edges(fake, "dadbench.results.running.runner") == [
        "dadbench.results.reporting.report"]
    assert running_imports_of_reporting(fake) == [
        "dadbench.results.reporting.rows -> dadbench.results.running.sweep"]


@pytest.mark.parametrize("mod", sorted(MODS))
def test_internal_imports_are_at_module_level(mod):
    lazy = [t for t, inside in EDGES[mod].items() if inside]
    if mod in LAZY_INTERNAL:
        return
    assert not lazy, (f"{mod} imports {', '.join(lazy)} inside a function: import at module "
                      "level (lazy imports are for optional heavy dependencies only)")


def code_lines(src: str) -> int:
    """Lines of ``src`` outside its docstrings (module, class and function ones).

    The size rule is about code: numpydoc sections (one entry per parameter) make a
    docstring long without making the module any bigger to understand.
    """
    doc = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                doc.update(range(first.lineno, first.end_lineno + 1))
    return len(src.splitlines()) - len(doc)


def test_code_lines_skip_docstrings_only():
    src = 'def f(x):\n    """Doc.\n\n    More.\n    """\n    return x\n'
    assert code_lines(src) == 2
    assert code_lines('x = 1\ny = """a\nb"""\n') == 3  # a string that is no docstring counts


@pytest.mark.parametrize("mod", sorted(MODS))
def test_modules_stay_small(mod):
    n = code_lines(MODS[mod].read_text(encoding="utf-8"))
    assert n <= MAX_LINES, (f"{MODS[mod].relative_to(PKG.parent)} has {n} lines outside "
                            f"its docstrings (> {MAX_LINES})")


#: Private names another module still imports, each with its owner's reason; new code
#: gets none (make the name public where it is used across modules).
KNOWN_PRIVATE: dict[tuple[str, str], str] = {}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_imports(mod: str, src: str) -> list[str]:
    """The private names (``_x``, not ``__x__``) that ``mod`` takes from another dadbench
    module: ``from dadbench.m import _x``, and ``m._x`` on an imported dadbench module."""
    tree = ast.parse(src)
    out, modules = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("dadbench"):
            for a in node.names:
                target = f"{node.module}.{a.name}"
                if target in MODS:
                    modules.add(a.asname or a.name)
                if _private(a.name) and node.module != mod:
                    out.append(target)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("dadbench") and a.asname:
                    modules.add(a.asname)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in modules and _private(node.attr)):
            out.append(f"{node.value.id}.{node.attr}")
    return out


@pytest.mark.parametrize("mod", sorted(MODS))
def test_no_private_name_crosses_modules(mod):
    found = [t for t in private_imports(mod, MODS[mod].read_text(encoding="utf-8"))
             if (mod, t) not in KNOWN_PRIVATE]
    assert not found, (f"{mod} uses private names of other modules: {', '.join(found)}: "
                       "make them public where they are used across modules")


def test_the_private_check_sees_one():
    src = ("from dadbench.viz.recording import _Log, __version__\n"
           "from dadbench.model import neural as _neural\n"
           "from dadbench.learners import dad\ndad._x\n")
    assert private_imports("dadbench.fake", src) == ["dadbench.viz.recording._Log",
                                                     "dad._x"]


#: The repository's script folders: measurements and maintenance tools.
SCRIPT_DIRS = ("benchmarks", "tools")


def _scripts() -> dict[str, Path]:
    root = PKG.parent
    out = {}
    for d in SCRIPT_DIRS:
        for p in (root / d).rglob("*.py"):
            out[".".join(p.relative_to(root).with_suffix("").parts).removesuffix(
                ".__init__")] = p
    return out


SCRIPTS = _scripts()


def script_private_imports(mod: str, src: str, scripts, *, package: bool = False) -> list[str]:
    """The private names ``mod`` (a script module) takes from another script module:
    ``from benchmarks.x import _y``, ``from .common import _y``, ``from x import _y`` (a
    sibling put on ``sys.path``), and ``m._y`` on an imported script module."""
    here = mod.split(".") if package else mod.split(".")[:-1]

    def resolve(node: ast.ImportFrom) -> str:
        if node.level:
            base = here[: len(here) - node.level + 1]
            return ".".join(base + ([node.module] if node.module else []))
        sibling = ".".join([*here, node.module or ""])
        return sibling if node.module not in scripts and sibling in scripts else node.module

    tree = ast.parse(src)
    out, modules = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            owner = resolve(node)
            for a in node.names:
                if f"{owner}.{a.name}" in scripts:
                    modules.add(a.asname or a.name)
                elif owner in scripts and owner != mod and _private(a.name):
                    out.append(f"{owner}.{a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                sibling = ".".join([*here, a.name])
                if a.name in scripts or sibling in scripts:
                    modules.add(a.asname or a.name)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and _private(node.attr)
                and ast.unparse(node.value) in modules):
            out.append(f"{ast.unparse(node.value)}.{node.attr}")
    return out


@pytest.mark.parametrize("mod", sorted(SCRIPTS))
def test_no_script_imports_another_scripts_private_name(mod):
    path = SCRIPTS[mod]
    found = script_private_imports(mod, path.read_text(encoding="utf-8"), SCRIPTS,
                                   package=path.name == "__init__.py")
    assert not found, (f"{path.relative_to(PKG.parent)} uses private names of other "
                       f"scripts: {', '.join(found)}: make the shared helper public in one "
                       "module (e.g. benchmarks/perf/common.py)")


def test_the_script_private_check_sees_one():
    scripts = {"benchmarks", "benchmarks.calibrate", "benchmarks.perf",
               "benchmarks.perf.common", "benchmarks.perf.roofline", "tools",
               "tools.update_readme"}
    src = ("from calibrate import _dump_toml\n"
           "from benchmarks.calibrate import _dump_toml, dump\n"
           "from benchmarks import calibrate as cal\ncal._dump_toml\ncal.dump\n"
           "import benchmarks.perf.common as common\ncommon._t\n"
           "from tools.update_readme import headline\nfrom dadbench.x import _ok\n")
    assert script_private_imports("benchmarks.video_calibrate", src, scripts) == [
        "benchmarks.calibrate._dump_toml", "benchmarks.calibrate._dump_toml",
        "cal._dump_toml", "common._t"]
    assert script_private_imports("benchmarks.perf.roofline",
                                  "from .common import _t, timed\nfrom . import _X\n",
                                  scripts) == ["benchmarks.perf.common._t",
                                               "benchmarks.perf._X"]
    assert script_private_imports("benchmarks.perf", "from .common import _t\n", scripts,
                                  package=True) == ["benchmarks.perf.common._t"]
    assert script_private_imports("benchmarks.calibrate", "def _d(): pass\n_d()\n",
                                  scripts) == []


_RNG_CALLS = {"default_rng", "SeedSequence", "RandomState", "PCG64", "Generator", "seed",
              "manual_seed"}
_SEED_KEYWORDS = {"seed", "random_state", "entropy"}


def _salted(arg) -> bool:
    """A seed built from a number at its point of use: ``seed + 7919``, ``[seed, 0xC0]``,
    ``[seed, e]`` (a list or tuple of entropy words), ``seed ^ SALT``."""
    if isinstance(arg, ast.List | ast.Tuple):
        return len(arg.elts) > 1
    if isinstance(arg, ast.BinOp):  # seed % 2**32 reduces a seed, and 2**31 - 1 is a bound
        return (isinstance(arg.op, ast.Add | ast.Sub | ast.Mult | ast.BitXor | ast.BitOr)
                and any(isinstance(n, ast.Name | ast.Attribute) for n in ast.walk(arg)))
    if isinstance(arg, ast.Call):  # int(seed + 1), SeedSequence([seed, 16])
        name = getattr(arg.func, "attr", getattr(arg.func, "id", ""))
        return name in {"int", "SeedSequence"} and any(_salted(a) for a in arg.args)
    return False


def seed_salts(src: str) -> list[str]:
    """The numeric seed salts in ``src`` (see :func:`_salted`), as source text."""
    out = []
    for node in ast.walk(ast.parse(src)):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
        args = list(node.args[:1]) if name in _RNG_CALLS else []
        args += [k.value for k in node.keywords if k.arg in _SEED_KEYWORDS]
        out += [ast.unparse(node) for a in args if _salted(a)]
    return out


@pytest.mark.parametrize("mod", sorted(m for m in MODS if m != "dadbench.seeding"))
def test_no_numeric_seed_salt_outside_seeding(mod):
    found = seed_salts(MODS[mod].read_text(encoding="utf-8"))
    assert not found, (f"{mod} salts a seed with a number: {'; '.join(found)}: name the "
                       "stream instead, dadbench.seeding.rng(seed, 'name', ...)")


@pytest.mark.parametrize("src", [
    "rng = np.random.default_rng(self.random_state + 104729)",
    "rng = np.random.default_rng([int(seed), 0xC0])",
    "rng = default_rng([seed, e])",
    "s = np.random.SeedSequence([int(seed), _SALT]).generate_state(1)",
    "est = Ridge(random_state=seed + 1)",
    "rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(ep), 16]))",
])
def test_the_salt_check_sees_one(src):
    assert seed_salts(src)


def test_the_salt_check_leaves_a_plain_seed():
    assert seed_salts("a = np.random.default_rng(seed)\nb = default_rng(0)\n"
                      "c = RFF(random_state=self.random_state)\nd = rng(seed, 'x', 3)\n"
                      "e = m.set_params(random_state=seed % 2**32)\n"
                      "f = env.reset(seed=int(g.integers(2**31 - 1)))") == []


def _stub(fn: ast.FunctionDef) -> str | None:
    """Why ``fn`` is a stub, or None: its body (docstring aside) only raises, or only
    returns a placeholder (``None``, an empty or literal container, a no-argument call)."""
    body = [s for s in fn.body if not (isinstance(s, ast.Expr)
                                       and isinstance(s.value, ast.Constant))]
    if len(body) != 1:
        return None
    s = body[0]
    if isinstance(s, ast.Raise):
        return "only raises"
    if isinstance(s, ast.Return):
        v = s.value
        if v is None or (isinstance(v, ast.Constant) and v.value is None):
            return "returns None"
        if isinstance(v, ast.List | ast.Tuple | ast.Set) and not v.elts:
            return "returns an empty container"
        if isinstance(v, ast.Dict) and all(isinstance(x, ast.Constant) for x in v.values):
            return f"returns the placeholder {ast.unparse(v)}"
        if isinstance(v, ast.Call) and not v.args and not v.keywords:
            return f"returns the placeholder {ast.unparse(v)}"
    return None


def kind_stubs(src: str, classes: set[str]) -> list[str]:
    """The stub members (:func:`_stub`) of the classes ``classes`` defined in ``src``."""
    out = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.ClassDef) and node.name in classes:
            out += [f"{node.name}.{f.name} ({why})" for f in node.body
                    if isinstance(f, ast.FunctionDef) and (why := _stub(f))]
    return out


def test_task_kinds_have_no_stubs():
    """A task kind implements what it has; nothing that only raises or returns a
    placeholder for what it lacks (a caller asks the kind instead)."""
    import inspect

    from dadbench.tasks.kinds import TASK_KINDS
    from dadbench.tasks.task import Task

    found = []
    for name in TASK_KINDS.names():
        kind = TASK_KINDS.get(name)
        for cls in {kind.schema, kind.task_class, Task}:
            src = Path(inspect.getsourcefile(cls)).read_text(encoding="utf-8")
            found += [f"{name}: {s}" for s in kind_stubs(src, {cls.__name__})]
    assert not found, "task-kind stubs: " + "; ".join(found)


def test_the_stub_check_sees_one():
    src = ("class V:\n    @property\n    def controller(self):\n"
           "        return {'type': 'none'}\n    def observe(self, b):\n"
           "        '''doc'''\n        raise NotImplementedError\n"
           "    @property\n    def noise(self):\n        return NoiseSpec()\n"
           "    def fine(self):\n        return self.x + 1\n")
    assert [s.split(" ")[0] for s in kind_stubs(src, {"V"})] == [
        "V.controller", "V.observe", "V.noise"]


def _layout_texts() -> dict[str, str]:
    root = PKG.parent
    readme = (root / "README.md").read_text(encoding="utf-8")
    layout = next(p for p in readme.split("\n\n") if p.startswith("The package layout"))
    return {"the package docstring": ast.get_docstring(ast.parse(
                (PKG / "__init__.py").read_text(encoding="utf-8"))) or "",
            "the README's layout paragraph": layout,
            "docs/architecture.md": (root / "docs" / "architecture.md").read_text(
                encoding="utf-8")}


@pytest.mark.parametrize("where", sorted(_layout_texts()))
def test_the_layouts_name_every_subpackage(where):
    """Each layout a reader starts from names every subpackage (``control/``,
    ``results/running/``, ...), so a new one cannot be left out of them."""
    subs = sorted(p.parent.name for p in PKG.rglob("__init__.py") if p.parent != PKG)
    text = _layout_texts()[where]
    missing = [s for s in subs if f"{s}/" not in text]
    assert not missing, f"{where} does not name {', '.join(s + '/' for s in missing)}"


@pytest.mark.parametrize("folder", SCRIPT_DIRS)
def test_each_script_folder_lists_its_scripts(folder):
    """``benchmarks/README.md`` and ``tools/README.md`` name every script beside them."""
    here = PKG.parent / folder
    listed = (here / "README.md").read_text(encoding="utf-8")
    scripts = sorted(p.name for p in here.iterdir()
                     if p.suffix in {".py", ".sh", ".cjs"} and p.name != "__init__.py")
    missing = [s for s in scripts if f"`{s}`" not in listed]
    assert scripts and not missing, f"{folder}/README.md does not list {', '.join(missing)}"
