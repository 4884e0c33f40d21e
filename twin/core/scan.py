"""One laser scan as plain arrays: the contract between the simulator (or a real
scanner driver) and the estimation core."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Scan:
    """A single 360-degree scan of one scanner.

    Attributes:
        scanner: scanner name, e.g. ``"scanner_front_left"``.
        t_s: timestamp of the scan in seconds.
        angles_rad: (n,) beam angles in the scanner frame (counter-clockwise, 0 = scanner +x).
        ranges_m: (n,) measured ranges; NaN where the beam had no return.
        intensity: (n,) echo amplitude (R2000-like 32..4095 scale); NaN without return.
        flag: (n,) bool, True where the intensity passed the reflector threshold.
        self_hit: (n,) bool, True where the beam hit the robot's own body or arm.
        pose_world: (3,) ground-truth scanner pose ``(x_m, y_m, yaw_rad)`` in the world;
            NaN when unknown (real data). The estimation core never reads it.
        beam_time_s: optional (n,) acquisition time of each beam relative to ``t_s`` (the
            head sweeps 360 deg in 1 / rate s); None: every beam at ``t_s`` (ideal scanner).
    """

    scanner: str
    t_s: float
    angles_rad: NDArray[np.float64]
    ranges_m: NDArray[np.float64]
    intensity: NDArray[np.float64]
    flag: NDArray[np.bool_]
    self_hit: NDArray[np.bool_]
    pose_world: NDArray[np.float64]
    beam_time_s: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = self.angles_rad.shape[0]
        for name in ("ranges_m", "intensity", "flag", "self_hit"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"Scan.{name} must have shape ({n},)")
        if self.beam_time_s is not None and self.beam_time_s.shape != (n,):
            raise ValueError(f"Scan.beam_time_s must have shape ({n},)")


@dataclass(frozen=True)
class ScannerExtrinsics:
    """Mounting of a scanner on the base: ``T_base_scanner = (x_m, y_m, yaw_rad)``."""

    name: str
    T_base_scanner: tuple[float, float, float]
