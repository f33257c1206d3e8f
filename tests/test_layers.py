"""The layering rule (docs/architecture.md): imports point down the layers only.

    shakenv_cli                  the command line: imports everything below
      ^
    agents        tooling        RL agents and scoring | benchmarks, figures, reports
      ^              ^           (peers: neither imports the other)
    analysis                     theory, critical search, sweeps, the inverse problem
      ^
    shakenv                      physics: column, drive, models (with their kernels), env

Every import statement counts, lazy ones inside functions included.
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("shakenv", "analysis", "agents", "tooling", "shakenv_cli")
#: what each package may import from the project
ALLOWED = {
    "shakenv": {"shakenv"},
    "analysis": {"shakenv", "analysis"},
    "agents": {"shakenv", "analysis", "agents"},
    "tooling": {"shakenv", "analysis", "tooling"},
    "shakenv_cli": set(PACKAGES),
}


def _imported_packages(path: pathlib.Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names & set(PACKAGES)


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_point_down_the_layers(package):
    files = list((ROOT / package).rglob("*.py"))
    assert files, f"no sources under {package}/"
    bad = {str(p.relative_to(ROOT)): sorted(_imported_packages(p) - ALLOWED[package])
           for p in files if _imported_packages(p) - ALLOWED[package]}
    assert not bad, bad


def test_the_rule_can_fail(tmp_path):
    # the checker itself: a file of the physics layer that imports an upper layer is caught
    f = tmp_path / "x.py"
    f.write_text("def f():\n    from analysis.theory import inverse_response\n")
    assert _imported_packages(f) - ALLOWED["shakenv"] == {"analysis"}


def test_importing_shakenv_loads_no_upper_layer_and_no_env_module():
    code = ("import sys, shakenv, shakenv.models, shakenv.env; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            f"{PACKAGES[1:]!r}), 'shakenv.env.bead_column' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    # the env module itself is loaded only when an env is made (string entry points)
    assert out == "[] False", out


def test_agents_outside_the_sb3_package_import_no_rl_library():
    # issue 15: the SB3 code lives in agents/sb3/ (hyperparams, callbacks, training,
    # policy, prior's VecEnv wrapper); evaluation, scoring, baselines, the priors and the
    # env kwargs they share do not need it
    code = ("import sys, agents.env_kwargs, agents.evaluate, agents.score, "
            "agents.baselines, agents.prior; print(sorted(m for m in "
            "('stable_baselines3', 'torch', 'sb3_contrib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.strip()
    assert out == "[]", out
    assert sorted(p.stem for p in (ROOT / "agents" / "sb3").glob("*.py")) == [
        "__init__", "callbacks", "hyperparams", "policy", "prior", "training"]


def test_old_sb3_module_reexports_the_same_objects():
    import agents.sb3 as new
    import agents.sb3_agents as old

    for name in old.__all__:
        assert getattr(old, name) is getattr(new, name), name


def _private_uses(path: pathlib.Path, module: str) -> list[str]:
    """Private names imported from ``module`` and private attributes of other objects
    (``x._name`` with x not ``self``/``cls``) used in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == module:
            bad += [a.name for a in node.names if a.name.startswith("_")]
        elif (isinstance(node, ast.Attribute) and node.attr.startswith("_")
              and not node.attr.startswith("__")
              and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
            bad.append(f"line {node.lineno}: .{node.attr}")
    return bad


def test_vector_env_uses_only_public_names_of_the_single_env(tmp_path):
    assert _private_uses(ROOT / "shakenv" / "env" / "vector.py",
                         "shakenv.env.bead_column") == []
    # the check can fail
    f = tmp_path / "v.py"
    f.write_text("from shakenv.env.bead_column import _Trial\ndef f(env):\n"
                 "    return env._prepare(1)\n")
    assert len(_private_uses(f, "shakenv.env.bead_column")) == 2
