"""Trilateration (Eqs. 19-23) and the Gauss-Newton refinement over both scanners."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import EXTRINSICS, fd_pose_jacobian, paper_map

import twin.core.trilateration as tri
from twin.core.geometry import wrap_angle
from twin.core.trilateration import (
    Observations,
    heading_from_bearings,
    jacobians,
    paper_pose,
    predict,
    refine_pose,
    residuals_and_jacobian,
    trilaterate_linear,
)

LMAP = paper_map()


def _obs(T_true: np.ndarray, rng: np.random.Generator | None, sigma_r: float = 0.005,
         sigma_b: float = 0.001) -> Observations:
    rows = [(e, i) for e in EXTRINSICS for i in range(len(LMAP))]
    Tbs = np.array([e.T_base_scanner for e, _ in rows])
    idx = np.array([i for _, i in rows])
    xy = LMAP.xy_m[idx]
    z = predict(T_true, Tbs, xy)
    if rng is not None:
        z = z + rng.normal(0, [sigma_r, sigma_b], z.shape)
    cov = np.tile(np.diag([sigma_r**2, sigma_b**2]), (len(rows), 1, 1))
    return Observations(Tbs, xy, z, cov, idx, tuple(e.name for e, _ in rows))


@pytest.mark.parametrize("T", [[3.0, 4.0, 0.3], [4.0, 8.0, -3.1], [2.2, 8.5, np.pi - 1e-3]])
def test_jacobians_match_finite_differences(T: list[float]) -> None:
    T0 = np.array(T)
    o = _obs(T0, None)
    Jp, Jm = jacobians(T0, o.T_base_scanner, o.landmark_xy_m)
    eps = 1e-6
    np.testing.assert_allclose(Jp, fd_pose_jacobian(T0, o.T_base_scanner, o.landmark_xy_m),
                               atol=1e-6)
    for k in range(2):
        dm = np.zeros(2)
        dm[k] = eps
        num = predict(T0, o.T_base_scanner, o.landmark_xy_m + dm) - predict(
            T0, o.T_base_scanner, o.landmark_xy_m - dm)
        num[:, 1] = wrap_angle(num[:, 1])
        np.testing.assert_allclose(Jm[:, :, k], num / (2 * eps), atol=1e-6)


def test_linear_trilateration_is_exact_without_noise() -> None:
    p = LMAP.xy_m[:5]
    xy = np.array([3.1, 4.2])
    rho = np.linalg.norm(p - xy, axis=1)
    np.testing.assert_allclose(trilaterate_linear(p, rho), xy, atol=1e-9)


def test_heading_circular_mean_near_pi() -> None:
    p = LMAP.xy_m[:4]
    xy = np.array([3.0, 4.0])
    yaw = np.pi - 0.001
    d = p - xy
    bearings = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - yaw)
    got = heading_from_bearings(p, xy, bearings + np.array([0.002, -0.002, 0.002, -0.002]))
    assert abs(float(wrap_angle(got - yaw))) < 1e-9


@pytest.mark.parametrize("yaw", [0.0, 2.0, -3.0])
def test_paper_pose_and_refinement(yaw: float) -> None:
    T_true = np.array([3.4, 6.0, yaw])
    rng = np.random.default_rng(7)
    o = _obs(T_true, rng)
    T_lin = paper_pose(o)
    assert T_lin is not None
    np.testing.assert_allclose(T_lin[:2], T_true[:2], atol=0.03)
    res = refine_pose(o, T_lin)
    np.testing.assert_allclose(res.T_map_base[:2], T_true[:2], atol=0.01)
    assert abs(float(wrap_angle(res.T_map_base[2] - yaw))) < np.deg2rad(0.1)
    assert res.cov.shape == (3, 3) and np.all(np.linalg.eigvalsh(res.cov) > 0)


def test_refinement_covariance_is_consistent() -> None:
    T_true = np.array([3.5, 7.0, 0.7])
    rng = np.random.default_rng(8)
    nees = []
    for _ in range(300):
        res = refine_pose(_obs(T_true, rng), T_true + [0.05, -0.05, 0.02])
        e = res.T_map_base - T_true
        e[2] = float(wrap_angle(e[2]))
        nees.append(e @ np.linalg.solve(res.cov, e))
    assert 2.5 < np.mean(nees) < 3.5  # chi2(3) mean 3


def test_map_covariance_inflates_pose_covariance() -> None:
    T_true = np.array([3.5, 7.0, 0.7])
    o = _obs(T_true, None)
    base = refine_pose(o, T_true).cov
    cov_map = np.tile(np.eye(2) * 0.01**2, (len(LMAP), 1, 1))
    inflated = refine_pose(o, T_true, map_cov=cov_map).cov
    assert np.trace(inflated[:2, :2]) > 2 * np.trace(base[:2, :2])


def test_prior_term_pulls_towards_prior() -> None:
    """A prior with covariance P: tight -> the prior, loose -> the measurement-only solution,
    in between -> strictly between the two (the Mahalanobis prior term of Gauss-Newton)."""
    T_true = np.array([3.5, 7.0, 0.7])
    o = _obs(T_true, np.random.default_rng(3))
    free = refine_pose(o, T_true).T_map_base
    prior_T = T_true + np.array([0.05, -0.04, 0.01])

    def solve(var_m2: float) -> np.ndarray:
        P = np.diag([var_m2, var_m2, var_m2 / 100.0])
        return refine_pose(o, prior_T, prior=(prior_T, P), iterations=30).T_map_base

    np.testing.assert_allclose(solve(1e-14), prior_T, atol=1e-6)
    np.testing.assert_allclose(solve(1e4), free, atol=1e-6)
    mid = solve(1e-6)  # 1 mm: about as informative as the 18 observations (5 mm, 1 mrad)
    d_mid, d_free = np.linalg.norm(mid[:2] - prior_T[:2]), np.linalg.norm(free[:2] - prior_T[:2])
    assert 0.1 * d_free < d_mid < 0.9 * d_free
    # one observation is underdetermined on its own: the prior fills the unobservable directions
    one = o.subset(np.array([0]))
    res = refine_pose(one, prior_T, prior=(prior_T, np.diag([1e-4, 1e-4, 1e-6])), iterations=30)
    assert np.all(np.isfinite(res.cov)) and np.all(np.linalg.eigvalsh(res.cov) > 0)
    assert np.linalg.norm(res.T_map_base[:2] - prior_T[:2]) < np.linalg.norm(T_true[:2]
                                                                             - prior_T[:2])


@pytest.mark.parametrize("T", [np.array([3.4, 6.0, 0.3]), np.array([2.0, 9.0, -2.9]),
                               np.array([4.1, 3.0, 3.1])])
def test_solver_jacobian_matches_finite_differences(T: np.ndarray) -> None:
    """The Jacobian Gauss-Newton and the EKF use (``residuals_and_jacobian``), against central
    differences of its own residual (residual = z - h, so d residual / d pose = -J)."""
    o = _obs(np.array([3.5, 7.0, 0.7]), np.random.default_rng(5))
    res0, J = residuals_and_jacobian(T, o)
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        rp, _ = residuals_and_jacobian(T + d, o)
        rm, _ = residuals_and_jacobian(T - d, o)
        diff = rp - rm
        diff[:, 1] = wrap_angle(diff[:, 1])
        np.testing.assert_allclose(-diff / (2 * h), J[:, :, k], rtol=1e-5, atol=1e-7)
    # and the model itself: residual = z - predict (bearing wrapped)
    expect = o.z - predict(T, o.T_base_scanner, o.landmark_xy_m)
    expect[:, 1] = wrap_angle(expect[:, 1])
    np.testing.assert_allclose(res0, expect, atol=1e-12)


def test_paper_start_and_matcher_start_reach_the_same_pose() -> None:
    """At run time Gauss-Newton starts from the triangle matcher's rigid (Kabsch) fit; Eqs.
    20-23 (``paper_pose``) give another start. Both converge to the same least-squares pose."""
    from twin.core.matching import MatchingConfig, TriangleIndex, match_global

    T_true = np.array([3.4, 6.0, 0.9])
    o = _obs(T_true, np.random.default_rng(11))
    first = np.array([s == o.scanner[0] for s in o.scanner])  # one scanner's detections
    b = o.T_base_scanner[first]
    phi = b[:, 2] + o.z[first, 1]
    pts = b[:, :2] + o.z[first, :1] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    match = match_global(pts, TriangleIndex(LMAP.xy_m, MatchingConfig()))
    assert match.status == "ok"
    T_paper = paper_pose(o)
    assert T_paper is not None
    a = refine_pose(o, match.T_map_base, iterations=30, tol=1e-12).T_map_base
    c = refine_pose(o, T_paper, iterations=30, tol=1e-12).T_map_base
    np.testing.assert_allclose(a[:2], c[:2], atol=1e-9)
    assert abs(float(wrap_angle(a[2] - c[2]))) < 1e-9
    np.testing.assert_allclose(a[:2], T_true[:2], atol=0.01)  # 5 mm range noise, 18 rows


def test_crlb_equals_refinement_covariance_and_gdop() -> None:
    from twin.core.crlb import crlb, gdop, visible_observations

    T = np.array([3.5, 7.0, 0.7])
    o = _obs(T, None)
    bound = crlb(T, o.T_base_scanner, o.landmark_xy_m, 0.005, 0.001)
    np.testing.assert_allclose(bound, refine_pose(o, T).cov, rtol=1e-8, atol=1e-14)
    assert 0.3 < gdop(T, o.T_base_scanner, o.landmark_xy_m) < 2.0
    assert gdop(T, o.T_base_scanner[:1], o.landmark_xy_m[:1]) == float("inf")
    assert np.all(np.isinf(crlb(T, o.T_base_scanner[:1], o.landmark_xy_m[:1], 0.005, 0.001)))
    Tbs, idx = visible_observations(T, EXTRINSICS, LMAP.xy_m)
    assert 9 <= len(idx) < 18  # each scanner sees ~270 deg; the chassis hides some reflectors
    bound_vis = crlb(T, Tbs, LMAP.xy_m[idx], 0.005, 0.001)
    assert np.trace(bound_vis) >= np.trace(bound)


def _five_scans(T_true: np.ndarray, rng: np.random.Generator) -> Observations:
    """5 scans x 2 scanners of the map's reflectors from ``T_true``: more observations than
    the dense inverse is used for (twin.core.trilateration.GROUPED_INVERSE_MIN_OBS)."""
    parts = [_obs(T_true, rng) for _ in range(5)]
    o = Observations(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                       ("T_base_scanner", "landmark_xy_m", "z", "cov_rb", "landmark_index")),
                     tuple(s for p in parts for s in p.scanner))
    assert len(o) > tri.GROUPED_INVERSE_MIN_OBS
    return o


def _assert_fast_is_dense(monkeypatch: pytest.MonkeyPatch, o: Observations, T0: np.ndarray,
                          **map_cov: np.ndarray) -> None:
    """The fix by the structured inverse equals the dense inverse's to rounding (1e-9 m and
    1e-9 relative, far below the mm-level noise)."""
    fast = refine_pose(o, T0, iterations=10, tol=1e-12, **map_cov)  # type: ignore[arg-type]
    monkeypatch.setattr(tri, "GROUPED_INVERSE_MIN_OBS", 10**9)
    dense = refine_pose(o, T0, iterations=10, tol=1e-12, **map_cov)  # type: ignore[arg-type]
    np.testing.assert_allclose(fast.T_map_base, dense.T_map_base, atol=1e-9, rtol=0)
    np.testing.assert_allclose(fast.cov, dense.cov, rtol=1e-9, atol=0)
    np.testing.assert_allclose(fast.nis, dense.nis, rtol=1e-9, atol=1e-12)
    assert fast.chi2 == pytest.approx(dense.chi2, rel=1e-9)
    assert fast.iterations == dense.iterations


def test_inverse_per_reflector_equals_the_dense_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """A repeated measurement (5 scans x 2 scanners x 9 reflectors = 90 observations) with a
    map covariance correlates every reflector's observations: the full covariance, inverted
    per reflector group above GROUPED_INVERSE_MIN_OBS, gives the dense inverse's solution
    (to rounding: 1e-9 m and 1e-9 relative, far below the mm-level noise)."""
    rng = np.random.default_rng(5)
    T_true = np.array([3.5, 7.0, 0.7])
    o = _five_scans(T_true, rng)
    a = rng.normal(0.0, 0.01, (len(LMAP), 2, 2))
    cov_map = a @ a.transpose(0, 2, 1) + 1e-6 * np.eye(2)
    T0 = T_true + [0.02, -0.01, 0.003]
    _assert_fast_is_dense(monkeypatch, o, T0, map_cov=cov_map)


def test_a_common_map_shift_is_not_averaged_down() -> None:
    """Map errors shared by every reflector (a survey drifting away from its gauge): a shift
    of the whole map by d moves the fix by exactly d, so the fix's position variance is at
    least the shift's sigma^2 whatever the number of reflectors. With the marginals alone
    (independent errors) it comes out near sigma^2 / N; with the joint covariance at least
    sigma^2 (the measurement noise adds to it)."""
    T_true = np.array([3.5, 7.0, 0.7])
    o = _obs(T_true, None, sigma_r=1e-4, sigma_b=1e-5)
    k, s = len(LMAP), 0.01
    marg = np.tile(np.eye(2) * s**2, (k, 1, 1))
    joint = np.kron(np.ones((k, k)), np.eye(2) * s**2)  # fully correlated per axis
    indep = refine_pose(o, T_true, map_cov=marg).cov
    shared = refine_pose(o, T_true, map_cov=marg, map_cov_joint=joint).cov
    assert np.linalg.eigvalsh(indep[:2, :2]).max() < 0.5 * s**2
    assert np.linalg.eigvalsh(shared[:2, :2]).min() >= s**2
    # independent errors written as a (block-diagonal) joint covariance: the same fix
    blockdiag = np.kron(np.eye(k), np.eye(2) * s**2)
    np.testing.assert_allclose(refine_pose(o, T_true, map_cov=marg, map_cov_joint=blockdiag).cov,
                               indep, rtol=1e-9, atol=1e-15)


def test_joint_weights_by_woodbury_equal_the_dense_inverse(monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    """With the map's joint covariance every observation is correlated with every other; above
    GROUPED_INVERSE_MIN_OBS the weights are Woodbury products (never the 2n x 2n inverse):
    the same solution as the dense inverse to rounding (1e-9 m and 1e-9 relative), with the
    gauge's zero rows in the joint covariance (a singular S)."""
    rng = np.random.default_rng(6)
    T_true = np.array([3.5, 7.0, 0.7])
    o = _five_scans(T_true, rng)
    k = len(LMAP)
    a = rng.normal(0.0, 0.01, (2 * k, 2 * k))
    joint = a @ a.T / (2 * k)
    joint[:4, :] = joint[:, :4] = 0.0  # l1, l2: the gauge, exact
    per = np.stack([joint[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(k)])
    T0 = T_true + [0.02, -0.01, 0.003]
    _assert_fast_is_dense(monkeypatch, o, T0, map_cov=per, map_cov_joint=joint)
