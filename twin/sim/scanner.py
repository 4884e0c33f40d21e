"""Emulation of a Pepperl+Fuchs R2000 360-degree scanner (rays: :mod:`twin.sim.raycast`).

Per beam: range to the first surface (Gaussian noise, seeded), whether that surface is the
robot itself, an echo amplitude from the surface's retro-reflectivity, the incidence angle
and the range (:class:`~twin.world.schema.IntensityModel`), and a reflector flag from the
amplitude threshold. Any shiny surface can therefore raise false flags, as on a real site.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.core.scan import Scan
from twin.sim.imperfect_scan import ImperfectScanner, ScanContext, imperfect_scan
from twin.sim.r2000_output import wire_amplitudes, wire_ranges
from twin.sim.raycast import RAY_GROUPS, MujocoRayCaster, RayHits
from twin.world.imperfections import ScannerModel, ScannerTerms
from twin.world.schema import ScannerConfig

AMPLITUDE_MIN, AMPLITUDE_MAX = 32.0, 4095.0  # R2000 echo scale (datasheet)


class ScannerSim:
    """One scanner: a site on the robot and a body that rays leave out (its housing)."""

    def __init__(self, model: mujoco.MjModel, body: str, config: ScannerConfig,
                 robot_root: str = "base_link",
                 imperfect: tuple[ScannerModel, ScannerTerms] | None = None) -> None:
        self.name = body
        self.config = config
        self.imperfect = imperfect  # None: the ideal scanner (docs/imperfections.md)
        self.base_id = model.body(robot_root).id
        self.site_id = model.site(f"{body}_site").id
        self.body_id = model.body(body).id
        n = config.samples
        self.angles_rad = np.asarray(wrap_angle(np.arange(n) * (2.0 * np.pi / n)))
        self._local = np.stack([np.cos(self.angles_rad), np.sin(self.angles_rad), np.zeros(n)], 1)
        root = model.body(robot_root).id
        in_robot = np.zeros(model.nbody, dtype=bool)
        for b in range(model.nbody):
            p = b
            while p > 0 and p != root:
                p = model.body_parentid[p]
            in_robot[b] = p == root
        self._geom_is_robot = in_robot[model.geom_bodyid]
        self._reflectivity = model.geom_user[:, 0].copy() if model.nuser_geom else np.zeros(
            model.ngeom)
        # run-time state (faults, twin/sim/faults.py): no returns at all; extra range noise
        # (1 sigma, m) and a fraction of beams dropped
        self.blind = False
        self.extra_sigma_m = 0.0
        self.dropout = 0.0

    def cast(self, model: mujoco.MjModel, data: mujoco.MjData
             ) -> tuple[NDArray[np.float64], NDArray[np.int32], NDArray[np.float64]]:
        """Exact ray distances (inf on miss), hit geom ids (-1) and cos(incidence)."""
        R = data.site_xmat[self.site_id].reshape(3, 3)
        vec = self._local @ R.T
        hits = self.cast_from(model, data, data.site_xpos[self.site_id], vec)
        cos_inc = np.abs(np.einsum("ij,ij->i", hits.normal_world, vec))
        return hits.dist_m, hits.geom_id, cos_inc

    def cast_from(self, model: mujoco.MjModel, data: mujoco.MjData, origin: NDArray[np.float64],
                  vec: NDArray[np.float64]) -> RayHits:
        """The scanner's rays from any origin along (m, 3) world directions (its housing
        left out, its range cut-off): :mod:`twin.sim.raycast`."""
        return MujocoRayCaster(model, data).cast(origin, vec, groups=RAY_GROUPS,
                                                 exclude_body=self.body_id,
                                                 cutoff_m=self.config.range_max_m)

    def amplitude(self, gid: NDArray[np.int32], dist: NDArray[np.float64],
                  cos_inc: NDArray[np.float64]) -> NDArray[np.float64]:
        """Noise-free, unclipped echo amplitude (IntensityModel) of each beam."""
        im = self.config.intensity
        return np.asarray(
            AMPLITUDE_MAX * self._reflectivity[np.maximum(gid, 0)]
            * np.clip(cos_inc, 0.0, 1.0) ** im.incidence_exponent
            * np.minimum(1.0, (im.r_ref_m / np.maximum(dist, 1e-6)) ** im.range_exponent))

    def pose_world(self, data: mujoco.MjData) -> NDArray[np.float64]:
        R = data.site_xmat[self.site_id].reshape(3, 3)
        p = data.site_xpos[self.site_id]
        return np.array([p[0], p[1], np.arctan2(R[1, 0], R[0, 0])])

    def scan(self, model: mujoco.MjModel, data: mujoco.MjData, t_s: float,
             rng: np.random.Generator, ctx: ScanContext | None = None) -> Scan:
        """One scan with the kinematics of ``data`` (call ``mj_kinematics`` first); with
        imperfections, ``ctx`` carries the base twist and the floor tilt."""
        cfg = self.config
        if self.imperfect is not None:
            im = cfg.intensity
            sc = ImperfectScanner(
                self.name, self.site_id, self.base_id, self.angles_rad, self._geom_is_robot,
                math.hypot(cfg.range_sigma_m, self.extra_sigma_m), cfg.rate_hz,
                (cfg.range_min_m, cfg.range_max_m), im.threshold, im.noise_rel,
                self.imperfect[0], self.imperfect[1])
            return self._faulted(imperfect_scan(
                sc, data, lambda o, v: self.cast_from(model, data, o, v), self.amplitude,
                ctx or ScanContext(), t_s, rng), rng)
        dist, gid, cos_inc = self.cast(model, data)
        hit = np.isfinite(dist) & (dist <= cfg.range_max_m) & (dist >= cfg.range_min_m)
        sigma = math.hypot(cfg.range_sigma_m, self.extra_sigma_m)
        noisy = dist + rng.normal(0.0, sigma, dist.shape)
        ranges = wire_ranges(np.where(hit, noisy, np.nan))
        g = np.maximum(gid, 0)
        im = cfg.intensity
        amp = self.amplitude(gid, dist, cos_inc)
        amp *= 1.0 + im.noise_rel * rng.standard_normal(amp.shape)
        amp = wire_amplitudes(np.clip(amp, AMPLITUDE_MIN, AMPLITUDE_MAX))
        intensity = np.where(hit, amp, np.nan)
        flag = hit & (amp >= im.threshold)
        self_hit = hit & self._geom_is_robot[g]
        return self._faulted(Scan(
            scanner=self.name, t_s=float(t_s), angles_rad=self.angles_rad.copy(),
            ranges_m=ranges, intensity=intensity, flag=flag, self_hit=self_hit,
            pose_world=self.pose_world(data)), rng)

    def _faulted(self, scan: Scan, rng: np.random.Generator) -> Scan:
        """A dead (``blind``) or degraded (``dropout``) scanner's losses, drawn from the
        generator after the noise: a healthy scanner's stream is unchanged."""
        if not (self.blind or self.dropout > 0.0):
            return scan
        shape = scan.ranges_m.shape
        lost = np.ones(shape, bool) if self.blind else rng.random(shape) < self.dropout
        return replace(scan, ranges_m=np.where(lost, np.nan, scan.ranges_m),
                       intensity=np.where(lost, np.nan, scan.intensity),
                       flag=scan.flag & ~lost, self_hit=scan.self_hit & ~lost)
