"""``twin plan-layout``: plan a reflector layout from a plan spec, write world + report."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from twin.errors import InputError

HELP = "plan where to put the reflectors (IP + repair), write DIR/world.yaml and report.json"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", default=None,
                   help="base world (default: the spec's base_world; must match it if given)")
    p.add_argument("--spec", required=True, help="plan spec YAML (e.g. plans/paper_gaps.yaml)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="visibility and verification: in this process / local pool, or Ray")
    p.add_argument("--workers", type=int, default=1,
                   help="worker processes / Ray CPUs (default 1: all in this process)")
    p.add_argument("--address", default=None, help="Ray cluster address")
    p.add_argument("--verify", choices=("missions", "static", "none"), default="missions",
                   help="missions (default): reduced missions of the planned and the world's "
                   "layout per survey seed; static: the static sweep of paper / hand-made / "
                   "planned layouts; none: no verification")
    p.add_argument("--no-verify", action="store_true", help="the same as --verify none")
    p.add_argument("--samples", type=int, default=None,
                   help="beams per scan the missions run with: the plan's visibility, "
                   "detector noise and verification missions (default: the world's)")
    p.add_argument("--scan-rate", type=float, default=10.0,
                   help="scan rate while driving of the verification missions (default 10 Hz)")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when the verification missions do not confirm the plan")
    p.add_argument("--order", action="store_true",
                   help="also search the station (build) order that keeps the worst station best")
    p.add_argument("--order-of", default=None, metavar="WORLD",
                   help="only search the station order for the fixed layout of WORLD "
                   "(e.g. the paper world); writes DIR/order.json")
    p.add_argument("--k", type=int, choices=(3, 4), default=None,
                   help="override requirements.k")
    p.add_argument("--one-out", action="store_true", help="override: requirements.one_out true")
    p.add_argument("--verify-seeds", type=int, default=None, metavar="N",
                   help="surveys (seeds 0..N-1) of the verification (default 2 with missions, "
                   "1 static; static with N >= 2 shows the mean error's 95 %% interval)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar over the verification runs")


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from twin.plan.pipeline import RunOptions, plan_layout
    from twin.plan.spec import load_plan_spec
    from twin.sweep.executor import check_backend

    if args.workers < 1:
        raise InputError("--workers", str(args.workers), "a positive number of workers")
    if args.verify_seeds is not None and args.verify_seeds < 1:
        raise InputError("--verify-seeds", str(args.verify_seeds), "a positive number of seeds")
    if args.address and args.backend != "ray":
        raise InputError("--address", args.address, "only with --backend ray")
    check_backend(args.backend)
    if not args.scan_rate > 0:
        raise InputError("--scan-rate", str(args.scan_rate), "a positive rate in Hz")
    spec = load_plan_spec(args.spec)
    if args.samples is not None:  # the world's scanner rules (R2000 limits), one line
        from twin.world.scanners import with_scanner_overrides

        with_scanner_overrides(spec.world, {"samples": args.samples}, {"samples": "--samples"})
    if args.world is not None:
        w = Path(args.world).resolve()
        if not w.is_file():
            raise InputError("--world", args.world, "an existing world file")
        if not os.path.samefile(w, spec.base_world):
            raise InputError("--world", args.world,
                             f"the spec's base_world ({spec.base_world})")
    if args.k is not None or args.one_out:
        req = spec.requirements
        spec = replace(spec, requirements=replace(
            req, k=args.k or req.k, one_out=req.one_out or args.one_out))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(str(out), "--out", "a directory (a file is in the way)")
    out.mkdir(parents=True, exist_ok=True)
    if args.order_of is not None:
        from twin.plan.order import search_order
        from twin.tools.scanfile import write_json_atomic
        from twin.world import load_world

        res = search_order(load_world(args.order_of), spec)
        write_json_atomic(out / "order.json", res)
        print(f"wrote {out / 'order.json'}")
        return 0
    mode = "none" if args.no_verify else args.verify
    seeds = args.verify_seeds or (2 if mode == "missions" else 1)
    report = plan_layout(spec, out, RunOptions(
        args.backend, args.workers, args.address, mode != "none",
        args.order or spec.order_search, not args.no_progress, seeds,
        mode if mode != "none" else "static", args.samples, args.scan_rate, args.strict))
    unverified = report.get("verification", {}).get("verified") is False
    return 0 if report["feasible"] and not (args.strict and unverified) else 1
