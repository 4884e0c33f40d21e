"""Synthetic SLAM input (tests, ``scripts/bench_slam.py``): a robot path over stations with
range/bearing detections of point reflectors and noisy odometry, every draw from one Generator.

No occlusion and no field of view: every reflector within ``max_range_m`` of a scanner is
detected once per scan by that scanner (the R2000 sees 360 deg; walls are the mission's
business). Detections the caller marks unmapped (``unlabelled``: learned reflectors, decoys,
spurious echoes) come without an id.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import compose, inverse, wrap_angle_float
from twin.core.slam.backend import SlamStep

FloatArray = NDArray[np.float64]
#: Scanner mounts on the base (x, y, yaw): front-left and rear-right corners of a 2.4 x 1.4 m
#: footprint looking outwards (the robot model's layout, rounded).
EXTRINSICS = np.array([[1.1, 0.6, math.pi / 4], [-1.1, -0.6, -3 * math.pi / 4]])
#: A path over the paper world's plan (worlds/paper_workshop.yaml, 4.96 x 10.2 m from (0.9,
#: 1.43)): six stations (x, y, yaw) that together see all nine reflectors from every side.
PAPER_STATIONS = ((2.0, 3.0, 1.57), (4.5, 3.0, 1.57), (4.5, 7.0, 1.57), (2.0, 7.0, 3.14),
                  (2.0, 10.5, 0.0), (4.5, 11.0, 0.0))


@dataclass(frozen=True)
class SensorNoise:
    range_sigma_m: float = 0.005  # R2000 datasheet range noise (1 sigma)
    #: Centre bearing of a fitted reflector: the R2000's 0.1 deg beam spacing over the ~8 beams
    #: an 8 cm post spans at 5 m, about 0.1 deg / sqrt(8) ~ 0.6 mrad; 1 mrad is conservative.
    bearing_sigma_rad: float = 1e-3
    odo_frac: float = 0.01  # wheel odometry: 1 % of the motion (slip), per axis
    odo_floor: tuple[float, float, float] = (2e-4, 2e-4, 1e-4)  # m, m, rad per step at rest
    max_range_m: float = 30.0


def station_path(stations: Sequence[tuple[float, float, float]], n_rest: int,
                 n_drive: int) -> FloatArray:
    """(N, 3) true base poses: ``n_rest`` scans at each station, ``n_drive`` between."""
    out: list[FloatArray] = []
    for k, s in enumerate(stations):
        a = np.asarray(s, float)
        if k:
            b = np.asarray(stations[k - 1], float)
            dyaw = wrap_angle_float(float(a[2] - b[2]))
            for t in np.linspace(0.0, 1.0, n_drive + 2)[1:-1]:
                out.append(np.array([*(b[:2] + t * (a[:2] - b[:2])), b[2] + t * dyaw]))
        out += [a.copy() for _ in range(n_rest)]
    return np.array(out)


def simulate_steps(path: FloatArray, labelled: dict[str, FloatArray], rng: np.random.Generator,
                   noise: SensorNoise | None = None,
                   unlabelled: Callable[[int, FloatArray], FloatArray] | None = None,
                   tags: Sequence[str] | None = None,
                   extrinsics: FloatArray = EXTRINSICS) -> list[SlamStep]:
    """One :class:`SlamStep` per pose after the first; ``unlabelled(k, T_true)`` gives the
    (j, 2) map-frame points seen at pose k without an id; ``extrinsics`` (s, 3) the scanners'
    T_base_scanner."""
    nz = noise or SensorNoise()
    ids = list(labelled)
    xy_all = np.array([labelled[i] for i in ids], float).reshape(-1, 2)
    R = np.diag([nz.range_sigma_m**2, nz.bearing_sigma_rad**2])
    steps = []
    for k in range(1, len(path)):
        rel = compose(inverse(path[k - 1]), path[k])
        sig = nz.odo_frac * np.abs(rel) + np.asarray(nz.odo_floor)
        odo = rel + rng.normal(0.0, sig)
        extra = (np.zeros((0, 2)) if unlabelled is None
                 else np.asarray(unlabelled(k, path[k]), float).reshape(-1, 2))
        pts = np.vstack([xy_all, extra])
        names: list[str | None] = [*ids, *([None] * len(extra))]
        Tbs, z, lab = [], [], []
        for e in np.asarray(extrinsics, float):
            S = compose(path[k], e)
            d = pts - S[:2]
            r = np.hypot(d[:, 0], d[:, 1])
            b = np.arctan2(d[:, 1], d[:, 0]) - S[2]
            for j in np.flatnonzero(r <= nz.max_range_m):
                Tbs.append(e)
                z.append([r[j] + rng.normal(0.0, nz.range_sigma_m),
                          wrap_angle_float(float(b[j]) + rng.normal(0.0, nz.bearing_sigma_rad))])
                lab.append(names[j])
        n = len(z)
        steps.append(SlamStep(odo, np.diag(sig**2), np.array(Tbs).reshape(n, 3),
                              np.array(z).reshape(n, 2), np.broadcast_to(R, (n, 2, 2)).copy(),
                              tuple(lab), tags[k] if tags is not None else ""))
    return steps
