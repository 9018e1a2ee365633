"""Documented ranges of every planner parameter, and the memory / work they imply, checked before planning.

One table (:data:`PLANNER_PARAMS`) for the names a scenario's ``[planner.params]`` and ``uavnav plan
--param NAME=VALUE`` may set: the planner settings (uavnav.planning.swarm.SwarmParams), the cost weights
(CostWeights: k1, k2, k3, ...) and the optimizers' own parameters (GSO, IWO, BBO). It is kept apart from
the optimizers so that :func:`uavnav.world.scenario.load_scenario` and the CLI refuse bad values before
any world is built or array allocated: ``population=1e9`` is refused here, not by numpy asking for
89 GiB; ``max_evals=1e12`` or ``iterations=1e9`` (hours of work) too. A name the table does not know is
passed on to the planner (which refuses names it does not know either) after a generic check: a finite
number of at most 1e9, a boolean or a short string.

Memory: the swarm planners hold the population (P x D float64, D = 3 x waypoints) a few times over, and
GSO's neighbour step P x P matrices (distances, gains, masks, cumulative weights: ~6 of them).
:func:`estimate_memory_bytes` adds these up; more than :func:`memory_budget_bytes` is refused.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from uavnav.errors import ConfigError

MAX_EVALS = 1_000_000       # objective evaluations in one plan (the default is 4,000; ~10 min at most)
MAX_POPULATION = 5_000      # GSO's P x P neighbour matrices: 6 x 8 B x 5,000^2 = 1.2 GB at this cap
MAX_GENERIC = 1e9           # any number under a name this table does not know


@dataclass(frozen=True)
class ParamRange:
    """One parameter: ``kind`` "int", "float", "bool" or "choice"; [lo, hi] (``lo_open``: lo excluded);
    ``none_ok`` also accepts None (TOML cannot say None, the API can)."""

    kind: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    none_ok: bool = False
    doc: str = ""

    def expected(self) -> str:
        if self.kind == "bool":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        kind = "an integer" if self.kind == "int" else "a finite number"
        left = "(" if self.lo_open else "["
        text = f"{kind} in {left}{_num(self.lo)}, {_num(self.hi)}]"
        return text + (" or None" if self.none_ok else "")


def _num(x: float | None) -> str:
    return "-inf" if x is None else (f"{x:,.0f}" if float(x).is_integer() and abs(x) >= 1000 else f"{x:g}")


def _i(lo: float, hi: float, doc: str, **kw: Any) -> ParamRange:
    return ParamRange("int", lo, hi, doc=doc, **kw)


def _f(lo: float, hi: float, doc: str, **kw: Any) -> ParamRange:
    return ParamRange("float", lo, hi, doc=doc, **kw)


_BOOL = ParamRange("bool")
_W = 1e6  # cost weights: any sane ratio between length, turns and distance left fits

#: name -> range. Scenario files and ``--param`` use these names.
PLANNER_PARAMS: dict[str, ParamRange] = {
    # scenario-file names (uavnav.planning.api._split_params: popsize and max_evals from these)
    "population": _i(2, MAX_POPULATION, "swarm size (IWO: the maximum colony)"),
    "iterations": _i(1, 100_000, "generations; max_evals = population x iterations"),
    # cost weights
    "k1": _f(0, _W, "cost per cell of path length"), "k2": _f(0, _W, "cost per turn"),
    "k3": _f(0, _W, "cost per cell still to go"),
    "k_collision": _f(0, _W, "x k1 per cell inside obstacles"),
    "k_hit": _f(0, _W, "x k1 per blocked segment"),
    "k_density": _f(0, _W, "x k1 per cell per occupied fraction"),
    "k_solid": _f(0, _W, "x k1 per solid cell"),
    # planner settings (SwarmParams)
    "waypoints": _i(1, 64, "K free vertices on the top level"),
    "max_evals": _i(1, MAX_EVALS, "objective evaluations over all levels"),
    "top_share": _f(0, 1, "share of the budget for the top level"),
    "corridor_half_width": _f(0, 64, "cells a vertex may move on a finer level"),
    "min_level_size": _i(2, 1024, "coarsest level's cells per axis"),
    "max_top_occupancy": _f(0, 1, "how full the top level may be"),
    "max_levels": _i(1, 16, "pyramid depth cap", none_ok=True),
    "seed_noise": _f(0, 10, "std of the seeding copies, in half widths"),
    "repair": _BOOL, "repair_attempts": _i(0, 64, "rounds of local repair"),
    "geodesic_left": _BOOL, "extra_passes": _i(0, 64, "extra level-0 corridor passes"),
    "stall_fraction": _f(0, 1, "budget share without improvement that stops a level"),
    "fallback_any": _BOOL, "pyramid": ParamRange("choice", choices=("soft", "any")),
    "density_measure": ParamRange("choice", choices=("mean", "mean+walls", "lines")),
    "top_size": _i(2, 1024, "soft pyramid: top level cells per axis"),
    # optimizers (GSO, IWO, BBO, random search)
    "popsize": _i(1, MAX_POPULATION, "population size"),
    "max_popsize": _i(1, MAX_POPULATION, "IWO p_max"),
    "rho": _f(0, 1, "GSO luciferin decay", lo_open=True), "gamma": _f(0, 1000, "GSO luciferin gain"),
    "beta": _f(0, 10, "GSO range gain"), "n_t": _i(1, MAX_POPULATION, "GSO desired neighbours"),
    "l0": _f(-1e6, 1e6, "GSO initial luciferin"), "step": _f(0, 1, "GSO step", lo_open=True),
    "step_final": _f(0, 1, "GSO final step", none_ok=True),
    "sensor_range": _f(0, 10, "GSO r_s / sqrt(D)", lo_open=True),
    "initial_range": _f(0, 10, "GSO r_0 / sqrt(D)", lo_open=True, none_ok=True),
    "greedy": _BOOL, "explore_isolated": _BOOL,
    "seeds_min": _i(0, 100, "IWO s_min"), "seeds_max": _i(0, 100, "IWO s_max"),
    "modulation": _f(0, 10, "IWO n"), "sigma_initial": _f(0, 1, "IWO sigma at the start"),
    "sigma_final": _f(0, 1, "IWO sigma at the end"),
    "modify_prob": _f(0, 1, "BBO p_modify"), "mutation_max": _f(0, 1, "BBO m_max"),
    "elites": _i(0, MAX_POPULATION, "BBO elites kept"),
    "immigration_max": _f(0, 10, "BBO I", lo_open=True), "emigration_max": _f(0, 10, "BBO E", lo_open=True),
    "lambda_lower": _f(0, 1, "BBO lambda low"), "lambda_upper": _f(0, 1, "BBO lambda high"),
}


def _fail(source: str, field: str, value: Any, expected: str, why: str = "") -> ConfigError:
    shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:36]}..."
    return ConfigError(f"{shown} {why or 'is out of range'}", source=source, field=field, expected=expected)


def check_value(name: str, value: Any, *, source: str, field: str) -> Any:
    """``value`` checked against ``name``'s range (or the generic rule); returns it (ints as int)."""
    spec = PLANNER_PARAMS.get(name)
    if spec is None:
        if isinstance(value, bool) or (isinstance(value, str) and len(value) <= 64):
            return value
        if (not isinstance(value, int | float) or not math.isfinite(value)
                or abs(value) > MAX_GENERIC):
            raise _fail(source, field, value, f"a finite number of at most {MAX_GENERIC:g}, true/false or "
                        "a short string", "is not a planner parameter value")
        return value
    if value is None and spec.none_ok:
        return None
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise _fail(source, field, value, spec.expected(), "is not a boolean")
        return value
    if spec.kind == "choice":
        if value not in spec.choices:
            raise _fail(source, field, value, spec.expected(), "is not a choice")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(source, field, value, spec.expected(), "is not a number")
    if not math.isfinite(value):
        raise _fail(source, field, value, spec.expected(), "is not finite")
    if spec.kind == "int" and value != int(value):
        raise _fail(source, field, value, spec.expected(), "is not an integer")
    lo_ok = spec.lo is None or (value > spec.lo if spec.lo_open else value >= spec.lo)
    if not lo_ok or (spec.hi is not None and value > spec.hi):
        raise _fail(source, field, value, spec.expected())
    return int(value) if spec.kind == "int" else float(value)


def memory_budget_bytes() -> int:
    """What one plan may allocate: half the memory available now, at most 2 GiB."""
    cap = 2 * 1024**3
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return min(cap, int(line.split()[1]) * 1024 // 2)
    except (OSError, ValueError, IndexError):
        pass
    try:
        return min(cap, os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2)
    except (ValueError, OSError, AttributeError):
        return cap


def estimate_memory_bytes(params: Mapping[str, Any]) -> int:
    """Bytes the swarm planner's largest arrays take for ``params`` (see the module docstring)."""
    pop = int(params.get("population") or params.get("popsize") or 50)
    pop = max(pop, int(params.get("max_popsize") or 0))
    offspring = pop * max(1, int(params.get("seeds_max") or 5))  # IWO's seeds, scored together
    dim = 3 * int(params.get("waypoints") or 4)
    return 8 * (4 * (pop + offspring) * dim + 6 * pop * pop)


def check_planner_params(params: Mapping[str, Any], *, source: str, prefix: str) -> dict[str, Any]:
    """Every value in ``params`` checked (ConfigError naming ``source`` and ``prefix``.NAME), then the
    work they add up to (population x iterations <= MAX_EVALS) and their memory estimate."""
    joint = " " if prefix.startswith("--") else "."  # "--param k1" / "planner.params.k1"
    out = {name: check_value(name, v, source=source, field=f"{prefix}{joint}{name}")
           for name, v in params.items()}
    pop, iters = out.get("population"), out.get("iterations")
    if iters is not None and (pop or 50) * iters > MAX_EVALS:
        raise ConfigError(f"population x iterations = {(pop or 50) * iters:,} evaluations", source=source,
                          field=f"{prefix}{joint}iterations", expected=f"at most {MAX_EVALS:,} evaluations")
    need, have = estimate_memory_bytes(out), memory_budget_bytes()
    if need > have:
        raise ConfigError(f"would need about {need / 1024**2:,.0f} MiB", source=source, field=prefix,
                          expected=f"parameters needing at most {have / 1024**2:,.0f} MiB (half the memory "
                                   "available, at most 2 GiB): a smaller population or fewer waypoints")
    return out


def table_rows() -> list[tuple[str, str, str]]:
    """(name, range, meaning) for docs/limits.md."""
    return [(name, spec.expected(), spec.doc) for name, spec in PLANNER_PARAMS.items()]


__all__ = ["MAX_EVALS", "MAX_POPULATION", "PLANNER_PARAMS", "ParamRange", "check_planner_params",
           "check_value", "estimate_memory_bytes", "memory_budget_bytes", "table_rows"]
