"""Type hints: every public function of the three packages annotated, and mypy clean on them.

"Public": a function or method (at any depth: module level, methods, nested functions and classes) whose
name does not start with ``_``, dunders (``__init__``, ``__call__``) included. "Annotated": every parameter
but ``self`` / ``cls`` has an annotation (``*args`` and ``**kwargs`` too) and so does the return
(``-> None`` too). mypy's configuration (the files, ``check_untyped_defs``) is ``[tool.mypy]`` in
pyproject.toml.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("uavtrack_env", "baselines", "agents")


def _is_public(name: str) -> bool:
    return not name.startswith("_") or (name.startswith("__") and name.endswith("__"))


def _missing(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> list[str]:
    """What ``fn`` leaves unannotated: parameter names (``*args``, ``**kwargs`` spelt so) and ``return``."""
    a = fn.args
    params = [(p.arg, p) for p in a.posonlyargs + a.args + a.kwonlyargs]
    if a.vararg is not None:
        params.append(("*" + a.vararg.arg, a.vararg))
    if a.kwarg is not None:
        params.append(("**" + a.kwarg.arg, a.kwarg))
    out = [name for name, p in params if p.annotation is None and p.arg not in ("self", "cls")]
    return out + (["return"] if fn.returns is None else [])


def unannotated(packages: tuple[str, ...] = PACKAGES) -> list[str]:
    """``path:line name (missing ...)`` of every public function of ``packages`` with a missing annotation."""
    found = []
    for pkg in packages:
        for root, dirs, files in os.walk(os.path.join(REPO, pkg)):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(f for f in files if f.endswith(".py")):
                path = os.path.join(root, name)
                with open(path, encoding="utf-8") as fh:
                    tree = ast.parse(fh.read(), filename=path)
                for node in ast.walk(tree):
                    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _is_public(node.name):
                        missing = _missing(node)
                        if missing:
                            rel = os.path.relpath(path, REPO)
                            found.append(f"{rel}:{node.lineno} {node.name} (missing: {', '.join(missing)})")
    return found


def test_every_public_function_is_annotated():
    found = unannotated()
    assert not found, f"{len(found)} public functions miss an annotation:\n" + "\n".join(found)


@pytest.mark.slow
def test_mypy_finds_no_errors():
    """``python -m mypy`` from the repository root (the files and options of ``[tool.mypy]``): zero errors."""
    pytest.importorskip("mypy")
    res = subprocess.run(
        [sys.executable, "-m", "mypy"], cwd=REPO, capture_output=True, text=True, timeout=900, check=False
    )
    output = res.stdout + res.stderr
    assert res.returncode == 0 and "Success: no issues found" in res.stdout, f"mypy:\n{output}"
