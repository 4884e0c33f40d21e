"""A :class:`Simulation` whose scanner driver applies a calibration (``twin calibrate``).

The localizer and the mission read the robot through ``extrinsics()`` and ``scan()``; here
``extrinsics()`` returns the calibrated mounts instead of the nominal ones and every scan comes
with its ranges and stamp corrected (:mod:`twin.core.calibrated`), as a real scanner driver
applies its calibration. Physics, ray casts and the truth are untouched.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from twin.core.bias import BiasModel
from twin.core.calibrated import by_name, calibrated_bias, calibrated_extrinsics, correct_scans
from twin.core.calibration import ScannerCalibration
from twin.core.scan import Scan, ScannerExtrinsics
from twin.sim.builder import DEFAULT_CHUNK_M
from twin.sim.simulation import Simulation
from twin.world.schema import World


class CalibratedSimulation(Simulation):
    def __init__(self, world: World, calibration: Sequence[ScannerCalibration],
                 chunk_m: float = DEFAULT_CHUNK_M, threads: bool = True) -> None:
        super().__init__(world, chunk_m, threads)
        self.calibration = by_name(calibration)
        unknown = set(self.calibration) - {s.name for s in self.scanners}
        if unknown:
            raise KeyError(f"calibration for scanners the robot does not have: {sorted(unknown)}")

    def extrinsics(self) -> list[ScannerExtrinsics]:
        return calibrated_extrinsics(super().extrinsics(), self.calibration)

    def considered_bias(self, bias: BiasModel) -> BiasModel:
        return calibrated_bias(bias, self.calibration)

    def scan(self, rng: np.random.Generator) -> list[Scan]:
        return correct_scans(super().scan(rng), self.calibration)
