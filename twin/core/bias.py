"""Systematic errors the localizer cannot estimate from one scan, kept honest in its covariance.

A range offset, a scale error or a mount error of a scanner is the same for all its observations;
added to each observation's noise it would average away like noise and the covariance would be
too small (the NEES too big). Instead the pose covariance gets the Schmidt "consider" term:
with the least-squares pose ``T = argmin sum r_i^T W_i r_i`` and ``dz_i = G_i db`` the
observation change caused by biases ``b`` with covariance ``Sigma_b``,

    dT = P J^T W G db,   P_c = P + S Sigma_b S^T,   S = P J^T W G

(P = (J^T W J)^-1 the noise-only covariance, Eqs. 19-23's range/bearing model). Per-reflector
errors (tilted poles, bumped reflectors) are independent between reflectors: they enter as an
extra isotropic landmark position variance, like the map's own covariance.

Bias parameters: per scanner (range offset, range scale, mount x, mount y, mount yaw), plus one
range offset common to all scanners (range walk on retro-reflective film, reflector diameter).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.trilateration import Observations, jacobians, predict

FloatArray = NDArray[np.float64]
_FD_M, _FD_RAD = 1e-4, 1e-5  # finite-difference steps of the mount derivatives


@dataclass(frozen=True)
class BiasModel:
    """1-sigma sizes of the biases the localizer considers (all zero: the plain covariance)."""

    range_offset_sigma_m: float = 0.0  # per scanner
    range_scale_sigma: float = 0.0  # per scanner
    mount_xy_sigma_m: float = 0.0  # per scanner and axis
    mount_yaw_sigma_rad: float = 0.0  # per scanner (mount yaw and encoder zero)
    common_range_sigma_m: float = 0.0  # every scanner alike
    landmark_sigma_m: float = 0.0  # per reflector, independent (pole tilt, bump)

    @property
    def active(self) -> bool:
        return any(v > 0 for v in (self.range_offset_sigma_m, self.range_scale_sigma,
                                   self.mount_xy_sigma_m, self.mount_yaw_sigma_rad,
                                   self.common_range_sigma_m))


def bias_jacobian(obs: Observations, T_map_base: FloatArray) -> tuple[FloatArray, list[str]]:
    """G (2n, 1 + 5 k): d(range, bearing) of every observation per bias parameter, k scanners;
    and the scanner names in column order."""
    n = len(obs)
    names = sorted(set(obs.scanner))
    G = np.zeros((n, 2, 1 + 5 * len(names)))
    z0 = predict(T_map_base, obs.T_base_scanner, obs.landmark_xy_m)
    G[:, 0, 0] = 1.0
    for k, name in enumerate(names):
        rows = np.array([s == name for s in obs.scanner])
        c = 1 + 5 * k
        G[rows, 0, c] = 1.0
        G[rows, 0, c + 1] = z0[rows, 0]
        for j, step in enumerate((_FD_M, _FD_M, _FD_RAD)):
            Tbs = obs.T_base_scanner[rows].copy()
            Tbs[:, j] += step
            dz = predict(T_map_base, Tbs, obs.landmark_xy_m[rows]) - z0[rows]
            dz[:, 1] = (dz[:, 1] + np.pi) % (2 * np.pi) - np.pi
            G[rows, :, c + 2 + j] = dz / step
    return G.reshape(2 * n, -1), names


def consider_cov(obs: Observations, T_map_base: FloatArray, P: FloatArray,
                 map_cov: FloatArray | None, bias: BiasModel) -> FloatArray:
    """The pose covariance with the considered biases, ``P + S Sigma_b S^T``."""
    if not bias.active or len(obs) == 0:
        return P
    Jp, Jm = jacobians(T_map_base, obs.T_base_scanner, obs.landmark_xy_m)
    R = obs.cov_rb.copy()
    if map_cov is not None:
        R = R + Jm @ map_cov[obs.landmark_index] @ Jm.transpose(0, 2, 1)
    W = np.linalg.inv(R)
    n = len(obs)
    WJ = (W @ Jp).reshape(2 * n, 3)  # block-diagonal W times J
    G, names = bias_jacobian(obs, T_map_base)
    S = P @ WJ.T @ G
    per = [bias.range_offset_sigma_m, bias.range_scale_sigma, bias.mount_xy_sigma_m,
           bias.mount_xy_sigma_m, bias.mount_yaw_sigma_rad]
    sig = np.array([bias.common_range_sigma_m] + per * len(names))
    return np.asarray(P + (S * sig**2) @ S.T)
