"""The localizer's answer as a :class:`~twin.core.pose_estimate.PoseEstimate`: a fix (the
refined pose with its considered covariance, GDOP, residual, NIS, integrity status and the
fault checks' findings) or no fix (lost or ambiguous; with a prior, the prior echoed)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.bias import consider_cov
from twin.core.consistency import nis_by_reflector
from twin.core.crlb import gdop, gdop_from_jacobian
from twin.core.fde import Checks
from twin.core.integrity import Status, assess
from twin.core.localizer_map import LocalizerMapTerms
from twin.core.pose_estimate import LocalizerConfig, PoseEstimate, ScannerReport
from twin.core.tracker import Pairs
from twin.core.trilateration import Observations, RefineResult

FloatArray = NDArray[np.float64]
Method = Literal["global", "tracking", "prior", "none"]


def scanner_reports(counts: dict[str, int], used: dict[str, int]
                    ) -> tuple[ScannerReport, ...]:
    return tuple(ScannerReport(n, c, used.get(n, 0)) for n, c in sorted(counts.items()))


def no_fix(P0: tuple[FloatArray, FloatArray] | None, ambiguous: bool, n_det: int,
           counts: dict[str, int]) -> PoseEstimate:
    """"ambiguous" or "lost"; the pose and covariance are the prior's (NaN without one)."""
    status: Status = "ambiguous" if ambiguous else "lost"
    pose = P0[0] if P0 is not None else np.full(3, np.nan)
    cov = P0[1] if P0 is not None else np.full((3, 3), np.nan)
    why: tuple[str, ...] = ("global matching ambiguous",) if ambiguous else ()
    if P0 is not None:
        why += ("no fix: the pose given is the prior, not a measurement",)
    return PoseEstimate(float(pose[0]), float(pose[1]), float(pose[2]), cov, status, (),
                        float("nan"), n_det, scanner_reports(counts, {}), "none",
                        reasons=why)


def fix_estimate(result: tuple[RefineResult, Pairs, Observations], checks: Checks, *,
                 method: Method, n_det: int, counts: dict[str, int], ids: tuple[str, ...],
                 config: LocalizerConfig, terms: LocalizerMapTerms) -> PoseEstimate:
    """The fix of ``result`` (after the fault checks) assessed against ``config.integrity``."""
    cfg = config
    res, pairs, obs = result
    reports_used: dict[str, int] = {}
    for s in obs.scanner:
        reports_used[s] = reports_used.get(s, 0) + 1
    used = tuple(sorted({ids[m] for m in obs.landmark_index.tolist()}))
    T = res.T_map_base
    d_pair = np.array(pairs, dtype=np.intp).reshape(-1, 2)
    # mean distance of the paired detections to their reflectors
    residual = float(np.sqrt(checks.d2_m2[d_pair[:, 0], d_pair[:, 1]]).sum()) / len(pairs)
    g = gdop_from_jacobian(res.J_pose) if res.J_pose is not None else gdop(
        T, obs.T_base_scanner, obs.landmark_xy_m)
    mean_nis = float(res.nis.sum()) / len(res.nis)
    cov = consider_cov(obs, T, res.cov, terms.map_cov, cfg.bias, terms.map_cov_consider)
    status, reasons = assess(len(used), cov, g, mean_nis, residual, cfg.integrity,
                             checks.protection_level_m, checks.reasons)
    nis = tuple(nis_by_reflector(ids, obs.landmark_index, res.nis).items())
    return PoseEstimate(float(T[0]), float(T[1]), float(T[2]), cov, status, used, residual,
                        n_det, scanner_reports(counts, reports_used), method, g, mean_nis,
                        reasons, checks.protection_level_m, checks.excluded, checks.decoys,
                        nis)
