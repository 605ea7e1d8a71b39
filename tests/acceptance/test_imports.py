"""The layers import one way: library (tcg_bt) <- sim_humans <- programs (tcg_bt.programs).

Walks every module's imports (module level and inside functions, and the string literals
given to `importlib.import_module`, read from the source, so nothing is executed) and fails on a module that imports a module that imports it
back (any cycle), on a library module importing `sim_humans` or a program, and on
`sim_humans` importing a program.
"""
import ast
from pathlib import Path

import tcg_bt
from tcg_bt.bt import run

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("tcg_bt", "sim_humans")
# the application layer: programs that may use the simulated humans; nothing imports them
# but each other. No exception is allowed by name.
PROGRAMS = ("tcg_bt.programs",)


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The known modules `name` imports (`from a import b` counts a.b when that is a module)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif _string_import(node):
            targets = [node.args[0].value]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:      # `import tcg_bt.bt.selector` -> that module
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
            # and the packages above it, whose __init__ runs first -- but not the importer's
            # own (a submodule importing a sibling while its package imports it is the usual
            # package, not a cycle)
            while (t := t.rpartition(".")[0]):
                if t in known and not (name == t or name.startswith(t + ".")):
                    found.add(t)
    return found


def _string_import(node: ast.AST) -> bool:
    """``importlib.import_module("a.b")`` or ``import_module("a.b")`` with a literal name."""
    if not (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)):
        return False
    f = node.func
    return (isinstance(f, ast.Attribute) and f.attr == "import_module") or \
        (isinstance(f, ast.Name) and f.id == "import_module")


def graph() -> dict[str, set[str]]:
    mods = modules()
    return {m: imports(m, p, set(mods))
            for m, p in mods.items()}


def is_program(m: str) -> bool:
    return any(m == p or m.startswith(p + ".") for p in PROGRAMS)


def test_no_module_imports_a_module_that_imports_it_back():
    g = graph()
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):                       # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g[v]:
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
                cycles.append(sorted(comp))
    for v in sorted(g):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_the_library_never_imports_the_simulated_humans_or_a_program():
    bad = [(m, t) for m, ts in graph().items() if m.startswith("tcg_bt") and not is_program(m)
           for t in ts if t.startswith("sim_humans") or is_program(t)]
    assert not bad, f"library modules importing sim_humans or programs: {bad}"


def test_the_simulated_humans_never_import_a_program():
    bad = [(m, t) for m, ts in graph().items() if m.startswith("sim_humans")
           for t in ts if is_program(t)]
    assert not bad, bad


def test_the_walk_sees_imports():
    g = graph()
    assert "tcg_bt.bt.selector" in g["tcg_bt.bt.humans"]
    assert "tcg_bt.demonstrations" in g["sim_humans.operator"]
    assert "sim_humans.leaves" in g["tcg_bt.programs.run"]


def test_the_walk_sees_imports_by_string(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("import importlib\nfrom importlib import import_module\n"
                      "def f():\n    importlib.import_module('sim_humans.leaves')\n"
                      "    import_module('tcg_bt.programs.run')\n")
    assert imports("tcg_bt.m", source, set(modules())) >= {"sim_humans.leaves", "tcg_bt.programs.run"}


def test_the_walk_sees_the_packages_an_import_initialises(tmp_path):
    """`from tcg_bt.learning.statistics import X` runs tcg_bt/learning/__init__.py first: a
    top-level module doing so while learning imports it is a cycle (counting.py was one)."""
    source = tmp_path / "m.py"
    source.write_text("from .learning.statistics import Statistics\n")
    assert "tcg_bt.learning" in imports("tcg_bt.m", source, set(modules()))
    inner = tmp_path / "n.py"          # a sibling of its own package's modules: no edge upwards
    inner.write_text("from .statistics import Statistics\n")
    assert "tcg_bt.learning" not in imports("tcg_bt.learning.n", inner, set(modules()))


def test_moved_modules_left_no_old_paths_behind():
    import importlib.util
    for old in ("tcg_bt.bench", "tcg_bt.curve", "tcg_bt.experiments", "tcg_bt.soak", "tcg_bt.bt.run",
                "tcg_bt.cli"):
        assert importlib.util.find_spec(old) is None, old
    assert not hasattr(tcg_bt.bt, "SimParticipant") and not hasattr(tcg_bt.bt.humans, "SimParticipant")
    assert not hasattr(tcg_bt, "load") and not hasattr(tcg_bt, "save")
    assert run is tcg_bt.bt.loop.run
