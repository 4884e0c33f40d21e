"""Smoke tests for models/robot/robot.xml and scene.xml: compile, step, names, geometry."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

MODEL_DIR = Path(__file__).resolve().parents[1] / "models" / "robot"
ROBOT_XML = MODEL_DIR / "robot.xml"
SCENE_XML = MODEL_DIR / "scene.xml"

BASE_JOINTS = ("base_x_joint", "base_y_joint", "base_yaw_joint")
ARM_JOINTS = tuple(f"a{i}_joint" for i in range(1, 7))
SITES = (
    "imu_site",
    "flange_site",
    "nozzle_site",
    "scanner_front_left_site",
    "scanner_rear_right_site",
)
SENSORS = {
    "imu_gyro": mujoco.mjtSensor.mjSENS_GYRO,
    "imu_accel": mujoco.mjtSensor.mjSENS_ACCELEROMETER,
    "base_pos": mujoco.mjtSensor.mjSENS_FRAMEPOS,
    "base_quat": mujoco.mjtSensor.mjSENS_FRAMEQUAT,
}
KEYFRAMES = ("home", "print_ready")
SCANNERS = {
    # body name: (position in the base frame [m], site yaw [rad])
    "scanner_front_left": (np.array([1.2, 0.7, 0.4]), np.deg2rad(45.0)),
    "scanner_rear_right": (np.array([-1.2, -0.7, 0.4]), np.deg2rad(-135.0)),
}


@pytest.fixture(scope="module", params=[ROBOT_XML, SCENE_XML], ids=["robot", "scene"])
def model(request: pytest.FixtureRequest) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(request.param))


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE_XML))


def _warnings(d: mujoco.MjData) -> dict[str, int]:
    return {
        mujoco.mjtWarning(i).name: int(d.warning[i].number)
        for i in range(len(d.warning))
        if d.warning[i].number != 0
    }


def _robot_geoms(m: mujoco.MjModel) -> list[int]:
    return [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]


# ----------------------------------------------------------------------------- names


def test_model_name_and_options(model: mujoco.MjModel) -> None:
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.timestep == pytest.approx(0.002)
    # models/robot/robot.xml declares <mujoco model="construction_robot">
    robot = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    assert robot.names[: robot.names.index(b"\0")] == b"construction_robot"


def test_joint_order_and_types(model: mujoco.MjModel) -> None:
    names = [model.joint(j).name for j in range(model.njnt)]
    assert names == [*BASE_JOINTS, *ARM_JOINTS]
    base = model.body("base_link").id
    expected = [
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_HINGE,
    ]
    for name, jtype in zip(BASE_JOINTS, expected, strict=True):
        assert model.jnt_bodyid[model.joint(name).id] == base
        assert model.jnt_type[model.joint(name).id] == jtype
    np.testing.assert_array_equal(model.jnt_axis[:3], np.eye(3))
    for i, name in enumerate(ARM_JOINTS, start=1):
        j = model.joint(name).id
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.body(model.jnt_bodyid[j]).name == f"a{i}_link"
        assert model.jnt_limited[j]


def test_actuators_named_after_joints(model: mujoco.MjModel) -> None:
    names = [model.actuator(a).name for a in range(model.nu)]
    assert names == [*BASE_JOINTS, *ARM_JOINTS]
    for a, name in enumerate(names):
        assert model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.actuator_trnid[a, 0] == model.joint(name).id
        assert model.actuator_forcelimited[a]
    # base: velocity servos (bias = -kv * qvel); arm: position servos with ctrlrange = joint range
    for name in BASE_JOINTS:
        a = model.actuator(name).id
        assert model.actuator_biasprm[a, 1] == 0.0 and model.actuator_biasprm[a, 2] < 0.0
    for name in ARM_JOINTS:
        a = model.actuator(name).id
        assert model.actuator_biasprm[a, 1] < 0.0  # -kp
        np.testing.assert_allclose(
            model.actuator_ctrlrange[a], model.jnt_range[model.joint(name).id], atol=1e-12
        )


def test_sites_sensors_keyframes(model: mujoco.MjModel) -> None:
    for s in SITES:
        model.site(s)  # KeyError if missing
    for name, stype in SENSORS.items():
        assert model.sensor_type[model.sensor(name).id] == stype
    assert model.sensor_objid[model.sensor("imu_gyro").id] == model.site("imu_site").id
    assert model.sensor_objid[model.sensor("imu_accel").id] == model.site("imu_site").id
    assert [model.key(k).name for k in range(model.nkey)] == list(KEYFRAMES)


def test_keyframes_within_joint_limits(model: mujoco.MjModel) -> None:
    for k in range(model.nkey):
        for name in ARM_JOINTS:
            j = model.joint(name).id
            q = model.key_qpos[k, model.jnt_qposadr[j]]
            lo, hi = model.jnt_range[j]
            assert lo <= q <= hi, (model.key(k).name, name, q)
        # position servos start at the keyframe posture
        np.testing.assert_allclose(model.key_ctrl[k, 3:], model.key_qpos[k, 3:], atol=1e-12)
        np.testing.assert_allclose(model.key_ctrl[k, :3], 0.0, atol=0.0)


def test_keyframe_postures(scene: mujoco.MjModel) -> None:
    d = mujoco.MjData(scene)
    nozzle = scene.site("nozzle_site").id
    # print_ready: nozzle pointing down, ~1.5 m ahead of the front edge (x = 1.2), ~0.5 m high
    mujoco.mj_resetDataKeyframe(scene, d, scene.key("print_ready").id)
    mujoco.mj_forward(scene, d)
    np.testing.assert_allclose(d.site_xpos[nozzle], [2.7, 0.0, 0.5], atol=5e-3)
    np.testing.assert_allclose(d.site_xmat[nozzle].reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-3)
    # home: compact, every arm body origin above the deck and inside the footprint
    mujoco.mj_resetDataKeyframe(scene, d, scene.key("home").id)
    mujoco.mj_forward(scene, d)
    for i in range(1, 7):
        p = d.xpos[scene.body(f"a{i}_link").id]
        assert p[2] >= 0.6 and abs(p[0]) <= 1.2 and abs(p[1]) <= 0.7, (i, p)
    p = d.site_xpos[nozzle]
    assert p[2] >= 0.6 and abs(p[0]) <= 1.2 and abs(p[1]) <= 0.7, p


def test_joint_speed_user_data(model: mujoco.MjModel) -> None:
    # KR 90 R3100 datasheet speeds [deg/s] stored as rad/s in joint user[0]
    speeds = np.deg2rad([105, 101, 107, 136, 129, 206])
    got = [model.jnt_user[model.joint(n).id, 0] for n in ARM_JOINTS]
    np.testing.assert_allclose(got, speeds, atol=1e-4)


# ----------------------------------------------------------------------------- geometry


def _world_aabb(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> tuple[np.ndarray, np.ndarray]:
    """World-frame axis-aligned box of geom g from its local geom_aabb (center, half sizes)."""
    c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
    corners = c + h * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    world = d.geom_xpos[g] + corners @ d.geom_xmat[g].reshape(3, 3).T
    return world.min(axis=0), world.max(axis=0)


def test_chassis_footprint_2_4_by_1_4(scene: mujoco.MjModel) -> None:
    d = mujoco.MjData(scene)  # qpos0: base frame == world frame
    mujoco.mj_kinematics(scene, d)
    base = scene.body("base_link").id
    geoms = [g for g in range(scene.ngeom) if scene.geom_bodyid[g] == base]
    lo = np.min([_world_aabb(scene, d, g)[0] for g in geoms], axis=0)
    hi = np.max([_world_aabb(scene, d, g)[1] for g in geoms], axis=0)
    np.testing.assert_allclose(hi[:2] - lo[:2], [2.4, 1.4], atol=1e-9)
    np.testing.assert_allclose(0.5 * (hi[:2] + lo[:2]), [0.0, 0.0], atol=1e-9)
    deck = scene.geom("chassis_deck").id
    assert scene.geom_type[deck] == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(scene.geom_size[deck, :2], [1.2, 0.7], atol=1e-12)
    np.testing.assert_allclose(d.geom_xpos[deck][2] + scene.geom_size[deck, 2], 0.6, atol=1e-9)
    # a chassis collision geom spans the 0.40 m scan plane (self-occlusion)
    spans = [
        _world_aabb(scene, d, g)
        for g in geoms
        if scene.geom(g).name.startswith("chassis_body") and scene.geom_contype[g] != 0
    ]
    assert spans and all(lo_[2] < 0.4 < hi_[2] for lo_, hi_ in spans)


def test_scanner_sites_on_diagonal_corners(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    for body, (pos, yaw) in SCANNERS.items():
        b = model.body(body).id
        s = model.site(f"{body}_site").id
        assert model.body_parentid[b] == model.body("base_link").id
        np.testing.assert_allclose(model.body_pos[b], pos, atol=1e-12)  # position in body pos
        np.testing.assert_allclose(model.site_pos[s], 0.0, atol=0.0)
        assert model.site_bodyid[s] == b
        np.testing.assert_allclose(d.site_xpos[s], pos, atol=1e-12)
        rot = d.site_xmat[s].reshape(3, 3)
        np.testing.assert_allclose(rot[:, 0], [np.cos(yaw), np.sin(yaw), 0.0], atol=1e-7)
        np.testing.assert_allclose(rot[:, 2], [0.0, 0.0, 1.0], atol=1e-7)
        # the housing is the only geom of the scanner body, and it is R2000-sized
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == b]
        assert [model.geom(g).name for g in geoms] == [f"{body}_housing"]
        assert model.geom_type[geoms[0]] == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(model.geom_size[geoms[0], :2], [0.08, 0.05], atol=1e-12)


def test_scanner_self_occlusion(scene: mujoco.MjModel) -> None:
    """Beams into the robot's own quadrant hit the chassis; outward beams do not hit the robot."""
    d = mujoco.MjData(scene)
    mujoco.mj_resetDataKeyframe(scene, d, scene.key("print_ready").id)
    mujoco.mj_forward(scene, d)
    ang = np.deg2rad(np.arange(0.0, 360.0, 1.0))
    local = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
    for body in SCANNERS:
        s = scene.site(f"{body}_site").id
        vec = (local @ d.site_xmat[s].reshape(3, 3).T).ravel()
        gid = np.empty(ang.size, np.int32)
        dist = np.empty(ang.size)
        mujoco.mj_multiRay(
            scene,
            d,
            d.site_xpos[s],
            vec,
            None,
            1,
            scene.body(body).id,
            gid,
            dist,
            None,
            ang.size,
            30.0,
        )
        robot = np.array([g >= 0 and scene.geom_bodyid[g] != 0 for g in gid])
        inward = np.abs(np.rad2deg(ang) - 180.0) <= 40.0  # site x points outward
        outward = np.abs(np.rad2deg(ang) - 180.0) >= 50.0
        assert robot[inward].all()
        assert not robot[outward].any()
        assert dist[180] == pytest.approx(0.15 * np.sqrt(2.0), abs=1e-6)  # pocket corner


def test_masses(model: mujoco.MjModel) -> None:
    base = model.body("base_link").id
    arm = model.body("arm_base_link").id
    assert model.body_mass[base] == pytest.approx(2000.0)
    assert model.body_subtreemass[arm] == pytest.approx(1110.0)
    assert 3000.0 < model.body_subtreemass[base] < 3200.0
    for i in range(1, 7):
        assert model.body_gravcomp[model.body(f"a{i}_link").id] == 1.0


def test_collision_bits(scene: mujoco.MjModel) -> None:
    floor = scene.geom("floor").id
    assert (scene.geom_contype[floor], scene.geom_conaffinity[floor]) == (1, 1)
    colliding = [
        g for g in _robot_geoms(scene) if scene.geom_contype[g] or scene.geom_conaffinity[g]
    ]
    assert len(colliding) >= 8
    for g in colliding:
        assert (scene.geom_contype[g], scene.geom_conaffinity[g]) == (2, 4), scene.geom(g).name
        assert scene.geom_group[g] == 3
    for name in ("nozzle_visual", "print_head_visual"):
        g = scene.geom(name).id
        assert (scene.geom_contype[g], scene.geom_conaffinity[g], scene.geom_group[g]) == (0, 0, 2)


# ----------------------------------------------------------------------------- stepping

COMMANDS = {
    "hold": (0.0, 0.0, 0.0),
    "vx": (1.0, 0.0, 0.0),
    "vy": (0.0, -1.0, 0.0),
    "yaw": (0.0, 0.0, 0.5),
    "mixed": (0.7, 0.7, -0.5),
}


@pytest.mark.parametrize("path", [ROBOT_XML, SCENE_XML], ids=["robot", "scene"])
@pytest.mark.parametrize("key", KEYFRAMES)
@pytest.mark.parametrize("cmd", list(COMMANDS.values()), ids=list(COMMANDS))
def test_step_from_keyframe(path: Path, key: str, cmd: tuple[float, float, float]) -> None:
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(key).id)
    d.ctrl[:3] = cmd
    q_arm = d.qpos[3:].copy()
    for _ in range(500):  # 1.0 s
        mujoco.mj_step(m, d)
    assert _warnings(d) == {}
    assert d.ncon == 0  # the base never touches the floor, the robot never touches itself
    assert np.all(np.isfinite(d.qpos))
    # the arm servos hold the keyframe posture, even while the base accelerates
    np.testing.assert_allclose(d.qpos[3:], q_arm, atol=1e-3)
    cmd_arr = np.asarray(cmd)
    for i in range(3):
        if cmd_arr[i] == 0.0:
            # cross-coupling from the arm's reaction stays small
            assert abs(d.qvel[i]) < 0.05, (i, d.qvel[:3])
        else:
            # reaches 90 % of the command within 1 s, no overshoot beyond 5 %
            assert 0.9 <= d.qvel[i] / cmd_arr[i] <= 1.05, (i, d.qvel[:3])
    if cmd_arr.any():
        assert np.linalg.norm(d.qpos[:3]) > 0.1  # the base actually moved
    else:
        np.testing.assert_allclose(d.qpos[:3], 0.0, atol=1e-9)
