"""R2000 emulation in the paper world: reflectors flagged where they stand, walls occlude."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.core.scan import Scan
from twin.sim.simulation import Simulation

STATIONS = [f"S{i}" for i in range(1, 16)]


def hit_points(scan: Scan) -> np.ndarray:
    x, y, yaw = scan.pose_world
    a = scan.angles_rad + yaw
    return np.stack([x + scan.ranges_m * np.cos(a), y + scan.ranges_m * np.sin(a)], axis=1)


def clusters(flag: np.ndarray) -> list[np.ndarray]:
    idx = np.flatnonzero(flag)
    if idx.size == 0:
        return []
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > 2) + 1)
    if len(groups) > 1 and groups[0][0] == 0 and groups[-1][-1] == flag.size - 1:
        groups[0] = np.concatenate([groups.pop(), groups[0]])
    return groups


def flagged_reflectors(world, scans: list[Scan]) -> set[str]:
    """Ids of the reflectors the flagged clusters lie on; asserts every cluster lies on one."""
    centres = np.array([r.xy for r in world.reflectors])
    radius = np.array([r.diameter_m / 2 for r in world.reflectors])
    sigma = world.scanner.range_sigma_m
    seen = set()
    for s in scans:
        pts = hit_points(s)
        for g in clusters(s.flag):
            d = np.linalg.norm(pts[g][:, None, :] - centres[None], axis=2)
            k = int(np.argmin(d.mean(axis=0)))
            # the cluster lies on that reflector's surface (radius plus 3 sigma) and no single
            # beam strays beyond 5 sigma (per-beam 3-sigma excursions happen: 0.27 % each)
            assert abs(np.mean(d[:, k]) - radius[k]) <= 3 * sigma, (s.scanner, g)
            assert np.all(d[:, k] <= radius[k] + 5 * sigma), (s.scanner, g)
            seen.add(world.reflectors[k].id)
    return seen


@pytest.mark.parametrize("sid", STATIONS)
def test_station_scans_flag_true_reflectors_and_walls_block_them(paper_sim, sid):
    world = paper_sim.world
    st = world.station(sid)
    paper_sim.set_base_pose((*st.xy, st.yaw_rad))
    paper_sim.walls.set_all(0)
    seen_free = flagged_reflectors(world, paper_sim.scan(np.random.default_rng(1)))
    assert len(seen_free) >= 3, seen_free
    paper_sim.walls.set_all(None)
    seen_walls = flagged_reflectors(world, paper_sim.scan(np.random.default_rng(1)))
    paper_sim.walls.set_all(0)
    assert seen_walls <= seen_free
    assert len(seen_walls) < len(seen_free), (seen_free, seen_walls)


@pytest.fixture
def all_walls(paper_sim):
    """The shared Simulation with every wall built; torn down to no walls even if a test
    fails (the next test must not inherit them)."""
    paper_sim.walls.set_all(None)
    try:
        yield paper_sim
    finally:
        paper_sim.walls.set_all(0)


@pytest.mark.parametrize("sid", ["S1", "S8", "S13"])
def test_unflagged_ranges_agree_with_geometry(all_walls, sid):
    """Noisy ranges minus the exact ray distances are N(0, sigma^2)."""
    paper_sim = all_walls
    st = paper_sim.world.station(sid)
    paper_sim.set_base_pose((*st.xy, st.yaw_rad))
    scans = paper_sim.scan(np.random.default_rng(7))
    sigma = paper_sim.world.scanner.range_sigma_m
    for sc, sim_scanner in zip(scans, paper_sim.scanners, strict=True):
        exact, gid, _ = sim_scanner.cast(paper_sim.scan_model, paper_sim.scan_data)
        ret = np.isfinite(sc.ranges_m) & ~sc.flag
        z = (sc.ranges_m[ret] - exact[ret]) / sigma
        assert ret.sum() > 500
        assert abs(z.mean()) < 0.2 and 0.9 < z.std() < 1.1, (z.mean(), z.std())
        # beams without a return really met nothing within range
        none = ~np.isfinite(sc.ranges_m)
        rmax = paper_sim.world.scanner.range_max_m
        assert np.all(~np.isfinite(exact[none]) | (exact[none] > rmax))


def test_self_hits_are_reported_and_in_the_robot_quadrant(paper_sim):
    paper_sim.set_base_pose((3.3, 5.0, 0.0))
    for sc in paper_sim.scan(np.random.default_rng(0)):
        frac = sc.self_hit.mean()
        assert 0.15 < frac < 0.35, frac  # the chassis hides roughly the inner quadrant
        assert not np.any(sc.flag & sc.self_hit)
        r = sc.ranges_m[sc.self_hit]
        assert np.all(r < math.hypot(2.4, 1.4) + 0.1)


def test_same_seed_same_scan_other_seed_other_noise(paper_sim):
    paper_sim.set_base_pose((3.0, 6.0, 1.0))
    a = paper_sim.scan(np.random.default_rng(3))
    b = paper_sim.scan(np.random.default_rng(3))
    c = paper_sim.scan(np.random.default_rng(4))
    np.testing.assert_array_equal(a[0].ranges_m, b[0].ranges_m)
    assert not np.allclose(np.nan_to_num(a[0].ranges_m), np.nan_to_num(c[0].ranges_m))


def test_shiny_object_raises_false_flags(paper_world):
    from dataclasses import replace

    from twin.world.schema import WorldObject

    vest = WorldObject("vest", "box", (3.3, 7.6, 0.5), (0.3, 0.02, 0.5), 0.0, 0.9)
    world = replace(paper_world, objects=(vest,))
    with Simulation(world, threads=False) as sim:
        sim.set_base_pose((3.3, 5.0, math.pi / 2))
        scans = sim.scan(np.random.default_rng(0))
    pts = np.concatenate([hit_points(s)[s.flag] for s in scans])
    on_vest = (np.abs(pts[:, 0] - 3.3) < 0.31) & (np.abs(pts[:, 1] - 7.6) < 0.05)
    assert on_vest.sum() >= 5  # a flat shiny panel gives flags a localizer must reject


def test_intensity_falls_with_incidence(paper_sim):
    """Film echo is strongest head-on (beams near a reflector's centre)."""
    st = paper_sim.world.station("S5")
    paper_sim.set_base_pose((*st.xy, st.yaw_rad))
    sc = paper_sim.scan(np.random.default_rng(2))[0]
    g = max(clusters(sc.flag), key=len)
    amp = sc.intensity[g]
    mid = amp[len(amp) // 3: 2 * len(amp) // 3 + 1].mean()
    # the edge beams meet the film at grazing incidence: about 1.6x weaker here (seed 2);
    # 1.3x leaves room for the noise and still fails a flat (or rising) intensity
    assert mid > 1.3 * amp[[0, -1]].mean()
