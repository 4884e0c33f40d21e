"""Scanner self-calibration: mounts, range offsets and time offsets from reflector detections.

The paper has no calibration; its localizer (Eqs. 19-23) takes the scanners' mounting as given.
Here every scanner ``s`` has unknowns ``theta_s = (x_m, y_m, yaw_rad, range_offset_m,
time_offset_s)``: ``T_base_scanner = (x, y, yaw)``, a constant added to every range, and the delay
of a scan's stamp on the odometry clock (stamp minus true acquisition time: the scan was taken
at ``stamp - time_offset``, the convention of ``twin.world.imperfections``).
They are estimated jointly with the base pose ``P_k = T_map_base`` at every epoch ``k`` (the
odometry clock's time ``t_k``) by sparse Gauss-Newton / Levenberg-Marquardt over

* every detection ``i`` (scanner ``s``, epoch ``k``, landmark ``L`` of the map): base pose at the
  scan's true time ``B = P_k (+) v_k h`` with ``h = dt_i - tau_s`` (``v_k`` the odometry's body
  twist, first-order motion as ``odometry.integrate_poses``), scanner pose ``B * T_base_scanner``,
  predicted ``range = |L - t| + range_offset``, ``bearing = atan2(L - t) - yaw`` (the model of
  ``trilateration``: ranges to the reflector CENTRE, Eq. 19's ``h_i + D_r / 2``);
* every odometry increment ``P_k^-1 P_k+1`` times ``1 + scale`` (the wheels' scale error per
  axis, a nuisance estimated along: the scanners see the true lengths) against the
  dead-reckoned one;
* a weak prior on ``theta_s`` around the nominal values (``CalibrationConfig``).

Identifiability (what the data must contain, checked by :func:`calibrate` from the posterior):

* the base frame is the odometry's frame: without odometry the scanners' poses relative to the
  base are free (a rigid change of base frame moves all mounts and all poses together). The mount
  yaw is fixed by TRANSLATIONS (the scanners see the motion along odometry's x rotated by the
  yaw error), the mount x/y by ROTATIONS of the base (lever arm);
* a range offset moves every detected centre radially; it separates from the mount x/y only
  with reflectors at several bearings around each scanner, and it is the same thing as an
  error of the reflector radius (``D_r / 2`` of Eq. 19, the circle fit's known radius): the
  estimate is ``range_offset + (true - nominal radius)``. A range SCALE is not estimated: it
  would need several ranges per reflector direction (near and far) to separate from the offset;
* the time offset needs motion, and motion that CHANGES (forward and back, turning both ways):
  at one constant twist ``v`` the offset shifts the scanner by ``v tau``, indistinguishable from
  a mount shift;
* the reflector map is held fixed (its errors go into the residuals and pull the mounts), or,
  with ``CalibrationData.landmark_index``, refined within ``landmark_sigma_m``: the map's gauge
  (a common shift / rotation of all reflectors) stays with the prior and the poses, a single
  bumped pole is absorbed. A COMMON range offset and all reflectors moved radially away from the
  pattern are alike from a pattern small against the reflector distances: the range offset's
  sigma grows with the refinement.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from twin.core.calibration_model import (
    N_THETA,
    CalibrationConfig,
    CalibrationData,
    FloatArray,
    initial_params,
    predict_ranges_bearings,
    residuals,
    unpack,
)
from twin.core.geometry import wrap_angle


@dataclass(frozen=True)
class ScannerCalibration:
    name: str
    mount: tuple[float, float, float]  # T_base_scanner (x_m, y_m, yaw_rad)
    range_offset_m: float
    time_offset_s: float
    cov: FloatArray  # (5, 5) over (x, y, yaw, range offset, time offset)
    identified: tuple[bool, ...] = (True,) * N_THETA


@dataclass(frozen=True)
class CalibrationResult:
    scanners: tuple[ScannerCalibration, ...]
    poses: FloatArray  # (K, 3) estimated T_map_base per epoch
    rms_whitened: float  # sqrt(chi2 / residuals): about 1 when the noise model is right
    iterations: int
    n_observations: int  # detections used
    n_rejected: int = 0  # detections dropped as outliers
    odometry_scale: tuple[float, float, float] = (0.0, 0.0, 0.0)  # estimated, per axis


def _solve(data: CalibrationData, cfg: CalibrationConfig, x: FloatArray
           ) -> tuple[FloatArray, FloatArray, sp.csr_matrix, int]:
    """Levenberg-Marquardt on the sparse normal equations from ``x``."""
    e, J = residuals(x, data, cfg)
    cost = float(e @ e)
    lam = 1e-6
    it = 0
    for it in range(1, cfg.iterations + 1):  # noqa: B007 (it is reported)
        A = (J.T @ J).tocsc()
        step = spla.spsolve(A + sp.diags(lam * A.diagonal() + 1e-12), -(J.T @ e))
        e_new, J_new = residuals(x + step, data, cfg)
        cost_new = float(e_new @ e_new)
        if cost_new < cost:
            done = (cost - cost_new) < cfg.tol * max(cost, 1.0)
            x, e, J, cost = x + step, e_new, J_new, cost_new
            lam = max(lam / 10.0, 1e-12)
            if done:
                break
        else:
            lam *= 10.0
            if lam > 1e8:
                break
    return x, e, J, it


def subset(data: CalibrationData, keep: NDArray[np.bool_]) -> CalibrationData:
    """The data with only the detections in ``keep`` (epochs and odometry unchanged)."""
    return replace(data, scanner_index=data.scanner_index[keep],
                   epoch_index=data.epoch_index[keep], dt_s=data.dt_s[keep], z=data.z[keep],
                   cov_rb=data.cov_rb[keep], landmark_xy_m=data.landmark_xy_m[keep],
                   landmark_index=None if data.landmark_index is None
                   else data.landmark_index[keep])


def calibrate(data: CalibrationData, config: CalibrationConfig | None = None
              ) -> CalibrationResult:
    """Least squares over all observations, then once more with honest weights: each scanner's
    detection covariances are scaled up by its robust variance factor (median chi2 over the
    median of chi2 with 2 dof, 1.386; never scaled down) and detections whose chi2 still exceeds
    ``outlier_chi2`` (wrong associations, a reflector half hidden, a bumped pole) are dropped.
    Covariance = (J^T J)^-1 at the optimum; ``rms_whitened`` shows how well the weights fit."""
    cfg = CalibrationConfig() if config is None else config
    x, e, J, it = _solve(data, cfg, initial_params(data))
    n = data.z.shape[0]
    chi2 = np.sum(e[:2 * n].reshape(n, 2) ** 2, axis=1)
    factor = np.ones(len(data.scanners))
    for i in range(len(data.scanners)):
        mine = data.scanner_index == i
        if np.any(mine):
            factor[i] = max(1.0, float(np.median(chi2[mine])) / 1.386)
    f = factor[data.scanner_index]
    keep = chi2 / f <= cfg.outlier_chi2
    if not np.all(keep) or np.any(factor > 1.0):
        data = subset(replace(data, cov_rb=data.cov_rb * f[:, None, None]), keep)
        x, e, J, it2 = _solve(data, cfg, x)
        it += it2
    K, S = data.n_epochs, len(data.scanners)
    poses, theta, scale, _ = unpack(x, K, S)
    cov_th = _theta_covariance(J, K, S)
    prior_var = np.asarray(cfg.prior_sigma, float) ** 2
    out = []
    for i, name in enumerate(data.scanners):
        C = cov_th[N_THETA * i:N_THETA * (i + 1), N_THETA * i:N_THETA * (i + 1)]
        ident = tuple(bool(v) for v in np.diag(C) < (cfg.identified_ratio ** 2) * prior_var)
        t = theta[i]
        out.append(ScannerCalibration(name, (float(t[0]), float(t[1]),
                                             float(wrap_angle(t[2]))),
                                      float(t[3]), float(t[4]), C, ident))
    n_res = e.shape[0]
    return CalibrationResult(tuple(out), poses.copy(), float(np.sqrt(float(e @ e) / n_res)), it,
                             int(data.z.shape[0]), int(n - data.z.shape[0]),
                             (float(scale[0]), float(scale[1]), float(scale[2])))


def _theta_covariance(J: sp.csr_matrix, n_epochs: int, n_scanners: int) -> FloatArray:
    """Marginal covariance of the calibration parameters: Schur complement of the poses in the
    information matrix (the pose block is block-tridiagonal, solved sparsely)."""
    A = (J.T @ J).tocsc()
    n_p = 3 * n_epochs
    App = A[:n_p, :n_p].tocsc()
    Apt = A[:n_p, n_p:].toarray()
    Att = A[n_p:, n_p:].toarray()
    X = spla.spsolve(App, Apt) if n_p else np.zeros((0, Att.shape[0]))
    X = np.asarray(X).reshape(n_p, -1)
    info = Att - Apt.T @ X
    return np.asarray(np.linalg.inv(info))


__all__ = ["N_THETA", "CalibrationConfig", "CalibrationData", "CalibrationResult",
           "ScannerCalibration", "calibrate", "initial_params", "predict_ranges_bearings",
           "residuals", "subset"]
