"""The package's layers: no import from a lower layer to a higher one, no import cycle.

Every top-level module or package of ``rollwalk`` has a rank; a module may import from a lower
rank or from its own package, never from a sibling of the same rank or from above. Imports
inside functions (lazy ones) count too: they are dependencies all the same. A new top-level
module must be given a rank here, which is the point: say where it sits.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

SRC = pathlib.Path(__file__).resolve().parents[2] / "src"
PACKAGE = SRC / "rollwalk"

RANKS = {
    # the shared vocabulary: imports nothing of rollwalk but each other
    "constants": 0,
    "errors": 0,
    "interrupts": 0,
    "rotations": 0,
    "__init__": 0,
    "config": 1,
    "log": 1,
    "references": 1,  # the planner → WBC interface, below both
    "robot": 1,
    "models": 2,
    "metrics": 2,
    "video": 2,
    "plots": 3,  # figures of a log, in the metrics' frames (heading-frame velocities, yaw rate)
    # the controller's components and the simulator: siblings, none imports another
    "sim": 3,
    "estimation": 3,
    "planning": 3,
    "wbc": 3,
    # composition: scenarios, then the runner that closes the loop
    "scenarios": 4,
    "referee": 5,  # falls, contacts and the derived truth, from the simulator's ground truth
    "outputs": 5,  # the run directory: metrics, log, plots
    "loop": 6,
    # tools on top of the runner
    "diagnose": 7,
    "runs": 7,  # one config in closed loop → its metrics; the executors (serial, process pool, Ray)
    "session": 7,  # the runner's tick, stepped by the caller under a command stream
    "benchmarks": 7,
    "tune": 8,
    "sweep": 8,
    "bench": 8,
    "teleop": 8,  # the keyboard and MuJoCo's viewer around a Session
    "gym": 8,  # the Gymnasium environment around a Session
    "reproduce": 8,  # the paper's Section V claims → runs (loop.run_scenario) → REPRODUCING.md
    "robustness": 9,  # the envelope: studies of sweep rows (sweep.make_row) → docs/robustness.md
    "cli": 10,
}

# The one import that goes up: the package's PEP 562 ``__getattr__`` hands out ``rollwalk.Session``
# on first use, so ``import rollwalk`` itself still imports nothing of the package.
LAZY_REEXPORTS = {("__init__", "session")}


def _module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _walk(node: ast.AST):
    """``ast.walk`` without ``if TYPE_CHECKING:`` blocks (annotations only, never imported)."""
    for child in ast.iter_child_nodes(node):
        if _is_type_checking(child):
            continue
        yield child
        yield from _walk(child)


def _imports(path: pathlib.Path, top_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else _walk(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith("rollwalk"):
                found.add(node.module)
                found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("rollwalk"))
    return found


def _top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _sources() -> list[pathlib.Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_every_top_level_module_has_a_rank():
    tops = {_top(_module_name(p)) for p in _sources()}
    assert tops - set(RANKS) == set(), "give the new top-level modules a rank in RANKS"


@pytest.mark.parametrize("path", _sources(), ids=lambda p: _module_name(p))
def test_imports_go_down(path):
    here = _top(_module_name(path))
    bad = sorted(
        imported
        for imported in _imports(path, top_level_only=False)
        if (there := _top(imported)) != here
        and there in RANKS
        and RANKS[there] >= RANKS[here]
        and (here, there) not in LAZY_REEXPORTS
    )
    assert not bad, f"{_module_name(path)} (rank {RANKS[here]}) imports from a layer not below it: {bad}"


def test_no_import_cycle_at_module_level():
    modules = {_module_name(p): p for p in _sources()}
    graph = {
        name: {m for m in _imports(path, top_level_only=True) if m in modules and m != name}
        for name, path in modules.items()
    }
    # a package's own __init__ re-exporting its modules is not a cycle of theirs
    for name in graph:
        graph[name] = {m for m in graph[name] if not name.startswith(m + ".")}
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt) :] + [nxt] if nxt in stack else [node, nxt]
                raise AssertionError("import cycle: " + " → ".join(cycle))
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
