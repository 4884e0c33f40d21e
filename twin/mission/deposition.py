"""Deposition from the true nozzle path, and the print's integrity check (issue 17, items 1-2).

While the arm prints, every control tick pairs the DESIGN point the pump is extruding for (the
nominal world target at the planned printed length) with the TRUE nozzle tip. Material lands
under the real tip, so each chunk of a layer (:class:`twin.sim.walls.Chunk`) is laid by the
rigid plan transform that best maps its design samples onto the true tip positions (a 2D
Kabsch fit, :func:`twin.core.matching.kabsch_2d`) and raised by the mean height error of the
tip: the as-built wall carries localization, base motion on its legs, arm tracking and IK misses.

Integrity: the robot compares the tip with its planned path in the frame of the base at the
print start (its encoders and forward kinematics; the same error ``nozzle_rms_m`` reports). A
deviation beyond ``MissionConfig.nozzle_tolerance_m`` (``DEFAULT_NOZZLE_TOLERANCE_M``, 15 mm,
an assumption stated there) stops the print: :class:`PrintFailure` says where (unit, layer,
path position) and why (the deviation, and an IK miss when the planned joint waypoint itself
missed its target by more than the tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.matching import kabsch_2d
from twin.sim.wall_chunks import Chunk

FloatArray = NDArray[np.float64]



@dataclass(frozen=True)
class PrintFailure:
    """Where and why a print was stopped."""

    unit: str
    layer: int  # 0-based
    s_m: float  # path position along the layer
    deviation_m: float  # nozzle tip off its planned path
    tolerance_m: float
    ik_miss_m: float  # planned waypoint's own IK error (0 when the IK reached it)

    @property
    def reason(self) -> str:
        why = (f"IK miss ({self.ik_miss_m * 1e3:.0f} mm short of the target)"
               if self.ik_miss_m > self.tolerance_m else "arm off its path")
        return (f"print failed: unit {self.unit} layer {self.layer + 1} at s={self.s_m:.2f} m: "
                f"nozzle {self.deviation_m * 1e3:.1f} mm off (tolerance "
                f"{self.tolerance_m * 1e3:.0f} mm), {why}")


@dataclass(frozen=True)
class PrintReport:
    """What :class:`~twin.mission.printer.Printer` hands the station report."""

    placement_error_m: float
    nozzle_rms_m: float  # NaN in fast mode
    failure: PrintFailure | None = None


def chunk_index(chunks: list[Chunk], length_m: float, printed_m: float, start: int = 0) -> int:
    """Index of the chunk the nozzle deposits at ``printed_m`` (all layers' path length), the
    search starting at chunk ``start`` (printing only moves forward)."""
    for i in range(start, len(chunks)):
        if printed_m <= chunks[i].layer * length_m + chunks[i].s1_m + 1e-9:
            return i
    return len(chunks) - 1


class DepositionRecorder:
    """Design and true tip samples per chunk; the chunk's as-built transform from them."""

    def __init__(self, chunks: list[Chunk], length_m: float) -> None:
        self.chunks, self.length_m = chunks, length_m
        self.design: list[list[list[float]]] = [[] for _ in chunks]
        self.tip: list[list[list[float]]] = [[] for _ in chunks]
        self.placed = 0  # chunks before this index are laid
        self._at = 0  # the chunk the last sample went to

    def add(self, printed_m: float, design_xyz: list[float], tip_xyz: list[float]) -> None:
        i = self._at = chunk_index(self.chunks, self.length_m, printed_m, self._at)
        self.design[i].append(design_xyz)
        self.tip[i].append(tip_xyz)

    def completed(self, printed_m: float) -> list[int]:
        """Chunks finished by ``printed_m`` and not laid yet (marks them laid)."""
        out = []
        L = self.length_m
        while (self.placed < len(self.chunks)
               and self.chunks[self.placed].layer * L + self.chunks[self.placed].s1_m
               <= printed_m + 1e-9):
            out.append(self.placed)
            self.placed += 1
        return out

    def transform(self, i: int) -> tuple[FloatArray, float] | None:
        """(x, y, yaw) plan transform design -> as built, and the height error; None without
        samples (the chunk keeps its unit's rigid placement)."""
        if not self.design[i]:
            return None
        P, Q = np.asarray(self.design[i], float), np.asarray(self.tip[i], float)
        dz = float(np.mean(Q[:, 2] - P[:, 2]))
        if len(P) < 2 or float(np.ptp(P[:, :2], axis=0).max()) < 1e-6:
            d = np.mean(Q[:, :2] - P[:, :2], axis=0)  # one point: translation only
            return np.array([d[0], d[1], 0.0]), dz
        return kabsch_2d(P[None, :, :2], Q[None, :, :2])[0], dz
