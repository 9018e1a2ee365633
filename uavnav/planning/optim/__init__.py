"""Population optimizers behind one interface (see :mod:`uavnav.planning.optim.base`).

``OPTIMIZERS`` maps a name to the optimizer class; ``make_optimizer(name, **params)`` builds one with
parameters checked by name, so a typo is a :class:`~uavnav.errors.PlanningError`, not a silent default.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from uavnav.errors import PlanningError
from uavnav.planning.optim.base import Callback, IterState, Objective, Optimizer, OptimizeResult
from uavnav.planning.optim.bbo import BBO
from uavnav.planning.optim.gso import GSO
from uavnav.planning.optim.iwo import IWO
from uavnav.planning.optim.random_search import RandomSearch

OPTIMIZERS: dict[str, type] = {"gso": GSO, "iwo": IWO, "bbo": BBO}


def make_optimizer(name: str, **params: Any) -> Optimizer:
    """The optimizer registered as ``name``, built with ``params`` (each must be one of its fields)."""
    cls = OPTIMIZERS.get(name)
    if cls is None:
        raise PlanningError(f"unknown optimizer {name!r}, expected one of {', '.join(sorted(OPTIMIZERS))}")
    allowed = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise PlanningError(f"optimizer {name!r} has no parameter(s) {', '.join(unknown)}; "
                            f"expected some of {', '.join(sorted(allowed))}")
    return cls(**params)


__all__ = [
    "BBO", "GSO", "IWO", "OPTIMIZERS", "Callback", "IterState", "Objective", "OptimizeResult", "Optimizer",
    "RandomSearch", "make_optimizer",
]
