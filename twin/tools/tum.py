"""TUM trajectory files (``t x y z qx qy qz qw``, read by evo): the one writer of the live
mission's ``traj_est.tum``/``traj_truth.tum`` and the replay's ``traj_est.tum``.

Planar poses: z = 0 and the quaternion of the yaw about +z. Stamps are written to the
nanosecond (the bag's stamps are whole nanoseconds), positions and quaternions at full
precision (``repr``: the shortest text that reads back as the same float), so a live and a
replayed trajectory can be compared bit for bit from their files.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from twin.tools.scanfile import write_text_atomic


def tum_text(traj: NDArray[np.float64]) -> str:
    """(n, 4) t_s, x_m, y_m, yaw_rad as TUM lines."""
    return "".join(f"{t:.9f} {x!r} {y!r} 0.0 0.0 0.0 {math.sin(0.5 * a)!r} {math.cos(0.5 * a)!r}\n"
                   for t, x, y, a in np.asarray(traj, float).reshape(-1, 4).tolist())


def write_tum(path: str | Path, traj: NDArray[np.float64]) -> None:
    """Write :func:`tum_text` through a temporary file and a rename."""
    write_text_atomic(path, tum_text(traj))
