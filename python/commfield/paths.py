"""Where a ground robot can drive: free space among obstacles and shortest free paths.

The compiled core (``cpp/include/commfield/paths.hpp``) holds the numerics:

- :func:`free_space_mask` / :func:`inflate`: the cells a robot may not occupy - obstacle
  cells taller than the robot, inflated by its footprint radius (a cell is blocked when
  the disk of that radius about its centre overlaps an obstacle cell's square);
- :func:`distance_field`: 8-connected Dijkstra over the free cells from one cell, side
  steps of length h and diagonal steps of sqrt(2) h, a diagonal only when both side cells
  it passes are free (no corner cutting); +inf where unreachable;
- :func:`shortest_path`: one shortest path as the centres of the cells it passes (not
  smoothed: consecutive centres are neighbours, so the polyline stays in free cells and
  its length is the field's distance).

The mission kernel uses the same functions: ``MissionConfig.blocked`` is such a mask.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validation import positive
from .grid import Grid

__all__ = ["distance_field", "free_space_mask", "inflate", "segment_free", "shortest_path"]


def _grid(grid: Any) -> Any:
    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a commfield.Grid, got {type(grid).__name__}")
    return grid._core


def _mask(grid: Grid, mask: Any, name: str) -> NDArray[np.bool_]:
    a = np.asarray(mask)
    if a.dtype != np.bool_:
        raise ValueError(
            f"{name} must be a boolean array of shape {grid.shape}, got dtype {a.dtype}"
        )
    if a.shape != grid.shape:
        raise ValueError(f"{name} must have the grid's shape {grid.shape}, got {a.shape}")
    return np.ascontiguousarray(a)


def _cell(grid: Grid, cell: Any, name: str) -> tuple[int, int]:
    try:
        i, j = (int(v) for v in cell)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a cell (i, j) of two integers, got {cell!r}") from None
    nx, ny = grid.shape
    if not (0 <= i < nx and 0 <= j < ny):
        raise ValueError(f"{name} = ({i}, {j}) must lie in the grid [0, {nx}) x [0, {ny})")
    return i, j


def inflate(grid: Grid, obstacle: Any, radius: float) -> NDArray[np.bool_]:
    """Obstacle cells and every cell whose centre is nearer than ``radius`` (m) to one."""
    g = _grid(grid)
    r = positive(radius, "radius", allow_zero=True)
    return np.asarray(_core.inflate_obstacles(g, _mask(grid, obstacle, "obstacle"), r))


def free_space_mask(
    grid: Grid, heights: Any, robot_height: float = 0.0, footprint: float = 0.0
) -> NDArray[np.bool_]:
    """Blocked cells for a robot: tops above ``robot_height`` (m), inflated by ``footprint`` (m).

    ``heights`` is an ``(nx, ny)`` array of obstacle tops above the ground (e.g.
    :attr:`commfield.Obstacles.heights`). Returns ``True`` where the robot may not be.
    """
    g = _grid(grid)
    h = np.ascontiguousarray(np.asarray(heights, dtype=np.float64))
    if h.shape != grid.shape:
        raise ValueError(f"heights must have the grid's shape {grid.shape}, got {h.shape}")
    rh = positive(robot_height, "robot_height", allow_zero=True)
    fp = positive(footprint, "footprint", allow_zero=True)
    return np.asarray(_core.blocked_cells(g, h, rh, fp))


def distance_field(
    grid: Grid, blocked: Any, source: Any, *, offset: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Shortest free path lengths (m) from cell ``source = (i, j)`` to every cell.

    Returns ``(distance, next)``, both ``(nx, ny)``: +inf where a cell is blocked or
    unreachable; ``next`` holds the flat index ``i * ny + j`` of the neighbour one edge
    nearer the source (-1 at the source and where unreachable). ``offset`` (m) is added to
    every distance. Raises ValueError for a blocked or outside source.
    """
    g = _grid(grid)
    i, j = _cell(grid, source, "source")
    off = positive(offset, "offset", allow_zero=True)
    d, nxt = _core.distance_field(g, _mask(grid, blocked, "blocked"), i, j, off)
    return np.asarray(d), np.asarray(nxt)


def shortest_path(
    grid: Grid, blocked: Any, start: Any, goal: Any
) -> tuple[NDArray[np.float64], float]:
    """A shortest free path from cell ``start`` to cell ``goal`` (both ``(i, j)``).

    Returns ``(points, length)``: the ``(m, 2)`` centres of the cells the path passes,
    start first, and its length (m); ``(0, 2)`` and ``inf`` when the goal is unreachable.
    """
    g = _grid(grid)
    si, sj = _cell(grid, start, "start")
    gi, gj = _cell(grid, goal, "goal")
    pts, length = _core.shortest_path(g, _mask(grid, blocked, "blocked"), si, sj, gi, gj)
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2), float(length)


def segment_free(grid: Grid, blocked: Any, a: Any, b: Any) -> bool:
    """Whether the segment from point ``a`` to point ``b`` (m) enters only free cells."""
    g = _grid(grid)
    pa = np.asarray(a, dtype=np.float64).reshape(2)
    pb = np.asarray(b, dtype=np.float64).reshape(2)
    if not (np.all(np.isfinite(pa)) and np.all(np.isfinite(pb))):
        raise ValueError(f"a and b must be finite points, got {pa.tolist()} and {pb.tolist()}")
    if not bool(np.all(grid.contains(np.stack([pa, pb])))):
        raise ValueError(
            f"a and b must lie inside the workspace, got {pa.tolist()} and {pb.tolist()}"
        )
    return bool(_core.segment_free(g, _mask(grid, blocked, "blocked"), pa, pb))
