"""``twin import``: a building from an IFC model or a DXF plan -> a planned world file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twin.cli.common import seed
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
    p.add_argument("--units", default=None, choices=("m", "dm", "cm", "mm", "in", "ft"),
                   help="DXF: the drawing's length unit when its $INSUNITS is missing or wrong "
                        "(default: $INSUNITS; none is read as metres)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the reflector ring's jitter")
    p.add_argument("--cold-joint-m", type=float, default=0.0,
                   help="where a unit touches one printed before, stop this short of it (a "
                        "joint cast afterwards) so the arm clears it; default 0: every joint "
                        "flush (exact coverage)")
    p.add_argument("--inside-unsurveyed", action="store_true",
                   help="the reflectors inside the outline are not in the survey "
                        "(surveyed: false): the robot learns them online (--refine-map, "
                        "--mapping-lap)")
    p.add_argument("--inside-installed-at", default=None, metavar="STATION",
                   help="the inside reflectors are set up when the robot arrives at STATION "
                        "(installed_at; implies --inside-unsurveyed)")
    p.add_argument("--out", required=True, help="world YAML file to write")
    p.add_argument("--plan-spec", default=None, metavar="SPEC.yaml",
                   help="also write a reflector-layout plan spec for the imported world "
                        "(a band outside the site, the walls' faces inside; for twin "
                        "plan-layout --world OUT --spec SPEC.yaml)")


def run(args: argparse.Namespace) -> int:
    from twin.building.dxf import UNIT_NAMES, DxfOptions, parse_layers
    from twin.building.importer import import_building
    from twin.building.report import site_report
    from twin.building.worldfile import InsideReflectors
    from twin.tools.progress import step_bar

    if not 0.0 <= args.cold_joint_m <= 1.0:
        raise InputError("--cold-joint-m", str(args.cold_joint_m), "a gap of 0 to 1 m")
    dxf = None
    if args.ifc:
        for opt in ("layers", "thickness", "height", "units"):
            if getattr(args, opt) is not None:
                raise InputError(f"--{opt}", args.ifc, "a DXF option: used with --dxf only")
    else:
        if args.storey is not None:
            raise InputError("--storey", args.dxf, "an IFC option: used with --ifc only")
        dxf = DxfOptions(layers=parse_layers(args.layers),
                         units_m=None if args.units is None else UNIT_NAMES[args.units])
        if args.thickness is not None:
            dxf = dxf.with_thickness(args.thickness)
        if args.height is not None:
            dxf = dxf.with_height(args.height)
    if args.plan_spec is not None:
        from twin.tools.outpaths import check_out_file

        check_out_file(args.plan_spec, "--plan-spec")
        if Path(args.plan_spec).absolute() == Path(args.out).absolute():
            raise InputError("--plan-spec", args.plan_spec, "a file other than --out")
    inside = InsideReflectors(surveyed=not (args.inside_unsurveyed
                                            or args.inside_installed_at is not None),
                              installed_at=args.inside_installed_at)
    with step_bar("import", 3) as step:
        res = import_building(args.ifc or args.dxf, args.out, storey=args.storey, dxf=dxf,
                              seed=args.seed, cold_joint_m=args.cold_joint_m,
                              progress=sys.stderr.isatty(), step=step, inside=inside)
    print(site_report(res.site, res.world, Path(args.out)))
    if args.plan_spec is not None:
        from twin.building.layout_spec import house_plan_spec
        from twin.tools.scanfile import write_text_atomic
        from twin.tools.validate import dump_yaml

        spec = house_plan_spec(res.world, Path(args.out), Path(args.plan_spec))
        write_text_atomic(args.plan_spec, dump_yaml(spec, sort_keys=False))
        print(f"wrote {args.plan_spec}: plan the reflectors with twin plan-layout --world "
              f"{args.out} --spec {args.plan_spec} --out DIR")
    return 0
