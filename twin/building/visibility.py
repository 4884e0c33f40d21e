"""What the rising house does to the reflectors in view: per station, in print order, the
reflectors seen with the site empty, on arrival (the units of all earlier stations standing)
and once its own unit stands. Reflector ids from ``twin import`` tell the default layout's
parts apart: ``r*`` the ring outside, ``i*`` inside the outline, ``d*`` drawn in the plan.
The walls (2.7 m) stand far above the 0.40 m scan plane, so a printed wall hides everything
behind it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.sim.simulation import Simulation
from twin.sweep.static import visible_per_scanner
from twin.world import World


@dataclass(frozen=True)
class ViewRow:
    station: str
    empty: tuple[str, ...]
    arrival: tuple[str, ...]
    printed: tuple[str, ...]

    @staticmethod
    def split(ids: tuple[str, ...]) -> str:
        ring = sum(i.startswith("r") for i in ids)
        return f"{len(ids)} ({ring} ring, {len(ids) - ring} inside/drawn)"


def reflectors_in_view(world: World, seed: int = 0) -> list[ViewRow]:
    rng = np.random.default_rng(seed)
    ids = [r.id for r in world.reflectors]
    out = []
    with Simulation(world) as sim:
        sim.reset()
        def seen() -> tuple[str, ...]:
            vis = visible_per_scanner(sim.scan(rng), world)
            return tuple(sorted({ids[i] for v in vis.values() for i in v}, key=ids.index))

        views: dict[str, list[tuple[str, ...]]] = {s.id: [] for s in world.stations}
        for phase in ("empty", "order"):
            sim.walls.set_all(0)
            for st in world.stations:
                sim.set_base_pose((st.xy[0], st.xy[1], st.yaw_rad))
                views[st.id].append(seen())
                if phase == "order":
                    sim.walls.set_layers(st.unit, None)
                    views[st.id].append(seen())
        for st in world.stations:
            e, a, p = views[st.id]
            out.append(ViewRow(st.id, e, a, p))
    return out


def view_table(rows: list[ViewRow]) -> str:
    lines = [f"{'station':8s} {'empty site':28s} {'on arrival':28s} {'own unit printed':28s}"]
    for r in rows:
        lines.append(f"{r.station:8s} {ViewRow.split(r.empty):28s} {ViewRow.split(r.arrival):28s}"
                     f" {ViewRow.split(r.printed):28s}")
    return "\n".join(lines)
