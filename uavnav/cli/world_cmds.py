"""Subcommands of this area (see uavnav/cli/__init__.py for the contract)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add this area's subcommands to the ``uavnav`` parser."""
