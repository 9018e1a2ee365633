"""LinkVehicle.upload_mission tries a transfer again when the vehicle answered it with the generic
MAV_MISSION_ERROR (it then still holds its old mission), and never for any other refusal; its
start_mission leaves asking again after a DENIED to Vehicle.start_mission, with the runner's bound."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from uavnav.errors import MissionRejected
from uavnav.mission import Flavour, Mission
from uavnav.runner.link_vehicle import LinkVehicle


class _Vehicle:
    """Just what LinkVehicle touches, with an upload that fails with ``results`` first."""

    def __init__(self, results: list[int]) -> None:
        self.results = list(results)
        self.uploads = 0
        self.requests = None
        self.identity = SimpleNamespace(system_id=1)
        self.conn = SimpleNamespace(subscribe=lambda *a, **k: None, closed=False, url="fake")
        self.flavour = Flavour.PX4

    def command_result(self, *a: Any, **k: Any) -> int:
        return mav.MAV_RESULT_ACCEPTED

    def upload_mission(self, mission: Mission, *, verify: bool) -> Any:
        self.uploads += 1
        if self.results:
            raise MissionRejected(self.results.pop(0), 0)
        return SimpleNamespace(verified=True, counts={mav.MAV_MISSION_TYPE_MISSION: 4})


def test_a_generic_error_is_tried_again_until_it_takes() -> None:
    v = _Vehicle([mav.MAV_MISSION_ERROR, mav.MAV_MISSION_ERROR])
    st = LinkVehicle(v).upload_mission(Mission(items=[], flavour=Flavour.PX4))   # type: ignore[arg-type]
    assert v.uploads == 3 and st.items == 4


def test_a_persistent_generic_error_fails_after_the_last_try() -> None:
    v = _Vehicle([mav.MAV_MISSION_ERROR] * 5)
    with pytest.raises(MissionRejected):
        LinkVehicle(v).upload_mission(Mission(items=[], flavour=Flavour.PX4))   # type: ignore[arg-type]
    assert v.uploads == LinkVehicle.TRANSIENT_REJECT_TRIES


def test_a_specific_refusal_is_not_tried_again() -> None:
    v = _Vehicle([mav.MAV_MISSION_NO_SPACE])
    with pytest.raises(MissionRejected):
        LinkVehicle(v).upload_mission(Mission(items=[], flavour=Flavour.PX4))   # type: ignore[arg-type]
    assert v.uploads == 1


class _Starter(_Vehicle):
    """Records how LinkVehicle asks the vehicle to start (the asking again is Vehicle.start_mission's)."""

    def __init__(self) -> None:
        super().__init__([])
        self.calls: list[dict[str, Any]] = []

    def start_mission(self, **kw: Any) -> None:
        self.calls.append(kw)


def test_mission_start_is_asked_again_for_the_runners_bound_in_its_time() -> None:
    v = _Starter()
    lv = LinkVehicle(v)   # type: ignore[arg-type]
    lv.start_retry_wall_s = 0.5
    lv.start_mission()
    [kw] = v.calls
    assert kw["retry_s"] == 0.5 and kw["pause"] == lv._pause
