"""The package's layers point one way (docs/architecture.md), checked on its import graph.

The graph counts every import, function-local ones included (grimp, import-linter's graph).
"""

import ast
import subprocess
import sys
from pathlib import Path

import grimp
from conftest import ROOT

LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"  # installed by the test extra
MAX_LOCAL_IMPORTS = 5  # function-local imports of the package's own modules


def _graph():
    return grimp.build_graph("srl_jax")


def _cycles(adjacency: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in adjacency[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for module in sorted(adjacency):
        if module not in index:
            visit(module)
    return out


def test_cycle_finder_finds_a_planted_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_among_the_modules():
    graph = _graph()
    adjacency = {m: graph.find_modules_directly_imported_by(m) for m in graph.modules}
    assert _cycles(adjacency) == []


def test_layers_contract_holds():
    # The layers contract of pyproject.toml ([tool.importlinter]): cli > app > io > setup >
    # control > planners > task > physics > core.
    run = subprocess.run([str(LINT_IMPORTS)], cwd=ROOT, capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout[-3000:]
    assert "1 kept, 0 broken" in run.stdout


def test_function_local_imports_of_the_package_are_few():
    local = []
    for path in sorted((ROOT / "srl_jax").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom | ast.Import) and node.col_offset > 0:
                names = (
                    [node.module or ""]
                    if isinstance(node, ast.ImportFrom)
                    else [a.name for a in node.names]
                )
                if any(n == "srl_jax" or n.startswith("srl_jax.") for n in names):
                    local.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert len(local) <= MAX_LOCAL_IMPORTS, local
