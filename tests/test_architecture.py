"""The house rules of issue 21 that a reader cannot see from one file: no function over
120 lines outside ``mjpatrol/cli``, and at most 40 function-local imports there (the ones
left load an optional or heavy dependency on purpose, or break an import cycle)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "mjpatrol"
MAX_LINES = 120
MAX_LOCAL_IMPORTS = 40


def _library_trees() -> list[tuple[Path, ast.Module]]:
    return [
        (p, ast.parse(p.read_text(encoding="utf-8")))
        for p in sorted(PACKAGE.rglob("*.py"))
        if "cli" not in p.relative_to(PACKAGE).parts
    ]


def _functions(tree: ast.Module) -> list[ast.FunctionDef | ast.AsyncFunctionDef]:
    return [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def test_no_function_outside_cli_is_over_120_lines():
    long = [
        f"{p.relative_to(PACKAGE.parent)}:{f.lineno} {f.name} ({f.end_lineno - f.lineno + 1})"
        for p, tree in _library_trees()
        for f in _functions(tree)
        if f.end_lineno is not None and f.end_lineno - f.lineno + 1 > MAX_LINES
    ]
    assert not long, long


def test_at_most_40_function_local_imports_outside_cli():
    local = {
        (p, node.lineno)
        for p, tree in _library_trees()
        for f in _functions(tree)
        for node in ast.walk(f)
        if isinstance(node, (ast.Import, ast.ImportFrom))
    }
    assert local, "the walk found no local import at all: it is not looking at the package"
    assert len(local) <= MAX_LOCAL_IMPORTS, sorted(
        f"{p.relative_to(PACKAGE.parent)}:{line}" for p, line in local
    )
