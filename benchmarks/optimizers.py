"""Optimizer quality and overhead: GSO, IWO, BBO (plus canonical GSO without its improvements, and the
random-search baseline) on sphere, Rastrigin and Rosenbrock.

For each function and dimension every optimizer gets the same budget (``--evals-per-dim`` × D
evaluations) on every seed; the table shows the median best value over seeds (and the min–max
spread) and the median wall time per 10 000 evaluations. The objectives are cheap numpy one-liners,
so the time is essentially the optimizer's own overhead. Prints a Markdown table.

    python benchmarks/optimizers.py                 # D = 10, 30; 9 seeds; 1000·D evaluations
    python benchmarks/optimizers.py --dims 10 --seeds 3
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from uavnav.planning.optim import GSO, OPTIMIZERS, RandomSearch


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x * x, axis=1)


def rastrigin(x: np.ndarray) -> np.ndarray:
    return 10.0 * x.shape[1] + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x), axis=1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)


FUNCTIONS = {"sphere": (sphere, 5.12), "rastrigin": (rastrigin, 5.12), "rosenbrock": (rosenbrock, 5.0)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dims", type=int, nargs="+", default=[10, 30])
    ap.add_argument("--seeds", type=int, default=9)
    ap.add_argument("--evals-per-dim", type=int, default=1000)
    args = ap.parse_args(argv)

    makers = ({name: cls for name, cls in OPTIMIZERS.items()}
              | {"gso canonical": GSO.canonical, "random search": RandomSearch})
    print(f"budget {args.evals_per_dim}·D evaluations, median over {args.seeds} seeds "
          f"[min–max]; time = median s per 10k evaluations")
    print()
    print("| function | D | " + " | ".join(makers) + " |")
    print("|---|---|" + "---|" * len(makers))
    times: dict[str, list[float]] = {name: [] for name in makers}
    for fname, (f, b) in FUNCTIONS.items():
        for dim in args.dims:
            bounds = np.tile([-b, b], (dim, 1))
            cells = []
            for name, make in makers.items():
                best, per10k = [], []
                for seed in range(args.seeds):
                    t0 = time.perf_counter()
                    res = make().minimize(f, bounds, rng=np.random.default_rng(seed),
                                          max_evals=args.evals_per_dim * dim)
                    per10k.append((time.perf_counter() - t0) / res.nfev * 1e4)
                    best.append(res.fun)
                times[name].extend(per10k)
                cells.append(f"{np.median(best):.3g} [{min(best):.2g}–{max(best):.2g}]")
            print(f"| {fname} | {dim} | " + " | ".join(cells) + " |", flush=True)
    print("| s / 10k evals | all | " + " | ".join(f"{np.median(t):.3f}" for t in times.values()) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
