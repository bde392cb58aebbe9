"""The layering of DESIGN.md, read off the source: imports run one way (models <- control, planner <- g1_stack), only
the planner's simulator side (``planner.simdata``) imports the simulator, and no module imports itself back."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "control", "planner", "g1_stack")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every project module ``path`` imports, at the top or inside a function (a lazy import is a dependency too)."""
    mod = _module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                root = ".".join(base + ([node.module] if node.module else []))
            else:
                root = node.module
            names = [f"{root}.{a.name}" for a in node.names]
        else:
            continue
        out |= {n for n in names if n.split(".")[0] in PACKAGES}
    return out


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    graph = {}
    for mod, path in files.items():
        # "from pkg import name" depends on the module pkg.name when it is one, else on pkg (its __init__)
        graph[mod] = {n if n in files else n.rpartition(".")[0] for n in _imports(path)} & set(files) - {mod}
    return graph


def test_no_module_imports_itself_back_through_others():
    graph = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_lower_layers_never_import_the_runtime():
    bad = []
    for mod, deps in _graph().items():
        top = mod.split(".")[0]
        if top == "g1_stack" or mod.startswith("planner.simdata"):
            continue
        allowed = {"models": {"models"}, "control": {"models", "control"}, "planner": {"models", "planner"}}[top]
        bad += [f"{mod} imports {d}" for d in sorted(deps) if d.split(".")[0] not in allowed]
    assert not bad, "arrows running up or sideways:\n" + "\n".join(bad)


def test_the_planner_simulator_side_reads_only_the_simulator_of_the_runtime():
    bad = [f"{m} imports {d}" for m, deps in _graph().items() if m.startswith("planner.simdata")
           for d in deps if d.startswith("g1_stack") and not d.startswith("g1_stack.sim")]
    assert not bad, "\n".join(bad)


def test_the_graph_sees_the_imports_it_checks():
    """The checks above would pass on an empty graph: the reader must find known arrows, lazy ones included."""
    g = _graph()
    assert "models.g1.messages" in g["control.reach"]
    assert "g1_stack.sim.views" in g["planner.simdata.labels"]
    assert "planner.checkpoint" in g["planner.policy"]
    assert any(d.startswith("planner") for d in g["g1_stack.tasks.navigate"])  # imported inside a function


def test_task_and_locomotion_functions_stay_short():
    """Every function in ``g1_stack/tasks`` and ``control/locomotion`` fits in 80 lines (the episode loop is shared;
    a task or controller stage that grows past that wants splitting)."""
    long = []
    for folder in ("g1_stack/tasks", "control/locomotion"):
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = node.end_lineno - node.lineno + 1
                    if n > 80:
                        long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    assert not long, "\n".join(long)
