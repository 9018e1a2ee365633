"""Replays: what report.json must hold to run the same run again, and reading it back.

In lockstep (sitl_mock.clock) a run is a function of the scenario, the seed and the options, so a report
that names them replays exactly: ``uavnav run --replay report.json`` loads the scenario from
``source``, checks it against ``scenario_sha256`` (a hash of the scenario's content, not of the file's
bytes: comments and key order do not matter), and runs with the recorded ``options`` (the seed and the
planner resolved). A report from another uavnav version still replays, with a warning: a changed loop
may fly differently.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any

from uavnav import __version__
from uavnav.errors import ConfigError
from uavnav.runner.latency import LatencyModel
from uavnav.runner.options import RunOptions
from uavnav.world import Scenario

log = logging.getLogger(__name__)

SCHEMA_VERSION = 2


def scenario_sha256(scenario: Scenario) -> str:
    """SHA-256 of the scenario's content (every field but ``source``), as canonical JSON."""
    doc = dataclasses.asdict(dataclasses.replace(scenario, source=""))
    text = json.dumps(doc, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def portable_source(source: str) -> str:
    """The scenario's source as a report can name it on any machine: a shipped scenario by its name,
    a file under the working directory by its relative path, anything else as given."""
    from uavnav.world.scenario import MISSIONS_DIR

    p = Path(source)
    if not p.exists():
        return source
    try:
        if p.resolve().parent == Path(MISSIONS_DIR).resolve():
            return p.stem
    except OSError:
        pass
    rel = os.path.relpath(p.resolve(), Path.cwd())
    return source if rel.startswith("..") else rel


def replay_fields(scenario: Scenario, opt: RunOptions, seed: int, algorithm: str) -> dict[str, Any]:
    """The report's replay keys: the version, the scenario's hash and the resolved options."""
    resolved = dataclasses.replace(opt, seed=seed, algorithm=algorithm)
    return {"uavnav_version": __version__, "scenario_sha256": scenario_sha256(scenario),
            "options": dataclasses.asdict(resolved)}


def options_from(doc: dict[str, Any], source: str = "report.json") -> RunOptions:
    """RunOptions from a report's ``options`` (ConfigError naming the field if it does not fit)."""
    if not isinstance(doc, dict):
        raise ConfigError("not an object", source=source, field="options", expected="RunOptions fields")
    names = {f.name for f in dataclasses.fields(RunOptions)}
    unknown = sorted(set(doc) - names)
    if unknown:
        raise ConfigError(f"unknown option {unknown[0]!r}", source=source, field=f"options.{unknown[0]}",
                          expected="a RunOptions field of this uavnav version")
    kw = dict(doc)
    if isinstance(kw.get("latency"), dict):
        try:
            kw["latency"] = LatencyModel(**kw["latency"])
        except TypeError as exc:
            raise ConfigError(str(exc), source=source, field="options.latency",
                              expected="LatencyModel fields") from None
    return RunOptions(**kw)


def load_replay(path: Path) -> tuple[Scenario, RunOptions, dict[str, Any]]:
    """Read a report for a replay; -> (scenario, options, the report). ConfigError on anything that
    does not fit (one line: file, field, what was expected)."""
    from uavnav.world.scenario import load_scenario, resolve_scenario_path

    src = str(path)
    try:
        rep = json.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc.strerror or exc}", source=src, field="<file>",
                          expected="a report.json written by uavnav run") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not JSON ({exc.msg} at line {exc.lineno})", source=src, field="<file>",
                          expected="a report.json written by uavnav run") from None
    if not isinstance(rep, dict) or rep.get("schema_version") != SCHEMA_VERSION:
        raise ConfigError(f"schema_version {rep.get('schema_version') if isinstance(rep, dict) else None}",
                          source=src, field="schema_version",
                          expected=f"{SCHEMA_VERSION} (a report of a run that can be replayed)")
    for key in ("source", "scenario_sha256", "options"):
        if key not in rep:
            raise ConfigError("missing", source=src, field=key, expected="the report of a whole run")
    if str(rep["source"]).startswith("<"):
        raise ConfigError(f"the scenario was not read from a file ({rep['source']})", source=src,
                          field="source", expected="a scenario file or shipped name to load")
    scenario = load_scenario(resolve_scenario_path(rep["source"]))
    got = scenario_sha256(scenario)
    if got != rep["scenario_sha256"]:
        raise ConfigError(f"{rep['source']} has changed since the run (sha256 {got[:12]}…, the report "
                          f"has {str(rep['scenario_sha256'])[:12]}…)", source=src, field="scenario_sha256",
                          expected="the scenario the run used")
    if rep.get("uavnav_version") != __version__:
        log.warning("the report is from uavnav %s, this is %s: the replay may fly differently",
                    rep.get("uavnav_version"), __version__)
    return scenario, options_from(rep["options"], src), rep


def same_run(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The report keys in which two runs differ (what a replay must reproduce); [] when identical."""
    keys = ("status", "message", "seed", "algorithm", "sim_time_s", "targets", "totals", "given_up", "events")
    return [k for k in keys if json.dumps(a.get(k), sort_keys=True) != json.dumps(b.get(k), sort_keys=True)]
