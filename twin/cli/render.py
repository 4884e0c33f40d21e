"""``twin render``: a still of the robot at a station with reflectors, plan and walls."""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v3 as iio

from twin.cli.common import add_world, check_out_file, parse_printed, world_from
from twin.errors import InputError
from twin.experiment.scene import render_still
from twin.tools.progress import step_bar

HELP = "render the scene headless (OSMesa) to a PNG"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_world(p)
    p.add_argument("--out", required=True, help="output PNG")
    p.add_argument("--station", default=None, help="station id to place the robot at "
                   "(default: the first station)")
    p.add_argument("--printed", default="all", help="none | all | S1,S2,... | U1,...")
    p.add_argument("--camera", default="perspective",
                   help="top | perspective | follow | a camera name of the model")
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=720)
    p.add_argument("--shadows", action="store_true", help="render shadows (slower)")


def run(args: argparse.Namespace) -> int:
    check_out_file(args.out)
    world = world_from(args)
    units = parse_printed(world, args.printed)
    ids = [s.id for s in world.stations]
    sid = args.station or ids[0]
    if sid not in ids:
        raise InputError("--station", sid, f"a station id of the world ({', '.join(ids)})")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise InputError("--width/--height", f"{args.width}x{args.height}", "16..4096 pixels")
    st = world.station(sid)
    with step_bar("render", 3) as step:
        step("building the scene")
        img = render_still(world, units, (st.xy[0], st.xy[1], st.yaw_rad), args.camera,
                           (args.width, args.height), args.shadows, log=step)
        step(f"writing {args.out}")
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(args.out, img)
    print(f"wrote {args.out} ({args.width}x{args.height}, camera {args.camera}, robot at {sid})")
    return 0
