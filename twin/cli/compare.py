"""``twin compare``: the paper's result, the same mission with the original and the optimized map.

Builds the map (survey simulation from the world's truth, initial map Eqs. 2-3, optimized map),
writes DIR/map.yaml, runs the mission once per map on the same seed (identical noise streams),
writes DIR/initial/, DIR/optimized/ and DIR/summary.json and prints a Table 3-like table
(the experiment itself: :func:`twin.experiment.compare.run_compare`). ``--runs N``: N draws
of it, seeds S..S+N-1, under DIR/run_<i>/ and their spread in DIR/summary.json
(:mod:`twin.cli.runs`).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from twin.cli.common import output_dir
from twin.cli.run import add_mission_options
from twin.cli.runs import add_runs_options, check_runs, run_draws_command
from twin.errors import InputError
from twin.experiment.mission import (
    MissionOptions,
    load_world_checked,
    mission_config,
    run_map_mission,
)

if TYPE_CHECKING:
    from twin.core.landmarks import LandmarkMap
    from twin.core.mapping import MapResult
    from twin.mission.config import MissionConfig
    from twin.mission.results import MissionResult, StationResult
    from twin.world import World

HELP = "build the map, run the mission with the initial and the optimized map, compare"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_mission_options(parser)
    parser.add_argument("--survey-sigma", type=float, default=None, metavar="S",
                        help="survey distance noise sigma in metres (default: the world's)")
    parser.add_argument("--plots", action=argparse.BooleanOptionalAction, default=True,
                        help="matplotlib figures under DIR/renders")
    add_runs_options(parser)


def table3(res: dict[str, MissionResult]) -> str:
    """Table 3 of the paper: station coordinates with each map and the truth."""
    ini, opt = res["initial"], res["optimized"]
    lines = [f"{'station':<8}{'x orig':>9}{'y orig':>9}{'x opt':>9}{'y opt':>9}{'x true':>9}"
             f"{'y true':>9}{'err orig':>10}{'err opt':>9}",
             f"{'':<8}{'[m]':>9}{'[m]':>9}{'[m]':>9}{'[m]':>9}{'[m]':>9}{'[m]':>9}"
             f"{'[mm]':>10}{'[mm]':>9}"]

    def flag(s: StationResult) -> str:
        return "" if s.printed else "*"

    def xy(s: StationResult) -> str:  # a lost estimate is the prior echoed, not a pose
        return f"{s.est[0]:>9.4f}{s.est[1]:>9.4f}" if s.measured else f"{'-':>9}{'-':>9}"

    for a, b in zip(ini.stations, opt.stations, strict=True):
        lines.append(f"{a.id:<8}{xy(a)}{xy(b)}"
                     f"{b.truth[0]:>9.4f}{b.truth[1]:>9.4f}"
                     f"{a.pos_error_m * 1e3:>9.1f}{flag(a):1}"
                     f"{b.pos_error_m * 1e3:>8.1f}{flag(b):1}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.survey_sigma is not None and not (math.isfinite(args.survey_sigma)
                                              and args.survey_sigma > 0):
        raise InputError("--survey-sigma", "S", f"a distance sigma > 0 m, got {args.survey_sigma}")
    workers = check_runs(args) if args.runs is not None else 0
    opts = MissionOptions.of(vars(args))
    world = load_world_checked(opts)
    cfg = mission_config(opts, world)
    if args.runs is not None:
        return run_draws_command(args, "compare", workers)
    bags = {n: Path(args.bag) / n if args.bag else None for n in ("initial", "optimized")}
    for b in bags.values():
        if b is not None and b.exists():
            raise InputError("--bag", str(b), "a directory that does not exist yet")
    with output_dir(Path(args.out)) as out:
        return _compare(args, opts, world, cfg, out, bags)


def _compare(args: argparse.Namespace, opts: MissionOptions, world: World, cfg: MissionConfig,
             out: Path, bags: dict[str, Path | None]) -> int:
    from twin.experiment.compare import run_compare

    def run_map(name: str, landmarks: LandmarkMap, map_out: Path, base: MapResult
                ) -> MissionResult:
        return run_map_mission(opts, world, landmarks, cfg, map_out, name,
                               video=name == "optimized", bag=bags[name], log=print, base=base)

    res = run_compare(world, args.seed, args.survey_sigma, out, run_map, log=print)
    print(table3(res.missions))
    print("* = skipped (not printed)")
    for name, s in (("initial", res.initial), ("optimized", res.optimized)):
        print(f"{name:>9}: mean {_mm(s.mean_error_m)} mm, RMS {_mm(s.rms_error_m)}"
              f" mm, max {_mm(s.max_error_m)} mm; printed {s.n_printed}, "
              f"skipped {s.n_skipped}, print failed {s.n_print_failed}")
    if res.reduction_pct is not None:
        print(f"mean station error reduced by {res.reduction_pct:.1f} % with the optimized map "
              "(paper: 21 %)")
    if args.plots:
        from twin.mission.plots import make_plots

        for p in make_plots(out, world):
            print(f"plot: {p}")
    print(f"wrote {out}/map.yaml, initial/, optimized/, summary.json")
    return 0


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.1f}"
