"""The models of the shaken column, in one table.

=============  =========================================  ======================  ========
name           class                                      criteria                cost
=============  =========================================  ======================  ========
"continuum"    ``ContinuumModel`` (the paper's theory)     force (both, bounded)   ~µs
"linear"       ``LinearModel`` (discrete, linearised)      force (both, bounded)   ~10 µs
"periodic"     ``PeriodicModel`` (steady periodic orbit)   force                   ~ms
"timedomain"   ``TimeDomainModel`` (``simulate``)          force, geometric        ~0.1 s
"auto"         ``AutoModel`` (cheapest whose bound meets   both                    varies
               the tolerance)
"curve"        ``CurveModel`` (the periodic onsets,        force                   ~10 µs
               cached per column, interpolated)                                   warm
=============  =========================================  ======================  ========

``get_model(spec, **options)`` takes a name from ``MODELS`` (or an alias:
"nonlinear" = "timedomain", the older name), a ``Model`` subclass, or an instance, and
returns an instance; the contract is ``shakenv.models.base``.
"""

from __future__ import annotations

from typing import Any

from shakenv.models.auto import AutoModel
from shakenv.models.base import CRITERIA, Answer, Model, Threshold, check_criterion
from shakenv.models.continuum import ContinuumModel
from shakenv.models.curve import CurveModel
from shakenv.models.linear import LinearModel
from shakenv.models.periodic import PeriodicModel
from shakenv.models.timedomain import TimeDomainModel

__all__ = ["ALIASES", "Answer", "AutoModel", "CRITERIA", "ContinuumModel", "CurveModel",
           "LinearModel",
           "MODELS", "Model", "PeriodicModel", "Threshold", "TimeDomainModel",
           "check_criterion", "get_model", "model_names"]

MODELS: dict[str, type[Model]] = {
    "continuum": ContinuumModel,
    "linear": LinearModel,
    "periodic": PeriodicModel,
    "timedomain": TimeDomainModel,
    "auto": AutoModel,
    "curve": CurveModel,
}
#: Older names that keep working.
ALIASES = {"nonlinear": "timedomain"}


def model_names(aliases: bool = True) -> tuple[str, ...]:
    """The accepted model names (with the aliases unless ``aliases`` is False)."""
    return tuple(MODELS) + (tuple(ALIASES) if aliases else ())


def get_model(spec: str | type[Model] | Model, **options: Any) -> Model:
    """A model instance from a name, a ``Model`` subclass or an instance.

    Raises ValueError naming the allowed names for an unknown name, and for options given
    with an instance (configure the instance instead).
    """
    if isinstance(spec, Model):
        if options:
            raise ValueError("options cannot be passed with a model instance; construct "
                             f"it with them instead (got {sorted(options)})")
        return spec
    if isinstance(spec, type) and issubclass(spec, Model):
        return spec(**options)
    if isinstance(spec, str):
        name = ALIASES.get(spec, spec)
        if name in MODELS:
            return MODELS[name](**options)
    raise ValueError(f"model must be one of {', '.join(map(repr, model_names()))}, a "
                     f"shakenv.models.Model subclass or instance; got {spec!r}")
