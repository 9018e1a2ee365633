"""The contract suite runs over every factory in ``OPTIMIZER_FACTORIES``.

Each entry builds a fresh object that implements :class:`uavnav.planning.optim.base.Optimizer`. Every
registered optimizer is in by default; other optimizer-shaped components (e.g. the hierarchical
wrapper) join the same contract by adding a factory here, e.g.
``OPTIMIZER_FACTORIES["hgso"] = lambda: Hierarchical(GSO(), ...)``.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from uavnav.planning.optim import OPTIMIZERS, Optimizer

OPTIMIZER_FACTORIES: dict[str, Callable[[], Optimizer]] = {
    name: (lambda cls=cls: cls()) for name, cls in OPTIMIZERS.items()
}


# The hierarchical wrapper (hGSO, hIWO, hBBO) must honour the same contract around each optimizer.
def _hierarchical(cls: type) -> Callable[[], Optimizer]:
    from uavnav.planning.hierarchical import Hierarchical

    return lambda: Hierarchical(cls())


for _name, _cls in list(OPTIMIZERS.items()):
    OPTIMIZER_FACTORIES["h" + _name] = _hierarchical(_cls)


@pytest.fixture(params=sorted(OPTIMIZER_FACTORIES), scope="session")
def make_opt(request: pytest.FixtureRequest) -> Callable[[], Optimizer]:
    """A factory for the optimizer under test (a fresh instance per call; stateless, so one per session)."""
    return OPTIMIZER_FACTORIES[request.param]

