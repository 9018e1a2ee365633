"""Time the world model's hot operations on the shipped 64³ scenarios (medians over repeats).

    python benchmarks/world_ops.py [--repeats 7]

- build: ``Scenario.build_world`` (FRO, density fill, connectivity check, dynamic obstacles, targets);
- step: one ``World.step(0.1 s)`` (dynamic obstacles move, due FRO appear, pyramid updated incrementally);
- pyramid: incremental update of the cells one step changed vs a full ``build_pyramid`` of the grid;
- sense: one ``SensorModel.sense`` sweep at the scenario's sensor radius + ``KnownMap.integrate``;
- png: ``save_world_png``.

Numbers are noisy on a shared machine: they are medians, read them as orders of magnitude.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uavnav.viz import save_world_png
from uavnav.world import load_scenario
from uavnav.world.pyramid import build_pyramid
from uavnav.world.scenario import shipped_scenarios
from uavnav.world.sensing import KnownMap, SensorModel


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    r = args.repeats
    print(f"{'scenario':22} {'build ms':>9} {'step ms':>8} {'pyr incr ms':>11} {'pyr full ms':>11} "
          f"{'sense ms':>9} {'png ms':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for path in shipped_scenarios():
            s = load_scenario(path)
            build = _median_ms(lambda s=s: s.build_world(), r)
            w = s.build_world()
            for _ in range(50):      # get past the first FRO appearances' start
                w.step(0.1)
            step = _median_ms(lambda w=w: w.step(0.1), max(r, 50))
            ch = w.step(0.1)
            incr = _median_ms(lambda w=w, c=ch.changed_cells: w.pyramid.update(c), max(r, 50))
            full = _median_ms(lambda w=w: build_pyramid(w.occupancy), r)
            sensor = SensorModel.from_uav(s.uav)
            known = KnownMap.from_world(w)
            rng = np.random.default_rng(0)

            def sweep(w=w, known=known, sensor=sensor, rng=rng) -> None:
                known.integrate(sensor.sense(w, w.start_enu_m, rng))

            sense = _median_ms(sweep, r)
            png = _median_ms(lambda w=w: save_world_png(w, Path(tmp) / "w.png"), 3)
            print(f"{path.stem:22} {build:9.1f} {step:8.2f} {incr:11.3f} {full:11.2f} {sense:9.2f} "
                  f"{png:7.0f}")


if __name__ == "__main__":
    main()
