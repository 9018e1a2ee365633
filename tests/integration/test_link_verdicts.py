"""What a link that does not work says: a signing key mismatch is named as such, not reported as a missing
vehicle, and a vehicle that is not ready says what it lacks (issue 29)."""

from __future__ import annotations

import pytest

from sitl_mock.process import MockProcess
from uavnav.errors import LinkTimeout
from uavnav.link.vehicle import Vehicle

pytestmark = pytest.mark.integration


@pytest.mark.parametrize(("vehicle_key", "our_key", "needle"), [
    ("the vehicle's passphrase", "another passphrase", "signed with another key: a signing key mismatch"),
    (None, "a passphrase", "came unsigned and were refused: the vehicle does not sign"),
])
def test_a_key_mismatch_is_named(vehicle_key: str | None, our_key: str, needle: str) -> None:
    m = MockProcess(flavor="ardupilot", speedup=10, signing_key=vehicle_key).start()
    try:
        with pytest.raises(LinkTimeout, match=needle):
            Vehicle.connect(m.gcs_url, timeout_s=1.0, signing_key=our_key)
    finally:
        m.stop()


def test_a_vehicle_not_ready_says_what_it_lacks() -> None:
    """wait_ready's timeout names what is missing (and the vehicle's last warning), so a vehicle that
    will not arm is not mistaken for a lost link."""
    m = MockProcess(flavor="px4", speedup=1, gps_delay_s=600).start()
    try:
        with Vehicle.connect(m.gcs_url, timeout_s=5) as v, pytest.raises(LinkTimeout) as caught:
            v.wait_ready(1.0)
    finally:
        m.stop()
    assert "no 3D GPS fix" in str(caught.value) and "no home position" in str(caught.value)
