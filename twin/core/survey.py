"""Reflector survey (paper Sec. 3.1.1, Eq. 1): measured pair distances and their checks.

The paper fixes the global frame with two gauge reflectors: l1 at the origin and l2 on the
+x axis, "measured accurately" (Eq. 1). Every other quantity is a measured pair distance
``d_lij``. :func:`simulate_survey` draws them from ground truth with Gaussian noise
``sigma_m + sigma_rel * distance``; :mod:`twin.core.initial_map` turns them into the
paper's "original" map (Eqs. 2-3).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from twin.errors import InputError

FloatArray = NDArray[np.float64]


class MapError(InputError):
    """A survey or map that cannot define every reflector; names the reflector and why."""


@dataclass(frozen=True)
class Measurement:
    """One measured distance between reflector centres ``a`` and ``b`` (the edge d_ab, Eq. 4)."""

    a: str
    b: str
    distance_m: float
    sigma_m: float


@dataclass(frozen=True)
class Survey:
    """All the measurements of one site.

    Attributes:
        ids: every reflector of the site (gauge included), in map order.
        measurements: measured pair distances (edges of the graph of Fig. 7).
        gauge: the two reflectors whose positions are known exactly (l1, l2 in the paper).
        gauge_xy: their positions, ``((x1_m, y1_m), (x2_m, y2_m))``.
    """

    ids: tuple[str, ...]
    measurements: tuple[Measurement, ...]
    gauge: tuple[str, str]
    gauge_xy: tuple[tuple[float, float], tuple[float, float]]

    @classmethod
    def of_map(cls, ids: Sequence[str], measurements: Sequence[Measurement],
               gauge: tuple[str, str], xy_m: FloatArray) -> Survey:
        """The survey a map was solved from: its reflectors ``ids`` (rows of ``xy_m``), its
        measurements, and the gauge at the map's own positions of it."""
        index = list(ids)
        gxy = tuple((float(xy_m[index.index(g)][0]), float(xy_m[index.index(g)][1]))
                    for g in gauge)
        return cls(ids=tuple(ids), measurements=tuple(measurements), gauge=gauge,
                   gauge_xy=gxy)  # type: ignore[arg-type]

    @property
    def baseline_m(self) -> float:
        (x1, y1), (x2, y2) = self.gauge_xy
        return math.hypot(x2 - x1, y2 - y1)


def _pair_key(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


def validate_survey(survey: Survey, source: str = "survey") -> None:
    """Raise :class:`MapError` naming the bad reflector or measurement; return if usable."""
    known = set(survey.ids)
    if len(known) != len(survey.ids):
        dup = next(i for i in survey.ids if survey.ids.count(i) > 1)
        raise MapError(source, dup, "reflector ids must be unique")
    g1, g2 = survey.gauge
    for g in survey.gauge:
        if g not in known:
            raise MapError(source, "gauge", f"gauge reflector {g!r} is not a known reflector")
    if g1 == g2 or survey.baseline_m <= 0.0:
        raise MapError(source, "gauge", "two distinct gauge reflectors at distinct positions")
    seen: set[tuple[str, str]] = set()
    for i, m in enumerate(survey.measurements):
        key = f"measurements[{i}]"
        for end in (m.a, m.b):
            if end not in known:
                raise MapError(source, f"{key}: {end}", "unknown reflector id in measurement")
        if m.a == m.b:
            raise MapError(source, f"{key}: {m.a}", "a distance needs two different reflectors")
        if not (math.isfinite(m.distance_m) and m.distance_m > 0.0):
            raise MapError(source, f"{key}: {m.a}-{m.b}", "distance_m must be finite and > 0")
        if not (math.isfinite(m.sigma_m) and m.sigma_m > 0.0):
            raise MapError(source, f"{key}: {m.a}-{m.b}", "sigma_m must be finite and > 0")
        pk = _pair_key(m.a, m.b)
        if pk in seen:
            raise MapError(source, f"{key}: {m.a}-{m.b}", "each pair may be measured only once")
        seen.add(pk)
        if pk == _pair_key(g1, g2) and abs(m.distance_m - survey.baseline_m) > 5.0 * m.sigma_m:
            raise MapError(
                source,
                f"{key}: {m.a}-{m.b}",
                f"gauge distance {m.distance_m:.4f} m contradicts the gauge baseline "
                f"{survey.baseline_m:.4f} m by more than 5 sigma",
            )


def simulate_survey(
    ids: Sequence[str],
    xy_m: ArrayLike,
    rng: np.random.Generator,
    *,
    gauge: tuple[str, str] = ("l1", "l2"),
    sigma_m: float = 0.01,
    sigma_rel: float = 0.0,
    max_range_m: float | None = None,
    pairs: Sequence[tuple[str, str]] | None = None,
    blunders: Sequence[tuple[str, str, float]] = (),
    source: str = "survey",
) -> Survey:
    """Measure pair distances between true reflector centres.

    Args:
        ids: reflector ids, row i of ``xy_m`` belongs to ``ids[i]``.
        xy_m: (k, 2) true centres in metres (the world frame; the gauge is taken from here).
        rng: the only source of randomness.
        gauge: the two reflectors known exactly; their mutual distance is not measured.
        sigma_m, sigma_rel: noise std ``sigma_m + sigma_rel * distance`` (Gaussian), also the
            ``sigma_m`` stated in each :class:`Measurement`.
        max_range_m: measure only pairs closer than this (ignored when ``pairs`` is given).
        pairs: explicit pairs to measure; default: all pairs (within ``max_range_m``).
        blunders: ``(a, b, offset_m)`` gross errors added to the measured pair ``a-b``.
    """
    names = tuple(str(i) for i in ids)
    xy = np.asarray(xy_m, dtype=float)
    if xy.shape != (len(names), 2):
        raise MapError(source, "xy_m", f"shape ({len(names)}, 2) for {len(names)} reflectors")
    if not (sigma_m > 0.0 and sigma_rel >= 0.0):
        raise MapError(source, "sigma_m", "sigma_m > 0 and sigma_rel >= 0")
    index = {n: i for i, n in enumerate(names)}
    for g in gauge:
        if g not in index:
            raise MapError(source, "gauge", f"gauge reflector {g!r} is not a known reflector")
    gkey = _pair_key(*gauge)
    if pairs is None:
        ia, ib = np.triu_indices(len(names), k=1)
        dist = np.hypot(*(xy[ia] - xy[ib]).T)
        if max_range_m is not None:
            keep = dist <= max_range_m
            ia, ib = ia[keep], ib[keep]
        todo = [(names[a], names[b]) for a, b in zip(ia.tolist(), ib.tolist(), strict=True)]
    else:
        todo = [(str(a), str(b)) for a, b in pairs]
    todo = [p for p in todo if _pair_key(*p) != gkey]
    for i, (a, b) in enumerate(todo):
        for end in (a, b):
            if end not in index:
                raise MapError(source, f"pairs[{i}]: {end}", "unknown reflector id in pair list")
    offsets: dict[tuple[str, str], float] = {}
    measured = {_pair_key(*p) for p in todo}
    for a, b, off in blunders:
        if _pair_key(a, b) not in measured:
            raise MapError(source, f"blunders: {a}-{b}", "a blunder on a measured pair")
        offsets[_pair_key(a, b)] = float(off)
    ja = np.array([index[a] for a, _ in todo], dtype=int)
    jb = np.array([index[b] for _, b in todo], dtype=int)
    true_d = np.hypot(*(xy[ja] - xy[jb]).T) if todo else np.zeros(0)
    sig = sigma_m + sigma_rel * true_d
    meas = true_d + sig * rng.standard_normal(len(todo))
    out = tuple(
        Measurement(a, b, float(d) + offsets.get(_pair_key(a, b), 0.0), float(s))
        for (a, b), d, s in zip(todo, meas, sig, strict=True)
    )
    g1, g2 = index[gauge[0]], index[gauge[1]]
    gxy = ((float(xy[g1, 0]), float(xy[g1, 1])), (float(xy[g2, 0]), float(xy[g2, 1])))
    survey = Survey(ids=names, measurements=out, gauge=(gauge[0], gauge[1]), gauge_xy=gxy)
    validate_survey(survey, source)
    return survey
