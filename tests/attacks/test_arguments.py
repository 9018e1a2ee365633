"""Bad scenarios and arguments (issue 15, "Scenarios and arguments"): unbounded work, allocations the
machine cannot hold, NaN weights, parser attacks and unwritable outputs are refused before any work
starts: exit 2, one line naming the file or argument and what was expected. ``PROBES`` is also the
corpus benchmarks/attack_corpus.py replays through the real CLI."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from uavnav.cli import main

BASE = """name = "probe"
seed = 1
time_budget_s = 600.0

[grid]
size_cells = [32, 32, 16]
cell_size_m = 2.0
origin = { lat_deg = 47.397742, lon_deg = 8.545594, alt_m = 488.0 }

[uav]
start_cell = [2, 2, 4]
speed_m_s = 8.0

[planner]
algorithm = "hgso"
k1 = 1.0
[planner.params]
population = 20
iterations = 10

[[targets]]
id = "T1"
kind = "static"
cell = [28, 28, 8]
"""


@dataclass(frozen=True)
class Probe:
    """``argv(tmp)`` is the uavnav command line (it may write files into ``tmp``); the one error line
    must contain ``fragments``. ``heavy`` probes (files of tens of MB) run only in the benchmark."""

    name: str
    argv: Callable[[Path], list[str]]
    fragments: tuple[str, ...]
    heavy: bool = False


def _scenario(name: str, edit: Callable[[str], str], *fragments: str, heavy: bool = False) -> Probe:
    def argv(tmp: Path) -> list[str]:
        path = tmp / f"{name}.toml"
        text = edit(BASE)
        (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)  # type: ignore[arg-type]
        return ["show", str(path)]
    return Probe(f"scenario_{name}", argv, (f"{name}.toml", *fragments), heavy)


def _sub(old: str, new: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, 1)
    return edit


def _append(extra: str) -> Callable[[str], str]:
    return lambda text: text + extra


def _targets(n: int) -> Callable[[str], str]:
    return _append("".join(f'\n[[targets]]\nid = "X{i}"\nkind = "static"\ncell = [20, 20, 8]\n'
                           for i in range(n)))


def _args(name: str, args: list[str], *fragments: str) -> Probe:
    return Probe(name, lambda tmp: [a.replace("{tmp}", str(tmp)) for a in args], fragments)


def _file_in(tmp: Path) -> str:
    (tmp / "regular").write_text("x")
    return str(tmp / "regular")


def _out(name: str, command: list[str], flag: str, target: str, *fragments: str) -> Probe:
    """``command`` with ``flag target``; target "{file}/x" is under a regular file, "{tmp}" a directory."""
    def argv(tmp: Path) -> list[str]:
        t = target.replace("{file}", _file_in(tmp)).replace("{tmp}", str(tmp))
        return [*command, flag, t]
    return Probe(name, argv, (flag, *fragments))


_PLAN = ["plan", "map1"]
_DL = ["download", "--connect", "udpout:127.0.0.1:9", "--connect-timeout", "1"]

PROBES: list[Probe] = [
    # scenario files: unbounded work and allocations
    _scenario("targets_1e6", _targets(1_000_000), "1,048,576 bytes", heavy=True),
    _scenario("targets_257", _targets(256), "targets", "at most 256"),
    _scenario("time_budget_1e300", _sub("time_budget_s = 600.0", "time_budget_s = 1e300"), "time_budget_s"),
    _scenario("time_budget_inf", _sub("time_budget_s = 600.0", "time_budget_s = inf"), "time_budget_s"),
    _scenario("time_budget_nan", _sub("time_budget_s = 600.0", "time_budget_s = nan"), "time_budget_s"),
    _scenario("time_budget_0", _sub("time_budget_s = 600.0", "time_budget_s = 0"), "time_budget_s"),
    _scenario("time_budget_1e5", _sub("time_budget_s = 600.0", "time_budget_s = 1e5"), "7200"),
    _scenario("dynamic_1e6", _append("\n[obstacles.dynamic]\ncount = 1000000\n"), "obstacles.dynamic.count"),
    _scenario("speed_1e300", _sub("speed_m_s = 8.0", "speed_m_s = 1e300"), "uav.speed_m_s"),
    _scenario("cell_size_1e300", _sub("cell_size_m = 2.0", "cell_size_m = 1e300"), "grid.cell_size_m"),
    _scenario("size_cells_huge", _sub("[32, 32, 16]", "[1024, 1024, 1024]"), "grid.size_cells"),
    _scenario("p_detect_nan", _sub("speed_m_s = 8.0", "speed_m_s = 8.0\np_detect = nan"), "uav.p_detect"),
    _scenario("waypoints_10000", _append('\n[[targets]]\nid = "W"\nkind = "moving"\ncell = [20, 20, 8]\n'
                                         'motion = "waypoints"\nspeed_m_s = 1.0\nwaypoints_cells = ['
                                         + ", ".join(["[20, 21, 8]"] * 10_000) + "]\n"),
              "targets[1].waypoints_cells", "at most 1,000"),
    # scenario files: planner parameters (the same table as --param)
    _scenario("population_1e9", _sub("population = 20", "population = 1e9"), "planner.params.population"),
    _scenario("iterations_1e9", _sub("iterations = 10", "iterations = 1000000000"),
              "planner.params.iterations"),
    _scenario("max_evals_1e12", _sub("iterations = 10", "iterations = 10\nmax_evals = 1e12"),
              "planner.params.max_evals"),
    _scenario("evals_product",
              _sub("population = 20\niterations = 10", "population = 5000\niterations = 1000"),
              "population x iterations"),
    _scenario("k1_nan", _sub("k1 = 1.0", "k1 = nan"), "planner.k1"),
    _scenario("k1_inf", _sub("k1 = 1.0", "k1 = inf"), "planner.k1"),
    _scenario("k1_1e300", _sub("k1 = 1.0", "k1 = 1e300"), "planner.k1"),
    _scenario("params_nested", _sub("iterations = 10", "iterations = 10\nx = { a = { b = 1 } }"),
              "planner.params.x"),
    # scenario files: parser attacks
    _scenario("deep_array", _sub("iterations = 10", "iterations = 10\nx = " + "[" * 100_000 + "]" * 100_000),
              "nested 100000 levels"),
    _scenario("deep_inline", _sub("iterations = 10", "iterations = 10\nx = " + "{a = " * 5_000 + "1"
                                  + "}" * 5_000), "nested 5000 levels"),
    _scenario("dotted_keys", _append("a" + ".a" * 100_000 + " = 1\n"), "dotted key"),
    _scenario("int_400_digits", _sub("seed = 1", "seed = " + "1" * 400), "400-digit integer"),
    _scenario("seed_negative", _sub("seed = 1", "seed = -1"), "seed"),
    _scenario("not_utf8", lambda text: text.encode() + b"\n# \xff\xfe\n", "UTF-8"),  # type: ignore[arg-type,return-value]
    _scenario("file_2mib", _append("#" + "x" * (2 * 1024**2) + "\n"), "1,048,576 bytes"),
    _scenario("unknown_key", _append("\n[bogus]\nx = 1\n"), "bogus"),
    _args("scenario_directory", ["show", "{tmp}"], "directory"),
    # plan --param: the planner-parameter table
    _args("param_population_1e9", [*_PLAN, "--param", "population=1e9"], "--param population", "5,000"),
    _args("param_population_0", [*_PLAN, "--param", "population=0"], "--param population"),
    _args("param_popsize_1e9", [*_PLAN, "--param", "popsize=1e9"], "--param popsize"),
    _args("param_k1_nan", [*_PLAN, "--param", "k1=nan"], "--param k1"),
    _args("param_k1_NaN", [*_PLAN, "--param", "k1=NaN"], "--param k1", "not finite"),
    _args("param_k1_Infinity", [*_PLAN, "--param", "k1=Infinity"], "--param k1"),
    _args("param_k2_negative", [*_PLAN, "--param", "k2=-1"], "--param k2"),
    _args("param_max_evals_1e12", [*_PLAN, "--param", "max_evals=1e12"], "--param max_evals", "1,000,000"),
    _args("param_iterations_1e9", [*_PLAN, "--param", "iterations=1e9"], "--param iterations"),
    _args("param_waypoints_1e6", [*_PLAN, "--param", "waypoints=1e6"], "--param waypoints"),
    _args("param_seed_noise_nan", [*_PLAN, "--param", "seed_noise=NaN"], "--param seed_noise"),
    _args("param_pyramid_bogus", [*_PLAN, "--param", "pyramid=bogus"], "--param pyramid", "soft"),
    _args("param_repair_3", [*_PLAN, "--param", "repair=3"], "--param repair", "true or false"),
    _args("param_no_equals", [*_PLAN, "--param", "population"], "--param", "NAME=VALUE"),
    # outputs checked before work
    _out("plan_out_dev_full", _PLAN, "--out", "/dev/full", "/dev/full"),
    _out("plan_out_proc", _PLAN, "--out", "/proc/uavnav.json", "/proc"),
    _out("plan_out_under_file", _PLAN, "--out", "{file}/plan.json", "not a directory"),
    _out("plan_out_directory", _PLAN, "--out", "{tmp}", "is a directory"),
    _out("plan_png_dev_full", _PLAN, "--png", "/dev/full", "/dev/full"),
    _out("plan_png_proc", _PLAN, "--png", "/proc/uavnav.png", "/proc"),
    _out("show_out_dev_full", ["show", "map1"], "--out", "/dev/full", "/dev/full"),
    _out("run_out_dir_under_file", ["run", "map1"], "--out-dir", "{file}/out", "not a directory"),
    _out("run_out_dir_proc", ["run", "map1"], "--out-dir", "/proc/uavnav", "/proc"),
    _out("download_out_dev_full", _DL, "--out", "/dev/full", "/dev/full"),
    # show --time: bounded by the time budget, which is bounded
    _args("show_time_1e12", ["show", "map1", "--time", "1e12"], "--time", "time budget"),
    _args("show_time_nan", ["show", "map1", "--time", "nan"], "--time"),
    _args("show_time_negative", ["show", "map1", "--time", "-1"], "--time"),
    _args("run_speedup_1e9", ["run", "map1", "--speedup", "1e9"], "--speedup"),
    # a negative seed is the argument's fault, not the scenario file's (issue 29)
    # the pictures are PNG: another suffix is refused, not filled with PNG bytes (issue 29)
    _args("show_out_jpg", ["show", "map1", "--out", "w.jpg"], "--out", "w.jpg", "ending in .png"),
    _args("plan_png_jpg", ["plan", "map1", "--png", "w.jpg"], "--png", "ending in .png"),
    # a file that is not there: named alone, without a "<file>" placeholder after it (issue 29)
    _args("fly_missing_file", ["fly", "missing.plan", "--connect", "tcp:127.0.0.1:9"],
          "missing.plan: cannot be read"),
    # refused before connecting: the port is closed, a connect would say so instead
    _args("download_out_kml", ["download", "--connect", "tcp:127.0.0.1:9", "--out", "x.kml"], "x.kml",
          "unknown mission file suffix '.kml'"),
    _args("run_seed_negative", ["run", "map1", "--seed", "-1"], "<args>: --seed", "integer >= 0"),
    _args("plan_seed_negative", ["plan", "map1", "--seed", "-1"], "<args>: --seed", "integer >= 0"),
]

assert len({p.name for p in PROBES}) == len(PROBES), "probe names must be unique"


@pytest.mark.parametrize("probe", [p for p in PROBES if not p.heavy], ids=lambda p: p.name)
def test_bad_argument_exits_2_with_one_line_naming_it(probe, tmp_path, capsys) -> None:
    rc = main(probe.argv(tmp_path))
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and "<file>" not in err, err
    for fragment in probe.fragments:
        assert fragment in lines[0], (fragment, lines[0])


def test_memory_is_estimated_before_allocating(monkeypatch) -> None:
    from uavnav import planner_limits
    from uavnav.errors import ConfigError
    from uavnav.planner_limits import check_planner_params, estimate_memory_bytes, memory_budget_bytes

    assert estimate_memory_bytes({"population": 5000}) > 1e9 > estimate_memory_bytes({"population": 50})
    assert 0 < memory_budget_bytes() <= 2 * 1024**3
    assert check_planner_params({"population": 40, "iterations": 100, "k1": 1}, source="s", prefix="p") == {
        "population": 40, "iterations": 100, "k1": 1.0}
    monkeypatch.setattr(planner_limits, "memory_budget_bytes", lambda: 512 * 1024**2)
    with pytest.raises(ConfigError, match="would need about 1,3"):  # each in range, too big together
        check_planner_params({"population": 5000, "waypoints": 64, "iterations": 1}, source="s", prefix="p")


def test_the_limits_page_names_every_range() -> None:
    from uavnav.mission.validate import plausibility_table
    from uavnav.planner_limits import PLANNER_PARAMS
    from uavnav.world.scenario import SCENARIO_LIST_LIMITS, SCENARIO_RANGES

    page = (Path(__file__).resolve().parents[2] / "docs" / "limits.md").read_text(encoding="utf-8")
    names = [*SCENARIO_RANGES, *SCENARIO_LIST_LIMITS, *PLANNER_PARAMS, *(n for n, _ in plausibility_table())]
    assert [n for n in names if f"`{n}`" not in page] == []
