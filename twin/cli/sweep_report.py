"""``twin sweep-report``: rank a sweep's layouts and write its plots (needs only DIR)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "rank the layouts of a sweep directory and write plots under DIR/plots"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", help="sweep directory (the --out of `twin sweep`)")
    p.add_argument("--no-plots", action="store_true", help="print the table only")


def run(args: argparse.Namespace) -> int:
    from twin.sweep.report import format_table, load, summarize, weakest_stations
    from twin.sweep.report_plots import write_plots

    out = Path(args.dir)
    data = load(out)
    points = summarize(data)
    spec = json.loads(data.meta.get("spec_canonical", "{}"))
    n_failed = sum(r["status"] != "ok" for r in data.runs)
    print(f"sweep {spec.get('name', '?')} ({spec.get('mode', '?')} mode, map "
          f"{spec.get('map_source', '?')}, phases {spec.get('phases', '?')}): {len(points)} "
          f"points, {len(data.runs)} runs ({n_failed} failed), {len(data.rows)} station rows")
    if not points:
        print("no results yet")
        return 0
    print(format_table(points))
    best = points[0]
    print(f"best (rank 1 by the criterion above): {best.label}; weakest stations (visible "
          f"first -> last phase): {weakest_stations(best)}")
    base = next((p for p in points if p.is_base_layout), None)
    if base is not None and base is not best:
        print(f"base: {base.label}; weakest stations: {weakest_stations(base)}")
    for r in data.runs:
        if r["status"] != "ok":
            print(f"failed run {r['run_key']} (seed {r['seed']}): {r['error']}")
    if not args.no_plots:
        paths = write_plots(data, points, out / "plots")
        print(f"wrote {len(paths)} plots under {out / 'plots'}")
    return 0
