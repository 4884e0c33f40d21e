"""``twin map``: simulate the reflector survey of a world, build and optimize its map."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

import numpy as np

from twin.cli.common import check_out_file, seed
from twin.core.mapping import MapResult
from twin.errors import InputError
from twin.experiment.survey import world_map

if TYPE_CHECKING:
    from twin.world import World

HELP = "survey a world's reflectors, build the map (Eqs. 2-13) and write map.yaml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", required=True, help="world YAML file")
    parser.add_argument("--survey-sigma", type=float, default=None, metavar="S",
                        help="distance noise sigma in metres (default: the world's survey.sigma_m)")
    parser.add_argument("--seed", type=seed, default=0, help="survey noise seed (default 0)")
    parser.add_argument("--robust", action="store_true",
                        help="Huber loss, flag blunders (|normalized residual| > 4), re-solve")
    parser.add_argument("--out", required=True, help="map file to write (YAML)")


def _load_world(path: str) -> World:
    from twin.world import load_world  # lazy: keeps `twin --help` fast

    return load_world(path)


def table(result: MapResult, truth_xy_m: np.ndarray) -> str:
    """Table 2 of the paper, plus each map's error against the ground truth (mm)."""
    e0 = np.hypot(*(result.initial_xy_m - truth_xy_m).T) * 1e3
    e1 = np.hypot(*(result.optimized_xy_m - truth_xy_m).T) * 1e3
    lines = [f"{'reflector':<10}{'x init':>10}{'y init':>10}{'x opt':>10}{'y opt':>10}"
             f"{'err init':>10}{'err opt':>10}{'sd opt':>9}",
             f"{'':<10}{'[m]':>10}{'[m]':>10}{'[m]':>10}{'[m]':>10}"
             f"{'[mm]':>10}{'[mm]':>10}{'[mm]':>9}"]
    free = [i for i, r in enumerate(result.ids) if r not in result.gauge]
    for i, rid in enumerate(result.ids):
        (x0, y0), (x1, y1) = result.initial_xy_m[i], result.optimized_xy_m[i]
        sd = math.sqrt(max(float(np.trace(result.cov_xy[i])), 0.0)) * 1e3
        lines.append(f"{rid:<10}{x0:>10.4f}{y0:>10.4f}{x1:>10.4f}{y1:>10.4f}"
                     f"{e0[i]:>10.1f}{e1[i]:>10.1f}{sd:>9.1f}")
    lines.append(f"mean error of the {len(free)} surveyed reflectors: initial "
                 f"{e0[free].mean():.1f} mm, optimized {e1[free].mean():.1f} mm")
    lines.append(f"solver: {result.method}, loss {result.loss}, {result.iterations} iterations, "
                 f"residual RMS {result.rms_m * 1e3:.2f} mm over {len(result.measurements)} "
                 "distances")
    for m in result.blunders:
        lines.append(f"blunder: {m.a}-{m.b} measured {m.distance_m:.4f} m (left out)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from twin.tools.mapfile import write_map

    if args.survey_sigma is not None and not (math.isfinite(args.survey_sigma)
                                              and args.survey_sigma > 0):
        raise InputError("--survey-sigma", "S", f"a distance sigma > 0 m, got {args.survey_sigma}")
    out = check_out_file(args.out, parent_must_exist=True)
    world = _load_world(args.world)
    result, truth = world_map(world, args.seed, args.survey_sigma, args.robust)
    write_map(out, result, {r.id: r.diameter_m for r in world.reflectors})
    print(table(result, truth))
    print(f"wrote {out}")
    return 0
