"""The layering the project promises, enforced: folders import only downward, no import cycles, pure numerics
import neither MuJoCo nor Rerun, and `twin --help` stays light.

Layers, bottom up (each may import those below it):

    core      twin.errors, twin.limits, twin.schema, twin.state
    reduced   twin.reduced   (pure numerics)
    control   twin.control   (pure numerics)      robot  twin.robot (MuJoCo; not control)
    batch     twin.batch     (twins stepped together: control and robot on arrays; twin.batch.numerics pure)
    io        twin.io
    studies   twin.studies
    ros       twin.ros
    cli       twin.cli, twin (the package's lazy API)
"""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "twin"
CORE = {"twin.errors", "twin.limits", "twin.schema", "twin.state"}
ALLOWED = {
    "core": {"core"},
    "reduced": {"core", "reduced"},
    "control": {"core", "reduced", "control"},
    "robot": {"core", "reduced", "robot"},
    "batch": {"core", "reduced", "control", "robot", "batch"},
    "io": {"core", "reduced", "control", "robot", "io"},
    "studies": {"core", "reduced", "control", "robot", "batch", "io", "studies"},
    "ros": {"core", "reduced", "control", "robot", "batch", "io", "studies", "ros"},
    "ros2": {"core", "reduced", "control", "robot", "batch", "io", "studies", "ros", "ros2"},
    "cli": {"core", "reduced", "control", "robot", "batch", "io", "studies", "ros", "ros2", "cli"},
}
#: Modules whose imports of twin.* inside functions are allowed, and why.
LAZY_ALLOWED = {
    "twin.cli": "each command imports its job when it runs, so that `twin --help` loads no numpy or MuJoCo",
    "twin": "the package's API names resolve on first use, so that `import twin` stays light",
}
PURE = ["twin.reduced", "twin.control", "twin.batch.numerics", "twin.state", "twin.schema", "twin.limits",
        "twin.errors", "twin.robot.params", "twin.robot.delta", "twin.robot.odometry", "twin.robot.kobuki",
        "twin.robot.channel", "twin.robot.steps"]


def layer(module: str) -> str:
    if module in CORE:
        return "core"
    if module in ("twin", "twin.cli"):
        return "cli"
    return module.split(".")[1]


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports(path: Path):
    """(imported twin module, inside a function?) for every import in the file."""
    tree = ast.parse(path.read_text())
    known = modules()
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend((a.name, inner) for a in child.names if a.name.split(".")[0] == "twin")
            elif isinstance(child, ast.ImportFrom) and child.module and child.module.split(".")[0] == "twin":
                for a in child.names:  # `from twin.robot import sim` imports the module twin.robot.sim
                    sub = f"{child.module}.{a.name}"
                    found.append((sub if sub in known else child.module, inner))
            visit(child, inner)

    visit(tree, False)
    return found


def test_folders_import_only_downward():
    bad = []
    for name, path in modules().items():
        for target, _ in imports(path):
            if layer(target) not in ALLOWED[layer(name)]:
                bad.append(f"{name} ({layer(name)}) imports {target} ({layer(target)})")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    graph = {name: {t for t, _ in imports(path) if t != name} for name, path in modules().items()}
    graph = {k: {t for t in v if t in graph} for k, v in graph.items()}
    # a package's __init__ importing its own submodules is not a cycle through the package
    for k, v in graph.items():
        v.discard(k)
    seen, stack, cycles = set(), [], []

    def walk(node, on_path):
        seen.add(node)
        stack.append(node)
        on_path.add(node)
        for nxt in sorted(graph[node]):
            if nxt in on_path and not (node.startswith(nxt + ".")):
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in seen:
                walk(nxt, on_path)
        on_path.discard(node)
        stack.pop()

    for node in sorted(graph):
        if node not in seen:
            walk(node, set())
    assert not cycles, "\n".join(cycles)


def test_no_lazy_twin_imports_except_the_cli():
    bad = [f"{name} imports {target} inside a function" for name, path in modules().items() if name not in LAZY_ALLOWED
           for target, inner in imports(path) if inner]
    assert not bad, "\n".join(bad)


def _modules_after_import(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys; print(' '.join(sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_pure_numerics_import_no_mujoco_and_no_rerun():
    importable = [m for m in modules() if any(m == p or m.startswith(p + ".") for p in PURE)]
    loaded = _modules_after_import("\n".join(f"import {m}" for m in importable))
    assert "mujoco" not in loaded
    assert "rerun" not in loaded


def test_cli_help_imports_nothing_heavy():
    loaded = _modules_after_import("import sys; sys.argv = ['twin', '--help']\n"
                                   "from twin.cli import _parser\n_parser()")
    assert not {"mujoco", "rerun", "scipy", "numpy", "matplotlib"} & loaded


def test_the_twin_and_the_tracking_loop_do_not_log():
    loaded = _modules_after_import("import twin.robot.sim, twin.studies.tracking, twin.studies.identification")
    assert "rerun" not in loaded


def test_every_folder_says_what_lives_there_and_what_it_may_import():
    for init in PACKAGE.glob("*/__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        assert "May import" in doc, init


def test_the_flat_names_of_version_0_1_are_gone():
    """No alias of the old flat modules: `import twin.sim` fails like any missing module."""
    names = ("twin.sim", "twin.sweep", "twin.tracking", "twin.scenario")
    code = ("import importlib\n"
            f"for name in {names!r}:\n"
            "    try:\n"
            "        importlib.import_module(name)\n"
            "        print(name, 'imported')\n"
            "    except ModuleNotFoundError:\n"
            "        print(name, 'missing')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == [w for name in names for w in (name, "missing")]


def test_the_package_exports_exactly_its_named_api():
    """`twin.__all__` is written out, every name in it resolves (lazily) to its module's object, and
    `import twin` alone loads none of them."""
    import importlib

    import twin

    assert set(twin.__all__) == set(twin._LAZY)
    for name in twin.__all__:
        assert getattr(twin, name) is getattr(importlib.import_module(twin._LAZY[name]), name), name
    assert set(twin.__all__) <= set(dir(twin))
    loaded = _modules_after_import("import twin")
    assert not {m for m in loaded if m.startswith("twin.")}


#: The longest a function in twin/ may be: past it, a function does more than one thing (issue #23).
MAX_FUNCTION_LINES = 120


def test_no_function_is_longer_than_the_limit():
    long = []
    for name, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{name}.{node.name}: {lines} lines")
    assert not long, "\n".join(long)
