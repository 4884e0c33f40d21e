"""The one tracker (twin.core.tracker): the map covariance it folds into each observation is
J C J^T with J the landmark Jacobian of twin.core.trilateration (checked against central
differences of the measurement model), and the update uses exactly that folded covariance."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from twin.core.ekf import EkfConfig, EkfState, update_reflectors
from twin.core.tracker import map_cov_rb, tracking_update
from twin.core.trilateration import Observations, predict


def _obs(rng: np.random.Generator, n: int = 5) -> Observations:
    Tbs = np.column_stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-0.7, 0.7, n),
                           rng.uniform(-np.pi, np.pi, n)])
    lm = rng.uniform(-8.0, 8.0, (n, 2))
    z = np.column_stack([rng.uniform(2.0, 9.0, n), rng.uniform(-1.0, 1.0, n)])
    cov = np.broadcast_to(np.diag([0.005**2, 0.002**2]), (n, 2, 2)).copy()
    return Observations(Tbs, lm, z, cov, np.arange(n, dtype=np.intp), ("s",) * n)


def test_map_cov_is_folded_through_the_landmark_jacobian() -> None:
    rng = np.random.default_rng(3)
    obs = _obs(rng)
    T = np.array([0.4, -0.3, 0.7])
    C = np.array([np.diag([0.02**2, 0.01**2]) + 1e-5 * np.ones((2, 2)) for _ in range(len(obs))])
    h, eps = predict(T, obs.T_base_scanner, obs.landmark_xy_m), 1e-6
    J = np.empty((len(obs), 2, 2))
    for k in range(2):  # central differences of (range, bearing) in landmark x, y
        d = np.zeros(2)
        d[k] = eps
        hp = predict(T, obs.T_base_scanner, obs.landmark_xy_m + d)
        hm = predict(T, obs.T_base_scanner, obs.landmark_xy_m - d)
        J[:, :, k] = (hp - hm) / (2 * eps)
    assert np.all(np.isfinite(h))
    # 1e-6 relative: central differences at 1e-6 m (truncation ~eps^2, rounding ~1e-10 / eps)
    np.testing.assert_allclose(map_cov_rb(T, obs, C), J @ C @ J.transpose(0, 2, 1),
                               rtol=1e-6, atol=1e-15)


def test_update_uses_the_folded_covariance() -> None:
    rng = np.random.default_rng(4)
    obs = _obs(rng)
    T = np.array([0.1, 0.2, -0.4])
    state = EkfState(T, np.diag([0.05**2, 0.05**2, 0.01**2]))
    C = np.broadcast_to(np.eye(2) * 0.02**2, (len(obs), 2, 2)).copy()
    cfg = EkfConfig(nis_gate_chi2=1e9)  # accept all: the test is about the covariance
    got, acc, nis = tracking_update(state, obs, C, cfg)
    ref, acc_r, nis_r = update_reflectors(
        state, replace(obs, cov_rb=obs.cov_rb + map_cov_rb(T, obs, C)), cfg)
    np.testing.assert_array_equal(acc, acc_r)
    np.testing.assert_array_equal(nis, nis_r)  # exact: the same computation
    np.testing.assert_array_equal(got.cov, ref.cov)
    # ... and the map's error matters: without it the covariance is smaller
    bare, _, _ = update_reflectors(state, obs, cfg)
    assert np.trace(bare.cov) < np.trace(got.cov)
