"""Print planning on synthetic buildings: every piece covered in reach, or reported with the
constraint that failed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.building.model import Building, Opening, Wall
from twin.building.plan import plan_site
from twin.building.stations import REACH_MARGIN_M


def _reach(site, piece, st):
    r = site.robot
    yaw = math.radians(st.yaw_deg)
    ax, ay = r.arm_base_xy_m
    a1 = np.array([st.xy[0] + math.cos(yaw) * ax - math.sin(yaw) * ay,
                   st.xy[1] + math.sin(yaw) * ax + math.cos(yaw) * ay])
    d = np.linalg.norm(piece.points(0.02) - a1, axis=1)
    return d.min(), d.max()


@pytest.mark.parametrize("length_m", [3.0, 9.0, 15.0])
def test_a_free_wall_is_split_into_pieces_each_in_reach(length_m):
    w = Wall("w", "w", (0.0, 0.0), (length_m, 0.0), 0.2, 2.0,
             (Opening("d", "door", 1.0, 2.2, 0.0, 2.0),))
    site = plan_site(Building("b", (w,)), with_reflectors=False)
    assert not site.uncovered and not site.order_problems
    lo, hi = site.robot.reach_m
    for p, st in zip(site.pieces, site.stations, strict=True):
        rmin, rmax = _reach(site, p, st)
        assert rmin >= lo + REACH_MARGIN_M - 1e-9 and rmax <= hi - REACH_MARGIN_M + 1e-9
    # the door is the only length not printed (units end flush at its edges)
    np.testing.assert_allclose(sum(p.length_m for p in site.pieces), length_m - 1.2)


def test_walls_packed_closer_than_the_robot_is_wide_are_reported():
    # five parallel walls 1.0 m apart: the 1.4 m robot fits between none, the middle wall is
    # out of reach from outside the comb
    walls = tuple(Wall(f"w{k}", f"w{k}", (0.0, float(k)), (4.0, float(k)), 0.2, 2.0)
                  for k in range(5))
    site = plan_site(Building("comb", walls), with_reflectors=False)
    assert site.uncovered
    assert {p.wall.name for p, _ in site.uncovered} == {"w2"}
    assert all("footprint" in why for _, why in site.uncovered)
    total = sum(p.length_m for p in site.pieces) + sum(p.length_m for p, _ in site.uncovered)
    np.testing.assert_allclose(total, 5 * 4.0)


@pytest.mark.parametrize("door_m", [0.0, 2.4])
def test_a_round_wall_becomes_arc_units_and_its_door_is_the_way_out(tmp_path, door_m):
    from twin.building.worldfile import write_world

    ops = (Opening("d", "door", 1.0, 1.0 + door_m, 0.0, 2.0),) if door_m else ()
    w = Wall("c", "c", (0.0, 0.0), (0.0, 0.0), 0.2, 1.5, ops, (0.0, 0.0), 5.0, 0.0, 360.0)
    site = plan_site(Building("round", (w,)), seed=1)
    assert not site.uncovered
    # 1.5 m walls: the arm reaches 0.94 m at the top layer (not 0.9), so most pieces are
    # printed from outside and the few inside stations go first: nobody is walled in, even
    # in the closed ring (which, printed all from inside, used to wall the last one in)
    assert not site.order_problems
    world = write_world(site, tmp_path / "round.yaml")  # the loader checks reach too
    if not door_m:
        return
    assert {u.type for u in world.units} == {"arc"}
    # 5 deg polyline chords: 1 - sinc(2.5 deg) = 3e-4 short; only the door not printed
    np.testing.assert_allclose(sum(u.geometry.length_m for u in world.units),
                               2 * math.pi * 5.0 - door_m, rtol=2e-3)


@pytest.mark.parametrize("doors", [(), ((2.0, 4.0), (6.0, 7.5))])
def test_the_tilted_tool_clears_the_units_printed_before_at_their_joints(tmp_path, doors):
    """A 9 m wall split into touching pieces: with the nozzle held vertical the arm printing
    a piece next to one standing meets it at their joint (the wrist beside a flush wall); with
    the tool tilted away (twin.world.tool_tilt, as the printer does) no station meets one. The
    same wall cut by 2 m and 1.5 m doors into pieces far apart: no contact either way."""
    from twin.building.contacts import standing_contacts
    from twin.building.worldfile import write_world
    from twin.world.arm_standing import arm_meets_boxes
    from twin.world.reach import nozzle_heights_m
    from twin.world.tool_tilt import unit_boxes

    ops = tuple(Opening(f"d{k}", "door", a, b, 0.0, 2.0) for k, (a, b) in enumerate(doors))
    w = Wall("w", "w", (0.0, 0.0), (9.0, 0.0), 0.2, 2.0, ops)
    site = plan_site(Building("b", (w,)), seed=1)
    world = write_world(site, tmp_path / "w.yaml")
    assert len(world.units) >= 2 and standing_contacts(world) == []
    vertical = []
    for i, s in enumerate(world.stations):
        boxes = [b for st in world.stations[:i] for b in unit_boxes(world, st.unit)]
        z = nozzle_heights_m(world, s.unit)[[0, -1]]
        vertical.append(arm_meets_boxes(world.robot.arm, (s.xy[0], s.xy[1], s.yaw_rad),
                                        world.robot.arm_base_xy_m,
                                        world.unit(s.unit).geometry.points(0.05), z, boxes, ()))
    assert vertical[0] is None
    if doors:
        assert all(v is None for v in vertical)
    else:
        assert any(v is not None and v.link == "wrist" for v in vertical[1:])


def test_a_cold_joint_lets_the_arm_clear_the_unit_printed_before(tmp_path):
    """The 9 m wall of the test above: with a 0.35 m cold joint (wrist 0.12 m + the standing
    unit's half thickness 0.1 m + the link model's 0.02 m clearance, with 0.11 m to spare for
    the links behind the wrist) no contact is left, and the gap is reported as not covered."""
    from twin.building.contacts import standing_contacts
    from twin.building.coverage import site_coverage
    from twin.building.worldfile import write_world

    w = Wall("w", "w", (0.0, 0.0), (9.0, 0.0), 0.2, 2.0)
    site = plan_site(Building("b", (w,)), seed=1, cold_joint_m=0.35)
    world = write_world(site, tmp_path / "w.yaml")
    assert len(world.units) >= 2 and standing_contacts(world) == []
    (cov,) = site_coverage(site.walls, site.pieces, site.uncovered)
    assert sum(b - a for a, b, _ in cov.holes) == pytest.approx(0.35 * (len(world.units) - 1))
    assert all("cold joint" in why for _, _, why in cov.holes)
