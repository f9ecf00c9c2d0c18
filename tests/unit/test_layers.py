"""The package's layers (docs/architecture.md), read from the source: every import of a
grainflow module goes to the importer's own layer or below, the two engines do not import each
other, and the modules import each other without cycles.

An import that has to go upward for a while would be listed in ``UPWARD`` with its reason;
the test fails on any import upward that is not listed, and on a listed one that is gone (so
the list shrinks with the code and never hides a new one). None is listed.
"""

import ast
import pathlib

import grainflow

PACKAGE = pathlib.Path(grainflow.__file__).parent

#: bottom to top; a module may import from its own layer and the layers below it
LAYERS = (
    ("grainflow", "registry", "errors", "data"),   # base: version, registries, errors, data
    ("physics",),                                  # pointwise laws
    ("numerics",),                                 # grids, fields, operators, solvers, lists
    ("parallel",),                                 # ranks: communicator, blocks, halos
    ("io",),                                       # file formats
    ("dem", "fluid"),                              # the two engines
    ("coupling",),                                 # schemes between the engines
    ("simulation",),                               # the run loop, checkpoints
    ("cases", "config"),                           # case files, builders, case families
    ("validation", "bench", "cli"),                # what users run
)
ENGINES = ("dem", "fluid")

#: (importer, imported) pairs that may still go upward, each with its reason; none is left
UPWARD = set()


def _module_name(path):
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path):
    """(imported module, at module level?) for every grainflow import in ``path``."""
    name = _module_name(path)
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    tree = ast.parse(path.read_text())
    in_function = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            in_function.update(id(inner) for inner in ast.walk(node))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = (".".join(package[:len(package) - node.level + 1] + [node.module or ""])
                    .rstrip(".") if node.level else node.module)
            targets = [base]
            # "from grainflow.x import y" may import the submodule grainflow.x.y
            targets += [f"{base}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            continue
        for target in targets:
            if target and (target == "grainflow" or target.startswith("grainflow.")):
                yield target, id(node) not in in_function


def _modules():
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _layer(module):
    top = module.split(".")[1] if "." in module else "grainflow"
    for level, names in enumerate(LAYERS):
        if top in names:
            return level, top
    raise AssertionError(f"{module}: its package {top!r} is in no layer of LAYERS")


def _graph():
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        graph[name] = {(t, top) for t, top in _imports(path) if t in modules}
    return graph


def test_every_package_has_a_layer():
    for module in _modules():
        _layer(module)


def test_imports_go_downward_only():
    upward = set()
    for importer, targets in _graph().items():
        for target, _ in targets:
            if _layer(target)[0] > _layer(importer)[0]:
                upward.add((importer, target))
    new = sorted(upward - UPWARD)
    gone = sorted(UPWARD - upward)
    assert not new, f"imports upward across the layers (docs/architecture.md): {new}"
    assert not gone, f"listed in UPWARD but no longer imported (remove them): {gone}"


#: modules that may import grainflow modules inside a function, with the reason
INNER_IMPORTS = {
    # each command imports its modules when it runs, so `grainflow --help` and a typo in the
    # command line answer without loading Numba kernels, SciPy and matplotlib
    "grainflow.cli": None,
    # the quadrant driver restarts a run through the sensitivity driver, which builds the
    # sediment case, whose set-up imports the quadrant probe: a module-level import would be
    # a cycle
    "grainflow.cases.sediment_channel.quadrant": {"grainflow.cases.sediment_channel.sensitivity"},
}


def test_no_grainflow_import_inside_a_function_but_the_listed():
    inside = set()
    for importer, targets in _graph().items():
        for target, top in targets:
            if not top and not target.startswith(importer + "."):
                allowed = INNER_IMPORTS.get(importer, set())
                if allowed is not None and target not in allowed:
                    inside.add((importer, target))
    assert not inside, f"grainflow imports inside functions (move them to the top): {sorted(inside)}"


def test_the_engines_do_not_import_each_other():
    for importer, targets in _graph().items():
        _, a = _layer(importer)
        for target, _ in targets:
            _, b = _layer(target)
            assert not (a in ENGINES and b in ENGINES and a != b), (importer, target)


def test_module_level_imports_have_no_cycle():
    graph = {name: {t for t, top in targets if top} for name, targets in _graph().items()}
    state = {}

    def visit(node, trail):
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if nxt == node or nxt.startswith(node + "."):
                continue  # a package importing its own submodules
            if state.get(nxt) == "open":
                cycle = trail[trail.index(nxt):] + [nxt] if nxt in trail else [node, nxt]
                raise AssertionError(f"import cycle at module level: {' -> '.join(cycle)}")
            if nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def test_the_layer_check_sees_an_upward_import(tmp_path):
    """The check itself: an engine module that imports the run loop is reported."""
    fake = tmp_path / "grainflow"
    (fake / "dem").mkdir(parents=True)
    (fake / "simulation").mkdir()
    (fake / "__init__.py").write_text("")
    (fake / "dem" / "__init__.py").write_text("")
    (fake / "simulation" / "__init__.py").write_text("")
    (fake / "simulation" / "loop.py").write_text("X = 1\n")
    (fake / "dem" / "model.py").write_text("from grainflow.simulation.loop import X\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, fake
    try:
        graph = _graph()
    finally:
        PACKAGE = saved
    assert ("grainflow.simulation.loop", True) in graph["grainflow.dem.model"]
    assert _layer("grainflow.simulation.loop")[0] > _layer("grainflow.dem.model")[0]
