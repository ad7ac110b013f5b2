"""If this fails, the add-on's modules import each other in a circle, or one module uses another's
private name (a leading underscore): the structure the next change has to work in."""
import ast

from conftest import ROOT

PACKAGE = "adaptive_ppm_addon"


def _modules():
    """{dotted module name: parsed source} of every module of the add-on, sub-packages included."""
    root = ROOT / PACKAGE
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = (path, ast.parse(path.read_text(), filename=str(path)))
    return modules


def _imports(name, path, tree, known):
    """(module imported, names taken from it) for every import of the package anywhere in the file
    (functions included: an import deferred to run time is still an edge of the graph)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith(PACKAGE):
                continue
            for alias in node.names:
                submodule = f"{target}.{alias.name}"
                found.append((submodule, []) if submodule in known else (target, [alias.name]))
        elif isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names if alias.name.startswith(PACKAGE)]
    return [(target, names) for target, names in found if target in known]


def test_the_add_on_imports_no_module_in_a_circle_and_no_private_name_of_another():
    modules = _modules()
    assert f"{PACKAGE}.cli.headless" in modules and f"{PACKAGE}.export.scene" in modules  # it sees sub-packages
    graph, private = {}, []
    for name, (path, tree) in modules.items():
        edges = _imports(name, path, tree, modules)
        # A package's __init__ importing its own modules is how a package is made, not a dependency circle.
        graph[name] = {target for target, _ in edges if target != name and not name.startswith(target + ".")}
        private += [f"{name} imports {target}.{n}" for target, names in edges for n in names if n.startswith("_")]
        imported_as = {alias.asname or alias.name: f"{n.module}.{alias.name}" if isinstance(n, ast.ImportFrom) else alias.name
                       for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
                       for alias in n.names}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.attr.startswith("_")
                    and not node.attr.startswith("__") and node.value.id in imported_as
                    and (node.value.id in ("headless", "farm", "still_merge", "engine", "viewport")
                         or PACKAGE in imported_as[node.value.id])):
                private.append(f"{name} uses {node.value.id}.{node.attr}")
    assert not private, private

    # Depth-first search for a cycle.
    state, path = {}, []

    def visit(node):
        state[node] = "open"
        path.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == "open":
                raise AssertionError("import circle: " + " -> ".join(path[path.index(target):] + [target]))
            if target not in state:
                visit(target)
        path.pop()
        state[node] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module)


def test_nothing_in_the_add_on_imports_its_command_line():
    # The command line drives the add-on; the add-on (engine, panels, export) never needs it.
    modules = _modules()
    for name, (path, tree) in modules.items():
        if name.startswith(f"{PACKAGE}.cli") or name == f"{PACKAGE}.__main__":
            continue
        targets = {target for target, _ in _imports(name, path, tree, modules)}
        assert not any(t.startswith(f"{PACKAGE}.cli") for t in targets), (name, targets)
