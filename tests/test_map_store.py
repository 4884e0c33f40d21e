"""The one owner of the robot's map (twin.core.map_store.MapStore): every reader (the
estimator, its two localizers, the monitor) sees the store's current map, derived objects are
built once per map version and rebuilt after ``replace`` (what SLAM will call)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synthetic import EXTRINSICS, paper_map, paper_world, synth_robot_scans

from twin.core.localizer import Localizer, LocalizerConfig
from twin.core.map_store import MapStore, with_assumed_cov
from twin.robot.estimator import Estimator, EstimatorConfig, robot_map
from twin.robot.monitor import MissionMonitor

LMAP = paper_map()
WORLD = paper_world(LMAP)


def test_readers_share_one_map_and_one_triangle_index() -> None:
    cfg = EstimatorConfig()
    store = robot_map(LMAP, cfg)
    est = Estimator(store, EXTRINSICS, cfg)
    mon = MissionMonitor(store, [e.T_base_scanner for e in EXTRINSICS], 0.2)
    assert est.landmarks is store.landmarks is mon.landmarks is est.localizer.landmarks
    assert est.single.landmarks is store.landmarks
    # the two localizers match globally with the same matching config: one index, built once
    assert est.localizer.index is est.single.index
    assert store.triangle_index(cfg.localizer.matching) is est.localizer.index


def test_replace_makes_a_new_version_that_every_reader_sees() -> None:
    store = MapStore(LMAP)
    loc = Localizer(store, EXTRINSICS, LocalizerConfig())
    index0 = loc.index
    moved = dataclasses.replace(LMAP, xy_m=LMAP.xy_m + [0.5, -0.25])
    store.replace(moved)
    assert store.version == 1
    assert loc.landmarks is moved
    assert loc.index is not index0  # rebuilt for the new map
    np.testing.assert_array_equal(loc.index.map_xy, moved.xy_m)  # exact: the same array
    # the localizer finds the robot on the new map: the whole map shifted by (0.5, -0.25) m
    T = np.array([5.0, 4.0, 0.3])
    rng = np.random.default_rng(7)
    est = loc.localize(synth_robot_scans(WORLD, T, rng))
    assert est.status == "ok"
    # 2 cm: the localizer's accuracy on these synthetic scans (test_localizer.py)
    np.testing.assert_allclose([est.x, est.y], T[:2] + [0.5, -0.25], atol=0.02)


def test_a_map_without_covariance_gets_the_assumed_error_once() -> None:
    bare = dataclasses.replace(LMAP, cov_xy=None, cov_joint=None)
    cfg = EstimatorConfig(map_sigma_m=0.03)
    est = Estimator(bare, EXTRINSICS, cfg)
    # 1e-18: the same float, squared once
    np.testing.assert_allclose(est.map_cov, np.broadcast_to(np.eye(2) * 0.03**2,
                                                            (len(LMAP), 2, 2)), atol=1e-18)
    assert est.localizer.landmarks.cov_xy is est.map_cov  # the localizers weight with it too
    own = with_assumed_cov(bare, 0.01)
    assert with_assumed_cov(own, 0.03) is own  # a map with covariance keeps its own
    with pytest.raises(ValueError, match="covariance"):
        Estimator(MapStore(bare), EXTRINSICS, cfg)
    # a new map (SLAM) without covariance gets the same assumed error; every reader follows
    moved = dataclasses.replace(bare, xy_m=bare.xy_m + 0.1)
    est.store.replace(moved)
    np.testing.assert_array_equal(est.landmarks.xy_m, moved.xy_m)  # exact: the same array
    assert est.single.landmarks is est.localizer.landmarks is est.landmarks
    assert est.map_cov is est.landmarks.cov_xy and est.map_cov.shape == (len(LMAP), 2, 2)
