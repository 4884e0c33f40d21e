"""Unit tests of the mission building blocks: planner, controller, printing geometry."""

from __future__ import annotations

import numpy as np
import pytest

from twin.core.geometry import compose
from twin.mission.printing import base_frame_paths, placement_error_m, print_offset
from twin.robot.controller import BaseController, ControllerConfig
from twin.robot.occupancy import dilate, polyline_obstacle, rect_kernel
from twin.robot.path_planner import GridPathPlanner, PlanningError
from twin.world.units import distance_to_footprint

FOOT = (2.4, 1.4)


def _wall_planner(gap: bool) -> tuple[GridPathPlanner, np.ndarray]:
    """A wall across the field at x = 5 (y 0..10), with a 2.5 m door at y 4..6.5 if gap."""
    if gap:
        polys = [np.array([[5.0, 0.0], [5.0, 4.0]]), np.array([[5.0, 6.5], [5.0, 10.0]])]
    else:
        polys = [np.array([[5.0, 0.0], [5.0, 10.0]])]
    obs = [polyline_obstacle(p, 0.06, 0.025) for p in polys]
    pts = np.concatenate([o.points_xy for o in obs])
    return GridPathPlanner((0.0, 0.0, 10.0, 10.0), obs, FOOT, 0.05), pts


def test_planner_path_avoids_walls_with_footprint() -> None:
    planner, pts = _wall_planner(gap=True)
    path = planner.plan((2.5, 2.0), (7.5, 8.0), 0.0, (0.1,))
    assert path.clearance_m == pytest.approx(0.1)
    wp = path.waypoints
    np.testing.assert_allclose(wp[0], (2.5, 2.0), atol=1e-12)
    np.testing.assert_allclose(wp[-1], (7.5, 8.0), atol=1e-12)
    # densely along the path the footprint keeps the clearance (less half a cell of rounding)
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        for t in np.linspace(0.0, 1.0, 50):
            p = a + t * (b - a)
            gap = distance_to_footprint(pts, p[0], p[1], 0.0, *FOOT).min() - 0.06
            assert gap >= 0.1 - 0.025 - 1e-9


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, 33.0, -121.0])
@pytest.mark.parametrize("clearance_m", [0.0, 0.1])
def test_fft_dilation_equals_binary_dilation(yaw_deg: float, clearance_m: float) -> None:
    from scipy import ndimage

    rng = np.random.default_rng(int(abs(yaw_deg)) + 7)
    occ = rng.random((120, 90)) < 0.01
    occ[0, :5] = occ[-1, -3:] = True  # obstacles on the border: the kernel leaves the grid
    k = rect_kernel(2.4, 1.4, np.deg2rad(yaw_deg), clearance_m, 0.05)
    np.testing.assert_array_equal(dilate(occ, k), ndimage.binary_dilation(occ, structure=k))
    assert not dilate(np.zeros_like(occ), k).any()


def test_planner_fails_cleanly_without_path() -> None:
    planner, _ = _wall_planner(gap=False)
    with pytest.raises(PlanningError, match="no path"):
        planner.plan((2.5, 5.0), (7.5, 5.0), 0.0, (0.1, 0.0))
    door, _ = _wall_planner(gap=True)
    # heading 0: the 1.4 m side crosses the 2.5 m door; heading 90 deg: 2.4 m + 2 x 0.1 m
    # clearance does not fit
    assert door.plan((2.5, 5.25), (7.5, 5.25), 0.0, (0.1,)).length_m >= 5.0
    with pytest.raises(PlanningError):
        door.plan((2.5, 5.25), (7.5, 5.25), np.pi / 2, (0.1,))



def test_controller_converges_on_double_integrator() -> None:
    """Estimate = state of a double integrator with a first-order velocity lag (the servo)."""
    cfg = ControllerConfig(max_speed_m_s=0.5, max_accel_m_s2=0.5)
    ctrl = BaseController(cfg)
    ctrl.set_path(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.5]]), np.pi / 2)
    x, v = np.array([0.0, 0.0, 0.2]), np.zeros(3)
    dt, tau = 0.02, 0.3
    vmax = 0.0
    for _ in range(3000):
        cmd = ctrl.step(x, dt)
        c, s = np.cos(x[2]), np.sin(x[2])
        cw = np.array([c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1], cmd[2]])
        v += (cw - v) * dt / tau
        x = x + v * dt
        vmax = max(vmax, float(np.linalg.norm(v[:2])))
    np.testing.assert_allclose(x[:2], (2.0, 1.5), atol=2e-3)  # 2 mm: lag-free at rest
    np.testing.assert_allclose(x[2], np.pi / 2, atol=2e-3)
    assert vmax <= cfg.max_speed_m_s + 1e-9


def test_base_frame_path_and_placement_error() -> None:
    poly = [np.array([[2.0, 2.0], [2.0, 3.3]]), np.array([[1.0, 1.0], [1.5, 1.2]])]
    T_est = np.array([3.35, 3.86, np.pi / 2])
    base = base_frame_paths(poly, T_est)
    # back to the world with the estimate: the nominal path
    for b, p in zip(base, poly, strict=True):
        c, s = np.cos(T_est[2]), np.sin(T_est[2])
        np.testing.assert_allclose(b @ np.array([[c, s], [-s, c]]) + T_est[:2], p, atol=1e-12)
    # base frame: the first point (2, 2) is 1.35 m to the right (y = -... ) of the base
    np.testing.assert_allclose(base[0][0], (-1.86, 1.35), atol=1e-12)
    # a pure translation error: placement error = the pose error
    T_true = compose(T_est, np.array([0.012, -0.005, 0.0]))
    off = print_offset(T_true, T_est)
    np.testing.assert_allclose(placement_error_m(poly, off), np.hypot(0.012, 0.005), rtol=1e-9)
    np.testing.assert_allclose(placement_error_m(poly, print_offset(T_est, T_est)), 0.0,
                               atol=1e-12)


def test_odometry_sensor_noise_matches_its_model() -> None:
    """Per-tick odometry noise sigma = frac * |v| + floor; gyro white noise; bias walk grows."""
    from twin.core.odometry import GyroNoise, OdometryNoise
    from twin.mission.sensors import OdometrySensor

    odo, gyro = OdometryNoise(), GyroNoise(bias_rw_rad_s_per_sqrt_s=1e-3)
    n, dt = 20000, 0.02
    v = np.array([0.5, -0.2, 0.1])
    errs, biases = [], []
    sensor = OdometrySensor(odo, gyro, np.random.default_rng(1), np.random.default_rng(2))
    for _ in range(n):
        vxy, wz = sensor.measure(v, dt)
        biases.append(sensor.bias_rad_s)
        errs.append((vxy[0] - v[0], vxy[1] - v[1]))
    e = np.array(errs)
    expect = np.abs(v[:2]) * np.array(odo.sigma_frac[:2]) + np.array(odo.sigma_floor[:2])
    np.testing.assert_allclose(e.std(axis=0), expect, rtol=0.03)  # 20000 samples: ~0.5 % sd
    np.testing.assert_allclose(e.mean(axis=0), 0.0, atol=4 * expect.max() / np.sqrt(n))
    # random-walk bias: variance after n steps = n * (rw * sqrt(dt))^2
    np.testing.assert_allclose(np.var(np.diff(biases)), (1e-3 * np.sqrt(dt)) ** 2, rtol=0.05)


def _swept_gap_m(pts: np.ndarray, xy: np.ndarray, yaw_a: float, yaw_b: float) -> float:
    """Smallest wall gap of the footprint turning at xy from yaw_a to yaw_b (0.5 deg steps)."""
    d = float(np.angle(np.exp(1j * (yaw_b - yaw_a))))
    yaws = yaw_a + d * np.linspace(0.0, 1.0, int(abs(np.degrees(d)) * 2) + 2)
    return min(distance_to_footprint(pts, xy[0], xy[1], y, *FOOT).min() - 0.06 for y in yaws)


def test_turn_that_would_collide_is_moved_to_a_free_place() -> None:
    """Standing 0.5 m beside the wall at heading 90 deg, a turn to 0 deg sweeps the
    footprint's half diagonal (1.39 m) into it: the planner turns where the swept footprint
    keeps the clearance (less half a cell of rounding), reachable along the wall."""
    planner, pts = _wall_planner(gap=False)
    start, goal = np.array([4.14, 3.0]), np.array([3.0, 7.0])
    yaw_a, yaw_b = np.pi / 2, 0.0
    assert _swept_gap_m(pts, start, yaw_a, yaw_b) < 0.0  # turning here hits the wall
    xy, c = planner.plan_turn(start, goal, yaw_a, yaw_b, (0.1,))
    assert c == pytest.approx(0.1)
    assert _swept_gap_m(pts, xy, yaw_a, yaw_b) >= 0.1 - 0.025
    planner.plan(start, xy, yaw_a, (0.1,))  # reachable at the old heading
    planner.plan(xy, goal, yaw_b, (0.1,))  # and the goal from there at the new one
    # a turn with room at the start is made there (the old behaviour)
    free = np.array([2.0, 5.0])
    np.testing.assert_allclose(planner.plan_turn(free, goal, yaw_a, yaw_b)[0], free)


def test_turn_without_room_is_refused() -> None:
    """A 1.8 m corridor: the 2.4 x 1.4 m robot drives it at 90 deg but cannot turn in it."""
    polys = [np.array([[4.1, 0.0], [4.1, 10.0]]), np.array([[5.9, 0.0], [5.9, 10.0]])]
    obs = [polyline_obstacle(p, 0.06, 0.025) for p in polys]
    planner = GridPathPlanner((0.0, 0.0, 10.0, 10.0), obs, FOOT, 0.05)
    planner.plan((5.0, 3.0), (5.0, 7.0), np.pi / 2, (0.05,))
    with pytest.raises(PlanningError, match="no room to turn"):
        planner.plan_turn((5.0, 3.0), (5.0, 7.0), np.pi / 2, 0.0, (0.05, 0.0))
