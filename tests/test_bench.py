"""Smoke tests of the benchmark code (quick modes): the reports are produced and every
error they print is a finite number. Timings are never asserted."""

from __future__ import annotations

import math
import re

from tooling.bench import bench_critical, bench_sim
from tooling.workprecision import write_report


def _table_rows(report: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")]
            for line in report.splitlines() if line.startswith("|") and "---" not in line]


def test_work_precision_quick_report(tmp_path):
    report = write_report(tmp_path, quick=True, progress=False)
    for name in ("work_precision_response.png", "work_precision_gamma_c.png", "scaling.png",
                 "work_precision.md"):
        assert (tmp_path / name).stat().st_size > 1000, name
    rows = [r for r in _table_rows(report) if len(r) == 5 and r[0] != "method"]
    assert len(rows) >= 10
    errors = [float(r[2]) for r in rows]
    assert all(math.isfinite(e) and e >= 0 for e in errors)
    # the cheap models are in both questions, and the simulator beats them on Gamma_c
    gamma_rows = {r[0]: float(r[2]) for r in rows if r[0] in ("shakenv auto", "linear model")}
    assert gamma_rows["shakenv auto"] < gamma_rows["linear model"]
    fits = re.findall(r"p = (-?\d+\.\d+)", report)
    assert fits and all(math.isfinite(float(p)) for p in fits)


def test_bench_sim_and_critical_quick():
    sim = bench_sim(quick=True, progress=False)
    rows = [r for r in _table_rows(sim) if len(r) == 6 and r[0] != "method"]
    assert {r[0] for r in rows} >= {"shakenv auto", "shakenv imex", "scipy Radau"}
    reached = {r[0]: float(r[2]) for r in rows if r[2]}  # "none reached" rows leave it empty
    # the simulator's own methods reach 1e-3 on this mild scene (the README's full table:
    # 2e-5 auto, 6e-5 imex, 1e-7 verlet at their first settings), so a regression to
    # "none reached the target" fails here
    assert {"shakenv auto", "shakenv imex", "shakenv verlet"} <= set(reached), rows
    assert all(err <= 1e-3 for err in reached.values()), reached
    crit = bench_critical(quick=True, progress=False)
    rows = [r for r in _table_rows(crit) if len(r) == 7 and r[0] != "search"]
    assert len(rows) == 5
    assert all(math.isfinite(float(r[3])) for r in rows)


def test_bench_periodic_quick(tmp_path):
    from tooling.bench_periodic import bench_periodic

    report = bench_periodic(quick=True, out_dir=tmp_path)
    assert (tmp_path / "work_precision_gamma_c_force.png").stat().st_size > 1000
    speed = [r for r in _table_rows(report) if len(r) == 6 and r[0] != "model"]
    # the periodic rows meet their own rtol against the rtol-1e-10 reference (the
    # truncation estimate is checked in tests/test_periodic.py; here: the table reports it)
    periodic = [r for r in speed if r[0].startswith("periodic")]
    assert len(periodic) == 4
    assert all(float(r[3]) <= float(r[1]) for r in periodic), periodic
    # the time-domain search at rtol 1e-5 agrees with the periodic reference to its own
    # accuracy (bracket 1e-5 plus its O(dt²) error, ~6e-6 at the auto step: table 4)
    td = next(r for r in speed if r[0].startswith("time-domain"))
    assert float(td[3]) <= 3e-5
    # the quick curve: 40 frequencies over 40-400 rad/s, every onset converged
    assert re.search(r"40 frequencies .* 40/40 converged", report), report


def test_step_check_grid_quick_holds_its_claim():
    # python -m tooling.step_check --quick: the N = 10 rows. Oracle: the periodic onset at
    # rtol 1e-7 in each row. Checked, no search that says converged is off by more than
    # rtol; unchecked, two are (beta = 30 at 50 and 120 rad/s), which is why the check
    # exists (if the integrator's error shrinks, the second assertion may go)
    from tooling.step_check import grid_table

    rows = grid_table(quick=True)[2:]
    assert len(rows) == 9
    flag = "off by more than rtol"
    checked = [r.split("|")[10:15] for r in rows]
    unchecked = [r.split("|")[5:10] for r in rows]
    assert not any(flag in "|".join(c) for c in checked)
    assert sum(flag in "|".join(c) for c in unchecked) == 2


def test_crosscheck_tool_agrees_on_two_of_its_scenes():
    # python -m tooling.crosscheck: two cheap scenes of seed 2 (N = 39, beta = 20 m²/s,
    # 164.7 rad/s; N = 8, beta = 637 m²/s, 68.4 rad/s). Oracle: the two models are
    # independent methods on the same equations, so where both claim convergence they
    # agree within rtol and within the sum of their bounds.
    from tooling.crosscheck import check_scene, draw_scenes, summary

    scenes = {i: (col, w) for i, col, w in draw_scenes(2, 5)}
    assert scenes[1][0].n_beads == 39 and scenes[4][0].n_beads == 8
    recs = [{"i": i, **check_scene(*scenes[i], 1e-4)} for i in (1, 4)]
    for r in recs:
        assert r["both"], r
        assert not r["outside"] and not r["beyond_rtol"], r
    table = summary(recs, 1e-4)
    assert table[2].startswith("| 2 | 2 | 0 | 0 | 0 | 0 | 0 |")


def test_crosscheck_env_verdicts_agree_with_the_time_domain_on_one_column():
    # python -m tooling.crosscheck --env on one column, four drives: where an env model and
    # a time-domain run at the drive both claim convergence, their separated verdicts
    # agree (the time domain is the reference physics).
    from tooling.crosscheck import ENV_MODELS, env_check

    rows = env_check(5, 1, 4)
    body = [r.split("|") for r in rows[2:2 + len(ENV_MODELS)]]
    for cells in body:
        assert cells[1].strip() in ENV_MODELS
        assert int(cells[2]) == 4 and int(cells[4]) == 0, rows
    assert sum(int(c[3]) for c in body) > 0  # the check compared something


def test_onset_survey_draws_the_env_columns_and_counts_its_onsets():
    # python -m tooling.onset_survey: its draws are ColumnDistribution's from the seed
    # (the columns first, then the frequencies), and on the paper's column at one
    # frequency (88.95 rad/s, seed 7) both onsets converge, the rtol-1e-3 one within rtol
    # plus both bounds of the rtol-1e-5 one (the oracle: the same search refined), and
    # the table counts them so
    import numpy as np

    from shakenv import Column
    from shakenv.env.distribution import ColumnDistribution
    from tooling.onset_survey import draw, report, survey

    rng = np.random.default_rng(3)
    expected = [ColumnDistribution().sample(rng) for _ in range(2)]
    freqs = [np.exp(rng.uniform(np.log(5.0), np.log(500.0), 4)) for _ in range(3)]
    got = draw(3, 2, 4)
    assert [c for _, c, _ in got] == [Column.paper()] + expected
    for (_, _, ws), ref in zip(got, freqs, strict=True):
        assert np.allclose(ws, ref, rtol=1e-15, atol=0)
    recs = survey(7, 0, 1, 3e10)
    assert [r["rtol"] for r in recs] == [1e-3, 1e-5]
    assert abs(recs[0]["omega"] - 88.953) < 1e-3
    coarse, fine = recs
    assert coarse["converged"] and fine["converged"], recs
    assert abs(coarse["gamma"] / fine["gamma"] - 1) <= (1e-3 + coarse["error_bound"]
                                                        + fine["error_bound"])
    assert report(recs)[2].startswith("| 2 | 2 | 0 | 0 | 0 |"), report(recs)


def test_estimate_audit_counts_claims_against_its_references():
    # python -m tooling.estimate_audit on a strongly damped column of seed 41 (N = 34,
    # beta = 894 m²/s) at three frequencies: every converged onset, continued or alone,
    # lies within its own error estimate of the rtol-1e-8 reference (the audit's claim),
    # and the summary counts them so.
    import numpy as np

    from shakenv import Column
    from tooling.estimate_audit import audit_column, summary

    col = Column(n_beads=34, length=0.544, kappa=39281.0, beta=894.0)
    recs = audit_column((0, col, np.array([150.0, 160.0, 170.0]), 1e-4))
    assert len(recs) == 3
    for r in recs:
        for kind in ("continued", "independent"):
            x = r[kind]
            assert x["conv"], r
            assert abs(x["g"] / r["ref"]["g"] - 1) <= x["eb"] + r["ref"]["eb"], r
    table = summary(recs, 1e-4)
    assert table[0].startswith("3 of 3 frequencies have a usable reference")
    assert table[4].startswith("| continued | 3/3 | 0 | 0 |"), table
    assert table[5].startswith("| independent | 3/3 | 0 | 0 |"), table


def test_estimate_audit_margins_hold_their_estimate_on_a_damped_column():
    # --margins: 12 drives below onset on the same strongly damped column; each orbit's
    # margin at rtol 1e-4 lies within its truncation estimate of the orbit at rtol 1e-9
    from shakenv import Column
    from tooling.estimate_audit import MARGIN_DRIVES, audit_margins, margin_summary

    col = Column(n_beads=34, length=0.544, kappa=39281.0, beta=894.0)
    recs = audit_margins((5, col, (0.3, 0.98), 1e-4))
    assert len(recs) == MARGIN_DRIVES
    for r in recs:
        assert r["conv"] and abs(r["m"] - r["m_ref"]) <= r["est"] + r["est_ref"], r
    line = margin_summary(recs, 1e-4)[0]
    assert line.startswith(f"{MARGIN_DRIVES} drives, {MARGIN_DRIVES} converged"), line
    assert "0 beyond rtol, 0 beyond their own estimate" in line, line


def test_estimate_audit_curve_band_holds_on_a_damped_column():
    # --curve-band: the curve model's interpolated onsets at 4 random w0 on the strongly
    # damped column lie within their band of the onset at rtol 1e-6 (the band is what
    # decides whether the interpolant answers a drive), and the summary counts them so
    from shakenv import Column
    from tooling.estimate_audit import audit_band, band_summary

    col = Column(n_beads=34, length=0.544, kappa=39281.0, beta=894.0)
    recs = audit_band((3, col, 4))
    assert len(recs) == 4
    for r in recs:
        assert abs(r["q"] - r["ref"]) <= r["band"] + r["ref_eb"], r
    line = band_summary(recs)[0]
    assert line.startswith("4 interpolated onsets: 0 beyond their band"), line
