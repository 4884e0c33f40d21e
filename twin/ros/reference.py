"""A reference trajectory for a replay: a TUM file of an external measurement (total station
tracking a prism, motion capture) for a bag without ``/ground_truth/pose``, and the time
association of estimates with reference samples.

File: one pose per line, ``t x y z qx qy qz qw`` (TUM, as evo writes it), ``t`` in seconds on
the bag's clock (the header stamps), the pose of ``base_link`` in the ``map`` frame (a total
station set up on the site's reference network measures in map coordinates; its prism's
lever arm to ``base_link`` applied); ``#`` comments and blank lines are skipped. The planar
pose is (x, y, heading of the quaternion); z, roll and pitch are not compared.

Association (:func:`associate`): each estimate takes the reference sample nearest in time,
if it is within ``max_dt_s`` (default :data:`REFERENCE_MAX_DT_S`); estimates without one are
left out and counted. No interpolation: the error is that of the nearest measured pose.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.errors import InputError
from twin.ros.conventions import quaternion_yaw

FloatArray = NDArray[np.float64]
# evo's default association window (evo.core.sync.associate_trajectories, max_diff = 0.01 s):
# a 0.25 m/s robot moves 2.5 mm in it, below the DIN 18202 12 mm tolerance it is judged against
REFERENCE_MAX_DT_S = 0.01


def load_reference_tum(path: str | Path) -> FloatArray:
    """(n, 4) t_s, x_m, y_m, yaw_rad of a TUM file, sorted by time (see the module doc)."""
    src = str(path)
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(src, "<file>", f"a readable TUM text file ({type(exc).__name__})"
                         ) from None
    rows: list[tuple[float, float, float, float]] = []
    for k, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        try:
            v = [float(p) for p in parts]
        except ValueError:
            v = []
        q = v[4:8]
        if len(v) != 8 or not all(map(math.isfinite, v)) or math.hypot(*q) < 0.5:
            raise InputError(src, f"line {k}", "8 finite numbers 't x y z qx qy qz qw' with a "
                                               f"unit quaternion, got {line.strip()[:60]!r}")
        rows.append((v[0], v[1], v[2], quaternion_yaw(*q)))
    if not rows:
        raise InputError(src, "<file>", "at least one pose 't x y z qx qy qz qw'")
    ref = np.array(rows, float)
    return np.asarray(ref[np.argsort(ref[:, 0], kind="stable")])


def associate(est: FloatArray, ref: FloatArray, max_dt_s: float) -> FloatArray:
    """(m, 5) t, ex, ey, |e_xy|, e_yaw of the estimates ``est`` (n, 4: t, x, y, yaw) with a
    reference sample (``ref`` (k, 4), sorted by time) within ``max_dt_s``; m <= n."""
    if len(ref) == 0 or len(est) == 0:
        return np.zeros((0, 5))
    j = np.clip(np.searchsorted(ref[:, 0], est[:, 0]), 1, len(ref) - 1) if len(ref) > 1 \
        else np.zeros(len(est), int)
    if len(ref) > 1:
        j = np.where(np.abs(ref[j - 1, 0] - est[:, 0]) <= np.abs(ref[j, 0] - est[:, 0]),
                     j - 1, j)
    ok = np.abs(ref[j, 0] - est[:, 0]) <= max_dt_s
    e, t = est[ok], ref[j[ok]]
    d = e[:, 1:3] - t[:, 1:3]
    return np.column_stack([e[:, 0], d, np.hypot(d[:, 0], d[:, 1]),
                            wrap_angle(e[:, 3] - t[:, 3])])
