"""numba's compiled kernels go to the user's cache directory, never beside the package's source: a cache
in ``site-packages/uavnav/`` outlives an uninstall and then shadows the real package (issue 29)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba.core.config
import pytest

from uavnav import user_cache

REPO = Path(__file__).resolve().parents[2]

KERNEL = textwrap.dedent("""
    from numba import njit

    @njit(cache=True)
    def twice(x):
        return 2 * x
""")


def test_kernels_compiled_in_a_fresh_process_are_cached_under_xdg_cache_home(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "kernel_mod.py").write_text(KERNEL)
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "UAVNAV_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), HOME=str(tmp_path / "home"))
    code = ("import sys; sys.path.insert(0, sys.argv[1])\n"
            "import uavnav, kernel_mod\nassert kernel_mod.twice(21) == 42\n")
    subprocess.run([sys.executable, "-c", code, str(pkg)], cwd=REPO, env=env, check=True, timeout=120)
    assert not list(pkg.rglob("*.nbi")), "numba wrote its cache beside the source"
    assert list((tmp_path / "xdg" / "uavnav" / "numba").rglob("kernel_mod.twice-*.nbi"))


@pytest.fixture
def clean_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> pytest.MonkeyPatch:
    for name in ("NUMBA_CACHE_DIR", "UAVNAV_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", numba.core.config.CACHE_DIR)   # restored after
    return monkeypatch


def test_numba_imported_first_is_pointed_there_too(clean_env: pytest.MonkeyPatch, tmp_path: Path) -> None:
    clean_env.setenv("UAVNAV_CACHE_DIR", str(tmp_path / "mine"))
    assert user_cache.configure() == tmp_path / "mine" / "numba"
    assert numba.core.config.CACHE_DIR == os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "mine" / "numba")


def test_the_users_own_numba_cache_dir_wins(clean_env: pytest.MonkeyPatch, tmp_path: Path) -> None:
    clean_env.setenv("NUMBA_CACHE_DIR", str(tmp_path / "own"))
    clean_env.setenv("UAVNAV_CACHE_DIR", str(tmp_path / "mine"))
    assert user_cache.configure() is None and os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "own")


def test_without_a_writable_cache_home_a_temp_dir_not_the_source(clean_env: pytest.MonkeyPatch,
                                                                  tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"        # a directory cannot be made under a file (not even by root)
    blocker.write_text("")
    clean_env.setenv("XDG_CACHE_HOME", str(blocker))
    clean_env.setattr(user_cache.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    got = user_cache.configure()
    assert got is not None and got.parent == tmp_path / "tmp" and got.is_dir()
