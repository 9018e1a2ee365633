"""The SITL fleet's layout, checked without firmware: homes on one launch pad, and bad arguments
refused with one line (exit 2) before anything starts."""

from __future__ import annotations

import itertools
from pathlib import Path

import pymap3d
import pytest

from uavnav import sitl_fleet
from uavnav.sitl_fleet import SitlFleet, homes


def test_homes_lie_on_a_line_spacing_apart() -> None:
    pad = homes(4, (47.397742, 8.545594, 488.0), 10.0)
    assert pad[0][:2] == (47.397742, 8.545594)
    for a, b in itertools.pairwise(pad):
        e, n, _ = pymap3d.geodetic2enu(b[0], b[1], b[2], a[0], a[1], a[2])
        assert e == pytest.approx(10.0, abs=0.02) and abs(n) < 0.02


@pytest.mark.parametrize(("argv", "says"), [
    (["--px4", "1", "--port", "14551"], "PX4 sends to 14550 only"),
    ([], "a fleet needs vehicles"),
    (["--arducopter", "1", "--speedup", "0"], "--speedup"),
    (["--arducopter", "1", "--home", "47.3,8.5"], "LAT,LON,ALT"),
    (["--arducopter", "1", "--arducopter-bin", "/nonexistent/arducopter"], "no ArduCopter SITL binary"),
])
def test_bad_arguments_exit_2_with_one_line(argv: list[str], says: str, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    fake = tmp_path / "arducopter"
    fake.write_text("")
    (tmp_path / "bin").mkdir()
    (tmp_path / "bin" / "px4").write_text("")
    monkeypatch.setenv(sitl_fleet.ARDUPILOT_ENV, str(fake))
    monkeypatch.setenv(sitl_fleet.PX4_ENV, str(tmp_path))
    assert sitl_fleet.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sitl_fleet: error:") and says in err and "\n" not in err


def test_a_fleet_without_the_firmware_it_needs_names_the_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(sitl_fleet.PX4_ENV, raising=False)
    with pytest.raises(ValueError, match=sitl_fleet.PX4_ENV):
        SitlFleet.from_env(px4=2)
