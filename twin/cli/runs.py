"""``--runs N`` of ``twin compare`` and ``twin run``: N draws (seeds S..S+N-1) through the sweep
executor into DIR/run_<i>/, their spread in DIR/summary.json (:mod:`twin.experiment`)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from twin.errors import InputError


def add_executor_options(p: argparse.ArgumentParser, what: str = "") -> None:
    """--workers, --backend, --address of the sweep executor (``what``: "with --runs: ")."""
    p.add_argument("--workers", type=int, default=None,
                   help=f"{what}worker processes / Ray CPUs (default: os.cpu_count())")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help=f"{what}local process pool (default) or Ray")
    p.add_argument("--address", default=None,
                   help=f"{what}Ray cluster address (default: start a local Ray instance)")


def check_executor(args: argparse.Namespace) -> int:
    """The worker count of valid executor options (fails before anything is written)."""
    from twin.sweep.executor import check_backend

    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise InputError("--workers", str(workers), "a positive number of workers")
    if args.address and args.backend != "ray":
        raise InputError("--address", args.address, "only with --backend ray")
    check_backend(args.backend)
    return int(workers)


def add_runs_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=None, metavar="N",
                   help="N independent draws (draw i: seed S+i for survey, noise and robot) "
                   "into OUT/run_<i>/ and their spread (mean, 95 %% t interval) in "
                   "OUT/summary.json; resumable: rerun the same command after a kill")
    add_executor_options(p, "with --runs: ")


def check_runs(args: argparse.Namespace) -> int:
    """The worker count of a valid ``--runs`` call (every check before anything is written)."""
    if args.runs < 1:
        raise InputError("--runs", str(args.runs), "a positive number of draws")
    for opt, on in (("--video", args.video), ("--bag", args.bag is not None),
                    ("--resume", getattr(args, "resume", None) is not None)):
        if on:
            raise InputError(opt, "--runs", f"{opt} without --runs (a draw writes no video, "
                             "no bag; rerun the --runs command to resume)")
    return check_executor(args)


def run_draws_command(args: argparse.Namespace, kind: str, workers: int) -> int:
    """Plan, run (or resume), summarize and plot the draws; 1 when a draw failed."""
    from twin.cli.common import output_dir
    from twin.experiment.draws import plan_draws, run_draws
    from twin.experiment.summary import format_summary, summarize_draws
    from twin.tools.scanfile import write_json_atomic

    plan = plan_draws(kind, vars(args))
    with output_dir(Path(args.out)) as out:
        done = run_draws(plan, workers=workers, backend=args.backend, address=args.address,
                         progress=not args.no_progress)
    summary = summarize_draws(plan, done.failed)
    write_json_atomic(out / "summary.json", summary.as_dict())
    print(f"{done.total} draws ({done.skipped} already done) in {done.wall_s:.1f} s")
    print(format_summary(summary))
    for seed, err in zip(done.failed, done.errors, strict=True):
        print(f"  failed draw seed {seed}: {err}")
    if getattr(args, "plots", True):
        from twin.experiment.plots import make_draw_plots

        for p in make_draw_plots(plan, summary):
            print(f"plot: {p}")
    print(f"wrote {out}/run_<i>/ (i = 0..{done.total - 1}), summary.json")
    return 1 if summary.failed else 0
