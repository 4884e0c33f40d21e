"""Damped-least-squares inverse kinematics for the construction robot's arm (mink style).

One task, solved by Levenberg-Marquardt / damped least squares on a private ``MjData``:

* position: ``p_site -> target_pos_world`` (3 rows of the site Jacobian ``jacp``);
* orientation, either
  - an *axis* constraint: the site's z axis points along ``target_z_axis_world``
    (default straight down). Only the 2 tilt directions are constrained: the rotational
    Jacobian is projected onto the plane orthogonal to the current z axis, so the roll about the
    nozzle axis stays free and is used by the nullspace; or
  - a full target rotation ``target_rot_world`` (3 rows of ``jacr``).

Each iteration::

    e   = [p_target - p ; w * rot_err]                 (world frame)
    J   = [jacp ; w * jacr_constrained]                (arm DOF columns only)
    dq  = J^T (J J^T + damping I)^-1 e                 (damped least squares)
        + (I - pinv(J) J) nullspace_gain (q_rest - q)  (pull towards a rest posture)
    q   = clip(q + clip_step(dq), joint range)

Only ``a1_joint``..``a6_joint`` move; the base DOFs (and anything else in ``qpos``) stay at their
values in ``data``. ``data`` itself is never modified. Units: metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import mujoco
import numpy as np

ARM_JOINTS: tuple[str, ...] = tuple(f"a{i}_joint" for i in range(1, 7))
"""KUKA axis names A1..A6 as MJCF joint names, base to flange."""

DOWN: np.ndarray = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class ArmIndex:
    """Addresses of the arm joints inside ``qpos``/``qvel`` and their limits."""

    joint_ids: np.ndarray  # (n,) int joint ids
    qpos_adr: np.ndarray  # (n,) int addresses into qpos
    dof_adr: np.ndarray  # (n,) int addresses into qvel / Jacobian columns
    lower: np.ndarray  # (n,) joint lower limits [rad] (-inf if unlimited)
    upper: np.ndarray  # (n,) joint upper limits [rad] (+inf if unlimited)


def arm_index(model: mujoco.MjModel, joint_names: tuple[str, ...] = ARM_JOINTS) -> ArmIndex:
    """Look the arm joints up by name; only 1-DOF (hinge/slide) joints are supported."""
    ids, qadr, dadr, lo, hi = [], [], [], [], []
    for name in joint_names:
        j = model.joint(name)  # raises KeyError for a missing name
        jtype = int(model.jnt_type[j.id])
        if jtype not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            raise ValueError(f"joint {name!r} is not a hinge or slide joint")
        ids.append(j.id)
        qadr.append(int(model.jnt_qposadr[j.id]))
        dadr.append(int(model.jnt_dofadr[j.id]))
        if model.jnt_limited[j.id]:
            lo.append(float(model.jnt_range[j.id, 0]))
            hi.append(float(model.jnt_range[j.id, 1]))
        else:
            lo.append(-np.inf)
            hi.append(np.inf)
    return ArmIndex(
        joint_ids=np.array(ids, dtype=int),
        qpos_adr=np.array(qadr, dtype=int),
        dof_adr=np.array(dadr, dtype=int),
        lower=np.array(lo),
        upper=np.array(hi),
    )


@dataclass(frozen=True)
class IKConfig:
    """Solver settings. Errors are in metres (position) and radians (orientation)."""

    damping: float = 1e-3  # lambda added to J J^T (units m^2 ~ rad^2)
    max_iters: int = 50
    tol_pos_m: float = 1e-4
    tol_rot_rad: float = 1e-3
    rot_weight: float = 1.0  # metres per radian: weight of orientation rows vs position rows
    max_step_rad: float = 0.25  # largest joint change per iteration (trust region)
    nullspace_gain: float = 0.05  # fraction of (q_rest - q) applied per iteration, in nullspace
    joint_margin_rad: float = 1e-4  # keep this far inside the joint limits
    q_rest: tuple[float, ...] | None = None  # rest posture (len 6); None = middle of the range
    joint_names: tuple[str, ...] = field(default=ARM_JOINTS)


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray  # (6,) arm joint angles [rad], in ARM_JOINTS order
    converged: bool
    pos_error_m: float
    rot_error_rad: float
    iterations: int


def _rest_posture(config: IKConfig, idx: ArmIndex) -> np.ndarray:
    if config.q_rest is not None:
        q_rest = np.asarray(config.q_rest, dtype=float)
        if q_rest.shape != idx.lower.shape:
            raise ValueError(f"q_rest must have {idx.lower.size} entries")
        return q_rest
    mid = 0.5 * (idx.lower + idx.upper)
    return np.where(np.isfinite(mid), mid, 0.0)


def _errors(
    d: mujoco.MjData,
    site_id: int,
    target_pos: np.ndarray,
    target_z: np.ndarray | None,
    target_rot: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Position error (3,), rotation error vector in world (3,), rotation error angle [rad]."""
    e_pos = target_pos - d.site_xpos[site_id]
    rot = d.site_xmat[site_id].reshape(3, 3)
    if target_rot is not None:
        q_cur = np.empty(4)
        q_tgt = np.empty(4)
        mujoco.mju_mat2Quat(q_cur, rot.ravel())
        mujoco.mju_mat2Quat(q_tgt, target_rot.ravel())
        e_local = np.empty(3)
        mujoco.mju_subQuat(e_local, q_tgt, q_cur)  # q_cur * quat(e_local) = q_tgt, site frame
        e_rot = rot @ e_local
        return e_pos, e_rot, float(np.linalg.norm(e_rot))
    assert target_z is not None
    z = rot[:, 2]
    cross = np.cross(z, target_z)
    angle = float(np.arctan2(np.linalg.norm(cross), float(z @ target_z)))
    s = np.linalg.norm(cross)
    if s < 1e-12:
        # Aligned (angle 0) or anti-parallel (angle pi): pick any perpendicular axis for pi.
        if angle < 1.0:
            return e_pos, np.zeros(3), angle
        perp = np.cross(z, np.array([1.0, 0.0, 0.0]))
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(z, np.array([0.0, 1.0, 0.0]))
        return e_pos, angle * perp / np.linalg.norm(perp), angle
    return e_pos, angle * cross / s, angle


def site_jacobian(
    model: mujoco.MjModel, data: mujoco.MjData, site_id: int, dof_adr: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(jacp, jacr), each (3, len(dof_adr)), from ``mj_jacSite``.

    Requires up-to-date ``mj_kinematics`` and ``mj_comPos`` on ``data``.
    """
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
    return jacp[:, dof_adr], jacr[:, dof_adr]


@lru_cache(maxsize=8)
def _damped_eye(n: int, damping: float) -> np.ndarray:
    """``damping * I`` (n x n), read-only: built once, not per IK iteration."""
    out = damping * np.eye(n)
    out.setflags(write=False)
    return out


def dls_step(jac: np.ndarray, err: np.ndarray, damping: float, max_step_rad: float,
             extra: np.ndarray | None = None) -> np.ndarray:
    """One damped-least-squares step ``dq = J^T (J J^T + damping I)^-1 e`` (+ ``extra``, e.g. a
    nullspace term), its largest joint change clipped to ``max_step_rad`` (trust region).

    The one IK step of the package: :func:`solve_ik` and the printer's warm-started
    ``ArmIK.solve`` both take it.
    """
    dq = jac.T @ np.linalg.solve(jac @ jac.T + _damped_eye(jac.shape[0], damping), err)
    if extra is not None:
        dq += extra
    step = float(np.abs(dq).max())
    if step > max_step_rad:
        dq *= max_step_rad / step
    return np.asarray(dq)


def solve_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site: str,
    target_pos_world: np.ndarray,
    target_z_axis_world: np.ndarray | None = DOWN,
    q_init: np.ndarray | None = None,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen dataclass: immutable default)
    target_rot_world: np.ndarray | None = None,
) -> IKResult:
    """Arm joint angles putting ``site`` at ``target_pos_world`` with the requested orientation.

    Args:
        model, data: the robot; ``data.qpos`` supplies the base pose (held fixed) and, when
            ``q_init`` is None, the initial arm posture. ``data`` is not modified.
        site: site name, usually ``"nozzle_site"``.
        target_pos_world: (3,) target position in the world frame [m].
        target_z_axis_world: (3,) direction the site's z axis must point to (normalised here);
            ``None`` means position only. Ignored when ``target_rot_world`` is given.
        q_init: (6,) initial arm angles [rad]; default: the arm angles in ``data.qpos``.
        config: solver settings.
        target_rot_world: optional (3, 3) full target rotation of the site frame in world.

    Returns:
        IKResult with ``q`` clipped to the joint limits. ``converged`` is True only when both
        tolerances are met; for an unreachable target it is False and ``q`` is the best
        (least-squares) pose found.
    """
    idx = arm_index(model, config.joint_names)
    site_id = model.site(site).id
    target_pos = np.asarray(target_pos_world, dtype=float).reshape(3)
    target_rot = None
    target_z = None
    if target_rot_world is not None:
        target_rot = np.asarray(target_rot_world, dtype=float).reshape(3, 3)
    elif target_z_axis_world is not None:
        target_z = np.asarray(target_z_axis_world, dtype=float).reshape(3)
        target_z = target_z / np.linalg.norm(target_z)

    lo = idx.lower + config.joint_margin_rad
    hi = idx.upper - config.joint_margin_rad
    q_rest = np.clip(_rest_posture(config, idx), lo, hi)

    # Private scratch data: `data` is left untouched (qpos and all derived quantities).
    d = mujoco.MjData(model)
    d.qpos[:] = data.qpos
    d.mocap_pos[:] = data.mocap_pos
    d.mocap_quat[:] = data.mocap_quat
    q = np.array(d.qpos[idx.qpos_adr] if q_init is None else q_init, dtype=float).reshape(-1)
    if q.shape != lo.shape:
        raise ValueError(f"q_init must have {lo.size} entries")
    q = np.clip(q, lo, hi)

    n = q.size
    w = config.rot_weight
    pos_err = rot_err = np.inf
    it = 0
    converged = False
    while True:
        d.qpos[idx.qpos_adr] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        e_pos, e_rot, rot_err_angle = _errors(d, site_id, target_pos, target_z, target_rot)
        pos_err = float(np.linalg.norm(e_pos))
        rot_err = rot_err_angle if (target_z is not None or target_rot is not None) else 0.0
        if pos_err <= config.tol_pos_m and rot_err <= config.tol_rot_rad:
            converged = True
            break
        if it >= config.max_iters:
            break
        it += 1

        jacp, jacr = site_jacobian(model, d, site_id, idx.dof_adr)
        if target_rot is not None:
            jac = np.vstack([jacp, w * jacr])
            err = np.concatenate([e_pos, w * e_rot])
        elif target_z is not None:
            z = d.site_xmat[site_id].reshape(3, 3)[:, 2]
            proj = np.eye(3) - np.outer(z, z)  # roll about the site z axis is left free
            jac = np.vstack([jacp, w * (proj @ jacr)])
            err = np.concatenate([e_pos, w * e_rot])
        else:
            jac = jacp
            err = e_pos

        # Exact nullspace projector (undamped pseudo-inverse) so the posture pull does not leak
        # into the task; the axis task is rank 5 by construction, pinv handles that.
        null = np.eye(n) - np.linalg.pinv(jac, rcond=1e-6) @ jac
        dq = dls_step(jac, err, config.damping, config.max_step_rad,
                      null @ (config.nullspace_gain * (q_rest - q)))
        q = np.clip(q + dq, lo, hi)

    return IKResult(
        q=q.copy(),
        converged=converged,
        pos_error_m=pos_err,
        rot_error_rad=rot_err,
        iterations=it,
    )
