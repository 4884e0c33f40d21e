"""Per-reflector consistency: decoys beside a reflector now, and the map against time.

* :func:`doubled_reflectors`: a mapped reflector with two or more detections of ONE scan
  close to it (a pole with reflective tape beside the reflector, a vest) cannot be told from
  its decoy by position: the reflector is flagged and its observations left out of the fix.
* :class:`ReflectorMonitor`: fed once per fix, it keeps for every mapped reflector the
  recent normalised innovations (NIS against the map), the times it was expected but not
  seen, and the detections that no mapped reflector explains; it names a reflector as
  ``moved`` (NIS persistently above the gate, or excluded by the separation test),
  ``missing`` (expected visible, not seen, several times running) and reports ``unmapped``
  places where a detection keeps appearing. Plain numpy: usable on recorded real scans.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from twin.core.gates import CHI2_GATE_2DOF

FloatArray = NDArray[np.float64]

#: Assumption: a decoy that the detector can separate from the reflector stands at least a
#: beam-cluster apart (> 2 diameters, 0.16 m for D_r = 0.08 m); beyond 0.5 m the tracking
#: gate around a well-known pose (a few cm) tells them apart by position.
DECOY_RADIUS_M = 0.5


def squared_distances(points_m: FloatArray, landmarks_xy_m: FloatArray) -> FloatArray:
    """(n, k) squared distance of each point to each landmark (same frame), m^2."""
    diff = points_m[:, None, :] - landmarks_xy_m[None, :, :]
    return (diff * diff).sum(axis=2)


def doubled_reflectors(points_map_m: FloatArray, scan_id: NDArray[np.intp],
                       landmarks_xy_m: FloatArray, radius_m: float = DECOY_RADIUS_M,
                       d2: FloatArray | None = None) -> tuple[int, ...]:
    """Map rows with two or more detections of one scan within ``radius_m`` that are nearer
    to this reflector than to any other (detections in the map frame at the current fix).
    ``d2``: their :func:`squared_distances`, when the caller has them already."""
    if points_map_m.shape[0] < 2 or landmarks_xy_m.shape[0] == 0:
        return ()
    if d2 is None:
        d2 = squared_distances(points_map_m, landmarks_xy_m)
    nearest = d2.argmin(axis=1)
    close = d2.min(axis=1) <= radius_m * radius_m
    # (scan, reflector) of every close detection; a pair seen twice is a doubled reflector
    seen: set[tuple[int, int]] = set()
    out: set[int] = set()
    for key in zip(scan_id[close].tolist(), nearest[close].tolist(), strict=True):
        if key in seen:
            out.add(key[1])
        seen.add(key)
    return tuple(sorted(out))


def merged_clusters(width_rad: FloatArray, range_m: FloatArray, spacing_rad: FloatArray,
                    diameter_m: float) -> NDArray[np.bool_]:
    """Detections wider than ONE cylinder of ``diameter_m`` can light: a second target
    standing in the same cluster (a reflective pole a few cm beside the reflector, merged with
    it by the beam spacing), whose centre fit is pulled towards it. A cylinder of angular size
    ``a = 2 asin(R / range)`` lights at most ``floor(a / spacing) + 1`` beams; the cluster's
    width (first-to-last beam plus one spacing, twin.core.detection) is then at most that many
    spacings. Margins: 5 % on ``a`` (the fitted range's noise) and half a spacing (rounding of
    the beam angles). It is the "second target inside the gate" the detector cannot resolve:
    the reflector is a decoy fault, left out like :func:`doubled_reflectors`. A beam footprint
    wider than a spacing (twin.world.imperfections) lights edge beams too: more false flags,
    an availability cost, never a missed decoy."""
    R = 0.5 * diameter_m
    a = 2.0 * np.arcsin(np.minimum(1.0, R / np.maximum(range_m, R)))
    s = np.maximum(spacing_rad, 1e-12)
    max_beams = np.floor(1.05 * a / s) + 1.0
    return np.asarray(width_rad > (max_beams + 0.5) * s)


@dataclass(frozen=True)
class MonitorConfig:
    # The tracking gate (chi2(2 dof) 99.9 %); a reflector is called moved when a majority of
    # its last `window` fixes exceeds it (one blunder does not).
    nis_gate: float = CHI2_GATE_2DOF
    window: int = 5
    # Assumption: 3 fixes running without the reflector where it must be visible (one can be
    # a person walking past it).
    missing_after: int = 3
    # Assumption: an unmapped detection seen in 3 fixes within 0.2 m of one place is a target.
    unmapped_after: int = 3
    unmapped_radius_m: float = 0.2


@dataclass
class _Track:
    nis: deque[float]
    misses: int = 0
    excluded: int = 0


@dataclass
class ReflectorMonitor:
    """Consistency of every mapped reflector over time (see the module doc)."""

    ids: tuple[str, ...]
    config: MonitorConfig = field(default_factory=MonitorConfig)

    def __post_init__(self) -> None:
        w = self.config.window
        self._tracks = {i: _Track(deque(maxlen=w)) for i in self.ids}
        self._unmapped: list[tuple[FloatArray, int]] = []

    def update(self, nis_by_id: dict[str, float], expected_visible: Iterable[str],
               excluded: Iterable[str] = (),
               unexplained_map_m: FloatArray | None = None) -> None:
        """One fix: the NIS of each used reflector, the ids that must have been seen (in range,
        line of sight free: the caller's knowledge), those the fix excluded, and the map-frame
        positions of detections no mapped reflector explains."""
        seen = set(nis_by_id) | set(excluded)
        expected_visible = list(expected_visible)
        for rid in (seen | set(expected_visible)) - set(self._tracks):
            self._tracks[rid] = _Track(deque(maxlen=self.config.window))  # learned online
        for rid, v in nis_by_id.items():
            self._tracks[rid].nis.append(float(v))
            self._tracks[rid].misses = 0
        for rid in excluded:
            self._tracks[rid].excluded += 1
            self._tracks[rid].nis.append(float("inf"))
        for rid in expected_visible:
            if rid not in seen:
                self._tracks[rid].misses += 1
        if unexplained_map_m is not None:
            self._add_unmapped(np.asarray(unexplained_map_m, float).reshape(-1, 2))

    def _add_unmapped(self, pts: FloatArray) -> None:
        r = self.config.unmapped_radius_m
        for p in pts:
            for k, (q, n) in enumerate(self._unmapped):
                if float(np.hypot(*(p - q))) <= r:
                    self._unmapped[k] = ((q * n + p) / (n + 1), n + 1)
                    break
            else:
                self._unmapped.append((p.copy(), 1))

    def moved(self) -> tuple[str, ...]:
        """Reflectors with a majority of a full window above the gate (on a full window the
        median NIS above it). Counting the high fixes, not the median of a short window, keeps
        two early exclusions of a good reflector (a biased map at the first stations) from
        naming it before a third fix agrees."""
        cfg = self.config
        need = cfg.window // 2 + 1
        return tuple(rid for rid, t in self._tracks.items()
                     if sum(v > cfg.nis_gate for v in t.nis) >= need)

    def missing(self) -> tuple[str, ...]:
        n = self.config.missing_after
        return tuple(rid for rid, t in self._tracks.items() if t.misses >= n)

    def unmapped(self) -> tuple[tuple[float, float], ...]:
        n = self.config.unmapped_after
        return tuple((float(q[0]), float(q[1])) for q, c in self._unmapped if c >= n)

    def faults(self) -> tuple[str, ...]:
        """One line per fault, for the station report."""
        out = [f"reflector {r} moved (innovations above the gate)" for r in self.moved()]
        out += [f"reflector {r} missing (not seen where it must be visible)"
                for r in self.missing()]
        out += [f"unmapped reflective target at ({x:.2f}, {y:.2f}) m" for x, y in self.unmapped()]
        return tuple(out)


def nis_by_reflector(ids: Sequence[str], landmark_index: NDArray[np.intp],
                     nis: FloatArray) -> dict[str, float]:
    """Mean NIS of each reflector's observations of one fix."""
    li = np.asarray(landmark_index, dtype=np.intp)
    total = np.bincount(li, weights=nis).tolist()  # one pass instead of a mask per reflector
    count = np.bincount(li).tolist()
    return {ids[m]: total[m] / c for m, c in enumerate(count) if c}
