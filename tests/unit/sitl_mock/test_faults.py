"""Seeded fault lines: rates come out as configured, runs repeat from the seed, specs parse strictly."""

from __future__ import annotations

import itertools

import pytest

from sitl_mock.faults import DirectionFaults, FaultConfig, FaultLine
from sitl_mock.params import ParamTable


def _run(rates: DirectionFaults, n: int = 20000, seed: int = 3) -> tuple[list[int], FaultLine]:
    line = FaultLine(rates, seed)
    out: list[int] = []
    for i in range(n):
        out += line.push(i, "MISSION_ITEM_INT", now_s=i * 0.001)
        out += line.due(i * 0.001)
    out += line.due(1e9)
    return out, line


@pytest.mark.parametrize("kind", ["drop", "dup", "delay", "reorder"])
def test_rate_is_observed(kind):
    out, line = _run(DirectionFaults(**{kind: 0.1}))
    counted = {
        "drop": line.stats.dropped,
        "dup": line.stats.duplicated,
        "delay": line.stats.delayed,
        "reorder": line.stats.reordered,
    }[kind]
    assert abs(counted / 20000 - 0.1) < 0.01
    if kind == "drop":
        assert abs((20000 - len(out)) / 20000 - 0.1) < 0.01
    if kind == "dup":
        assert abs((len(out) - 20000) / 20000 - 0.1) < 0.01
    if kind in ("delay", "reorder"):
        assert sorted(out) == list(range(20000))  # nothing lost ...
        assert out != sorted(out)  # ... but not in order


def test_same_seed_same_faults():
    a, _ = _run(DirectionFaults(drop=0.2, dup=0.1, reorder=0.1), seed=9)
    b, _ = _run(DirectionFaults(drop=0.2, dup=0.1, reorder=0.1), seed=9)
    c, _ = _run(DirectionFaults(drop=0.2, dup=0.1, reorder=0.1), seed=10)
    assert a == b and a != c


def test_message_filter():
    line = FaultLine(DirectionFaults(drop=1.0), 0, prefixes=("MISSION_",))
    assert line.push(1, "HEARTBEAT", 0.0) == [1]
    assert line.push(2, "MISSION_ACK", 0.0) == []


def test_spec_parsing():
    cfg = FaultConfig.parse(["out.drop=0.1,in.dup=0.2", "both.delay_ms=50", "seed=4", "msgs=MISSION_+PARAM"])
    assert cfg.outbound.drop == 0.1 and cfg.inbound.dup == 0.2 and cfg.inbound.delay_ms == 50
    assert cfg.seed == 4 and cfg.msg_prefixes == ("MISSION_", "PARAM")
    assert FaultConfig.parse(cfg.to_specs()) == cfg
    for bad in ("out.drop=2", "sideways.drop=0.1", "out.drop", "out.jitter=0.1"):
        with pytest.raises(ValueError, match="fault spec"):
            FaultConfig.parse([bad])


# ---------------------------------------------------------------- end to end, through a running mock
def _gcs_for(sitl_mock, **kw):
    from .gcs import Gcs

    mock = sitl_mock(flavor="px4", speedup=10, gps_delay_s=0.2, **kw)
    gcs = Gcs(mock.gcs_url)
    assert gcs.wait_heartbeat() is not None
    return mock, gcs


def _param_values(gcs, lists: int) -> list:
    got = []
    for _ in range(lists // 5):  # 5 lists (60 frames) at a time: well within the socket buffer
        for _ in range(5):
            gcs.mav.param_request_list_send(1, 1)
        while (m := gcs.recv("PARAM_VALUE", timeout=0.15)) is not None:
            got.append(m)
    return got


def test_outbound_drop_and_duplicate_rates_are_observed(sitl_mock):
    mock, gcs = _gcs_for(sitl_mock, faults=["out.drop=0.25", "out.dup=0.2", "seed=11", "msgs=PARAM_VALUE"])
    got = _param_values(gcs, 25)
    gcs.close()
    mock.stop()
    sent = 25 * len(ParamTable("px4", 1))  # every list sends the whole PX4 table
    seqs = [m.get_seq() for m in got]
    # a duplicate is the same frame twice in a row: the same MAVLink sequence number
    dups = sum(1 for a, b in itertools.pairwise(seqs) if a == b)
    stats = mock.stats["links"][0]["faults_out"]
    assert stats["dropped"] + stats["passed"] + stats["delayed"] + stats["reordered"] >= sent
    assert 0.15 < stats["dropped"] / sent < 0.35
    assert len(seqs) - dups == sent - stats["dropped"]  # every frame not dropped arrived
    assert dups == stats["duplicated"] and 0.1 < dups / (sent - stats["dropped"]) < 0.3


def test_inbound_drop_and_reorder(sitl_mock):
    mock, gcs = _gcs_for(
        sitl_mock, faults=["in.drop=0.5", "in.reorder=0.3", "seed=5", "msgs=PARAM_REQUEST_READ"]
    )
    order = []
    for group in range(10):
        for i in range(20):
            gcs.mav.param_request_read_send(1, 1, b"", (group * 20 + i) % 12)
        while (m := gcs.recv("PARAM_VALUE", timeout=0.1)) is not None:
            order.append(m.param_index)
    while (m := gcs.recv("PARAM_VALUE", timeout=0.7)) is not None:  # a reordered frame comes late
        order.append(m.param_index)
    gcs.close()
    mock.stop()
    stats = mock.stats["links"][0]["faults_in"]
    assert 70 < len(order) < 130 and len(order) == 200 - stats["dropped"]
    assert stats["reordered"] > 10


def test_upload_survives_inbound_mission_loss(sitl_mock):
    """30 % of MISSION_* frames to the vehicle lost: the vehicle's re-requests carry the upload."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from .gcs import offset, takeoff, wp

    mock, gcs = _gcs_for(sitl_mock, faults=["in.drop=0.3", "seed=2", "msgs=MISSION_"])
    assert gcs.wait_gps_home() is not None
    items = [takeoff(10)] + [wp(*offset(10 * i, 0), 10) for i in range(1, 12)]
    ack = None
    for _attempt in range(10):  # MISSION_COUNT itself may be lost: send it until asked for items
        gcs.mav.mission_count_send(1, 1, len(items), 0)
        req = gcs.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], timeout=0.6)
        if req is not None:
            break
    while req is not None and req.get_type() != "MISSION_ACK":
        gcs.send_item(req.seq, items[req.seq])
        req = gcs.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], timeout=2.0)
    ack = req
    assert ack is not None and ack.type == mavlink.MAV_MISSION_ACCEPTED
    gcs.close()
    mock.stop()
    assert mock.stats["links"][0]["faults_in"]["dropped"] >= 2
    assert mock.stats["mission"]["requests_sent"] > len(items)  # re-requests happened
