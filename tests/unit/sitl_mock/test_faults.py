"""Seeded fault lines: rates come out as configured, runs repeat from the seed, specs parse strictly."""

from __future__ import annotations

import pytest

from sitl_mock.faults import DirectionFaults, FaultConfig, FaultLine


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
