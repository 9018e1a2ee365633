"""One run end to end: the vehicle (the bundled mock, in lockstep by default or free-running at a
speed-up, or ``--connect URL``), the loop, and the outputs. This is what ``uavnav run`` and ``uavnav
demo`` call.

In lockstep (sitl_mock.clock) the mock's time passes only when the loop steps it, and planning and
uploading take the modelled time of uavnav.runner.latency, so a scenario, a seed and the options
determine the whole run. With ``connect`` the loop runs on the vehicle's own clock.

The mock is started with its home on the scenario's start cell (on the ground) and stopped by PID when the
run ends, whatever the outcome; ``record`` asks it for its own record of the true flight (JSON lines).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavnav.errors import LinkError
from uavnav.runner.loop import Progress, RunOptions, RunResult, SearchAndCapture
from uavnav.runner.replay import SCHEMA_VERSION, portable_source, replay_fields
from uavnav.runner.report import build_report, exit_code_for, write_outputs
from uavnav.world import Scenario

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SessionOutcome:
    exit_code: int
    report: dict[str, Any]
    result: RunResult | None


def mock_home(scenario: Scenario) -> tuple[float, float, float]:
    """(lat, lon, alt AMSL) of the ground point under the scenario's start cell."""
    start = scenario.grid.cell_to_enu(scenario.uav.start_cell)
    lat, lon, alt = scenario.grid.origin.to_geodetic(np.array([start[0], start[1], 0.0]))
    return float(lat), float(lon), float(alt)


def run_session(scenario: Scenario, *, connect: str | None = None, speedup: float = 10.0,
                options: RunOptions | None = None, out_dir: Path | None = None,
                progress: Callable[[Progress], None] | None = None, record: Path | None = None,
                picture: bool = True, on_mock: Callable[[Any], None] | None = None,
                connect_timeout_s: float = 10.0, lockstep: bool | None = None) -> SessionOutcome:
    """Run the loop once and write the outputs; never raises for a run-time failure (it is reported).

    ``lockstep`` (default: with the bundled mock, i.e. without ``connect``) steps the mock's clock from
    the loop; ``speedup`` is then unused.
    """
    from uavnav.runner.link_vehicle import LinkVehicle

    opt = options or RunOptions()
    lockstep = connect is None if lockstep is None else lockstep
    mock = None
    vehicle = None
    url = connect
    effective_speedup = speedup if connect is None and not lockstep else 1.0
    # the clock the run went by: lockstep (the loop steps the mock), the free-running mock at its
    # nominal speed-up, or the external vehicle's own
    vehicle_info: dict[str, Any] = {
        "url": url, "flavour": opt.flavour, "bundled_mock": connect is None,
        "clock": "lockstep" if lockstep else "free-running" if connect is None else "vehicle",
        "nominal_speedup": effective_speedup if connect is None and not lockstep else None}
    try:
        if connect is None:
            from sitl_mock.process import MockStartError, start_mock

            try:
                mock = start_mock(flavor=opt.flavour, speedup=speedup, home=mock_home(scenario),
                                  record=str(record) if record else None,
                                  extra_args=["--lockstep"] if lockstep else None,
                                  ready_timeout_s=60.0)   # its start took > 15 s at load average 15
            except MockStartError as exc:
                raise LinkError(f"could not start the bundled SITL mock: {exc}") from exc
            url = mock.gcs_url
            if on_mock is not None:
                on_mock(mock)
        assert url is not None
        # the bundled mock is watched by its process; its heartbeats, on a starved machine (load 20 on
        # 2 cores), came more than 3 s apart, so they bound only an external vehicle's silence tightly
        vehicle = LinkVehicle.connect(url, speedup=effective_speedup, speed_m_s=scenario.uav.speed_m_s,
                                      timeout_s=connect_timeout_s, lockstep=lockstep,
                                      lockstep_step_s=opt.tick_s,
                                      heartbeat_timeout_s=3.0 if mock is None else 30.0,
                                      peer_alive=None if mock is None else mock.alive)
        if connect is not None:
            opt = _with_flavour(opt, vehicle.v.flavour)
        runner = SearchAndCapture(scenario, vehicle, opt, progress=progress)
        result = runner.run()
        algorithm = runner.planner.algorithm
        seed = runner.seed
    except (LinkError, KeyboardInterrupt) as exc:     # before the loop ran: nothing flew
        lost = isinstance(exc, LinkError)
        status = "link_lost" if lost else "interrupted"
        report = {"schema_version": SCHEMA_VERSION, "status": status, "exit_code": exit_code_for(status),
                  "message": f"no vehicle: {exc}" if lost else "interrupted before the run started",
                  "scenario": scenario.name, "source": portable_source(scenario.source),
                  "vehicle": vehicle_info, "targets": [], "totals": {}, "events": []}
        _write_bare(report, out_dir)
        return SessionOutcome(report["exit_code"], report, None)
    finally:
        if vehicle is not None:
            with contextlib.suppress(Exception):
                vehicle.close()
        if mock is not None:
            mock.stop()
    # the vehicle's clock at the run's t = 0: world time t is its time_boot t + this (a record of the
    # vehicle's own, such as the mock's --record, lines up with the run's events and obstacles by it)
    vehicle_info.update(url=url, flavour=opt.flavour, time_boot_s_at_t0=round(runner.state.t_boot0, 3))
    report = build_report(result, scenario_name=scenario.name, source=scenario.source, seed=seed,
                          algorithm=algorithm, vehicle=vehicle_info,
                          replay=replay_fields(scenario, opt, seed, algorithm))
    if out_dir is not None:
        report = write_outputs(result, report, out_dir, picture=picture)
    return SessionOutcome(exit_code_for(result.status), report, result)


def _with_flavour(opt: RunOptions, flavour: str) -> RunOptions:
    import dataclasses

    return dataclasses.replace(opt, flavour=flavour)


def _write_bare(report: dict[str, Any], out_dir: Path | None) -> None:
    if out_dir is None:
        return
    import json

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps({**report, "files": {"report": "report.json"}},
                                                    indent=2) + "\n")
