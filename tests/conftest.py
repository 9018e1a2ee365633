"""Shared fixtures. ``sitl_mock`` starts mock vehicles (subprocesses on 127.0.0.1, free ports) and stops
every one it started, by PID, when the test ends."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from sitl_mock.process import MockProcess


@pytest.fixture
def sitl_mock() -> Iterator[Callable[..., MockProcess]]:
    """Factory: ``mock = sitl_mock(flavor="px4", speedup=50, ...)`` -> a started MockProcess.

    Accepts the keyword arguments of :class:`sitl_mock.process.MockProcess` (flavor, endpoint, speedup,
    home, faults, capacity, gps_delay_s, record, signing_key, upload_timeout_s, upload_retry_s, sysid,
    extra_args). ``mock.gcs_url`` is the pymavlink URL to connect to, ``mock.mavsdk_url`` MAVSDK's.
    """
    started: list[MockProcess] = []

    def start(**kwargs: Any) -> MockProcess:
        mock = MockProcess(**kwargs)
        started.append(mock)
        return mock.start()

    yield start
    for mock in started:
        mock.stop()


# ---------------------------------------------------------------------------- real autopilots
def _firmware(kind: str) -> tuple[Any, str]:
    from tests import autopilots

    if kind == "ardupilot":
        return autopilots.ardupilot_binary(), autopilots.ARDUPILOT_ENV
    return autopilots.px4_start_script(), autopilots.PX4_ENV


def _needs(item: pytest.Item) -> set[str]:
    """Which real firmwares a test uses: the real_* fixtures, or the "real" side of a conformance target."""
    names = set(getattr(item, "fixturenames", ()))
    params = getattr(getattr(item, "callspec", None), "params", {})
    return {kind for kind in ("ardupilot", "px4")
            if f"real_{kind}" in names or params.get(f"{kind}_vehicle") == "real"
            or params.get("real_firmware") == kind}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every test on a real firmware is marked ``real_sitl``; without the firmware it is skipped, with
    the reason and the variable that enables it."""
    from tests import autopilots

    for item in items:
        for kind in sorted(_needs(item)):
            item.add_marker(pytest.mark.real_sitl)
            path, env = _firmware(kind)
            if path is None:
                item.add_marker(pytest.mark.skip(reason=autopilots.skip_reason(env)))


def _real(kind: str) -> Iterator[Any]:
    from tests import autopilots

    path, env = _firmware(kind)
    if path is None:  # reached only through getfixturevalue in a test _needs did not see: skip too
        raise pytest.skip.Exception(autopilots.skip_reason(env), _use_item_location=True)
    if not path.exists():
        pytest.fail(f"{env}={path}: no such file")
    ap = autopilots.ardupilot(path) if kind == "ardupilot" else autopilots.px4(path)
    with autopilots.started(ap):
        yield ap


@pytest.fixture(scope="module")
def real_ardupilot() -> Iterator[Any]:
    """The real ArduCopter SITL (``UAVNAV_ARDUPILOT_SITL``), one per test module, in its own netns.

    Skipped with the reason when the variable is unset; a firmware that is named but fails to start
    fails the test. Talk to it through ``ap.call(...)`` / ``ap.run([...])`` (tests/autopilots.py).
    """
    yield from _real("ardupilot")


@pytest.fixture(scope="module")
def real_px4() -> Iterator[Any]:
    """The real PX4 SITL with SIH (``UAVNAV_PX4_SITL``), one per test module; as ``real_ardupilot``."""
    yield from _real("px4")
