"""Tests for twin.sim.ik: Jacobian, convergence, limits, unreachable targets, servo tracking."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.sim.ik import ARM_JOINTS, IKConfig, arm_index, site_jacobian, solve_ik

SCENE_XML = Path(__file__).resolve().parents[1] / "models" / "robot" / "scene.xml"
A1_AXIS_XY = np.array([0.2, 0.0])  # arm mount in the base frame (base at the world origin)
DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE_XML))


def _data_at(model: mujoco.MjModel, key: str) -> mujoco.MjData:
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key(key).id)
    mujoco.mj_forward(model, d)
    return d


def _site_pose(model: mujoco.MjModel, qpos: np.ndarray, site: str) -> tuple[np.ndarray, np.ndarray]:
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    s = model.site(site).id
    return d.site_xpos[s].copy(), d.site_xmat[s].reshape(3, 3).copy()


def test_arm_index(model: mujoco.MjModel) -> None:
    idx = arm_index(model)
    expected = [model.joint(n).id for n in ARM_JOINTS]
    np.testing.assert_array_equal(idx.joint_ids, expected)
    np.testing.assert_array_equal(idx.qpos_adr, np.arange(3, 9))  # after the 3 base DOFs
    np.testing.assert_array_equal(idx.dof_adr, np.arange(3, 9))
    np.testing.assert_allclose(idx.lower, model.jnt_range[expected, 0], atol=0.0)
    np.testing.assert_allclose(idx.upper, model.jnt_range[expected, 1], atol=0.0)
    with pytest.raises(KeyError):
        arm_index(model, ("a1_joint", "no_such_joint"))


@pytest.mark.parametrize("posture", ["home", "print_ready", "random0", "random1", "random2"])
@pytest.mark.parametrize("site", ["nozzle_site", "flange_site"])
def test_site_jacobian_matches_finite_differences(
    model: mujoco.MjModel, posture: str, site: str
) -> None:
    """mj_jacSite columns of the arm DOFs vs central differences of site_xpos / site_xmat.

    Step h = 1e-6 rad: truncation error ~h^2 * 3 m ~ 3e-12, round-off ~1e-16 * 3 m / h ~ 3e-10,
    so atol = 1e-7 (m/rad for jacp, 1/1 for jacr) leaves a wide margin and still catches any
    wrong column, sign or frame (entries are O(0.1..3)).
    """
    idx = arm_index(model)
    if posture.startswith("random"):
        rng = np.random.default_rng(int(posture[-1]))
        d = _data_at(model, "home")
        d.qpos[:3] = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-np.pi, np.pi)]
        d.qpos[idx.qpos_adr] = rng.uniform(idx.lower, idx.upper)
    else:
        d = _data_at(model, posture)
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    jacp, jacr = site_jacobian(model, d, model.site(site).id, idx.dof_adr)

    h = 1e-6
    fd_p = np.zeros((3, 6))
    fd_r = np.zeros((3, 6))
    for k, adr in enumerate(idx.qpos_adr):
        qp, qm = d.qpos.copy(), d.qpos.copy()
        qp[adr] += h
        qm[adr] -= h
        pp, rp = _site_pose(model, qp, site)
        pm, rm = _site_pose(model, qm, site)
        fd_p[:, k] = (pp - pm) / (2 * h)
        _, r0 = _site_pose(model, d.qpos, site)
        w = (rp - rm) / (2 * h) @ r0.T  # skew(omega)
        fd_r[:, k] = [w[2, 1], w[0, 2], w[1, 0]]
    np.testing.assert_allclose(jacp, fd_p, atol=1e-7)
    np.testing.assert_allclose(jacr, fd_r, atol=1e-7)


# Targets for the nozzle, pointing down. Distances are horizontal from the A1 axis.
def _target(dist: float, bearing_deg: float, height: float) -> np.ndarray:
    b = np.deg2rad(bearing_deg)
    return np.array([A1_AXIS_XY[0] + dist * np.cos(b), dist * np.sin(b), height])


REACHABLE = {
    "2.5m_ahead_floor": _target(2.5, 0.0, 0.0),
    "2.5m_ahead_1.0m": _target(2.5, 0.0, 1.0),
    "2.5m_left_floor": _target(2.5, 90.0, 0.0),
    "2.5m_right_rear_0.3m": _target(2.5, -120.0, 0.3),
    "2.0m_diag_0.5m": _target(2.0, 35.0, 0.5),
    "1.5m_ahead_1.5m": _target(1.5, 0.0, 1.5),
    "2.8m_ahead_0.6m": _target(2.8, 0.0, 0.6),
}


@pytest.mark.parametrize("start", ["home", "print_ready"])
@pytest.mark.parametrize("name", list(REACHABLE))
def test_ik_converges_for_reachable_targets(model: mujoco.MjModel, start: str, name: str) -> None:
    target = REACHABLE[name]
    d = _data_at(model, start)
    cfg = IKConfig()
    res = solve_ik(model, d, "nozzle_site", target, DOWN, config=cfg)
    assert res.converged, res
    assert res.pos_error_m <= cfg.tol_pos_m and res.rot_error_rad <= cfg.tol_rot_rad
    assert res.iterations <= cfg.max_iters
    idx = arm_index(model)
    assert np.all(res.q >= idx.lower) and np.all(res.q <= idx.upper)
    # independent check by forward kinematics
    qpos = d.qpos.copy()
    qpos[idx.qpos_adr] = res.q
    pos, rot = _site_pose(model, qpos, "nozzle_site")
    np.testing.assert_allclose(pos, target, atol=cfg.tol_pos_m)
    assert float(rot[:, 2] @ DOWN) >= np.cos(cfg.tol_rot_rad)


def test_ik_with_moved_base(model: mujoco.MjModel) -> None:
    """Targets are world-frame; the base pose in data.qpos is held fixed and used."""
    d = _data_at(model, "print_ready")
    d.qpos[:3] = [3.0, -2.0, 0.7]
    mujoco.mj_forward(model, d)
    c, s = np.cos(0.7), np.sin(0.7)
    local = _target(2.5, 20.0, 0.2)
    target = np.array([3.0 + c * local[0] - s * local[1], -2.0 + s * local[0] + c * local[1], 0.2])
    res = solve_ik(model, d, "nozzle_site", target)
    assert res.converged, res
    qpos = d.qpos.copy()
    qpos[3:9] = res.q
    pos, _ = _site_pose(model, qpos, "nozzle_site")
    np.testing.assert_allclose(pos, target, atol=1e-4)


@pytest.mark.parametrize("start", ["home", "print_ready"])
@pytest.mark.parametrize(
    "target", [_target(5.0, 0.0, 0.5), _target(5.0, 135.0, 0.0), np.array([0.2, 0.0, 5.0])]
)
def test_ik_reports_unreachable(model: mujoco.MjModel, start: str, target: np.ndarray) -> None:
    d = _data_at(model, start)
    res = solve_ik(model, d, "nozzle_site", target)
    assert not res.converged
    assert res.pos_error_m > 1.0  # reach is ~3.1 m to the wrist point
    assert res.iterations == IKConfig().max_iters
    idx = arm_index(model)
    assert np.all(res.q >= idx.lower) and np.all(res.q <= idx.upper)
    assert np.all(np.isfinite(res.q))


def test_ik_does_not_modify_data(model: mujoco.MjModel) -> None:
    d = _data_at(model, "home")
    qpos, qvel, ctrl = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()
    xpos, site_xpos = d.xpos.copy(), d.site_xpos.copy()
    res = solve_ik(model, d, "nozzle_site", REACHABLE["2.5m_ahead_floor"])
    assert res.converged
    np.testing.assert_array_equal(d.qpos, qpos)
    np.testing.assert_array_equal(d.qvel, qvel)
    np.testing.assert_array_equal(d.ctrl, ctrl)
    np.testing.assert_array_equal(d.xpos, xpos)
    np.testing.assert_array_equal(d.site_xpos, site_xpos)


def test_ik_respects_joint_limits_when_target_needs_more(model: mujoco.MjModel) -> None:
    """Nozzle on the floor at the A1 axis needs A2 > -5 deg or < -140 deg: result is clamped."""
    d = _data_at(model, "home")
    res = solve_ik(model, d, "nozzle_site", np.array([0.2, 0.0, 0.0]))
    idx = arm_index(model)
    assert np.all(res.q >= idx.lower) and np.all(res.q <= idx.upper)
    assert not res.converged


def test_ik_full_rotation_target(model: mujoco.MjModel) -> None:
    d = _data_at(model, "print_ready")
    idx = arm_index(model)
    q_goal = d.qpos[idx.qpos_adr] + np.array([0.3, -0.1, 0.2, 0.4, -0.3, 0.5])
    qpos = d.qpos.copy()
    qpos[idx.qpos_adr] = q_goal
    pos, rot = _site_pose(model, qpos, "nozzle_site")
    res = solve_ik(
        model, d, "nozzle_site", pos, target_rot_world=rot, config=IKConfig(max_iters=100)
    )
    assert res.converged, res
    qpos[idx.qpos_adr] = res.q
    pos2, rot2 = _site_pose(model, qpos, "nozzle_site")
    np.testing.assert_allclose(pos2, pos, atol=1e-4)
    np.testing.assert_allclose(rot2, rot, atol=2e-3)


def test_servo_tracks_slow_cartesian_path(model: mujoco.MjModel) -> None:
    """0.1 m/s straight nozzle path (IK every 2 ms step -> position servos): error < 2 mm.

    Expected lag ~ (kv/kp) * v = 0.01 s * 0.1 m/s = 1 mm; measured max 1.35 mm, RMS 0.78 mm.
    """
    d = _data_at(model, "print_ready")
    nozzle = model.site("nozzle_site").id
    start = d.site_xpos[nozzle].copy() - np.array([0.0, 0.1, 0.0])
    direction = np.array([0.0, 1.0, 0.0])
    length, speed, t_acc = 0.2, 0.1, 0.25
    t_end = length / speed + t_acc

    def s_of_t(t: float) -> float:  # trapezoidal speed profile
        a = speed / t_acc
        if t < t_acc:
            return 0.5 * a * t * t
        if t < t_end - t_acc:
            return 0.5 * a * t_acc**2 + speed * (t - t_acc)
        if t < t_end:
            return length - 0.5 * a * (t_end - t) ** 2
        return length

    res = solve_ik(model, d, "nozzle_site", start, config=IKConfig(max_iters=200))
    assert res.converged
    d.qpos[3:9] = res.q
    d.ctrl[3:9] = res.q
    mujoco.mj_forward(model, d)
    cfg = IKConfig(tol_pos_m=1e-5, tol_rot_rad=1e-4)
    q = res.q
    errors = []
    for _ in range(int((t_end + 0.25) / model.opt.timestep)):
        ref = start + direction * s_of_t(d.time + model.opt.timestep)
        r = solve_ik(model, d, "nozzle_site", ref, q_init=q, config=cfg)
        q = r.q
        d.ctrl[3:9] = q
        mujoco.mj_step(model, d)
        mujoco.mj_kinematics(model, d)
        errors.append(np.linalg.norm(d.site_xpos[nozzle] - ref))
    assert all(d.warning[i].number == 0 for i in range(len(d.warning)))
    err = np.asarray(errors)
    assert err.max() < 2e-3, err.max()
    assert err.max() > 1e-5  # sanity: the servos are not ideal, so the lag must show up
    np.testing.assert_allclose(d.site_xpos[nozzle], start + direction * length, atol=5e-4)


def test_printer_ik_reaches_nozzle_down_targets_like_solve_ik(model: mujoco.MjModel) -> None:
    """The printer's warm-started ArmIK (twin.sim.arm_ik) on the robot at a moved base: cold
    start through solve_ik, then warm steps along a path; every pose within the solver's
    tolerances (1e-4 m, 1e-3 rad nozzle tilt) of a reachable target."""
    from twin.sim.arm_ik import ArmIK, keyframe_arm_q

    base_adr = np.array([model.joint(j).qposadr[0] for j in
                         ("base_x_joint", "base_y_joint", "base_yaw_joint")])
    arm_adr = arm_index(model).qpos_adr
    q_ready = keyframe_arm_q(model, arm_adr, "print_ready")
    np.testing.assert_array_equal(q_ready, model.key("print_ready").qpos[arm_adr])
    T = np.array([1.0, -0.5, 0.4])
    ik = ArmIK(model, base_adr, T, q_ready)
    c, s = np.cos(T[2]), np.sin(T[2])
    # a 0.4 m line 2.2 m in front of A1 at a nozzle height of 0.3 m (inside the reach band)
    pts = [T[:2] + np.array([[c, -s], [s, c]]) @ (A1_AXIS_XY + np.array([2.2, y]))
           for y in np.linspace(-0.2, 0.2, 9)]
    targets = [np.array([p[0], p[1], 0.3]) for p in pts]
    q, ok, err = ik.first(targets[0], q_ready)
    assert ok and err <= 1e-4
    for tgt in targets[1:]:
        q, ok, err = ik.solve(tgt, q)
        assert ok, (tgt, err)
        qpos = ik.data.qpos.copy()
        qpos[arm_adr] = q
        p, R = _site_pose(model, qpos, "nozzle_site")
        assert np.linalg.norm(p - tgt) <= 1e-4
        assert np.degrees(np.arccos(np.clip(R[:, 2] @ DOWN, -1, 1))) <= np.degrees(1e-3) + 1e-9
    # the same target from the same start: the general solver lands within both tolerances
    d = mujoco.MjData(model)
    d.qpos[:] = ik.data.qpos
    ref = solve_ik(model, d, "nozzle_site", targets[-1], DOWN, q)
    assert ref.converged
    qpos = ik.data.qpos.copy()
    qpos[arm_adr] = ref.q
    np.testing.assert_allclose(_site_pose(model, qpos, "nozzle_site")[0], targets[-1], atol=1e-4)
