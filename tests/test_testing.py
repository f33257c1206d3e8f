"""``shakenv.testing`` (assertions) and ``shakenv.testing.plugin`` (the pytest plugin).

Every assertion is shown to pass on a correct input, judged by an oracle independent of the
reference it compares with (the time-domain simulator against the periodic orbit, a dense
brute-force grid against ``onset_minimum``'s refinement, ``analysis.theory``'s root finder),
and to fail on a wrong input with a message that names the model, the column, the drive,
both values, their ratio and the tolerance. The plugin is run in a child pytest (pytester)
with ``-p shakenv.testing.plugin``, as a source checkout uses it, and through a real
``pytest11`` entry point (a throwaway distribution on the path), as an installed one does.

Scene: ``Column.paper(10)`` at w0 = 100 rad/s, where a simulation takes milliseconds and the
periodic model's Gamma_c is 0.36401; the simulator reproduces it to ~1e-4 (its time step).
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from shakenv import Column, Drive, linear_response, periodic_orbit, simulate
from shakenv.testing import (
    OnsetMinimum,
    OracleError,
    assert_agent_near_minimum,
    assert_margin_close,
    assert_onset_close,
    assert_response_matches_linear,
    onset_minimum,
)
from shakenv.testing.plugin import DEFAULT_SEED, resolve_seed

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
SMALL = Column.paper(10)
OMEGA = 100.0


def _parts(*texts: str) -> str:
    """A regex that requires every text, in this order, anywhere in the message."""
    return "(?s)" + ".*".join(re.escape(t) for t in texts)


@pytest.fixture(scope="module")
def timedomain_onset():
    """Gamma_c of the force criterion by the time-domain search (the independent oracle)."""
    from analysis.critical import critical_froude

    res = critical_froude(SMALL, OMEGA, model="timedomain", criterion="force", rtol=1e-5)
    assert res.converged, res.message
    return res


# --------------------------------------------------------------------------- onsets
def test_onset_of_the_simulator_matches_the_periodic_model(timedomain_onset):
    # rtol 1e-3: the simulator's Gamma_c sits ~1e-4 from the orbit's (its time-step error,
    # measured 9.5e-5 here), the orbit's truncation is 1e-6
    assert_onset_close(timedomain_onset, SMALL, model="periodic", rtol=1e-3)
    assert_onset_close(timedomain_onset.gamma, SMALL, OMEGA, model="periodic", rtol=1e-3)


def test_onset_failure_names_model_column_drive_values_ratio_and_tolerance(timedomain_onset):
    wrong = 1.1 * timedomain_onset.gamma
    with pytest.raises(AssertionError, match=_parts(
            "periodic model (force criterion)", "N=10, L=0.6 m, kappa=28000 m²/s², beta=127",
            "w0 = 100 rad/s", "actual Gamma_c:", f"{wrong:.6g}", "periodic model Gamma_c:",
            "0.36401", "ratio:", "actual / periodic model = 1.1", "tolerance:",
            "rtol |reference| = 0 + 0.001", "my context")):
        assert_onset_close(wrong, SMALL, OMEGA, model="periodic", rtol=1e-3,
                           err_msg="my context")


def test_onset_against_the_continuum_theory_and_a_given_reference(timedomain_onset):
    from analysis import theory

    rinv = theory.inverse_response(SMALL, OMEGA)  # analysis' R^-1 (root of the same formula)
    assert_onset_close(rinv, SMALL, OMEGA, model="continuum", rtol=1e-12)
    # the periodic onset against the time-domain result passed in as the reference
    from analysis.critical import critical_froude

    per = critical_froude(SMALL, OMEGA, model="periodic", criterion="force", rtol=1e-6)
    assert_onset_close(per, SMALL, reference=timedomain_onset, rtol=1e-3)
    with pytest.raises(AssertionError, match=_parts("timedomain model", "ratio")):
        assert_onset_close(per, SMALL, reference=timedomain_onset, rtol=1e-6)


def test_onset_against_the_linear_model_explains_the_nonlinearity(timedomain_onset):
    # the nonlinear onset lies ~14 % above the linear one here; a tight rtol fails and the
    # message says that the linear model's a-priori bound (0.39) exceeds it
    with pytest.raises(AssertionError, match=_parts(
            "linear model (force criterion)", "leaves out the Hertz nonlinearity",
            "more than rtol = 0.01", "nonlinear physics (a simulation)")):
        assert_onset_close(timedomain_onset, SMALL, model="linear", rtol=1e-2)
    assert_onset_close(timedomain_onset, SMALL, model="linear", rtol=0.2)


def test_onset_not_finite_or_not_converged_fails_with_the_reason():
    with pytest.raises(AssertionError, match="actual is not a finite number"):
        assert_onset_close(math.nan, SMALL, OMEGA, model="continuum")
    unconverged = SimpleNamespace(gamma=0.5, omega=OMEGA, converged=False,
                                  message="bracket too wide")
    with pytest.raises(AssertionError, match="did not converge: bracket too wide"):
        assert_onset_close(unconverged, SMALL, model="continuum")


def test_onset_bad_arguments():
    with pytest.raises(ValueError, match="rtol"):
        assert_onset_close(0.3, SMALL, OMEGA, rtol=-1.0)
    with pytest.raises(ValueError, match="omega is required"):
        assert_onset_close(0.3, SMALL)
    with pytest.raises(ValueError, match="differs from omega"):
        assert_onset_close(SimpleNamespace(gamma=0.3, omega=90.0), SMALL, OMEGA)
    with pytest.raises(ValueError, match="'geometric' onset but criterion='force'"):
        assert_onset_close(SimpleNamespace(gamma=0.3, omega=OMEGA, criterion="geometric"),
                           SMALL)
    with pytest.raises(ValueError, match="no direct threshold.*reference="):
        assert_onset_close(0.3, SMALL, OMEGA, model="timedomain")
    with pytest.raises(ValueError, match="model: model must be one of"):
        assert_onset_close(0.3, SMALL, OMEGA, model="periodc")
    with pytest.raises(ValueError, match="force criterion only"):
        assert_onset_close(0.3, SMALL, OMEGA, model="periodic", criterion="geometric")
    with pytest.raises(TypeError, match="column must be a shakenv.Column"):
        assert_onset_close(0.3, "paper", OMEGA)
    with pytest.raises(OracleError, match="did not converge"):
        assert_onset_close(0.3, SMALL, OMEGA,
                           reference=SimpleNamespace(gamma=0.3, converged=False, message="x"))


# --------------------------------------------------------------------------- response
def test_small_amplitude_simulation_matches_the_linear_model():
    drive = Drive.from_froude(1e-3, OMEGA)
    res = simulate(SMALL, drive, criterion="force")
    # rtol 1e-3: the simulator's time-step error of the response is 1.3e-4 here and the
    # Hertz nonlinearity at Gamma = 1e-3 (strain 2e-3) ~5e-4 of the force swing
    assert_response_matches_linear(res, SMALL, drive, rtol=1e-3)
    # the orbit carries its column and drive; it is the linear model to ~5e-7 at 1e-3
    assert_response_matches_linear(periodic_orbit(SMALL, drive), rtol=1e-5)


def test_response_failure_names_the_drive_the_phase_and_the_strain():
    drive = Drive.from_froude(0.3, OMEGA)  # strains of 60 %: far from linear
    res = simulate(SMALL, drive, criterion="force")
    with pytest.raises(AssertionError, match=_parts(
            "does not match the discrete linear model", "N=10", "w0 = 100 rad/s",
            "Gamma = A0 w0²/g = 0.3", "actual A_N/A0 (SimResult)", "linear model W_N",
            "ratio:", "phase difference", "rtol |reference| = 0 + 0.001",
            "contacts swing by up to 0.599", "nonlinearity can account")):
        assert_response_matches_linear(res, SMALL, drive, rtol=1e-3)


def test_response_phase_matters_unless_modulus():
    w = complex(linear_response(SMALL, OMEGA))
    assert_response_matches_linear(w.conjugate(), SMALL, OMEGA, modulus=True, rtol=1e-12)
    with pytest.raises(AssertionError, match="phase difference"):
        assert_response_matches_linear(w.conjugate(), SMALL, OMEGA, rtol=1e-3)
    with pytest.raises(AssertionError, match="has no response"):
        assert_response_matches_linear(SimpleNamespace(response=None), SMALL, OMEGA)
    with pytest.raises(ValueError, match="drive is required"):
        assert_response_matches_linear(w, SMALL)


# --------------------------------------------------------------------------- margin
def test_simulated_margin_matches_the_periodic_model():
    drive = Drive.from_froude(0.3, OMEGA)
    res = simulate(SMALL, drive, criterion="geometric")  # margin_force is there too
    # atol 1e-3 g: simulator and orbit differ by 9e-5 g here (the time step)
    assert_margin_close(res, SMALL, drive, model="periodic")
    with pytest.raises(AssertionError, match=_parts(
            "Margin not within tolerance of the periodic model (force criterion)", "N=10",
            "Gamma = A0 w0²/g = 0.3", "actual margin:", "(holds)", "periodic model margin:",
            "ratio:", "atol + rtol |reference| = 0.001", "units of g")):
        assert_margin_close(res.margin_force + 0.01, SMALL, drive)


def test_margin_verdicts_that_disagree_are_named():
    drive = Drive.from_froude(0.3, OMEGA)
    with pytest.raises(AssertionError, match="disagree on the verdict"):
        assert_margin_close(-0.05, SMALL, drive)
    with pytest.raises(ValueError, match="'geometric' margin but criterion='force'"):
        assert_margin_close(SimpleNamespace(margin=0.1, criterion="geometric"), SMALL, drive)


# --------------------------------------------------------------------------- minimum
def test_onset_minimum_of_the_linear_model_matches_a_dense_grid():
    got = onset_minimum(SMALL, model="linear")
    # brute force: a coarse scan, then 20001 points within a factor 1.25 of its best
    coarse = np.geomspace(5.0, 500.0, 2001)
    w0 = coarse[np.argmin(1.0 / np.abs(linear_response(SMALL, coarse)))]
    grid = np.geomspace(w0 / 1.25, w0 * 1.25, 20_001)  # spacing 2.2e-5 in log w
    g = 1.0 / np.abs(linear_response(SMALL, grid))
    i = int(np.argmin(g))
    # a smooth minimum: the grid's value lies within curvature x spacing² (~1e-8) above it
    assert got.gamma == pytest.approx(g[i], rel=1e-7)
    assert got.gamma <= g[i] * (1 + 1e-12)
    assert got.omega == pytest.approx(grid[i], rel=1e-3)
    assert isinstance(got, OnsetMinimum) and got.model == "linear"
    with pytest.raises(ValueError, match="omega_range must have low <= high"):
        onset_minimum(SMALL, (500.0, 5.0))
    with pytest.raises(ValueError, match="omegas must be finite and > 0"):
        onset_minimum(SMALL, omegas=[100.0, -1.0])


def test_onset_minimum_of_the_continuum_matches_the_theory():
    from analysis.theory import response_minimum

    ref = response_minimum(SMALL)  # its own root finder on dR^-1/dw
    got = onset_minimum(SMALL, model="continuum")
    assert got.gamma == pytest.approx(ref.value, rel=1e-8)
    assert got.omega == pytest.approx(ref.omega, rel=1e-3)


def test_agent_near_minimum_passes_and_fails_in_each_direction():
    m = onset_minimum(SMALL, model="linear")
    assert_agent_near_minimum(1.03 * m.gamma, m)
    assert_agent_near_minimum(0.5, 0.02, gamma_floor=0.5)  # the env cannot go below Gmin
    rec = SimpleNamespace(best_gamma=1.2 * m.gamma, best_omega=140.0, agent="ppo",
                          column=SMALL)
    with pytest.raises(AssertionError, match=_parts(
            "Agent ppo's best Gamma is 20 % above the linear model's minimum", "N=10",
            "best Gamma:", "at w0 = 140 rad/s", "linear model's minimum:",
            "ratio:", "best / minimum = 1.2", "allowed [0.95, 1.05]", "stopped short")):
        assert_agent_near_minimum(rec, m)
    with pytest.raises(AssertionError, match=_parts("20 % below", "another model")):
        assert_agent_near_minimum(0.8 * m.gamma, m, column=SMALL)
    with pytest.raises(AssertionError, match="found no separating drive"):
        assert_agent_near_minimum(math.inf, m)
    with pytest.raises(ValueError, match="minimum must be a finite Gamma > 0"):
        assert_agent_near_minimum(0.3, 0.0)


def test_scripted_agent_reaches_the_linear_envs_minimum():
    from agents.baselines import make_baseline
    from shakenv.env import BeadColumnEnv

    env = BeadColumnEnv(column=SMALL, model="linear", budget=16, timing=False)
    rec = make_baseline("scripted").run(env, seed=0)
    m = onset_minimum(SMALL, env.omega_range, model="linear")
    assert_agent_near_minimum(rec, m, rtol=0.02, below_rtol=1e-6,
                              gamma_floor=env.gamma_range[0])


# --------------------------------------------------------------------------- the plugin
USER_TESTS = textwrap.dedent("""
    import numpy as np
    import pytest
    from shakenv import Column, ColumnDistribution

    def test_columns(paper_column, small_column):
        assert paper_column == Column.paper()
        assert small_column == Column.paper(n_beads=10)

    def test_draw(column_draw, shakenv_seed, request):
        want = ColumnDistribution().sample(np.random.default_rng(shakenv_seed))
        assert column_draw == want
        assert dict(request.node.user_properties)["shakenv_column"].endswith(
            f"(--shakenv-seed {shakenv_seed})")
        print("SEED", shakenv_seed)

    def test_rng_is_fresh_per_test(column_rng, shakenv_seed):
        assert column_rng.random() == np.random.default_rng(shakenv_seed).random()

    @pytest.mark.timedomain
    def test_slow():
        pass
""")


def test_plugin_fixtures_marker_and_header(pytester):
    pytester.makepyfile(test_user=USER_TESTS)
    res = pytester.runpytest("-p", "shakenv.testing.plugin", "--strict-markers", "-s")
    res.assert_outcomes(passed=4)
    res.stdout.fnmatch_lines([f"shakenv: column_draw seed {DEFAULT_SEED} *",
                              f"*SEED {DEFAULT_SEED}*"])
    res = pytester.runpytest("-p", "shakenv.testing.plugin", "-m", "not timedomain",
                             "--shakenv-seed", "7", "-s")
    res.assert_outcomes(passed=3, deselected=1)
    res.stdout.fnmatch_lines(["*SEED 7*"])
    res = pytester.runpytest("-p", "shakenv.testing.plugin", "--markers")
    res.stdout.fnmatch_lines(["@pytest.mark.timedomain: the test runs shakenv's time-domain*"])


def test_plugin_seed_from_ini_random_and_refused(pytester):
    pytester.makepyfile(test_user=USER_TESTS)
    pytester.makeini("[pytest]\nshakenv_seed = 3\n")
    res = pytester.runpytest("-p", "shakenv.testing.plugin", "-s", "-k", "draw")
    res.assert_outcomes(passed=1, deselected=3)
    res.stdout.fnmatch_lines(["*SEED 3*"])
    res = pytester.runpytest("-p", "shakenv.testing.plugin", "--shakenv-seed", "random", "-s",
                             "-k", "draw")
    res.assert_outcomes(passed=1, deselected=3)
    seed = re.search(r"column_draw seed (\d+)", res.stdout.str()).group(1)
    res.stdout.fnmatch_lines([f"*SEED {seed}*"])
    res = pytester.runpytest("-p", "shakenv.testing.plugin", "--shakenv-seed", "-2")
    assert res.ret == pytest.ExitCode.USAGE_ERROR
    res.stderr.fnmatch_lines(["*--shakenv-seed must be an integer >= 0 or 'random'*"])


def test_plugin_names_the_drawn_column_of_a_failed_test(pytester):
    pytester.makepyfile(test_user="""
        def test_fails(column_draw):
            assert column_draw.n_beads < 0
    """)
    res = pytester.runpytest("-p", "shakenv.testing.plugin", "--shakenv-seed", "11")
    res.assert_outcomes(failed=1)
    res.stdout.fnmatch_lines(["*shakenv column_draw*", "column_draw: N=* (--shakenv-seed 11)"])


def test_plugin_fixture_overridden_by_a_conftest(pytester):
    pytester.makeconftest("""
        import pytest
        from shakenv import ColumnDistribution

        @pytest.fixture(scope="session")
        def column_distribution():
            return ColumnDistribution(n_beads=(5, 5))
    """)
    pytester.makepyfile(test_user="""
        def test_draw(column_draw):
            assert column_draw.n_beads == 5
    """)
    pytester.runpytest("-p", "shakenv.testing.plugin").assert_outcomes(passed=1)


def test_resolve_seed():
    assert resolve_seed(None) == DEFAULT_SEED
    assert resolve_seed("12") == 12
    assert 0 <= resolve_seed("random") < 2**32
    with pytest.raises(pytest.UsageError):
        resolve_seed("1.5")


def test_plugin_through_its_pytest11_entry_point(tmp_path):
    # an installed distribution's entry point, as pyproject.toml declares it; loaded on its
    # own (autoload), and again with -p: one plugin, not a "registered twice" error
    import tomllib

    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    (name, target), = eps["pytest11"].items()
    assert (name, target) == ("shakenv.testing.plugin", "shakenv.testing.plugin")
    dist = tmp_path / "site" / "shakenv_entry_point_check-0.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: shakenv-entry-point-check\n"
                                   "Version: 0.0\n")
    (dist / "entry_points.txt").write_text(f"[pytest11]\n{name} = {target}\n")
    (tmp_path / "test_user.py").write_text(USER_TESTS)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")])}
    env.pop("PYTEST_DISABLE_PLUGIN_AUTOLOAD", None)
    env.pop("PYTEST_ADDOPTS", None)
    for extra in ([], ["-p", "shakenv.testing.plugin"]):
        out = subprocess.run([sys.executable, "-m", "pytest", "-q", "--strict-markers", "-p",
                              "no:cacheprovider", *extra, "test_user.py"], cwd=tmp_path,
                             env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "4 passed" in out.stdout
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-p", "no:shakenv.testing.plugin", "test_user.py"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "fixture 'paper_column' not found" in out.stdout

