"""``twin import``: a building from an IFC model or a DXF plan -> a planned world file."""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.errors import InputError

HELP = ("import a building (IFC model or DXF plan): printable wall units, stations, print "
        "order and default reflectors, written as a world file")


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--ifc", help="IFC file (walls of one storey: IfcWall/IfcWallStandardCase)")
    src.add_argument("--dxf", help="DXF plan (LINE, LWPOLYLINE, ARC, CIRCLE on named layers)")
    p.add_argument("--storey", default=None,
                   help="IFC storey name (default: the lowest storey)")
    p.add_argument("--layers", default=None,
                   help="DXF layer names, e.g. walls=A-WALL,doors=A-DOOR,windows=A-GLAZ,"
                        "reflectors=REFL (defaults WALLS, DOORS, WINDOWS, REFLECTORS)")
    p.add_argument("--thickness", type=float, default=None,
                   help="DXF: wall thickness [m] for LINE/ARC/CIRCLE walls (default 0.2; an "
                        "LWPOLYLINE's constant width wins)")
    p.add_argument("--height", type=float, default=None,
                   help="DXF: wall height [m] where an entity has no DXF thickness (default 2.7)")
    p.add_argument("--seed", type=int, default=0, help="seed of the reflector ring's jitter")
    p.add_argument("--out", required=True, help="world YAML file to write")


def run(args: argparse.Namespace) -> int:
    from twin.building.plan import plan_site
    from twin.building.report import site_report
    from twin.building.worldfile import write_world

    if args.ifc:
        from twin.building.ifc import read_ifc

        for opt in ("layers", "thickness", "height"):
            if getattr(args, opt) is not None:
                raise InputError(f"--{opt}", args.ifc, "a DXF option: used with --dxf only")
        building = read_ifc(args.ifc, args.storey)
    else:
        from twin.building.dxf import DxfOptions, parse_layers, read_dxf

        if args.storey is not None:
            raise InputError("--storey", args.dxf, "an IFC option: used with --ifc only")
        opts = DxfOptions(layers=parse_layers(args.layers))
        if args.thickness is not None:
            opts = opts.with_thickness(args.thickness)
        if args.height is not None:
            opts = opts.with_height(args.height)
        building = read_dxf(args.dxf, opts)
    site = plan_site(building, seed=args.seed)
    world = write_world(site, args.out)
    print(site_report(site, world, Path(args.out)))
    return 0
