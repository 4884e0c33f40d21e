"""End-to-end localizer on synthetic scans of the paper's map (Table 2, D_r = 0.08 m)."""

from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from synthetic import EXTRINSICS, World, paper_map, paper_stations, paper_world, synth_robot_scans

from twin.core.geometry import wrap_angle
from twin.core.localizer import Localizer, LocalizerConfig, PoseEstimate

LMAP = paper_map()
WORLD = paper_world(LMAP)
LOC = Localizer(LMAP, EXTRINSICS, LocalizerConfig())
STATIONS = paper_stations()
HEADINGS = [0.0, 1.9, -2.6]


def _err(est: PoseEstimate, T: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(est.x - T[0], est.y - T[1])), abs(float(wrap_angle(est.yaw - T[2])))


def _seed(*key: object) -> int:
    return sum((i + 1) * ord(c) for i, c in enumerate(repr(key)))


@pytest.mark.parametrize("station", STATIONS, ids=lambda s: s[0])
@pytest.mark.parametrize("yaw", HEADINGS)
def test_stations_global(station: tuple, yaw: float) -> None:
    T = np.array([station[1], station[2], yaw])
    rng = np.random.default_rng(_seed(station[0], yaw))
    est = LOC.localize(synth_robot_scans(WORLD, T, rng))
    dp, dyaw = _err(est, T)
    assert est.status == "ok" and est.method == "global"
    assert dp < 0.02 and dyaw < np.deg2rad(0.2)
    assert len(est.used) >= 3 and est.residual_m < 0.01
    assert {r.scanner for r in est.scanners} == {e.name for e in EXTRINSICS}


@pytest.mark.parametrize("station", STATIONS[::3], ids=lambda s: s[0])
def test_stations_tracking_with_prior(station: tuple) -> None:
    T = np.array([station[1], station[2], 0.7])
    rng = np.random.default_rng(_seed(station[0]))
    prior = (T + [0.05, -0.04, 0.01], np.diag([0.1**2, 0.1**2, np.deg2rad(2.0) ** 2]))
    est = LOC.localize(synth_robot_scans(WORLD, T, rng), prior)
    assert est.status == "ok" and est.method == "tracking"
    dp, dyaw = _err(est, T)
    assert dp < 0.02 and dyaw < np.deg2rad(0.2)


def test_bad_prior_falls_back_to_global() -> None:
    T = np.array([3.5, 7.0, 0.3])
    rng = np.random.default_rng(1)
    prior = (T + [2.0, 1.0, 1.0], np.diag([0.05**2, 0.05**2, 0.01**2]))
    est = LOC.localize(synth_robot_scans(WORLD, T, rng), prior)
    assert est.status == "ok" and est.method == "global"
    assert _err(est, T)[0] < 0.02


def _right_without(est: PoseEstimate, T: np.ndarray, left_out: str | None = None) -> None:
    """The fix is ok and right (the paper's other reflectors suffice here): a localizer that
    gives up (lost, degraded) fails as well as one confidently wrong; ``left_out`` must not be
    among the reflectors used."""
    dp, dyaw = _err(est, T)
    assert est.status == "ok", (est.status, est.reasons)
    # 2 cm / 0.2 deg: the accuracy of the clean stations above (test_stations_global)
    assert dp < 0.02 and dyaw < np.deg2rad(0.2)
    assert len(est.used) >= 3
    if left_out is not None:
        assert left_out not in est.used


@pytest.mark.parametrize("station", STATIONS[::2], ids=lambda s: s[0])
def test_spurious_reflective_targets(station: tuple) -> None:
    T = np.array([station[1], station[2], 0.4])
    rng = np.random.default_rng(_seed("spurious", station[0]))
    patches = []
    for _ in range(4):  # vests, shiny panels and reflector-sized flat stickers near the robot
        c = T[:2] + rng.uniform(-5, 5, 2)
        w = rng.choice([0.08, 0.3, 1.5])
        a = rng.uniform(0, np.pi)
        d = 0.5 * w * np.array([np.cos(a), np.sin(a)])
        patches.append([c - d, c + d])
    world = dataclasses.replace(WORLD, patches=np.array(patches))
    est = LOC.localize(synth_robot_scans(world, T, rng))
    _right_without(est, T)


@pytest.mark.parametrize("moved", range(9))
@pytest.mark.parametrize("with_prior", [False, True])
def test_moved_reflector_is_not_trusted(moved: int, with_prior: bool) -> None:
    rng = np.random.default_rng(_seed("moved", moved, with_prior))
    xy = LMAP.xy_m.copy()
    a = rng.uniform(-np.pi, np.pi)
    xy[moved] += 0.5 * np.array([np.cos(a), np.sin(a)])
    world = dataclasses.replace(WORLD, reflectors_xy=xy)
    for _name, x, y in STATIONS[::4]:
        T = np.array([x, y, rng.uniform(-np.pi, np.pi)])
        P = np.diag([0.05**2, 0.05**2, 0.02**2])
        prior = (T + [0.03, 0.03, 0.01], P) if with_prior else None
        est = LOC.localize(synth_robot_scans(world, T, rng), prior)
        _right_without(est, T, LMAP.ids[moved])


@pytest.mark.parametrize("n_visible", [0, 1, 2])
@pytest.mark.parametrize("with_prior", [False, True])
def test_fewer_than_three_reflectors_is_never_ok(n_visible: int, with_prior: bool) -> None:
    T = np.array([3.5, 7.0, 0.3])
    world = dataclasses.replace(WORLD, reflectors_xy=LMAP.xy_m[:n_visible])
    rng = np.random.default_rng(n_visible)
    prior = (T + [0.02, 0.0, 0.0], np.diag([0.05**2, 0.05**2, 0.02**2])) if with_prior else None
    est = LOC.localize(synth_robot_scans(world, T, rng), prior)
    assert est.status != "ok"
    assert len(est.used) <= n_visible
    if with_prior:  # the prior associates every visible reflector
        assert len(est.used) == n_visible
    if n_visible == 0:
        assert est.status == "lost"
    if with_prior and n_visible > 0:
        assert est.status == "degraded" and _err(est, T)[0] < 0.1


def test_ambiguous_layout_reports_ambiguous() -> None:
    square = np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [0.0, 6.0]])
    lmap = dataclasses.replace(LMAP, ids=("a", "b", "c", "d"), xy_m=square,
                               diameter_m=np.full(4, 0.08))
    world = World(reflectors_xy=square[:3])  # the fourth is hidden
    loc = Localizer(lmap, EXTRINSICS, LocalizerConfig())
    est = loc.localize(synth_robot_scans(world, [3.0, 3.0, 0.2], np.random.default_rng(0)))
    assert est.status == "ambiguous" and est.used == ()


def test_repeated_measurement_shrinks_covariance() -> None:
    T = np.array([3.0, 6.0, 1.0])
    rng = np.random.default_rng(9)
    scans = [s for k in range(4) for s in synth_robot_scans(WORLD, T, rng, t_s=0.1 * k)]
    single = LOC.localize(scans)
    loc4 = Localizer(LMAP, EXTRINSICS, dataclasses.replace(LOC.config, repeat_count=4))
    joint = loc4.localize(scans)
    assert joint.status == "ok" and _err(joint, T)[0] < 0.01
    np.testing.assert_allclose(np.trace(joint.cov[:2, :2]) * 4, np.trace(single.cov[:2, :2]),
                               rtol=0.3)
    assert joint.n_detections == 4 * single.n_detections


def test_covariance_is_consistent_over_stations() -> None:
    nees = []
    for i, (_, x, y) in enumerate(STATIONS):
        for yaw in HEADINGS:
            T = np.array([x, y, yaw])
            est = LOC.localize(synth_robot_scans(WORLD, T, np.random.default_rng(100 + i)))
            e = est.pose - T
            e[2] = float(wrap_angle(e[2]))
            nees.append(e @ np.linalg.solve(est.cov, e))
    assert 1.5 < np.mean(nees) < 5.0  # chi2(3) has mean 3


def test_to_dict_is_json() -> None:
    T = np.array([3.0, 6.0, 1.0])
    est = LOC.localize(synth_robot_scans(WORLD, T, np.random.default_rng(0)))
    d = json.loads(json.dumps(est.to_dict()))
    assert set(d) == {"x", "y", "yaw", "cov", "status", "used", "residual_m",
                      "protection_level_m", "excluded", "decoys"}
    assert d["status"] == "ok" and len(d["cov"]) == 3
    empty = dataclasses.replace(WORLD, reflectors_xy=np.zeros((0, 2)))
    lost = LOC.localize(synth_robot_scans(empty, T, np.random.default_rng(0)))
    d = json.loads(json.dumps(lost.to_dict(), allow_nan=False))
    assert d["status"] == "lost" and d["x"] is None


def test_core_never_imports_mujoco() -> None:
    for path in (Path(__file__).parent.parent / "twin" / "core").glob("*.py"):
        tree = ast.parse(path.read_text())
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert not any(m.split(".")[0] == "mujoco" for m in names), path
