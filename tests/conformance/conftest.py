"""The conformance suite: the same scripted sessions against the mock and the real firmware of a flavour.

``ardupilot_vehicle`` is parametrised over ``mock`` (``sitl_mock --flavor ardupilot``) and ``real``
(ArduCopter SITL, tests/autopilots.py); ``px4_vehicle`` likewise for PX4. A session is written once and
asserts the observable answers (what the vehicle sends, refuses, stores), so a difference between mock
and firmware fails on the mock. Each target is one process per test module, stopped by PID.
"""

from __future__ import annotations

import subprocess
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

import pytest

from sitl_mock.process import MockProcess

T = TypeVar("T")

SPEEDUP = 10.0  # both real firmwares run at 10x in the tier; the mock runs at the same rate
GPS_DELAY_S = {"ardupilot": 20.0, "px4": 5.0}  # simulated s to home, as the real ones (the tier's 10x)


class MockTarget:
    """A mock behind the same interface as tests.autopilots.RealAutopilot (url, call, command, run)."""

    kind = "mock"
    isolated = False

    def __init__(self, flavour: str) -> None:
        self.flavour = flavour
        self.mock = MockProcess(flavor=flavour, speedup=SPEEDUP, gps_delay_s=GPS_DELAY_S[flavour]).start()
        self.url = self.mock.gcs_url
        self.sysid = 1

    def call(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        return fn(*args, **kwargs)

    def command(self, argv: Sequence[str]) -> list[str]:
        return list(argv)

    def run(self, argv: Sequence[str], *, timeout_s: float = 120.0,
            **kw: Any) -> subprocess.CompletedProcess[str]:
        return subprocess.run(list(argv), capture_output=True, text=True, timeout=timeout_s,
                              stdin=subprocess.DEVNULL, **kw)

    def stop(self) -> None:
        self.mock.stop()


def _target(kind: str, flavour: str, request: pytest.FixtureRequest) -> Iterator[Any]:
    if kind == "mock":
        target = MockTarget(flavour)
        try:
            yield target
        finally:
            target.stop()
        return
    ap = request.getfixturevalue(f"real_{flavour}")
    ap.kind = "real"
    yield ap


@pytest.fixture(scope="module", params=["mock", pytest.param("real", marks=pytest.mark.real_sitl)])
def ardupilot_vehicle(request: pytest.FixtureRequest) -> Iterator[Any]:
    """ArduPilot-flavoured target: the mock, then the real ArduCopter (skipped without the binary)."""
    yield from _target(request.param, "ardupilot", request)


@pytest.fixture(scope="module", params=["mock", pytest.param("real", marks=pytest.mark.real_sitl)])
def px4_vehicle(request: pytest.FixtureRequest) -> Iterator[Any]:
    """PX4-flavoured target: the mock, then the real PX4 SIH (skipped without the start script)."""
    yield from _target(request.param, "px4", request)
