"""What `pip install .` ships: every subpackage and the scenario files."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_subpackage_is_listed_for_installation() -> None:
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    on_disk = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for top in ("uavnav", "sitl_mock")
        for init in (ROOT / top).rglob("__init__.py")
    }
    assert on_disk - listed == set(), "add these to [tool.setuptools] packages in pyproject.toml"


def test_scenarios_ship_as_package_data() -> None:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert cfg["package-dir"]["uavnav.missions"] == "missions"
    assert "*.toml" in cfg["package-data"]["uavnav.missions"]
    assert (ROOT / "missions" / "search_and_capture.toml").is_file()


# ------------------------------------------------------------------------------ CLI start-up
HEAVY = ("numpy", "scipy", "matplotlib", "pymavlink", "mavsdk", "logging", "uavnav.world", "uavnav.planning",
         "uavnav.link", "uavnav.mission", "uavnav.runner")

_PROBE = """
import json, sys
from uavnav.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(sys.modules)), file=sys.stderr)
"""


def _modules_after(*argv: str) -> set[str]:
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _PROBE, *argv], cwd=ROOT, capture_output=True, text=True,
                         check=True, timeout=60)
    return set(json.loads(out.stderr.strip().splitlines()[-1]))


def _heavy(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if any(m == h or m.startswith(h + ".") for h in HEAVY))


def test_version_and_help_import_nothing_heavy() -> None:
    for flag in ("--version", "--help"):
        assert _heavy(_modules_after(flag)) == [], flag


def test_a_command_imports_only_its_own_area() -> None:
    mods = _modules_after("upload", "--help")
    assert "uavnav.cli.mission_cmds" in mods
    assert not {"uavnav.cli.world_cmds", "uavnav.cli.plan_cmds", "uavnav.cli.run_cmds"} & mods
    assert not [m for m in mods if m.split(".")[0] in ("numpy", "scipy", "matplotlib")]


def test_the_command_table_matches_what_each_module_registers() -> None:
    import argparse
    import importlib

    from uavnav.cli import COMMAND_MODULES, COMMANDS

    registered = []
    for module in COMMAND_MODULES:
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module).register(sub)
        registered += [(a.dest, module, a.help) for a in sub._choices_actions]
    assert registered == list(COMMANDS)


def test_every_command_has_working_help(capsys) -> None:
    import pytest

    from uavnav.cli import COMMANDS, main

    for name, _, _ in COMMANDS:
        with pytest.raises(SystemExit) as info:
            main([name, "--help"])
        assert info.value.code == 0, name
        assert f"usage: uavnav {name}" in capsys.readouterr().out


def test_version_starts_about_as_fast_as_python_itself() -> None:
    """A loose wall-time bound (the machine may be loaded): ``uavnav --version`` within 0.5 s of a bare
    ``python -c pass`` started the same way, each the best of three."""
    import subprocess
    import sys
    import time

    def best(cmd: list[str]) -> float:
        times = []
        for _ in range(3):
            t = time.perf_counter()
            subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True, timeout=60)
            times.append(time.perf_counter() - t)
        return min(times)

    bare = best([sys.executable, "-c", "pass"])
    ours = best([sys.executable, "-m", "uavnav", "--version"])
    assert ours < bare + 0.5, (ours, bare)


def test_the_test_install_has_no_gui_stack_for_mavproxy() -> None:
    """MAVProxy 1.8.75 made VTK and OpenCV (~850 MB) hard requirements; the `test` extra keeps a MAVProxy
    that declares none (docs/install.md) and adds what it imports undeclared."""
    from importlib.metadata import requires, version

    declared = " ".join(requires("MAVProxy") or []).lower()
    assert "vtk" not in declared and "opencv" not in declared, f"MAVProxy {version('MAVProxy')}: {declared}"
    assert version("future")
