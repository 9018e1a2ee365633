"""The mission-transfer state machines against an in-process fake vehicle on a simulated lossy link."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.unit.link.fakes import GCS_COMP, GCS_SYS, VEH_SYS, LinkFaults, Sim, waypoints
from uavnav.errors import (
    CommandRejected,
    LinkTimeout,
    MissionRejected,
    MissionVerifyError,
    VehicleNotReady,
)
from uavnav.link.clear_current import ClearMachine, SetCurrentMachine
from uavnav.link.client import MissionClient
from uavnav.link.download import DownloadMachine
from uavnav.link.machine import RttEstimator
from uavnav.link.plan import PlanTransfer
from uavnav.link.upload import UploadMachine
from uavnav.link.wire import mission_type_from_name, px4_plan_id
from uavnav.mission import Mission
from uavnav.mission.items import MissionItem, to_message


def upload(sim: Sim, items: list[MissionItem], mission_type: int = 0, progress=None, **config):
    return sim.run(UploadMachine(sim.gcs_send, items, mission_type=mission_type, progress=progress,
                                 **sim.kw(**config)))


def download(sim: Sim, mission_type: int = 0, **config):
    return sim.run(DownloadMachine(sim.gcs_send, mission_type=mission_type, **sim.kw(**config)))


# ------------------------------------------------------------------------------------------ upload
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("n", [1, 5, 120])
def test_upload_leaves_exactly_the_items_on_the_vehicle(flavour: str, n: int) -> None:
    sim = Sim()
    sim.vehicle.flavour = flavour
    sim.vehicle.legacy_requests = flavour == "ardupilot"
    items = waypoints(n)
    result = upload(sim, items)
    assert sim.vehicle.stored[0] == items
    assert result.count == n
    assert result.legacy_requests == (n if flavour == "ardupilot" else 0)
    assert sim.gcs_tx.sent["MISSION_ITEM_INT"] == n  # answered with _INT even to legacy requests
    assert "MISSION_ITEM" not in sim.gcs_tx.sent


def test_upload_reports_the_vehicles_opaque_id_from_the_ack_extension() -> None:
    sim = Sim()
    result = upload(sim, waypoints(3))
    assert result.opaque_id == sim.vehicle.opaque[0] != 0


def test_upload_of_fence_and_rally_uses_their_mission_type() -> None:
    sim = Sim()
    fence, rally = waypoints(4, mission_type=1), waypoints(2, mission_type=2)
    upload(sim, fence, mission_type=1)
    upload(sim, rally, mission_type=2)
    assert sim.vehicle.stored[1] == fence
    assert sim.vehicle.stored[2] == rally
    assert sim.vehicle.stored[0] == []


def test_upload_resends_count_after_timeout() -> None:
    sim = Sim()
    sim.drop_up = {("MISSION_COUNT", 1)}
    items = waypoints(5)
    upload(sim, items, adaptive=False)
    assert sim.gcs_tx.sent["MISSION_COUNT"] == 2
    assert sim.vehicle.stored[0] == items
    assert 1.5 <= sim.now < 1.6  # the spec's 1500 ms, once


def test_upload_resends_the_last_item_when_the_vehicle_goes_quiet() -> None:
    sim = Sim()
    sim.drop_up = {("MISSION_ITEM_INT", 3)}  # seq 2's first copy is lost
    items = waypoints(5)
    upload(sim, items, adaptive=False, pipeline=0, upload_window=1)
    assert sim.gcs_tx.sent["MISSION_ITEM_INT"] == 6
    assert sim.vehicle.stored[0] == items


def test_upload_answers_duplicate_and_out_of_order_requests() -> None:
    sim = Sim()
    items = waypoints(6)
    machine = UploadMachine(sim.gcs_send, items, **sim.kw())
    # the vehicle asks for 2 again after 3, then 1: we answer each with that seq's item
    req = mav.MAVLink_mission_request_int_message
    sim.inject_to_gcs = [(0.0005, req(GCS_SYS, GCS_COMP, 2, 0)), (0.0006, req(GCS_SYS, GCS_COMP, 1, 0))]
    sim.run(machine)
    assert sim.vehicle.stored[0] == items


def test_upload_ignores_an_accepted_ack_before_every_item_was_requested() -> None:
    sim = Sim()
    items = waypoints(20)
    ack = mav.MAVLink_mission_ack_message(GCS_SYS, GCS_COMP, mav.MAV_MISSION_ACCEPTED, 0)
    sim.inject_to_gcs = [(0.0025, ack)]  # a stale duplicate from an earlier transfer, mid-upload
    result = upload(sim, items)
    assert result.count == 20
    assert sim.vehicle.stored[0] == items  # not a silent partial: the upload ran to the real ACK


def test_upload_treats_ardupilot_mid_stream_invalid_sequence_as_non_terminal() -> None:
    sim = Sim()
    sim.vehicle.flavour = "ardupilot"
    items = waypoints(10)
    # a duplicated item reaches the vehicle late: ArduPilot acks INVALID_SEQUENCE and carries on
    sim.up = LinkFaults(duplicate=0.5)
    upload(sim, items)
    assert sim.gcs_rx.sent.get("MISSION_ACK", 0) >= 2  # at least one INVALID_SEQUENCE besides the final
    assert sim.vehicle.stored[0] == items


def test_upload_that_stalls_after_invalid_sequence_raises_that_code() -> None:
    sim = Sim()
    sim.vehicle.flavour = "ardupilot"
    ack = mav.MAVLink_mission_ack_message(GCS_SYS, GCS_COMP, mav.MAV_MISSION_INVALID_SEQUENCE, 0)
    sim.inject_to_gcs = [(0.0025, ack)]
    sim.vehicle.reject_with, sim.vehicle.reject_at_seq = None, None
    sim.up = LinkFaults(drop=1.0)  # after the injected ack nothing reaches the vehicle any more
    sim.vehicle.item_timeout_s = 1e9
    machine = UploadMachine(sim.gcs_send, waypoints(3), **sim.kw(adaptive=False))
    machine.state = "items"  # as if the first request had arrived
    sim.machine = machine
    with pytest.raises(MissionRejected) as info:
        sim.run(machine)
    assert info.value.result == mav.MAV_MISSION_INVALID_SEQUENCE


REJECTIONS = [c for c in range(1, 16) if c != mav.MAV_MISSION_INVALID_SEQUENCE]


@pytest.mark.parametrize("code", REJECTIONS)
def test_upload_rejection_at_count_is_mission_rejected_with_that_code(code: int) -> None:
    sim = Sim()
    sim.vehicle.reject_with = code
    with pytest.raises(MissionRejected) as info:
        upload(sim, waypoints(4))
    assert info.value.result == code and info.value.seq is None
    assert sim.vehicle.stored[0] == []


# (ERROR mid-stream is not here: PX4 also acks ERROR to each late item after an upload, so a GCS must
# not take the first ERROR it sees for the vehicle's verdict; see the leftover tests)
@pytest.mark.parametrize("code", [mav.MAV_MISSION_UNSUPPORTED_FRAME, mav.MAV_MISSION_INVALID_PARAM1,
                                  mav.MAV_MISSION_INVALID_PARAM7])
def test_upload_rejection_mid_stream_names_the_seq(code: int) -> None:
    sim = Sim()
    sim.vehicle.reject_with, sim.vehicle.reject_at_seq = code, 3
    with pytest.raises(MissionRejected) as info:
        upload(sim, waypoints(6))
    assert (info.value.result, info.value.seq) == (code, 3)
    assert "at seq 3" in str(info.value)


def test_upload_beyond_capacity_is_no_space() -> None:
    sim = Sim()
    sim.vehicle.capacity = 650
    with pytest.raises(MissionRejected) as info:
        upload(sim, waypoints(651))
    assert info.value.result == mav.MAV_MISSION_NO_SPACE
    assert not isinstance(info.value, VehicleNotReady)


def test_upload_beyond_capacity_names_the_vehicles_limit() -> None:
    sim = Sim()
    sim.vehicle.flavour, sim.vehicle.capacity = "ardupilot", 650
    with pytest.raises(MissionRejected, match="Only 650 items are supported") as info:
        upload(sim, waypoints(700))
    assert info.value.result == mav.MAV_MISSION_NO_SPACE and not isinstance(info.value, VehicleNotReady)


def test_final_ack_lost_and_the_resend_refused_is_ambiguous_not_a_rejection() -> None:
    sim = Sim()
    sim.vehicle.reack_after_done = False  # PX4: a resent last item after the end draws ERROR
    sim.drop_down = {("MISSION_ACK", 1)}
    with pytest.raises(LinkTimeout, match="final MISSION_ACK was lost") as info:
        upload(sim, waypoints(3))
    assert info.value.ack_missing and sim.vehicle.stored[0] == waypoints(3)


def test_upload_to_a_vehicle_without_home_says_so() -> None:
    sim = Sim()
    sim.vehicle.flavour, sim.vehicle.ready = "ardupilot", False
    with pytest.raises(VehicleNotReady) as info:
        upload(sim, waypoints(4))
    assert info.value.result == mav.MAV_MISSION_NO_SPACE
    assert "no home position" in str(info.value) and "Only 0 items are supported" in str(info.value)


def test_upload_to_a_silent_vehicle_times_out_after_the_retries() -> None:
    sim = Sim(up=LinkFaults(drop=1.0))
    with pytest.raises(LinkTimeout) as info:
        upload(sim, waypoints(4), adaptive=False)
    assert sim.gcs_tx.sent["MISSION_COUNT"] == 6  # first + 5 retries
    assert sim.now == pytest.approx(6 * 1.5)
    assert "no MISSION_REQUEST after MISSION_COUNT(4)" in str(info.value) and "sim" in str(info.value)


def test_upload_whose_final_ack_is_lost_for_good_says_the_ack_is_missing() -> None:
    sim = Sim()
    sim.vehicle.flavour = "ardupilot"  # ignores items after the end
    sim.vehicle.reack_after_done = False
    sim.drop_down = {("MISSION_ACK", 1)}
    with pytest.raises(LinkTimeout) as info:
        upload(sim, waypoints(3))
    assert info.value.ack_missing
    assert "no MISSION_ACK after the last item" in str(info.value)


def test_upload_progress_is_monotonic_and_ends_complete() -> None:
    sim = Sim(seed=3, up=LinkFaults(drop=0.2), down=LinkFaults(drop=0.2))
    seen: list[tuple[int, int]] = []
    upload(sim, waypoints(30), progress=lambda done, total: seen.append((done, total)))
    assert seen[0] == (0, 30) and seen[-1] == (30, 30)
    assert all(a[0] <= b[0] for a, b in itertools.pairwise(seen))


def test_upload_rejects_items_not_numbered_from_zero() -> None:
    from uavnav.errors import MissionError

    items = waypoints(3)
    with pytest.raises(MissionError, match="seq"):
        UploadMachine(lambda m: None, [items[0], items[2]], target_system=1, target_component=1)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_pipelined_upload_sends_each_item_once_and_hides_the_round_trip(flavour: str) -> None:
    items = waypoints(100)
    times = {}
    for pipeline in (0, 2):
        sim = Sim()
        sim.vehicle.flavour = flavour
        sim.vehicle.legacy_requests = flavour == "ardupilot"
        upload(sim, items, pipeline=pipeline)
        assert sim.vehicle.stored[0] == items
        assert sim.gcs_tx.sent["MISSION_ITEM_INT"] == 100  # no duplicates on a clean link
        assert "MISSION_ACK" not in {k for k, v in sim.gcs_rx.sent.items() if v > 1}  # no INVALID_SEQUENCE
        times[pipeline] = sim.now
    # 1 ms each way: 2 ms per item when every item waits for its request, ~1 ms when pipelined
    assert times[2] < 0.6 * times[0]


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_a_deep_pipeline_to_a_busy_vehicle_sends_each_item_once_in_batches(flavour: str) -> None:
    # The vehicle works through a queue, 3 ms per message against a 1 ms link: the items sent ahead wait
    # their turn there, and the requests for them must not look like losses (a resend is a duplicate,
    # which ArduPilot acks INVALID_SEQUENCE, and the upload would fall back to its lossy-link mode)
    sim = Sim()
    sim.vehicle.flavour = flavour
    sim.vehicle.legacy_requests = flavour == "ardupilot"
    sim.vehicle_message_s = 0.003
    items = waypoints(200)
    sim.run(UploadMachine(sim.gcs_send, items, send_many=sim.gcs_send_many, **sim.kw(pipeline=16)))
    assert sim.vehicle.stored[0] == items
    assert sim.gcs_tx.sent["MISSION_ITEM_INT"] == 200
    assert sim.gcs_rx.sent["MISSION_ACK"] == 1  # the final ACCEPTED only: no INVALID_SEQUENCE
    assert sim.datagrams_up <= 200 / 8 + 4      # topped up per half-window, not per item
    assert sim.now < 200 * 0.003 * 1.2          # the vehicle never waits for us


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("seed", range(3))
def test_requests_taken_raw_drive_an_upload_exactly_as_decoded_ones(seed: int, flavour: str) -> None:
    # MavConnection hands an upload its MISSION_REQUEST_INTs (ArduPilot: MISSION_REQUESTs) as frames, no
    # message object per request; through loss, duplicates and reordering the transfer must go exactly
    # as with decoded messages
    outcomes = []
    for raw in (False, True):
        sim = Sim(seed=seed, up=LinkFaults(drop=0.2, duplicate=0.1, delay=0.3),
                  down=LinkFaults(drop=0.2, duplicate=0.1, delay=0.3))
        sim.vehicle.flavour = flavour
        sim.vehicle.legacy_requests = flavour == "ardupilot"
        sim.raw = raw
        try:  # (a lost final ACK ends the machine with LinkTimeout: the client then reads back)
            result: object = sim.run(UploadMachine(sim.gcs_send, waypoints(60), send_many=sim.gcs_send_many,
                                                   **sim.kw()))
        except LinkTimeout as exc:
            result = str(exc)
        outcomes.append((result, sim.now, dict(sim.gcs_tx.sent), dict(sim.gcs_rx.sent), sim.datagrams_up,
                         sim.vehicle.stored[0]))
    assert outcomes[0] == outcomes[1]
    assert sim.raw_taken >= 30  # most requests went raw (20 % are lost on the way)


def test_a_raw_request_is_checked_as_a_decoded_one() -> None:
    # from another system, to another GCS, for another mission type: ignored or named the same either
    # way; then a legacy MISSION_REQUEST, counted as one
    enc = mav.MAVLink(None, 1, 1)
    frames = [mav.MAVLink_mission_request_int_message(255, 190, 0, 0).pack(enc),
              mav.MAVLink_mission_request_int_message(255, 190, 1, 0).pack(mav.MAVLink(None, 9, 1)),
              mav.MAVLink_mission_request_int_message(254, 190, 1, 0).pack(enc),
              mav.MAVLink_mission_request_int_message(255, 190, 1, 2).pack(enc),
              mav.MAVLink_mission_request_message(255, 190, 1, 0).pack(enc)]
    machines = []
    for raw in (False, True):
        sent: list = []
        m = UploadMachine(sent.append, waypoints(5), **Sim().kw(pipeline=0))
        m.start(0.0)
        for i, frame in enumerate(frames):
            msg = mav.MAVLink(None).parse_buffer(bytes(frame))[0]
            if raw:
                assert m.raw_handlers()[msg.get_type()](bytes(frame), 0.01 * i)
            else:
                m.handle(msg, 0.01 * i)
            if i == 3:
                odd = m.odd_request
        machines.append(([(x.get_type(), getattr(x, "seq", None)) for x in sent], m.max_requested,
                         odd, m.legacy_requests))
    assert machines[0] == machines[1]
    assert machines[0][1] == 1 and "rally" in machines[0][2] and machines[0][3] == 1


def test_adaptive_timeout_makes_a_lost_item_cost_far_less_than_250_ms() -> None:
    items = waypoints(60)
    times = {}
    for adaptive in (False, True):
        sim = Sim()
        sim.drop_up = {("MISSION_ITEM_INT", 50)}
        upload(sim, items, adaptive=adaptive)
        assert sim.vehicle.stored[0] == items
        times[adaptive] = sim.now
    assert times[False] > 0.25
    assert times[True] < times[False] - 0.15


def test_resends_that_prove_needless_raise_the_timeout_floor_so_a_busy_vehicle_is_not_flooded() -> None:
    # A busy vehicle (a loaded machine, a descheduled process) answers 20-40 ms late in bursts, nothing
    # lost. The adaptive timeout learns from the quick answers only (Karn), sits at its 10 ms floor and
    # fires two or three times per stall; each resend draws a second answer, which proves it needless.
    # With that evidence the floor rises above the stall: at most about one resend per stall.
    resends = stalls = spurious = 0
    for seed in range(4):
        sim = Sim(seed=seed, down=LinkFaults(stall=0.1, stall_s=0.04))
        sim.vehicle.stored[0] = waypoints(300)
        rtt = RttEstimator()
        result = sim.run(DownloadMachine(sim.gcs_send, rtt=rtt, **sim.kw(download_window=8)))
        assert list(result.items) == sim.vehicle.stored[0]
        assert rtt.floor_s <= 0.25  # never beyond the spec's item timeout
        resends, stalls, spurious = resends + result.resends, stalls + sim.stalls["gcs"], \
            spurious + rtt.spurious_resends
    assert stalls > 50 and spurious > 0
    assert resends <= stalls


def client(sim: Sim, **config) -> MissionClient:
    return MissionClient.on(sim.gcs_send, sim.run, sleep=lambda s: None, **sim.kw(**config))


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("loss", [0.1, 0.3])
@pytest.mark.parametrize("seed", range(4))
def test_verified_upload_survives_loss_duplicates_and_reordering(flavour: str, loss: float,
                                                                 seed: int) -> None:
    faults = LinkFaults(drop=loss, duplicate=0.1, delay=0.1, delay_s=0.03)
    sim = Sim(seed=seed, up=faults, down=faults)
    sim.vehicle.flavour = flavour
    sim.vehicle.legacy_requests = flavour == "ardupilot"
    mission = Mission(items=tuple(waypoints(120)), flavour=flavour)
    plans = PlanTransfer(client(sim), flavour)
    report = plans.upload_mission(mission)
    assert report.verified and report.counts == {0: 120}
    assert sim.vehicle.stored[0] == list(mission.items)
    assert plans.download_mission().items == mission.items


def test_verified_upload_resolves_a_lost_final_ack_by_read_back() -> None:
    sim = Sim()
    sim.vehicle.reack_after_done = False
    sim.drop_down = {("MISSION_ACK", 1)}
    mission = Mission(items=tuple(waypoints(3)))
    report = PlanTransfer(client(sim), "px4").upload_mission(mission)
    assert report.verified and sim.gcs_tx.sent["MISSION_REQUEST_LIST"] == 1


def test_verified_upload_that_reads_back_different_raises() -> None:
    sim = Sim()
    items = waypoints(4)
    original = sim.vehicle._on_item

    def corrupt(msg, now):  # a vehicle that stores seq 2 one degE7 off, every time
        original(msg, now)
        if sim.vehicle.receiving is None and sim.vehicle.stored[0]:
            from dataclasses import replace

            sim.vehicle.stored[0][2] = replace(sim.vehicle.stored[0][2], x=sim.vehicle.stored[0][2].x + 1)

    sim.vehicle._on_item = corrupt
    with pytest.raises(MissionVerifyError, match="seq 2: x") as info:
        PlanTransfer(client(sim), "px4").upload_mission(Mission(items=tuple(items)))
    assert info.value.differences and sim.gcs_tx.sent["MISSION_COUNT"] == 2  # one more round, then no


def test_upload_mission_sends_fence_and_rally_lists_too() -> None:
    sim = Sim()
    mission = Mission(items=tuple(waypoints(3)), fence_items=tuple(waypoints(4, mission_type=1)),
                      rally_items=tuple(waypoints(2, mission_type=2)))
    report = PlanTransfer(client(sim), "px4").upload_mission(mission)
    assert report.counts == {0: 3, 1: 4, 2: 2}
    assert [len(sim.vehicle.stored[t]) for t in (0, 1, 2)] == [3, 4, 2]
    got = PlanTransfer(client(sim), "px4").download_mission(mission_types=(0, 1, 2))
    assert (got.fence_items, got.rally_items) == (mission.fence_items, mission.rally_items)


# Three plans uploaded to the real PX4 SITL (v1.17, SIH) as MISSION_ITEM_INT, and the opaque_id its
# MISSION_ACK(ACCEPTED) and then its MISSION_COUNT carried for each:
# (frame, command, autocontinue, param1..4, x, y, z) per item.
_NAN = float("nan")
PX4_REPORTED = [
    ([(6, 16, 1, 0.0, 0.0, 0.0, _NAN, 473977420, 85455940, 10.0)], 0x2507E0D2),
    ([(6, 16, 1, 1.5, 2.0, 0.0, 0.0, 473977420, 85455940, 10.0),
      (6, 16, 1, 0.0, 0.0, 0.0, 0.0, 473987420, 85465940, 20.0)], 0x654E90DC),
    ([(2, 178, 1, 1.0, 5.0, -1.0, 0.0, 0, 0, 0.0)], 0x316C000A),
]


def _items(rows: list[tuple]) -> list[MissionItem]:
    return [MissionItem(seq=i, frame=f, command=c, autocontinue=a, param1=p1, param2=p2, param3=p3,
                        param4=p4, x=x, y=y, z=z)
            for i, (f, c, a, p1, p2, p3, p4, x, y, z) in enumerate(rows)]


@pytest.mark.parametrize(("rows", "reported"), PX4_REPORTED)
def test_px4_plan_id_is_the_id_the_real_px4_reported(rows: list[tuple], reported: int) -> None:
    from sitl_mock.mission_server import px4_item_crc  # the mock's own implementation, for its PX4 flavour

    items = _items(rows)
    assert px4_plan_id(items) == reported
    crc = 0
    for it in items:
        crc = px4_item_crc(to_message(it, 1, 1), True, crc)
    assert crc == reported
    assert px4_plan_id([]) == 0


def test_px4_plan_id_changes_with_every_field_the_vehicle_receives() -> None:
    base = _items(PX4_REPORTED[1][0])
    ids = {px4_plan_id(base)}
    for field, value in (("frame", 3), ("command", 17), ("autocontinue", 0), ("param1", 1.25),
                         ("param4", _NAN), ("x", 473977421), ("y", -85455940), ("z", 10.5)):
        ids.add(px4_plan_id([base[0], replace(base[1], **{field: value})]))
    ids.add(px4_plan_id(base[::-1]))  # the order matters
    assert len(ids) == 10
    # current and seq are not part of it (PX4 leaves them out)
    assert px4_plan_id([replace(base[0], current=1), base[1]]) == px4_plan_id(base)


def test_a_px4_upload_whose_plan_id_proves_it_is_not_read_back() -> None:
    sim = Sim()
    sim.vehicle.px4_plan_ids = True
    mission = Mission(items=tuple(waypoints(40)), flavour="px4")
    report = PlanTransfer(client(sim), "px4").upload_mission(mission)
    assert report.verified and report.by_plan_id == (0,)
    assert report.opaque_ids[0] == px4_plan_id(mission.items) == sim.vehicle.opaque[0]
    # one MISSION_REQUEST_LIST for the vehicle's count and id, then cancelled: no item requested
    assert sim.gcs_tx.sent["MISSION_REQUEST_LIST"] == 1
    assert "MISSION_REQUEST_INT" not in sim.gcs_tx.sent
    assert sim.vehicle.stored[0] == list(mission.items)


def test_a_px4_plan_id_check_survives_loss_and_a_read_back_is_asked_for_explicitly() -> None:
    faults = LinkFaults(drop=0.3, duplicate=0.1, delay=0.1, delay_s=0.03)
    for seed in range(3):
        sim = Sim(seed=seed, up=faults, down=faults)
        sim.vehicle.px4_plan_ids = True
        mission = Mission(items=tuple(waypoints(120)), flavour="px4")
        report = PlanTransfer(client(sim), "px4").upload_mission(mission)
        assert report.verified and sim.vehicle.stored[0] == list(mission.items)
        assert report.by_plan_id in ((0,), ())  # () only when the ACK was lost and a read-back decided
    sim = Sim()
    sim.vehicle.px4_plan_ids = True
    report = PlanTransfer(client(sim), "px4").upload_mission(mission, read_back=True)
    assert report.verified and report.by_plan_id == () and sim.gcs_tx.sent["MISSION_REQUEST_INT"] == 120


@pytest.mark.parametrize("why", ["not PX4's id", "another plan since", "ArduPilot"])
def test_anything_but_a_matching_px4_plan_id_is_read_back(why: str) -> None:
    sim = Sim()
    sim.vehicle.px4_plan_ids = why != "not PX4's id"
    flavour = "ardupilot" if why == "ArduPilot" else "px4"
    mission = Mission(items=tuple(waypoints(6)), flavour=flavour)
    if why == "another plan since":
        original = sim.vehicle.handle

        def then_changed(msg, now):  # someone else's upload lands between our ACK and our check
            if msg.get_type() == "MISSION_REQUEST_LIST" and not sim.vehicle.receiving:
                sim.vehicle.opaque[0] ^= 0x5A5A
            original(msg, now)

        sim.vehicle.handle = then_changed
    report = PlanTransfer(client(sim), flavour).upload_mission(mission)
    assert report.verified and report.by_plan_id == ()
    assert sim.gcs_tx.sent["MISSION_REQUEST_INT"] >= 6  # read back


def test_skip_unchanged_uses_the_vehicles_plan_id() -> None:
    sim = Sim()
    plans = PlanTransfer(client(sim), "px4")
    mission = Mission(items=tuple(waypoints(5)))
    plans.upload_mission(mission)
    again = plans.upload_mission(mission, skip_unchanged=True)
    assert again.skipped == (0,) and sim.gcs_tx.sent["MISSION_COUNT"] == 1
    sim.vehicle.opaque[0] += 1  # someone else changed the plan on the vehicle
    third = plans.upload_mission(mission, skip_unchanged=True)
    assert third.skipped == () and sim.gcs_tx.sent["MISSION_COUNT"] == 2


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), loss=st.floats(0.0, 0.35), n=st.integers(0, 25),
       dup=st.floats(0.0, 0.3))
def test_upload_never_leaves_a_partial_mission(seed: int, loss: float, n: int, dup: float) -> None:
    """Whatever the link does, the vehicle ends with the old mission or the whole new one; and when the
    upload reports success, the new one."""
    faults = LinkFaults(drop=loss, duplicate=dup, delay=0.2)
    sim = Sim(seed=seed, up=faults, down=faults)
    old = waypoints(3)
    sim.vehicle.stored[0] = list(old)
    items = waypoints(n)
    try:
        upload(sim, items)
    except (LinkTimeout, MissionRejected):
        assert sim.vehicle.stored[0] in (old, items)
    else:
        assert sim.vehicle.stored[0] == items


# ------------------------------------------------------------------------------------------ download
def test_download_returns_the_vehicles_items_and_sends_the_final_ack() -> None:
    sim = Sim()
    items = waypoints(7)
    sim.vehicle.stored[0], sim.vehicle.opaque[0] = list(items), 0xABCDEF01
    result = download(sim)
    assert list(result.items) == items and result.count == 7
    assert result.opaque_id == 0xABCDEF01  # read from MISSION_COUNT's extension bytes
    assert sim.gcs_tx.sent["MISSION_REQUEST_INT"] == 7
    assert sim.gcs_tx.sent["MISSION_ACK"] == 1


def test_download_of_an_empty_mission_acks_at_once() -> None:
    sim = Sim()
    result = download(sim)
    assert result.items == () and sim.gcs_tx.sent["MISSION_ACK"] == 1
    assert "MISSION_REQUEST_INT" not in sim.gcs_tx.sent


def test_download_rerequests_a_lost_item_and_ignores_duplicates() -> None:
    sim = Sim(down=LinkFaults(duplicate=1.0))
    items = waypoints(5)
    sim.vehicle.stored[0] = list(items)
    sim.drop_down = {("MISSION_ITEM_INT", 3)}
    assert list(download(sim).items) == items


@pytest.mark.parametrize("window", [1, 8])
def test_download_pays_the_round_trip_once_per_window(window: int) -> None:
    sim = Sim(up=LinkFaults(latency_s=0.01), down=LinkFaults(latency_s=0.01))
    items = waypoints(80)
    sim.vehicle.stored[0] = list(items)
    t0 = sim.now
    assert list(download(sim, download_window=window).items) == items
    round_trips = (sim.now - t0) / 0.02
    assert sim.gcs_tx.sent["MISSION_REQUEST_INT"] == 80  # no request sent twice on a clean link
    assert round_trips == pytest.approx(1 + 80 / window, abs=1.5)  # REQUEST_LIST + one per window


def test_a_windowed_download_keeps_answers_that_overtook_a_lost_one_and_asks_only_for_it_again() -> None:
    sim = Sim()
    items = waypoints(30)
    sim.vehicle.stored[0] = list(items)
    sim.drop_down = {("MISSION_ITEM_INT", 4)}  # seq 3's answer
    machine = DownloadMachine(sim.gcs_send, **sim.kw(download_window=8))
    assert list(sim.run(machine).items) == items
    assert sim.gcs_tx.sent["MISSION_REQUEST_INT"] == 31  # only seq 3 asked again
    assert machine._window == 8  # the window stays open after a loss (selective repeat)


def test_download_count_only_cancels_after_the_count() -> None:
    sim = Sim()
    sim.vehicle.stored[0], sim.vehicle.opaque[0] = waypoints(9), 77
    result = sim.run(DownloadMachine(sim.gcs_send, count_only=True, **sim.kw()))
    assert (result.count, result.opaque_id, result.items) == (9, 77, ())
    assert sim.gcs_tx.sent["MISSION_ACK"] == 1  # OPERATION_CANCELLED: the vehicle need not wait for us
    assert "MISSION_REQUEST_INT" not in sim.gcs_tx.sent


def test_a_persistent_denied_download_is_mission_rejected_within_the_first_answer_wait() -> None:
    # DENIED means busy (another GCS's upload): asked again with a growing delay, and surfaced as
    # DENIED once it has lasted the whole wait for a first answer ((retries + 1) * timeout_s = 9 s)
    sim = Sim()
    sim.vehicle.busy = True
    with pytest.raises(MissionRejected) as info:
        download(sim)
    assert info.value.result == mav.MAV_MISSION_DENIED
    asked = sim.gcs_tx.sent["MISSION_REQUEST_LIST"]
    assert 3 <= asked <= 12  # backed off: 0.25 s doubling to 1.5 s, not a storm
    assert 9.0 <= sim.now <= 9.0 + 1.5 + 0.01
    assert "MISSION_ACK" not in sim.gcs_tx.sent  # no upload request addressed to us: nothing cancelled


def test_a_denied_download_succeeds_once_the_vehicle_is_free() -> None:
    sim = Sim()
    sim.vehicle.busy = True
    sim.vehicle.stored[0] = waypoints(3)
    machine = DownloadMachine(sim.gcs_send, **sim.kw())
    sim.inject_to_gcs = []
    free_at = 2.0
    orig = sim.vehicle.handle

    def handle(msg, now):
        sim.vehicle.busy = now < free_at
        orig(msg, now)

    sim.vehicle.handle = handle
    assert list(sim.run(machine).items) == waypoints(3)
    assert machine.denied >= 2 and free_at <= sim.now < free_at + 1.5 + 0.01


def test_a_late_duplicate_count_after_an_upload_is_cancelled_and_the_verify_download_succeeds() -> None:
    # The phantom upload (seen on sitl_mock ArduPilot under load): a copy of our MISSION_COUNT, delayed
    # on the link, reaches the vehicle after the upload it belonged to finished. The vehicle takes it
    # as a new upload, requests seq 0 from us (re-requesting each second) and DENIES downloads until
    # that upload times out. The download cancels it (MISSION_ACK OPERATION_CANCELLED) and reads back.
    sim = Sim()
    v = sim.vehicle
    v.flavour, v.legacy_requests, v.item_timeout_s = "ardupilot", True, 1.0  # ArduPilot re-requests at 1 s
    items = waypoints(6)
    upload(sim, items)
    assert v.stored[0] == items and v.receiving is None
    # the late duplicate crosses the link after the upload's ACK: the vehicle opens an upload nobody runs
    late_count = mav.MAVLink_mission_count_message(VEH_SYS, 1, len(items), 0)
    sim._schedule("vehicle", bytes(late_count.pack(sim._gcs_enc)), sim.up)
    machine = DownloadMachine(sim.gcs_send, **sim.kw())
    got = sim.run(machine)
    assert list(got.items) == items  # the plan the vehicle holds is the one we uploaded
    assert machine.cancelled_strays == 1 and machine.denied >= 1
    assert v.receiving is None  # the phantom upload was cancelled, not timed out
    assert sim.gcs_tx.sent["MISSION_ACK"] == 2  # our OPERATION_CANCELLED, then the download's ACCEPTED
    assert sim.vehicle.rx.sent["MISSION_COUNT"] == 2  # ours and its late duplicate
    assert sim.now < 1.0  # cancelled at once, not waited out (ArduPilot: 8 s)


def test_a_late_copy_of_an_old_request_during_a_download_is_not_answered() -> None:
    # without a sign that the vehicle is busy, a stray request may just be a late duplicate of our last
    # upload's; a MISSION_ACK from us would end a PX4 download in progress, so none is sent
    sim = Sim()
    sim.vehicle.stored[0] = waypoints(4)
    stale = mav.MAVLink_mission_request_int_message(GCS_SYS, GCS_COMP, 3, 0)
    sim.inject_to_gcs = [(0.0015, stale)]
    machine = DownloadMachine(sim.gcs_send, **sim.kw())
    assert list(sim.run(machine).items) == waypoints(4)
    assert sim.gcs_tx.sent["MISSION_ACK"] == 1 and machine.cancelled_strays == 0


def test_download_shrugs_off_a_leftover_error_ack() -> None:
    sim = Sim()
    sim.vehicle.stored[0] = waypoints(3)
    ack = mav.MAVLink_mission_ack_message(GCS_SYS, GCS_COMP, mav.MAV_MISSION_ERROR, 0)
    sim.inject_to_gcs = [(0.0015, ack)]
    assert list(download(sim).items) == waypoints(3)


def test_download_from_a_silent_vehicle_times_out() -> None:
    sim = Sim(up=LinkFaults(drop=1.0))
    with pytest.raises(LinkTimeout, match="no MISSION_COUNT after MISSION_REQUEST_LIST"):
        download(sim, adaptive=False)
    assert sim.gcs_tx.sent["MISSION_REQUEST_LIST"] == 6


def test_messages_from_other_systems_or_mission_types_are_ignored() -> None:
    sim = Sim()
    items = waypoints(4)
    sim.vehicle.stored[0] = list(items)
    sim.vehicle.stored[1] = waypoints(2, mission_type=1)
    assert list(download(sim, mission_type=0).items) == items
    assert len(download(sim, mission_type=1).items) == 2
    # a MISSION_COUNT from system 2 during a download of system 1 changes nothing
    from pymavlink.dialects.v20 import ardupilotmega as m

    class Other:
        def write(self, b):
            pass

    other = m.MAVLink(Other(), 2, 1)
    machine = DownloadMachine(lambda msg: None, **sim.kw())
    machine.start(0.0)
    foreign = m.MAVLink_mission_count_message(GCS_SYS, GCS_COMP, 99, 0)
    parsed = m.MAVLink(Other(), GCS_SYS, GCS_COMP).parse_buffer(bytes(foreign.pack(other)))[0]
    machine.handle(parsed, 0.001)
    assert machine.state == "list_sent" and machine.count == 0


# ---------------------------------------------------------------------------- clear, set current
def test_clear_empties_the_mission_type() -> None:
    sim = Sim()
    sim.vehicle.stored[0], sim.vehicle.stored[2] = waypoints(5), waypoints(2, mission_type=2)
    sim.run(ClearMachine(sim.gcs_send, mission_type=0, **sim.kw()))
    assert sim.vehicle.stored[0] == [] and len(sim.vehicle.stored[2]) == 2


def test_clear_resends_after_a_lost_ack_and_reports_rejection() -> None:
    sim = Sim()
    sim.drop_down = {("MISSION_ACK", 1)}
    sim.run(ClearMachine(sim.gcs_send, **sim.kw()))
    assert sim.gcs_tx.sent["MISSION_CLEAR_ALL"] == 2
    sim = Sim()
    sim.vehicle.reject_with = mav.MAV_MISSION_DENIED
    with pytest.raises(MissionRejected) as info:
        sim.run(ClearMachine(sim.gcs_send, **sim.kw()))
    assert info.value.result == mav.MAV_MISSION_DENIED


def test_set_current_uses_the_command() -> None:
    sim = Sim()
    machine = SetCurrentMachine(sim.gcs_send, 4, **sim.kw())
    assert sim.run(machine) == 4 and not machine.used_legacy
    assert sim.vehicle.current_seq == 4 and "MISSION_SET_CURRENT" not in sim.gcs_tx.sent


def test_set_current_falls_back_to_mission_set_current_when_unsupported() -> None:
    sim = Sim()
    sim.vehicle.supports_set_current_cmd = False
    machine = SetCurrentMachine(sim.gcs_send, 2, **sim.kw())
    assert sim.run(machine) == 2 and machine.used_legacy
    assert sim.vehicle.current_seq == 2


def test_set_current_refused_is_command_rejected() -> None:
    sim = Sim()
    ack = mav.MAVLink_command_ack_message(mav.MAV_CMD_DO_SET_MISSION_CURRENT, mav.MAV_RESULT_DENIED, 0, 0,
                                          GCS_SYS, GCS_COMP)
    sim.inject_to_gcs = [(0.0001, ack)]
    sim.up = LinkFaults(drop=1.0)
    with pytest.raises(CommandRejected) as info:
        sim.run(SetCurrentMachine(sim.gcs_send, 2, **sim.kw()))
    assert info.value.result == mav.MAV_RESULT_DENIED


# ------------------------------------------------------------------------------------------ small parts
def test_rtt_estimator_follows_rfc6298() -> None:
    est = RttEstimator()
    assert est.rto_s() is None
    est.sample(0.1)
    assert est.srtt_s == pytest.approx(0.1) and est.rto_s() == pytest.approx(0.1 + 4 * 0.05)
    est.sample(0.2)
    assert est.srtt_s == pytest.approx(0.1125)
    assert est.rttvar_s == pytest.approx(0.75 * 0.05 + 0.25 * 0.1)


def test_mission_type_names() -> None:
    from uavnav.errors import ConfigError

    assert [mission_type_from_name(n) for n in ("mission", "Fence", "rally", 1)] == [0, 1, 2, 1]
    with pytest.raises(ConfigError, match="mission, fence or rally"):
        mission_type_from_name("geofence")


def test_items_cross_the_wire_unchanged_including_nan_params() -> None:
    sim = Sim()
    items = [MissionItem(seq=0, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=mav.MAV_CMD_NAV_WAYPOINT,
                         param4=math.nan, x=-337000000, y=1512000000, z=-5.25)]
    upload(sim, items)
    got = download(sim).items[0]
    assert math.isnan(got.param4) and (got.x, got.y, got.z) == (-337000000, 1512000000, -5.25)
    assert got.seq == 0 and VEH_SYS == 1


def _strict_px4_sim(**faults) -> Sim:
    sim = Sim(**faults)
    sim.vehicle.strict_downloads = True  # PX4: the next seq or the last one again, else abort
    return sim


def test_a_px4_download_asks_a_window_ahead_in_batches_of_one_datagram() -> None:
    sim = _strict_px4_sim(up=LinkFaults(latency_s=0.01), down=LinkFaults(latency_s=0.01))
    items = waypoints(120)
    sim.vehicle.stored[0] = list(items)
    got = MissionClient.on(sim.gcs_send, sim.run, send_many=sim.gcs_send_many, **sim.kw()).download_items()
    assert list(got.items) == items
    assert sim.gcs_tx.sent["MISSION_REQUEST_INT"] == 120 and sim.vehicle.aborted_downloads == 0
    assert sim.datagrams_up <= 2 + 120 / 16  # REQUEST_LIST, batches of half the 32-request window, ACK
    assert sim.now < 0.02 * (1 + 120 / 16)   # a round trip per half window, not per item


@pytest.mark.parametrize("seed", range(3))
def test_a_loss_inside_a_px4_download_window_ends_in_one_item_at_a_time_and_a_complete_download(
        seed: int) -> None:
    sim = _strict_px4_sim(seed=seed, up=LinkFaults(drop=0.1), down=LinkFaults(drop=0.1))
    items = waypoints(60)
    sim.vehicle.stored[0] = list(items)
    got = MissionClient.on(sim.gcs_send, sim.run, send_many=sim.gcs_send_many, sleep=lambda s: None,
                           **sim.kw()).download_items()
    assert list(got.items) == items
    assert sim.vehicle.aborted_downloads <= 1  # the window closes at the first loss


@pytest.mark.parametrize("how", ["abort, its STATUSTEXT lost", "Operation timeout"])
def test_a_px4_download_the_vehicle_ended_starts_again_after_one_timeout_not_the_whole_patience(
        how: str) -> None:
    # PX4 ends a download on a request out of turn (MISSION_ACK ERROR and a STATUSTEXT) or on its
    # protocol timeout (a STATUSTEXT only), then ignores every request: waiting out the patience (3 s)
    # for an answer that cannot come is what made real-PX4 downloads on a bad link take minutes
    sim = _strict_px4_sim(up=LinkFaults(latency_s=0.005), down=LinkFaults(latency_s=0.005))
    items = waypoints(30)
    sim.vehicle.stored[0] = list(items)
    original, ended, lists = sim.vehicle.handle, [], []

    def end_at_seq_10(msg, now):
        if msg.get_type() == "MISSION_REQUEST_LIST":
            lists.append(now)
        if msg.get_type() == "MISSION_REQUEST_INT" and msg.seq == 10 and not ended:
            ended.append(now)
            sim.vehicle.download_next = None
            if how == "Operation timeout":
                sim.vehicle.send(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_CRITICAL,
                                                                b"Operation timeout", 0, 0))
            else:
                sim.drop_down.add(("STATUSTEXT", 1))
                sim.vehicle._ack(mav.MAV_MISSION_ERROR, 0)
                sim.vehicle.send(mav.MAVLink_statustext_message(
                    mav.MAV_SEVERITY_CRITICAL, b"WPM: REJ. CMD: Req. WP was unexpected", 0, 0))
            return
        original(msg, now)

    sim.vehicle.handle = end_at_seq_10
    # one request at a time, as after a first loss (a loss inside a window ends that round at once)
    got = MissionClient.on(sim.gcs_send, sim.run, send_many=sim.gcs_send_many, sleep=lambda s: None,
                           **sim.kw(download_window=1)).download_items()
    assert list(got.items) == items and ended
    assert len(lists) == 2  # started again once, within a timeout of the end
    assert lists[1] - ended[0] < 1.5 * sim.kw()["config"].item_timeout_s, (lists, ended)


def test_on_a_lossy_reordering_link_ardupilot_uploads_go_in_bursts_of_one_datagram_and_lose_less_time(
        ) -> None:
    # ArduPilot takes any item whose seq it expects and drops (INVALID_SEQUENCE) the others: items sent
    # one per datagram overtake each other on a jittery link and are dropped; a burst cannot reorder
    items = waypoints(60)
    faults = LinkFaults(drop=0.3, duplicate=0.1, delay=1.0, delay_s=0.03, latency_s=0.005)
    times = {False: 0.0, True: 0.0}
    for seed, bursts in itertools.product(range(3), (False, True)):
        sim = Sim(seed=seed, up=faults, down=faults)
        sim.vehicle.flavour, sim.vehicle.legacy_requests = "ardupilot", True
        sim.vehicle.item_timeout_s = 1.0  # ArduPilot asks again after 1 s without an item
        sent: list[list[int]] = []
        def send_many(msgs: list, sent: list = sent, sim: Sim = sim) -> None:
            sent.append([m.seq for m in msgs])
            sim.gcs_send_many(msgs)

        machine = UploadMachine(sim.gcs_send, items, bursts=bursts, send_many=send_many, **sim.kw())
        sim.run(machine)
        assert sim.vehicle.stored[0] == items
        assert (machine.bursts_sent > 0) == bursts
        assert all(seqs == list(range(seqs[0], seqs[0] + len(seqs))) for seqs in sent)  # in order
        times[bursts] += sim.now
    assert times[True] < 0.85 * times[False], times  # (seeded: 8.0 s against 10.1 s)


def test_a_px4_download_on_a_lossy_link_asks_in_copies_and_loses_less_time(monkeypatch) -> None:
    # PX4 serves only the next seq or the same one again: after a loss it is asked one seq at a time,
    # and at 30 % loss each way half those exchanges fail and cost a timeout. Copies of each request
    # (each "the same one again" to PX4) make a failure rare. On a link that also delays and reorders,
    # a late copy can land after the next seq's request and abort the download: after such an abort it
    # goes back to one copy, so there it costs a bounded amount.
    from uavnav.link import download as dl

    items = waypoints(60)
    links = {"loss": LinkFaults(drop=0.3, latency_s=0.005),
             "jitter": LinkFaults(drop=0.3, duplicate=0.1, delay=1.0, delay_s=0.03, latency_s=0.005)}
    times: dict[tuple[str, int], float] = {}
    for (name, faults), copies in itertools.product(links.items(), (1, dl.LOSSY_COPIES)):
        monkeypatch.setattr(dl, "LOSSY_COPIES", copies)
        times[name, copies] = 0.0
        for seed in range(3):
            sim = _strict_px4_sim(seed=seed, up=faults, down=faults)
            sim.vehicle.stored[0] = list(items)
            got = MissionClient.on(sim.gcs_send, sim.run, send_many=sim.gcs_send_many, sleep=lambda s: None,
                                   **sim.kw()).download_items()
            assert list(got.items) == items
            times[name, copies] += sim.now
    # simulated seconds over 3 seeds: loss 9.15 -> 6.89; with duplicates and jitter 32.8 -> 41.2
    assert times["loss", 3] < 0.8 * times["loss", 1], times
    assert times["jitter", 3] < 1.5 * times["jitter", 1], times


@pytest.mark.parametrize("busy_s", [0.0, 2.4])
def test_an_upload_waits_out_a_px4_busy_with_an_open_transfer(busy_s: float) -> None:
    # The real PX4 SITL, after a download whose final ACK was lost: MISSION_ACK ERROR and "WPM: IGN
    # MISSION_COUNT: Busy" to every MISSION_COUNT until its operation timeout (2.4 s), then it uploads
    sim = Sim()
    vehicle = sim.vehicle
    handle = vehicle.handle
    answered: list[float] = []

    def busy_until(msg, now: float) -> None:
        if msg.get_type() == "MISSION_COUNT" and now < busy_s:
            answered.append(now)
            vehicle._ack(mav.MAV_MISSION_ERROR, 0)
            vehicle.send(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_CRITICAL,
                                                        b"WPM: IGN MISSION_COUNT: Busy\t", 0, 0))
            return
        handle(msg, now)

    vehicle.handle = busy_until
    items = waypoints(5)
    upload(sim, items)
    assert vehicle.stored[0] == items
    assert (len(answered) >= 2) == (busy_s > 0) and sim.now >= busy_s


def test_a_count_refused_with_error_for_good_names_the_refusal_and_the_vehicles_words() -> None:
    sim = Sim()
    handle = sim.vehicle.handle

    def always_busy(msg, now: float) -> None:
        if msg.get_type() == "MISSION_COUNT":
            sim.vehicle._ack(mav.MAV_MISSION_ERROR, 0)
            sim.vehicle.send(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_CRITICAL,
                                                            b"WPM: IGN MISSION_COUNT: Busy", 0, 0))
            return
        handle(msg, now)

    sim.vehicle.handle = always_busy
    with pytest.raises(MissionRejected, match="IGN MISSION_COUNT: Busy") as info:
        upload(sim, waypoints(5))
    assert info.value.result == mav.MAV_MISSION_ERROR and sim.vehicle.stored[0] == []


@pytest.mark.parametrize("bursts", [False, True])
def test_an_upload_the_px4_dropped_on_its_timeout_is_started_again_and_completes(bursts: bool) -> None:
    # The real PX4 SITL at speed-up 10 drops an upload 0.5 s of wall time after its last item
    # ("Operation timeout", no ACK) and answers each later item with ERROR ("IGN MISSION_ITEM: No
    # transfer"); it keeps its old plan. Forty items in a row lost: the transfer is dropped, and the
    # client must start it again (not report ERROR), and end with the whole new mission.
    sim = Sim(seed=1, up=LinkFaults(latency_s=0.002), down=LinkFaults(latency_s=0.002))
    sim.vehicle.item_timeout_s, sim.vehicle.protocol_timeout_s = 0.025, 0.5
    sim.vehicle.stored[0] = waypoints(4)
    blackout: list[float] = []  # every item we send in the 0.65 s from the first of seq >= 10 is lost

    def lost(msg) -> bool:
        if msg.get_type() != "MISSION_ITEM_INT":
            return False
        if not blackout and msg.seq >= 10:
            blackout.append(sim.now)
        return bool(blackout) and sim.now < blackout[0] + 0.65

    def send(msg) -> None:
        if not lost(msg):
            sim.gcs_send(msg)

    def send_many(msgs) -> None:
        sim.gcs_send_many([m for m in msgs if not lost(m)])

    client = MissionClient.on(send, sim.run, send_many=send_many, sleep=lambda s: None, **sim.kw())
    client.upload_bursts = bursts
    items = waypoints(60)
    client.upload_items(items)
    assert sim.vehicle.dropped_uploads >= 1
    assert sim.vehicle.stored[0] == items
