"""The add-on's import floors run one way: no module of addon/, operators/, panels/ or cli.py imports,
directly or through others, a module that imports it back (also counting imports inside functions,
which only hide a circle). Read from the source with ``ast``, nothing is imported."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SIDES = ("addon", "operators", "panels")


def _module(path):
    """Dotted name of a source file under the package root (``addon.translate`` for its __init__)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path, name, modules):
    """The modules of ``modules`` that ``path`` (module ``name``) imports: ``from X import y`` imports the
    module X.y if there is one, else X (a package's __init__ that imports y is not counted for it)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.ImportFrom) or node.level == 0:
            continue
        base = package.split(".") if package else []
        base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
        target = ".".join(base + ([node.module] if node.module else []))
        for alias in node.names:
            module = f"{target}.{alias.name}" if target else alias.name
            found.add(module if module in modules else target)
    return found


def _graph():
    files = [ROOT / "cli.py"] + [p for side in SIDES for p in sorted((ROOT / side).rglob("*.py"))]
    modules = {_module(p): p for p in files}
    return {name: {m for m in _imports(path, name, modules) if m in modules and m != name}
            for name, path in modules.items()}


def _circles(graph):
    """Every import circle of ``graph`` ({module: modules it imports}), each as a path back to its start."""
    circles, state = [], {}

    def visit(module, path):
        state[module] = "open"
        for imported in sorted(graph[module]):
            if state.get(imported) == "open":
                circles.append(path[path.index(imported):] + [imported])
            elif imported not in state:
                visit(imported, path + [imported])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    return circles


def test_the_graph_is_read():
    """The reader sees the imports it must: a relative import of a module, of a name, and from a parent."""
    graph = _graph()
    assert "addon.passes" in graph["addon.render"] and "addon.viewport" in graph["addon.render"]
    assert "addon.settings" in graph["addon.translate"]  # from .. import settings as run_settings
    assert "addon.measure" in graph["panels"] and "addon.translate.units" in graph["addon.translate.lights"]


def test_no_import_circle():
    assert _circles(_graph()) == []


def test_a_planted_circle_is_found():
    """The search finds a circle through three modules and one through two, and nothing else (f only
    leads into a circle)."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"e"}, "e": {"d"}, "f": {"a"}}
    assert sorted(map(tuple, _circles(graph))) == [("a", "b", "c", "a"), ("d", "e", "d")]
