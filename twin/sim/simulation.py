"""The one object that owns MjModel/MjData for a world: robot, walls, scanners.

Everything else (mission, CLI, sweeps) talks to MuJoCo through a :class:`Simulation`.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import compose, inverse
from twin.core.scan import Scan, ScannerExtrinsics
from twin.sim.builder import DEFAULT_CHUNK_M, ROBOT_ROOT, SCANNER_BODIES, build_model
from twin.sim.scanner import ScannerSim
from twin.sim.walls import WallState
from twin.world.schema import World

BASE_JOINTS = ("base_x_joint", "base_y_joint", "base_yaw_joint")
ARM_JOINTS = tuple(f"a{i}_joint" for i in range(1, 7))


class Simulation:
    """A world compiled into MuJoCo, with its printed walls and its two scanners."""

    def __init__(self, world: World, chunk_m: float = DEFAULT_CHUNK_M,
                 threads: bool = True) -> None:
        self.world = world
        self.model = build_model(world, chunk_m)
        self.data = mujoco.MjData(self.model)
        # Scans are cast in a lighter twin of the model (see builder.build_spec).
        self.scan_model = build_model(world, chunk_m, for_scans=True)
        self.scan_data = mujoco.MjData(self.scan_model)
        if self.scan_model.nq != self.model.nq:
            raise RuntimeError("scan model and simulation model disagree on the robot's joints")
        self.walls = WallState(world, chunk_m, [(self.model, self.data),
                                                (self.scan_model, self.scan_data)])
        self.scanners = [ScannerSim(self.scan_model, b, world.scanner, ROBOT_ROOT)
                         for b in SCANNER_BODIES]
        self.base_qpos = np.array([self.model.joint(j).qposadr[0] for j in BASE_JOINTS])
        self.base_dof = np.array([self.model.joint(j).dofadr[0] for j in BASE_JOINTS])
        self.arm_qpos = np.array([self.model.joint(j).qposadr[0] for j in ARM_JOINTS])
        self.arm_dof = np.array([self.model.joint(j).dofadr[0] for j in ARM_JOINTS])
        self.base_actuators = np.array([self.model.actuator(j).id for j in BASE_JOINTS])
        self.arm_actuators = np.array([self.model.actuator(j).id for j in ARM_JOINTS])
        self._pool = (ThreadPoolExecutor(max_workers=len(self.scanners) - 1)
                      if threads and len(self.scanners) > 1 else None)
        self.reset()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- state -------------------------------------------------------------------------
    def reset(self, keyframe: str = "home") -> None:
        """Robot at the world's home pose with the arm in a keyframe posture."""
        kid = self.model.keyframe(keyframe).id
        mujoco.mj_resetDataKeyframe(self.model, self.data, kid)
        self.data.ctrl[self.arm_actuators] = self.data.qpos[self.arm_qpos]
        self.set_base_pose(self.world.home)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def set_base_pose(self, T_world_base: Sequence[float]) -> None:
        """Teleport the base (truth) and stop it; the arm keeps its joint angles."""
        self.data.qpos[self.base_qpos] = np.asarray(T_world_base, dtype=float)
        self.data.qvel[self.base_dof] = 0.0
        self.data.ctrl[self.base_actuators] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def base_pose(self) -> NDArray[np.float64]:
        """True ``T_world_base`` (x, y, yaw)."""
        return np.asarray(self.data.qpos[self.base_qpos], dtype=float).copy()

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)

    # -- sensing -----------------------------------------------------------------------
    def extrinsics(self) -> list[ScannerExtrinsics]:
        """``T_base_scanner`` of each scanner, read from the model's current kinematics."""
        T_world_base = self.base_pose()
        self.sync_scan_model()
        out = []
        for s in self.scanners:
            x, y, yaw = compose(inverse(T_world_base), s.pose_world(self.scan_data))
            out.append(ScannerExtrinsics(s.name, (float(x), float(y), float(yaw))))
        return out

    def sync_scan_model(self) -> None:
        """Copy the robot's joint state into the scan model and refresh its kinematics."""
        self.scan_data.qpos[:] = self.data.qpos
        self.scan_data.time = self.data.time
        mujoco.mj_kinematics(self.scan_model, self.scan_data)

    def scan(self, rng: np.random.Generator) -> list[Scan]:
        """One scan of every scanner at the current state (kinematics refreshed first)."""
        self.sync_scan_model()
        t = self.time_s
        seeds = rng.integers(0, 2**63 - 1, size=len(self.scanners))
        gens = [np.random.default_rng(int(s)) for s in seeds]
        if self._pool is None:
            return [s.scan(self.scan_model, self.scan_data, t, g)
                    for s, g in zip(self.scanners, gens, strict=True)]
        # the first scanner on the calling thread, the others on the pool: the caller is
        # running already, while waking an idle worker costs ~0.5 ms on this VM (measured:
        # 2.3 ms per double scan in a tight loop, 3.3 ms with 1.4 ms idle between scans)
        futures = [self._pool.submit(s.scan, self.scan_model, self.scan_data, t, g)
                   for s, g in zip(self.scanners[1:], gens[1:], strict=True)]
        first = self.scanners[0].scan(self.scan_model, self.scan_data, t, gens[0])
        return [first] + [f.result() for f in futures]
