"""Reading untrusted files with bounded work: size, nesting depth and integer length checked before parsing.

Python's parsers recurse per nesting level and read integers of any length: a 200,000-deep JSON array
raises RecursionError, a 100,000-part dotted TOML key takes minutes and gigabytes, a 400-digit integer
overflows the first float() it meets. So :func:`read_bounded` refuses a file over its size limit before
reading it, :func:`check_nesting` measures the bracket depth (and the length of dotted keys) of the text
with its strings and comments blanked out, in one vectorised pass, and :func:`load_json` parses
integers of at most :data:`MAX_INT_DIGITS` digits. Every failure is the caller's ConfigError subclass
naming the file and where.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from uavnav.errors import ConfigError

MAX_DEPTH = 32            # a .plan is 6 deep, a scenario 4: room for any real file
MAX_DOTTED_PARTS = 32     # TOML keys a.b.c...: parts in one dotted key
MAX_INT_DIGITS = 20       # int64 / uint64 need 19 / 20; no field of ours needs more

_JSON_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"')
_TOML_STRINGS_AND_COMMENTS = re.compile(
    r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*')
# Starts only at a word's first character and never gives characters back: linear on any input.
_DOTTED = re.compile(r"(?<![A-Za-z0-9_\-])(?:[A-Za-z0-9_\-]++[ \t]*+\.[ \t]*+)"
                     + "{" + str(MAX_DOTTED_PARTS) + ",}")
_LONG_INT = re.compile(r"(?<![\w.])-?\d{" + str(MAX_INT_DIGITS + 1) + ",}")


def read_bounded(path: str | Path, max_bytes: int, *, what: str,
                 error: type[ConfigError] = ConfigError) -> bytes:
    """The bytes of ``path``, refused before reading when larger than ``max_bytes``."""
    source = str(path)
    try:
        with open(path, "rb") as f:
            size = _size(f)
            if size is not None and size > max_bytes:
                raise error(f"is {size:,} bytes", source=source, field="<file>",
                            expected=f"{what} of at most {max_bytes:,} bytes")
            data = f.read(max_bytes + 1)  # also bounds what a pipe or a growing file can feed us
    except OSError as exc:
        raise error(f"cannot be read: {exc.strerror or exc}", source=source, field="<file>",
                    expected=f"a readable {what}") from None
    if len(data) > max_bytes:
        raise error(f"is more than {max_bytes:,} bytes", source=source, field="<file>",
                    expected=f"{what} of at most {max_bytes:,} bytes")
    return data


def _size(f: Any) -> int | None:
    import os
    import stat

    st = os.fstat(f.fileno())
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(21, "Is a directory")
    return st.st_size if stat.S_ISREG(st.st_mode) else None


def _line_col(text: str, pos: int) -> str:
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return f"line {line} column {col}"


def check_nesting(text: str, *, source: str, kind: str = "json", max_depth: int = MAX_DEPTH,
                  error: type[ConfigError] = ConfigError) -> None:
    """Refuse ``text`` (``kind`` "json" or "toml") nested deeper than ``max_depth`` brackets, or, for
    TOML, with a dotted key of more than :data:`MAX_DOTTED_PARTS` parts. Strings and comments are blanked
    (same length, so positions stay) first: brackets inside them do not count."""
    pattern = _JSON_STRINGS if kind == "json" else _TOML_STRINGS_AND_COMMENTS
    blank = pattern.sub(lambda m: "s" * len(m.group()), text)
    if kind == "toml" and (m := _DOTTED.search(blank)) is not None:
        raise error(f"has a dotted key of more than {MAX_DOTTED_PARTS} parts", source=source,
                    field=_line_col(text, m.start()), expected=f"keys of at most {MAX_DOTTED_PARTS} parts")
    codes = np.frombuffer(blank.encode("utf-32-le"), dtype=np.uint32)
    step = np.zeros(codes.shape, dtype=np.int32)
    step[(codes == ord("[")) | (codes == ord("{"))] = 1
    step[(codes == ord("]")) | (codes == ord("}"))] = -1
    if not step.any():
        return
    depth = np.cumsum(step, dtype=np.int64)
    deepest = int(depth.max())
    if deepest > max_depth:
        at = int(np.argmax(depth > max_depth))
        raise error(f"is nested {deepest} levels deep", source=source, field=_line_col(text, at),
                    expected=f"at most {max_depth} levels of [ ] / {{ }}")


def load_json(text: str, *, source: str, max_depth: int = MAX_DEPTH,
              error: type[ConfigError] = ConfigError) -> Any:
    """``json.loads`` after :func:`check_nesting`, with integers of at most :data:`MAX_INT_DIGITS` digits
    and without the non-JSON constants NaN / Infinity (QGC writes NaN as null)."""
    check_nesting(text, source=source, kind="json", max_depth=max_depth, error=error)
    blank = _JSON_STRINGS.sub(lambda m: "s" * len(m.group()), text)
    if (m := _LONG_INT.search(blank)) is not None:
        digits = len(m.group().lstrip("-"))
        raise error(f"has a {digits}-digit integer", source=source, field=_line_col(text, m.start()),
                    expected=f"integers of at most {MAX_INT_DIGITS} digits")

    def constant(name: str) -> Any:
        raise ValueError(f"{name} is not JSON (QGC writes NaN as null)")

    try:
        return json.loads(text, parse_constant=constant)
    except json.JSONDecodeError as exc:
        raise error(f"is not valid JSON: {exc.msg}", source=source,
                    field=f"line {exc.lineno} column {exc.colno}", expected="a JSON document") from None
    except ValueError as exc:
        raise error(str(exc), source=source, field="<document>", expected="null for NaN") from None


def load_toml(text: str, *, source: str, max_depth: int = MAX_DEPTH,
              error: type[ConfigError] = ConfigError) -> dict[str, Any]:
    """``tomllib.loads`` after :func:`check_nesting`."""
    import tomllib

    check_nesting(text, source=source, kind="toml", max_depth=max_depth, error=error)
    if (m := _LONG_INT.search(_TOML_STRINGS_AND_COMMENTS.sub(lambda m: "s" * len(m.group()), text))):
        digits = len(m.group().lstrip("-"))
        raise error(f"has a {digits}-digit integer", source=source, field=_line_col(text, m.start()),
                    expected=f"integers of at most {MAX_INT_DIGITS} digits")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"not valid TOML: {exc}", source=source, field="<syntax>",
                    expected="TOML (https://toml.io)") from None


__all__ = ["MAX_DEPTH", "MAX_DOTTED_PARTS", "MAX_INT_DIGITS", "check_nesting", "load_json", "load_toml",
           "read_bounded"]
