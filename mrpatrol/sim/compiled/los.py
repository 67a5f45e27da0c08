"""The ``line_of_sight`` radio model (:class:`~mrpatrol.sim.channels.LineOfSight`) in numba.

:func:`los_blocked` is ``LineOfSight._blocked`` for one segment, with the same floating-point
operations in the same order, so its answer is the Python model's for every pair of
endpoints (no draws: the model is a pure function of the two positions):

* the clearance pass — ``n = max(1, ceil(hypot(d) / h))`` pieces (``np.hypot`` is libm's
  ``hypot`` in numpy and numba alike), samples ``a + (k / n)·d``, a sample on a blocking
  cell blocks, a piece whose two ends have clearance ≥ ``need`` = ⌈h/2⌉ + 2 is clear;
* the walk of the remaining pieces — :func:`~mrpatrol.sim.channels.supercover_many`
  (Amanatides & Woo 1987): the start cell, then the grid-line crossings of both axes in
  the order of their line parameter ``(line − start) / d`` (a stable sort of the x
  crossings followed by the y ones: x first on equal parameters, here a merge of the two
  ascending lists), plus the corner cell when two consecutive crossings of different axes
  lie within 1e-12; cells outside the image do not block.

The grid (:func:`los_grid`) is the model's own padded clearance (chessboard distance to
the nearest blocking cell, computed by the channel, one source of truth) capped at
``need``, as ``int8``: a cell of the image blocks iff its clearance is 0, so one array
serves both passes. It travels in the kernel's ``radio_gs`` slot (Gilbert–Elliott's link
matrix), which keeps one kernel signature.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

#: the largest ``need`` (⌈sample_cells / 2⌉ + 2) an ``int8`` grid holds: sample_cells ≤ 250
MAX_NEED = 127
#: the clearance of a sample outside the padded grid (Python: the int32 maximum)
FAR = 1 << 30


def los_need(sample_cells: float) -> int:
    """``need`` of ``LineOfSight._blocked``: a piece clears when both ends are this far from walls."""
    return math.ceil(sample_cells / 2) + 2


def los_grid(ch: Any) -> tuple[np.ndarray, tuple[float, float, float, float, float, float]]:
    """The capped clearance grid of a built :class:`LineOfSight` ``ch`` and its six numbers
    ``(origin x, origin y, resolution, sample_cells, pad, need)``."""
    need = los_need(ch.params.sample_cells)
    if need > MAX_NEED:
        raise ValueError(f"need {need} does not fit the int8 grid")  # support.py falls back first
    grid = np.ascontiguousarray(np.minimum(ch.clearance, need).astype(np.int8))
    ox, oy = ch.floorplan.origin
    return grid, (float(ox), float(oy), float(ch.floorplan.resolution), float(ch.params.sample_cells),
                  float(ch._pad), float(need))


@njit(cache=True, nogil=True)
def _cell_blocks(grid, pad, c, r):
    """Whether image cell (column ``c``, row ``r`` from the bottom) blocks (outside: no)."""
    hh, ww = grid.shape
    if r < 0 or r >= hh - 2 * pad or c < 0 or c >= ww - 2 * pad:
        return False
    return grid[r + pad, c + pad] == 0


@njit(cache=True, nogil=True)
def _crossing(c0, k, step, start, d):
    """The line parameter of the ``k``-th grid line (1-based) crossed on one axis."""
    line = c0 + k if step > 0 else c0 - k + 1
    return (line - start) / d


@njit(cache=True, nogil=True)
def walk_blocked(grid, pad, u0, w0, u1, w1):
    """Whether the supercover of segment (u0, w0)–(u1, w1) (cell coordinates) touches a
    blocking cell: ``supercover_many`` and ``_touches`` for one segment."""
    c, r = math.floor(u0), math.floor(w0)
    if _cell_blocks(grid, pad, c, r):
        return True
    du, dw = u1 - u0, w1 - w0
    nx = abs(math.floor(u1) - c) if du != 0 else 0
    ny = abs(math.floor(w1) - r) if dw != 0 else 0
    sx = 1 if du > 0 else -1
    sy = 1 if dw > 0 else -1
    c0, r0 = c, r
    ix, iy = 1, 1
    tx = _crossing(c0, ix, sx, u0, du) if nx > 0 else 0.0
    ty = _crossing(r0, iy, sy, w0, dw) if ny > 0 else 0.0
    have_prev = False
    prev_x = False  # the previous crossing's axis
    prev_t = 0.0
    prev_c, prev_r = c, r  # the cell before the previous crossing
    while ix <= nx or iy <= ny:
        take_x = iy > ny or (ix <= nx and tx <= ty)
        before_c, before_r = c, r
        if take_x:
            t = tx
            c += sx
            ix += 1
            if ix <= nx:
                tx = _crossing(c0, ix, sx, u0, du)
        else:
            t = ty
            r += sy
            iy += 1
            if iy <= ny:
                ty = _crossing(r0, iy, sy, w0, dw)
        if _cell_blocks(grid, pad, c, r):
            return True
        if have_prev and prev_x != take_x and t - prev_t <= 1e-12:
            # a corner: the cell before the pair plus the second step only
            if take_x:
                if _cell_blocks(grid, pad, prev_c + sx, prev_r):
                    return True
            elif _cell_blocks(grid, pad, prev_c, prev_r + sy):
                return True
        have_prev, prev_x, prev_t = True, take_x, t
        prev_c, prev_r = before_c, before_r
    return False


@njit(cache=True, nogil=True)
def _clearance(grid, pad, px, py):
    """The grid's clearance at the sample (px, py) (cell coordinates); far outside it."""
    hh, ww = grid.shape
    i, j = math.floor(px) + pad, math.floor(py) + pad
    if j < 0 or j >= hh or i < 0 or i >= ww:
        return FAR
    return np.int64(grid[j, i])


@njit(cache=True, nogil=True)
def los_blocked(grid, pad, h, need, ax, ay, bx, by):
    """``LineOfSight._blocked`` for the segment (ax, ay)–(bx, by) in cell coordinates."""
    if h <= 0:
        return walk_blocked(grid, pad, ax, ay, bx, by)
    dx, dy = bx - ax, by - ay
    n = np.int64(max(1.0, np.ceil(np.hypot(dx, dy) / h)))
    f = 0 / n  # sample 0: a + (0 / n)·d, as numpy computes it
    px, py = ax + f * dx, ay + f * dy
    cl = _clearance(grid, pad, px, py)
    if cl == 0:
        return True
    for k in range(1, n + 1):
        f = k / n
        qx, qy = ax + f * dx, ay + f * dy
        cq = _clearance(grid, pad, qx, qy)
        if cq == 0:
            return True
        if (cl < need or cq < need) and walk_blocked(grid, pad, px, py, qx, qy):
            return True
        px, py, cl = qx, qy, cq
    return False
