"""Output paths checked before any work starts: a plan that takes a minute must not fail at the end
because ``--out`` is ``/dev/full``, inside ``/proc``, under a regular file or an existing directory.

:func:`check_output_file` accepts a path whose parent is a directory we can create files in and which
is absent or a regular, writable file (``/dev/null`` is accepted too: "discard it"); it probes the
parent by creating and removing a temporary file there, because permission bits do not tell (root may
"write" /proc, a read-only mount says yes to access()). :func:`check_output_dir` accepts an existing
writable directory or one that can be created under the nearest existing ancestor.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from uavnav.errors import ConfigError

# Pseudo file systems: files there are kernel interfaces, not outputs.
_PSEUDO_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))


def _fail(flag: str, path: str | Path, message: str, expected: str) -> ConfigError:
    return ConfigError(message, source=str(path), field=flag, expected=expected)


def _pseudo(p: Path) -> Path | None:
    """The pseudo file system ``p`` is in, if any."""
    return next((root for root in _PSEUDO_ROOTS if p == root or root in p.parents), None)


def _probe_dir(flag: str, path: Path, shown: str | Path, expected: str) -> None:
    """Create and remove a temporary file in ``path`` (a directory)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".uavnav-probe-", dir=path)
    except OSError as exc:
        raise _fail(flag, shown, f"cannot create files in {path}: {exc.strerror or exc}", expected) from None
    os.close(fd)
    os.unlink(name)


def check_output_file(path: str | Path | None, flag: str) -> Path | None:
    """``path`` (None passes) as a file we will be able to write; ConfigError (exit 2) naming ``flag``."""
    if path is None:
        return None
    p = Path(path)
    expected = "a writable file path in an existing directory"
    if str(p) == os.devnull:
        return p
    resolved = p.resolve(strict=False)
    if (root := _pseudo(resolved)) is not None:
        raise _fail(flag, path, f"is in {root}, a pseudo file system", expected)
    try:
        st = os.stat(resolved)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise _fail(flag, path, "is under a path that is not a directory", expected) from None
    except OSError as exc:
        raise _fail(flag, path, f"cannot be checked: {exc.strerror or exc}", expected) from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise _fail(flag, path, "is a directory", expected)
        if not stat.S_ISREG(st.st_mode):
            raise _fail(flag, path, "exists and is not a regular file", expected)
        if not os.access(resolved, os.W_OK):
            raise _fail(flag, path, "is not writable", expected)
    parent = resolved.parent
    if not parent.exists():
        raise _fail(flag, path, f"directory {parent} does not exist", expected)
    if not parent.is_dir():
        raise _fail(flag, path, f"{parent} is not a directory", expected)
    _probe_dir(flag, parent, path, expected)
    return p


def check_output_dir(path: str | Path | None, flag: str) -> Path | None:
    """``path`` (None passes) as a directory we can write in, existing or to be created."""
    if path is None:
        return None
    p = Path(path)
    expected = "a writable directory (existing, or to be created in one)"
    resolved = p.resolve(strict=False)
    if (root := _pseudo(resolved)) is not None:
        raise _fail(flag, path, f"is in {root}, a pseudo file system", expected)
    probe = resolved
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise _fail(flag, path, f"{probe} is not a directory" if probe != resolved else "is not a directory",
                    expected)
    _probe_dir(flag, probe, path, expected)
    return p


__all__ = ["check_output_dir", "check_output_file"]


def check_picture_file(path: str | Path | None, flag: str) -> Path | None:
    """``path`` (None passes) as a PNG picture to write: its name ends in ``.png`` (the pictures are
    PNG; ``w.jpg`` got PNG bytes), or it is /dev/null; then as :func:`check_output_file`."""
    if path is not None and str(path) != os.devnull and Path(path).suffix.lower() != ".png":
        kind = Path(path).suffix or "suffix-less"
        raise _fail(flag, path, f"names a {kind} file, but the picture is a PNG",
                    "a file name ending in .png")
    return check_output_file(path, flag)
