"""Online map refinement in the closed loop (issue 28, item 3), reduced mission.

Survey seed 0 is the paper world's worst of 0-7 (the optimized map 40.6 mm off on average).
The robot drives from home to S1-S3 and prints them (fast printing, 720 beams at 10 Hz):
properties, not one trajectory (the loop is chaotic): the refined map is at most a quarter of
the survey's error (the issue's goal; the robot sees every reflector hundreds of times at 5 mm
range noise), the gauge never moves (the design frame), nothing prints out of tolerance, and
the outputs load as a map."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import PAPER_WORLD

from twin.mission.config import MissionConfig
from twin.mission.loop import run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.tools.mapfile import load_map, load_map_file
from twin.tools.refinement import write_refinement
from twin.world import load_world

SEED = 0


@pytest.fixture(scope="module")
def refined(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, ...]:
    world = load_world(PAPER_WORLD)
    world = dataclasses.replace(world, scanner=dataclasses.replace(world.scanner, samples=720,
                                                                   rate_hz=10))
    mres = survey_map(world, SEED)
    start = landmark_maps(world, mres)["optimized"]
    cfg = MissionConfig(fast_print=True, refine_map=True, station_order=("S1", "S2", "S3"))
    res = run_mission(world, start, cfg, SEED, progress=False, survey=mres.survey())
    out = tmp_path_factory.mktemp("refine")
    assert res.refinement is not None
    keys = write_refinement(out, res.refinement, mres, start,
                            {r.id: r.xy for r in world.reflectors})
    return world, mres, start, res, out, keys


def test_the_refined_map_is_a_quarter_of_the_surveys_error(refined) -> None:  # type: ignore[no-untyped-def]
    _, _, start, res, _, keys = refined
    assert keys["map_error_before_m"] > 0.03  # the bad survey (40.6 mm; world truth)
    assert keys["map_error_after_m"] <= 0.25 * keys["map_error_before_m"], keys
    final = res.refinement.landmarks
    assert final.ids == start.ids  # nothing learned on the paper world (every one surveyed)
    g = [start.index(n) for n in ("l1", "l2")]
    np.testing.assert_array_equal(final.xy_m[g], start.xy_m[g])  # the design frame


def test_nothing_prints_out_of_tolerance(refined) -> None:  # type: ignore[no-untyped-def]
    res = refined[3]
    for s in res.stations:
        if s.printed:
            assert s.placement_error_m <= s.print_tolerance_m, s.id
            assert s.pos_error_m <= s.protection_level_m, s.id
    # the map is adopted at every station (the history's snapshots)
    assert [h[1] for h in res.refinement.history] == ["S1", "S2", "S3"]


def test_outputs_load_as_a_map(refined) -> None:  # type: ignore[no-untyped-def]
    _, mres, _, res, out, keys = refined
    lm = load_map(Path(out) / "map_final.yaml")
    np.testing.assert_array_equal(lm.xy_m, res.refinement.landmarks.xy_m)
    assert lm.cov_joint is not None
    np.testing.assert_array_equal(lm.cov_joint, res.refinement.landmarks.cov_joint)
    mf = load_map_file(Path(out) / "map_final.yaml")
    assert mf.measurements == mres.measurements  # the survey it started from
    assert (Path(out) / "renders" / "map_refinement.png").stat().st_size > 10_000
    rows = (Path(out) / "map_history.csv").read_text().splitlines()
    assert len(rows) == 1 + 9 * (3 + 2)  # header, 9 reflectors x (start, S1-S3, end)
    assert keys["learned_reflectors"] == [] and keys["map_updates"] == 3


def test_refinement_needs_the_survey() -> None:
    world = load_world(PAPER_WORLD)
    start = landmark_maps(world, survey_map(world, SEED))["optimized"]
    with pytest.raises(ValueError, match="needs the map's survey"):
        run_mission(world, start, MissionConfig(fast_print=True, refine_map=True), SEED,
                    progress=False)


def test_run_and_compare_refine_map_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    """``twin run --refine-map`` writes the refined map beside the mission's files, loadable
    by every command, and its figures in summary.json; ``twin compare --refine-map`` does so
    for both maps. Survey seed 0 (40.6 mm off), S1 and S2, reduced."""
    import json

    from twin.cli.main import main

    common = ["--world", str(PAPER_WORLD), "--fast", "--samples", "720", "--scan-rate", "10",
              "--stations", "S1,S2", "--no-progress", "--refine-map"]
    assert main(["map", "--world", str(PAPER_WORLD), "--seed", str(SEED),
                 "--out", str(tmp_path / "map.yaml")]) == 0
    out = tmp_path / "run"
    assert main(["run", *common, "--map", str(tmp_path / "map.yaml"), "--seed", str(SEED),
                 "--out", str(out)]) == 0
    assert "map_final.yaml" in capsys.readouterr().out
    doc = json.loads((out / "summary.json").read_text())
    assert doc["map_error_after_m"] <= 0.25 * doc["map_error_before_m"], doc
    assert doc["learned_reflectors"] == [] and doc["map_updates"] == 2
    lm = load_map(out / "map_final.yaml")
    assert lm.cov_joint is not None and len(lm) == 9
    cmp = tmp_path / "cmp"
    assert main(["compare", *common, "--seed", str(SEED), "--no-plots", "--out", str(cmp)]) == 0
    top = json.loads((cmp / "summary.json").read_text())
    for name in ("initial", "optimized"):
        d = json.loads((cmp / name / "summary.json").read_text())
        assert d["map_error_after_m"] < d["map_error_before_m"], (name, d)
        assert (cmp / name / "map_final.yaml").is_file()
        # the compare's figure (and so --runs and regress) is the map the mission ended with
        np.testing.assert_allclose(top[name]["map_error_m"], d["map_error_after_m"], rtol=1e-12)


def test_the_mapping_lap_refines_the_map_before_the_first_print() -> None:
    """``mapping_lap``: the robot drives S1-S3 once before printing; the map it measures S1 with
    is already the refined one (at most a quarter of the survey's error, the issue's goal: the
    lap sees every reflector hundreds of times at 5 mm), the lap's stops are no station of the
    result, and nothing prints out of tolerance or above its protection level."""
    world = load_world(PAPER_WORLD)
    world = dataclasses.replace(world, scanner=dataclasses.replace(world.scanner, samples=720,
                                                                   rate_hz=10))
    mres = survey_map(world, SEED)
    start = landmark_maps(world, mres)["optimized"]
    truth = np.array([r.xy for r in world.reflectors], float)
    before = float(np.mean(np.hypot(*(start.xy_m - truth).T)))
    cfg = MissionConfig(fast_print=True, refine_map=True, mapping_lap=True,
                        station_order=("S1", "S2", "S3"))
    res = run_mission(world, start, cfg, SEED, progress=False, survey=mres.survey())
    assert [s.id for s in res.stations] == ["S1", "S2", "S3"]
    tags = [h[1] for h in res.refinement.history]
    assert tags[-3:] == ["S1", "S2", "S3"] and set(tags[:-3]) == {"lap"} and len(tags) >= 6
    at_s1 = res.refinement.history[-3][3]
    assert float(np.mean(np.hypot(*(at_s1 - truth).T))) <= 0.25 * before
    for s in res.stations:
        if s.printed:
            assert s.placement_error_m <= s.print_tolerance_m, s.id
            assert s.pos_error_m <= s.protection_level_m, s.id


def test_the_mapping_lap_needs_refinement() -> None:
    with pytest.raises(ValueError, match="mapping_lap needs refine_map"):
        MissionConfig(mapping_lap=True)


def test_run_mapping_lap_cli(tmp_path: Path) -> None:
    """``twin run --mapping-lap`` implies the refinement: the refined map is written and the
    map is adopted at the lap's stops before S1 (map_history.csv's station column)."""
    import csv
    import json

    from twin.cli.main import main

    assert main(["map", "--world", str(PAPER_WORLD), "--seed", str(SEED),
                 "--out", str(tmp_path / "map.yaml")]) == 0
    out = tmp_path / "run"
    assert main(["run", "--world", str(PAPER_WORLD), "--map", str(tmp_path / "map.yaml"),
                 "--fast", "--samples", "720", "--scan-rate", "10", "--stations", "S1",
                 "--no-progress", "--mapping-lap", "--seed", str(SEED), "--out", str(out)]) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["map_error_after_m"] <= 0.25 * doc["map_error_before_m"], doc
    with (out / "map_history.csv").open() as f:
        tags = [r["station"] for r in csv.DictReader(f)]
    assert "lap" in tags and tags.index("lap") < tags.index("S1")
