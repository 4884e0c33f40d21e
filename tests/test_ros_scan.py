"""LaserScan -> Scan as the replay reads any bag: angle conventions, REP-117 invalid ranges,
the reflector flag from the intensity threshold."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rosbags")

from twin.ros import messages as M  # noqa: E402
from twin.ros.bagread import scan_from_msg  # noqa: E402

THRESHOLD = 1200.0


def _msg(n: int, angle_min: float, ranges: np.ndarray, inten: np.ndarray) -> object:
    T = M.TYPESTORE.types
    inc = np.float32(2 * math.pi / n)
    return T[M.LASER_SCAN](header=M.header(1_500_000_000, "/laser"),
                           angle_min=float(np.float32(angle_min)),
                           angle_max=float(np.float32(angle_min + (n - 1) * inc)),
                           angle_increment=float(inc), time_increment=1.0 / 50 / n,
                           scan_time=0.02, range_min=0.1, range_max=30.0,
                           ranges=ranges.astype(np.float32),
                           intensities=inten.astype(np.float32))


@pytest.mark.parametrize("n, angle_min", [(3600, -math.pi), (720, 0.0), (1000, -math.pi / 2)])
def test_full_turn_angles_are_exact(n: int, angle_min: float) -> None:
    """The float32 fields are snapped to the exact full circle: each beam's angle equals the
    float64 angle the scanner used (to float64 rounding), counter-clockwise from +x."""
    s = scan_from_msg(_msg(n, angle_min, np.full(n, 5.0), np.full(n, 100.0)), THRESHOLD)
    want = angle_min + np.arange(n) * (2 * math.pi / n)
    np.testing.assert_allclose(np.exp(1j * s.angles_rad), np.exp(1j * want), atol=1e-12)
    assert s.scanner == "laser" and s.t_s == 1.5
    assert np.all(s.angles_rad >= -math.pi) and np.all(s.angles_rad < math.pi)


def test_invalid_ranges_and_flags() -> None:
    n = 8
    r = np.array([5.0, np.inf, -np.inf, np.nan, 0.05, 31.0, 2.5, 29.9])
    i = np.array([2000.0, 3000.0, 3000.0, 3000.0, 3000.0, 3000.0, 1199.0, 1200.0])
    s = scan_from_msg(_msg(n, 0.0, r, i), THRESHOLD)
    valid = np.array([1, 0, 0, 0, 0, 0, 1, 1], bool)  # REP-117 + [range_min, range_max]
    assert np.array_equal(np.isfinite(s.ranges_m), valid)
    assert np.array_equal(np.isfinite(s.intensity), valid)
    assert s.flag.tolist() == [True, False, False, False, False, False, False, True]
    assert not s.self_hit.any() and np.all(np.isnan(s.pose_world))


def test_scan_without_intensities_has_no_flags() -> None:
    n = 16
    msg = _msg(n, 0.0, np.full(n, 4.0), np.zeros(0))
    s = scan_from_msg(msg, THRESHOLD)
    assert not s.flag.any() and np.all(np.isnan(s.intensity))
