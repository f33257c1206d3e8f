"""The inverse problem (``analysis.inverse``): material constants from onsets.

Oracles: synthetic onsets made by the model itself at known constants (recovery, with and
without noise), repeated noisy replicates (coverage of the intervals at their stated level,
tolerance from the binomial spread; the scatter of the estimates against their stderr),
finite differences and the column's scaling law (the implicit-differentiation Jacobian),
and the low-frequency expansion of R^{-1} (an unidentifiable design).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import stats

from analysis.inverse import (
    IdentifiabilityWarning,
    _onset_log_sensitivities,
    check_data,
    fit_material,
    synthetic_onsets,
)
from shakenv import Column
from shakenv.models.periodic.orbit import onset_orbit
from shakenv_cli.commands.fit import read_onsets

PAPER = Column.paper()
#: Eight frequencies through the first resonance (121.5 rad/s) of the paper's column.
OMEGAS = np.array([50.0, 70.0, 90.0, 100.0, 120.0, 140.0, 160.0, 180.0])
#: A start away from the truth (the fits must travel).
START = PAPER.replace(kappa=PAPER.kappa * 1.3, beta=PAPER.beta * 0.7)


def binomial_band(p: float, n: int, k: float = 3.0) -> tuple[float, float]:
    """p +- k binomial standard deviations of a rate over n trials."""
    sd = math.sqrt(p * (1 - p) / n)
    return p - k * sd, p + k * sd


# ------------------------------------------------------------------ the Jacobian
@pytest.mark.parametrize("n_beads, omega", [(60, 120.0), (60, 180.0), (10, 100.0),
                                            (1, 100.0)])
def test_implicit_derivatives_match_central_differences(n_beads, omega):
    col = Column.paper(n_beads)
    on = onset_orbit(col, omega, rtol=1e-6, stability=False)
    dlog, _ = _onset_log_sensitivities(on)
    h = 1e-5
    for r, name in enumerate(("kappa", "beta")):
        vals = []
        for sgn in (1, -1):
            c2 = col.replace(**{name: getattr(col, name) * math.exp(sgn * h)})
            o2 = onset_orbit(c2, omega, rtol=1e-6, harmonics=on.orbit.harmonics,
                             stability=False, guess=on)
            vals.append(math.log(o2.gamma))
        fd = (vals[0] - vals[1]) / (2 * h)
        # central differences at h = 1e-5: truncation ~h² ~ 1e-10, the onsets' own
        # convergence (~1e-12 in ln Gamma) over 2h ~ 1e-7; measured agreement ~1e-8
        assert abs(dlog[r] - fd) <= 1e-6 * max(1.0, abs(fd)), (name, dlog[r], fd)


def test_implicit_derivatives_obey_the_scaling_law():
    # The column's equations depend on kappa, beta and w0 only through w0 kappa^{-1/3} and
    # beta w0 / kappa (strains in units of Xi ~ kappa^{-2/3}), so at fixed harmonics
    # d ln G / d ln kappa = -(1/3) d ln G / d ln w0 - (2/3) d ln G / d ln beta exactly.
    om = 140.0
    on = onset_orbit(PAPER, om, rtol=1e-6, stability=False)
    dlog, _ = _onset_log_sensitivities(on)
    h = 1e-5
    g = [math.log(onset_orbit(PAPER, om * math.exp(s * h), rtol=1e-6,
                              harmonics=on.orbit.harmonics, stability=False,
                              guess=on).gamma) for s in (1, -1)]
    dlog_omega = (g[0] - g[1]) / (2 * h)
    # measured: 9e-11 (the central difference in w0 at h = 1e-5 is good to ~1e-10)
    assert abs(dlog[0] - (-dlog_omega / 3 - 2 * dlog[1] / 3)) < 1e-8


# ------------------------------------------------------------------ recovery
@pytest.fixture(scope="module")
def periodic_data():
    """Onsets of the periodic model at the paper's constants (rtol 1e-5: 1e-3 of the
    1 % noise) and one noisy copy (seed 2)."""
    om = np.array([60.0, 80.0, 100.0, 120.0, 140.0, 160.0, 180.0])
    true, noisy, sigma = synthetic_onsets(PAPER, om, noise=0.01, seed=2, rtol=1e-5)
    return om, true, noisy, sigma


def test_noise_free_onsets_give_back_the_constants(periodic_data):
    om, true, _, _ = periodic_data
    fit = fit_material(START, om, true, sigma=0.01 * true, intervals="linear",
                       stability=False)
    assert fit.converged, fit.message
    assert fit.identifiable
    # the fit's onsets (rtol 5e-4, fixed harmonics) differ from the data's (rtol 1e-5,
    # adaptive) by less than a tenth of sigma (checked by ``converged``): the constants
    # come back to a small fraction of their stderr, and chi2 is ~0
    for name in ("kappa", "beta"):
        err = getattr(fit, name) - getattr(PAPER, name)
        assert abs(err) < 0.05 * fit.stderr(name), (name, err, fit.stderr(name))
    assert fit.chi2 < 0.05
    # the continuum start was far off: the fit travelled
    assert abs(fit.start["beta"] / PAPER.beta - 1) > 0.1


def test_noisy_onsets_recovered_within_their_intervals(periodic_data):
    om, true, noisy, sigma = periodic_data
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdentifiabilityWarning)  # identifiable: no warning
        fit = fit_material(START, om, noisy, sigma=sigma)
    assert fit.converged, fit.message
    assert fit.identifiability == "identifiable"
    for name in ("kappa", "beta"):
        # one replicate: within 3 stderr (a 0.3 % chance to miss; whether the 95 %
        # intervals hold 95 % of the time is the coverage tests' question). 1 % noise on
        # 7 onsets gives stderrs of ~0.6 % (kappa) and ~1 % (beta)
        assert abs(getattr(fit, name) - getattr(PAPER, name)) < 3 * fit.stderr(name)
        assert fit.stderr(name) / getattr(fit, name) < 0.015
        lo, hi = fit.intervals[name]
        assert lo < getattr(fit, name) < hi
        # the profile and the linearised intervals agree here (a near-quadratic problem)
        llo, lhi = fit.linear_intervals[name]
        assert abs(lo / llo - 1) < 0.01 and abs(hi / lhi - 1) < 0.01
    # chi2 of the truth's model with 5 dof: inside its 99.8 % range
    assert stats.chi2.ppf(0.001, fit.dof) < fit.chi2 < stats.chi2.ppf(0.999, fit.dof)
    assert fit.model_gammas.shape == om.shape and np.all(np.abs(fit.residuals) < 4)
    assert fit.n_model_evaluations > 0 and fit.n_jacobian_evaluations > 0
    assert fit.wall_time >= fit.fit_time > 0


def test_finite_difference_jacobian_reaches_the_same_estimate(periodic_data):
    om, _, noisy, sigma = periodic_data
    a = fit_material(START, om, noisy, sigma=sigma, intervals="linear", stability=False)
    b = fit_material(START, om, noisy, sigma=sigma, intervals="linear", stability=False,
                     jacobian="fd")
    assert a.converged and b.converged
    assert b.jacobian.startswith("fd") and a.jacobian == "implicit"
    for name in ("kappa", "beta"):
        # both stop within GN_STOP = 3e-3 stderr of the minimum
        assert abs(getattr(a, name) - getattr(b, name)) < 0.01 * a.stderr(name)
        assert abs(a.stderr(name) / b.stderr(name) - 1) < 1e-4


def test_theory_fit_to_nonlinear_onsets_is_biased_and_rejected(periodic_data):
    # the README's comparison in small: the continuum theory fitted to the periodic
    # model's onsets misses the constants by many stderr and fails the chi2 test
    om, _, noisy, sigma = periodic_data
    fit = fit_material(START, om, noisy, sigma=sigma, model="continuum")
    assert fit.converged
    assert abs(fit.beta / PAPER.beta - 1) > 0.1
    assert abs(fit.beta - PAPER.beta) > 10 * fit.beta_stderr
    assert fit.p_value < 1e-10


# ------------------------------------------------------------------ coverage
def _coverage(model, om, noise, replicates, seed, start=START, estimated=False,
              boundary_ok=False):
    """Coverage rates of the profile and linearised 95 % intervals over noisy replicates
    of the model's own onsets. ``boundary_ok``: a fit whose beta runs to its search bound
    (the data prefer beta -> 0) may say converged=False, with that reason and an open
    profile interval; its intervals count like the others."""
    true, _, _ = synthetic_onsets(PAPER, om, model=model, noise=0.0)
    rng = np.random.default_rng(seed)
    hits = {"profile": np.zeros(2), "linear": np.zeros(2)}
    est, se, chi2 = [], [], []
    for _ in range(replicates):
        data = true * (1 + noise * rng.standard_normal(om.size))
        fit = fit_material(start, om, data, sigma=None if estimated else noise * true,
                           model=model, warn=False)
        if boundary_ok and not fit.converged:
            assert "beta at the search bound" in fit.message, fit.message
            assert fit.intervals["beta"][0] == 0.0 and not fit.identifiable
        else:
            assert fit.converged, fit.message
        for j, name in enumerate(("kappa", "beta")):
            lo, hi = fit.intervals[name]
            hits["profile"][j] += lo <= getattr(PAPER, name) <= hi
            lo, hi = fit.linear_intervals[name]
            hits["linear"][j] += lo <= getattr(PAPER, name) <= hi
        est.append(np.log([fit.kappa, fit.beta]))
        se.append(np.sqrt(np.diag(fit.log_covariance)))
        chi2.append(fit.chi2)
    return ({k: v / replicates for k, v in hits.items()}, np.array(est), np.array(se),
            np.array(chi2))


def test_intervals_cover_the_truth_at_their_level_continuum():
    n = 300
    rates, est, se, chi2 = _coverage("continuum", OMEGAS, 0.02, n, seed=0)
    lo, hi = binomial_band(0.95, n)  # [0.912, 0.988]
    for method in ("profile", "linear"):
        assert np.all((lo <= rates[method]) & (rates[method] <= hi)), (method, rates)
    # the linearised stderr is the scatter of the estimates: the sample sd of n values
    # has a relative spread of 1/sqrt(2 n) = 3.5 %; 3.5 spreads
    ratio = est.std(axis=0) / se.mean(axis=0)
    assert np.all(np.abs(ratio - 1) < 3.5 / math.sqrt(2 * n)), ratio
    # chi2 with 6 dof: mean 6, sd of the mean sqrt(12 / n)
    assert abs(chi2.mean() - 6) < 3 * math.sqrt(12 / n)


def test_intervals_cover_the_truth_with_sigma_estimated_linear_model():
    n = 200
    rates, _, _, chi2 = _coverage("linear", OMEGAS, 0.02, n, seed=1, estimated=True)
    lo, hi = binomial_band(0.95, n)
    assert np.all((lo <= rates["profile"]) & (rates["profile"] <= hi)), rates
    assert np.allclose(chi2, 6.0)  # sigma estimated: chi2 = dof by construction


def test_profile_intervals_keep_their_level_where_the_likelihood_is_not_quadratic():
    # Below the resonance beta is weakly determined and its likelihood is skewed (the
    # linearised interval undercovers here: 0.91 in this run); the profile keeps 0.95.
    om = np.array([40.0, 55.0, 70.0, 85.0, 100.0])
    n = 200
    rates, _, _, _ = _coverage("continuum", om, 0.03, n, seed=0, boundary_ok=True)
    lo, hi = binomial_band(0.95, n)
    assert np.all((lo <= rates["profile"]) & (rates["profile"] <= hi)), rates


def test_bootstrap_intervals_agree_with_the_profile_on_a_quadratic_problem():
    _, data, sigma = synthetic_onsets(PAPER, OMEGAS, model="continuum", noise=0.02, seed=4)
    boot = fit_material(START, OMEGAS, data, sigma=sigma, model="continuum",
                        intervals="bootstrap", n_bootstrap=400, seed=0)
    prof = fit_material(START, OMEGAS, data, sigma=sigma, model="continuum")
    assert boot.interval_method.startswith("parametric bootstrap (400 refits of 400")
    for name in ("kappa", "beta"):
        est = math.log(getattr(prof, name))
        for b, p in zip(boot.intervals[name], prof.intervals[name], strict=True):
            # a 2.5 % quantile of 400 refits scatters by ~0.13 stderr, 7 % of the
            # half-width 1.96 stderr; 25 % is > 3 such spreads
            assert abs(math.log(b) - math.log(p)) < 0.25 * abs(math.log(p) - est), name


# ------------------------------------------------------------------ identifiability
def test_data_far_below_the_first_resonance_are_flagged():
    om = np.linspace(10.0, 40.0, 8)  # w_1 = 121.5 rad/s
    _, data, sigma = synthetic_onsets(PAPER, om, model="continuum", noise=0.01, seed=3)
    with pytest.warns(IdentifiabilityWarning, match="beta"):
        fit = fit_material(PAPER, om, data, sigma=sigma, model="continuum")
    assert not fit.identifiable
    assert fit.identifiability.startswith("not identifiable")
    assert "below 0.5 w_1" in fit.identifiability and "order w^4" in fit.identifiability
    assert fit.intervals["beta"][0] == 0.0  # the profile does not bound beta from below
    # kappa is still determined (the w² term)
    assert fit.kappa_stderr / fit.kappa < 0.3


def test_same_material_through_the_resonance_is_not_flagged():
    _, data, sigma = synthetic_onsets(PAPER, OMEGAS, model="continuum", noise=0.01, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdentifiabilityWarning)
        fit = fit_material(PAPER, OMEGAS, data, sigma=sigma, model="continuum")
    assert fit.identifiable and fit.identifiability == "identifiable"
    assert fit.condition_number < 10


def test_one_parameter_fit_keeps_the_other_fixed():
    true, _, _ = synthetic_onsets(PAPER, OMEGAS, model="linear", noise=0.0)
    fit = fit_material(PAPER.replace(kappa=4e4), OMEGAS, true, sigma=0.01 * true,
                       model="linear", fit=("kappa",))
    assert fit.fitted == ("kappa",) and fit.beta == PAPER.beta
    assert math.isnan(fit.beta_stderr) and "beta" not in fit.intervals
    assert abs(fit.kappa / PAPER.kappa - 1) < 1e-6  # exact data, exact model


# ------------------------------------------------------------------ bad input
GOOD_G = np.array([0.76, 0.74, 0.51, 0.40, 0.31, 0.44, 0.64, 0.86])


@pytest.mark.parametrize("omegas, gammas, sigma, text", [
    (OMEGAS, np.where(np.arange(8) == 2, np.nan, GOOD_G), None, "row 3 .*gamma_c must be finite"),
    (OMEGAS, np.where(np.arange(8) == 4, -0.3, GOOD_G), None, "row 5 .*gamma_c must be > 0"),
    (np.where(np.arange(8) == 0, -50.0, OMEGAS), GOOD_G, None, "row 1: omega must be > 0"),
    (np.where(np.arange(8) == 1, np.inf, OMEGAS), GOOD_G, None, "row 2: omega must be finite"),
    (OMEGAS[[0, 2, 1, 3, 4, 5, 6, 7]], GOOD_G, None, "row 3 .*sorted"),
    (np.where(np.arange(8) == 3, 90.0, OMEGAS), GOOD_G, None, "row 4 .*duplicate.*row 3"),
    (OMEGAS[:1], GOOD_G[:1], 0.01, "1 data point.*2 parameter"),
    (OMEGAS[:2], GOOD_G[:2], None, "need at least 3"),
    (OMEGAS, np.where(np.arange(8) == 7, 25.0, GOOD_G), None, "row 8 .*above the models' range"),
    (OMEGAS, GOOD_G, np.where(np.arange(8) == 5, 0.0, 0.01), "row 6 .*sigma must be"),
    (OMEGAS, GOOD_G[:7], None, "same length"),
    (OMEGAS, GOOD_G, np.full(3, 0.01), "sigma must be a number or have one value per row"),
])
def test_bad_data_names_the_row(omegas, gammas, sigma, text):
    with pytest.raises(ValueError, match=text):
        fit_material(PAPER, omegas, gammas, sigma=sigma, model="continuum")


@pytest.mark.parametrize("kwargs, text", [
    ({"model": "timedomain"}, "model must be one of"),
    ({"fit": ("kappa", "length")}, "fit must name"),
    ({"fit": ()}, "fit must name"),
    ({"intervals": "jackknife"}, "intervals must be one of"),
    ({"level": 1.0}, "level must lie in"),
    ({"rtol": 0.5}, "rtol must be"),
    ({"jacobian": "exact"}, "jacobian must be one of"),
    ({"criterion": "geometric"}, "periodic model answers the force criterion only"),
    ({"criterion": "visual"}, "criterion must be one of"),
])
def test_bad_options_name_the_parameter(kwargs, text):
    with pytest.raises(ValueError, match=text):
        fit_material(PAPER, OMEGAS, GOOD_G, sigma=0.01, **kwargs)


def test_frequency_below_the_periodic_range_is_refused():
    om = np.array([0.5, 50.0, 100.0])
    with pytest.raises(ValueError, match="row 1 .*below the periodic model's range"):
        fit_material(PAPER, om, np.array([0.99, 0.76, 0.4]), sigma=0.01)


def test_check_data_uses_the_given_row_labels():
    with pytest.raises(ValueError, match="data.csv row 2 \\(line 4\\)"):
        check_data([10.0, 5.0], [0.9, 0.9], 0.01, n_params=1,
                   labels=["data.csv row 1 (line 2)", "data.csv row 2 (line 4)"])


# ------------------------------------------------------------------ command line
def _csv(tmp_path, text):
    path = tmp_path / "data.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("omega,gamma_c\n50,0.76\n70,abc\n90,0.51\n", "row 2 \\(line 3\\): gamma_c = 'abc'"),
    ("omega,gamma\n50,0.76\n", "unknown column 'gamma'"),
    ("omega,sigma\n50,0.76\n", "no 'gamma_c' column"),
    ("omega,gamma_c\n50,0.76,0.01\n", "row 1 \\(line 2\\): 3 field"),
    ("omega,gamma_c\n", "no data rows"),
    ("# only a comment\n", "no header row"),
])
def test_read_onsets_refuses_bad_files(tmp_path, text, message):
    with pytest.raises(ValueError, match=message):
        read_onsets(_csv(tmp_path, text))


def test_read_onsets_skips_comments_and_blank_lines(tmp_path):
    path = _csv(tmp_path, "# onsets\nOmega, Gamma_c, Sigma\n\n50, 0.76, 0.01\n# x\n70,0.74,0.01\n")
    om, ga, sg, labels = read_onsets(path)
    assert om.tolist() == [50.0, 70.0] and sg.tolist() == [0.01, 0.01]
    assert labels[1] == "data.csv row 2 (line 6)"


@pytest.mark.parametrize("text, message", [
    ("omega,gamma_c\n50,0.76\n70,nan\n90,0.51\n100,0.4\n", "row 2 \\(line 3\\)"),
    ("omega,gamma_c\n50,0.76\n40,0.74\n90,0.51\n100,0.4\n", "row 2 \\(line 3\\).*sorted"),
    ("omega,gamma_c\n50,0.76\n", "need at least 3"),
])
def test_fit_command_reports_bad_data_in_one_line(tmp_path, capsys, text, message):
    import re

    from shakenv_cli.main import main

    rc = main(["fit", str(_csv(tmp_path, text)), "--n-beads", "60", "--length", "0.6",
               "--model", "continuum"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("shakenv fit: error: ")
    assert re.search(message, err[0]) and "Traceback" not in err[0]


def test_fit_command_requires_the_column(tmp_path, capsys):
    from shakenv_cli.main import main

    rc = main(["fit", str(_csv(tmp_path, "omega,gamma_c\n50,0.76\n")), "--model",
               "continuum"])
    assert rc == 2 and "--n-beads and --length are required" in capsys.readouterr().err


def test_fit_command_prints_estimates_and_writes_the_figure(tmp_path, capsys):
    from shakenv_cli.main import main

    true, noisy, sigma = synthetic_onsets(PAPER, OMEGAS, model="continuum", noise=0.01,
                                          seed=5)
    rows = "".join(f"{w:g},{g:.6f},{s:.6f}\n" for w, g, s in zip(OMEGAS, noisy, sigma,
                                                               strict=True))
    path = _csv(tmp_path, "omega,gamma_c,sigma\n" + rows)
    rc = main(["fit", str(path), "--n-beads", "60", "--length", "0.6", "--model",
               "continuum", "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert rc == 0
    assert "| kappa |" in out and "| beta |" in out and "identifiability: identifiable" in out
    for name in ("fit.png", "fit.pdf", "fit.json"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    import json

    result = json.loads((tmp_path / "out" / "fit.json").read_text())
    assert abs(result["kappa"] / PAPER.kappa - 1) < 0.05 and result["converged"]


def test_fit_command_on_the_demo_file_rejects_the_theory(capsys):
    # tests/data/onsets_demo.csv: the periodic model's onsets at the paper's constants
    # with 1 % noise (the README's data); the continuum theory cannot explain them
    import pathlib

    from shakenv_cli.main import main

    path = pathlib.Path(__file__).parent / "data" / "onsets_demo.csv"
    om, ga, sg, _ = read_onsets(path)
    assert om.size == 8 and sg is not None
    rc = main(["fit", str(path), "--n-beads", "60", "--length", "0.6", "--model",
               "continuum"])
    out = capsys.readouterr().out
    assert rc == 0
    p_value = float(out.split("p = ")[1].split()[0])
    assert p_value < 1e-50


# ------------------------------------------------------------------ slow
@pytest.mark.slow
def test_intervals_cover_the_truth_at_their_level_periodic():
    # the nonlinear model's fits over repeated noisy replicates of its own onsets
    n = 40
    true, _, _ = synthetic_onsets(PAPER, OMEGAS, noise=0.0, rtol=1e-5)
    rng = np.random.default_rng(11)
    hits = np.zeros(2)
    est, se = [], []
    for _ in range(n):
        data = true * (1 + 0.02 * rng.standard_normal(OMEGAS.size))
        fit = fit_material(START, OMEGAS, data, sigma=0.02 * true, stability=False,
                           warn=False)
        assert fit.converged, fit.message
        for j, name in enumerate(("kappa", "beta")):
            lo, hi = fit.intervals[name]
            hits[j] += lo <= getattr(PAPER, name) <= hi
        est.append(np.log([fit.kappa, fit.beta]))
        se.append(np.sqrt(np.diag(fit.log_covariance)))
    lo, hi = binomial_band(0.95, n)  # [0.847, 1]
    ratio = np.array(est).std(axis=0) / np.array(se).mean(axis=0)
    print(f"periodic coverage over {n} replicates: {hits / n}, sd / stderr {ratio}")
    assert np.all((lo <= hits / n) & (hits / n <= hi)), hits / n
    assert np.all(np.abs(ratio - 1) < 3.5 / math.sqrt(2 * n)), ratio


@pytest.mark.slow
def test_fit_benchmark_runs():
    from analysis.inverse import bench_fit

    text = bench_fit(quick=True)
    assert "| implicit | linear |" in text and "True" in text


@pytest.mark.slow
def test_fit_command_with_the_periodic_model_on_the_demo_file(tmp_path, capsys):
    import json
    import pathlib

    from shakenv_cli.main import main

    path = pathlib.Path(__file__).parent / "data" / "onsets_demo.csv"
    rc = main(["fit", str(path), "--n-beads", "60", "--length", "0.6", "--out",
               str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0 and "identifiability: identifiable" in out
    result = json.loads((tmp_path / "fit.json").read_text())
    assert abs(result["kappa"] / 2.8e4 - 1) < 3 * result["kappa_stderr"] / 2.8e4
    assert abs(result["beta"] / 127.0 - 1) < 3 * result["beta_stderr"] / 127.0
    assert (tmp_path / "fit.png").stat().st_size > 0
