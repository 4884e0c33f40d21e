"""Applying a scanner calibration: calibrated mounts for the localizer, corrected scans.

What ``twin calibrate`` estimates (``twin.core.calibration``) enters the localizer in two
places: the extrinsics ``T_base_scanner`` (where each scanner sits) and the scans themselves
(every range minus the range offset, the stamp minus the time offset), as a real scanner
driver applies its calibration before anyone reads the data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from twin.core.bias import BiasModel
from twin.core.calibration import ScannerCalibration
from twin.core.scan import Scan, ScannerExtrinsics

Calibrations = Mapping[str, ScannerCalibration]


def by_name(scanners: Sequence[ScannerCalibration]) -> dict[str, ScannerCalibration]:
    return {s.name: s for s in scanners}


def calibrated_extrinsics(nominal: Sequence[ScannerExtrinsics], cal: Calibrations
                          ) -> list[ScannerExtrinsics]:
    """The nominal extrinsics with every calibrated scanner's mount replaced."""
    return [ScannerExtrinsics(e.name, cal[e.name].mount) if e.name in cal else e
            for e in nominal]


def correct_scan(scan: Scan, cal: Calibrations) -> Scan:
    """Ranges minus the range offset, stamp minus the time offset (scanners without an entry
    pass unchanged). NaN ranges stay NaN."""
    c = cal.get(scan.scanner)
    if c is None or (c.range_offset_m == 0.0 and c.time_offset_s == 0.0):
        return scan
    return replace(scan, t_s=scan.t_s - c.time_offset_s, ranges_m=scan.ranges_m - c.range_offset_m)


def correct_scans(scans: Sequence[Scan], cal: Calibrations) -> list[Scan]:
    return [correct_scan(s, cal) for s in scans]


def calibrated_bias(bias: BiasModel, cal: Calibrations) -> BiasModel:
    """The biases the localizer still has to consider once the scanners are calibrated: the
    mount and range-offset tolerances of the world give way to the calibration's own 1-sigma
    (the largest over the scanners), which is what is left unknown of them."""
    if not cal:
        return bias
    sd = np.sqrt(np.array([np.clip(np.diag(c.cov), 0.0, None) for c in cal.values()]))
    return replace(bias, mount_xy_sigma_m=float(sd[:, :2].max()),
                   mount_yaw_sigma_rad=float(sd[:, 2].max()),
                   range_offset_sigma_m=float(sd[:, 3].max()))
