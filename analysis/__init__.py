"""analysis: the paper's continuum theory, critical-drive searches, figures, benchmarks, sweeps.

Imports ``shakenv``; never imported by it.
"""
