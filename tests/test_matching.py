"""Global triangle matching (Eqs. 14-18) and tracking association."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import paper_map, paper_stations

from twin.core.geometry import inverse, transform_points, wrap_angle
from twin.core.integrity import CHI2_GATE_2DOF
from twin.core.matching import (
    MatchingConfig,
    TriangleIndex,
    map_triangles,
    match_global,
)
from twin.core.tracker import associate_tracking

LMAP = paper_map()
CFG = MatchingConfig()
KD = TriangleIndex(LMAP.xy_m, CFG)
BRUTE = TriangleIndex(LMAP.xy_m, CFG, brute_force=True)


def _points_base(T_map_base: np.ndarray, xy: np.ndarray, rng: np.random.Generator,
                 sigma: float = 0.005) -> np.ndarray:
    return transform_points(inverse(T_map_base), xy) + rng.normal(0, sigma, xy.shape)


def _pose_err(T: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(*(T[:2] - T_true[:2]))), abs(float(wrap_angle(T[2] - T_true[2])))


def _random_map(k: int, side_m: float, rng: np.random.Generator,
                min_sep_m: float = 1.0) -> np.ndarray:
    pts: list[np.ndarray] = []
    while len(pts) < k:
        p = rng.uniform(0, side_m, 2)
        if all(np.linalg.norm(p - q) >= min_sep_m for q in pts):
            pts.append(p)
    return np.array(pts)


@pytest.mark.parametrize("station", paper_stations(), ids=lambda s: s[0])
@pytest.mark.parametrize("yaw", [0.0, 2.2, -1.3])
def test_kdtree_and_brute_force_agree_on_paper_map(station: tuple, yaw: float) -> None:
    # a fixed seed per case (hash() of a str changes per process)
    rng = np.random.default_rng([int(station[0].lstrip("S")), int(round(yaw * 10)) % 1000])
    T = np.array([station[1], station[2], yaw])
    sel = rng.permutation(len(LMAP))[:5]  # a random subset of 5 visible reflectors
    pts = _points_base(T, LMAP.xy_m[sel], rng)
    a, b = match_global(pts, KD), match_global(pts, BRUTE)
    assert a.status == b.status == "ok"
    np.testing.assert_allclose(a.T_map_base, b.T_map_base, atol=1e-12)
    assert a.pairs == b.pairs
    dp, dyaw = _pose_err(a.T_map_base, T)
    assert dp < 0.02 and dyaw < np.deg2rad(0.5)
    assert sorted(m for _, m in a.pairs) == sorted(sel.tolist())


@pytest.mark.parametrize("seed", range(4))
def test_kdtree_and_brute_force_agree_on_random_maps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    xy = _random_map(40, 25.0, rng)
    kd, brute = TriangleIndex(xy, CFG), TriangleIndex(xy, CFG, brute_force=True)
    T = np.array([12.0, 12.0, rng.uniform(-np.pi, np.pi)])
    vis = np.flatnonzero(np.linalg.norm(xy - T[:2], axis=1) < 8.0)
    pts = _points_base(T, xy[vis], rng)
    a, b = match_global(pts, kd), match_global(pts, brute)
    assert a.status == b.status
    assert a.pairs == b.pairs
    if a.status == "ok":
        np.testing.assert_allclose(a.T_map_base, b.T_map_base, atol=1e-12)
        assert _pose_err(a.T_map_base, T)[0] < 0.02


def test_index_is_limited_by_max_side() -> None:
    rng = np.random.default_rng(1)
    k = 150
    xy = _random_map(k, 120.0, rng)
    tri = map_triangles(xy, 30.0)
    assert len(tri) < k * (k - 1) * (k - 2) // 6 // 20
    brute = map_triangles(xy, None)
    longest = np.linalg.norm(xy[brute] - xy[np.roll(brute, 1, axis=1)], axis=2).max(axis=1)
    expected = {tuple(t) for t in brute[longest <= 30.0].tolist()}
    assert expected == {tuple(t) for t in tri.tolist()}


def test_symmetric_map_is_ambiguous() -> None:
    square = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0]])
    index = TriangleIndex(square, CFG)
    rng = np.random.default_rng(2)
    pts = _points_base(np.array([2.5, 2.0, 0.3]), square[:3], rng)
    res = match_global(pts, index)
    assert res.status == "ambiguous"
    assert np.all(np.isnan(res.T_map_base))


def test_mirror_image_is_not_matched() -> None:
    tri = np.array([[0.0, 0.0], [5.0, 0.0], [1.0, 2.5]])  # scalene beyond the 0.3 m tolerance
    index = TriangleIndex(tri, CFG)
    pts = tri * np.array([1.0, -1.0])  # mirrored detections
    assert match_global(pts, index).status == "none"


def test_spurious_detections_do_not_break_matching() -> None:
    rng = np.random.default_rng(3)
    T = np.array([3.5, 7.0, 0.8])
    pts = _points_base(T, LMAP.xy_m, rng)
    spurious = rng.uniform(-6, 6, (4, 2))
    res = match_global(np.concatenate([spurious, pts]), KD)
    assert res.status == "ok"
    assert _pose_err(res.T_map_base, T)[0] < 0.02
    assert all(d >= 4 for d, _ in res.pairs)


def test_too_few_detections_give_none() -> None:
    rng = np.random.default_rng(4)
    pts = _points_base(np.array([3.0, 4.0, 0.0]), LMAP.xy_m[:2], rng)
    assert match_global(pts, KD).status == "none"


def test_tracking_association_is_gated_and_unique() -> None:
    rng = np.random.default_rng(5)
    T = np.array([3.5, 7.0, 0.8])
    world = LMAP.xy_m.copy()
    world[3] += [0.5, 0.0]  # moved in the world, not in the map
    pts = _points_base(T, world, rng)
    pts = np.concatenate([pts, pts[:1] + 0.01])  # a duplicate detection of reflector 0
    cov = np.tile(np.eye(2) * 0.005**2, (len(pts), 1, 1))
    P = np.diag([0.02**2, 0.02**2, np.deg2rad(0.5) ** 2])
    pairs = associate_tracking(pts, cov, T + [0.01, -0.01, 0.002], P, LMAP.xy_m, CHI2_GATE_2DOF)
    maps = [m for _, m in pairs]
    assert len(maps) == len(set(maps))
    assert 3 not in maps
    assert sorted(maps) == [m for m in range(len(LMAP)) if m != 3]
    assert all(d == m or (d == len(LMAP) and m == 0) for d, m in pairs)
