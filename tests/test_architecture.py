"""The shape of the code, read from its source (AST).

Each test checks one rule, named in its docstring as its oracle:

- a stage package imports only its upstream stages (the data flow of docs/design.md, as the registry
  declares it);
- the module import graph is acyclic, within packages too;
- no upward imports between the layers base < stages < orchestration < the package ``__init__``;
- no private names across packages;
- no library code in command modules;
- no computation in figure modules;
- argparse only in the CLI, the library never prints, every package ``__init__`` has ``__all__``.

The import graph has one node per module (``cavityrom.control.study``; a package is its
``__init__``) and one edge per import statement, module-level or inside a function; imports under
``if TYPE_CHECKING:`` are exempt (they never run). ``from P import x`` is an edge to the module
``P.x`` when that is a module, else to ``P``; the parent packages Python imports on the way are
not edges (every module would otherwise import its own ``__init__``).

Known violations that other branches remove are listed in the ``KNOWN_*`` sets below, each with
its owner. A listed violation that has gone away fails its test: delete the line.
"""

from __future__ import annotations

import ast
import functools
from dataclasses import dataclass
from pathlib import Path

import cavityrom
from cavityrom.registry import STAGES

ROOT = Path(cavityrom.__file__).parent
PACKAGE = "cavityrom"

# ------------------------------------------------------------------------------- known faults
#: (importer, imported) edges that break the layering (and close the cycles they make)
KNOWN_UPWARD: set[tuple[str, str]] = set()
#: (importer, private name used) across packages
KNOWN_PRIVATE: set[tuple[str, str]] = set()
#: (command module, name) of library code in command modules
KNOWN_COMMAND_CODE = {
    # the sweep command's spec builder (item 3 of issue 20 moves it into the sweep library)
    ("cavityrom.sweep.command", "spec_from_args"),
}
#: (figure module, name) of computation in figure modules
KNOWN_FIGURE_CODE = {
    # figure modules of other stages: not owned on the layering branch (their stages' owners)
    ("cavityrom.compare.figures", "distinct_elastic"),   # imports a function of compare.listing
    ("cavityrom.sweep.figures", "unit_of"),              # imports a function of sweep.summary
    ("cavityrom.fem.figures", "first_of_each_family"),   # a public function that draws nothing
    ("cavityrom.detuning.figures", "figure_captions"),   # a public function that draws nothing
}

# ------------------------------------------------------------------------------- layers
#: top-level modules that build on nothing of the package but each other
BASE = {"_environ", "_io", "_layout", "_progress", "_version", "api", "cache", "config", "config_schema", "errors",
        "executor", "linalg", "lti", "outdir", "paper", "report", "stage", "supports"}
#: what runs, checks, sweeps and fits stages, and the command line
ORCHESTRATION = {"cache_command", "calibrate", "cli", "command", "config_command", "graph",
                 "pipeline", "registry", "rb", "sweep"}


def _package_of(stage) -> str:
    return stage.compute.__module__.split(".")[1]


STAGE_PACKAGES = {_package_of(st) for st in STAGES}


def _layer(module: str) -> int:
    """0 base, 1 stage packages, 2 orchestration, 3 the package ``__init__`` (the scripting API)."""
    if module == PACKAGE:
        return 3
    top = module.split(".")[1]
    for layer, names in enumerate((BASE, STAGE_PACKAGES, ORCHESTRATION)):
        if top in names:
            return layer
    raise AssertionError(f"{module}: place {top!r} in a layer (BASE, ORCHESTRATION or a stage)")


# ------------------------------------------------------------------------------- the reader
def _module_name(rel: Path) -> str:
    parts = [PACKAGE, *rel.with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@functools.cache
def _sources() -> dict[str, tuple[Path, ast.Module]]:
    """Module name -> (path relative to the package, parsed source)."""
    return {_module_name(path.relative_to(ROOT)):
            (path.relative_to(ROOT), ast.parse(path.read_text(encoding="utf-8")))
            for path in sorted(ROOT.rglob("*.py"))}


def _modules():
    yield from _sources().values()


def _ours(module: str) -> bool:
    return module == PACKAGE or module.startswith(PACKAGE + ".")


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_nodes(node: ast.AST, local: bool = False):
    """(import statement, inside a function?) of a tree, those under ``if TYPE_CHECKING:`` left out."""
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node, local
        return
    children = node.orelse if isinstance(node, ast.If) and _is_type_checking(node.test) \
        else ast.iter_child_nodes(node)
    local = local or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
    for child in children:
        yield from _import_nodes(child, local)


def _resolve(importer: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute module of ``from <level dots><module> import ...`` in ``importer``."""
    if not level:
        return module or ""
    parts = importer.split(".")
    if not is_package:
        parts = parts[:-1]
    parts = parts[: len(parts) - (level - 1)]
    return ".".join(parts + ([module] if module else []))


@dataclass(frozen=True)
class Import:
    """One imported name: ``from module import name`` (``name`` None for ``import module``)."""

    importer: str
    module: str
    name: str | None
    line: int
    local: bool
    asname: str | None = None

    @property
    def target(self) -> str:
        """The module this import runs: ``module.name`` when that is a module, else ``module``."""
        sub = f"{self.module}.{self.name}"
        return sub if self.name and sub in _sources() else self.module


def _imports_of(importer: str, rel: Path, tree: ast.AST) -> list[Import]:
    out = []
    for node, local in _import_nodes(tree):
        if isinstance(node, ast.Import):
            out += [Import(importer, a.name, None, node.lineno, local, a.asname)
                    for a in node.names if _ours(a.name)]
        else:
            module = _resolve(importer, rel.name == "__init__.py", node.level, node.module)
            if _ours(module):
                out += [Import(importer, module, a.name, node.lineno, local, a.asname) for a in node.names]
    return out


@functools.cache
def _imports() -> tuple[Import, ...]:
    return tuple(i for name, (rel, tree) in _sources().items() for i in _imports_of(name, rel, tree))


def _graph(exempt: set[tuple[str, str]] = frozenset()) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {name: set() for name in _sources()}
    for i in _imports():
        if (i.importer, i.target) not in exempt and i.target != i.importer:
            graph[i.importer].add(i.target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One shortest cycle through each strongly connected component of more than one node."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def connect(v: str) -> None:  # Tarjan
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(comp)

    for v in sorted(graph):
        if v not in index:
            connect(v)
    cycles = []
    for comp in components:
        start = min(comp)
        paths, seen = [[start]], {start}
        while paths:   # breadth first, back to the start within the component
            path = paths.pop(0)
            nxt = sorted(w for w in graph[path[-1]] if w in comp)
            if start in nxt:
                cycles.append(path)
                break
            for w in nxt:
                if w not in seen:
                    seen.add(w)
                    paths.append(path + [w])
    return sorted(cycles)


def _top(module: str) -> str:
    return module.split(".")[1] if module != PACKAGE else PACKAGE


def _assert_only_known(found: dict, known: set, name: str) -> None:
    """Every violation found (key -> message) is listed in ``known``, and every listed one is
    still found (else delete it from the list called ``name``)."""
    bad = [message for key, message in sorted(found.items()) if key not in known]
    assert not bad, "\n".join(bad)
    stale = sorted(known - set(found))
    assert not stale, f"fixed: delete from {name}: {stale}"


# ------------------------------------------------------------------------------- stages
def _imported(rel: Path, tree: ast.AST) -> set[str]:
    """Top-level cavityrom subpackages/modules that ``rel`` imports (absolute or relative)."""
    return {_top(i.target) for i in _imports_of(_module_name(rel), rel, tree)}


def _allowed() -> dict[str, set[str]]:
    pkg = {st.name: _package_of(st) for st in STAGES}
    closure: dict[str, set[str]] = {}
    for st in STAGES:
        up = set()
        for u in (*st.upstream, *st.optional_upstream):   # an optional upstream is read too
            up |= {pkg[u]} | closure[pkg[u]]
        closure[pkg[st.name]] = up
    return closure


def test_stage_packages_import_only_their_upstream():
    """Oracle: the registry's upstream order -- a stage package may import only the packages of its
    upstream stages, required or optional (directly or transitively), and the base modules."""
    allowed = _allowed()
    stage_packages = set(allowed)
    bad = []
    for rel, tree in _modules():
        if len(rel.parts) < 2 or rel.parts[0] not in stage_packages:
            continue
        own = rel.parts[0]
        for name in _imported(rel, tree):
            if name in stage_packages and name != own and name not in allowed[own]:
                bad.append(f"{rel} imports {name}")
    assert not bad, bad
    assert allowed["control"] >= {"rom"} and "compare" not in allowed["control"]


def test_import_graph_reader_sees_a_cross_import():
    """The reader itself: a relative import of a sibling stage is found (else the test above could
    pass vacuously)."""
    tree = ast.parse("from ..compare.lines import x\nfrom .design import y\n")
    assert _imported(Path("control/disturbance.py"), tree) == {"compare", "control"}


# ------------------------------------------------------------------------------- cycles
def test_no_import_cycles():
    """Oracle: the module import graph is a DAG -- no module reaches itself through imports, within
    a package (``control.figures`` -> ``control.study`` -> ``control.figures``) or across
    packages, counting the imports inside functions (they run too)."""
    unresolved = [f"{i.importer}:{i.line} {i.module}" for i in _imports() if i.target not in _sources()]
    assert not unresolved, unresolved
    cycles = _cycles(_graph(exempt=KNOWN_UPWARD))
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c + [c[0]]) for c in cycles)


def test_cycle_finder_finds_local_and_package_cycles():
    """The reader and the cycle finder themselves: a cycle closed by a function-local import is
    found and printed in order; one closed under ``if TYPE_CHECKING:`` is not; a DAG has none."""
    a = ast.parse("from .b import f\n")
    b = ast.parse("def g():\n    from .a import h\n")
    b_typing = ast.parse("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import h\n")
    imp = {i.line: i for i in _imports_of("cavityrom.control.b", Path("control/b.py"), b)}
    assert imp[2].local and imp[2].module == "cavityrom.control.a"
    assert _imports_of("cavityrom.control.b", Path("control/b.py"), b_typing) == []
    graph = {"x.a": {"x.b"}, "x.b": {"x.c"}, "x.c": {"x.a"}, "x.d": {"x.a"}}
    assert _cycles(graph) == [["x.a", "x.b", "x.c"]]
    assert _cycles({"x.a": {"x.b"}, "x.b": set(), "x.c": {"x.a", "x.b"}}) == []
    assert {i.module for i in _imports_of("cavityrom.control.a", Path("control/a.py"), a)} == {
        "cavityrom.control.b"}


# ------------------------------------------------------------------------------- layers
def _upward() -> dict[tuple[str, str], str]:
    """Every upward edge -> why it is one."""
    out = {}
    for i in _imports():
        src, dst = i.importer, i.target
        if dst != src and _sources()[dst][0].name == "__init__.py" and src.startswith(dst + "."):
            out[(src, dst)] = f"{src}:{i.line} imports the __init__ of its own package {dst}"
        elif _layer(dst) > _layer(src):
            out[(src, dst)] = (f"{src}:{i.line} (layer {_layer(src)}) imports {dst} "
                               f"(layer {_layer(dst)})")
    return out


def test_no_upward_imports():
    """Oracle: the layers base (leaf modules: config, errors, _io, ...) < stage packages <
    orchestration (registry, graph, pipeline, sweep, calibrate, command, cli) < the
    package ``__init__``: a module imports only its own layer or lower ones, and no module imports
    the ``__init__`` of a package that contains it (the ``__init__`` re-exports the package's
    modules: it is above them). Every top-level module has a layer."""
    _assert_only_known(_upward(), KNOWN_UPWARD, "KNOWN_UPWARD")
    assert {_top(m) for m in _sources()} - {PACKAGE} <= BASE | STAGE_PACKAGES | ORCHESTRATION
    assert not (BASE & ORCHESTRATION) and not (STAGE_PACKAGES & (BASE | ORCHESTRATION))


# ------------------------------------------------------------------------------- private names
def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _directory(module: str) -> str:
    """The package whose folder holds ``module`` (a package's ``__init__`` lies in its own)."""
    return module if _sources()[module][0].name == "__init__.py" else module.rsplit(".", 1)[0]


def _private_module_ok(importer: str, module: str) -> bool:
    """A private module (``cavityrom._io``) serves the package that holds it, subpackages included."""
    parts = module.split(".")
    for k, part in enumerate(parts):
        scope = ".".join(parts[:k])
        if _is_private(part) and not (importer == scope or importer.startswith(scope + ".")):
            return False
    return True


def _module_aliases(importer: str, imports: list[Import]) -> dict[str, str]:
    """Local name -> module of ours it is bound to, by the import statements of ``importer``."""
    out = {}
    for i in imports:
        if i.name is None:   # import cavityrom.x.y binds cavityrom; import cavityrom.x.y as z binds z
            out[i.asname or PACKAGE] = i.module if i.asname else PACKAGE
        elif i.target != i.module:
            out[i.asname or i.name] = i.target
    return out


def _private_uses(importer: str, rel: Path, tree: ast.AST) -> dict[str, int]:
    """``module._name`` -> line of every private name ``importer`` imports or reads from a module
    of another package (``from ..config import _build``, ``cavity._SECTION``), and of every
    private module of another package it imports."""
    imports = _imports_of(importer, rel, tree)
    out: dict[str, int] = {}
    for i in imports:
        if not _private_module_ok(importer, i.target):
            out[i.target] = i.line
        if i.name and i.target == i.module and _is_private(i.name) \
                and _directory(i.module) != _directory(importer):
            out[f"{i.module}.{i.name}"] = i.line
    aliases = _module_aliases(importer, imports)

    def module_of(node: ast.expr) -> str | None:
        if isinstance(node, ast.Name):
            return aliases.get(node.id)
        if isinstance(node, ast.Attribute):
            base = module_of(node.value)
            if base is not None and f"{base}.{node.attr}" in _sources():
                return f"{base}.{node.attr}"
        return None

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            module = module_of(node.value)
            if module is not None and _directory(module) != _directory(importer):
                out[f"{module}.{node.attr}"] = node.lineno
    return out


def _all_private_uses() -> dict[tuple[str, str], int]:
    return {(name, used): line for name, (rel, tree) in _sources().items()
            for used, line in _private_uses(name, rel, tree).items()}


def test_no_private_names_across_packages():
    """Oracle: a private name (``_x``, not a dunder) belongs to the package (folder) of the module
    that defines it: no module of another package imports it (``from ..config import _build``) or
    reads it off the module (``cavityrom.geometry.cavity._SECTION``). A private module
    (``cavityrom._io``) belongs to the package that holds it and its subpackages."""
    found = {(imp, used): f"{imp}:{line} uses {used}" for (imp, used), line in _all_private_uses().items()}
    _assert_only_known(found, KNOWN_PRIVATE, "KNOWN_PRIVATE")


def test_private_name_reader():
    """The reader itself: imported and attribute-read private names across packages are found;
    a sibling's private name, a base private module and a dunder are not."""
    src = ("import cavityrom.geometry.cavity\nfrom ..config import _build, __version__\n"
           "from .. import _io\nfrom ..geometry import cavity\nfrom .design import _helper\n"
           "x = cavity._SECTION\ny = cavityrom.geometry.cavity._MM\n"
           "from ..fem import _hidden\n")
    found = _private_uses("cavityrom.control.study", Path("control/study.py"), ast.parse(src))
    assert set(found) == {"cavityrom.config._build", "cavityrom.geometry.cavity._SECTION",
                          "cavityrom.geometry.cavity._MM", "cavityrom.fem._hidden"}


# ------------------------------------------------------------------------------- commands
#: the functions a command module defines (cavityrom.cli calls them)
COMMAND_API = {"add_arguments", "run"}
#: longest private helper of a command module (lines): a parse or a check of an option
MAX_HELPER_LINES = 15


def _command_modules():
    for name, (rel, tree) in _sources().items():
        if rel.name in ("command.py", "cache_command.py"):
            yield name, tree


def _command_code(tree: ast.Module) -> dict[str, str]:
    """Name -> why, of every definition a command module may not hold."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            out[node.name] = "a class"
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name not in COMMAND_API:
            size = node.end_lineno - node.lineno + 1
            if not _is_private(node.name):
                out[node.name] = "a public function"
            elif size > MAX_HELPER_LINES:
                out[node.name] = f"a private helper of {size} lines (> {MAX_HELPER_LINES})"
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Name) and not _is_private(t.id) and t.id not in ("__all__", "logger"):
                    out[t.id] = "a public module-level name"
                if isinstance(t, ast.Name) and t.id == "__all__":
                    extra = set(ast.literal_eval(node.value)) - COMMAND_API
                    out.update({n: "exported by __all__" for n in extra})
    missing = COMMAND_API - {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    out.update({n: "missing" for n in missing})
    return out


def test_no_library_code_in_command_modules():
    """Oracle: a command module (``*/command.py``, ``cavityrom/command.py``) only parses options and
    calls the library. At module level it defines ``add_arguments`` and ``run``, private helpers
    (``_x``) of at most MAX_HELPER_LINES lines that parse or check options, ``logger``, private
    constants and ``__all__ = ["add_arguments", "run"]`` -- no class, no other public function or
    name."""
    assert len(list(_command_modules())) >= 4   # run, sweep, calibrate, cache (the stages have none)
    found = {(name, what): f"{name}.{what}: {why}" for name, tree in _command_modules()
             for what, why in _command_code(tree).items()}
    _assert_only_known(found, KNOWN_COMMAND_CODE, "KNOWN_COMMAND_CODE")


def test_command_rule_reader():
    """The rule itself on a made-up command module: a class, a public function, a long helper, a
    public constant and an extra ``__all__`` entry are found; the allowed shape is not."""
    helper = "def _long(x):\n" + "    x += 1\n" * MAX_HELPER_LINES + "    return x\n"
    src = ("__all__ = ['add_arguments', 'run', 'Job']\nlogger = None\nLIMIT = 3\n_PRIVATE = 1\n"
           "def add_arguments(p):\n    pass\n"
           "def run(a, c, o):\n    pass\n"
           "def _ok(v):\n    return int(v)\n"
           "class Job:\n    pass\n"
           "def prepare(x):\n    return x\n" + helper)
    assert set(_command_code(ast.parse(src))) == {"Job", "LIMIT", "prepare", "_long"}
    assert set(_command_code(ast.parse("def run(a, c, o):\n    pass\n"))) == {"add_arguments"}


# ------------------------------------------------------------------------------- figures
#: libraries that solve: a figure module imports none of them
SOLVERS = ("scipy", "control", "numpy.linalg", "dask")
#: what a figure module may import from the package besides classes and constants
DRAWING_HELPERS = {"cavityrom._layout": None, "cavityrom._io": {"save_figure"}}
#: a public function of a figure module writes a figure: it takes where to, by one of these names
OUTPUT_PARAMETERS = {"path", "out", "folder"}


def _is_figure_module(rel: Path) -> bool:
    return rel.name in ("figures.py", "plots.py") or rel.as_posix() == "geometry/plot.py"


def _is_data_name(name: str) -> bool:
    """A class (``CapWords``) or a constant (``UPPER_CASE``), by its spelling."""
    return name[:1].isupper()


def _figure_code(importer: str, rel: Path, tree: ast.Module) -> dict[str, str]:
    """Name -> why, of every import and definition a figure module may not hold."""
    out = {}
    for node, _ in _import_nodes(tree):
        if isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        else:
            mods = [node.module or ""] if not node.level else []
            mods += [f"{node.module}.{a.name}" for a in node.names if not node.level and node.module]
        for m in mods:
            if any(m == s or m.startswith(s + ".") for s in SOLVERS):
                out[m] = "a solver library"
    for i in _imports_of(importer, rel, tree):
        allowed = DRAWING_HELPERS.get(i.module, set())
        if i.module in DRAWING_HELPERS and (allowed is None or i.name in allowed):
            continue
        if i.name is None or i.target != i.module:
            out[i.target] = "a module of the package (anything in it can be called)"
        elif not _is_data_name(i.name):
            out[i.name] = f"a function of {i.module}"
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not _is_private(node.name):
            params = {a.arg for a in node.args.posonlyargs + node.args.args + node.args.kwonlyargs}
            if not params & OUTPUT_PARAMETERS:
                out[node.name] = f"a public function that writes no figure (no {sorted(OUTPUT_PARAMETERS)})"
    return out


def _figure_modules():
    return [(name, rel, tree) for name, (rel, tree) in _sources().items() if _is_figure_module(rel)]


def test_no_computation_in_figure_modules():
    """Oracle: a figure module (``*/figures.py``, ``*/plots.py``, ``geometry/plot.py``) draws data
    it is given. It imports no solver library (SciPy, python-control, numpy.linalg, Dask); from the
    package it imports only classes and constants (result and data classes, by spelling) and the
    drawing helpers of ``_layout`` and ``_io.save_figure``, no function and no module; each public
    function it defines takes the file or folder it writes (``path``, ``out`` or ``folder``)."""
    modules = _figure_modules()
    assert len(modules) >= 8
    found = {(name, what): f"{name}: {what}: {why}" for name, rel, tree in modules
             for what, why in _figure_code(name, rel, tree).items()}
    _assert_only_known(found, KNOWN_FIGURE_CODE, "KNOWN_FIGURE_CODE")


def test_figure_rule_reader():
    """The rule itself on a made-up figure module: scipy, a closed-loop function, a module import
    and a public non-drawing function are found; data classes, constants, the drawing helpers and a
    type-only import are not."""
    src = ("from typing import TYPE_CHECKING\nimport scipy.linalg\nfrom scipy.sparse import linalg\n"
           "from .._layout import styled\nfrom .._io import save_figure, read_json\n"
           "from .closed_loop import open_loop, ClosedLoop\nfrom .disturbance import MEASURED_LINES_HZ\n"
           "from . import study\n"
           "if TYPE_CHECKING:\n    from .curves import frequency_curves\n"
           "def plot(data, path):\n    pass\n"
           "def pick(data):\n    return data\n"
           "def _helper(ax):\n    pass\n")
    found = _figure_code("cavityrom.control.figures", Path("control/figures.py"), ast.parse(src))
    assert set(found) == {"scipy.linalg", "scipy.sparse", "scipy.sparse.linalg", "open_loop",
                          "read_json", "cavityrom.control.study", "pick"}


# ------------------------------------------------------------------------------- the rest
def test_argparse_only_in_the_cli():
    """Oracle: argparse is the CLI's: only ``cli.py`` and the command modules import it."""
    users = [rel.as_posix() for rel, tree in _modules()
             if any(isinstance(n, ast.Import) and any(a.name == "argparse" for a in n.names)
                    for n in ast.walk(tree))]
    assert users, "argparse must be imported somewhere (the CLI)"
    assert all(u == "cli.py" or u.endswith("command.py") for u in users), users


def test_library_never_prints():
    """Oracle: the library logs (``logging.getLogger(__name__)``); only ``cli.py`` prints."""
    printing = [rel.as_posix() for rel, tree in _modules() if rel.as_posix() != "cli.py"
                and any(isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
                        and n.func.id == "print" for n in ast.walk(tree))]
    assert printing == []


def test_package_init_declares_all():
    """Oracle: every package ``__init__`` declares its public names in ``__all__``."""
    for path in [ROOT / "__init__.py", *ROOT.glob("*/__init__.py")]:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        assert any(isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in n.targets)
                   for n in tree.body), path
