"""Mission transfers with uavnav.link against the bundled sitl_mock, both flavours.

One mock per flavour (module fixture) for the clean-link operations; each fault or rejection case
starts its own mock, because its link faults and limits are set at start. Every mock is stopped by PID.
"""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.integration.link_helpers import HOME, fence_and_rally, mission_of, vehicle_on_mock
from uavnav.errors import LinkTimeout, MissionFileError, MissionRejected, VehicleNotReady
from uavnav.link.client import MissionClient
from uavnav.link.connection import MavConnection
from uavnav.mission import compare_missions
from uavnav.mission.items import MissionItem

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

FLAVOURS = ["px4", "ardupilot"]


@pytest.fixture(scope="module", params=FLAVOURS)
def clean(request):
    with vehicle_on_mock(request.param, speedup=10, capacity=1000) as (vehicle, mock):
        yield vehicle, mock


def _same(vehicle, sent, got, mission_type=0) -> None:
    assert compare_missions(sent, got, vehicle.flavour, mission_type=mission_type) == []


@pytest.mark.parametrize("n", [5, 120, 700])
def test_upload_download_set_current_clear(clean, n: int) -> None:
    vehicle, _ = clean
    mission = mission_of(n, vehicle.flavour)
    seen: list[tuple[str, int, int]] = []
    report = vehicle.upload_mission(mission, progress=lambda phase, d, t: seen.append((phase, d, t)))
    assert report.verified and report.counts == {0: n}
    assert ("upload mission", n, n) in seen and ("verify mission", n, n) in seen

    got = vehicle.download_mission()
    _same(vehicle, mission, got)
    if vehicle.flavour == "ardupilot":  # seq 0 is the vehicle's own home, reported apart
        assert got.home is not None and abs(got.home.lat_deg - HOME.lat_deg) < 1e-6

    target = n // 2
    vehicle.set_current(target)
    vehicle.telemetry.wait_for(lambda t: t.current_seq == target, 5, f"MISSION_CURRENT {target}")

    vehicle.clear_mission()
    left = vehicle.download_mission()
    assert len(left.nav_items) == 0


def test_fence_and_rally_round_trip(clean) -> None:
    vehicle, _ = clean
    mission = fence_and_rally(mission_of(8, vehicle.flavour))
    report = vehicle.upload_mission(mission)
    assert report.counts == {0: 8, 1: 5, 2: 2} and report.verified
    got = vehicle.download_mission(mission_types=(0, 1, 2))
    _same(vehicle, mission.fence_items, got.fence_items, mission_type=1)
    _same(vehicle, mission.rally_items, got.rally_items, mission_type=2)
    assert got.fence_polygons() == mission.fence_polygons()
    vehicle.clear_mission(1)
    assert vehicle.download_mission(mission_types=(1,)).fence_items == ()


def test_a_plan_for_the_other_flavour_is_renumbered(clean) -> None:
    vehicle, _ = clean
    other = "px4" if vehicle.flavour == "ardupilot" else "ardupilot"
    mission = mission_of(12, other)
    report = vehicle.upload_mission(mission)
    assert report.flavour == vehicle.flavour
    assert len(vehicle.download_mission().nav_items) == len(mission.nav_items)


@pytest.mark.parametrize("flavor", FLAVOURS)
@pytest.mark.parametrize(("loss", "n", "seed"), [(0.1, 60, 1), (0.3, 40, 2), (0.3, 40, 3)])
def test_lossy_duplicating_reordering_link_still_reads_back_what_was_sent(flavor: str, loss: float, n: int,
                                                                          seed: int) -> None:
    faults = {"both.drop": loss, "both.dup": 0.05, "both.reorder": 0.05, "both.delay": 0.05,
              "both.delay_ms": 40, "seed": seed, "msgs": "MISSION_"}
    with vehicle_on_mock(flavor, speedup=10, capacity=1000, faults=faults) as (vehicle, mock):
        mission = mission_of(n, vehicle.flavour)
        if loss < 0.3:
            mission = fence_and_rally(mission)
        report = vehicle.upload_mission(mission)
        assert report.verified
        _same(vehicle, mission, vehicle.download_mission(mission_types=(0, 1, 2)))
    assert mock.stats is None or mock.stats  # the mock printed its stats on a clean stop


ITEM = dict(frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=mav.MAV_CMD_NAV_WAYPOINT,
            x=473977420, y=85455940, z=20.0)
REJECTIONS = [
    (mav.MAV_MISSION_UNSUPPORTED_FRAME, {"frame": mav.MAV_FRAME_BODY_FRD}),
    (mav.MAV_MISSION_UNSUPPORTED, {"command": mav.MAV_CMD_DO_SET_SERVO}),
    (mav.MAV_MISSION_INVALID_PARAM5_X, {"x": 950000000}),
    (mav.MAV_MISSION_INVALID_PARAM6_Y, {"y": 1900000000}),
    (mav.MAV_MISSION_INVALID_PARAM7, {"z": float("nan")}),
    (mav.MAV_MISSION_INVALID_PARAM1, {"command": mav.MAV_CMD_DO_JUMP, "param1": float("nan")}),
]

PX4_CHECKS = {mav.MAV_MISSION_UNSUPPORTED_FRAME, mav.MAV_MISSION_UNSUPPORTED}


@pytest.mark.parametrize("flavor", FLAVOURS)
def test_each_rejection_code_surfaces_as_mission_rejected_with_that_code(flavor: str) -> None:
    with vehicle_on_mock(flavor, speedup=10, capacity=30) as (vehicle, _):
        client = vehicle.missions
        good = [MissionItem(seq=i, **ITEM) for i in range(4)]
        client.upload_items(good)
        for code, change in REJECTIONS:
            if flavor == "px4" and code not in PX4_CHECKS:
                continue  # PX4's parse_mavlink_mission_item checks no position and no DO_JUMP target
            items = [*good[:2], MissionItem(seq=2, **{**ITEM, **change}), good[3]]
            if code != mav.MAV_MISSION_UNSUPPORTED:  # uavnav's own check refuses it before sending
                with pytest.raises(MissionFileError, match="mission item 2"):
                    client.upload_items(items)
            with pytest.raises(MissionRejected) as info:
                client.upload_items(items, check=False)
            assert info.value.result == code, (code, change)
            assert info.value.seq == 2
            got = client.download_items()  # atomic: the good plan is still there
            assert [it.x for it in got.items[1:]] == [it.x for it in good[1:]]
        with pytest.raises(MissionRejected) as info:
            client.upload_items([MissionItem(seq=i, **ITEM) for i in range(31)])
        assert info.value.result == mav.MAV_MISSION_NO_SPACE
        assert flavor == "px4" or "Only 30 items" in str(info.value)  # PX4 explains NO_SPACE in no text


@pytest.mark.parametrize("flavor", FLAVOURS)
def test_a_second_gcs_during_a_transfer_is_denied(flavor: str) -> None:
    with vehicle_on_mock(flavor, speedup=10) as (vehicle, mock):
        other = MavConnection.open(mock.gcs_url, source_system=254, timeout_s=5)
        try:
            # the other GCS starts an upload and goes quiet, holding the vehicle's transfer slot
            other.send(mav.MAVLink_mission_count_message(1, 1, 10, 0))
            time.sleep(0.2)
            items = [MissionItem(seq=i, **ITEM) for i in range(3)]
            if flavor == "ardupilot":
                with pytest.raises(MissionRejected) as info:
                    vehicle.missions.upload_items(items)
                assert info.value.result == mav.MAV_MISSION_DENIED
            else:
                # PX4 answers ERROR to each MISSION_COUNT while it is busy (mavlink_mission.cpp): the
                # upload goes on asking within its first-answer patience, and takes once the other
                # GCS's transfer has timed out on the vehicle (5 s)
                t0 = time.monotonic()
                vehicle.missions.upload_items(items)
                assert time.monotonic() - t0 >= 4.0
                assert len(vehicle.download_mission().nav_items) == 3
        finally:
            other.close()


def test_ardupilot_cancels_a_stalled_upload_with_operation_cancelled() -> None:
    faults = {"in.drop": 1.0, "msgs": "MISSION_ITEM"}  # none of our items reaches the vehicle
    with vehicle_on_mock("ardupilot", speedup=10, faults=faults, upload_timeout_s=0.4) as (vehicle, _):
        t0 = time.monotonic()
        with pytest.raises(MissionRejected) as info:
            vehicle.missions.upload_items([MissionItem(seq=i, **ITEM) for i in range(3)])
        assert info.value.result == mav.MAV_MISSION_OPERATION_CANCELLED
        assert time.monotonic() - t0 < 20


def test_ardupilot_without_home_is_not_ready_and_wait_ready_waits() -> None:
    with vehicle_on_mock("ardupilot", speedup=1, gps_delay_s=2.0, wait_ready=False) as (vehicle, _):
        items = [MissionItem(seq=i, **ITEM) for i in range(3)]
        with pytest.raises(VehicleNotReady, match="no home position yet"):
            vehicle.missions.upload_items(items)
        result = vehicle.missions.upload_items(items, wait_ready_s=15)
        assert result.count == 3


def test_signed_link_works_and_an_unsigned_gcs_is_ignored() -> None:
    key = "uavnav test key"
    with vehicle_on_mock("px4", speedup=10, signing_key=key) as (vehicle, mock):
        report = vehicle.upload_mission(mission_of(6, "px4"))
        assert report.verified
        unsigned = MavConnection.open(mock.gcs_url, source_system=250, timeout_s=5)
        try:
            from uavnav.link.machine import TransferConfig

            client = MissionClient(unsigned, TransferConfig(timeout_s=0.2, item_timeout_s=0.1, retries=1))
            with pytest.raises(LinkTimeout):
                client.upload_items([MissionItem(seq=0, **ITEM)], attempts=1)
        finally:
            unsigned.close()
        assert len(vehicle.download_mission().items) == 6  # the unsigned write changed nothing


def test_the_vehicles_plan_id_lets_a_re_upload_be_skipped(clean) -> None:
    vehicle, _ = clean
    mission = mission_of(9, vehicle.flavour)
    first = vehicle.upload_mission(mission)
    assert first.opaque_ids[0] != 0  # MISSION_ACK.opaque_id, read from the extension bytes
    assert vehicle.missions.plan_id(0) == (9, first.opaque_ids[0])  # and MISSION_COUNT's
    again = vehicle.upload_mission(mission, skip_unchanged=True)
    assert again.skipped == (0,)
    changed = mission_of(10, vehicle.flavour)
    third = vehicle.upload_mission(changed, skip_unchanged=True)
    assert third.skipped == () and third.opaque_ids[0] != first.opaque_ids[0]
