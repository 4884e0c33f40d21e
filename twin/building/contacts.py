"""Where the arm printing a station's unit meets the walls printed before it (print order).

The loader's link model (``twin.world.reach.arm_meets_standing``: the nozzle-down arm's
capsules from the MJCF against every earlier unit standing at full height) is run for every
station of an imported world. A contact with a unit the printed one touches
(an end-to-end or T-joint) is a **joint** contact: the wrist (a 0.12 m ball 0.515 m above the
nozzle tip, models/robot) cannot reach down beside a wall that stands flush against the path,
whatever the pose, and printing the other unit first only moves the contact to it, so no
station or order avoids it; the remedy is a cold joint (the later unit stopping short by the
wrist's radius plus clearance, the gap cast afterwards) or printing both units' layers in
turn. Any other contact is one a different pose or order could avoid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.world import World
from twin.world.reach import REACH_SPACING_M, arm_meets_standing


@dataclass(frozen=True)
class StandingContact:
    station: str
    unit: str
    other: str  # the unit printed before that the arm meets
    link: str
    gap_m: float
    target_xy: tuple[float, float]
    nozzle_z_m: float
    joint: bool  # the two units touch: an end or T-joint between them (module docstring)


def standing_contacts(world: World) -> list[StandingContact]:
    """The first contact of every station whose arm meets a unit printed before it."""
    pts = {u.id: u.geometry.points(REACH_SPACING_M) for u in world.units}
    half = {u.id: 0.5 * u.wall_thickness_m(world.walls) for u in world.units}
    out = []
    for i, s in enumerate(world.stations):
        hit = arm_meets_standing(world, s, pts, half, [st.unit for st in world.stations[:i]])
        if hit is None:
            continue
        touch = half[s.unit] + half[hit.wall] + REACH_SPACING_M
        apart = float(np.linalg.norm(pts[hit.wall][:, None, :] - pts[s.unit][None], axis=2
                                     ).min())
        out.append(StandingContact(s.id, s.unit, hit.wall, hit.link, hit.gap_m, hit.target_xy,
                                   hit.nozzle_z_m, apart <= touch))
    return out
