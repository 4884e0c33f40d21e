"""Integrity on simulated scans (MuJoCo, the static sweep machinery): decoys beside the paper
world's reflectors and a moved reflector. At every station of the arrival plan (the walls of
the earlier stations printed) the fix is never "ok" with a position error above the print
tolerance, and the moved reflector is named when the fix sees it (issue 16, item 1)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twin.core.integrity import IntegrityConfig
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, LocalizerConfig
from twin.sim.simulation import Simulation
from twin.sweep.static import evaluate_static
from twin.world import World
from twin.world.localization import localizer_config
from twin.world.schema import WorldObject

TOL = IntegrityConfig(raim=True).print_tolerance_m


def _truth_map(world: World) -> LandmarkMap:
    return LandmarkMap(ids=tuple(r.id for r in world.reflectors),
                       xy_m=np.array([r.xy for r in world.reflectors], dtype=float),
                       diameter_m=np.array([r.diameter_m for r in world.reflectors]))


def _decoy(i: int, xy: tuple[float, float], off: float, ang: float) -> WorldObject:
    """A 0.08 m pole wrapped in reflective tape standing ``off`` from a reflector."""
    x, y = xy[0] + off * np.cos(ang), xy[1] + off * np.sin(ang)
    return WorldObject(f"decoy{i}", "cylinder", (float(x), float(y), 0.6), (0.04, 0.6), 0.0, 1.0)


def _config(world: World) -> LocalizerConfig:
    return dataclasses.replace(localizer_config(world), integrity=IntegrityConfig(raim=True))


def _rows(world: World, lmap: LandmarkMap, seed: int) -> list:  # type: ignore[type-arg]
    with Simulation(world) as sim:
        return evaluate_static(sim, world, lmap, np.random.SeedSequence(seed),
                               config=_config(world))


@pytest.fixture(scope="module")
def small_world(paper_world: World) -> World:
    # 1800 beams (0.2 deg): half the paper's resolution keeps the test quick
    return dataclasses.replace(paper_world, scanner=dataclasses.replace(paper_world.scanner,
                                                                        samples=1800))


def test_decoys_beside_reflectors_never_ok_above_tolerance(small_world: World) -> None:
    rng = np.random.default_rng(11)
    refl = small_world.reflectors
    # outward of the site (away from the plan's centre), so no decoy stands on a wall
    c = np.array(small_world.plan.origin_xy) + 0.5 * np.array(small_world.plan.size_xy)
    objs = []
    for i, r in enumerate(refl[2:], start=2):
        out = np.arctan2(r.xy[1] - c[1], r.xy[0] - c[0]) + rng.uniform(-0.6, 0.6)
        objs.append(_decoy(i, r.xy, float(rng.choice([0.12, 0.2, 0.3])), float(out)))
    world = dataclasses.replace(small_world, objects=tuple(objs))
    rows = _rows(world, _truth_map(world), 3)
    assert len(rows) == len(world.stations)
    for row in rows:
        if row.status == "ok":
            assert row.pos_error_m is not None and row.pos_error_m <= TOL, row


def test_moved_reflector_never_ok_above_tolerance(small_world: World) -> None:
    """l4 knocked 0.5 m after the survey: the map still has it at the old place."""
    lmap = _truth_map(small_world)
    j = lmap.ids.index("l4")
    refl = list(small_world.reflectors)
    x, y = refl[j].xy
    refl[j] = dataclasses.replace(refl[j], xy=(x + 0.5, y))
    world = dataclasses.replace(small_world, reflectors=tuple(refl))
    rows = _rows(world, lmap, 4)
    for row in rows:
        if row.status == "ok":
            assert row.pos_error_m is not None and row.pos_error_m <= TOL, row
        assert "l4" not in (row.matched_ids or "").split(","), row


def test_protection_level_bounds_the_error_without_faults(small_world: World) -> None:
    """No fault: every ok fix's error is within its protection level (the fault-free term
    K_ff sigma, 5.33 sigma, and the separation terms), on the static arrival plan."""
    with Simulation(small_world) as sim:
        loc = Localizer(_truth_map(small_world), sim.extrinsics(), _config(small_world))
        n_ok = 0
        for st in small_world.stations:
            T = np.array([st.xy[0], st.xy[1], st.yaw_rad])
            sim.set_base_pose(T)
            est = loc.localize(sim.scan(np.random.default_rng(len(st.id))))
            if est.status == "ok":
                n_ok += 1
                err = float(np.hypot(est.x - T[0], est.y - T[1]))
                assert err <= est.protection_level_m <= TOL, (st.id, err, est.protection_level_m)
    assert n_ok >= 10  # the walls are not printed: the clean site localizes everywhere
