"""Reflector detection: clustering, wrap-around, centre estimators, width gate, covariance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synthetic import World, synth_scan

from twin.core.detection import DetectionConfig, detect_reflectors
from twin.core.geometry import rot2, wrap_angle

CFG = DetectionConfig(diameter_m=0.08, range_sigma_m=0.005)


def _errors(method: str, dist_m: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Centre errors (range, bearing) and normalised squared errors over n random scans."""
    rng = np.random.default_rng(seed)
    cfg = dataclasses.replace(CFG, method=method)
    errs, nees = [], []
    for _ in range(n):
        b = rng.uniform(-np.pi, np.pi)
        c_world = dist_m * np.array([np.cos(b), np.sin(b)])
        yaw = rng.uniform(-np.pi, np.pi)
        scan = synth_scan(World(reflectors_xy=c_world[None]), np.array([0.0, 0.0, yaw]), rng)
        (det,) = detect_reflectors(scan, cfg)
        c = rot2(-yaw) @ c_world
        e = np.array([det.range_m - np.linalg.norm(c),
                      float(wrap_angle(det.bearing_rad - np.arctan2(c[1], c[0])))])
        errs.append(e)
        nees.append(e @ np.linalg.solve(det.cov_rb, e))
    return np.array(errs), np.array(nees)


@pytest.mark.parametrize("dist_m", [2.0, 5.0, 10.0, 15.0])
def test_circle_fit_beats_range_model(dist_m: float) -> None:
    """Measured at 1 cm precision over 150 scans per distance (sigma 5 mm, 3600 beams):
    circle fit RMSE 1.6/2.7/3.9/4.8 mm vs Eq. 19 range model 2.3/3.4/5.1/8.8 mm at 2/5/10/15 m."""
    e_fit, _ = _errors("circle_fit", dist_m, 150, seed=11)
    e_rng, _ = _errors("range", dist_m, 150, seed=11)
    lateral_fit = e_fit[:, 1] * dist_m
    lateral_rng = e_rng[:, 1] * dist_m
    rmse_fit = np.sqrt(np.mean(e_fit[:, 0] ** 2 + lateral_fit**2))
    rmse_rng = np.sqrt(np.mean(e_rng[:, 0] ** 2 + lateral_rng**2))
    assert rmse_fit < rmse_rng
    assert rmse_fit < 0.006
    assert abs(np.mean(e_fit[:, 0])) < 0.0015  # range bias below 1.5 mm
    assert CFG.method == "circle_fit"  # the default is the more accurate one


@pytest.mark.parametrize("dist_m", [2.0, 8.0, 15.0])
def test_detection_covariance_is_consistent(dist_m: float) -> None:
    _, nees = _errors("circle_fit", dist_m, 200, seed=3)
    assert 1.6 < np.mean(nees) < 2.6  # chi2 with 2 dof has mean 2 (measured 2.07-2.17)


def test_cluster_across_the_seam_is_one_detection() -> None:
    rng = np.random.default_rng(0)
    # scanner yaw 0: beam angles start at -pi, so a reflector straight behind straddles the seam
    world = World(reflectors_xy=np.array([[-4.0, 0.0]]))
    scan = synth_scan(world, np.array([0.0, 0.0, 0.0]), rng)
    flagged = np.flatnonzero(scan.flag)
    assert flagged[0] == 0 and flagged[-1] == scan.flag.size - 1
    dets = detect_reflectors(scan, CFG)
    assert len(dets) == 1
    np.testing.assert_allclose(dets[0].centre_scanner_m, [-4.0, 0.0], atol=0.01)
    assert dets[0].n_hits == int(flagged.size)


def test_reflector_dead_ahead_in_simulator_beam_order_is_one_detection() -> None:
    """The simulated R2000 numbers its beams from bearing 0 and wraps its angles at beam n/2
    (``wrap_angle(k 2 pi / n)``): a reflector dead ahead straddles the index seam while its
    angles run ..., -2 pi/n, 0, 2 pi/n, ... across it. It was split into two half detections
    (the seam merge measured the gap as a[0] + 2 pi - a[-1], a full turn here)."""
    rng = np.random.default_rng(2)
    scan = synth_scan(World(reflectors_xy=np.array([[4.0, 0.0]])), np.zeros(3), rng)
    n = scan.angles_rad.size
    roll = {f: np.roll(getattr(scan, f), -(n // 2))
            for f in ("angles_rad", "ranges_m", "intensity", "flag", "self_hit")}
    sim_order = dataclasses.replace(scan, **roll)
    np.testing.assert_allclose(sim_order.angles_rad, wrap_angle(np.arange(n) * 2 * np.pi / n),
                               atol=1e-12)
    flagged = np.flatnonzero(sim_order.flag)
    assert flagged[0] == 0 and flagged[-1] == n - 1  # the cluster straddles the index seam
    dets = detect_reflectors(sim_order, CFG)
    assert len(dets) == 1
    # centre within 1 cm (the circle fit's RMSE at 5 m is 2.7 mm, test above)
    np.testing.assert_allclose(dets[0].centre_scanner_m, [4.0, 0.0], atol=0.01)
    assert dets[0].n_hits == int(flagged.size)
    (ref,) = detect_reflectors(scan, CFG)  # the same beams in -pi..pi order: the same fit
    np.testing.assert_allclose(dets[0].centre_scanner_m, ref.centre_scanner_m, atol=1e-9)


def test_gap_of_one_beam_is_bridged() -> None:
    rng = np.random.default_rng(1)
    scan = synth_scan(World(reflectors_xy=np.array([[2.0, 0.5]])), np.zeros(3), rng)
    idx = np.flatnonzero(scan.flag)
    flag = scan.flag.copy()
    flag[idx[len(idx) // 2]] = False
    dets = detect_reflectors(dataclasses.replace(scan, flag=flag), CFG)
    assert len(dets) == 1


def test_shiny_wall_and_vest_are_rejected() -> None:
    rng = np.random.default_rng(2)
    patches = np.array([
        [[3.0, -1.0], [3.0, 1.0]],  # 2 m of shiny wall facing the scanner
        [[-2.0, 2.0], [-1.7, 2.2]],  # a 0.36 m safety vest
    ])
    world = World(reflectors_xy=np.array([[0.0, -5.0]]), patches=patches)
    dets = detect_reflectors(synth_scan(world, np.zeros(3), rng), CFG)
    assert len(dets) == 1
    np.testing.assert_allclose(dets[0].centre_scanner_m, [0.0, -5.0], atol=0.01)


def test_min_hits_and_self_hits() -> None:
    rng = np.random.default_rng(4)
    scan = synth_scan(World(reflectors_xy=np.array([[3.0, 0.0]])), np.zeros(3), rng)
    assert len(detect_reflectors(dataclasses.replace(scan, self_hit=scan.flag.copy()), CFG)) == 0
    n = int(np.count_nonzero(scan.flag))
    assert len(detect_reflectors(scan, dataclasses.replace(CFG, min_hits=n + 1))) == 0


def test_detection_fields() -> None:
    rng = np.random.default_rng(5)
    scan = synth_scan(World(reflectors_xy=np.array([[0.0, 6.0]])), np.zeros(3), rng, name="s1")
    (det,) = detect_reflectors(scan, CFG)
    assert det.scanner == "s1"
    np.testing.assert_allclose(det.bearing_rad, np.pi / 2, atol=np.deg2rad(0.1))
    np.testing.assert_allclose(det.range_m, 6.0, atol=0.01)
    np.testing.assert_allclose(det.width_rad, 2 * np.arcsin(0.04 / 6.0), atol=2 * np.pi / 1800)
    assert det.mean_intensity > 1000.0 and det.cov_rb.shape == (2, 2)


def test_mean_intensity_skips_beams_without_intensity() -> None:
    """A flagged beam without an intensity value (a real driver may drop it) is left out of
    the mean; the other detection is unaffected."""
    rng = np.random.default_rng(6)
    world = World(reflectors_xy=np.array([[0.0, 6.0], [4.0, 0.0]]))
    scan = synth_scan(world, np.zeros(3), rng)
    ref = {round(d.bearing_rad, 2): d.mean_intensity for d in detect_reflectors(scan, CFG)}
    inten = scan.intensity.copy()
    beams = np.flatnonzero(scan.flag & (np.abs(scan.angles_rad - np.pi / 2) < 0.05))
    inten[beams[0]] = np.nan
    got = {round(d.bearing_rad, 2): d.mean_intensity
           for d in detect_reflectors(dataclasses.replace(scan, intensity=inten), CFG)}
    assert got.keys() == ref.keys() and len(got) == 2
    np.testing.assert_allclose(got[round(np.pi / 2, 2)], np.mean(scan.intensity[beams[1:]]),
                               rtol=1e-12)
    np.testing.assert_allclose(got[0.0], ref[0.0], rtol=1e-12)


@pytest.mark.parametrize("dist_m", [1.0, 4.0, 12.0])
def test_fit_covariance_equals_the_matrix_sandwich(dist_m: float) -> None:
    """The closed-form covariance of the circle fit is A^-1 B A^-1 of its Jacobian rows.

    Rebuilt here with explicit 2x2 matrices at the fitted centre: A = sum Jr Jr^T, B = sum
    sigma^2 (u . J)^2 Jr Jr^T with Jr the unit residual gradient in the centre's (radial,
    tangential) frame, tangential metres turned into bearing radians, plus the quantisation
    term (0.05 beam spacing)^2 the detector adds to the bearing. Agreement to rounding (1e-9
    relative) is required: it is the same quantity computed two ways.
    """
    rng = np.random.default_rng(int(dist_m * 10))
    c_world = dist_m * np.array([np.cos(0.7), np.sin(0.7)])
    scan = synth_scan(World(reflectors_xy=c_world[None]), np.zeros(3), rng)
    (det,) = detect_reflectors(scan, CFG)
    centre = det.centre_scanner_m
    sel = (scan.flag > scan.self_hit).nonzero()[0]
    u = np.stack([np.cos(scan.angles_rad[sel]), np.sin(scan.angles_rad[sel])], axis=1)
    p = scan.ranges_m[sel, None] * u
    J = (centre - p) / np.linalg.norm(centre - p, axis=1, keepdims=True)
    er = centre / np.linalg.norm(centre)
    R = np.stack([er, [-er[1], er[0]]])  # rows: radial, tangential
    Jr = J @ R.T
    w = CFG.range_sigma_m**2 * np.einsum("ij,ij->i", u, J) ** 2
    A = Jr.T @ Jr
    B = (Jr * w[:, None]).T @ Jr
    cov = np.linalg.inv(A) @ B @ np.linalg.inv(A)
    S = np.diag([1.0, 1.0 / np.linalg.norm(centre)])
    expected = S @ cov @ S
    expected[1, 1] += (0.05 * 2 * np.pi / scan.angles_rad.size) ** 2
    np.testing.assert_allclose(det.cov_rb, expected, rtol=1e-9, atol=0.0)
