"""The one object that owns MjModel/MjData for a world: robot, walls, scanners.

Everything else (mission, CLI, sweeps) talks to MuJoCo through a :class:`Simulation`: the
stepped model (no render-only geoms) and its data here, the lighter scan twin in
:class:`twin.sim.scan_rig.ScanRig`, the view model (every wall chunk and the decor, for
cameras) built on its first use (``view_model``, ``view()``: it is most of the compile time, its
meshes, and a sweep or a test that never renders never pays for it), the printed walls in
:class:`twin.sim.walls.WallState`.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.bias import BiasModel
from twin.core.geometry import compose, inverse
from twin.core.scan import Scan, ScannerExtrinsics
from twin.sim.builder import DEFAULT_CHUNK_M, build_model
from twin.sim.ik import ARM_JOINTS
from twin.sim.imperfect_scan import ScanContext
from twin.sim.scan_rig import ScanRig
from twin.sim.site import floor_tilt
from twin.sim.walls import WallState
from twin.world.schema import World

BASE_JOINTS = ("base_x_joint", "base_y_joint", "base_yaw_joint")


_GEOM_STATE = ("geom_pos", "geom_quat", "geom_size", "geom_rgba", "geom_matid",
               "geom_contype", "geom_conaffinity")


def copy_named_state(src: mujoco.MjModel, dst: mujoco.MjModel) -> None:
    """Copy what the site's changes edit (poses, sizes, colours, collision bits) of every
    NAMED geom and body of ``src`` to the one of that name in ``dst``, and the equality data
    and joint ranges (same robot): unnamed geoms are the robot's, which nothing edits."""
    for kind, obj, fields in ((mujoco.mjtObj.mjOBJ_GEOM, src.ngeom, _GEOM_STATE),
                              (mujoco.mjtObj.mjOBJ_BODY, src.nbody, ("body_pos", "body_quat"))):
        names = [(i, mujoco.mj_id2name(src, kind, i)) for i in range(obj)]
        pairs = [(i, mujoco.mj_name2id(dst, kind, nm)) for i, nm in names if nm]
        s_ids = np.array([i for i, j in pairs if j >= 0], dtype=np.intp)
        d_ids = np.array([j for _, j in pairs if j >= 0], dtype=np.intp)
        if s_ids.size:
            for f in fields:
                getattr(dst, f)[d_ids] = getattr(src, f)[s_ids]
    dst.eq_data[:] = src.eq_data
    dst.jnt_range[:] = src.jnt_range


class Simulation:
    """A world compiled into MuJoCo, with its printed walls and its two scanners."""

    def __init__(self, world: World, chunk_m: float = DEFAULT_CHUNK_M,
                 threads: bool = True) -> None:
        self.world = world
        self.chunk_m = chunk_m
        # three twins (module docstring); the view model is most of the compile time (meshes)
        self.model = build_model(world, chunk_m, for_physics=True)
        self.data = mujoco.MjData(self.model)
        self._view: tuple[mujoco.MjModel, mujoco.MjData] | None = None
        self.rig = ScanRig(world, chunk_m, threads)
        self.scan_model, self.scan_datas = self.rig.model, self.rig.datas
        self.scan_data, self.scanners, self.imperfect = (self.rig.datas[0], self.rig.scanners,
                                                         self.rig.imperfect)
        if self.scan_model.nq != self.model.nq:
            raise RuntimeError("scan model and simulation model disagree on the robot's joints")
        self.walls = WallState(world, chunk_m, self.bound_models())
        m = self.model

        def adr(kind: str, names: Sequence[str]) -> NDArray[np.int_]:
            return np.array([getattr(m.joint(j), kind)[0] for j in names])

        self.base_qpos, self.base_dof = adr("qposadr", BASE_JOINTS), adr("dofadr", BASE_JOINTS)
        self.arm_qpos, self.arm_dof = adr("qposadr", ARM_JOINTS), adr("dofadr", ARM_JOINTS)
        self.base_actuators = np.array([m.actuator(j).id for j in BASE_JOINTS])
        self.arm_actuators = np.array([m.actuator(j).id for j in ARM_JOINTS])
        # faults (twin.sim.faults): the arm drives' speed fraction, the nominal joint ranges
        self.arm_speed_scale = 1.0
        self.nominal_jnt_range = m.jnt_range.copy()
        #: datasheet max joint speeds of the arm (joint user[0], models/robot/README.md)
        self.arm_speed_rad_s = np.array([float(m.jnt_user[m.joint(j).id, 0])
                                         for j in ARM_JOINTS])
        self.reset()

    @property
    def cast_threads(self) -> int:
        return self.rig.cast_threads

    def close(self) -> None:
        self.rig.close()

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

    def base_velocity_world(self) -> NDArray[np.float64]:
        """True world-frame (vx, vy, wz) (the imperfect scanners' motion distortion)."""
        return np.asarray(self.data.qvel[self.base_dof], dtype=float).copy()

    def set_arm_qpos(self, q: Sequence[float]) -> None:
        """Place the arm joints (and their position targets) directly (layout planning)."""
        self.data.qpos[self.arm_qpos] = np.asarray(q, dtype=float)
        self.data.qvel[self.arm_dof] = 0.0
        self.data.ctrl[self.arm_actuators] = np.asarray(q, dtype=float)
        mujoco.mj_forward(self.model, self.data)

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)

    # -- sensing -----------------------------------------------------------------------
    def extrinsics(self) -> list[ScannerExtrinsics]:
        """``T_base_scanner`` of each scanner, read from the model's current kinematics."""
        T_base_world = inverse(self.base_pose())
        self.sync_scan_model()
        out = []
        for s in self.scanners:
            x, y, yaw = compose(T_base_world, s.pose_world(self.scan_data))
            out.append(ScannerExtrinsics(s.name, (float(x), float(y), float(yaw))))
        return out

    def considered_bias(self, bias: BiasModel) -> BiasModel:
        """The scanner biases a localizer on this robot must consider (a calibrated driver,
        :class:`twin.sim.calibrated.CalibratedSimulation`, narrows them)."""
        return bias

    def bound_models(self) -> list[tuple[mujoco.MjModel, mujoco.MjData]]:
        """Every compiled twin with its data (a change of the site goes to all of them; the
        view model only once built: it copies the state then, ``_build_view``)."""
        view = [self._view] if self._view is not None else []
        return [(self.model, self.data), *view, (self.scan_model, self.scan_data)]

    @property
    def view_model(self) -> mujoco.MjModel:
        return self._build_view()[0]

    @property
    def view_data(self) -> mujoco.MjData:
        return self._build_view()[1]

    def _build_view(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        if self._view is None:
            m = build_model(self.world, self.chunk_m)
            copy_named_state(self.model, m)  # faults: reflectors moved, hidden or added
            d = mujoco.MjData(m)
            self.walls.bind(m, d)
            self._view = (m, d)
        return self._view

    def view(self) -> mujoco.MjData:
        """The view model's data at the current state, for cameras (renders, as-built scans):
        the joint state copied over and its kinematics, cameras and lights refreshed."""
        d = self.view_data
        d.qpos[:] = self.data.qpos
        d.time = self.data.time
        mujoco.mj_kinematics(self.view_model, d)
        mujoco.mj_camlight(self.view_model, d)
        return d

    def sync_scan_model(self) -> None:
        """Copy the robot's joint state into the scan model and refresh its kinematics."""
        self.rig.sync(self.data.qpos, self.data.time)

    def scan_context(self) -> ScanContext | None:
        """Base twist and floor tilt for the imperfect scanners (None when ideal)."""
        if not self.imperfect:
            return None
        x, y, _ = self.base_pose()
        vx, vy, wz = (float(v) for v in self.base_velocity_world())
        return ScanContext((vx, vy, wz), floor_tilt(self.world.imperfections.floor, x, y))

    def scan(self, rng: np.random.Generator) -> list[Scan]:
        """One scan of every scanner at the current state (kinematics refreshed first)."""
        self.sync_scan_model()
        return self.rig.scan(self.time_s, rng, self.scan_context())
