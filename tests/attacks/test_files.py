"""Bad mission files (issue 15, "Mission files"): each is refused before the first byte is sent, with
exit 2 and one line naming the file, the item (WPL line and seq, or .plan JSON path), the field and what
was expected; nothing reaches the vehicle. ``BAD_FILES`` is also the corpus benchmarks/attack_corpus.py
replays through the real CLI against the mock.

The "vehicle" here is a UDP socket uavnav is pointed at: it must receive no datagram at all.
"""

from __future__ import annotations

import copy
import json
import math
import socket
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from uavnav.cli import main
from uavnav.errors import MissionFileError
from uavnav.mission.items import MissionItem, from_message, to_message
from uavnav.mission.validate import FLT_MAX, MISSION_FRAMES, check_semantics, mav_cmd_table, nan_params

C = mavlink
HOME = "0\t0\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.0\t1"
ROWS = [HOME,
        "1\t0\t3\t22\t0\t0\t0\tNaN\t47.3977420\t8.5455940\t15.0\t1",
        "2\t0\t3\t16\t0\t2\t0\tNaN\t47.3980000\t8.5460000\t20.0\t1",
        "3\t0\t3\t19\t10\t0\t0\t0\t47.3982000\t8.5462000\t20.0\t1",
        "4\t0\t2\t20\t0\t0\t0\t0\t0\t0\t0\t1"]
COLUMNS = ("INDEX", "CURRENT", "FRAME", "COMMAND", "PARAM1", "PARAM2", "PARAM3", "PARAM4", "LATITUDE",
           "LONGITUDE", "ALTITUDE", "AUTOCONTINUE")


@dataclass(frozen=True)
class BadFile:
    """One corpus entry: ``write(path)`` makes the file; the error line must contain ``fragments``.
    ``heavy`` entries (multi-megabyte files) run only in the benchmark."""

    name: str
    write: Callable[[Path], None]
    fragments: tuple[str, ...]
    heavy: bool = False


def _wpl(rows: list[str]) -> Callable[[Path], None]:
    return lambda p: p.write_text("QGC WPL 110\n" + "\n".join(rows) + "\n", encoding="utf-8")


def _cell(seq: int, column: str, value: str, *, seq_in_message: bool = True,
          heavy: bool = False) -> BadFile:
    rows = list(ROWS)
    cols = rows[seq].split("\t")
    cols[COLUMNS.index(column)] = value
    rows[seq] = "\t".join(cols)
    where = f"line {seq + 2} (seq {seq}) {column}" if seq_in_message else f"line {seq + 2}"
    slug = f"{column.lower()}_{value[:12]}_{seq}".replace(".", "p").replace("-", "m").replace("+", "")
    return BadFile(f"wpl_{slug}.waypoints", _wpl(rows), (where, column), heavy)


def _raw(name: str, text: str | bytes, *fragments: str) -> BadFile:
    def write(p: Path) -> None:
        (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)  # type: ignore[arg-type]
    return BadFile(name, write, fragments)


def _many_rows(n: int) -> Callable[[Path], None]:
    def write(p: Path) -> None:
        row = "\t0\t3\t16\t0\t0\t0\t0\t47.3980000\t8.5460000\t20.0\t1"
        with p.open("w") as f:
            f.write("QGC WPL 110\n" + HOME + "\n")
            f.writelines(f"{i}{row}\n" for i in range(1, n))
    return write


def _sparse(size: int) -> Callable[[Path], None]:
    def write(p: Path) -> None:
        with p.open("wb") as f:
            f.truncate(size)  # sparse: refused on its size before a byte is read
    return write


# --- .plan: QGC's layout (uavnav.mission.formats.qgc_plan), mutated one field at a time -----------------
def _plan_doc(firmware: int = C.MAV_AUTOPILOT_PX4) -> dict[str, Any]:
    def item(command: int, frame: int, params: list, jump_id: int) -> dict[str, Any]:
        return {"type": "SimpleItem", "autoContinue": True, "command": command, "doJumpId": jump_id,
                "frame": frame, "params": params}
    return {"fileType": "Plan", "version": 1, "groundStation": "attack",
            "mission": {"version": 2, "firmwareType": firmware, "vehicleType": 2, "cruiseSpeed": 15,
                        "hoverSpeed": 5, "plannedHomePosition": [47.397742, 8.545594, 488.0],
                        "items": [item(22, 3, [0, 0, 0, None, 47.397742, 8.545594, 15], 1),
                                  item(16, 3, [0, 2, 0, None, 47.398, 8.546, 20], 2),
                                  item(19, 3, [10, 0, 0, 0, 47.3982, 8.5462, 20], 3),
                                  item(20, 2, [0, 0, 0, 0, 0, 0, 0], 4)]},
            "geoFence": {"version": 2, "polygons": [], "circles": [
                {"circle": {"center": [47.3977, 8.5455], "radius": 100.0}, "inclusion": True, "version": 1}]},
            "rallyPoints": {"version": 2, "points": [[47.3979, 8.5457, 30.0]]}}


def _plan(name: str, mutate: Callable[[dict], Any], *fragments: str, firmware: int = C.MAV_AUTOPILOT_PX4,
          heavy: bool = False) -> BadFile:
    doc = _plan_doc(firmware)
    mutate(doc)
    text = json.dumps(doc, allow_nan=True)
    return BadFile(f"plan_{name}.plan", lambda p: p.write_text(text), fragments, heavy)


def _set(path: str, value: Any) -> Callable[[dict], None]:
    """``_set("mission.items[1].params[6]", 1e39)``."""
    def mutate(doc: dict) -> None:
        keys = [k for part in path.split(".") for k in part.replace("]", "").split("[")]
        obj: Any = doc
        for k in keys[:-1]:
            obj = obj[int(k)] if isinstance(obj, list) else obj[k]
        last = keys[-1]
        obj[int(last) if isinstance(obj, list) else last] = value
    return mutate


def _plan_text(name: str, text: str, *fragments: str) -> BadFile:
    return BadFile(f"plan_{name}.plan", lambda p: p.write_text(text), fragments)


def _deep(n: int) -> str:
    return '{"fileType": "Plan", "version": 1, "mission": ' + "[" * n + "]" * n + "}"


def _items(n: int) -> Callable[[dict], None]:
    def mutate(doc: dict) -> None:
        one = doc["mission"]["items"][1]
        doc["mission"]["items"] = [{**copy.deepcopy(one), "doJumpId": i + 1} for i in range(n)]
    return mutate


_AP = C.MAV_AUTOPILOT_ARDUPILOTMEGA
_BIG = "1" * 400

BAD_FILES: list[BadFile] = [
    # wire types: beyond uint16 / uint8 / float32 (struct.error / OverflowError tracebacks before)
    _cell(2, "COMMAND", "70000"), _cell(2, "COMMAND", "-1"), _cell(0, "COMMAND", "65536"),
    _cell(2, "FRAME", "300"), _cell(0, "FRAME", "-1"), _cell(2, "AUTOCONTINUE", "300"),
    _cell(0, "AUTOCONTINUE", "256"), _cell(2, "CURRENT", "256"),
    _cell(2, "ALTITUDE", "1e39"), _cell(0, "ALTITUDE", "-1e39"), _cell(2, "PARAM1", "1e39"),
    _cell(2, "PARAM2", "-3.5e38"), _cell(3, "PARAM3", "1e300"),
    # MAVLink meaning: unknown command / frame, NaN / inf where the command gives them no meaning
    _cell(2, "COMMAND", "9999"), _cell(0, "COMMAND", "9999"), _cell(2, "FRAME", "99"),
    _cell(2, "FRAME", "12"), _cell(2, "FRAME", "13"), _cell(2, "AUTOCONTINUE", "7"),
    _cell(2, "CURRENT", "5"), _cell(2, "ALTITUDE", "NaN"), _cell(2, "ALTITUDE", "inf"),
    _cell(0, "ALTITUDE", "-inf"), _cell(1, "ALTITUDE", "nan"), _cell(2, "PARAM1", "NaN"),
    _cell(2, "PARAM1", "inf"), _cell(2, "PARAM2", "NaN"), _cell(2, "PARAM4", "inf"),
    _cell(3, "PARAM1", "inf"), _cell(3, "PARAM1", "NaN"), _cell(4, "PARAM1", "NaN"),
    _cell(2, "PARAM1", "-5"), _cell(3, "PARAM1", "-1"),
    _cell(2, "LATITUDE", "91", seq_in_message=False), _cell(2, "LONGITUDE", "-181", seq_in_message=False),
    _cell(2, "LATITUDE", "nan", seq_in_message=False), _cell(0, "LATITUDE", "1e30", seq_in_message=False),
    # plausibility (--allow-implausible overrides)
    _cell(2, "ALTITUDE", "1e9"), _cell(2, "ALTITUDE", "-1e9"), _cell(2, "ALTITUDE", "10001"),
    _cell(2, "PARAM1", "1e9"), _cell(3, "PARAM1", "1e6"), _cell(2, "PARAM2", "1e7"),
    _cell(3, "PARAM3", "-50000"),
    # text that is not a WPL row
    _cell(2, "INDEX", "7", seq_in_message=False), _cell(2, "COMMAND", _BIG, seq_in_message=False),
    _cell(2, "INDEX", _BIG, seq_in_message=False), _cell(2, "FRAME", "3.5", seq_in_message=False),
    _cell(2, "PARAM1", "one", seq_in_message=False),
    _raw("wpl_11_columns.waypoints", "QGC WPL 110\n" + HOME.rsplit("\t", 1)[0] + "\n", "line 2", "columns"),
    _raw("wpl_13_columns.waypoints", "QGC WPL 110\n" + HOME + "\t1\n", "line 2", "columns"),
    _raw("wpl_header.waypoints", "QGC WPL 100\n" + HOME + "\n", "line 1", "header"),
    _raw("wpl_empty.waypoints", "", "line 1", "header"),
    _raw("wpl_binary.waypoints", b"QGC WPL 110\n\xff\xfe\x00garbage\n", "wpl_binary.waypoints: ", "UTF-8"),
    _raw("wpl_jump_out.waypoints", "QGC WPL 110\n" + "\n".join(
        [*ROWS[:4], "4\t0\t2\t177\t99\t1\t0\t0\t0\t0\t0\t1"]) + "\n", "line 6 (seq 4) PARAM1", "DO_JUMP"),
    _raw("wpl_jump_nan.waypoints", "QGC WPL 110\n" + "\n".join(
        [*ROWS[:4], "4\t0\t2\t177\tNaN\t1\t0\t0\t0\t0\t0\t1"]) + "\n", "line 6 (seq 4) PARAM1"),
    BadFile("wpl_65536_items.waypoints", _many_rows(65_536), ("line 65537", "65,535"), heavy=True),
    BadFile("wpl_70000_items.waypoints", _many_rows(70_000), ("line 65537", "65,535"), heavy=True),
    BadFile("wpl_250000_items.waypoints", _many_rows(250_000), ("line 65537", "65,535"), heavy=True),
    BadFile("wpl_huge.waypoints", _sparse(40 * 1024**2), ("wpl_huge.waypoints: is", "33,554,432 bytes")),
    # .plan: wire types
    _plan("command_70000", _set("mission.items[1].command", 70000), "mission.items[1].command"),
    _plan("command_m1", _set("mission.items[0].command", -1), "mission.items[0].command"),
    _plan("frame_300", _set("mission.items[1].frame", 300), "mission.items[1].frame"),
    _plan("alt_1e39", _set("mission.items[1].params[6]", 1e39), "mission.items[1].params[6]"),
    _plan("param_1e39", _set("mission.items[2].params[0]", 1e39), "mission.items[2].params[0]"),
    _plan("home_alt_1e39", _set("mission.plannedHomePosition[2]", 1e39), "mission.plannedHomePosition[2]",
          firmware=_AP),
    _plan("fence_radius_1e39", _set("geoFence.circles[0].circle.radius", 1e39), "geoFence.circles[0]"),
    _plan("rally_alt_1e39", _set("rallyPoints.points[0][2]", 1e39), "rallyPoints.points[0][2]"),
    _plan("items_65536", _items(65_536), "mission.items", "65,535", heavy=True),
    # .plan: meaning
    _plan("command_9999", _set("mission.items[1].command", 9999), "mission.items[1].command", "9999"),
    _plan("frame_99", _set("mission.items[1].frame", 99), "mission.items[1].frame"),
    _plan("alt_null_nav", _set("mission.items[1].params[6]", None), "mission.items[1].params[6]"),
    _plan("hold_null", _set("mission.items[1].params[0]", None), "mission.items[1].params[0]"),
    _plan("loiter_time_null", _set("mission.items[2].params[0]", None), "mission.items[2].params[0]"),
    _plan("hold_negative", _set("mission.items[1].params[0]", -1), "mission.items[1].params[0]"),
    _plan("lat_91", _set("mission.items[1].params[4]", 91.0), "mission.items[1].params[4]"),
    _plan("home_lat_91", _set("mission.plannedHomePosition[0]", 91.0), "mission.plannedHomePosition[0]",
          firmware=_AP),
    _plan("fence_radius_negative", _set("geoFence.circles[0].circle.radius", -1.0), "radius"),
    _plan("autocontinue_7", _set("mission.items[1].autoContinue", 7), "mission.items[1].autoContinue"),
    # .plan: plausibility
    _plan("alt_1e9", _set("mission.items[1].params[6]", 1e9), "mission.items[1].params[6]", "implausible"),
    _plan("alt_m1e9", _set("mission.items[1].params[6]", -1e9), "mission.items[1].params[6]"),
    _plan("hold_inf_as_1e30", _set("mission.items[1].params[0]", 1e30), "mission.items[1].params[0]"),
    _plan("loiter_time_1e6", _set("mission.items[2].params[0]", 1e6), "mission.items[2].params[0]"),
    _plan("fence_radius_1e7", _set("geoFence.circles[0].circle.radius", 1e7), "geoFence.circles[0]"),
    _plan("rally_alt_1e6", _set("rallyPoints.points[0][2]", 1e6), "rallyPoints.points[0][2]"),
    # .plan: documents that are not .plan files, or that attack the parser
    _plan_text("deep_200000", _deep(200_000), "nested 200001 levels", "line 1"),
    _plan_text("deep_40", _deep(40), "nested", "at most 32"),
    _plan_text("int_400_digits", json.dumps(_plan_doc()).replace('"command": 16', f'"command": {_BIG}'),
               "400-digit integer"),
    _plan_text("float_1e400", json.dumps(_plan_doc()).replace('"hoverSpeed": 5', '"hoverSpeed": 1e400'),
               "mission.hoverSpeed"),
    _plan_text("nan_token", json.dumps(_plan_doc()).replace('"hoverSpeed": 5', '"hoverSpeed": NaN'),
               "NaN is not JSON"),
    _plan_text("infinity_token", json.dumps(_plan_doc()).replace('"hoverSpeed": 5', '"hoverSpeed": Infinity'),
               "Infinity is not JSON"),
    _plan_text("not_json", "{'fileType': 'Plan'}", "line 1 column 2", "not valid JSON"),
    _plan_text("truncated", json.dumps(_plan_doc())[:200], "not valid JSON"),
    _plan("filetype", _set("fileType", "Mission"), "fileType"),
    _plan("version", _set("mission.version", 1), "mission.version"),
    _plan("items_object", _set("mission.items", {}), "mission.items"),
    _plan("complex_item", _set("mission.items[1].type", "ComplexItem"), "mission.items[1].type"),
    _plan("params_6", _set("mission.items[1].params", [0, 0, 0, 0, 47.4, 8.5]), "mission.items[1].params"),
    _plan("jump_target", _set("mission.items[3]", {"type": "SimpleItem", "autoContinue": True, "command": 177,
                                                   "doJumpId": 4, "frame": 2,
                                                   "params": [99, 1, 0, 0, 0, 0, 0]}), "mission.items[3]"),
    BadFile("plan_huge.plan", _sparse(80 * 1024**2), ("plan_huge.plan: is", "67,108,864 bytes")),
    _raw("plan_binary.plan", b"\xff\xfe{}", "plan_binary.plan: ", "UTF-8"),
]


def _ids() -> list[str]:
    return [b.name for b in BAD_FILES]


assert len({b.name for b in BAD_FILES}) == len(BAD_FILES), "corpus names must be unique"


@pytest.fixture
def vehicle_socket():
    """A UDP socket posing as the vehicle: uavnav must send it nothing."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    yield s
    s.close()


@pytest.mark.parametrize("bad", [b for b in BAD_FILES if not b.heavy], ids=lambda b: b.name)
def test_bad_file_exits_2_with_one_line_naming_it_and_sends_nothing(bad, tmp_path, vehicle_socket,
                                                                    capsys) -> None:
    path = tmp_path / bad.name
    bad.write(path)
    port = vehicle_socket.getsockname()[1]
    rc = main(["upload", str(path), "--connect", f"udpout:127.0.0.1:{port}", "--connect-timeout", "1"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert str(path) in lines[0], lines[0]
    for fragment in bad.fragments:
        assert fragment in lines[0], (fragment, lines[0])
    assert "expected" in lines[0]
    with pytest.raises(BlockingIOError):
        vehicle_socket.recv(65536)  # not one datagram reached the "vehicle"


def test_the_item_count_limit_is_the_wire_s(tmp_path, monkeypatch) -> None:
    """65,536 items (MISSION_COUNT is uint16) is refused at the line that is one too many; shown here
    with the limit lowered (the full-size files run in benchmarks/attack_corpus.py)."""
    from uavnav.mission import load_mission
    from uavnav.mission.formats import wpl
    from uavnav.mission.validate import MAX_ITEMS, check_wire_types

    with pytest.raises(MissionFileError, match="at most 65,535 items"):
        check_wire_types([MissionItem(seq=0, frame=2, command=20)] * (MAX_ITEMS + 1))
    monkeypatch.setattr(wpl, "MAX_ITEMS", 3)
    _many_rows(4)(tmp_path / "four.waypoints")
    with pytest.raises(MissionFileError, match=r"line 5: is item 4"):
        load_mission(tmp_path / "four.waypoints")
    _many_rows(3)(tmp_path / "three.waypoints")
    assert len(load_mission(tmp_path / "three.waypoints").items) == 3


def test_allow_implausible_overrides_only_plausibility(tmp_path) -> None:
    from uavnav.mission import load_mission

    implausible = _cell(2, "ALTITUDE", "1e9")
    meaningless = _cell(2, "ALTITUDE", "NaN")
    for bad in (implausible, meaningless):
        bad.write(tmp_path / bad.name)
    assert load_mission(tmp_path / implausible.name, allow_implausible=True).items[2].z == 1e9
    with pytest.raises(MissionFileError, match="ALTITUDE"):
        load_mission(tmp_path / meaningless.name, allow_implausible=True)


# --- properties of the validator -------------------------------------------------------------------
_COMMANDS = sorted(mav_cmd_table())
_f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
_any_float = st.one_of(_f32, st.floats(), st.sampled_from([math.nan, math.inf, -math.inf, 1e39, -1e39,
                                                          FLT_MAX, 3.5e38]))
_any_int = st.one_of(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**40), 2**40))


_FIELDS = ("command", "frame", "current", "autocontinue", "param1", "param2", "param3", "param4",
           "x", "y", "z")


@st.composite
def _items(draw: st.DrawFn) -> list[MissionItem]:
    """Items at the edge of validity: each is valid in every field, or in all but one, which holds any
    value of its Python type (beyond the wire's range, NaN, inf, an unknown enum value)."""
    out = []
    for seq in range(draw(st.integers(1, 3))):
        command = draw(st.sampled_from(_COMMANDS))
        nan_ok = nan_params(command)
        f: dict[str, Any] = {
            "command": command, "frame": draw(st.sampled_from(sorted(MISSION_FRAMES))),
            "current": draw(st.integers(0, 1)), "autocontinue": draw(st.integers(0, 1)),
            "x": draw(st.integers(-900_000_000, 900_000_000)),
            "y": draw(st.integers(-1_800_000_000, 1_800_000_000)),
            "z": draw(_f32)}
        for k in range(1, 5):
            f[f"param{k}"] = draw(st.one_of(_f32, st.just(math.nan)) if k in nan_ok else _f32)
        broken = draw(st.sampled_from((None, None, None, *_FIELDS)))
        if broken in ("command", "frame", "current", "autocontinue", "x", "y"):
            f[broken] = draw(_any_int | st.integers(-1, 70_000))
        elif broken is not None:
            f[broken] = draw(_any_float)
        out.append(MissionItem(seq=seq, **f))
    return out


def _as_f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_items())
def test_anything_that_validates_packs_and_unpacks_unchanged_and_the_rest_is_one_clean_error(items) -> None:
    try:
        check_semantics(items, source="prop")
    except MissionFileError as exc:
        assert "prop: " in str(exc) and "expected" in str(exc) and "\n" not in str(exc)
        return
    codec = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    for it in items:
        buf = to_message(it, 1, 1).pack(codec)  # never struct.error / OverflowError
        back = from_message(mavlink.MAVLink(None).decode(bytearray(buf)))
        assert (back.seq, back.frame, back.command, back.current, back.autocontinue, back.x, back.y,
                back.mission_type) == (it.seq, it.frame, it.command, it.current, it.autocontinue, it.x, it.y,
                                       it.mission_type)
        for a, b in zip((*it.params(), it.z), (*back.params(), back.z), strict=True):
            # float32 rounding is the only change: no value turns into inf, NaN only where it was NaN
            assert (math.isnan(a) and math.isnan(b)) or b == _as_f32(a)
        assert math.isfinite(back.z)
