"""The printer's warm-started arm IK: nozzle down (or tilted) at a fixed base pose, on one MjData.

The nozzle's z axis is held along ``axis`` (default straight down; beside a standing wall the
tilted axis of :func:`twin.world.tool_tilt.tool_axis`, the same lean the importer's link model
checks), the roll about it free.

The same damped-least-squares step as :func:`twin.sim.ik.solve_ik` (``dls_step``), iterated on
one private ``MjData`` (``solve_ik`` allocates one per call, 1 ms on the full model, which
dominates a warm-started solve); the cold start goes through ``solve_ik`` itself with its
nullspace posture term. :mod:`twin.mission.printing` plans the joint trajectories with it.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.sim.ik import DOWN, IKConfig, arm_index, dls_step, solve_ik

FloatArray = NDArray[np.float64]


A4 = 3  # the wrist roll's index in the arm joints (A1..A6); A5 follows it
#: Further warm-started rounds (of ``max_iters`` each) for a path point that misses, with the
#: damping scaled down: next to the wrist singularity A4's column of the rotation Jacobian is
#: ~sin(A5), its squared singular value far below the damping, so a damped step turns A4
#: little and the chain stalls 0.1-2 mm off (the trust region ``max_step_rad`` still bounds
#: the undamped step). Paper-world paths never need one.
SINGULAR_ROUNDS = 4
SINGULAR_DAMPING_FACTOR = 1e-3
_EYE3 = np.eye(3)
_EYE3.setflags(write=False)


class ArmIK:
    """Warm-started DLS IK for ``nozzle_site`` (nozzle down) at a fixed base pose."""

    def __init__(self, model: mujoco.MjModel, base_qpos_adr: NDArray[np.intp],
                 T_world_base: FloatArray, q_ref: FloatArray,
                 config: IKConfig = IKConfig(),  # noqa: B008 (frozen dataclass)
                 site: str = "nozzle_site") -> None:
        self.model = model
        self.config = config
        self.idx = arm_index(model, config.joint_names)
        self.site_id = model.site(site).id
        self.data = mujoco.MjData(model)
        self.data.qpos[self.idx.qpos_adr] = q_ref
        self.data.qpos[base_qpos_adr] = T_world_base
        mujoco.mj_kinematics(model, self.data)
        self.lo = self.idx.lower + config.joint_margin_rad
        self.hi = self.idx.upper - config.joint_margin_rad
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        # live views of the private data (the bindings build a new array per attribute read)
        self._qpos = self.data.qpos
        self._tip = self.data.site_xpos[self.site_id]
        self._z = self.data.site_xmat[self.site_id].reshape(3, 3)[:, 2]  # the site's z axis
        self._J = np.empty((6, len(self.idx.dof_adr)))  # [jacp; w * projected jacr]

    def first(self, target: FloatArray, q_init: FloatArray, axis: FloatArray = DOWN
              ) -> tuple[FloatArray, bool, float]:
        """Cold start through ``solve_ik`` (with its nullspace posture term)."""
        r = solve_ik(self.model, self.data, "nozzle_site", target, axis, q_init, self.config)
        return r.q, r.converged, r.pos_error_m

    def solve(self, target: FloatArray, q0: FloatArray, axis: FloatArray = DOWN,
              damping: float | None = None) -> tuple[FloatArray, bool, float]:
        """Warm start from ``q0``: (joints, converged, position error [m]); the nozzle's z
        axis along ``axis`` (a unit vector) within ``tol_rot_rad``; ``damping`` replaces the
        config's."""
        lam = self.config.damping if damping is None else damping
        cfg, d, m, z, J = self.config, self.data, self.model, self._z, self._J
        q = np.clip(np.asarray(q0, float), self.lo, self.hi)
        err = math.inf
        dx, dy, dz = np.asarray(axis, float).tolist()
        for _ in range(cfg.max_iters):
            self._qpos[self.idx.qpos_adr] = q
            mujoco.mj_kinematics(m, d)
            e_pos = target - self._tip
            zx, zy, zz = z.tolist()
            cross = np.array([zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx])  # z x axis
            s = math.sqrt(float(cross @ cross))
            ang = math.atan2(s, zx * dx + zy * dy + zz * dz)
            e_rot = cross * (ang / s) if s > 1e-12 else np.zeros(3)
            err = math.sqrt(float(e_pos @ e_pos))
            if err <= cfg.tol_pos_m and ang <= cfg.tol_rot_rad:
                return q, True, err
            mujoco.mj_comPos(m, d)  # cdof for the Jacobian
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site_id)
            J[:3] = self._jacp[:, self.idx.dof_adr]
            jr = (_EYE3 - np.outer(z, z)) @ self._jacr[:, self.idx.dof_adr]
            np.multiply(cfg.rot_weight, jr, out=J[3:])
            e = np.concatenate([e_pos, cfg.rot_weight * e_rot])
            q = np.clip(q + dls_step(J, e, lam, cfg.max_step_rad), self.lo, self.hi)
        return q, False, err

    def wrist_branches(self, q: FloatArray) -> list[FloatArray]:
        """Postures that hold the axisymmetric nozzle exactly where ``q`` holds it, inside the
        limits: A4 turned by +-2 pi (the same pose, A4 unwound) and the wrist flip (A4 +- pi,
        A5 -> -A5: the nozzle lies on A6's axis, which the flip leaves in place; only the
        nozzle's roll about its own axis, which is free, turns by pi)."""
        out = []
        for d4, s5 in ((2 * math.pi, 1.0), (-2 * math.pi, 1.0), (math.pi, -1.0),
                       (-math.pi, -1.0)):
            b = np.array(q, float)
            b[A4] += d4
            b[A4 + 1] *= s5
            if np.all(b >= self.lo) and np.all(b <= self.hi):
                out.append(b)
        return out

    def solve_path(self, targets: FloatArray, axes: FloatArray,
                   first: tuple[FloatArray, bool, float]
                   ) -> tuple[list[FloatArray], list[bool], list[float]]:
        """The warm-started chain along one polyline whose first point ``targets[0]`` is
        solved already (``first``: joints, converged, error): (joints, converged, position
        error [m]) per point.

        Near the wrist singularity (A5 near 0; the tilted tool's axis close to the forearm's)
        the chain turns A4 around the forearm as the axis circles it, on one branch into A4's
        stop; so when a point misses, the chain is run again from each of the first point's
        :meth:`wrist_branches` and the best kept (fewest misses, then the smallest largest
        miss; ties keep the first). The branch is chosen at the polyline's start, reached by a
        travel move, never mid-path, where a flip would swing the nozzle off its path by up to
        tool length x 2 sin(A5 / 2). A point where the axis passes (almost) through the
        forearm's gets :data:`SINGULAR_ROUNDS` more rounds: A5 changes sign there while A4
        swings, which moves the nozzle by at most tool length x |A5|."""
        def chain(q0: FloatArray | None) -> tuple[list[FloatArray], list[bool], list[float]]:
            q, ok, err = first if q0 is None else self.solve(targets[0], q0, axes[0])
            qs, oks, errs = [q], [ok], [err]
            for t, a in zip(targets[1:], axes[1:], strict=True):
                q, ok, err = self.solve(t, q, a)
                for _ in range(SINGULAR_ROUNDS):  # passing the singularity: A5 changes
                    if ok:  # sign while A4 swings, in damped steps: more rounds from here
                        break
                    q, ok, err = self.solve(t, q, a, SINGULAR_DAMPING_FACTOR * lam)
                qs.append(q)
                oks.append(ok)
                errs.append(err)
            return qs, oks, errs

        lam = self.config.damping
        best = chain(None)
        if all(best[1]):
            return best
        for b in self.wrist_branches(best[0][0]):
            alt = chain(b)
            if (best[1].count(False), max(best[2])) > (alt[1].count(False), max(alt[2])):
                best = alt
            if all(best[1]):
                break
        return best


def keyframe_arm_q(model: mujoco.MjModel, arm_qpos_adr: NDArray[np.intp], keyframe: str
                   ) -> FloatArray:
    """The arm joints (at ``arm_qpos_adr`` in qpos) of a keyframe posture of the model."""
    return np.asarray(model.keyframe(keyframe).qpos, float)[arm_qpos_adr]
