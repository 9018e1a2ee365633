"""Typed accessors for file readers: each failure is a MissionFileError naming file, field, expectation."""

from __future__ import annotations

import math
from typing import Any

from uavnav.errors import MissionFileError


class FieldReader:
    """Reads typed values out of parsed data for one file (``source``), raising MissionFileError."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, message: str, expected: str | None = None) -> MissionFileError:
        return MissionFileError(message, source=self.source, field=field, expected=expected)

    def obj(self, value: Any, field: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(field, f"is {_kind(value)}", "a JSON object")
        return value

    def arr(self, value: Any, field: str, length: int | None = None) -> list:
        if not isinstance(value, list):
            raise self.fail(field, f"is {_kind(value)}", "a JSON array")
        if length is not None and len(value) != length:
            raise self.fail(field, f"has {len(value)} values", f"exactly {length}")
        return value

    def key(self, obj: dict, key: str, field: str, default: Any = ...) -> Any:
        if key not in obj:
            if default is ...:
                raise self.fail(f"{field}.{key}" if field else key, "is missing", "a required key")
            return default
        return obj[key]

    def num(self, value: Any, field: str, *, nullable: bool = False) -> float:
        """A JSON number; ``null`` is NaN where ``nullable`` (QGC writes NaN as null)."""
        if value is None:
            if nullable:
                return math.nan
            raise self.fail(field, "is null (NaN)", "a number; NaN is not allowed here")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(field, f"is {_kind(value)}", "a number")
        if not math.isfinite(value):
            raise self.fail(field, f"is {value}", "a finite number")
        return float(value)

    def int_(self, value: Any, field: str) -> int:
        x = self.num(value, field)
        if x != int(x):
            raise self.fail(field, f"is {value}", "an integer")
        return int(x)

    def version(self, obj: dict, field: str, expected: int) -> int:
        """``obj["version"]`` (named ``field.version``), which must be ``expected``."""
        name = f"{field}.version" if field else "version"
        got = self.int_(self.key(obj, "version", field), name)
        if got != expected:
            raise self.fail(name, f"is {got}", str(expected))
        return got

    def bool_(self, value: Any, field: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(field, f"is {_kind(value)}", "true or false")
        return value

    def lat(self, value: Any, field: str) -> float:
        x = self.num(value, field)
        if not -90.0 <= x <= 90.0:
            raise self.fail(field, f"latitude {x}", "degrees in [-90, 90]")
        return x

    def lon(self, value: Any, field: str) -> float:
        x = self.num(value, field)
        if not -180.0 <= x <= 180.0:
            raise self.fail(field, f"longitude {x}", "degrees in [-180, 180]")
        return x


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int | float):
        return f"a number ({value})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__
