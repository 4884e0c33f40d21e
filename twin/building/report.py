"""The import's text report: walls, units, stations, what was left out and why."""

from __future__ import annotations

from pathlib import Path

from twin.building.plan import SitePlan
from twin.world import World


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
    for p, why in site.uncovered:
        lines.append(f"NOT COVERED {p.wall.name} ({p.wall.entity}) s {p.s0_m:.2f}..{p.s1_m:.2f} m"
                     f": {why}")
    for prob in site.order_problems:
        lines.append(f"ORDER: {prob}")
    if b.skipped:
        kinds: dict[str, int] = {}
        for s in b.skipped:
            kinds[s.kind] = kinds.get(s.kind, 0) + 1
        lines.append("not printed: " + ", ".join(f"{k} x{n}" for k, n in sorted(kinds.items()))
                     + " (listed in the world file's header)")
    return "\n".join(lines)
