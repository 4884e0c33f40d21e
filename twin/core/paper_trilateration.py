"""The paper's closed-form pose from matched reflectors (Eqs. 19-23): each scanner's position
trilaterated from >= 3 centre ranges, its heading from the bearings, mapped to the base.

Kept and tested against the run-time start (``tests/test_trilateration.py``), not used at run
time: the localizer refines with :func:`twin.core.trilateration.refine_pose`. Eq. 19 gives the
position of the scanner (where the ranges start), not of the robot base; with two scanners the
paper does not say how they are combined: :func:`paper_pose` trilaterates each scanner with
>= 3 reflectors and averages the base poses they give.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import circular_mean, compose, inverse

if TYPE_CHECKING:
    from twin.core.trilateration import Observations

FloatArray = NDArray[np.float64]


def trilaterate_linear(landmark_xy: FloatArray, ranges_centre_m: FloatArray) -> FloatArray:
    """Eqs. 20-22: scanner position from >= 3 centre ranges (rho_i = h_i + D_r / 2).

    Subtracting the n-th circle from the i-th gives 2(x_i - x_n) x + 2(y_i - y_n) y =
    x_i^2 - x_n^2 + y_i^2 - y_n^2 + rho_n^2 - rho_i^2, i.e. Eq. 22's sign convention is right
    (b carries ``+rho_n^2 - rho_i^2``); Eq. 22 prints only two rows but there are n - 1.
    """
    p = np.asarray(landmark_xy, float)
    rho = np.asarray(ranges_centre_m, float)
    A = 2.0 * (p[:-1] - p[-1])
    b = (np.sum(p[:-1] ** 2, axis=1) - np.sum(p[-1] ** 2) + rho[-1] ** 2 - rho[:-1] ** 2)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)  # == (A^T A)^-1 A^T b, Eq. 20
    return np.asarray(sol)


def heading_from_bearings(landmark_xy: FloatArray, xy: FloatArray, bearings_rad: FloatArray,
                          weights: FloatArray | None = None) -> float:
    """Eq. 23 as a (weighted) circular mean: the paper's arithmetic mean wraps wrongly near +-pi."""
    d = np.asarray(landmark_xy, float) - np.asarray(xy, float)
    return circular_mean(np.arctan2(d[:, 1], d[:, 0]) - np.asarray(bearings_rad, float), weights)


def paper_pose(obs: Observations) -> FloatArray | None:
    """Eqs. 19-23 per scanner (>= 3 reflectors each), mapped to the base and averaged."""
    poses, counts = [], []
    for name in sorted(set(obs.scanner)):
        sel = np.array([s == name for s in obs.scanner])
        if np.count_nonzero(sel) < 3:
            continue
        o = obs.subset(sel)
        xy = trilaterate_linear(o.landmark_xy_m, o.z[:, 0])
        yaw = heading_from_bearings(o.landmark_xy_m, xy, o.z[:, 1])
        T_map_scanner = np.array([xy[0], xy[1], yaw])
        poses.append(compose(T_map_scanner, inverse(o.T_base_scanner[0])))
        counts.append(len(o))
    if not poses:
        return None
    P, w = np.array(poses), np.array(counts, float)
    return np.array([*(w @ P[:, :2] / w.sum()), circular_mean(P[:, 2], w)])
