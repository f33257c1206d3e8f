"""pytest plugin of shakenv: column fixtures and a marker for tests of the time-domain model.

Fixtures
--------
==========================  ==================================================================
``paper_column``            ``Column.paper()``: N = 60, L = 0.6 m, kappa = 2.8e4 m²/s²,
                            beta = 127 m²/s (session scope)
``small_column``            ``Column.paper(n_beads=10)``: the paper's material, 10 beads; a
                            simulation takes milliseconds, an orbit onset ~10 ms (session)
``column_distribution``     the ``ColumnDistribution`` that ``column_draw`` samples (default
                            ``ColumnDistribution()``; override it in your conftest.py)
``shakenv_seed``            the seed of the draws: ``--shakenv-seed N`` (or ``random``), else
                            the ini value ``shakenv_seed``, else ``DEFAULT_SEED`` (0)
``column_rng``              ``numpy.random.default_rng(shakenv_seed)``, fresh for each test
``column_draw``             one column drawn from ``column_distribution`` with ``column_rng``:
                            the same column in every test of a run, reproducible from the seed
                            (recorded in the test's ``user_properties``, and shown with the
                            seed in the report of a test that fails)
==========================  ==================================================================

Marker
------
``@pytest.mark.timedomain``: the test runs the time-domain model (``shakenv.simulate`` or a
critical search over it): seconds where the rest take milliseconds. Deselect with
``-m "not timedomain"``. The marker is registered (so ``--strict-markers`` accepts it).

Loading: on by default, and why
-------------------------------
pytest loads every ``pytest11`` entry point of the environment unless told otherwise, so a
registered plugin is on by default; "opt-in" would mean not registering it. It is
registered (entry point ``shakenv.testing.plugin``), because

* the people it is for are projects that test against shakenv, whose suites import it
  anyway: for them loading the plugin costs nothing extra (it defines hooks and fixtures;
  the fixtures build their columns only when a test asks for one);
* it takes nothing away: its fixture names are specific and a fixture of the same name in
  a project's conftest.py overrides it; its option is ``--shakenv-*``;
* the marker must exist whenever a test file uses it: a plugin that had to be named with
  ``-p`` would make ``--strict-markers`` runs that forget the flag fail on collection;
* it is how pytest users meet library plugins (hypothesis, pytest-benchmark).

The price, measured on 2 cores: loading it imports the ``shakenv`` package (numpy, scipy,
numba, Gymnasium, and the env's registration with Gymnasium), 0.7-1 s added to the start of
every pytest run in an environment where shakenv is installed, whether or not the suite
uses it. Where that matters (a shared environment), opt out with ``pytest -p
no:shakenv.testing.plugin`` (or ``PYTEST_DISABLE_PLUGIN_AUTOLOAD=1``, which turns off every
entry-point plugin). Opting in explicitly, ``pytest -p shakenv.testing.plugin``, works from
a source checkout without the entry point (not installed, or autoloading disabled) and is
harmless where the entry point already loaded it: the entry point's name is the module's,
so pytest sees one plugin, not two (under another name pytest would refuse the second
registration: "Plugin already registered under a different name").
"""

from __future__ import annotations

import secrets

import pytest

__all__ = ["DEFAULT_SEED", "MARKER", "resolve_seed"]

#: The seed of ``column_draw`` when neither ``--shakenv-seed`` nor the ini value is given.
DEFAULT_SEED = 0
#: The marker's name and its description (``pytest --markers``).
MARKER = ("timedomain", "the test runs shakenv's time-domain model (shakenv.simulate, "
          "critical searches over it): seconds, not milliseconds; deselect with "
          "-m 'not timedomain'")
_SEED_KEY = pytest.StashKey[int]()
_DRAW_KEY = pytest.StashKey[str]()


def resolve_seed(value: str | int | None) -> int:
    """The seed from an option value: an integer >= 0, "random" (a fresh one, reported in
    the header so the run can be repeated) or None (``DEFAULT_SEED``)."""
    if value is None or value == "":
        return DEFAULT_SEED
    if isinstance(value, str) and value.strip().lower() == "random":
        return secrets.randbelow(2**32)
    try:
        seed = int(str(value).strip())
    except ValueError:
        raise pytest.UsageError(f"--shakenv-seed must be an integer >= 0 or 'random', got "
                                f"{value!r}") from None
    if seed < 0:
        raise pytest.UsageError(f"--shakenv-seed must be an integer >= 0 or 'random', got "
                                f"{seed}")
    return seed


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("shakenv", "shakenv column fixtures")
    group.addoption("--shakenv-seed", dest="shakenv_seed", default=None, metavar="SEED",
                    help="seed of the column_draw / column_rng fixtures: an integer >= 0 or "
                         f"'random' (default: the ini value shakenv_seed, else {DEFAULT_SEED})")
    parser.addini("shakenv_seed", f"seed of column_draw (default {DEFAULT_SEED})",
                  default=None)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", f"{MARKER[0]}: {MARKER[1]}")
    value = config.getoption("shakenv_seed", None)
    if value is None:
        value = config.getini("shakenv_seed")
    config.stash[_SEED_KEY] = resolve_seed(value)


def pytest_report_header(config: pytest.Config) -> str:
    return (f"shakenv: column_draw seed {config.stash[_SEED_KEY]} (repeat with "
            f"--shakenv-seed {config.stash[_SEED_KEY]})")


@pytest.fixture(scope="session")
def paper_column():
    """The paper's column, ``shakenv.Column.paper()`` (N = 60, r = 5 mm)."""
    from shakenv import Column

    return Column.paper()


@pytest.fixture(scope="session")
def small_column():
    """A fast column: the paper's material with 10 beads (r = 3 cm)."""
    from shakenv import Column

    return Column.paper(n_beads=10)


@pytest.fixture(scope="session")
def column_distribution():
    """The distribution ``column_draw`` samples: ``shakenv.ColumnDistribution()`` (N 20-100,
    L 0.3-1.2 m, kappa 1e4-1e5 m²/s², beta 10-1000 m²/s, each log-uniform)."""
    from shakenv import ColumnDistribution

    return ColumnDistribution()


@pytest.fixture(scope="session")
def shakenv_seed(pytestconfig: pytest.Config) -> int:
    """The run's seed of the column draws (see the module docstring)."""
    return pytestconfig.stash[_SEED_KEY]


@pytest.fixture
def column_rng(shakenv_seed: int):
    """A fresh ``numpy.random.Generator`` seeded with ``shakenv_seed`` for each test."""
    import numpy as np

    return np.random.default_rng(shakenv_seed)


@pytest.fixture
def column_draw(column_distribution, column_rng, shakenv_seed: int, request):
    """One column drawn from ``column_distribution`` (the first draw of ``column_rng``)."""
    col = column_distribution.sample(column_rng)
    text = f"{col.describe()} (--shakenv-seed {shakenv_seed})"
    request.node.user_properties.append(("shakenv_column", text))
    request.node.stash[_DRAW_KEY] = text
    return col


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call):
    """A failed test that drew a column says which, and how to draw it again."""
    outcome = yield
    report = outcome.get_result()
    text = item.stash.get(_DRAW_KEY, None)
    if text is not None and report.failed:
        report.sections.append(("shakenv column_draw", f"column_draw: {text}"))
