"""Figures are written, the report tables and the CLI subcommands work."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from analysis import theory
from shakenv.column import Column
from shakenv_cli.main import main
from tooling import figures, report


def _check_written(paths, names):
    assert [p.name for p in paths] == [f"{n}.{e}" for n in names for e in ("png", "pdf")]
    for p in paths:
        data = p.read_bytes()
        assert len(data) > 10_000, p  # a real plot, not an empty canvas
        assert data.startswith(b"\x89PNG" if p.suffix == ".png" else b"%PDF"), p


def test_write_theory_figures(tmp_path):
    # the figures drawn from the theory alone (seconds); fig1 and the response figure
    # solve dense critical curves and orbit branches (minutes): the slow test below
    names = ["fig2", "fig3", "fig4"]
    _check_written(figures.write_figures(tmp_path / "figs", names, progress=False), names)


@pytest.mark.slow
def test_write_all_figures(tmp_path):
    _check_written(figures.write_figures(tmp_path / "figs", progress=False),
                   list(figures.FIGURES))


def test_figure_registry_and_bad_names(tmp_path):
    assert set(figures.FIGURES) >= {"fig2", "fig3", "fig4"}
    # the registry contract (tooling/figures.py): name "x" is drawn by make_x, and each name
    # is exported; a registry entry pointing at the wrong function fails here
    for name, make in figures.FIGURES.items():
        assert make is getattr(figures, f"make_{name}"), name
        assert f"make_{name}" in figures.__all__, name
    with pytest.raises(ValueError, match="fig9"):
        figures.write_figures(tmp_path, ["fig2", "fig9"], progress=False)
    with pytest.raises(ValueError, match="no figure"):
        figures.write_figures(tmp_path, [], progress=False)


def test_fig3_axes_are_labelled_with_units():
    fig = figures.make_fig3()
    ax = fig.axes[0]
    assert "rad/s" in ax.get_ylabel() and "m$^2$/s" in ax.get_xlabel()
    assert ax.get_legend() is not None
    assert len(ax.child_axes) == 1  # the close-up of the steps


def test_theory_table_numbers():
    col = Column.paper()
    text = report.theory_table(col)
    rows = {line.split("|")[1].strip(): line.split("|")[2].strip()
            for line in text.splitlines() if line.startswith("| ") and "---" not in line}
    assert float(rows["elastic resonance w_1"]) == pytest.approx(
        theory.resonances(col, 1)[0], abs=1e-4)
    assert float(rows["omega_max (R^{-1} = 1)"]) == pytest.approx(theory.omega_max(col),
                                                                  abs=1e-4)
    assert float(rows["response minimum: R^{-1}"]) == pytest.approx(
        theory.response_minimum(col).value, rel=1e-5)
    assert "inf" in report.theory_table(col.replace(beta=0.0))


def test_theory_grid_table_csv_and_markdown():
    col = Column.paper()
    w = np.array([0.0, 50.0, 150.0])
    rows = list(csv.DictReader(io.StringIO(report.theory_grid_table(col, w, csv=True))))
    assert [float(r["omega_rad_s"]) for r in rows] == list(w)
    # repr() round-trips a float exactly
    assert [float(r["R_inv"]) for r in rows] == list(theory.inverse_response(col, w))
    md = report.theory_grid_table(col, w)
    assert md.count("\n") == 1 + len(w) and md.startswith("| omega (rad/s)")
    with pytest.raises(ValueError, match="omega"):
        report.theory_grid_table(col, [-1.0])


def test_cli_theory_csv(capsys):
    rc = main(["theory", "--beta", "127", "--omega-min", "10", "--omega-max", "300",
               "--points", "7", "--csv"])
    assert rc == 0
    out, err = capsys.readouterr()
    rows = list(csv.DictReader(io.StringIO(out)))
    assert len(rows) == 7
    assert set(rows[0]) == {"omega_rad_s", "R_inv", "R_inv_elastic", "R_inv_taylor2",
                            "R_inv_taylor4"}
    w = [float(r["omega_rad_s"]) for r in rows]
    np.testing.assert_allclose(w, np.linspace(10, 300, 7), rtol=1e-15)
    r = np.array([float(x["R_inv"]) for x in rows])
    np.testing.assert_allclose(r, theory.inverse_response(Column.paper(), np.array(w)),
                               rtol=1e-15)
    assert "omega_max" in err  # the summary goes to stderr in CSV mode


def test_cli_theory_markdown(capsys):
    assert main(["theory", "--points", "3", "--beta", "0"]) == 0
    out = capsys.readouterr().out
    assert "elastic resonance w_1 | 121.5297" in out and "inf" in out


@pytest.mark.parametrize("argv,needle", [
    (["theory", "--omega-min", "-1"], "omega-min"),
    (["theory", "--omega-max", "nan"], "omega-max"),
    (["theory", "--points", "1"], "points"),
    (["theory", "--beta", "-5"], "beta"),
    (["theory", "--n-beads", "0"], "n_beads"),
    (["figures", "--out", "unused", "--only", "nope"], "nope"),
])
def test_cli_bad_input_is_one_clean_line(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and needle in err and err.startswith(f"shakenv {argv[0]}: error:")


def test_cli_figures_only(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--only", "fig2", "--no-progress"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / "fig2.png"), str(tmp_path / "fig2.pdf")]
    assert all((tmp_path / n).stat().st_size > 0 for n in ("fig2.png", "fig2.pdf"))
