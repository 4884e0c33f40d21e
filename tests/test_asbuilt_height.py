"""As-built QA judges the height that was asked for (issue 31): ``twin run --layers N`` prints N
layers, and a unit with N layers standing exactly where designed is not N layers "too low".

Bound: the walls here are laid at their design pose (no offset, no dz), so the height error is
exact up to float round-off; 2 cm is the issue's acceptance bound (the first of DIN 18202's
height tolerances for walls is of that order), far below one layer's 5 cm."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from twin.mission.asbuilt import measure_asbuilt, measure_unit, requested_height_m
from twin.sim.simulation import Simulation
from twin.world import World, load_world

ROOT = Path(__file__).resolve().parents[1]
HEIGHT_TOL_M = 0.02


@pytest.fixture(scope="module")
def world() -> World:
    return dataclasses.replace(load_world(ROOT / "worlds" / "paper_workshop.yaml"), faults=())


@pytest.mark.parametrize("layers", [2, 3])
def test_layer_cap_is_the_height_judged(world: World, layers: int) -> None:
    lh = world.walls.layer_height_m
    with Simulation(world, threads=False) as sim:
        sim.walls.set_layers("U1", layers)
        sim.walls.set_layers("U2", None)  # a wall standing before the mission: whole
        rep = measure_asbuilt(world, sim.walls, {"U1": "S1"}, layers)
        one = measure_unit(world, sim.walls, "U1", "S1", layers)
    by = {u.unit: u for u in rep.units}
    assert by["U1"].n_layers == layers
    assert abs(by["U1"].height_err_m) < HEIGHT_TOL_M
    assert one is not None and abs(one.height_err_m) < HEIGHT_TOL_M
    assert abs(by["U2"].height_err_m) < HEIGHT_TOL_M  # station "": judged at its full height
    np.testing.assert_allclose(requested_height_m(world, world.unit("U1"), layers),
                               layers * lh, atol=1e-12)


def test_a_stopped_print_still_shows_as_too_low(world: World) -> None:
    """Asked for all layers, printed 2: the wall is that much too low (no cap hides it)."""
    lh = world.walls.layer_height_m
    with Simulation(world, threads=False) as sim:
        sim.walls.set_layers("U1", 2)
        (u,) = measure_asbuilt(world, sim.walls, {"U1": "S1"}, None).units
    np.testing.assert_allclose(u.height_err_m, 2 * lh - world.walls.height_m, atol=1e-9)
    assert u.height_err_m < -HEIGHT_TOL_M
