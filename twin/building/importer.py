"""A building from an IFC model or a DXF plan to a planned world file (``twin import``) as one
library call: read the walls, plan units, stations, print order and reflectors, write the
world (checked by the loader)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from twin.building.dxf import DxfOptions
from twin.building.plan import SitePlan
from twin.building.worldfile import InsideReflectors
from twin.world import World


@dataclass(frozen=True)
class ImportResult:
    site: SitePlan
    world: World  # the world file written, as loaded back


def import_building(source: str | Path, out: str | Path, *, storey: str | None = None,
                    dxf: DxfOptions | None = None, seed: int = 0, cold_joint_m: float = 0.0,
                    progress: bool = False, step: Callable[[str], object] = lambda _: None,
                    inside: InsideReflectors | None = None) -> ImportResult:
    """Import ``source`` (IFC when ``dxf`` is None, its ``storey`` or the lowest; else a DXF
    plan read with ``dxf``) and write the world to ``out``; ``step`` hears each of the three
    steps, ``progress``: bars on stderr for the long ones."""
    name = Path(source).name
    step(f"reading {name}")
    if dxf is None:
        from twin.building.ifc import read_ifc

        building = read_ifc(source, storey)
    else:
        from twin.building.dxf import read_dxf

        building = read_dxf(source, dxf)
    step("planning units, stations, print order and reflectors")
    from twin.building.plan import plan_site
    from twin.building.worldfile import write_world

    site = plan_site(building, seed=seed, progress=progress, cold_joint_m=cold_joint_m)
    step(f"writing {out}")
    return ImportResult(site, write_world(site, out, inside=inside or InsideReflectors()))
