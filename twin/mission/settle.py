"""Behaviour: settle at a station, then the paper's repeated measurement (Sec. 3.2.2).

The base is held at zero twist for ``settle_s``, the buffer of recent scans is emptied and
filled again with ``repeat_count`` scans per scanner taken while standing; the localizer solves
them jointly with the EKF as prior. Sees only the closed loop (estimate and clock).
"""

from __future__ import annotations

import numpy as np

from twin.core.localizer import PoseEstimate
from twin.mission.closed_loop import ClosedLoop


def settle_and_measure(loop: ClosedLoop, settle_s: float, scan_hz: float) -> PoseEstimate:
    zero = np.zeros(3)
    t_end = loop.time_s + settle_s
    while loop.time_s < t_end:
        loop.tick(scan_hz, zero)
    loop.forget_scans()
    while len(loop.recent) < loop.repeat_count * loop.n_scanners:
        loop.tick(scan_hz, zero)
    return loop.measure()
