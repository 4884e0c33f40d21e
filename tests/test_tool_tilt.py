"""The print head's tilt beside standing walls (issue 30, item 2): its geometry (the wrist
clears a wall the path ends flush against, which it does not untilted), the MuJoCo IK reaching
the tilted pose with the wrist where the link model puts it, no tilt where no wall stands near
(the paper's worlds), and on the FZK-Haus the importer's link model and MuJoCo's contacts at
the printer's postures both at zero."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from twin.world import load_world
from twin.world.arm import ArmGeometry
from twin.world.tool_tilt import (
    MAX_LEAN_M,
    RAMP_M,
    REACH_M,
    WRIST_NEED_M,
    box_distance,
    tilt_boxes,
    tool_axis,
    tool_leans,
    unit_boxes,
    wall_boxes,
)

ROOT = Path(__file__).resolve().parents[1]
TOOL = ArmGeometry().tool_m
#: a unit along +x ending flush at x = 0 against a standing 2.5 m wall (0.24 m thick) that
#: continues it (an end-to-end joint); nozzle heights of its lowest and a middle layer
PATH = np.stack([np.linspace(-2.0, 0.0, 401), np.zeros(401)], axis=1)
STANDING = wall_boxes("A", [np.array([[0.0, 0.0], [2.0, 0.0]])], 0.12, 2.5, True)
Z = np.array([0.025, 1.0])


def _wrist(lean):
    up = np.sqrt(TOOL ** 2 - np.sum(lean ** 2, axis=-1))
    return np.concatenate([PATH[None] + lean, (Z[:, None] + up)[..., None]], axis=-1)


def test_the_tilt_keeps_the_wrist_clear_of_a_flush_joint_and_without_it_does_not():
    lean = tool_leans(PATH, Z, STANDING, TOOL)
    gap = box_distance(STANDING[0], _wrist(lean))
    assert gap.min() >= WRIST_NEED_M - 1e-9  # the wrist's envelope + clearance, everywhere
    # at the joint: the full lean, straight back along the path, 35 deg
    np.testing.assert_allclose(lean[:, -1], [[-REACH_M, 0.0]] * 2, atol=1e-12)
    assert math.degrees(math.asin(REACH_M / TOOL)) == pytest.approx(35.0)
    untilted = box_distance(STANDING[0], _wrist(np.zeros_like(lean)))
    assert untilted.min() < WRIST_NEED_M  # the vertical tool's wrist stands over the joint
    assert untilted[:, -1] == pytest.approx([0.0, 0.0])


def test_the_tilt_ramps_in_smoothly_and_only_near_the_wall():
    lean = tool_leans(PATH, Z, STANDING, TOOL)
    s = PATH[:, 0]
    assert np.all(lean[:, s < -RAMP_M] == 0.0)
    # smoothstep: |d lean / ds| <= 1.5 REACH_M / RAMP_M (+ the 5 mm sampling)
    rate = np.linalg.norm(np.diff(lean, axis=1), axis=-1) / np.diff(s)
    assert rate.max() <= 1.5 * REACH_M / RAMP_M * 1.01
    # a wall lower than the wrist by more than the ramp: no lean at all
    low = wall_boxes("L", [np.array([[0.0, 0.0], [2.0, 0.0]])], 0.12, 0.3, True)
    assert np.all(tool_leans(PATH, np.array([1.0]), low, TOOL) == 0.0)


def test_two_walls_at_a_corner_are_both_leaned_from_within_the_cap():
    """An L corner: the path ends flush against A and passes 0.12 m beside B's end."""
    b = wall_boxes("B", [np.array([[0.12, 0.12], [0.12, 2.0]])], 0.12, 2.5, True)
    boxes = STANDING + b
    lean = tool_leans(PATH, Z[:1], boxes, TOOL)
    assert np.linalg.norm(lean, axis=-1).max() <= MAX_LEAN_M + 1e-12
    w = _wrist(np.repeat(lean, 2, axis=0))[:1]
    for bx in boxes:
        assert box_distance(bx, w).min() >= WRIST_NEED_M - 0.03  # within the cap's shortfall


@pytest.mark.parametrize("name", ["paper_workshop.yaml", "paper_installed.yaml"])
def test_the_paper_worlds_are_printed_untilted(name):
    """No unit of the paper's worlds has a standing wall within the wrist's need: the printer's
    postures (and so the missions' numbers) are those without the tilt."""
    w = load_world(ROOT / "worlds" / name)
    for i, s in enumerate(w.stations):
        boxes = [b for st in w.stations[:i] for b in unit_boxes(w, st.unit)]
        assert tilt_boxes(w, s.unit, boxes) == ()


def test_the_ik_reaches_the_tilted_pose_with_the_wrist_where_the_model_has_it():
    import mujoco

    from twin.sim.arm_ik import ArmIK, keyframe_arm_q
    from twin.sim.simulation import Simulation

    w = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    sim = Simulation(w, threads=False)
    T = np.array([0.0, 0.0, 0.0])
    sim.set_base_pose(T)
    q_ready = keyframe_arm_q(sim.model, sim.arm_qpos, "print_ready")
    ik = ArmIK(sim.model, sim.base_qpos, T, q_ready)
    a5 = sim.model.body("a5_link").id
    site = sim.model.site("nozzle_site").id
    q = ik.first(np.array([2.0, 0.3, 0.03]), q_ready)[0]
    for lean in ([-REACH_M, 0.0], [0.0, REACH_M], [-0.2, -0.2], [0.0, 0.0]):
        lean_v = np.array(lean)
        axis = tool_axis(lean_v, TOOL)
        target = np.array([2.0, 0.3, 0.03])
        q, ok, err = ik.solve(target, q, axis)
        assert ok and err <= ik.config.tol_pos_m
        sim.set_arm_qpos(q)
        mujoco.mj_kinematics(sim.model, sim.data)
        z = sim.data.site_xmat[site].reshape(3, 3)[:, 2]
        assert math.degrees(math.acos(min(1.0, float(z @ axis)))) <= 0.1
        wrist = target + np.r_[lean_v, math.sqrt(TOOL ** 2 - lean_v @ lean_v)]
        np.testing.assert_allclose(sim.data.xpos[a5], wrist, atol=1e-3)


# -- the FZK-Haus ---------------------------------------------------------------------------


def test_the_importer_predicts_no_arm_contact_on_the_fzk_haus(fzk):
    from twin.building.contacts import standing_contacts

    assert standing_contacts(fzk) == []
    total = sum(u.geometry.length_m for u in fzk.units)
    assert total == pytest.approx(61.185, abs=0.005)  # the coverage stays exact


def test_mujoco_finds_no_contact_at_the_printers_postures_on_the_fzk_haus(fzk):
    """Every station's fast-mode postures and the ramps between them (reached: IK miss below
    1 mm), and the full mode's IK waypoints at every tenth layer with its travel ramps (the
    approach, the bridges back to a layer's start, the leave; twin.mission.arm_contacts),
    touch nothing (walls, reflector posts); the vertical tool does at the joints. (The full
    mode's straight joint ramps hit reflector i6 at S1 and the wall of U34 at S35; its IK
    chain reaching its targets next to the wrist singularity:
    tests/test_arm_ik_singularity.py.)"""
    from twin.mission.arm_contacts import station_contacts, station_contacts_full
    from twin.sim.simulation import Simulation

    sim = Simulation(fzk, threads=False)
    for i in range(len(fzk.stations)):
        contacts, n, miss = station_contacts(sim, fzk, i)
        assert contacts == [] and n > 0 and miss < 1e-3
        full, _ = station_contacts_full(sim, fzk, i, spacing_m=0.2, layer_stride=10)
        assert full == []
    untilted = sum(len(station_contacts(sim, fzk, i, tilt=False)[0]) > 0
                   for i in range(len(fzk.stations)))
    assert untilted >= 10
