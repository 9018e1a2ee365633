"""``uavnav bench``: tables and CSV from the same tasks in-process, on local processes and on Ray."""

from __future__ import annotations

import csv

from uavnav.bench.experiments import Task, run_all, run_task, summarize
from uavnav.cli import main


def test_bench_writes_rows_and_summary(tmp_path, capsys) -> None:
    rows, summ = tmp_path / "rows.csv", tmp_path / "summary.csv"
    assert main(["bench", "map1", "--algos", "hgso,astar", "--seeds", "2", "--csv", str(rows),
                 "--summary-csv", str(summ)]) == 0
    out = capsys.readouterr().out
    assert "hgso" in out and "astar" in out
    data = list(csv.DictReader(rows.open()))
    assert len(data) == 4 and {r["algorithm"] for r in data} == {"hgso", "astar"}
    s = {r["algorithm"]: r for r in csv.DictReader(summ.open())}
    assert float(s["astar"]["length_vs_astar"]) == 1.0
    assert float(s["hgso"]["success"]) == 1.0
    # The straight line on the empty map is shorter than any 26-connected grid path.
    assert float(s["hgso"]["length_vs_astar"]) < 1.0


def test_local_processes_give_the_same_rows_as_in_process() -> None:
    tasks = [Task("map1", "hgso", 0), Task("map1", "astar", 0), Task("map1", "hbbo", 1)]
    one = run_all(tasks)
    two = run_all(tasks, workers=2)
    for a, b in zip(one, two, strict=True):
        assert (a["algorithm"], a["seed"], a["cost"], a["length"]) == (b["algorithm"], b["seed"], b["cost"],
                                                                        b["length"])
    assert all(r["reached"] for r in one)
    assert [s["algorithm"] for s in summarize(one)] == ["hgso", "hbbo", "astar"]


def test_bench_refuses_bad_arguments(capsys) -> None:
    assert main(["bench", "map1", "--algos", "hgso,dijkstra"]) == 2
    assert "dijkstra" in capsys.readouterr().err
    assert main(["bench", "map1", "--seeds", "0"]) == 2


def test_run_task_reports_the_paper_columns() -> None:
    row = run_task(Task("map2", "astar", 0))
    for key in ("elapsed_s", "expanded_nodes", "cost", "reached", "length", "turns", "evaluations"):
        assert key in row
    assert row["reached"] and row["collision_free"] and row["expanded_nodes"] > 0


def test_ray_local_instance_runs_the_same_tasks() -> None:
    import ray  # in the test extra: the Ray sweep is part of what is shipped
    tasks = [Task("map1", "hgso", 0), Task("map1", "astar", 0)]
    local = run_all(tasks)
    remote = run_all(tasks, ray_address="local")
    assert not ray.is_initialized()  # the sweep started it, so it shut it down again
    assert [(r["algorithm"], r["cost"]) for r in local] == [(r["algorithm"], r["cost"]) for r in remote]
