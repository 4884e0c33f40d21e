"""Headings: ``yaw_deg: auto`` and a mission turning on the spot beside a printed wall."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from conftest import mutated_paper_world, print_anyway

from twin.mission import MissionConfig
from twin.mission.loop import run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "worlds" / "paper_workshop.yaml"


def _world(tmp_path: Path, mutate) -> Path:
    return mutated_paper_world(tmp_path, mutate)


def _old_u4_auto(d: dict) -> None:
    """U4 as first laid out (behind the arm at 90 deg, across A1's stop), S4 on auto."""
    d["units"][3] = {"id": "U4", "type": "straight", "start": [3.2, 1.49], "end": [5.6, 1.49]}
    d["stations"][3]["yaw_deg"] = "auto"


def test_auto_heading_keeps_the_old_heading_when_it_works(tmp_path: Path) -> None:
    def all_auto(d: dict) -> None:
        for s in d["stations"]:
            s["yaw_deg"] = "auto"
    w = load_world(_world(tmp_path, all_auto))
    assert [s.yaw_rad for s in w.stations] == [s.yaw_rad for s in load_world(PAPER).stations]


def test_auto_heading_turns_a_station_the_arm_cannot_print_from(tmp_path: Path) -> None:
    """At 90 deg the old U4 crosses A1's stop (the loader rejects it); auto turns S4 round."""
    w = load_world(_world(tmp_path, _old_u4_auto))
    assert math.isclose(math.degrees(w.station("S4").yaw_rad) % 360.0, 270.0, abs_tol=1e-9)


def test_turn_beside_a_printed_wall_is_planned_around(tmp_path: Path) -> None:
    """From home (heading 90 deg, U1 printed 0.94 m west of its centre) to S4 at 270 deg:
    turning at home would sweep the footprint's 1.39 m half diagonal into U1. The robot
    turns where the swept footprint is free: no collision tick, no timeout, U4 printed."""
    w = load_world(_world(tmp_path, _old_u4_auto))
    w = dataclasses.replace(w, scanner=dataclasses.replace(w.scanner, samples=720, rate_hz=10))
    lmap = landmark_maps(w, survey_map(w, 1))["optimized"]
    cfg = print_anyway(MissionConfig(fast_print=True, station_order=("S4",),
                                     preprinted_units=("U1",), layers=4))
    r = run_mission(w, lmap, cfg, 1, progress=False)
    st = r.stations[0]
    assert st.printed, st.skip_reason
    assert r.n_collisions == 0 and st.n_collision_ticks == 0
    assert st.n_arm_contact_ticks == 0
