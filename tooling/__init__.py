"""Tooling: benchmarks that print tables, the figures, and the report tables.

Not a library: these modules measure and draw what ``shakenv`` and ``analysis`` compute
(``shakenv bench ...``, ``shakenv figures``, ``shakenv demo``). They import ``shakenv`` and
``analysis``, never ``agents`` or the command line.
"""
