"""Where uavnav's caches go: a per-user directory, never the package's own.

numba's ``cache=True`` writes its compiled kernels beside the source by default, i.e. into
``site-packages/uavnav/`` after ``pip install .``; pip does not know those files, so an uninstall or an
editable reinstall leaves a ``uavnav/`` folder of them behind, which then shadows the real package
(``cannot import name '__version__' from 'uavnav' (unknown location)``). :func:`configure` points numba
at ``$UAVNAV_CACHE_DIR`` (or ``$XDG_CACHE_HOME/uavnav``, ``~/.cache/uavnav``) + ``/numba``, unless the
user set ``NUMBA_CACHE_DIR`` themselves. It runs when ``uavnav`` is imported, before any numba import.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ENV_OVERRIDE = "UAVNAV_CACHE_DIR"


def cache_root() -> Path:
    """uavnav's cache directory (not created): ``$UAVNAV_CACHE_DIR``, else the XDG user cache dir."""
    if os.environ.get(ENV_OVERRIDE):
        return Path(os.environ[ENV_OVERRIDE]).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "uavnav"


def _writable_dir(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except (OSError, RuntimeError):   # RuntimeError: Path.home() without a home
        return False
    return True


def configure() -> Path | None:
    """Set numba's cache directory (the environment, and numba's config if already imported); returns
    it, or None when the user chose their own with ``NUMBA_CACHE_DIR``."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    try:
        numba_dir = cache_root() / "numba"
    except RuntimeError:
        numba_dir = None
    if numba_dir is None or not _writable_dir(numba_dir):
        # no writable home (a service account, a read-only container): a per-user temp dir, still not
        # the package directory
        uid = os.getuid() if hasattr(os, "getuid") else 0
        numba_dir = Path(tempfile.gettempdir()) / f"uavnav-cache-{uid}"
        if not _writable_dir(numba_dir):
            return None
    os.environ["NUMBA_CACHE_DIR"] = str(numba_dir)
    config = sys.modules.get("numba.core.config")
    if config is not None:                  # numba imported before uavnav: it read the environment then
        config.CACHE_DIR = str(numba_dir)
    return numba_dir
