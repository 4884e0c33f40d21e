"""The scanner calibration's measurement model: data, configuration, whitened residuals and
their sparse Jacobian (the maths of :mod:`twin.core.calibration`, whose docstring states the
model and what is identifiable)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
N_THETA = 5  # x, y, yaw, range offset, time offset per scanner


@dataclass(frozen=True)
class CalibrationData:
    """Everything the calibration reads (arrays, row i = one detection / one epoch).

    scanners: names; nominal (S, 3) nominal ``T_base_scanner`` (the starting point).
    scanner_index, epoch_index (n,); dt_s (n,) scan stamp minus its epoch's time; z (n, 2)
    measured (range_m, bearing_rad) of each reflector centre; cov_rb (n, 2, 2);
    landmark_xy_m (n, 2) the associated map centre.
    twist (K, 3) odometry body twist (vx, vy, wz) at each epoch; poses0 (K, 3) starting
    ``T_map_base`` per epoch (e.g. the nominal localizer's); odom_delta (K-1, 3) dead-reckoned
    ``P_k^-1 P_k+1``; odom_cov (K-1, 3, 3) its covariance; landmark_index (n,) optional map
    row of each detection (``landmark_count`` rows): with it every reflector's position is
    refined within ``CalibrationConfig.landmark_sigma_m`` of the map (a pole bumped since the
    survey).
    """

    scanners: tuple[str, ...]
    nominal: FloatArray
    scanner_index: IntArray
    epoch_index: IntArray
    dt_s: FloatArray
    z: FloatArray
    cov_rb: FloatArray
    landmark_xy_m: FloatArray
    twist: FloatArray
    poses0: FloatArray
    odom_delta: FloatArray
    odom_cov: FloatArray
    landmark_index: IntArray | None = None  # (n,) map row of each detection: map refined
    landmark_count: int = 0  # rows of the map (with landmark_index)

    @property
    def n_epochs(self) -> int:
        return int(self.poses0.shape[0])

    @property
    def n_landmarks(self) -> int:
        """Landmarks whose position is refined (0: the map is held fixed)."""
        return 0 if self.landmark_index is None else self.landmark_count


@dataclass(frozen=True)
class CalibrationConfig:
    # prior sigmas around the nominal mount (assumption: mechanical tolerance of a bolted bracket
    # is a few mm to cm and a degree; the prior only keeps unobserved directions finite)
    prior_sigma: tuple[float, float, float, float, float] = (0.2, 0.2, float(np.deg2rad(10.0)),
                                                             0.2, 0.5)
    iterations: int = 30
    tol: float = 1e-10  # stop when the relative cost decrease is below this
    # prior sigma of the odometry's scale error per axis (assumption: wheel radius and roller
    # slip of an omni platform, a few per cent at most)
    odometry_scale_sigma: float = 0.05
    # prior sigma of a reflector's position around the map when ``landmark_index`` is given
    # (assumption: survey error of a few mm plus a pole bumped by a couple of cm)
    landmark_sigma_m: float = 0.02
    # a parameter counts as identified when the data shrink its prior sigma at least this much
    # (assumption: 10x means the prior carries < 1 % of the information)
    identified_ratio: float = 0.1
    # a detection is an outlier above this whitened chi2 (2 dof, 99.99 %: about 2 in 10^4 good
    # detections are lost, a wrong association of reflectors metres apart is thousands)
    outlier_chi2: float = 18.4


def unpack(params: FloatArray, n_epochs: int, n_scanners: int
            ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Poses (K, 3), theta (S, 5), odometry scale (3,), landmark offsets (M, 2)."""
    poses = params[:3 * n_epochs].reshape(n_epochs, 3)
    c = 3 * n_epochs + N_THETA * n_scanners
    theta = params[3 * n_epochs:c].reshape(n_scanners, N_THETA)
    return poses, theta, params[c:c + 3], params[c + 3:].reshape(-1, 2)


def _whiteners(cov: FloatArray) -> FloatArray:
    """(n, m, m) W with W^T W = cov^-1 (upper Cholesky factor of the information)."""
    info = np.linalg.inv(cov)
    return np.asarray(np.linalg.cholesky(info).transpose(0, 2, 1))


def residuals(params: FloatArray, data: CalibrationData, config: CalibrationConfig
              ) -> tuple[FloatArray, sp.csr_matrix]:
    """Whitened residual vector and its sparse Jacobian w.r.t. ``params`` (poses, theta per
    scanner, then the odometry's scale errors per axis)."""
    K, S = data.n_epochs, len(data.scanners)
    poses, theta, scale, lm_off = unpack(params, K, S)
    c_scale = 3 * K + N_THETA * S  # column of the first odometry scale
    M = lm_off.shape[0]
    li = data.landmark_index if M else None
    n = data.z.shape[0]
    k, s = data.epoch_index, data.scanner_index
    th = theta[s]
    P = poses[k]
    v = data.twist[k]
    h = data.dt_s - th[:, 4]  # the scan was taken at stamp - time offset
    c, sn = np.cos(P[:, 2]), np.sin(P[:, 2])
    Rv = np.stack([c * v[:, 0] - sn * v[:, 1], sn * v[:, 0] + c * v[:, 1]], axis=1)  # R_k v_xy
    B_xy = P[:, :2] + Rv * h[:, None]
    B_yaw = P[:, 2] + v[:, 2] * h
    cb, sb = np.cos(B_yaw), np.sin(B_yaw)
    Rm = np.stack([cb * th[:, 0] - sb * th[:, 1], sb * th[:, 0] + cb * th[:, 1]], axis=1)
    L = data.landmark_xy_m if li is None else data.landmark_xy_m + lm_off[li]
    d = L - (B_xy + Rm)
    r2 = np.sum(d * d, axis=1)
    r = np.sqrt(r2)
    pred = np.stack([r + th[:, 3], np.arctan2(d[:, 1], d[:, 0]) - B_yaw - th[:, 2]], axis=1)
    e = pred - data.z
    e[:, 1] = wrap_angle(e[:, 1])
    # d(range, bearing)/d(scanner position t) and /d(scanner yaw)
    Dt = np.empty((n, 2, 2))
    Dt[:, 0, :] = -d / r[:, None]
    Dt[:, 1, 0], Dt[:, 1, 1] = d[:, 1] / r2, -d[:, 0] / r2
    Dyaw = np.array([0.0, -1.0])
    SRm = np.stack([-Rm[:, 1], Rm[:, 0]], axis=1)  # d(R(B_yaw) m)/dB_yaw
    SRvh = np.stack([-Rv[:, 1], Rv[:, 0]], axis=1) * h[:, None]  # d(R_k v h)/dyaw_k
    Rb = np.stack([np.stack([cb, -sb], 1), np.stack([sb, cb], 1)], axis=1)  # (n, 2, 2)
    dB_yaw = np.einsum("nij,nj->ni", Dt, SRm) + Dyaw  # d pred / d B_yaw
    J_pose = np.empty((n, 2, 3))
    J_pose[:, :, :2] = Dt
    J_pose[:, :, 2] = np.einsum("nij,nj->ni", Dt, SRvh) + dB_yaw
    J_th = np.zeros((n, 2, N_THETA))
    J_th[:, :, :2] = Dt @ Rb
    J_th[:, :, 2] = Dyaw
    J_th[:, 0, 3] = 1.0
    J_th[:, :, 4] = -(np.einsum("nij,nj->ni", Dt, Rv) + dB_yaw * v[:, 2:3])  # dh/dtau = -1
    W = _whiteners(data.cov_rb)
    e_w = np.einsum("nij,nj->ni", W, e)
    J_pose = W @ J_pose
    J_th = W @ J_th
    rows = np.arange(2 * n).reshape(n, 2)
    pose_cols = 3 * k[:, None] + np.arange(3)
    th_cols = 3 * K + N_THETA * s[:, None] + np.arange(N_THETA)
    blocks = [(J_pose, rows, pose_cols), (J_th, rows, th_cols)]
    if li is not None:  # d pred / d landmark = -d pred / d scanner position
        blocks.append((-(W @ Dt), rows, c_scale + 3 + 2 * li[:, None] + np.arange(2)))
    res = [e_w.ravel()]
    row0 = 2 * n
    # odometry increments P_k^-1 P_k+1
    if data.odom_delta.shape[0]:
        p0, p1 = poses[:-1], poses[1:]
        dp = p1[:, :2] - p0[:, :2]
        c0, s0 = np.cos(p0[:, 2]), np.sin(p0[:, 2])
        loc = np.stack([c0 * dp[:, 0] + s0 * dp[:, 1], -s0 * dp[:, 0] + c0 * dp[:, 1]], axis=1)
        inc = np.concatenate([loc, wrap_angle(p1[:, 2] - p0[:, 2])[:, None]], axis=1)
        # the wheels read (1 + scale) times the true motion per axis (OdometryNoise.scale_error)
        eo = (1.0 + scale) * inc - data.odom_delta
        m = K - 1
        Jo0 = np.zeros((m, 3, 3))
        RT = np.stack([np.stack([c0, s0], 1), np.stack([-s0, c0], 1)], axis=1)
        Jo0[:, :2, :2] = -RT
        Jo0[:, :2, 2] = np.stack([loc[:, 1], -loc[:, 0]], axis=1)  # -R^T S dp
        Jo0[:, 2, 2] = -1.0
        Jo1 = np.zeros((m, 3, 3))
        Jo1[:, :2, :2] = RT
        Jo1[:, 2, 2] = 1.0
        Wo = _whiteners(data.odom_cov)
        res.append(np.einsum("nij,nj->ni", Wo, eo).ravel())
        orow = row0 + np.arange(3 * m).reshape(m, 3)
        ks = np.arange(m)
        Wos = Wo * (1.0 + scale)[None, None, :]  # W diag(1 + scale)
        Js = Wo * inc[:, None, :]  # W diag(inc): d/d scale
        blocks += [(Wos @ Jo0, orow, 3 * ks[:, None] + np.arange(3)),
                   (Wos @ Jo1, orow, 3 * (ks[:, None] + 1) + np.arange(3)),
                   (Js, orow, np.broadcast_to(c_scale + np.arange(3), (m, 3)))]
        row0 += 3 * m
    # weak prior on theta around the nominal mount and zero offsets
    sig = np.asarray(config.prior_sigma, float)
    nominal = np.zeros((S, N_THETA))
    nominal[:, :3] = data.nominal
    ep = (theta - nominal) / sig
    ep[:, 2] = wrap_angle(theta[:, 2] - nominal[:, 2]) / sig[2]
    lm_sig = max(config.landmark_sigma_m, 1e-9)
    res += [ep.ravel(), scale / config.odometry_scale_sigma, lm_off.ravel() / lm_sig]
    n_extra = S * N_THETA + 3 + 2 * M
    prow = row0 + np.arange(n_extra)
    vals, ri, ci = [], [], []
    for Jb, rr, cc in blocks:
        nb, a, b = Jb.shape
        vals.append(Jb.ravel())
        ri.append(np.broadcast_to(rr[:, :, None], (nb, a, b)).ravel())
        ci.append(np.broadcast_to(cc[:, None, :], (nb, a, b)).ravel())
    vals.append(np.r_[np.tile(1.0 / sig, S), np.full(3, 1.0 / config.odometry_scale_sigma),
                      np.full(2 * M, 1.0 / lm_sig)])
    ri.append(prow)
    ci.append(3 * K + np.arange(n_extra))
    J = sp.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(ci))),
                      shape=(row0 + n_extra, 3 * K + n_extra))
    return np.concatenate(res), J


def initial_params(data: CalibrationData) -> FloatArray:
    theta = np.zeros((len(data.scanners), N_THETA))
    theta[:, :3] = data.nominal
    return np.concatenate([np.asarray(data.poses0, float).ravel(), theta.ravel(), np.zeros(3),
                           np.zeros(2 * data.n_landmarks)])


def predict_ranges_bearings(poses: FloatArray, mounts: Sequence[Sequence[float]],
                            data: CalibrationData, theta_extra: FloatArray | None = None
                            ) -> FloatArray:
    """Noise-free (range, bearing) of ``data``'s detections for given poses and scanner
    parameters (``theta_extra`` (S, 2): range and time offsets; zero when None): the same model
    as :func:`residuals`, used to synthesize test data."""
    S = len(data.scanners)
    theta = np.zeros((S, N_THETA))
    theta[:, :3] = np.asarray(mounts, float)
    if theta_extra is not None:
        theta[:, 3:] = theta_extra
    params = np.concatenate([np.asarray(poses, float).ravel(), theta.ravel(), np.zeros(3)])
    probe = CalibrationData(data.scanners, data.nominal, data.scanner_index, data.epoch_index,
                            data.dt_s, np.zeros_like(data.z),
                            np.broadcast_to(np.eye(2), data.z.shape[:1] + (2, 2)).copy(),
                            data.landmark_xy_m, data.twist, np.asarray(poses, float),
                            np.zeros((0, 3)), np.zeros((0, 3, 3)))
    e, _ = residuals(params, probe, CalibrationConfig(prior_sigma=(1.0, 1.0, 1.0, 1.0, 1.0)))
    return e[:2 * data.z.shape[0]].reshape(-1, 2)
