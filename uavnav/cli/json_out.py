"""``--json``: every command prints exactly one JSON document on stdout, whatever happens; this is the
one a failure prints (the exit code is in it too)."""

from __future__ import annotations


def json_error(command: str | None, error: str, error_type: str, exit_code: int, **extra: object
               ) -> dict[str, object]:
    """The document of a failed command."""
    return {"ok": False, "command": command, "error": error, "error_type": error_type,
            "exit_code": exit_code, **extra}


def print_json_error(command: str | None, error: str, error_type: str, exit_code: int,
                     **extra: object) -> None:
    import json  # not at import: `uavnav --version` stays light

    print(json.dumps(json_error(command, error, error_type, exit_code, **extra), sort_keys=True))
