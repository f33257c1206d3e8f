"""The layering rule: shakenv never imports analysis or agents (style.md)."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_importing_shakenv_loads_no_upper_layer():
    code = ("import sys, shakenv, shakenv.env, shakenv.vector_env; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('analysis', 'agents')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]", out


def test_no_shakenv_source_names_an_upper_layer():
    # lazy imports inside functions count too: parse every import statement
    for path in (ROOT / "shakenv").rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in ("analysis", "agents"), (path, name)


def test_analysis_never_imports_agents():
    for path in (ROOT / "analysis").rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module.split(".")[0] != "agents", (path, node.module)
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] != "agents" for a in node.names), path
