"""The package's import graph: no loop, and no import from a lower layer to a higher one."""
import ast
from pathlib import Path

import gfid_moo

PACKAGE = Path(gfid_moo.__file__).parent
LAYERS = [  # low to high; a module imports only from its own layer or below
    {"atomic", "toml_file", "paper", "errors", "progress", "compiled", "schema", "threads"},
    {"data", "robots"},
    {"fuzzy", "coding"},
    {"greybox"},
    {"regression", "control"},
    {"problems"},
    {"operators", "algorithms"},
    {"search"},
    {"study"},
    {"cli", "__init__", "__main__"},
]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("gfid_moo")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if base.startswith("gfid_moo"):
                found.add(base)
    return found


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports(p) for p in PACKAGE.rglob("*.py")}


def layer(module: str) -> int:
    top = module.split(".")[1] if "." in module else "__init__"
    return next(i for i, names in enumerate(LAYERS) if top in names)


def test_every_top_level_module_has_a_layer():
    for module in graph():
        layer(module)


def test_no_module_imports_from_a_higher_layer():
    wrong = [(m, d) for m, deps in graph().items() for d in deps if d != "gfid_moo" and layer(d) > layer(m)]
    assert not wrong, f"imports from a higher layer: {wrong}"


def test_the_import_graph_has_no_loop():
    edges = graph()
    known = set(edges)

    def resolve(dep):  # "gfid_moo.fuzzy" may name a package: its __init__ is a module of the graph
        return dep if dep in known else None

    state = {}

    def visit(node, trail):
        state[node] = "open"
        for dep in filter(None, map(resolve, edges.get(node, ()))):
            if dep == node:
                continue
            if state.get(dep) == "open":
                raise AssertionError(f"import loop: {' -> '.join(trail + [node, dep])}")
            if dep not in state:
                visit(dep, trail + [node])
        state[node] = "done"

    for node in edges:
        if node not in state:
            visit(node, [])


def test_no_module_imports_another_modules_private_names():
    sources = [*PACKAGE.rglob("*.py"), *(PACKAGE.parent / "studies").glob("*.py"),
               *(PACKAGE.parent / "benchmarks").glob("*.py")]
    private = [(str(path.relative_to(PACKAGE.parent)), node.module, alias.name) for path in sources
               for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.ImportFrom)
               and (node.module or "").startswith("gfid_moo") for alias in node.names if alias.name.startswith("_")]
    assert not private, f"imports of private names: {private}"
