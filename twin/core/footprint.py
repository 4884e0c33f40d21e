"""Sight lines through the robot's own footprint (one implementation for the run-time monitor,
``twin.robot.monitor``, and the CRLB's visible observations, ``twin.core.crlb``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def footprint_blocks(scan_xy: FloatArray, targets_xy: FloatArray, half_xy: Sequence[float], *,
                     margin_m: float, pocket_m: float) -> NDArray[np.bool_]:
    """In the base frame: do the sight lines ``scan_xy -> targets_xy[i]`` cross the robot's
    footprint (centred rectangle of half sides ``half_xy`` grown by ``margin_m``, which may be
    negative) farther than ``pocket_m`` from the scanner? (Liang-Barsky clipping of each
    segment to the rectangle.)"""
    d = targets_xy - scan_xy[None, :]
    L = np.linalg.norm(d, axis=1)
    t0 = np.minimum(pocket_m / np.maximum(L, 1e-12), 1.0)
    t1 = np.ones(len(d))
    for k in range(2):
        h = float(half_xy[k]) + margin_m
        p, q = d[:, k], scan_xy[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (-h - q) / p, (h - q) / p
        lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
        par = p == 0.0  # parallel to this pair of sides: inside the slab or never
        inside = abs(q) <= h
        lo = np.where(par, np.where(inside, -np.inf, np.inf), lo)
        hi = np.where(par, np.where(inside, np.inf, -np.inf), hi)
        t0, t1 = np.maximum(t0, lo), np.minimum(t1, hi)
    return (t0 < t1) & (L > pocket_m)
