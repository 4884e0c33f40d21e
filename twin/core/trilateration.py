"""Pose from matched reflectors: the paper's trilateration (Eqs. 19-23) and a nonlinear refinement.

Measurement model (one row per detection, any scanner): the scanner pose is
``T_map_scanner = T_map_base * T_base_scanner``; with ``d = m - t_map_scanner`` the reflector centre
``m`` is seen at range ``|d|`` and bearing ``atan2(d_y, d_x) - yaw_map_scanner``. Ranges are to the
reflector CENTRE, i.e. Eq. 19's ``h_i + D_r / 2``.

What runs: the localizer calls :func:`refine_pose` (Gauss-Newton on this model, the ONE
measurement model of the package: :func:`predict`, :func:`jacobians`, the EKF update and the
CRLB all evaluate ``_linearize``), started from the EKF prior or the triangle matcher's Kabsch
fit. The paper's closed form (Eqs. 20-23): :mod:`twin.core.paper_trilateration`; the
observations' covariance and weights: :mod:`twin.core.rb_covariance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle, wrap_angle_float
from twin.core.paper_trilateration import (  # the paper's closed form: its home before
    heading_from_bearings as heading_from_bearings,
)
from twin.core.paper_trilateration import paper_pose as paper_pose
from twin.core.paper_trilateration import trilaterate_linear as trilaterate_linear
from twin.core.rb_covariance import (
    JointWeights,
    inv2,
    inv_by_reflector,
    inv_or_pinv,
    meas_cov_full,
    meas_cov_joint,
    shared_mask,
    whitener,
)
from twin.core.smallmat import eigvalsh_sym3_min, inv_sym3, solve_sym3

FloatArray = NDArray[np.float64]
_STEP_RIDGE = 1e-12  # on H's diagonal: keeps a GN step finite when heading is barely observable


@dataclass(frozen=True)
class Observations:
    """n range/bearing observations of map reflectors, stacked.

    T_base_scanner (n, 3), landmark_xy_m (n, 2) map-frame centres, z (n, 2) measured
    (range_m, bearing_rad) in the scanner frame, cov_rb (n, 2, 2), landmark_index (n,) map rows,
    scanner (n,) scanner names.
    """

    T_base_scanner: FloatArray
    landmark_xy_m: FloatArray
    z: FloatArray
    cov_rb: FloatArray
    landmark_index: NDArray[np.intp]
    scanner: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.z.shape[0])

    def subset(self, keep: NDArray[np.intp] | NDArray[np.bool_]) -> Observations:
        k = np.arange(len(self))[keep]
        return Observations(self.T_base_scanner[k], self.landmark_xy_m[k], self.z[k],
                            self.cov_rb[k], self.landmark_index[k],
                            tuple(self.scanner[i] for i in k))


def _zero_measurement(T_base_scanner: FloatArray, landmark_xy: FloatArray
                      ) -> tuple[NDArray[np.complex128], NDArray[np.complex128], FloatArray,
                                 NDArray[np.complex128]]:
    """``_linearize``'s inputs for a zero measurement (its residual is then -h(T))."""
    b, m = np.asarray(T_base_scanner, float), np.asarray(landmark_xy, float)
    return (b[:, 0] + 1j * b[:, 1], m[:, 0] + 1j * m[:, 1], np.zeros(b.shape[0]),
            np.exp(1j * b[:, 2]))


def predict(T_map_base: FloatArray, T_base_scanner: FloatArray,
            landmark_xy: FloatArray) -> FloatArray:
    """(n, 2) predicted (range_m, bearing_rad): the solver's model (``_linearize``) at z = 0."""
    res, _, _, _ = _linearize(np.asarray(T_map_base, float),
                              *_zero_measurement(T_base_scanner, landmark_xy))
    return np.stack([-res[:, 0], np.asarray(wrap_angle(-res[:, 1]))], axis=1)


def jacobians(T_map_base: FloatArray, T_base_scanner: FloatArray,
              landmark_xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(n, 2, 3) d(range, bearing)/d(x, y, yaw) of the base and (n, 2, 2) d/d(landmark xy):
    the Jacobians the solver uses (``_linearize``)."""
    _, Jp, u, v = _linearize(np.asarray(T_map_base, float),
                             *_zero_measurement(T_base_scanner, landmark_xy))
    return Jp, _landmark_jacobian(u, v)


@dataclass(frozen=True)
class RefineResult:
    T_map_base: FloatArray
    cov: FloatArray  # (J^T W J)^-1, 3x3
    residuals: FloatArray  # (n, 2) measured - predicted (range_m, bearing_rad)
    nis: FloatArray  # (n,) per-observation normalised squared residual
    chi2: float
    iterations: int
    J_pose: FloatArray | None = None  # (n, 2, 3) d(range, bearing)/d(pose) at T_map_base
    singular: bool = False  # the observations do not fix the pose (covariance not finite)


def _linearize(T: FloatArray, B: NDArray[np.complex128], L: NDArray[np.complex128],
               z_range: FloatArray, E: NDArray[np.complex128]
               ) -> tuple[FloatArray, FloatArray, NDArray[np.complex128], NDArray[np.complex128]]:
    """Residual z - h(T) (n, 2) and d h/d pose (n, 2, 3): ``predict`` and ``jacobians`` fused.

    Planar vectors are complex numbers: ``B`` scanner offsets on the base, ``L`` landmarks,
    ``E = exp(i (bearing_measured + yaw_base_scanner))``. With ``d = L - t - e^{i yaw} B`` the
    range is |d| and the bearing residual ``angle(E e^{i yaw} conj(d))`` is wrapped by
    construction. Also returns ``u = d / |d|`` and ``v = d / |d|^2`` (landmark Jacobian rows).
    """
    eth = complex(math.cos(T[2]), math.sin(T[2]))
    Rb = eth * B
    d = L - complex(T[0], T[1]) - Rb
    r = np.abs(d)
    u = d / r
    v = u / r
    n = d.shape[0]
    res = np.empty((n, 2))
    res[:, 0] = z_range - r
    w = E * eth * d.conj()
    res[:, 1] = np.arctan2(w.imag, w.real)
    J = np.empty((n, 2, 3))
    J[:, 0, 0], J[:, 0, 1] = -u.real, -u.imag
    J[:, 0, 2] = (u.conj() * Rb).imag  # d|d|/dyaw = u . (-i R b)
    J[:, 1, 0], J[:, 1, 1] = v.imag, -v.real
    J[:, 1, 2] = -(v.conj() * Rb).real - 1.0
    return res, J, u, v


def residuals_and_jacobian(T_map_base: FloatArray, obs: Observations
                           ) -> tuple[FloatArray, FloatArray]:
    """(n, 2) residuals z - h(T) (bearing wrapped) and (n, 2, 3) d h / d pose at ``T``."""
    res, J, _, _ = _linearize(np.asarray(T_map_base, float), *_complex_obs(obs))
    return res, J


def _landmark_jacobian(u: NDArray[np.complex128], v: NDArray[np.complex128]) -> FloatArray:
    """(n, 2, 2) d(range, bearing)/d(landmark xy) from ``_linearize``'s u and v."""
    Jm = np.empty((u.shape[0], 2, 2))
    Jm[:, 0, 0], Jm[:, 0, 1] = u.real, u.imag
    Jm[:, 1, 0], Jm[:, 1, 1] = -v.imag, v.real
    return Jm


#: Above this many observations the full measurement covariance is inverted per reflector
#: (:func:`~twin.core.rb_covariance.inv_by_reflector`). Below it one dense inverse of at most
#: 80 x 80 is cheap, and it keeps the static figures bit for bit
#: (tests/data/ideal_static_errors_seed1.json: one scan per scanner, n <= ~20); a station's
#: repeated measurement (5 scans x 2 scanners, n ~ 70-90) is above it.
GROUPED_INVERSE_MIN_OBS = 40


def _complex_obs(obs: Observations) -> tuple[NDArray[np.complex128], NDArray[np.complex128],
                                              FloatArray, NDArray[np.complex128]]:
    b = obs.T_base_scanner
    return (b[:, 0] + 1j * b[:, 1], obs.landmark_xy_m[:, 0] + 1j * obs.landmark_xy_m[:, 1],
            obs.z[:, 0], np.exp(1j * (obs.z[:, 1] + b[:, 2])))


def refine_pose(obs: Observations, T0: FloatArray, *, map_cov: FloatArray | None = None,
                prior: tuple[FloatArray, FloatArray] | None = None, iterations: int = 10,
                tol: float = 1e-9, map_cov_joint: FloatArray | None = None) -> RefineResult:
    """Gauss-Newton over ranges and bearings of all scanners; optional prior (pose, cov) term.

    Minimises e^T R^-1 e (R the measurement covariance: block diagonal unless a reflector with a
    map covariance is seen twice, then full) plus the prior's Mahalanobis term; returns the pose,
    its covariance (J^T R^-1 J + P^-1)^-1, the residuals and each observation's NIS. Stops when
    a step is below ``tol`` (norm over m and rad); that last step is applied and the residuals
    follow it to first order (GN's own linearisation; on mm residuals the next step would be
    ~1e-4 of it), the covariance and ``J_pose`` stay at the last linearisation point.
    ``map_cov_joint`` (2k, 2k), with ``map_cov``: the map errors of different reflectors are
    correlated too (R full), so a fix on several reflectors does not average them down.
    """
    T = np.asarray(T0, float).copy()
    n = len(obs)
    B, L, zr, E = _complex_obs(obs)
    same = shared_mask(obs, map_cov)
    joint = map_cov_joint if map_cov is not None else None

    def full_cov(u: NDArray[np.complex128], v: NDArray[np.complex128]) -> FloatArray:
        Jm = _landmark_jacobian(u, v)
        if joint is not None:
            return meas_cov_joint(obs, Jm, joint)
        return meas_cov_full(obs, Jm, map_cov, same)  # type: ignore[arg-type]
    if joint is not None and same is None:
        same = np.eye(n, dtype=bool)  # the full path
    Pi = None if prior is None else inv_or_pinv(np.asarray(prior[1], float))
    M_fixed = whitener(obs.cov_rb) if map_cov is None else None
    # the joint map covariance over many observations: R^-1 products by Woodbury (below the
    # threshold the dense inverse is cheap and keeps the static figures bit for bit)
    woodbury = (joint is not None and n > GROUPED_INVERSE_MIN_OBS
                and bool(np.isfinite(joint).all()) and bool(np.isfinite(obs.cov_rb).all()))
    it = 0
    W = M = None
    jw: JointWeights | None = None
    singular = False
    while True:
        res, J, u, v = _linearize(T, B, L, zr, E)
        if map_cov is None:
            M = M_fixed
        elif same is None:
            Jm = _landmark_jacobian(u, v)
            M = whitener(obs.cov_rb + Jm @ map_cov[obs.landmark_index] @ Jm.transpose(0, 2, 1))
        elif woodbury:
            assert joint is not None
            jw = JointWeights(obs, _landmark_jacobian(u, v), joint)
        else:
            Rf = full_cov(u, v)
            # per-reflector blocks only while reflectors are independent (no joint map cov)
            W = (inv_or_pinv(Rf) if n <= GROUPED_INVERSE_MIN_OBS or joint is not None
                 else inv_by_reflector(Rf, obs.landmark_index))
        Jf = J.reshape(2 * n, 3)
        if M is not None:
            Jw = (M @ J).reshape(2 * n, 3)
            H = Jw.T @ Jw
            g = Jw.T @ (M @ res[:, :, None]).reshape(2 * n)
        elif jw is not None:
            H = jw.quad(Jf, Jf)
            g = jw.quad(Jf, res.reshape(2 * n, 1))[:, 0]
        else:
            assert W is not None
            WJ = W @ Jf
            H = Jf.T @ WJ
            g = WJ.T @ res.reshape(2 * n)
        if Pi is not None and prior is not None:
            H = H + Pi
            dp = np.asarray(prior[0], float) - T
            dp[2] = float(wrap_angle(dp[2]))
            g = g + Pi @ dp
        if it >= iterations:
            break
        step = _step(H, g)
        if step is None:  # not finite: keep the last pose, report the singular geometry
            singular = True
            break
        T = T + step
        T[2] = wrap_angle_float(float(T[2]))
        it += 1
        if float(step @ step) < tol * tol:
            res = res - (Jf @ step).reshape(n, 2)
            break
    if M is not None:
        ew = (M @ res[:, :, None])[:, :, 0]
        nis = (ew * ew).sum(axis=1)
        chi2 = float(nis.sum())
    elif jw is not None:
        nis = np.einsum("na,nab,nb->n", res, inv2(jw.diagonal_blocks()), res)
        e1 = res.reshape(2 * n, 1)
        chi2 = float(jw.quad(e1, e1)[0, 0])
    else:
        assert W is not None and map_cov is not None
        ii = np.arange(n)
        Rm = full_cov(u, v)
        blocks = Rm.reshape(n, 2, n, 2)[ii, :, ii, :]
        nis = np.einsum("na,nab,nb->n", res, inv2(blocks), res)
        e = res.reshape(2 * n)
        chi2 = float(e @ W @ e)
    # Observable only if H is well conditioned: relative eigenvalue floor 1e-12 (assumption:
    # ~1e4 above double rounding on H's scale; one reflector seen twice gives ~1e-17).
    trace = float(H[0, 0] + H[1, 1] + H[2, 2])
    if not math.isfinite(float(H.sum())) or eigvalsh_sym3_min(H) <= 1e-12 * trace:
        singular = True
    else:
        try:
            cov = inv_sym3(H)
        except np.linalg.LinAlgError:
            singular = True
    if singular:  # unobservable without a prior: no finite covariance
        cov = np.full((3, 3), np.inf)
    return RefineResult(T_map_base=T, cov=cov, residuals=res, nis=nis, chi2=chi2,
                        iterations=it, J_pose=J, singular=singular)


def _step(H: FloatArray, g: FloatArray) -> FloatArray | None:
    """Gauss-Newton step ``H^-1 g``; the minimum-norm step when ``H`` is singular (the pose
    direction the observations do not fix stays put); None when H or g is not finite."""
    try:  # the ridge keeps a step finite when heading is barely observable
        return solve_sym3(H, g, ridge=_STEP_RIDGE)
    except np.linalg.LinAlgError:  # singular or not finite (rare: checked only then)
        if not (np.isfinite(H).all() and np.isfinite(g).all()):
            return None
        return np.asarray(np.linalg.pinv(H) @ g, float)
