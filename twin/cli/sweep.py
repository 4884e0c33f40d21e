"""``twin sweep``: run a parameter sweep over reflector layouts into a results directory."""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.cli.common import check_out_dir
from twin.cli.runs import add_executor_options, check_executor

HELP = "run a sweep spec (static or mission mode) into DIR/results.sqlite, resumable"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", help="sweep spec YAML (e.g. sweeps/paper_layouts.yaml)")
    p.add_argument("--out", required=True, help="results directory (created; rerun to resume)")
    add_executor_options(p)
    p.add_argument("--no-retry-failed", action="store_true",
                   help="on a rerun, keep failed runs as they are instead of retrying them")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from twin.sweep.executor import run_sweep
    from twin.sweep.spec import load_spec

    workers = check_executor(args)
    spec = load_spec(args.spec)  # every error before anything is written
    out = check_out_dir(Path(args.out))
    res = run_sweep(spec, out, workers=workers, backend=args.backend, address=args.address,
                    progress=not args.no_progress, retry_failed=not args.no_retry_failed)
    from twin.sweep.store import ResultStore

    with ResultStore.open_existing(out) as st:
        runs = st.runs()
    n_ok = sum(r["status"] == "ok" for r in runs)
    n_failed = len(runs) - n_ok
    print(f"sweep {spec.name}: {res.total} runs, {res.skipped} already done, {res.done} run now "
          f"({res.failed} failed) in {res.wall_s:.1f} s; stored: {n_ok} ok, {n_failed} failed "
          f"-> {out / 'results.sqlite'}")
    for r in runs:
        if r["status"] != "ok":
            print(f"  failed {r['run_key']} (seed {r['seed']}): {r['error']}")
    return 1 if n_failed else 0
