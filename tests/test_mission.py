"""Closed-loop mission regression tests (reduced setting for CI: 720 beams at 10 Hz, fast print).

Every bound follows from a reason, never from one run's figures (measured values, seed 1 on
the locked install, are quoted only for orientation):
- a station estimate that is ``ok`` is a weighted least-squares fit on >= 3 map reflectors, so
  the map's errors move it by at most about the largest reflector error of that map (a common
  shift moves it by exactly that much; independent errors partly cancel) plus its own
  measurement noise (3 x the reported sigma);
- the mean station error is at most the map's mean reflector error (same reason, averaged);
- the paper's result: the optimized map reduces the mean station error by >= 21 %;
- printing follows the arrival contract (``StationPolicy``): every ``ok`` station is printed
  (offsets after the re-approaches are far inside the reach-derived limits) and only ``ok``
  stations are;
- printing follows the protection level (issue 16): a station prints exactly when its
  estimate is ``ok``, which needs the RAIM protection level within the print tolerance, and a
  printed station's true error is within that bound. (Before RAIM a visibility count decided
  which stations must print; with the map's joint covariance the bound depends on where the
  survey is uncertain, not on a count: see the report of issue 16.)
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from twin.core.landmarks import LandmarkMap
from twin.mission import MissionConfig, MissionResult
from twin.mission.loop import run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.mission.report import STATION_COLUMNS, write_mission
from twin.robot.policy import arrival_limits
from twin.world import World, load_world

ROOT = Path(__file__).resolve().parents[1]
SEED = 1


def _reduced(world: World) -> World:
    return dataclasses.replace(world, scanner=dataclasses.replace(world.scanner, samples=720,
                                                                  rate_hz=10))


@pytest.fixture(scope="module")
def world() -> World:
    return _reduced(load_world(ROOT / "worlds" / "paper_workshop.yaml"))


@pytest.fixture(scope="module")
def maps(world: World) -> dict[str, LandmarkMap]:
    return landmark_maps(world, survey_map(world, SEED))


@pytest.fixture(scope="module")
def missions(world: World, maps: dict[str, LandmarkMap]) -> dict[str, MissionResult]:
    cfg = MissionConfig(fast_print=True)
    return {name: run_mission(world, maps[name], cfg, SEED, progress=False, map_name=name)
            for name in ("initial", "optimized")}


def _map_errors_m(world: World, lmap: LandmarkMap) -> np.ndarray:
    truth = np.array([world.reflector(i).xy for i in lmap.ids], float)
    return np.hypot(*(lmap.xy_m - truth).T)


def test_station_errors_within_bounds(missions: dict[str, MissionResult], world: World,
                                      maps: dict[str, LandmarkMap]) -> None:
    for name, r in missions.items():
        map_err = _map_errors_m(world, maps[name])
        assert len(r.stations) == 15
        assert len(r.errors_m()) >= 14  # at most one station without any estimate
        for s in r.stations:
            if s.status == "ok":  # measured: initial max 17.9 mm, optimized 4.2 mm
                assert s.pos_error_m <= map_err.max() + 3.0 * s.pos_sigma_m, s.id
        # measured mean: initial 9.5 mm (map 19.5 mm), optimized 2.9 mm (map 5.0 mm)
        assert r.error_stats()["mean_error_m"] <= map_err.mean(), name
        # the print rule (issues 16, 27): printed exactly when ok with the protection level
        # within the station's print tolerance (its unit's DIN 18202 deviation); a printed
        # station's error is within its PL
        for s in r.stations:
            assert s.print_tolerance_m == world.unit_tolerance_m(s.unit), s.id
            gate = s.status == "ok" and s.protection_level_m <= s.print_tolerance_m
            assert s.printed == gate, s.id
            if s.printed:
                assert s.pos_error_m <= s.protection_level_m
    ini, opt = missions["initial"].error_stats(), missions["optimized"].error_stats()
    # the paper's result: the optimized map reduces the mean station error by >= 21 %
    assert opt["mean_error_m"] < (1.0 - 0.21) * ini["mean_error_m"]


def test_printed_stations_keep_the_arrival_contract(missions: dict[str, MissionResult],
                                                    world: World) -> None:
    """What the code guarantees (``StationPolicy``), judged on the estimate: a printed station's
    estimate is within the arrival tolerance, or, after every re-approach, within the offset
    the arm still reaches; the reported offset is the estimate's distance to the target; the
    truth is off the estimate by the estimate's own error (triangle inequality)."""
    arr = MissionConfig().arrival
    for r in missions.values():
        for s in r.stations:
            d_est = np.hypot(s.est[0] - s.target[0], s.est[1] - s.target[1])
            np.testing.assert_allclose(s.arrival_offset_m, d_est, rtol=1e-9, atol=1e-12)
            assert 1 <= s.n_approaches <= 1 + arr.max_reapproaches
            if not s.printed:
                assert s.skip_reason
                assert np.isnan(s.placement_error_m)
                continue
            assert s.status == "ok" and s.n_matched >= 3
            lim = arrival_limits(arr, world, world.station(s.id))
            yaw_off = abs(s.arrival_yaw_offset_rad)
            if d_est > arr.pos_tol_m or yaw_off > arr.yaw_tol_rad:
                assert s.n_approaches == 1 + arr.max_reapproaches  # re-approached all it may
            assert d_est <= lim.max_offset_m and yaw_off <= lim.max_yaw_rad
            d_true = np.hypot(s.truth[0] - s.target[0], s.truth[1] - s.target[1])
            assert d_true <= d_est + s.pos_error_m + 1e-9
            # a rigid misplacement by the pose error, lever arm at most the reach (2.7 m)
            assert s.placement_error_m <= s.pos_error_m + 2.7 * abs(s.yaw_error_rad) + 1e-6
        ok = {s.id for s in r.stations
              if s.status == "ok" and s.protection_level_m <= s.print_tolerance_m}
        assert {s.id for s in r.stations if s.printed} == ok
    assert missions["optimized"].n_collisions == 0


def test_no_arm_contact_while_printing(missions: dict[str, MissionResult]) -> None:
    """The arm never touches a wall while the legs are down (fast print: each layer laid with
    the nozzle at its own height, so the wrist, 0.5 m above the nozzle, stays above the wall
    just printed), counted per station and in total."""
    for r in missions.values():
        assert [s.n_arm_contact_ticks for s in r.stations] == [0] * len(r.stations)
        assert r.n_arm_contact_ticks == 0


def test_later_stations_see_fewer_reflectors(missions: dict[str, MissionResult]) -> None:
    """Walls printed earlier block reflectors: the last third sees fewer than the first."""
    s = missions["optimized"].stations
    first = np.mean([x.n_visible for x in s[:5]])
    last = np.mean([x.n_visible for x in s[-5:]])
    assert last < first


def test_occluded_station_is_skipped(world: World) -> None:
    """Walls standing around S14 before the start leave it at most 3 reflectors: not a
    fault-tolerant fix (the protection level holds with any one of them faulty, and two
    left do not bound the error within the print tolerance), so it is skipped."""
    maps = landmark_maps(world, survey_map(world, SEED))
    cfg = MissionConfig(fast_print=True, station_order=("S14",),
                        preprinted_units=("U7", "U8", "U10", "U11", "U12", "U13", "U14"))
    r = run_mission(world, maps["optimized"], cfg, SEED, progress=False)
    st = r.stations[0]
    assert st.n_visible <= 3
    assert not st.printed
    assert st.status != "ok"
    assert "reflectors" in st.skip_reason or "protection level" in st.skip_reason
    assert np.isnan(st.placement_error_m)


def test_report_files(missions: dict[str, MissionResult], tmp_path: Path) -> None:
    r = missions["optimized"]
    doc = write_mission(r, tmp_path)
    with open(tmp_path / "stations.csv") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == STATION_COLUMNS
    assert len(rows) == 16
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["n_printed"] + summary["n_skipped"] == 15
    np.testing.assert_allclose(summary["mean_error_m"], doc["mean_error_m"], rtol=1e-12)
    for name in ("traj_est.tum", "traj_truth.tum"):
        a = np.loadtxt(tmp_path / name)
        assert a.shape[1] == 8 and len(a) == len(r.traj_est)
        np.testing.assert_allclose(a[:, 3:6], 0.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(a[:, 6:8], axis=1), 1.0, atol=1e-8)
        assert np.all(np.diff(a[:, 0]) > 0)


@pytest.mark.slow
def test_full_fidelity_mission(tmp_path: Path) -> None:
    """2 x 3600 beams at 50 Hz while driving, real arm printing, all layers (bounds: the
    module docstring's reasons; nozzle: below the arrival tolerance, so tracking never
    misplaces a wall more than localization may)."""
    world = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    lmap = landmark_maps(world, survey_map(world, SEED))["optimized"]
    r = run_mission(world, lmap, MissionConfig(), SEED, progress=False)
    write_mission(r, tmp_path)
    assert len(r.stations) == 15
    assert r.error_stats()["mean_error_m"] <= _map_errors_m(world, lmap).mean()
    assert all(s.pos_error_m <= s.protection_level_m for s in r.stations if s.printed)
    tol = MissionConfig().arrival.pos_tol_m
    assert all(s.nozzle_rms_m < tol for s in r.stations if s.printed)


@pytest.mark.slow
def test_initial_map_mission_keeps_the_print_rule() -> None:
    """The demo's initial-map mission over S1-S9 (seed 1, full fidelity), judged by the module
    docstring's reasons. It used to be a golden of its station errors, bit for bit; the loop
    amplifies any last-bit change to millimetres (the robot drives on its estimate, so where it
    stops, which walls stand when it scans and which reflectors a fix uses all move:
    ``scripts/mission_spread.py``, the map moved by 1 nm gives S6 51 mm or S8/S9 45 mm, both
    skipped), and the last bits come from the host's float kernels: one trajectory is not
    portable. Regressions of the station errors are judged over paired draws instead."""
    world = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    lmap = landmark_maps(world, survey_map(world, SEED))["initial"]
    order = tuple(f"S{k}" for k in range(1, 10))
    r = run_mission(world, lmap, MissionConfig(station_order=order), SEED, progress=False)
    assert tuple(s.id for s in r.stations) == order
    assert all(s.print_status in ("printed", "skipped", "print failed") for s in r.stations)
    assert r.error_stats()["mean_error_m"] <= _map_errors_m(world, lmap).mean()
    tol = MissionConfig().estimator.localizer.integrity.print_tolerance_m
    for s in r.stations:
        assert s.printed <= (s.status == "ok"), s.id  # a print failure counts as not printed
        if s.printed:
            assert s.protection_level_m <= tol and s.pos_error_m <= s.protection_level_m


def test_evo_reads_the_tum_trajectories(missions: dict[str, MissionResult],
                                        tmp_path: Path) -> None:
    """evo (the usual trajectory evaluation tool) reads both files and its APE equals ours."""
    evo_fi = pytest.importorskip("evo.tools.file_interface")
    from evo.core import metrics, sync

    r = missions["optimized"]
    write_mission(r, tmp_path)
    est = evo_fi.read_tum_trajectory_file(str(tmp_path / "traj_est.tum"))
    ref = evo_fi.read_tum_trajectory_file(str(tmp_path / "traj_truth.tum"))
    ref, est = sync.associate_trajectories(ref, est)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    ours = np.hypot(*(np.asarray(r.traj_est)[:, 1:3] - np.asarray(r.traj_truth)[:, 1:3]).T)
    # the files hold whole micrometres: each error moves by at most 2 x sqrt(2) x 0.5 um
    np.testing.assert_allclose(ape.get_statistic(metrics.StatisticsType.rmse),
                               np.sqrt(np.mean(ours**2)), rtol=0, atol=np.sqrt(2) * 1e-6)


def test_paper_style_plots(missions: dict[str, MissionResult], world: World,
                           tmp_path: Path) -> None:
    import imageio.v3 as iio

    from twin.mission.plots import make_plots
    from twin.tools.mapfile import write_map

    write_map(tmp_path / "map.yaml", survey_map(world, SEED),
              {r.id: r.diameter_m for r in world.reflectors})
    for name, r in missions.items():
        write_mission(r, tmp_path / name)
    paths = make_plots(tmp_path, world)
    names = {p.name for p in paths}
    assert {"fig13_map_errors.png", "fig15_station_coordinates.png",
            "fig16_relative_errors.png", "fig17_absolute_errors.png"} <= names
    for p in paths:
        img = iio.imread(p)
        assert img.shape[0] > 200 and img.shape[1] > 400 and img.std() > 5, p


def test_asbuilt_of_the_fast_mission_is_the_rigid_placement(
        missions: dict[str, MissionResult], tmp_path: Path) -> None:
    """Fast mode keeps each unit's rigid placement: its as-built displacement is the station's
    placement error (the same rigid field sampled along the path twice: the means differ by
    at most the field's slope, |yaw offset|, times the 2 cm sampling step), and asbuilt.csv
    has one row per printed unit."""
    r = missions["optimized"]
    assert r.asbuilt is not None
    rows = {u.unit: u for u in r.asbuilt.units}
    assert set(rows) == {s.unit for s in r.stations if s.printed}
    for s in r.stations:
        if s.printed:
            u = rows[s.unit]
            assert u.station == s.id and u.n_layers == 20
            np.testing.assert_allclose(u.mean_disp_m, s.placement_error_m,
                                       atol=abs(s.yaw_error_rad) * 0.02 + 1e-6)
            assert u.mean_dev_m <= u.mean_disp_m + 1e-12  # across the wall only
            np.testing.assert_allclose(u.height_err_m, 0.0, atol=1e-9)
    write_mission(r, tmp_path)
    with open(tmp_path / "asbuilt.csv") as fh:
        assert len(list(csv.DictReader(fh))) == r.n_printed
