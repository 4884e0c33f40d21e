"""``twin calibrate``'s data: a short calibration pattern driven past the reflectors.

The pattern is kinematic (no controller, no wheels' dynamics: the calibration only needs scans
and odometry): segments of constant body twist from the world's home pose, forward and back,
left and right, turning both ways, and a mixed motion (the identifiability conditions of
:mod:`twin.core.calibration`: translations fix the mount yaw, rotations the mount x/y, changing
motion the time offset). The base is placed on the integrated true trajectory at every scan
(with its true velocity, for motion-dependent scanner terms), both scanners scan, the nominal
localizer (nominal extrinsics, tracking from the previous epoch) gives each epoch's starting pose
and the associations; odometry is emulated at ``odom_hz`` from the true twist
(``odometry.simulate_wheel_odometry``) and dead-reckoned between scans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from twin.core.calibration import CalibrationData
from twin.core.geometry import rot2, wrap_angle
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, LocalizerConfig
from twin.core.odometry import (
    OdometryNoise,
    integrate_poses,
    odometry_sigma,
    simulate_wheel_odometry,
)
from twin.core.scan import Scan
from twin.sim.simulation import Simulation
from twin.world.localization import localizer_config
from twin.world.schema import World

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PatternConfig:
    speed_m_s: float = 0.3  # assumption: a slow manoeuvre, 1.2 m per 4 s segment
    yaw_rate_rad_s: float = 0.3  # about 70 degrees per segment
    segment_s: float = 4.0
    scan_hz: float = 10.0  # scans used (of the R2000's 50 Hz): 10 per segment-second is plenty
    odom_hz: float = 100.0  # the mission's control rate
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    # association gate around the nominal localizer's pose: wide enough for cm and degree mount
    # errors (a 1.5 degree yaw error moves a reflector 10 m away by 26 cm; the paper world's
    # reflectors are metres apart)
    gate_sigma: tuple[float, float, float] = (0.05, 0.05, math.radians(1.5))
    # refine the reflectors' positions within CalibrationConfig.landmark_sigma_m of the map: a
    # pole bumped after the survey otherwise pulls the mounts (tests/test_calibration.py)
    refine_map: bool = True

    def segments(self) -> list[tuple[float, float, float]]:
        v, w = self.speed_m_s, self.yaw_rate_rad_s
        return [(v, 0, 0), (-v, 0, 0), (0, v, 0), (0, -v, 0), (0, 0, w), (0, 0, -w),
                (0.7 * v, 0.35 * v, 0.7 * w), (-0.7 * v, -0.35 * v, -0.7 * w), (0, 0, 0)]


def true_trajectory(start: tuple[float, float, float], cfg: PatternConfig
                    ) -> tuple[FloatArray, FloatArray, float]:
    """(N, 3) body twist and (N + 1, 3) true poses at the odometry rate, and its time step."""
    dt = 1.0 / cfg.odom_hz
    n_seg = int(round(cfg.segment_s / dt))
    twist = np.repeat(np.asarray(cfg.segments(), float), n_seg, axis=0)
    return twist, integrate_poses(start, twist, dt), dt


def collect(sim: Simulation, world: World, landmarks: LandmarkMap, seed: int,
            cfg: PatternConfig | None = None,
            localizer: LocalizerConfig | None = None) -> CalibrationData:
    """Drive the pattern in ``sim`` (walls as they stand) and gather the calibration data."""
    cfg = PatternConfig() if cfg is None else cfg
    lcfg = localizer_config(world) if localizer is None else localizer
    ss = np.random.SeedSequence(seed)
    rng_scan, rng_odom = (np.random.default_rng(s) for s in ss.spawn(2))
    twist, poses, dt = true_trajectory(world.home, cfg)
    # the world's wheels (imperfections.robot: scale error per axis and slip while the base
    # accelerates, as the mission's OdometrySensor reads them); the calibration is not told
    robot = world.imperfections.robot
    wheels = replace(cfg.odometry, scale_error=robot.odometry_scale,
                     slip_per_m_s2=robot.slip_per_m_s2)
    measured = simulate_wheel_odometry(twist, wheels, rng_odom, dt)
    stride = max(1, int(round(cfg.odom_hz / cfg.scan_hz)))
    nominal_ext = sim.extrinsics()
    names = tuple(e.name for e in nominal_ext)
    loc = Localizer(landmarks, nominal_ext, replace(lcfg, repeat_count=1))
    gate = np.diag(np.square(cfg.gate_sigma))
    rows: dict[str, list] = {k: [] for k in ("s", "k", "dt", "z", "cov", "lm", "li")}
    kept: list[int] = []  # odometry sample index of each kept epoch
    poses0: list[FloatArray] = []
    prior = None
    for j in range(0, twist.shape[0], stride):
        T = poses[j]
        sim.set_base_pose(T)
        sim.data.qvel[sim.base_dof[:2]] = rot2(float(T[2])) @ twist[j, :2]
        sim.data.qvel[sim.base_dof[2]] = twist[j, 2]
        sim.data.time = j * dt
        scans = sim.scan(rng_scan)
        est = loc.localize(scans, prior=prior)
        if est.status in ("lost", "ambiguous") or not np.all(np.isfinite(est.pose)):
            prior = None
            continue
        prior = (est.pose, gate)
        obs = loc.observations(scans, est.pose, gate)
        if len(obs) < 3:
            continue
        by_name = {s.scanner: s for s in scans}
        k = len(kept)
        kept.append(j)
        poses0.append(est.pose)
        for i in range(len(obs)):
            rows["s"].append(names.index(obs.scanner[i]))
            rows["k"].append(k)
            rows["dt"].append(_stamp(by_name[obs.scanner[i]], float(obs.z[i, 1])) - j * dt)
        rows["z"].append(obs.z)
        rows["cov"].append(obs.cov_rb)
        rows["lm"].append(obs.landmark_xy_m)
        rows["li"].append(obs.landmark_index)
    if len(kept) < 2:
        raise RuntimeError("calibration pattern: fewer than two epochs localized")
    delta, dcov = _odometry_increments(measured, kept, dt, cfg.odometry)
    half = stride // 2
    epoch_twist = np.array([measured[max(0, j - half):j + half + 1].mean(axis=0) for j in kept])
    return CalibrationData(
        names, np.array([e.T_base_scanner for e in nominal_ext], float),
        np.array(rows["s"], np.intp), np.array(rows["k"], np.intp), np.array(rows["dt"], float),
        np.concatenate(rows["z"]), np.concatenate(rows["cov"]), np.concatenate(rows["lm"]),
        epoch_twist, np.array(poses0), delta, dcov,
        np.concatenate(rows["li"]).astype(np.intp) if cfg.refine_map else None, len(landmarks))


def _stamp(scan: Scan, bearing_rad: float) -> float:
    """Stamp of the beam at ``bearing_rad`` (the scan's own stamp when beams carry no time)."""
    if scan.beam_time_s is None:
        return scan.t_s
    i = int(np.argmin(np.abs(wrap_angle(scan.angles_rad - bearing_rad))))
    return scan.t_s + float(scan.beam_time_s[i])


def _odometry_increments(measured: FloatArray, kept: list[int], dt: float,
                         noise: OdometryNoise) -> tuple[FloatArray, FloatArray]:
    """Dead-reckoned ``P_k^-1 P_k+1`` between kept epochs and a diagonal covariance: white
    per-sample velocity noise (``odometry_sigma`` of the measured speed) times dt, summed
    (first order: the coupling through the heading is neglected over 0.1 s)."""
    deltas, covs = [], []
    for a, b in zip(kept[:-1], kept[1:], strict=True):
        seg = measured[a:b]
        deltas.append(integrate_poses((0.0, 0.0, 0.0), seg, dt)[-1])
        var = np.sum((odometry_sigma(seg, noise.sigma_frac, noise.sigma_floor) * dt) ** 2, axis=0)
        covs.append(np.diag(var))
    return np.array(deltas), np.array(covs)
