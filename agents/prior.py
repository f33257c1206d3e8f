"""Priors: what a learned agent may be told about a column before its first trial.

A prior maps a column and the env's drive box to a few numbers appended to the env's
observation (``agents.sb3.prior.PriorObservation`` in training, ``SB3Agent`` when it
plays). The env itself never computes them: the theory lives in ``analysis``, above the
env's layer, and a prior is the agent's input, not the physics.

``PRIORS`` (the names ``shakenv train --prior`` accepts):

* ``"theory"``: the continuum theory's global minimum of R^{-1}(w)
  (``analysis.theory.response_minimum``), the threshold and the frequency where the
  paper's theory puts the lowest fluidizing drive, as two actions in [-1, 1] (normalised
  log Gamma*, normalised log w*, the env's action map; clipped into the box). The
  scripted agent starts at the same point. It is the linear theory of a continuous
  column: the simulated minimum of a column of beads lies near it, not on it (on the
  20 test columns 1.02-1.48 x higher in Gamma, ~1.15 x typically, at 0.8-1.0 x the
  frequency: the contacts soften as the top force nears zero), so the agent still has
  to search.

**Residual actions** (``residual=s``, optional): the policy's action b in [-1, 1]² is then
read as an offset from the prior, a = clip(prior + s b, -1, 1) in the env's action
coordinates (a residual policy: exploration starts around the theory's point, and the
policy's output resolution is s times finer there). It needs a prior with one entry per
action (as "theory" has). With s = 0.25 the policy reaches a factor e^(±0.25 ln(Gmax/Gmin)/2)
~ 2.5 in Gamma and ~ 1.5 in w0 either side of the prior on the default box.

A column whose minimum the theory cannot resolve (``ValueError``: beta so large that
1 - min R^{-1} is at the rounding level) gets the textbook point, Gamma* = 1 at the first
resonance.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from agents.baselines import DriveSpace
from shakenv.column import Column

__all__ = ["PRIORS", "PRIOR_NAMES", "check_prior", "check_residual", "prior_features",
           "residual_action", "theory_prior"]


def theory_prior(column: Column, space: DriveSpace) -> np.ndarray:
    """(a0*, a1*): the theory's minimum drive as an action (float32, shape (2,))."""
    from analysis.theory import resonances, response_minimum

    try:
        best = response_minimum(column)
        gamma, omega = best.value, best.omega
    except ValueError:  # unresolvable minimum: the textbook point at the first resonance
        gamma, omega = 1.0, float(resonances(column, 1)[0])
    gamma = max(gamma, space.gamma_range[0])  # beta = 0: min R^{-1} = 0
    return space.action(gamma, omega).astype(np.float32)


#: name -> (function(column, space) -> float32 array, names of its entries)
PRIORS: dict[str, tuple[Callable[[Column, DriveSpace], np.ndarray], tuple[str, ...]]] = {
    "theory": (theory_prior, ("prior: theory's minimum, normalised log Gamma*",
                              "prior: theory's minimum, normalised log w*")),
}
PRIOR_NAMES = tuple(PRIORS)


def check_prior(name: str | None) -> str | None:
    """The prior's name, checked (None: no prior)."""
    if name is not None and name not in PRIORS:
        raise ValueError(f"prior must be None or one of {list(PRIORS)}, got {name!r}")
    return name


def prior_features(name: str, column: Column, space: DriveSpace) -> np.ndarray:
    """The entries prior ``name`` appends to the observation of ``column``'s episode."""
    fn, names = PRIORS[check_prior(name)]
    out = np.asarray(fn(column, space), dtype=np.float32)
    if out.shape != (len(names),):  # pragma: no cover - a wrong table entry
        raise AssertionError(f"prior {name!r} gave shape {out.shape}, not ({len(names)},)")
    return out


def check_residual(prior: str | None, residual: float | None) -> float | None:
    """The residual scale, checked: None, or 0 < s <= 2 with a prior of one entry per
    action."""
    if residual is None:
        return None
    s = float(residual)
    if not (0.0 < s <= 2.0):
        raise ValueError(f"residual must be in (0, 2] (action units), got {residual!r}")
    if prior is None or len(PRIORS[check_prior(prior)][1]) != 2:
        raise ValueError(f"residual actions need a prior with one entry per action "
                         f"(e.g. 'theory'), got prior={prior!r}")
    return s


def residual_action(features: np.ndarray, action: np.ndarray, residual: float) -> np.ndarray:
    """The env's action of a residual policy's action: clip(prior + s b, -1, 1)."""
    b = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return np.clip(np.asarray(features, dtype=np.float64) + residual * b, -1.0, 1.0)
