"""The static verification of a planned layout (``--verify static``): the static sweep of the
paper's, the hand-made and the planned layouts at every station and phase, and the real
matcher on the planned layout's visible sets (twin/plan/verify.py has the pieces)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.matching import MatchingConfig
from twin.plan import report as plots
from twin.plan.options import RunOptions
from twin.plan.spec_types import PlanSpec
from twin.plan.verify import (
    PLANNED,
    best_hand,
    hand_layouts,
    relocalization_check,
    verdicts,
    verification_heading,
    verification_spec,
)


def matching_cfg(spec: PlanSpec) -> MatchingConfig | None:
    r = spec.requirements
    return MatchingConfig(side_tol_m=r.side_tol_m, angle_tol_rad=r.angle_tol_rad) \
        if r.matching else None


def verify_static(spec: PlanSpec, out: Path, refl: list[tuple[str, float, float]],
                  opts: RunOptions, log: Callable[[str], None]) -> dict[str, Any]:
    from twin.sweep.executor import run_sweep
    from twin.sweep.spec import load_spec

    t0 = time.perf_counter()
    vpath = verification_spec(spec.base_world, refl, hand_layouts(spec.compare), out,
                              tuple(range(max(1, opts.verify_seeds))), spec.requirements.phases)
    vspec = load_spec(vpath)
    done = run_sweep(vspec, out / "verify", workers=max(1, opts.workers), backend=opts.backend,
                     address=opts.address, progress=opts.progress)
    if done.failed:
        from twin.sweep.store import ResultStore

        with ResultStore.open_existing(out / "verify") as st:
            errs = [r["error"] for r in st.runs() if r["status"] != "ok"]
        raise RuntimeError(f"verification sweep: {done.failed} run(s) failed: {errs[0]}")
    vs = verdicts(out / "verify")
    by = {v.name: v for v in vs}
    hand = best_hand(vs)
    rows = [by["paper"].as_dict()] + ([hand.as_dict()] if hand else []) + [by[PLANNED].as_dict()]
    if hand:
        rows[1]["name"] = f"{hand.name} (best hand)"
    log(verification_heading(max(1, opts.verify_seeds)))
    log(plots.comparison_table(rows))
    grid, reloc = _planned_rows(out, spec, refl)
    log(f"global relocalization (real matcher, true visible centres): {reloc['n_poses']} "
        f"station/phase rows: {reloc['n_ok']} ok, {reloc['n_ambiguous']} ambiguous, "
        f"{reloc['n_wrong']} wrong, {reloc['n_none']} none; static sweep ambiguous rows: "
        f"{by[PLANNED].rows_ambiguous}")
    return {"layouts": rows, "best_hand": hand.name if hand else None,
            "relocalization": reloc, "planned_visible_grid": grid.tolist(),
            "seconds": time.perf_counter() - t0}


def _planned_rows(out: Path, spec: PlanSpec, refl: list[tuple[str, float, float]]
                  ) -> tuple[np.ndarray, dict[str, int]]:
    """The planned layout's static rows: visible grid, and the matcher on the visible sets."""
    from twin.sweep.report import load

    data = load(out / "verify")
    keys = {r["run_key"] for r in data.runs
            if json.loads(r["params_json"])["layout"]["name"] == PLANNED}
    rows = [r for r in data.rows if r["run_key"] in keys]
    st_ids = [s.id for s in spec.world.stations]
    idx = {s: i for i, s in enumerate(st_ids)}
    grid = np.full((len(st_ids), len(st_ids)), np.nan)
    ids = [r[0] for r in refl]
    xy = np.array([[r[1], r[2]] for r in refl], float)
    poses, masks = [], []
    for r in rows:
        grid[idx[r["station"]], r["phase"]] = r["n_visible"]
        s = spec.world.station(r["station"])
        poses.append((s.xy[0], s.xy[1], s.yaw_rad))
        seen = set((r["visible_ids"] or "").split(","))
        masks.append([i in seen for i in ids])
    chk = relocalization_check(xy, np.array(poses, float).reshape(-1, 3),
                               np.array(masks, bool).reshape(-1, len(ids)), matching_cfg(spec))
    return grid, dict(chk.__dict__)
