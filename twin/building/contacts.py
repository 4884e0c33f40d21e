"""Where the arm printing a station's unit meets the walls printed before it (print order).

The link model (``twin.world.reach.arm_meets_standing``: the arm's links from the MJCF, the
tool tilted away from the standing walls exactly as the printer's IK tilts it,
:mod:`twin.world.tool_tilt`, against every earlier unit standing at full height) is run for
every station of an imported world. With the nozzle vertical the wrist (0.515 m above the tip)
cannot reach down beside a wall standing flush against the path (an end-to-end, L or
T-joint); tilted it can (the lean ramps in over the last 0.4 m), and the station planner
(:mod:`twin.building.standing`) takes poses from which the links clear the pieces a piece
touches. What is left is reported: a contact (``joint`` when the two units touch) or a posture
the tilted arm cannot take (``other`` empty: A1's range, reach or A5, unprintable as planned).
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
    # other == "": no wall met, the tilted posture is out of the arm's range (link: "a1",
    # "reach" or "a5"; gap NaN)


def standing_contacts(world: World) -> list[StandingContact]:
    """The first contact of every station whose arm meets a unit printed before it."""
    pts = {u.id: u.geometry.points(REACH_SPACING_M) for u in world.units}
    half = {u.id: 0.5 * u.wall_thickness_m(world.walls) for u in world.units}
    out = []
    for i, s in enumerate(world.stations):
        hit = arm_meets_standing(world, s, pts, half, [st.unit for st in world.stations[:i]])
        if hit is None:
            continue
        if not hit.wall:
            out.append(StandingContact(s.id, s.unit, "", hit.link, hit.gap_m, hit.target_xy,
                                       hit.nozzle_z_m, False))
            continue
        touch = half[s.unit] + half[hit.wall] + REACH_SPACING_M
        apart = float(np.linalg.norm(pts[hit.wall][:, None, :] - pts[s.unit][None], axis=2
                                     ).min())
        out.append(StandingContact(s.id, s.unit, hit.wall, hit.link, hit.gap_m, hit.target_xy,
                                   hit.nozzle_z_m, apart <= touch))
    return out
