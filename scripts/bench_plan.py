"""Benchmark the layout planner on the paper world: 100 / 1000 / 5000 candidates.

The candidates: ``plans/paper_gaps.yaml`` (a band outside the plan and the wall gaps), its
region grid spacing chosen so about N candidates survive the keep-out. Per size: time to
build the candidates, ray-cast visibility (every station x every phase, both scanners, three
rays per candidate), the optimizer (integer program + repair + local moves, greedy baseline),
the verification (static sweep of the paper and the planned layout, every station x phase),
and the integer program's bound gap.

    .venv/bin/python scripts/bench_plan.py [--sizes 100,1000,5000] [--no-verify]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from pathlib import Path

from twin.plan.candidates import build_candidates
from twin.plan.optimize import optimize
from twin.plan.pipeline import problem
from twin.plan.spec import load_plan_spec
from twin.plan.spec_types import PlanSpec
from twin.plan.visibility import compute_visibility, eval_poses

ROOT = Path(__file__).resolve().parents[1]


def sized(spec: PlanSpec, n: int) -> PlanSpec:
    """The spec with its region spacing scaled until about n candidates remain."""
    base = spec.regions[0].spacing_m
    have = len(build_candidates(spec).candidates)
    s = base
    for _ in range(4):
        s = s * math.sqrt(have / n)
        sp = dataclasses.replace(spec, regions=tuple(dataclasses.replace(r, spacing_m=s)
                                                     for r in spec.regions))
        have = len(build_candidates(sp).candidates)
        if abs(have - n) < 0.05 * n:
            break
    return sp


def verify_s(spec: PlanSpec, refl: list[tuple[str, float, float]]) -> float:
    from twin.plan.verify import verification_spec
    from twin.sweep.executor import run_sweep
    from twin.sweep.spec import load_spec

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        path = verification_spec(spec.base_world, refl, [], out)
        o = run_sweep(load_spec(path), out / "verify", workers=1, progress=False)
        if o.failed:
            from twin.sweep.store import ResultStore

            with ResultStore.open_existing(out / "verify") as st:
                errs = [r["error"] for r in st.runs() if r["status"] != "ok"]
            raise RuntimeError(f"verification runs failed: {errs[:1]}")
    return time.perf_counter() - t0


def main() -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100,1000,5000")
    ap.add_argument("--no-verify", action="store_true")
    args = ap.parse_args()
    spec = load_plan_spec(ROOT / "plans" / "paper_gaps.yaml")
    req = spec.requirements
    poses = eval_poses(spec.world, req.phases, req.paths, req.path_spacing_m)
    print(f"paper world, {len(poses)} station x phase poses, 2 scanners, 3 rays per candidate "
          "(under load: 2 shared cores)")
    print(f"{'cands':>6}{'build s':>9}{'sim s':>7}{'cast s':>8}{'rays':>10}{'us/ray':>8}"
          f"{'opt s':>8}"
          f"{'verify s':>10}{'n':>4}{'bound':>7}{'gap %':>7}{'greedy':>8}")
    for n in (int(v) for v in args.sizes.split(",")):
        t0 = time.perf_counter()
        sp = sized(spec, n)
        cands = build_candidates(sp)
        t_build = time.perf_counter() - t0
        vis = compute_visibility(sp.world, cands.xy, poses, req.arm_postures)
        res = optimize(problem(sp, cands, vis), sp.optimizer.time_limit_s,
                       sp.optimizer.local_passes, sp.optimizer.seed)
        refl = [(c.id if c.fixed else f"p{j}", c.xy[0], c.xy[1])
                for j, c in enumerate(cands.candidates[i] for i in res.selected)]
        t_ver = float("nan") if args.no_verify else verify_s(sp, refl)
        gap = 100.0 * (res.score.cost - res.ip.lower_bound) / res.score.cost
        print(f"{len(cands.candidates):>6}{t_build:>9.2f}{vis.build_seconds:>7.2f}"
              f"{vis.seconds - vis.build_seconds:>8.2f}{vis.n_rays:>10}"
              f"{1e6 * (vis.seconds - vis.build_seconds) / vis.n_rays:>8.2f}"
              f"{res.seconds:>8.2f}{t_ver:>10.1f}"
              f"{len(res.selected):>4}{res.ip.lower_bound:>7g}{gap:>7.1f}{len(res.greedy):>8}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
