"""The examples in ``examples/`` run as a user runs them: in a child process, from the
repository root, with only the repository on the path.

* ``test_my_model.py`` (a user's pytest suite) runs as a test, with ``-p
  shakenv.testing.plugin`` as a source checkout needs it;
* ``scripted_rollout.py`` and ``rl_experiment.py`` run as smoke runs in their small-budget
  modes (``--quick`` and ``SHAKENV_EXAMPLE_QUICK=1``, one each), checked by exit code and
  the files they write; their full runs (a 32-trial rollout, 60k trials of training) are
  marked slow, and the trained agent must beat random search, the least a minute of
  training owes.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(args: list[str], *, quick_env: bool = False, timeout: float = 600.0):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p), "MPLBACKEND": "Agg"}
    env.pop("SHAKENV_EXAMPLE_QUICK", None)
    env.pop("PYTEST_ADDOPTS", None)
    if quick_env:
        env["SHAKENV_EXAMPLE_QUICK"] = "1"
    out = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=timeout)
    assert out.returncode == 0, f"exit {out.returncode}\n{out.stdout[-4000:]}\n{out.stderr[-4000:]}"
    return out


def _png_shape(path: Path) -> tuple[int, ...]:
    import matplotlib.image

    assert path.is_file(), path
    return matplotlib.image.imread(path).shape


def test_user_test_file_passes_with_the_plugin():
    out = _run(["-m", "pytest", "-q", "-p", "shakenv.testing.plugin", "-p", "no:cacheprovider",
                str(EXAMPLES / "test_my_model.py")])
    assert re.search(r"\b7 passed\b", out.stdout), out.stdout


def test_scripted_rollout_quick(tmp_path):
    out = _run([str(EXAMPLES / "scripted_rollout.py"), "--quick", "--out", str(tmp_path)])
    trials = re.findall(r"^trial +\d+: w0 = .* rad/s  Gamma = .*(separated|holds)", out.stdout,
                        flags=re.M)
    assert len(trials) == 6, out.stdout  # QUICK_BUDGET, each trial printed
    shape = _png_shape(tmp_path / "scripted_rollout_last_trial.png")
    assert len(shape) == 3 and shape[2] in (3, 4) and min(shape[:2]) > 100


def test_rl_experiment_quick(tmp_path):
    _run([str(EXAMPLES / "rl_experiment.py"), "--out", str(tmp_path)], quick_env=True)
    table = (tmp_path / "rl_experiment.md").read_text()
    for agent in ("random", "scan", "scripted", "ppo"):
        assert re.search(rf"^\| {agent} \| 1 \|", table, flags=re.M), table
    assert (tmp_path / "ppo" / "model.zip").is_file()
    assert len(_png_shape(tmp_path / "rl_experiment.png")) == 3


def _medians(table: str) -> dict[str, float]:
    return {m.group(1): float(m.group(2))
            for m in re.finditer(r"^\| (\w+) \| \d+ \| ([\d.]+) \|", table, flags=re.M)}


@pytest.mark.slow
def test_scripted_rollout_full(tmp_path):
    out = _run([str(EXAMPLES / "scripted_rollout.py"), "--out", str(tmp_path)])
    assert len(re.findall(r"^trial +\d+:", out.stdout, flags=re.M)) == 32
    best = float(re.search(r"best separating drive: Gamma = ([\d.]+)", out.stdout).group(1))
    # the paper's column: the periodic model's onset at its first resonance is 0.3127; a
    # 32-trial search without a model should come within 10 % of it
    assert 0.30 < best < 0.345, out.stdout


@pytest.mark.slow
def test_rl_experiment_full_beats_random_search(tmp_path):
    # a fixed number of trials rather than the example's wall clock, so that the outcome
    # does not depend on the machine's load (60k trials: ~30-60 s on 2 cores)
    _run([str(EXAMPLES / "rl_experiment.py"), "--out", str(tmp_path), "--seconds", "600",
          "--timesteps", "60000"])
    med = _medians((tmp_path / "rl_experiment.md").read_text())
    assert med["scripted"] < 1.05, med  # starts at the theory's minimum, 0.6 % away
    assert med["ppo"] < med["random"], med
