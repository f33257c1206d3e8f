"""Your own test suite against shakenv's oracles: a model, an integrator and an agent.

Run it with shakenv's pytest plugin (loaded by itself once shakenv is installed; from a
source checkout, name it with ``-p``):

    pytest -p shakenv.testing.plugin examples/test_my_model.py
    pytest -p shakenv.testing.plugin examples/test_my_model.py -m "not timedomain"
    pytest -p shakenv.testing.plugin examples/test_my_model.py --shakenv-seed 7

The plugin gives the fixtures ``paper_column``, ``small_column`` (10 beads: milliseconds per
run) and ``column_draw`` (a column drawn from the default ``ColumnDistribution`` with the
run's seed), and the marker ``timedomain`` for tests that need the (slow) time-domain model.
The assertions of ``shakenv.testing`` compare with the theory and the models and, on a
failure, say in physical terms which model, column and drive, both values, their ratio and
the tolerance. Every tolerance below carries its reason: copy that habit.

The first half of this file is the code under test, stand-ins for yours:

* ``my_onset``: the onset of a model of the column written from scratch (here the discrete
  linear model with a dense solve),
* ``my_integrator``: a time integrator of the bead chain (here scipy's ``solve_ivp``),
* an agent: anything with ``run(env, seed=...)`` returning a record with ``best_gamma``
  (here the theory-guided baseline of ``agents.baselines``).

To see what a failure says, break the code under test (drop the damping from ``my_onset``,
or halve ``samples`` to 8 in ``my_integrator``) and run the file again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shakenv import Column, Drive, linear_response
from shakenv.models.linear import eigenfrequencies
from shakenv.testing import (
    assert_agent_near_minimum,
    assert_margin_close,
    assert_onset_close,
    assert_response_matches_linear,
    onset_minimum,
)


# ============================================================ the code under test (yours)
def my_onset(column: Column, omega: float) -> float:
    """Gamma_c of the linearised column: the drive whose top-bead acceleration amplitude
    reaches g, i.e. 1 / |W_N|, from a dense solve of (K(w) - w² I) W = rhs."""
    n = column.n_beads
    k = column.linear_stiffnesses + 1j * omega * column.linear_dampings  # contacts 0..N-1
    m = np.zeros((n, n), dtype=complex)
    for j in range(n):  # bead j + 1: -w² W = K_j (W_j - W_{j+1}) - K_{j+1} (W_{j+1} - W_{j+2})
        m[j, j] = k[j] + (k[j + 1] if j + 1 < n else 0.0) - omega**2
        if j > 0:
            m[j, j - 1] = -k[j]
        if j + 1 < n:
            m[j, j + 1] = -k[j + 1]
    rhs = np.zeros(n, dtype=complex)
    rhs[0] = k[0]  # the table, W_0 = 1
    return float(1.0 / abs(np.linalg.solve(m, rhs)[-1]))


@dataclass(frozen=True)
class MyRun:
    """What my integrator reports (the field names shakenv.testing reads)."""

    response: complex  # A_N / A0 of the fundamental over the judged periods
    margin_force: float  # min of the unclamped top contact force / g
    margin_geometric: float  # min of the top overlap / its static value


def my_integrator(column: Column, drive: Drive, periods: int = 10, judge: int = 4,
                  samples: int = 512) -> MyRun:
    """The nonlinear bead chain (physics.md section 1) by scipy's Radau, in perturbation
    coordinates about the static column, started on the linear steady state; the last
    ``judge`` of ``periods`` periods are sampled ``samples`` times per period."""
    n, g = column.n_beads, column.gravity
    c, d = column.hertz_constant, column.damping_constant
    xi_static = column.static_compressions
    a0, w0 = drive.amplitude, drive.omega

    def contacts(t, y):
        w = np.concatenate(([a0 * np.cos(w0 * t)], y[:n]))
        v = np.concatenate(([-a0 * w0 * np.sin(w0 * t)], y[n:]))
        xi = xi_static + w[:-1] - w[1:]
        root = np.sqrt(np.maximum(xi, 0.0))  # an open contact has no force
        return c * root**3 + d * root * (v[:-1] - v[1:]), xi  # unclamped force, overlap

    def rhs(t, y):
        f = np.maximum(contacts(t, y)[0], 0.0)  # contacts push, never pull
        return np.concatenate((y[n:], f - np.append(f[1:], 0.0) - g))

    big_w = linear_response(column, w0, full=True)[1:]
    y0 = np.concatenate((np.real(a0 * big_w), np.real(1j * w0 * a0 * big_w)))
    period = 2 * np.pi / w0
    t_end = periods * period
    t_eval = t_end - judge * period + np.arange(judge * samples + 1) * (period / samples)
    sol = solve_ivp(rhs, (0.0, t_end), y0, method="Radau", t_eval=t_eval, rtol=1e-8,
                    atol=1e-12)
    assert sol.success, sol.message
    t, y = sol.t[:-1], sol.y[:, :-1]  # whole periods
    top = np.array([contacts(ti, yi)[0][-1] for ti, yi in zip(t, y.T, strict=True)])
    overlap = xi_static[-1] + y[n - 2] - y[n - 1] if n > 1 else xi_static[-1] + (
        a0 * np.cos(w0 * t) - y[0])
    response = 2.0 * np.mean(y[n - 1] * np.exp(-1j * w0 * t)) / a0
    return MyRun(response=complex(response), margin_force=float(top.min() / g),
                 margin_geometric=float(overlap.min() / xi_static[-1]))


# ============================================================ the tests
def test_my_onset_is_the_linear_model(small_column, paper_column):
    # the same equations solved another way: agreement to rounding (the dense solve's
    # conditioning costs a few digits near a resonance; 1e-9 leaves room)
    for column in (small_column, paper_column):
        for omega in (20.0, 100.0, 121.5, 300.0):
            assert_onset_close(my_onset(column, omega), column, omega, model="linear",
                               rtol=1e-9)


def test_my_onset_near_the_continuum_theory(paper_column):
    # the discrete model tends to the paper's continuum R^-1 like 1/N: at N = 60 they differ
    # by 0.05 % at 20 rad/s, 1.8 % at 100 rad/s and 0.26 % at the first resonance (physics.md
    # section 4); the tolerances leave a factor 2-10
    for omega, rtol in ((20.0, 0.005), (100.0, 0.03), (121.5, 0.01)):
        assert_onset_close(my_onset(paper_column, omega), paper_column, omega,
                           model="continuum", rtol=rtol)


def test_my_onset_on_a_drawn_column(column_draw):
    # a column drawn with the run's seed (--shakenv-seed): below its first resonance
    omega = 0.8 * float(eigenfrequencies(column_draw, "extremes")[0])
    assert_onset_close(my_onset(column_draw, omega), column_draw, omega, model="linear",
                       rtol=1e-9)


def test_my_integrator_at_small_amplitude_is_linear(small_column):
    # at Gamma = 1e-3 the contacts swing by 0.2 % of their static overlap; the Hertz
    # nonlinearity moves the fundamental only at second order in that strain (the periodic
    # orbit puts it at 5e-7 here), and Radau at rtol 1e-8 adds less: rtol 1e-5
    drive = Drive.from_froude(1e-3, 100.0)
    assert_response_matches_linear(my_integrator(small_column, drive), small_column, drive,
                                   rtol=1e-5)


def test_my_integrator_margin_against_the_periodic_orbit(small_column):
    # below onset (Gamma_c = 0.364 at 100 rad/s) the column settles on the periodic orbit,
    # whose margin is exact to 1e-6 g; sampling the minimum at 512 points per period errs by
    # up to swing x (pi / 512)² / 2 ~ 2e-5 g: atol 1e-4 g
    for gamma in (0.1, 0.3):
        drive = Drive.from_froude(gamma, 100.0)
        assert_margin_close(my_integrator(small_column, drive), small_column, drive,
                            model="periodic", criterion="force", atol=1e-4)


@pytest.mark.timedomain
def test_my_integrator_geometric_margin_against_the_simulator(small_column):
    # the top overlap's margin is not a property of the periodic model's (unclamped) orbit:
    # the time-domain model is the reference (milliseconds on 10 beads, seconds to minutes
    # on long columns: hence the marker); its time step errs by ~1e-4 Xi_top here
    # (measured: 9e-5), hence atol 1e-3 Xi_top
    drive = Drive.from_froude(0.3, 100.0)
    assert_margin_close(my_integrator(small_column, drive), small_column, drive,
                        model="timedomain", criterion="geometric", atol=1e-3)


def test_agent_reaches_the_minimum(small_column):
    from agents.baselines import ScriptedAgent  # your agent here (an SB3Agent(path), ...)
    from shakenv.env import BeadColumnEnv

    env = BeadColumnEnv(column=small_column, model="linear", budget=16, timing=False)
    record = ScriptedAgent().run(env, seed=0)
    # the env's model is the linear one, so is the minimum; 2 %: what 16 trials of a
    # search that starts at the theory's minimum should reach
    minimum = onset_minimum(small_column, env.omega_range, model="linear")
    assert_agent_near_minimum(record, minimum, rtol=0.02, gamma_floor=env.gamma_range[0])
