"""The plain reference searches of ``benchmarks/planner.py``: a straightforward 26-neighbour numba Lazy
Theta* and A*, written independently of uavnav's kernels (no shared code), so uavnav's times have a
yardstick measured in the same run on the same worlds.

Both use the same rules as uavnav's searches, so they solve the same problem: a move to a neighbour needs
the neighbour and every cell of the unit block it crosses free (no corner cutting); Lazy Theta*'s line of
sight is the strict one (no point of the segment in the closed cube of an occupied cell), walked with an
integer Amanatides–Woo traversal between cell centres (where the segment crosses an edge or a corner,
every cell sharing it is tested). Open list: a binary heap of (f, node) with lazy deletion.

    lazy_theta_plain(occ, start, goal) -> (path (N, 3) int or None, expanded)
    astar_plain(occ, start, goal)      -> (path (N, 3) int or None, expanded)
"""

from __future__ import annotations

import itertools

import numpy as np
from numba import njit


def _grid(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Blocked flags padded with one blocked layer (flat), and the flat strides."""
    pad = np.ones(tuple(s + 2 for s in occ.shape), dtype=np.uint8)
    pad[1:-1, 1:-1, 1:-1] = occ
    sx, sy = (occ.shape[1] + 2) * (occ.shape[2] + 2), occ.shape[2] + 2
    return pad.ravel(), np.array([sx, sy, 1], dtype=np.int64)


def _moves(strides: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per move: flat offset, length, and the block cells that must be free (padded with 0: the cell
    itself, free)."""
    off, step, need = [], [], []
    for d in itertools.product((-1, 0, 1), repeat=3):
        if d == (0, 0, 0):
            continue
        axes = [i for i in range(3) if d[i]]
        cells = []
        for sub in itertools.product((0, 1), repeat=len(axes)):
            if 0 < sum(sub) < len(axes):
                c = [0, 0, 0]
                for ax, on in zip(axes, sub, strict=True):
                    c[ax] = d[ax] * on
                cells.append(int(np.dot(c, strides)))
        off.append(int(np.dot(d, strides)))
        step.append(np.sqrt(len(axes)))
        need.append(cells + [0] * (6 - len(cells)))
    return np.array(off, dtype=np.int64), np.array(step), np.array(need, dtype=np.int64)


@njit(cache=True)
def _push(hk: np.ndarray, hn: np.ndarray, n: int, key: float, node: int) -> int:
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= key:
            break
        hk[i], hn[i] = hk[p], hn[p]
        i = p
    hk[i], hn[i] = key, node
    return n + 1


@njit(cache=True)
def _pop(hk: np.ndarray, hn: np.ndarray, n: int) -> tuple[int, int]:
    top = hn[0]
    n -= 1
    key, node = hk[n], hn[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and hk[c + 1] < hk[c]:
            c += 1
        if hk[c] >= key:
            break
        hk[i], hn[i] = hk[c], hn[c]
        i = c
    hk[i], hn[i] = key, node
    return top, n


@njit(cache=True)
def _los(blk: np.ndarray, sx: int, sy: int, ax: int, ay: int, az: int, bx: int, by: int, bz: int) -> bool:
    """Strict line of sight between two cell centres (integer Amanatides–Woo; ties test every cell)."""
    nx, ny, nz = abs(bx - ax), abs(by - ay), abs(bz - az)
    stx = sx if bx > ax else -sx
    sty = sy if by > ay else -sy
    stz = 1 if bz > az else -1
    # next crossing of axis i at t = (2 j_i + 1) / (2 n_i): compared as (2 j_i + 1) · (product of the others)
    px = max(ny, 1) * max(nz, 1)
    py = max(nx, 1) * max(nz, 1)
    pz = max(nx, 1) * max(ny, 1)
    big = 1 << 62
    tx = px if nx > 0 else big
    ty = py if ny > 0 else big
    tz = pz if nz > 0 else big
    u = (ax + 1) * sx + (ay + 1) * sy + az + 1
    if blk[u]:
        return False
    ix = iy = iz = 0
    while ix < nx or iy < ny or iz < nz:
        t = min(tx, ty, tz)
        mx, my, mz = tx == t, ty == t, tz == t
        if mx + my + mz == 1:
            u += stx if mx else (sty if my else stz)
            if blk[u]:
                return False
        else:  # an edge or a corner: every cell sharing it
            dx = stx if mx else 0
            dy = sty if my else 0
            dz = stz if mz else 0
            if blk[u + dx] or blk[u + dy] or blk[u + dz] or blk[u + dx + dy] or blk[u + dx + dz] \
                    or blk[u + dy + dz] or blk[u + dx + dy + dz]:
                return False
            u += dx + dy + dz
        if mx:
            ix += 1
            tx = tx + 2 * px if ix < nx else big
        if my:
            iy += 1
            ty = ty + 2 * py if iy < ny else big
        if mz:
            iz += 1
            tz = tz + 2 * pz if iz < nz else big
    return True


@njit(cache=True)
def _ok(blk: np.ndarray, u: int, m: int, off: np.ndarray, need: np.ndarray) -> bool:
    if blk[u + off[m]]:
        return False
    for j in range(6):  # noqa: SIM110 (numba compiles the loop, not a generator)
        if blk[u + need[m, j]]:
            return False
    return True


@njit(cache=True)
def _theta(blk: np.ndarray, strides: np.ndarray, s: int, g: int, off: np.ndarray, need: np.ndarray,
           theta: bool, step: np.ndarray) -> tuple[np.ndarray, int]:
    n = blk.size
    sx, sy = strides[0], strides[1]
    gc = np.empty(n)
    par = np.empty(n, dtype=np.int64)
    state = np.zeros(n, dtype=np.uint8)  # 0 unseen, 1 open, 2 closed
    hk = np.empty(1 << 16)
    hn = np.empty(1 << 16, dtype=np.int64)
    gx, gy, gz = g // sx, (g % sx) // sy, g % sy
    gc[s], par[s], state[s] = 0.0, s, 1
    size = _push(hk, hn, 0, 0.0, s)
    expanded = 0
    while size > 0:
        u, size = _pop(hk, hn, size)
        if state[u] == 2:
            continue
        ux, uy, uz = u // sx, (u % sx) // sy, u % sy
        p = par[u]
        if theta and p != u:
            px, py, pz = p // sx, (p % sx) // sy, p % sy
            if not _los(blk, sx, sy, px - 1, py - 1, pz - 1, ux - 1, uy - 1, uz - 1):
                best, arg = np.inf, -1
                for m in range(26):
                    v = u + off[m]
                    if state[v] == 2 and _ok(blk, u, m, off, need):
                        c = gc[v] + step[m]
                        if c < best:
                            best, arg = c, v
                par[u], gc[u] = arg, best
        state[u] = 2
        if u == g:
            break
        expanded += 1
        pu = par[u] if theta else u
        px, py, pz = pu // sx, (pu % sx) // sy, pu % sy
        for m in range(26):
            v = u + off[m]
            if state[v] == 2 or not _ok(blk, u, m, off, need):
                continue
            vx, vy, vz = v // sx, (v % sx) // sy, v % sy
            if theta:
                ex, ey, ez = vx - px, vy - py, vz - pz
                gv = gc[pu] + np.sqrt(float(ex * ex + ey * ey + ez * ez))
            else:
                gv = gc[u] + step[m]
            if state[v] == 0 or gv < gc[v]:
                state[v] = 1
                gc[v], par[v] = gv, pu
                ex, ey, ez = abs(vx - gx), abs(vy - gy), abs(vz - gz)
                if theta:
                    h = np.sqrt(float(ex * ex + ey * ey + ez * ez))
                else:
                    lo, hi = min(ex, ey, ez), max(ex, ey, ez)
                    mid = ex + ey + ez - lo - hi
                    h = 1.7320508075688772 * lo + 1.4142135623730951 * (mid - lo) + (hi - mid)
                if size == len(hk):
                    hk2, hn2 = np.empty(2 * size), np.empty(2 * size, dtype=np.int64)
                    for i in range(size):
                        hk2[i], hn2[i] = hk[i], hn[i]
                    hk, hn = hk2, hn2
                size = _push(hk, hn, size, gv + h, v)
    if state[g] != 2:
        return np.empty(0, dtype=np.int64), expanded
    k, u = 1, g
    while u != s:
        u, k = par[u], k + 1
    out = np.empty(k, dtype=np.int64)
    u = g
    for i in range(k - 1, -1, -1):
        out[i], u = u, par[u]
    return out, expanded


def _run(occ: np.ndarray, start, goal, theta: bool) -> tuple[np.ndarray | None, int]:
    blk, strides = _grid(np.asarray(occ, dtype=bool))
    off, step, need = _moves(strides)
    s = int((np.asarray(start) + 1) @ strides)
    g = int((np.asarray(goal) + 1) @ strides)
    nodes, expanded = _theta(blk, strides, s, g, off, need, theta, step)
    if len(nodes) == 0:
        return None, expanded
    x, r = np.divmod(nodes, strides[0])
    y, z = np.divmod(r, strides[1])
    return np.stack([x - 1, y - 1, z - 1], axis=1), expanded


def lazy_theta_plain(occ: np.ndarray, start, goal) -> tuple[np.ndarray | None, int]:
    """Lazy Theta* (Nash, Koenig & Tovey 2010), Euclidean heuristic."""
    return _run(occ, start, goal, True)


def astar_plain(occ: np.ndarray, start, goal) -> tuple[np.ndarray | None, int]:
    """26-neighbour A*, octile heuristic."""
    return _run(occ, start, goal, False)
