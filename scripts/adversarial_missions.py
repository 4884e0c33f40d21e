"""Adversarial missions (issue 16, how it is checked): worlds NOT in the repo, written to a
temporary directory from the paper workshop with faults the repo's tests do not use (decoys
beside real reflectors, a reflector moved and one removed, a scanner dead), run as reduced
missions (fast printing, small scans, one layer). Prints one row per station and checks:

* no wall printed with a placement error above the station's print tolerance (DIN 18202) while
  the station says ok;
* the moved / removed reflector and the dead scanner are named in the report;
* no crash (a failed mission is a row with its reason).

    .venv/bin/python scripts/adversarial_missions.py [--seed 3] [--stations S1,...,S6]
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]

CASES: dict[str, list[dict[str, Any]]] = {
    # poles with reflective tape 0.25-0.35 m beside three reflectors, the whole mission
    "decoys": [{"kind": "spurious_targets", "xy": [[0.25, 0.20], [6.55, 1.30], [-0.70, 2.60]],
                "at": {"time_s": 0.0}}],
    # a forklift knocks l9 0.7 m away at S2; l2 is taken away at S3
    "moved_removed": [
        {"kind": "reflector_moved", "reflector": "l9", "xy": [-1.80, 2.50],
         "at": {"station": "S2"}},
        {"kind": "reflector_removed", "reflector": "l2", "at": {"station": "S3"}}],
    # the front-left scanner's cable is pulled at S2, and a decoy stands beside l1
    "dead_scanner": [
        {"kind": "scanner_dead", "scanner": "scanner_front_left", "at": {"station": "S2"}},
        {"kind": "spurious_targets", "xy": [[0.30, -0.20]], "at": {"time_s": 0.0}}],
}
NAMED = {"moved_removed": ("l9", "l2"), "dead_scanner": ("scanner_front_left",)}


def make_world(d: Path, faults: list[dict[str, Any]]) -> Path:
    from twin.tools.validate import dump_yaml

    doc = yaml.safe_load((ROOT / "worlds" / "paper_workshop.yaml").read_text())
    doc["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    doc["scanner"].update({"samples": 1800, "rate_hz": 10})
    doc["faults"] = copy.deepcopy(faults)
    p = d / "world.yaml"
    p.write_text(dump_yaml(doc, sort_keys=False))
    return p


def main(argv: list[str] | None = None) -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    from twin.mission import MissionConfig
    from twin.mission.loop import MissionFailed, run_mission
    from twin.mission.maps import landmark_maps, survey_map
    from twin.world import load_world

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--stations", default="S1,S2,S3,S4,S5,S6")
    ap.add_argument("--cases", default=",".join(CASES))
    a = ap.parse_args(argv)
    bad = 0
    print(f"{'case':<14}{'st':<5}{'status':<10}{'printed':<8}{'err mm':>7}{'PL mm':>7}"
          f"{'place mm':>9}  named")
    with tempfile.TemporaryDirectory() as tmp:
        for case in a.cases.split(","):
            d = Path(tmp) / case
            d.mkdir()
            world = load_world(make_world(d, CASES[case]))
            lm = landmark_maps(world, survey_map(world, a.seed))["optimized"]
            cfg = MissionConfig(fast_print=True, layers=1, station_order=tuple(
                a.stations.split(",")))
            try:
                res = run_mission(world, lm, cfg, a.seed, progress=False)
            except MissionFailed as exc:
                print(f"{case:<14}FAILED: {exc.reason}")
                bad += 1
                res = exc.result
            text = ""
            for s in res.stations:
                named = "; ".join((*s.monitor, *(f"excluded {e}" for e in s.excluded),
                                   *(f"silent {x}" for x in s.silent_scanners)))
                text += named + " "
                wrong = (s.printed and s.status == "ok"
                         and s.placement_error_m > s.print_tolerance_m)
                bad += wrong
                print(f"{case:<14}{s.id:<5}{s.status:<10}{'yes' if s.printed else 'no':<8}"
                      f"{s.pos_error_m * 1e3:>7.1f}{s.protection_level_m * 1e3:>7.1f}"
                      f"{s.placement_error_m * 1e3:>9.1f}  {named}"
                      + ("  <-- PRINTED OK ABOVE TOLERANCE" if wrong else ""))
            for name in NAMED.get(case, ()):
                if name not in text:
                    print(f"{case:<14}NOT NAMED: {name}")
                    bad += 1
    print("all checks passed" if not bad else f"{bad} check(s) failed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
