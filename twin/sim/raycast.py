"""The one ray-casting seam of the twin: every ray in ``twin/`` is cast here.

Scanners (:mod:`twin.sim.scanner`, :mod:`twin.sim.imperfect_scan`), the planner's candidate
visibility (:mod:`twin.plan.visibility`) and the as-built scans (:mod:`twin.mission.asbuilt_scan`)
ask a :class:`RayCaster` for the first surface along a bundle of rays sharing one origin.
:class:`MujocoRayCaster` answers with ``mj_multiRay`` on one compiled model and its data; a
GPU backend (a batched caster over the same scene) would implement the same protocol.

Frames and units: origins and directions in the world frame, metres; directions need not be
unit vectors (MuJoCo scales the distance by their length: the callers pass unit vectors).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int32]

GROUP_STATIC = 0  # floor, reflectors, objects: seen by rays and renders
GROUP_SCAN_PLANE = 1  # wall chunks whose layer spans the scan height
GROUP_COLLISION = 3  # collision-only geoms: neither rendered nor cast against
GROUP_OFF_PLANE = 4  # wall chunks of other layers and decor: rendered, not cast against
N_GROUPS = 6  # mjNGROUP

#: Geom groups a scan casts against (twin.sim.walls' module docstring: ray culling).
RAY_GROUPS = np.array([1 if g in (GROUP_STATIC, GROUP_SCAN_PLANE, 2) else 0
                       for g in range(N_GROUPS)], dtype=np.uint8)


def group_mask(*groups: int) -> NDArray[np.uint8]:
    """A ray mask casting against the given geom groups only."""
    out = np.zeros(N_GROUPS, np.uint8)
    out[list(groups)] = 1
    return out


@dataclass(frozen=True)
class RayHits:
    """First hits of ``n`` rays: distance (inf on a miss), geom id (-1 on a miss) and the
    surface normal at the hit (world frame, (n, 3); undefined on a miss)."""

    dist_m: FloatArray
    geom_id: IntArray
    normal_world: FloatArray

    @property
    def hit(self) -> NDArray[np.bool_]:
        return np.asarray(self.geom_id >= 0)


class RayCaster(Protocol):
    """Casts rays from one origin against the scene (the backend's own copy of it)."""

    def cast(self, origin_world: FloatArray, directions_world: FloatArray, *,
             groups: NDArray[np.uint8] = RAY_GROUPS, exclude_body: int = -1,
             cutoff_m: float, include_static: bool = True) -> RayHits:
        """First hit of each ray (``directions_world`` (n, 3)) from ``origin_world`` (3,),
        against the geoms of ``groups`` (mask of length 6), leaving out the geoms of body
        ``exclude_body`` (-1: none). ``cutoff_m`` culls geoms whose bounding volume lies
        farther (MuJoCo's meaning): hits beyond it may still come back, callers apply their
        own range limits."""
        ...


class MujocoRayCaster:
    """:class:`RayCaster` on a compiled MuJoCo model and a data with current kinematics
    (``mj_kinematics`` run by the owner). One data per thread: ``mj_multiRay`` uses the
    data's stack (twin.sim.simulation, issue 16)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data

    def cast(self, origin_world: FloatArray, directions_world: FloatArray, *,
             groups: NDArray[np.uint8] = RAY_GROUPS, exclude_body: int = -1,
             cutoff_m: float, include_static: bool = True) -> RayHits:
        vec = np.ascontiguousarray(directions_world, dtype=float).reshape(-1, 3)
        n = vec.shape[0]
        gid = np.empty(n, np.int32)
        dist = np.empty(n)
        normal = np.empty(3 * n)
        mujoco.mj_multiRay(self.model, self.data, np.ascontiguousarray(origin_world, float),
                           vec.ravel(), groups, int(include_static), exclude_body, gid, dist,
                           normal, n, cutoff_m)
        return RayHits(np.where(gid >= 0, dist, np.inf), gid, normal.reshape(n, 3))
