"""Issue 15's probes, replayed from outside: bad mission files uploaded with the real ``uavnav`` CLI to the
bundled mock, and bad scenarios / arguments given to ``uavnav show / plan / run / download``.

    python benchmarks/attack_corpus.py [--tree DIR] [--quick] [--timeout-s 40] [--json]

``--tree DIR`` runs the CLI of another checkout (e.g. the commit before the validation layer, exported
with ``git archive``) against the same corpus, for a before / after table; the corpus itself is
tests/attacks/test_files.py ``BAD_FILES`` and tests/attacks/test_arguments.py ``PROBES``. ``--quick``
leaves out the multi-megabyte files.

Each run is one subprocess with a time limit and a 4 GiB address-space limit (population=1e9 must not
take the shared machine down), classified as:

* ``clean``: exit 2, one line on stderr, no traceback (what the issue asks for);
* ``traceback``: a Python traceback on stderr;
* ``vehicle``: exit 1 with the vehicle's MAV_MISSION_* refusal (the file reached the wire);
* ``uploaded`` / ``ran``: exit 0 (accepted: the file is on the vehicle, or the work was done);
* ``killed``: still running at the time limit (unbounded work);
* ``other``: any other outcome (shown).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sitl_mock.process import MockProcess  # noqa: E402
from tests.attacks.test_arguments import PROBES  # noqa: E402
from tests.attacks.test_files import BAD_FILES  # noqa: E402

MEMORY_LIMIT_BYTES = 4 * 1024**3


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))


def run_cli(tree: Path, argv: list[str], timeout_s: float) -> tuple[str, str, float]:
    """(class, last stderr line, seconds) of ``uavnav argv`` run from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.monotonic()
    try:
        r = subprocess.run([sys.executable, "-m", "uavnav", *argv], cwd=tree, env=env, capture_output=True,
                           text=True, timeout=timeout_s, preexec_fn=_limit)
    except subprocess.TimeoutExpired:
        return "killed", f"still running after {timeout_s:g} s", time.monotonic() - t0
    dt = time.monotonic() - t0
    err = r.stderr.strip()
    last = err.splitlines()[-1] if err else ""
    if "Traceback" in err:
        kind = "traceback"
    elif r.returncode == 2 and len(err.splitlines()) == 1:
        kind = "clean"
    elif r.returncode == 1 and "MAV_MISSION" in err:
        kind = "vehicle"
    elif r.returncode == 0:
        kind = "uploaded" if argv[0] == "upload" else "ran"
    else:
        kind = f"other (exit {r.returncode})"
    return kind, last[:160], dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tree", type=Path, default=ROOT, help="checkout whose CLI is run (default: this one)")
    ap.add_argument("--quick", action="store_true", help="leave out the multi-megabyte files")
    ap.add_argument("--timeout-s", type=float, default=40.0, help="time limit per run (default 40)")
    ap.add_argument("--json", action="store_true", help="print every outcome as JSON lines too")
    args = ap.parse_args()
    tree = args.tree.resolve()

    files = [b for b in BAD_FILES if not (args.quick and b.heavy)]
    probes = [p for p in PROBES if not (args.quick and p.heavy)]
    outcomes: dict[str, collections.Counter] = {c: collections.Counter() for c in ("files", "probes")}
    rows = []
    mock = MockProcess(flavor="ardupilot", speedup=10, capacity=1000, gps_delay_s=0.2).start()
    try:
        with tempfile.TemporaryDirectory() as tmp_name:
            tmp = Path(tmp_name)
            ready = tmp / "ready.waypoints"
            ready.write_text("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.0\t1\n")
            run_cli(tree, ["upload", str(ready), "--connect", mock.gcs_url, "--wait-ready", "20"], 60)
            for bad in files:
                path = tmp / bad.name
                bad.write(path)
                kind, line, dt = run_cli(tree, ["upload", str(path), "--connect", mock.gcs_url],
                                         args.timeout_s)
                path.unlink()
                outcomes["files"][kind] += 1
                rows.append({"corpus": "files", "name": bad.name, "class": kind, "s": round(dt, 2),
                             "stderr": line})
            for probe in probes:
                kind, line, dt = run_cli(tree, probe.argv(tmp), args.timeout_s)
                outcomes["probes"][kind] += 1
                rows.append({"corpus": "probes", "name": probe.name, "class": kind, "s": round(dt, 2),
                             "stderr": line})
    finally:
        mock.stop()

    if args.json:
        for row in rows:
            print(json.dumps(row))
    print(f"\ntree: {tree}")
    for corpus, counts in outcomes.items():
        total = sum(counts.values())
        print(f"{corpus}: {total} tried: " + ", ".join(f"{n} {k}" for k, n in counts.most_common()))
    for row in rows:
        if row["class"] != "clean":
            print(f"  {row['corpus']:6} {row['name']:40} {row['class']:12} {row['s']:6.1f} s  "
                  f"{row['stderr']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
