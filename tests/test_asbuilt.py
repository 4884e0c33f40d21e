"""As built, not as planned (issue 17): chunks laid where the nozzle really was, the print's
integrity stop, and the as-built QA (asbuilt.csv) against the stations' pose errors.

Bounds and their reasons:
- the integrity tolerance (``MissionConfig.nozzle_tolerance_m``, 15 mm): a wall off by more is
  "visibly wrong"; a stopped print deposited only what stayed inside it;
- the as-built displacement of a printed unit is the station's rigid misplacement
  (``placement_error_m``) plus the nozzle's tracking error: they agree within the nozzle RMS;
- a joint's gap is the difference of the two ends' displacements, each the rigid misplacement
  ``T_true * inv(T_est)`` of its station (exact geometry, float round-off only).
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import print_anyway

from twin.core.geometry import compose, inverse, transform_points
from twin.core.landmarks import LandmarkMap
from twin.mission import MissionConfig
from twin.mission.asbuilt import lateral_deviation_m, measure_asbuilt
from twin.mission.loop import run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.mission.printing import print_offset
from twin.mission.report import write_mission
from twin.sim.simulation import Simulation
from twin.tools.validate import dump_yaml
from twin.world import World, load_world
from twin.world.schema import Station, Unit
from twin.world.units import unit_geometry

ROOT = Path(__file__).resolve().parents[1]
SEED = 1
TOL = MissionConfig().nozzle_tolerance_m
# the PL gate is not under test here (conftest.print_anyway): S15's protection level is above
# its unit's DIN 18202 tolerance
S15 = print_anyway(MissionConfig(station_order=("S15",), start_at_home=False, layers=2))


def _reduced(w: World) -> World:
    return dataclasses.replace(w, scanner=dataclasses.replace(w.scanner, samples=720, rate_hz=10))


@pytest.fixture(scope="module")
def world() -> World:
    return _reduced(load_world(ROOT / "worlds" / "paper_workshop.yaml"))


@pytest.fixture(scope="module")
def optimized(world: World) -> LandmarkMap:
    return landmark_maps(world, survey_map(world, SEED))["optimized"]


def _with_fault(tmp_path: Path, fault: dict[str, Any]) -> World:
    doc = yaml.safe_load((ROOT / "worlds" / "paper_workshop.yaml").read_text())
    doc["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    doc["faults"] = [copy.deepcopy(fault)]
    p = tmp_path / "w.yaml"
    p.write_text(dump_yaml(doc, sort_keys=False))
    return _reduced(load_world(p))


def test_asbuilt_agrees_with_the_stations_placement_error(world: World, optimized: LandmarkMap,
                                                          tmp_path: Path) -> None:
    """Full fidelity, two layers of U15: every chunk laid from the true tip; the QA's mean
    displacement is the station's placement error within the nozzle RMS, and the lateral
    deviation is that of the rigid misplacement (across the wall) within the same."""
    r = run_mission(world, optimized, S15, SEED, progress=False)
    st = r.stations[0]
    assert st.printed and st.print_status == "printed", st.skip_reason
    assert r.asbuilt is not None
    (row,) = r.asbuilt.units
    assert (row.unit, row.station, row.n_layers) == ("U15", "S15", 2)
    # judged against the unit's DIN 18202 deviation, not the mission's gate
    assert row.tolerance_m == world.unit_tolerance_m("U15") == 0.02
    assert row.within_tolerance == (row.max_disp_m <= row.tolerance_m)
    assert row.max_disp_m >= row.mean_disp_m
    # laid per chunk, not rigidly: the chunks' transforms differ (tracking, base motion)
    Ts = np.array([c.T for c in r.asbuilt.chunks])
    assert len(Ts) == 4 and np.ptp(Ts[:, :2], axis=0).max() > 0.0
    np.testing.assert_allclose(row.mean_disp_m, st.placement_error_m, atol=st.nozzle_rms_m)
    unit = world.unit("U15")
    P = np.concatenate([np.asarray(p, float) for p in unit.geometry.polylines])
    T_rigid = compose(st.truth, inverse(st.est))  # the station's pose error as a misplacement
    Pd = np.linspace(P[0], P[-1], 200)
    rigid_dev = float(np.mean(lateral_deviation_m(unit, transform_points(T_rigid, Pd))))
    np.testing.assert_allclose(row.mean_dev_m, rigid_dev, atol=st.nozzle_rms_m)
    np.testing.assert_allclose(st.asbuilt_max_dev_m, row.max_dev_m, rtol=1e-12)
    write_mission(r, tmp_path)
    rows = list(csv.DictReader((tmp_path / "asbuilt.csv").open()))
    assert [x["unit"] for x in rows] == ["U15"]
    np.testing.assert_allclose(float(rows[0]["mean_dev_m"]), row.mean_dev_m, atol=1e-5)
    assert (tmp_path / "asbuilt.png").stat().st_size > 10_000


FAULTS = {
    # the drives slowed to 2 % of their datasheet speeds while the first layer is printed
    "arm_slowed": ({"kind": "arm_slowed", "speed_scale": 0.02, "at": {"time_s": 12}},
                   "arm off its path"),
    # A1 may not turn past 112 deg: the first third of U15 (A1 123 -> 101 deg) is out of reach
    "joint_limit": ({"kind": "joint_limit", "joint": "a1", "range_deg": [-185, 112],
                     "at": {"station": "S15"}}, "IK miss"),
}


@pytest.mark.parametrize("name", sorted(FAULTS))
def test_faulted_arm_prints_a_wrong_wall_and_fails(name: str, optimized: LandmarkMap,
                                                   tmp_path: Path) -> None:
    fault, why = FAULTS[name]
    w = _with_fault(tmp_path, fault)
    # without the integrity stop: the wall stands where the faulty arm put it, visibly wrong
    blind = run_mission(w, optimized, dataclasses.replace(S15, nozzle_tolerance_m=None), SEED,
                        progress=False)
    assert blind.stations[0].printed and blind.asbuilt is not None
    assert blind.asbuilt.units[0].max_dev_m > TOL
    # with it: stopped, reported as failed with where and why, not counted as printed
    r = run_mission(w, optimized, S15, SEED, progress=False)
    st = r.stations[0]
    assert not st.printed and st.print_status == "print failed"
    assert r.n_printed == 0 and r.n_print_failed == 1 and r.n_skipped == 0
    assert st.skip_reason.startswith("print failed: unit U15 layer ") and why in st.skip_reason
    assert r.asbuilt is not None
    for u in r.asbuilt.units:  # what was deposited before the stop stayed inside the tolerance
        assert u.max_dev_m <= TOL + st.placement_error_m
        assert u.height_err_m < 0  # and the wall is too low
    doc = write_mission(r, tmp_path / "out")
    assert doc["n_print_failed"] == 1 and "S15" in doc["print_failed"]
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["n_printed"] == 0
    rows = list(csv.DictReader((tmp_path / "out" / "stations.csv").open()))
    assert rows[0]["print_status"] == "print failed" and rows[0]["printed"] == "0"


def _two_unit_world(world: World) -> World:
    """Two collinear units joined end to start at (2, 3), printed from two stations."""
    units = (Unit("A", "straight", unit_geometry("straight", {"start": [2.0, 2.0],
                                                              "end": [2.0, 3.0]})),
             Unit("B", "straight", unit_geometry("straight", {"start": [2.0, 3.0],
                                                              "end": [2.0, 4.0]})))
    stations = (Station("SA", (3.35, 2.5), np.pi / 2, "A"), Station("SB", (3.35, 3.5), np.pi / 2,
                                                                     "B"))
    return dataclasses.replace(world, units=units, stations=stations, faults=())


def test_joint_gap_follows_the_two_pose_errors(world: World) -> None:
    """A joint printed from two stations opens (or overlaps) by the difference of its end's
    two misplacements ``T_true * inv(T_est)`` along the wall, and steps across it."""
    w = _two_unit_world(world)
    truth = {"A": np.array([3.35, 2.5, np.pi / 2]), "B": np.array([3.35, 3.5, np.pi / 2])}
    pose_err = {"A": np.array([0.004, -0.006, 0.001]), "B": np.array([-0.003, 0.005, -0.0005])}
    p, d = np.array([2.0, 3.0]), np.array([0.0, 1.0])  # the joint and A's outward end tangent
    with Simulation(w, threads=False) as sim:
        disp = {}
        for uid in ("A", "B"):
            T = print_offset(truth[uid], truth[uid] + pose_err[uid])
            sim.walls.set_offset(uid, T)
            sim.walls.set_layers(uid, None)
            disp[uid] = transform_points(T, p[None])[0] - p
        rep = measure_asbuilt(w, sim.walls, {"A": "SA", "B": "SB"})
        (j,) = rep.joints
        assert (j.unit_a, j.end_a, j.unit_b, j.end_b) == ("A", "end", "B", "start")
        assert (j.station_a, j.station_b, j.n_layers) == ("SA", "SB", 20)
        rel = disp["B"] - disp["A"]
        np.testing.assert_allclose(j.gap_m, rel @ d, atol=1e-9)
        np.testing.assert_allclose(j.step_m, rel @ np.array([-d[1], d[0]]), atol=1e-9)
        # first order: B's y error minus A's pulls the ends apart (about 11 mm here)
        assert j.gap_m < 0 and abs(j.gap_m) > 0.008
        # one of B's first chunks laid 7 mm back towards A: that layer overlaps 7 mm more
        first = next(c for c in sim.walls.chunks["B"] if c.layer == 3 and c.s0_m == 0.0)
        T_b = sim.walls.chunk_transform("B", first.name)
        sim.walls.place_chunk("B", first.name, T_b[:3] - np.array([0.0, 0.007, 0.0]), 0.0)
        (j2,) = measure_asbuilt(w, sim.walls, {"A": "SA", "B": "SB"}).joints
        np.testing.assert_allclose(j2.gap_m, j.gap_m - 0.007 / 20, atol=1e-9)
        np.testing.assert_allclose(j2.max_abs_gap_m, abs(j.gap_m) + 0.007, atol=1e-9)


def test_a_laid_chunk_moves_for_the_scans_too(world: World) -> None:
    """place_chunk moves the chunk's mesh (view model) and its boxes (scan model)."""
    import mujoco

    w = dataclasses.replace(world, faults=())
    with Simulation(w, threads=False) as sim:
        sim.walls.set_layers("U1", None)  # U1: x = 2.0, y 2.0 .. 3.3
        ch = next(c for c in sim.walls.chunks["U1"] if c.layer == 8 and c.s0_m == 0.0)
        gid = np.array([-1], dtype=np.int32)
        origin, ray = np.array([0.5, 2.2, 0.42]), np.array([1.0, 0.0, 0.0])

        def hit(m: Any, d: Any) -> float:
            mujoco.mj_kinematics(m, d)
            return float(mujoco.mj_ray(m, d, origin, ray, None, 1, -1, gid))

        before = [hit(sim.view_model, sim.view_data), hit(sim.scan_model, sim.scan_data)]
        sim.walls.place_chunk("U1", ch.name, np.array([0.3, 0.0, 0.0]), 0.0)
        after = [hit(sim.view_model, sim.view_data), hit(sim.scan_model, sim.scan_data)]
        np.testing.assert_allclose(np.subtract(after, before), 0.3, atol=1e-9)
        np.testing.assert_allclose(sim.walls.chunk_transform("U1", ch.name), [0.3, 0, 0, 0])


def test_virtual_scan_measures_the_as_built_deviation(world: World) -> None:
    """A terrestrial scan from both sides of U1 (x = 2.0, y 2.0 .. 3.3) built 10 mm off and
    turned 4 mrad: the scanned faces' mean deviation agrees with the true as-built one within
    the scan's noise (2 mm per point, over > 100 points: 3 sigma / sqrt(n) < 0.6 mm) plus
    1 mm for the mean over the scanned layer's stretch only (the turn changes the deviation
    by at most 4 mrad x the 0.2 m left out at the ends)."""
    from twin.mission.asbuilt_scan import scan_qa, scan_walls

    w = dataclasses.replace(world, faults=())
    with Simulation(w, threads=False) as sim:
        T = np.array([0.010, 0.0, 0.004])
        T_about_unit = compose(compose([2.0, 2.65, 0.0], T), [-2.0, -2.65, 0.0])
        sim.walls.set_offset("U1", T_about_unit)
        sim.walls.set_layers("U1", None)
        pts, units = scan_walls(sim, [(0.8, 2.65), (3.2, 2.65)], 0.52,
                                np.random.default_rng(SEED))
        (qa,) = [q for q in scan_qa(w, pts, units) if q.unit == "U1"]
        (true,) = [u for u in measure_asbuilt(w, sim.walls, {"U1": "S1"}).units]
    assert qa.n_points > 100
    np.testing.assert_allclose(qa.mean_dev_m, true.mean_dev_m, atol=0.0016)
    np.testing.assert_allclose(true.mean_dev_m, 0.010, atol=1e-4)  # turned about its middle
