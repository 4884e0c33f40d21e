"""The mission never drives on an initial fix it cannot bound (issue 27 item 4).

Six of the paper's nine reflectors taken away before the start and a retro-reflective target
0.2 m beside l3: which of the two is the reflector no fault mode of three reflectors can tell,
the global fix at home has no protection level, and the mission stops there with the reason
instead of driving the site on a pose nobody vouches for (the FZK-Haus with its inside
reflectors unsurveyed at 720 beams matched two ring reflectors 13 m off and drove off site)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from conftest import mutated_paper_world

from twin.mission.config import MissionConfig
from twin.mission.loop import MissionFailed, run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.world import load_world


def test_no_bounded_initial_fix_stops_the_mission(tmp_path: Path) -> None:
    def strip(doc: dict[str, Any]) -> None:
        doc["faults"] = [{"kind": "reflector_removed", "reflector": f"l{k}",
                          "at": {"time_s": 0.0}} for k in range(4, 10)] + [
            {"kind": "spurious_targets", "xy": [[6.249, 1.335]], "at": {"time_s": 0.0}}]

    world = load_world(mutated_paper_world(tmp_path, strip))
    lm = landmark_maps(world, survey_map(world, 1))["optimized"]
    cfg = MissionConfig(fast_print=True, samples=720, station_order=("S1",))
    with pytest.raises(MissionFailed, match="no bounded initial fix") as info:
        run_mission(world, lm, cfg, 1, progress=False)
    assert not info.value.result.stations  # nothing measured, nothing printed
