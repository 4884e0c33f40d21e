"""The ray-casting seam (twin/sim/raycast.py) on a scene whose answers are known by hand."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from twin.sim.raycast import (
    GROUP_OFF_PLANE,
    GROUP_SCAN_PLANE,
    RAY_GROUPS,
    MujocoRayCaster,
    RayCaster,
    group_mask,
)

# a 0.2 m box face at x = 2.0 (group 1, seen by scans), a second one at x = -3.0 in the off-plane
# group 4 (not seen by scans), and a housing box round the origin on its own body
SCENE = """
<mujoco>
  <worldbody>
    <geom name="wall" type="box" pos="2.1 0 1" size="0.1 1 1" group="1"/>
    <geom name="decor" type="box" pos="-3.1 0 1" size="0.1 1 1" group="4"/>
    <body name="housing" pos="0 0 1">
      <geom name="shell" type="box" size="0.05 0.05 0.05" group="0"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def caster() -> MujocoRayCaster:
    m = mujoco.MjModel.from_xml_string(SCENE)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    return MujocoRayCaster(m, d)


def test_hits_misses_groups_and_exclusion(caster: MujocoRayCaster) -> None:
    m = caster.model
    origin = np.array([0.0, 0.0, 1.0])
    a = np.array([0.0, math.pi, 0.5 * math.pi])  # +x (wall), -x (decor), +y (nothing)
    dirs = np.stack([np.cos(a), np.sin(a), np.zeros(3)], axis=1)
    housing = m.body("housing").id
    hits = caster.cast(origin, dirs, exclude_body=housing, cutoff_m=30.0)
    # exact geometry: the face at x = 2.0 m (MuJoCo's box ray test is analytic; 1e-12 m)
    np.testing.assert_allclose(hits.dist_m[0], 2.0, atol=1e-12)
    assert hits.geom_id[0] == m.geom("wall").id
    np.testing.assert_allclose(hits.normal_world[0], [-1.0, 0.0, 0.0], atol=1e-12)
    assert hits.geom_id[1] == -1 and hits.dist_m[1] == np.inf  # decor: not in RAY_GROUPS
    assert hits.geom_id[2] == -1 and hits.dist_m[2] == np.inf
    assert hits.hit.tolist() == [True, False, False]
    # the off-plane group on: the decor's face at 3.0 m
    both = caster.cast(origin, dirs, groups=group_mask(GROUP_SCAN_PLANE, GROUP_OFF_PLANE),
                       exclude_body=housing, cutoff_m=30.0)
    np.testing.assert_allclose(both.dist_m[:2], [2.0, 3.0], atol=1e-12)
    # the housing not excluded: every ray stops on it, 5 cm out
    inside = caster.cast(origin, dirs, cutoff_m=30.0)
    assert set(inside.geom_id.tolist()) == {m.geom("shell").id}
    np.testing.assert_allclose(inside.dist_m, 0.05, atol=1e-12)
    # the cut-off culls by bounding sphere (the wall's: 2.1 m away, radius 1.42 m), it does
    # not clip hits: a 1.5 m cut-off still returns the 2 m face, a 0.5 m one culls the wall
    assert caster.cast(origin, dirs[:1], exclude_body=housing, cutoff_m=1.5).geom_id[0] >= 0
    assert caster.cast(origin, dirs[:1], exclude_body=housing, cutoff_m=0.5).geom_id[0] == -1


def test_the_backend_is_a_ray_caster(caster: MujocoRayCaster) -> None:
    def first_range(c: RayCaster) -> float:
        h = c.cast(np.array([0.0, 0.0, 1.0]), np.array([[1.0, 0.0, 0.0]]), groups=RAY_GROUPS,
                   exclude_body=caster.model.body("housing").id, cutoff_m=30.0)
        return float(h.dist_m[0])

    assert first_range(caster) == pytest.approx(2.0, abs=1e-12)
