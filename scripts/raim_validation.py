"""Statistical check of the protection level (issue 16, item 1): is the true horizontal error
within the PL, at a miss rate below the stated integrity risk (1e-3 per station,
twin/core/raim.py RaimConfig)?

Static fixes at the paper workshop's stations as the mission takes them (the base at the
station's true pose, the walls of the earlier stations printed, 5 scans per scanner, the EKF
prior from a 1 cm / 0.2 deg error), over map seeds (survey noise) and scan seeds, optimized
map; per case: clean, a decoy 0.3 m beside a reflector in view, a reflector moved 0.6 m.
Prints per case: fixes, ok, the misses (ok and error > PL), error and PL percentiles, the
largest error of a miss and the fixes the mission would print at (ok, PL within the print
tolerance) with an error above that tolerance (a wrong print said to be fine).

    .venv/bin/python scripts/raim_validation.py [--map-seeds 4] [--scan-seeds 3]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
PARK = (60.0, 60.0)


def main(argv: list[str] | None = None) -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    import tempfile

    from twin.core.integrity import IntegrityConfig
    from twin.core.localizer import Localizer
    from twin.mission.config import MissionConfig
    from twin.mission.maps import landmark_maps, survey_map
    from twin.sim.builder import fault_geom_name
    from twin.sim.faults import FaultSchedule
    from twin.sim.simulation import Simulation
    from twin.tools.validate import dump_yaml
    from twin.world import load_world
    from twin.world.localization import localizer_config

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map-seeds", type=int, default=4)
    ap.add_argument("--scan-seeds", type=int, default=3)
    ap.add_argument("--samples", type=int, default=1800)
    ap.add_argument("--first-map-seed", type=int, default=1)
    ap.add_argument("--cases", default="clean,decoy,moved")
    ap.add_argument("--map", choices=("optimized", "initial"), default="optimized")
    ap.add_argument("--joint", action="store_true",
                    help="the fix with the map's joint covariance (LocalizerConfig."
                    "use_map_joint_cov); default: the marginals (the mission's default)")
    a = ap.parse_args(argv)
    doc = yaml.safe_load((ROOT / "worlds" / "paper_workshop.yaml").read_text())
    doc["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    doc["scanner"].update({"samples": a.samples})
    # one decoy pole, placed per station beside the nearest reflector (the "decoy" case),
    # parked far off the site otherwise
    doc["faults"] = [{"kind": "spurious_targets", "xy": [list(PARK)], "at": {"time_s": 0.0}}]
    cfg = MissionConfig()
    rc = cfg.repeat_count
    stats: dict[str, list[tuple[bool, float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "w.yaml"
        p.write_text(dump_yaml(doc, sort_keys=False))
        world = load_world(p)
        stations = world.stations
        for case in a.cases.split(","):
            rows = stats.setdefault(case, [])
            for ms in range(a.first_map_seed, a.first_map_seed + a.map_seeds):
                lm = landmark_maps(world, survey_map(world, ms))[a.map]
                with Simulation(world) as sim:
                    FaultSchedule.of(sim).apply(sim, 0.0, None)  # the decoy shown
                    loc_cfg = localizer_config(world, lm, rc, replace(
                        cfg.estimator.localizer, integrity=IntegrityConfig(raim=True),
                        use_map_joint_cov=a.joint))
                    from twin.robot.estimator import Estimator
                    est = Estimator(lm, sim.extrinsics(), replace(cfg.estimator,
                                                                  localizer=loc_cfg))
                    loc: Localizer = est.localizer
                    for k, st in enumerate(stations):
                        for prev in stations[:k]:
                            sim.walls.set_layers(prev.unit, None)
                        T = np.array([st.xy[0], st.xy[1], st.yaw_rad])
                        sim.set_base_pose(T)
                        if case != "clean":  # the reflector nearest the station
                            d = np.linalg.norm(np.array([r.xy for r in world.reflectors])
                                               - T[:2], axis=1)
                            r = world.reflectors[int(np.argmin(d))]
                            if case == "moved":
                                geoms, dxy = [f"reflector_{r.id}", f"reflector_{r.id}_cap"], \
                                    (0.6, 0.0)
                            else:  # the hidden decoy pole (at the origin) 0.3 m beside r
                                geoms = [fault_geom_name(0, 0)]
                                dxy = (r.xy[0] + 0.3 - PARK[0], r.xy[1] - PARK[1])
                            _shift(sim, geoms, dxy)
                        for ss in range(a.scan_seeds):
                            rng = np.random.default_rng(1000 * ms + 10 * k + ss)
                            scans = [s for _ in range(rc) for s in sim.scan(rng)]
                            P = np.diag([1e-4, 1e-4, np.deg2rad(0.2) ** 2])
                            T0 = T + rng.normal(0, 1, 3) * np.sqrt(np.diag(P))
                            e = loc.localize(scans, prior=(T0, P))
                            if e.status == "lost":
                                continue
                            err = float(np.hypot(e.x - T[0], e.y - T[1]))
                            rows.append((e.status == "ok", err, e.protection_level_m))
                        if case != "clean":
                            _shift(sim, geoms, (-dxy[0], -dxy[1]))
    tol = IntegrityConfig().print_tolerance_m * 1e3
    print(f"{'case':<8}{'fixes':>6}{'ok':>5}{'misses':>7}{'err p50/p99/max mm':>22}"
          f"{'PL p50 mm':>10}{'max err/PL':>11}{'miss err max mm':>16}"
          f"{f'wrong print (> {tol:.0f} mm)':>23}")
    worst = 0
    for case, rows in stats.items():
        ok = [(e, pl) for o, e, pl in rows if o]
        err = np.array([e for e, _ in ok]) * 1e3
        pl = np.array([p for _, p in ok]) * 1e3
        miss = int(np.sum(err > pl))
        worst += miss
        print(f"{case:<8}{len(rows):>6}{len(ok):>5}{miss:>7}"
              f"{np.percentile(err, 50):>8.1f}/{np.percentile(err, 99):.1f}/{err.max():.1f}"
              f"{np.median(pl):>10.1f}{np.max(err / pl):>11.2f}"
              f"{err[err > pl].max(initial=0.0):>16.1f}"
              f"{int(np.sum((pl <= tol) & (err > tol))):>23}")
    return 1 if worst else 0


def _shift(sim: Any, geoms: list[str], dxy: tuple[float, float]) -> None:
    """Move named geoms by ``dxy`` in the simulation and the scan model."""
    import mujoco

    from twin.sim.faults import _refresh

    for m in (sim.model, sim.scan_model):
        for nm in geoms:
            g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, nm)
            if g >= 0:
                m.geom_pos[g, :2] += dxy
    _refresh(sim)


if __name__ == "__main__":
    sys.exit(main())
