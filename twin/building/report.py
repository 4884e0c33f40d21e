"""The import's text report: walls, units, stations, what was left out and why."""

from __future__ import annotations

from pathlib import Path

from twin.building.contacts import standing_contacts
from twin.building.coverage import site_coverage
from twin.building.plan import SitePlan
from twin.world import World

#: what an ARM line without a wall names (twin.world.arm_standing.arm_meets_boxes)
LIMITS = {"a1": "the wrist's A1 path leaves A1's range", "reach": "the wrist out of reach",
          "a5": "A5 beyond its range"}


def site_report(site: SitePlan, world: World, out: Path) -> str:
    b = site.building
    doors = sum(o.kind == "door" for w in b.walls for o in w.openings)
    wins = sum(o.kind == "window" for w in b.walls for o in w.openings)
    lines = [
        f"{b.file}: {len(b.walls)} walls ({doors} door gaps, {wins} windows cut, sills printed) -> "
        f"{len(world.units)} units, {len(world.stations)} stations, "
        f"{len(world.reflectors)} reflectors ({len(site.reflectors_ring)} ring, "
        f"{len(site.reflectors_inside)} inside, {len(site.reflectors_drawn)} drawn)",
        f"wrote {out}",
        "wall                          entity                      length_m  thickness_m  height_m",
    ]
    for w in b.walls:
        lines.append(f"{w.name[:29]:29s} {w.entity:27s} {w.length_m:8.3f}  {w.thickness_m:11.3f}"
                     f"  {w.height_m:8.3f}")
    cov = site_coverage(site.walls, site.pieces, site.uncovered)
    walls_m = sum(c.wall.length_m for c in cov)
    lines.append(f"coverage: units {sum(c.covered_m for c in cov):.3f} m of "
                 f"{sum(c.target_m for c in cov):.3f} m (walls {walls_m:.3f} m after joints - "
                 "doors); units end flush at openings and joints")
    for c in cov:
        for s0, s1, why in c.holes:
            lines.append(f"NOT COVERED {c.wall.name} ({c.wall.entity}) s {s0:.3f}..{s1:.3f} m: "
                         f"{why}")
        for s0, s1 in c.overlaps:
            lines.append(f"COVERED TWICE {c.wall.name} ({c.wall.entity}) s {s0:.3f}..{s1:.3f} m")
    contacts = standing_contacts(world)
    n_joint = sum(c.joint for c in contacts)
    lines.append(f"arm vs walls printed before (the tool tilted away from them): "
                 f"{len(contacts)} of {len(world.stations)} stations meet one or cannot take "
                 f"the tilted posture ({n_joint} at a joint; twin/building/contacts.py)")
    for k in contacts:
        where = (f"reaching for ({k.target_xy[0]:.2f}, {k.target_xy[1]:.2f}) at nozzle height "
                 f"{k.nozzle_z_m:.2f} m")
        if not k.other:
            lines.append(f"ARM {k.station} ({k.unit}): unprintable tilted, {LIMITS[k.link]} "
                         f"{where}")
            continue
        lines.append(f"ARM {k.station} ({k.unit}): the {k.link} meets {k.other} "
                     f"({'joint' if k.joint else 'not at a joint'}) {where}, gap "
                     f"{k.gap_m:+.3f} m")
    for prob in site.order_problems:
        lines.append(f"ORDER: {prob}")
    if b.skipped:
        kinds: dict[str, int] = {}
        for s in b.skipped:
            kinds[s.kind] = kinds.get(s.kind, 0) + 1
        lines.append("not printed: " + ", ".join(f"{k} x{n}" for k, n in sorted(kinds.items()))
                     + " (listed in the world file's header)")
    return "\n".join(lines)
