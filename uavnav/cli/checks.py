"""Argument checks shared by the commands, before any work: one line naming the option (exit 2)."""

from __future__ import annotations

from uavnav.errors import ConfigError


def check_seed(seed: int | None) -> None:
    """``--seed``: None or an integer >= 0 (a negative one used to be blamed on the scenario file)."""
    if seed is not None and seed < 0:
        raise ConfigError(f"{seed}", source="<args>", field="--seed", expected="an integer >= 0")
