"""numba's compiled kernels go to the user's cache directory, never beside the package's source: a cache
in ``site-packages/uavnav/`` outlives an uninstall and then shadows the real package (issue 29)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

KERNEL = textwrap.dedent("""
    from numba import njit

    @njit(cache=True)
    def twice(x):
        return 2 * x
""")


def _run(tmp_path: Path, env_extra: dict[str, str], *, numba_first: bool = False) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "kernel_mod.py").write_text(KERNEL)
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "UAVNAV_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(env_extra, HOME=str(tmp_path / "home"))
    code = ("import numba\n" if numba_first else "") + (
        "import sys; sys.path.insert(0, sys.argv[1])\n"
        "import uavnav, kernel_mod\nassert kernel_mod.twice(21) == 42\n")
    subprocess.run([sys.executable, "-c", code, str(pkg)], cwd=REPO, env=env, check=True, timeout=120)
    assert not list(pkg.rglob("*.nbi")), "numba wrote its cache beside the source"


@pytest.mark.parametrize("numba_first", [False, True], ids=["uavnav-first", "numba-first"])
def test_kernels_are_cached_under_xdg_cache_home(tmp_path: Path, numba_first: bool) -> None:
    _run(tmp_path, {"XDG_CACHE_HOME": str(tmp_path / "xdg")}, numba_first=numba_first)
    assert list((tmp_path / "xdg" / "uavnav" / "numba").rglob("kernel_mod.twice-*.nbi"))


def test_an_override_and_the_users_own_numba_cache_dir_win(tmp_path: Path) -> None:
    _run(tmp_path, {"UAVNAV_CACHE_DIR": str(tmp_path / "mine"), "XDG_CACHE_HOME": str(tmp_path / "xdg")})
    assert list((tmp_path / "mine" / "numba").rglob("*.nbi")) and not (tmp_path / "xdg").exists()
    (tmp_path / "pkg").rename(tmp_path / "pkg1")
    _run(tmp_path, {"NUMBA_CACHE_DIR": str(tmp_path / "numba_own"), "UAVNAV_CACHE_DIR": str(tmp_path / "m2")})
    assert list((tmp_path / "numba_own").rglob("*.nbi")) and not (tmp_path / "m2").exists()


def test_without_a_writable_cache_home_the_cache_goes_to_a_temp_dir_not_beside_the_source(
        tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"        # a directory cannot be made under a file (not even by root)
    blocker.write_text("")
    (tmp_path / "tmp").mkdir()
    _run(tmp_path, {"XDG_CACHE_HOME": str(blocker), "TMPDIR": str(tmp_path / "tmp")})
    assert list((tmp_path / "tmp").glob("uavnav-cache-*/**/*.nbi"))
