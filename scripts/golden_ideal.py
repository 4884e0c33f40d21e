"""Regenerate the ideal preset's golden files under tests/data (scan digests, static station
errors). Run it only for a deliberate change of the ideal scanner or localizer, and say why in
the commit: ``tests/test_imperfect_scan.py`` and ``tests/test_budget.py`` hold the ideal preset
to these files bit for bit, so that no imperfection term leaks into the ideal path.

    .venv/bin/python scripts/golden_ideal.py
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from twin.budget import station_errors
from twin.core.scan import Scan
from twin.sim.simulation import Simulation
from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
SCAN_CASES = (("S1", 0), ("S7", None), ("S13", 0))  # (station, walls printed: 0 none, None all)
SCAN_SEED = 11


def scan_digest(s: Scan) -> str:
    """SHA-256 of the scan's wire-format fields: whole-millimetre ranges, integer amplitudes
    and the flags. Those bits cannot depend on the host (its float kernels differ in the last
    bits, ~1e-16 relative, and a value would have to lie that close to a rounding edge);
    ``pose_world`` (MuJoCo's kinematics, unrounded) is checked by geometry in the test."""
    h = hashlib.sha256()
    for a in (s.ranges_m, s.intensity, s.flag, s.self_hit):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def ideal_scan_digests(world) -> dict[str, str]:  # type: ignore[no-untyped-def]
    got = {}
    with Simulation(world, threads=False) as sim:
        for sid, printed in SCAN_CASES:
            st = world.station(sid)
            sim.set_base_pose((*st.xy, st.yaw_rad))
            sim.walls.set_all(printed)
            for s in sim.scan(np.random.default_rng(SCAN_SEED)):
                got[f"{sid}/{s.scanner}"] = scan_digest(s)
    return got


def main() -> None:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    world = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    (DATA / "ideal_scan_sha256.json").write_text(
        json.dumps(ideal_scan_digests(world), indent=1) + "\n")
    e = station_errors(world, seed=1)
    errs = {sid: (float(v) if ok else None)
            for sid, v, ok in zip(e.station, e.pos_error_m, e.estimated, strict=True)}
    (DATA / "ideal_static_errors_seed1.json").write_text(json.dumps(errs, indent=1) + "\n")
    print(f"wrote {DATA}/ideal_scan_sha256.json, ideal_static_errors_seed1.json")


if __name__ == "__main__":
    main()
