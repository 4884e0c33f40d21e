"""``twin regress BASE CANDIDATE``: paired verdicts on two ``--runs`` outputs of the same seeds
(:mod:`twin.experiment.regress`). Exit 1 when a figure got worse beyond its interval."""

from __future__ import annotations

import argparse
import json
import math

from twin.errors import InputError

HELP = "compare two --runs outputs of the same seeds draw by draw: better, worse or no change"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("base", help="the reference --runs directory (holds summary.json)")
    p.add_argument("candidate", help="the --runs directory of the change, same --seed/--runs")
    p.add_argument("--metric", default=None,
                   help="comma-separated figures (default all: mean_error_m, max_error_m, "
                   "n_printed, map_error_m, reduction_pct)")
    p.add_argument("--threshold", default="0",
                   help="smallest difference that matters, in display units (mm for errors, "
                   "stations, percentage points): one number for all, or metric=value,... "
                   "(default 0: any difference the interval resolves)")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")


def _metrics(text: str | None) -> tuple[str, ...]:
    from twin.experiment.regress import ALL_METRICS

    if text is None:
        return ALL_METRICS
    out = tuple(t.strip() for t in text.split(",") if t.strip())
    for m in out:
        if m not in ALL_METRICS:
            raise InputError("--metric", m, f"one of {', '.join(ALL_METRICS)}")
    if not out:
        raise InputError("--metric", text, "at least one figure")
    return out


def _number(text: str, key: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v >= 0):
        raise InputError("--threshold", key, f"a number >= 0, got {text!r}")
    return v


def _thresholds(text: str, metrics: tuple[str, ...]) -> dict[str, float]:
    if "=" not in text:
        v = _number(text, text)
        return {m: v for m in metrics}
    out = {}
    for part in (p.strip() for p in text.split(",") if p.strip()):
        name, _, value = (s.strip() for s in part.partition("="))
        if name not in metrics:
            raise InputError("--threshold", name, f"a chosen figure ({', '.join(metrics)})")
        out[name] = _number(value, name)
    return out


def run(args: argparse.Namespace) -> int:
    from twin.experiment.regress import format_comparisons, load_draws, regress

    metrics = _metrics(args.metric)
    thresholds = _thresholds(args.threshold, metrics)
    rows = regress(load_draws(args.base), load_draws(args.candidate), metrics, thresholds)
    worse = [r for r in rows if r.verdict == "worse"]
    if args.json:
        print(json.dumps({"base": args.base, "candidate": args.candidate,
                          "comparisons": [r.as_dict() for r in rows],
                          "worse": len(worse)}, indent=1))
    else:
        print(f"paired by seed: {args.candidate} against {args.base}: 95 % t intervals of "
              "candidate - base and, for errors, of the ratio candidate / base (the verdict's); "
              "lower is better for errors, higher for n_printed and reduction_pct")
        print(format_comparisons(rows))
        print(f"verdict: {len(worse)} figure(s) worse" if worse else
              "verdict: nothing worse beyond its interval")
    return 1 if worse else 0
