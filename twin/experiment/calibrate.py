"""Scanner self-calibration on a pattern driven in the simulation (``twin calibrate``).

Drives the calibration pattern of :mod:`twin.mission.calibration` from the world's home pose
(no walls printed), detects and associates the reflectors with the NOMINAL extrinsics and
estimates every scanner's mount, range offset and time offset (:mod:`twin.core.calibration`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.calibration import CalibrationResult
from twin.core.landmarks import LandmarkMap
from twin.errors import InputError
from twin.world import World


@dataclass(frozen=True)
class CalibrationRun:
    result: CalibrationResult
    nominal: NDArray[np.float64]  # (n_scanners, 3) nominal mounts (x, y, yaw) in the base
    pattern: str  # the pattern driven, in words


def calibrate_world(world: World, lmap: LandmarkMap, seed: int, scan_hz: float,
                    map_file: str = "map") -> CalibrationRun:
    """Drive the pattern in ``world`` localizing against ``lmap`` and calibrate; ``map_file``
    names the map in the input error of a map the robot cannot localize in."""
    from twin.core.calibration import calibrate
    from twin.mission.calibration import PatternConfig, collect
    from twin.sim.simulation import Simulation

    pattern = PatternConfig(scan_hz=float(scan_hz))
    with Simulation(world) as sim:
        sim.walls.set_all(0)
        try:
            data = collect(sim, world, lmap, seed, pattern)
        except RuntimeError:
            raise InputError(map_file, "reflectors", "a map the robot localizes in along the "
                             "calibration pattern around the world's home pose") from None
    words = (f"kinematic, {len(pattern.segments())} segments of {pattern.segment_s} s from "
             f"home, {pattern.scan_hz} Hz")
    return CalibrationRun(calibrate(data), np.asarray(data.nominal, dtype=float), words)
