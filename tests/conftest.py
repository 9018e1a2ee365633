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
