"""The add-on's own imports form no circle, counting imports inside functions too: a circle hidden
by an import inside a function is still a circle (docs/architecture.md, "The stages")."""
import ast
import os

ADDON = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "addon")
PACKAGE = "facetensor"


def module_names() -> dict[str, str]:
    """Every module of the add-on by dotted name, with its file."""
    out = {}
    root = os.path.join(ADDON, PACKAGE)
    for folder, _, files in os.walk(root):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), ADDON)[:-3].replace(os.sep, ".")
                out[rel[: -len(".__init__")] if rel.endswith(".__init__") else rel] = os.path.join(folder, f)
    return out


def imports_of(name: str, path: str, modules: dict) -> dict[str, int]:
    """First-party modules ``name`` imports (anywhere in the file), each with a line it does so on;
    a module imported from a package also runs the package's ``__init__`` (unless it is the
    importer's own)."""
    is_package = path.endswith("__init__.py")
    base = name.split(".") if is_package else name.split(".")[:-1]
    found = {}
    for node in ast.walk(ast.parse(open(path, encoding="utf-8").read(), path)):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = ".".join(base[: len(base) - node.level + 1])
                mod = f"{anchor}.{node.module}" if node.module else anchor
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
        for t in targets:
            if not (t == PACKAGE or t.startswith(PACKAGE + ".")):
                continue
            if t not in modules and t != f"{PACKAGE}._native":
                found.setdefault(f"(missing) {t}", node.lineno)
                continue
            parts = t.split(".")
            for k in range(1, len(parts) + 1):  # the packages on the way run their __init__ first
                step = ".".join(parts[:k])
                if step in modules and step != name and not name.startswith(step + "."):
                    found.setdefault(step, node.lineno)
    return found


def find_cycle(graph: dict) -> list:
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in graph.get(n, ()):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return []


def test_the_add_on_has_no_import_circle():
    modules = module_names()
    graph = {n: imports_of(n, p, modules) for n, p in modules.items()}
    missing = [f"{n} line {line}: {m}" for n, found in graph.items() for m, line in found.items()
               if m.startswith("(missing)")]
    assert not missing, "imports of modules that do not exist: " + "; ".join(missing)
    cycle = find_cycle(graph)
    where = [f"{a} imports {b} (line {graph[a][b]})" for a, b in zip(cycle, cycle[1:], strict=False)]
    assert not cycle, "import circle: " + "; ".join(where)


def test_the_check_finds_a_circle_hidden_in_a_function(tmp_path):
    """The check itself: two modules importing each other, one of them inside a function."""
    pkg = tmp_path / PACKAGE
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("def f():\n    from .a import x\n    return x\n")
    modules = {PACKAGE: str(pkg / "__init__.py"), f"{PACKAGE}.a": str(pkg / "a.py"), f"{PACKAGE}.b": str(pkg / "b.py")}
    graph = {n: imports_of(n, p, modules) for n, p in modules.items()}
    (pkg / "c.py").write_text("from .gone import y\n")  # a module that does not exist is reported
    assert imports_of(f"{PACKAGE}.c", str(pkg / "c.py"), modules) == {f"(missing) {PACKAGE}.gone": 1}
    assert find_cycle(graph) in ([f"{PACKAGE}.a", f"{PACKAGE}.b", f"{PACKAGE}.a"],
                                 [f"{PACKAGE}.b", f"{PACKAGE}.a", f"{PACKAGE}.b"])


def stage_of(name: str, modules: dict) -> str:
    """A module's stage: its sub-package of the add-on (``io``, ``model``, ``blender``, ...), or
    the top-level module itself (``errors``, ``units``, ``cli``)."""
    parts = name.split(".")
    if len(parts) > 2 or modules.get(name, "").endswith("__init__.py") and len(parts) == 2:
        return parts[1]
    return name.split(".", 1)[1] if "." in name else "(package)"


def test_the_stages_import_one_way():
    """No two stages import each other, through any chain of modules (``io`` and ``data`` did)."""
    modules = module_names()
    stages = {}
    for n, p in modules.items():
        for m in imports_of(n, p, modules):
            a, b = stage_of(n, modules), stage_of(m, modules)
            if a != b and not m.startswith("(missing)") and a != "(package)":
                stages.setdefault(a, {}).setdefault(b, f"{n} imports {m}")
    cycle = find_cycle(stages)
    assert not cycle, "stages import each other: " + "; ".join(stages[a][b] for a, b in
                                                                 zip(cycle, cycle[1:], strict=False))
