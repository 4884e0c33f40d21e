"""Online map refinement recorded and replayed (issue 28, item 3): a refining mission's bag
carries the map as it changes, and ``twin replay --refine-map`` refines the map from the bag
exactly as the robot did (the same code on the same inputs in one process).

Mission: paper world, survey seed 0 (the bad one: 40.6 mm), S1 and S2, fast printing, 720
beams at 10 Hz (the bag tests' reduced site)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from conftest import reduced_paper_site

pytest.importorskip("rosbags")

from twin.cli.main import main  # noqa: E402
from twin.mission import MissionConfig  # noqa: E402
from twin.mission.bag import mission_recorder  # noqa: E402
from twin.mission.loop import mission_world, run_mission  # noqa: E402
from twin.mission.maps import survey_map  # noqa: E402
from twin.ros import conventions as C  # noqa: E402
from twin.ros.bagread import Bag  # noqa: E402
from twin.tools.mapfile import load_map, load_map_file, write_map  # noqa: E402

SEED = 0
STATIONS = ("S1", "S2")


@pytest.fixture(scope="module")
def refined_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, ...]:
    world, _ = reduced_paper_site(SEED)
    d = tmp_path_factory.mktemp("refine_bag")
    mres = survey_map(world, SEED)
    write_map(d / "map.yaml", mres, {r.id: r.diameter_m for r in world.reflectors})
    start = load_map(d / "map.yaml")  # the map as every command loads it
    cfg = MissionConfig(fast_print=True, refine_map=True, station_order=STATIONS)
    rec = mission_recorder(d / "bag", mission_world(world, cfg), cfg)
    res = run_mission(world, start, cfg, SEED, progress=False, observers=[rec],
                      survey=load_map_file(d / "map.yaml").survey())
    return world, d, res


@pytest.mark.numeric
def test_replay_refines_the_map_as_the_robot_did(refined_bag: tuple[Any, ...],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    _, d, res = refined_bag
    out = d / "replay"
    assert main(["replay", str(d / "bag"), "--map", str(d / "map.yaml"), "--refine-map",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "refined map: 2 adoptions" in text
    line = next(t for t in text.splitlines() if t.startswith("largest difference"))
    # the estimates follow the map the robot adopted at the same instants: only rounding
    # could part them (see test_ros_bag.test_replay_reproduces_the_live_estimates)
    assert float(line.split(":")[1].split()[0]) <= 1e-9
    live = res.refinement.landmarks
    replayed = load_map(out / "map_final.yaml")
    assert replayed.ids == live.ids
    np.testing.assert_allclose(replayed.xy_m, live.xy_m, rtol=0, atol=1e-9)
    assert {"map_final.yaml", "map_history.csv", "renders"} <= {p.name for p in out.iterdir()}


def test_the_bag_carries_each_adopted_map(refined_bag: tuple[Any, ...]) -> None:
    """``/reflectors`` once at the start and once per adoption, the last one the robot's final
    station map; a ``map`` event at each adoption."""
    _, d, res = refined_bag
    with Bag(d / "bag") as bag:
        msgs = [m for _, _, m in bag.messages([C.TOPIC_REFLECTORS])]
        events = [e for e in bag.events() if e.kind == "map"]
    assert len(msgs) == 1 + len(STATIONS)
    assert [e.station for e in events] == list(STATIONS)
    last = {m.text: (m.pose.position.x, m.pose.position.y) for m in msgs[-1].markers
            if m.ns == "reflector_ids"}
    t, st, ids, xy = res.refinement.history[-1]
    assert st == STATIONS[-1]
    for rid, p in zip(ids, xy, strict=True):
        np.testing.assert_allclose(last[rid], p, atol=1e-9)
