"""Build the MuJoCo model of a world: the robot's scene plus reflectors, plan, walls, objects.

The robot comes from ``scene.xml`` beside the world's ``robot.model`` (mujoco_menagerie
layout: ``scene.xml`` includes ``robot.xml``). Everything else is added through MjSpec.
Per-geom retro-reflectivity is stored in ``geom_user[:, 0]`` for the scanner emulation.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from twin.errors import InputError
from twin.sim.raycast import GROUP_COLLISION, GROUP_OFF_PLANE, GROUP_STATIC
from twin.sim.site import scan_band_m, true_reflectors
from twin.sim.wall_chunks import add_walls
from twin.world.limits import DEFAULT_CHUNK_M
from twin.world.schema import World

ROBOT_ROOT = "base_link"
ROBOT_REFLECTIVITY = 0.15  # painted steel, diffuse (assumption)
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 4, 2



def _yaw_quat(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def build_spec(world: World, chunk_m: float = DEFAULT_CHUNK_M, for_scans: bool = False,
               for_physics: bool = False) -> mujoco.MjSpec:
    """The world's spec. ``for_scans`` leaves out what no scan beam can meet (decor, wall
    layers off the scan plane, collision boxes, cameras): ``mj_multiRay`` costs time per
    geom and beam, so scans run on this lighter twin of the model (see ``Simulation``).
    ``for_physics`` leaves out what only a camera sees (the walls' render chunks and the
    floor decor): ``mj_step`` computes every geom's pose at every step, and the ~1000 chunk
    geoms of a building cost it 20-40 % (the stepped twin of the model)."""
    scene = Path(world.robot.model).with_name("scene.xml")
    try:
        spec = mujoco.MjSpec.from_file(str(scene))
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "no message"
        raise InputError(world.robot.model, "<file>", f"an MJCF model MuJoCo loads ({first})"
                         ) from None
    spec.nuser_geom = 1
    for name in world.robot.scanners:  # the scanner bodies the world loader found in the model
        body = spec.body(name)
        body.pos = [body.pos[0], body.pos[1], world.scanner_for(name).height_m]
    for g in spec.geoms:
        g.userdata = [ROBOT_REFLECTIVITY]
    band_m = scan_band_m(world)  # 0 unless imperfections tilt the scan planes
    if for_scans:
        _drop_unscannable_robot_geoms(spec, world.scanner.height_m, band_m)

    wb = spec.worldbody
    retro = spec.add_material(name="retro_film", rgba=[0.92, 0.92, 0.95, 1.0],
                              specular=1.0, shininess=0.9, reflectance=0.2)
    for r in true_reflectors(world):  # as they really stand (imperfections.site)
        ax = np.asarray(r.axis)
        tilt = {} if r.axis == (0.0, 0.0, 1.0) else {"quat": _axis_quat(ax)}
        wb.add_geom(name=f"reflector_{r.id}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[0.5 * r.diameter_m, 0.5 * r.height_m, 0],
                    pos=[r.foot_xy[0] + 0.5 * r.height_m * ax[0],
                         r.foot_xy[1] + 0.5 * r.height_m * ax[1], 0.5 * r.height_m * ax[2]],
                    material=retro.name,
                    contype=OBSTACLE_CONTYPE, conaffinity=OBSTACLE_CONAFFINITY,
                    group=GROUP_STATIC, userdata=[r.reflectivity], **tilt)
        if for_scans:
            continue
        top = (r.height_m + 0.01) * ax
        wb.add_geom(name=f"reflector_{r.id}_cap", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[0.5 * r.diameter_m + 0.005, 0.01, 0],
                    pos=[r.foot_xy[0] + top[0], r.foot_xy[1] + top[1], top[2]],
                    rgba=[0.8, 0.1, 0.1, 1],
                    contype=0, conaffinity=0, group=GROUP_OFF_PLANE, userdata=[0.1], **tilt)
    for o in world.objects:
        kind = mujoco.mjtGeom.mjGEOM_BOX if o.shape == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
        size = list(o.size) + [0.0] * (3 - len(o.size))
        wb.add_geom(name=f"object_{o.id}", type=kind, size=size, pos=list(o.pos),
                    quat=_yaw_quat(o.yaw_rad), rgba=[0.3, 0.6, 0.9, 1.0],
                    contype=OBSTACLE_CONTYPE, conaffinity=OBSTACLE_CONAFFINITY,
                    group=GROUP_STATIC, userdata=[o.reflectivity])
    add_fault_geoms(spec, world)
    if not for_scans and not for_physics:
        _add_decor(spec, world)
    add_walls(spec, world, chunk_m, scan_plane_only=for_scans, band_m=band_m,
              chunks=not for_physics)
    for g in spec.geoms:
        if len(g.userdata) == 0:
            g.userdata = [world.walls.reflectivity if g.name.startswith("wall") else 0.1]
    if not for_scans:
        _add_cameras(spec, world)
    else:
        # MuJoCo builds a body's bounding volume only from geoms that can collide, and
        # mj_multiRay culls by body sphere and per-geom bounding angles only where that volume
        # exists. The scan model is never stepped, so collision bits cost nothing here and
        # buy the culling (tests/test_walls.py checks the results equal the full model's).
        for g in spec.geoms:
            g.contype, g.conaffinity = 1, 1
    return spec


def _axis_quat(axis: np.ndarray) -> list[float]:
    """Quaternion turning +z onto the unit vector ``axis``."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    q = np.array([1.0 + float(axis @ z), *v])
    return (q / np.linalg.norm(q)).tolist()


def fault_geom_name(fault_index: int, k: int = 0) -> str:
    """Geom of a reflector a fault adds (``reflector_added``, ``spurious_targets``)."""
    return f"fault_{fault_index:02d}_{k:02d}"


def add_fault_geoms(spec: mujoco.MjSpec, world: World) -> None:
    """Cylinders for the reflectors faults add later, hidden (alpha 0 and no material: rays
    skip them; collision switched off after compiling, :func:`build_model`) until
    :mod:`twin.sim.faults` shows them: no recompile."""
    for f in world.faults:
        if f.kind not in ("reflector_added", "spurious_targets"):
            continue
        for k, (x, y) in enumerate(f.xy):
            spec.worldbody.add_geom(
                name=fault_geom_name(f.index, k), type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[0.5 * f.diameter_m, 0.5 * f.height_m, 0], pos=[x, y, 0.5 * f.height_m],
                rgba=[0.92, 0.92, 0.95, 0.0],
                contype=OBSTACLE_CONTYPE, conaffinity=OBSTACLE_CONAFFINITY,
                group=GROUP_STATIC, userdata=[f.reflectivity])


def _drop_unscannable_robot_geoms(spec: mujoco.MjSpec, scan_height_m: float,
                                  band_m: float = 0.0) -> None:
    """Remove robot geoms no beam can meet: collision-only ones (their visual twins stay),
    and geoms fixed to the base whose height range misses the scan plane (the base only
    moves in the plane, so their height never changes). Arm geoms stay: the arm moves."""

    probe = spec.copy().compile()
    data = mujoco.MjData(probe)
    mujoco.mj_kinematics(probe, data)
    base = probe.body(ROBOT_ROOT).id
    doomed = []
    for g in range(probe.ngeom):
        name = probe.geom(g).name
        if probe.geom_bodyid[g] == 0 or not name:
            continue
        if probe.geom_group[g] == GROUP_COLLISION:
            doomed.append(name)
            continue
        if probe.geom_bodyid[g] != base:
            continue
        R = data.geom_xmat[g].reshape(3, 3)
        centre = data.geom_xpos[g] + R @ probe.geom_aabb[g, :3]
        half_z = float(np.abs(R[2]) @ probe.geom_aabb[g, 3:])
        tol = 1e-3 + band_m
        if not centre[2] - half_z - tol <= scan_height_m <= centre[2] + half_z + tol:
            doomed.append(name)
    for name in doomed:
        spec.delete(spec.geom(name))


def _add_decor(spec: mujoco.MjSpec, world: World) -> None:
    """Plan outline, unit footprints and station markers drawn on the floor (not scanned)."""
    wb = spec.worldbody
    x0, y0 = world.plan.origin_xy
    sx, sy = world.plan.size_xy
    w = 0.03
    edges = [((x0 + sx / 2, y0), (sx / 2, w)), ((x0 + sx / 2, y0 + sy), (sx / 2, w)),
             ((x0, y0 + sy / 2), (w, sy / 2)), ((x0 + sx, y0 + sy / 2), (w, sy / 2))]
    for i, ((cx, cy), (hx, hy)) in enumerate(edges):
        wb.add_geom(name=f"plan_edge_{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                    size=[hx, hy, 0.001], pos=[cx, cy, 0.001], rgba=[0.15, 0.35, 0.85, 1],
                    contype=0, conaffinity=0, group=GROUP_OFF_PLANE)
    for u in world.units:
        t = u.wall_thickness_m(world.walls)
        k = 0
        for poly in u.geometry.polylines:
            for a, b in zip(poly[:-1], poly[1:], strict=True):
                d = b - a
                c = 0.5 * (a + b)
                wb.add_geom(name=f"unit_plan_{u.id}_{k:02d}", type=mujoco.mjtGeom.mjGEOM_BOX,
                            size=[0.5 * float(np.linalg.norm(d)) + t / 2, t / 2, 0.0008],
                            pos=[c[0], c[1], 0.0008],
                            quat=_yaw_quat(float(np.arctan2(d[1], d[0]))),
                            rgba=[0.95, 0.55, 0.2, 0.55], contype=0, conaffinity=0,
                            group=GROUP_OFF_PLANE)
                k += 1
    for s in world.stations:
        wb.add_geom(name=f"station_{s.id}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[0.06, 0.0012, 0], pos=[s.xy[0], s.xy[1], 0.0012],
                    rgba=[0.1, 0.7, 0.2, 1], contype=0, conaffinity=0, group=GROUP_OFF_PLANE)


def _add_cameras(spec: mujoco.MjSpec, world: World) -> None:
    pts = np.array([r.xy for r in world.reflectors] + [world.plan.origin_xy])
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    centre = 0.5 * (lo + hi)
    span = float(max(hi - lo))
    top = spec.worldbody.add_camera(name="site_top", pos=[centre[0], centre[1], span * 1.2])
    top.proj = mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC
    top.fovy = span * 1.05
    _cover_view_with_floor(spec, centre, top.fovy)
    # Perspective overview from the south-west, looking at the plan's centre.
    target = np.array([*(np.asarray(world.plan.origin_xy) + 0.5 * np.asarray(world.plan.size_xy)),
                       0.0])
    eye = target + np.array([-0.3 * span, -0.6 * span, 0.5 * span])
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    mat = np.stack([right, up, -fwd], axis=1)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, mat.ravel())
    spec.worldbody.add_camera(name="site_overview", pos=eye.tolist(), quat=quat.tolist(), fovy=45)


def _cover_view_with_floor(spec: mujoco.MjSpec, centre: np.ndarray, fovy_m: float,
                           aspect: float = 16 / 9) -> None:
    """Grow the scene's floor plane (rendering size only; it is never scanned in the scan
    model) until it covers the top camera's view at ``aspect``: a large site (the IFC house)
    otherwise showed the black skybox beyond the floor's 20 m half-size on the right."""
    floor = spec.geom("floor")
    if floor is None:
        return
    need_m = np.abs(centre[:2]) + 0.5 * fovy_m * np.array([aspect, 1.0])  # view's half-extents
    if need_m[0] > floor.size[0] or need_m[1] > floor.size[1]:
        half_m = float(np.max(need_m)) + 1.0  # square, so the checker stays square
        floor.size = [max(half_m, floor.size[0]), max(half_m, floor.size[1]), floor.size[2]]


def build_model(world: World, chunk_m: float = DEFAULT_CHUNK_M, for_scans: bool = False,
                for_physics: bool = False) -> mujoco.MjModel:
    model = build_spec(world, chunk_m, for_scans, for_physics).compile()
    _hide_fault_geoms(model, world)
    return model


def _hide_fault_geoms(model: mujoco.MjModel, world: World) -> None:
    """The faults' reflectors are compiled colliding (a geom compiled without collision can
    never be made to collide: mj_setConst, which wall growth calls, rejects it) and switched
    off here until :mod:`twin.sim.faults` shows them."""
    for f in world.faults:
        for k in range(len(f.xy) if f.kind in ("reflector_added", "spurious_targets") else 0):
            g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, fault_geom_name(f.index, k))
            model.geom_contype[g] = 0
            model.geom_conaffinity[g] = 0
        if f.kind == "reflector_installed":  # a world reflector not yet on site (issue 28)
            for nm in (f"reflector_{f.reflector}", f"reflector_{f.reflector}_cap"):
                g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, nm)
                if g >= 0:  # alpha 0 and no material: rays skip it (as twin.sim.faults hides)
                    model.geom_matid[g] = -1
                    model.geom_rgba[g, 3] = 0.0
                    model.geom_contype[g] = 0
                    model.geom_conaffinity[g] = 0
