"""Reflectors outside the survey and reflectors installed during the build (issue 28, item 1):
``surveyed: false`` leaves a reflector out of the survey and the maps, ``installed_at: S`` keeps
it away from the scans until the schedule serves S; both optional (same numbers without)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import PAPER_WORLD, ROOT
from test_faults import _seen_near

from twin.errors import InputError
from twin.mission.maps import survey_map
from twin.sim.faults import FaultSchedule
from twin.sim.simulation import Simulation
from twin.tools.validate import dump_yaml
from twin.world import World, load_world

BASE: dict[str, Any] = yaml.safe_load(PAPER_WORLD.read_text())
BASE["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
BASE["scanner"]["samples"] = 1800  # half resolution: quick scans
NEW_XY = (-1.0, 9.5)  # off the units and footprints, seen from S8 (as test_faults' added one)
POSE_S8 = (2.2084, 8.509, 1.5708)


def _world(tmp_path: Path, extra: list[dict[str, Any]], name: str = "w.yaml") -> World:
    doc = copy.deepcopy(BASE)
    doc["reflectors"] = doc["reflectors"] + extra
    p = tmp_path / name
    p.write_text(dump_yaml(doc, sort_keys=False))
    return load_world(p)


def _static(w: World) -> list:  # type: ignore[type-arg]
    with Simulation(w) as sim:
        sim.set_base_pose(POSE_S8)
        return sim.scan(np.random.default_rng(3))


def test_keys_default_and_unsurveyed_left_out_of_the_map(tmp_path: Path) -> None:
    plain = _world(tmp_path, [], "plain.yaml")
    assert all(r.surveyed and r.installed_at is None for r in plain.reflectors)
    assert plain.faults == ()
    w = _world(tmp_path, [{"id": "n1", "xy": list(NEW_XY), "side": "left", "surveyed": False}])
    assert w.reflector("n1").surveyed is False and w.faults == ()
    a, b = survey_map(plain, seed=0), survey_map(w, seed=0)
    assert b.ids == a.ids and "n1" not in b.ids
    np.testing.assert_array_equal(b.optimized_xy_m, a.optimized_xy_m)  # one process: bit for bit
    assert _seen_near(_static(w), NEW_XY) > 0  # it stands on site


def test_installed_reflector_absent_until_its_station(tmp_path: Path) -> None:
    plain = _world(tmp_path, [], "plain.yaml")
    w = _world(tmp_path, [{"id": "n1", "xy": list(NEW_XY), "side": "left", "surveyed": False,
                           "installed_at": "S3"}])
    assert [(f.kind, f.reflector, f.at.station) for f in w.faults] == [
        ("reflector_installed", "n1", "S3")]
    s_plain, s_new = _static(plain), _static(w)
    for a, b in zip(s_plain, s_new, strict=True):  # the hidden reflector changes no bit
        np.testing.assert_array_equal(a.ranges_m, b.ranges_m)
        np.testing.assert_array_equal(a.intensity, b.intensity)
    with Simulation(w) as sim:
        sched = FaultSchedule.of(sim)
        sim.set_base_pose(POSE_S8)
        rng = np.random.default_rng(1)
        assert sched.apply(sim, 0.0, "S1") == []
        assert _seen_near(sim.scan(rng), NEW_XY) == 0
        assert _seen_near([*sim.scan(rng)], NEW_XY) == 0
        ev = sched.apply(sim, 5.0, "S3")
        assert [e.kind for e in ev] == ["reflector_installed"] and "n1" in ev[0].description
        assert _seen_near(sim.scan(rng), NEW_XY) > 0
        view = sim.view_model  # built after the installation: it copies the shown geom
        assert view.geom_rgba[view.geom("reflector_n1").id, 3] == 1.0


@pytest.mark.parametrize(("extra", "key"), [
    ({"installed_at": "S99"}, "reflectors[9].installed_at"),
    ({"surveyed": "no"}, "reflectors[9].surveyed"),
])
def test_bad_keys_are_one_line(tmp_path: Path, extra: dict[str, Any], key: str) -> None:
    with pytest.raises(InputError) as e:
        _world(tmp_path, [{"id": "n1", "xy": list(NEW_XY), "side": "left", **extra}])
    assert key in str(e.value) and "\n" not in str(e.value)


def test_gauge_must_be_surveyed(tmp_path: Path) -> None:
    doc = copy.deepcopy(BASE)
    doc["reflectors"][0]["surveyed"] = False  # l1
    p = tmp_path / "g.yaml"
    p.write_text(dump_yaml(doc, sort_keys=False))
    with pytest.raises(InputError, match="gauge"):
        load_world(p)


def test_shipped_installed_world_serves_the_closed_in_stations(tmp_path: Path) -> None:
    """``worlds/paper_installed.yaml``: every installed reflector stands out of the arm's sweep
    (``arm_fan``, with the importer's ``ARM_GAP_M`` margin) at every station from its
    installation on (the first version stood one 0.05 m inside S10's sweep: the arm hit it),
    and each of S10-S15, with the units printed before it standing, sees all three (what
    they were set up for: the walls hide all but 2-4 surveyed ones there)."""
    from twin.building.reflectors import ARM_GAP_M, arm_fan
    from twin.building.stations import a1_positions
    from twin.experiment.scene import scan_at

    doc = yaml.safe_load((ROOT / "worlds" / "paper_installed.yaml").read_text())
    doc["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    doc["scanner"]["samples"] = 1800
    w = load_world(_write(tmp_path, doc, "inst.yaml"))
    ids = [s.id for s in w.stations]
    new = [r for r in w.reflectors if r.installed_at is not None]
    assert len(new) == 3
    for r in new:
        for s in w.stations[ids.index(str(r.installed_at)):]:
            a1 = a1_positions(np.array([s.xy]), s.yaw_rad, w.robot.arm_base_xy_m)[0]
            fan = arm_fan(a1, w.unit(s.unit).geometry.points(0.05))
            gap = float(np.linalg.norm(fan - np.asarray(r.xy), axis=1).min())
            assert gap >= ARM_GAP_M, (r.id, s.id, gap)
    for r in doc["reflectors"]:
        r.pop("installed_at", None)  # standing from the start: scan_at shows every reflector
    shown = load_world(_write(tmp_path, doc, "shown.yaml"))
    for k in range(ids.index("S10"), len(ids)):
        s = shown.stations[k]
        scans = scan_at(shown, [st.unit for st in shown.stations[:k]],
                        (s.xy[0], s.xy[1], s.yaw_rad), seed=k)
        seen = [r.id for r in new if _seen_near(scans, r.xy) >= 2]
        assert seen == [r.id for r in new], (s.id, seen)


def _write(tmp_path: Path, doc: dict[str, Any], name: str) -> Path:
    p = tmp_path / name
    p.write_text(dump_yaml(doc, sort_keys=False))
    return p
