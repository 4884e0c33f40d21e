"""What the R2000 puts on the wire: whole millimetres and integer echo amplitudes.

The R2000 reports distances in whole millimetres and integer amplitudes (datasheet: Pepperl+Fuchs
R2000 Ethernet protocol), which its ROS driver publishes as float32 metres. Both scanner
emulations (ideal and imperfect) output exactly these values, so a recorded
``sensor_msgs/LaserScan`` carries the scan the estimator saw, bit for bit (``twin replay``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

RANGE_RESOLUTION_M = 1e-3


def wire_ranges(ranges_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ranges rounded to the millimetre and through float32 (NaN stays NaN)."""
    q = np.round(ranges_m / RANGE_RESOLUTION_M) * RANGE_RESOLUTION_M
    return np.asarray(q.astype(np.float32).astype(np.float64))


def wire_amplitudes(amp: NDArray[np.float64]) -> NDArray[np.float64]:
    """Integer echo amplitudes."""
    return np.asarray(np.round(amp))
