"""A mission on a site with faults (issue 16 item 2): the world's ``faults:`` schedule is applied
while the robot works, every fault is in the station report and the summary, and the report
says what the robot made of it (the moved reflector excluded by name, the dead scanner silent),
while no station reports ``ok`` with an error above the print tolerance."""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from twin.core.integrity import IntegrityConfig
from twin.mission import MissionConfig, MissionResult
from twin.mission.loop import run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.mission.report import write_mission
from twin.tools.validate import dump_yaml
from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]
FAULTS: list[dict[str, Any]] = [
    {"kind": "spurious_targets", "xy": [[0.3, 1.0]], "at": {"station": "S1"},
     "until": {"station": "S2"}},
    # 0.5 m: far beyond the map error (cm) and the association gate, within the moved-reflector
    # search radius of the localizer (twin/core/localizer.py)
    {"kind": "reflector_moved", "reflector": "l4", "xy": [7.10, 8.30], "at": {"station": "S2"}},
    {"kind": "scanner_dead", "scanner": "scanner_rear_right", "at": {"station": "S3"}},
]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[MissionResult, Path]:
    doc = yaml.safe_load((ROOT / "worlds" / "paper_workshop.yaml").read_text())
    doc["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    doc["scanner"].update({"samples": 1800, "rate_hz": 10})  # quick scans
    doc["faults"] = copy.deepcopy(FAULTS)
    d = tmp_path_factory.mktemp("faults")
    (d / "w.yaml").write_text(dump_yaml(doc, sort_keys=False))
    world = load_world(d / "w.yaml")
    lm = landmark_maps(world, survey_map(world, 1))["optimized"]
    cfg = MissionConfig(fast_print=True, station_order=("S1", "S2", "S3"))
    # with a checkpoint: a mission on a site with faults must be resumable (its fault schedule
    # is part of the checkpoint; a bound-method callback in it made the first save fail)
    (d / "out").mkdir()
    result = run_mission(world, lm, cfg, 1, progress=False, checkpoint_dir=d / "out")
    write_mission(result, d / "out")
    return result, d / "out"


def test_every_fault_is_in_the_summary(run: tuple[MissionResult, Path]) -> None:
    result, out = run
    doc = json.loads((out / "summary.json").read_text())
    starts = [f for f in doc["faults"] if ": start " in f]
    assert len(starts) == len(FAULTS)
    assert any(": end " in f and "spurious" in f for f in doc["faults"])
    assert doc["faults"] == list(result.faults)


def test_station_reports_name_the_faults_and_what_the_robot_did(
        run: tuple[MissionResult, Path]) -> None:
    result, out = run
    by_id = {s.id: s for s in result.stations}
    assert any("spurious" in f for f in by_id["S1"].faults)
    for sid in ("S2", "S3"):  # the moved reflector is named and left out, not used
        assert "l4" in by_id[sid].excluded and "l4" not in by_id[sid].used, sid
    assert by_id["S1"].silent_scanners == () and by_id["S2"].silent_scanners == ()
    assert by_id["S3"].silent_scanners == ("scanner_rear_right",)
    assert any("scanner_rear_right dead" in f for f in by_id["S3"].faults)
    assert any(f.startswith("active:") and "l4" in f for f in by_id["S3"].faults)
    rows = {r["station"]: r for r in csv.DictReader(open(out / "stations.csv"))}
    assert "l4" in rows["S2"]["excluded"].split()
    assert rows["S3"]["silent_scanners"] == "scanner_rear_right"
    assert "dead" in rows["S3"]["faults"]


def test_no_station_is_ok_beyond_the_print_tolerance(run: tuple[MissionResult, Path]) -> None:
    tol = IntegrityConfig().print_tolerance_m
    for s in run[0].stations:
        if s.status == "ok":
            assert s.pos_error_m <= tol, (s.id, s.pos_error_m)


def test_a_mission_with_faults_is_checkpointed(run: tuple[MissionResult, Path]) -> None:
    from twin.mission.checkpoint import load_checkpoint

    resumed = load_checkpoint(run[1])
    assert resumed.faults is not None and resumed.faults.events is resumed.loop
    assert resumed.faults.sim is resumed.plant.sim  # one simulation, shared as in the run
    assert resumed.next_station == ""  # written after the last station
