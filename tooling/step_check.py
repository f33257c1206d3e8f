"""The time-domain search's step check, measured (README "The critical drive").

Usage: ``python -m tooling.step_check [--quick]`` (about 1 minute; --quick: the grid only
at N = 10). Prints two markdown tables:

1. the grid N in {2, 10, 60} x beta in {30, 127, 1000} m²/s x w0 in {50, 120, 300} rad/s
   at rtol 1e-4, force criterion: the time-domain search with and without the check
   against the periodic model's onset at rtol 1e-7 (the oracle: an independent method on
   the same equations; where it does not converge the row says so and is not judged);
2. the check's cost on the paper's column (rtol 1e-3, best of 3 wall times).
"""

from __future__ import annotations

import argparse
import itertools
import time

from analysis.critical import critical_froude
from analysis.machine import machine_line
from shakenv import Column
from shakenv.models.periodic.orbit import onset_orbit

RTOL_GRID = 1e-4


def _row(col: Column, omega: float, ref, check: bool) -> str:
    r = critical_froude(col, omega, criterion="force", model="timedomain", rtol=RTOL_GRID,
                        check_discretisation=check)
    err = r.gamma / ref.gamma - 1 if ref.converged else float("nan")
    claim = "yes" if r.converged else "no"
    wrong = r.converged and ref.converged and abs(err) > RTOL_GRID
    return (f"{r.gamma:.7f} | {err:+.1e} | {r.error_bound:.1e} | {claim}"
            + (" (**off by more than rtol**)" if wrong else "") + f" | {r.n_simulations}")


def grid_table(quick: bool = False) -> list[str]:
    lines = ["| N | beta (m^2/s) | w0 (rad/s) | periodic Gamma_c (rtol 1e-7) | "
             "unchecked: Gamma_c | error | bound | converged | runs | "
             "checked: Gamma_c | error | bound | converged | runs |",
             "|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---|---:|"]
    ns = (10,) if quick else (2, 10, 60)
    for n, beta, omega in itertools.product(ns, (30.0, 127.0, 1000.0), (50.0, 120.0, 300.0)):
        col = Column(n_beads=n, beta=beta)
        ref = onset_orbit(col, omega, rtol=1e-7)
        shown = f"{ref.gamma:.7f}" if ref.converged else "not converged"
        lines.append(f"| {n} | {beta:g} | {omega:g} | {shown} | "
                     f"{_row(col, omega, ref, False)} | {_row(col, omega, ref, True)} |")
    return lines


def cost_table() -> list[str]:
    col = Column.paper()
    lines = ["| criterion | w0 (rad/s) | Gamma_c unchecked | checked | runs | wall (ms) | "
             "ratio | discretisation_error |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for crit in ("geometric", "force"):
        for omega in (50.0, 120.0, 180.0):
            critical_froude(col, omega, rtol=1e-2, criterion=crit, model="timedomain")
            out = {}
            for check in (False, True):
                best = float("inf")
                for _ in range(3):
                    t0 = time.perf_counter()
                    r = critical_froude(col, omega, rtol=1e-3, criterion=crit,
                                        model="timedomain", check_discretisation=check)
                    best = min(best, time.perf_counter() - t0)
                out[check] = (r, best)
            (a, ta), (b, tb) = out[False], out[True]
            lines.append(f"| {crit} | {omega:g} | {a.gamma:.6f} | {b.gamma:.6f} | "
                         f"{a.n_simulations} / {b.n_simulations} | {ta * 1e3:.0f} / "
                         f"{tb * 1e3:.0f} | {tb / ta:.2f} | {b.discretisation_error:.1e} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the grid at N = 10 only, no cost "
                    "table")
    args = ap.parse_args(argv)
    print(f"Machine: {machine_line()}\n")
    print(f"(1) Time-domain search, force criterion, rtol {RTOL_GRID:g}, with and without "
          "the step check, against the periodic onset:\n")
    print("\n".join(grid_table(args.quick)))
    if not args.quick:
        print("\n(2) The check's cost, paper's column, rtol 1e-3, best of 3:\n")
        print("\n".join(cost_table()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
