"""The path planner's configuration space: an occupancy grid of the site (pure numpy/scipy).

Obstacles (printed walls where they really stand, reflectors, world objects) are points swept
by a disc; the grid marks the cells they touch. The configuration space at a heading is the
grid dilated by the footprint rectangle at that heading plus a clearance (an FFT convolution,
:func:`dilate`); the one of a turn on the spot is the grid dilated by the footprint's swept
kernel (rectangles every ``TURN_STEP_RAD``; between two of them a corner cuts at most
R (1 - cos(step / 2)) = 1.3 mm inside, R = 1.39 m, less than the kernel's half-cell
conservatism). The search on it is :mod:`twin.robot.grid_search`, the planner
:mod:`twin.robot.path_planner`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from twin.core.geometry import transform_points, unrotate_xy, wrap_angle
from twin.errors import InputError
from twin.world.limits import MAX_GRID_CELLS

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


TURN_STEP_RAD = math.radians(5.0)


@dataclass(frozen=True)
class Obstacle:
    """Points (n, 2) [m] swept by a disc of ``radius_m`` (a wall centreline, a reflector)."""

    points_xy: FloatArray
    radius_m: float


def polyline_obstacle(polyline: FloatArray, half_width_m: float, spacing_m: float) -> Obstacle:
    """A wall centreline (m, 2) as densely sampled points with the half wall thickness."""
    pts = [polyline[:1]]
    for a, b in zip(polyline[:-1], polyline[1:], strict=True):
        n = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / spacing_m)))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        pts.append(a + t * (b - a))
    return Obstacle(np.concatenate(pts, axis=0), half_width_m)


def box_obstacle(centre_xy: Sequence[float], half_xy: Sequence[float], yaw_rad: float,
                 spacing_m: float) -> Obstacle:
    """A filled rectangle as sampled points (radius: half a sample spacing)."""
    hx, hy = float(half_xy[0]), float(half_xy[1])
    u = np.linspace(-hx, hx, max(2, int(math.ceil(2 * hx / spacing_m)) + 1))
    v = np.linspace(-hy, hy, max(2, int(math.ceil(2 * hy / spacing_m)) + 1))
    U, V = np.meshgrid(u, v)
    T = (float(centre_xy[0]), float(centre_xy[1]), yaw_rad)
    return Obstacle(transform_points(T, np.stack([U.ravel(), V.ravel()], axis=1)),
                    0.5 * spacing_m)


def rect_kernel(length_m: float, width_m: float, yaw_rad: float, margin_m: float,
                cell_m: float) -> BoolArray:
    """Cells (centred kernel) covered by the footprint rectangle grown by ``margin_m``."""
    hx, hy = 0.5 * length_m + margin_m, 0.5 * width_m + margin_m
    R = math.hypot(hx, hy)
    n = int(math.ceil(R / cell_m)) + 1
    g = np.arange(-n, n + 1) * cell_m
    X, Y = np.meshgrid(g, g, indexing="ij")
    lx, ly = unrotate_xy(yaw_rad, X, Y)  # the footprint frame
    half = 0.5 * cell_m * math.sqrt(2.0)  # conservative: a cell touching the rectangle counts
    return np.asarray((np.abs(lx) <= hx + half) & (np.abs(ly) <= hy + half))


def dilate(occupied: BoolArray, kernel: BoolArray) -> BoolArray:
    """Binary dilation of ``occupied`` by a point-symmetric odd-sized ``kernel`` (outside the
    grid counts as free), as an FFT convolution: ``ndimage.binary_dilation`` costs grid x kernel
    cells (0.12 s for the paper site's 200 x 300 grid and 60 x 60 kernel), this O(n log n)
    (``tests/test_mission_units.py`` checks both give the same cells)."""
    if not occupied.any():
        return np.zeros_like(occupied)
    counts = signal.fftconvolve(occupied.astype(float), kernel.astype(float), mode="same")
    return np.asarray(counts > 0.5)  # integer counts; FFT rounding is ~1e-12


class OccupancyGrid:
    """Occupancy grid of a site and its configuration spaces for a rectangular footprint."""

    def __init__(self, bounds_xy: tuple[float, float, float, float],
                 obstacles: Sequence[Obstacle], footprint_m: tuple[float, float],
                 cell_m: float = 0.05) -> None:
        x0, y0, x1, y1 = bounds_xy
        self.origin = np.array([x0, y0], float)
        self.cell_m = float(cell_m)
        self.shape = (int(math.ceil((x1 - x0) / cell_m)) + 1,
                      int(math.ceil((y1 - y0) / cell_m)) + 1)
        if not self.shape[0] * self.shape[1] <= MAX_GRID_CELLS:  # before anything is made
            raise InputError("plan", f"{x1 - x0:.4g} x {y1 - y0:.4g} m", f"a site of at most "
                             f"{MAX_GRID_CELLS} cells of {cell_m} m for the path planner "
                             f"(this one needs {self.shape[0] * self.shape[1]:.3g})")
        self.footprint_m = (float(footprint_m[0]), float(footprint_m[1]))
        occ = np.zeros(self.shape, dtype=bool)
        # Each obstacle point marks the cells within its radius (+ half a cell: conservative).
        for ob in obstacles:
            if ob.points_xy.size == 0:
                continue
            r = ob.radius_m + 0.5 * cell_m
            k = int(math.ceil(r / cell_m))
            offs = np.arange(-k, k + 1)
            di, dj = np.meshgrid(offs, offs, indexing="ij")
            ij = np.round((ob.points_xy - self.origin) / cell_m).astype(int)
            centres = ij[:, None, :] + np.stack([di.ravel(), dj.ravel()], 1)[None]
            cxy = centres * cell_m + self.origin
            near = np.linalg.norm(cxy - ob.points_xy[:, None, :], axis=2) <= r + 1e-9
            c = centres[near]
            ok = ((c[:, 0] >= 0) & (c[:, 0] < self.shape[0])
                  & (c[:, 1] >= 0) & (c[:, 1] < self.shape[1]))
            occ[c[ok, 0], c[ok, 1]] = True
        self.occupied = occ

    # -- grid helpers ----------------------------------------------------------------------
    def cell(self, xy: ArrayLike) -> tuple[int, int]:
        ij = np.round((np.asarray(xy, float)[:2] - self.origin) / self.cell_m).astype(int)
        return int(ij[0]), int(ij[1])

    def xy(self, ij: tuple[int, int]) -> FloatArray:
        return self.origin + np.asarray(ij, float) * self.cell_m

    def inside(self, ij: tuple[int, int]) -> bool:
        return 0 <= ij[0] < self.shape[0] and 0 <= ij[1] < self.shape[1]

    def cspace(self, yaw_rad: float, clearance_m: float) -> BoolArray:
        """True where the footprint centred on the cell (at ``yaw_rad``) would hit something."""
        k = rect_kernel(*self.footprint_m, yaw_rad, clearance_m, self.cell_m)
        return self._border(np.asarray(dilate(self.occupied, k)), k)

    def _border(self, blocked: BoolArray, k: BoolArray) -> BoolArray:
        """The footprint must stay on the grid: a border of the kernel's half size is blocked."""
        hi, hj = (k.shape[0] - 1) // 2, (k.shape[1] - 1) // 2
        ii, jj = np.nonzero(k)
        mi = int(np.abs(ii - hi).max()) if ii.size else 0
        mj = int(np.abs(jj - hj).max()) if jj.size else 0
        if mi:
            blocked[:mi, :] = True
            blocked[-mi:, :] = True
        if mj:
            blocked[:, :mj] = True
            blocked[:, -mj:] = True
        return blocked

    def turn_cspace(self, yaw_from_rad: float, yaw_to_rad: float, clearance_m: float
                    ) -> BoolArray:
        """True where turning on the spot from one heading to the other (the shorter way)
        would hit something: the grid dilated by the footprint's swept kernel."""
        d = float(wrap_angle(yaw_to_rad - yaw_from_rad))
        n = max(1, int(math.ceil(abs(d) / TURN_STEP_RAD)))
        k = np.zeros((1, 1), dtype=bool)
        for yaw in yaw_from_rad + d * np.linspace(0.0, 1.0, n + 1):
            kk = rect_kernel(*self.footprint_m, float(yaw), clearance_m, self.cell_m)
            if kk.shape[0] > k.shape[0]:
                kk, k = k, kk
            o = (k.shape[0] - kk.shape[0]) // 2
            k[o:o + kk.shape[0], o:o + kk.shape[1]] |= kk
        return self._border(np.asarray(dilate(self.occupied, k)), k)

    def line_free(self, blocked: BoolArray, a: FloatArray, b: FloatArray) -> bool:
        n = max(2, int(math.ceil(float(np.linalg.norm(b - a)) / (0.5 * self.cell_m))) + 1)
        pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        ij = np.round((pts - self.origin) / self.cell_m).astype(int)
        if (ij < 0).any() or (ij[:, 0] >= self.shape[0]).any() or (ij[:, 1] >= self.shape[1]).any():
            return False
        return not bool(blocked[ij[:, 0], ij[:, 1]].any())
