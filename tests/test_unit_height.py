"""A unit's own height (``height_m``, e.g. a window's sill): loader checks and its layers."""

from __future__ import annotations

import copy
from typing import Any

import pytest
import yaml
from conftest import PAPER_WORLD

from twin.errors import InputError
from twin.tools.validate import dump_yaml
from twin.world import load_world

BASE: dict[str, Any] = yaml.safe_load(PAPER_WORLD.read_text())
UNIT = 1  # the unit given a height of its own (index in the paper world's units)


def _world_with(tmp_path, height: Any):
    d = copy.deepcopy(BASE)
    d["units"][UNIT]["height_m"] = height
    d["robot"]["model"] = str((PAPER_WORLD.parent / d["robot"]["model"]).resolve())
    p = tmp_path / "w.yaml"
    p.write_text(dump_yaml(d, sort_keys=False))
    return load_world(p)


def test_old_world_files_have_no_unit_heights(paper_world):
    assert all(u.height_m is None for u in paper_world.units)
    assert all(u.n_layers(paper_world.walls) == paper_world.walls.n_layers
               for u in paper_world.units)


def test_height_m_gives_the_units_layer_count(tmp_path, paper_world):
    w = _world_with(tmp_path, 0.42)
    u = w.units[UNIT]
    assert u.height_m == pytest.approx(0.42)
    assert u.n_layers(w.walls) == 8 < w.walls.n_layers  # round(0.42 / 0.05)
    assert u.wall_height_m(w.walls) == pytest.approx(0.42)
    assert w.units[0].n_layers(w.walls) == paper_world.walls.n_layers
    assert _world_with(tmp_path, 0.01).units[UNIT].n_layers(w.walls) == 1  # at least one
    full = _world_with(tmp_path, BASE["walls"]["height_m"]).units[UNIT]
    assert full.n_layers(w.walls) == w.walls.n_layers


@pytest.mark.parametrize("bad", [0.0, -0.2, 1.5, "high", True])
def test_height_m_out_of_range_is_one_line_error(tmp_path, bad):
    with pytest.raises(InputError) as e:
        _world_with(tmp_path, bad)
    msg = str(e.value)
    assert f"units[{UNIT}].height_m" in msg and "\n" not in msg


def test_walls_of_a_lower_unit_stop_at_its_height(tmp_path):
    from twin.sim.simulation import Simulation
    from twin.sim.wall_chunks import chunk_name

    w = _world_with(tmp_path, 0.42)
    u, other = w.units[UNIT], w.units[0]
    n, L, lh = u.n_layers(w.walls), u.geometry.length_m, w.walls.layer_height_m
    with Simulation(w, threads=False) as sim:
        names = {sim.view_model.geom(g).name for g in range(sim.view_model.ngeom)}
        assert chunk_name(u.id, n - 1, 0) in names and chunk_name(u.id, n, 0) not in names
        assert chunk_name(other.id, w.walls.n_layers - 1, 0) in names
        sim.walls.set_progress(u.id, 100.0 * L)  # far more than the unit has
        assert sim.walls.printed_layers(u.id) == pytest.approx(n)
        col = sim.model.geom(f"wallcol_{u.id}_00").id
        assert sim.model.geom_size[col, 2] == pytest.approx(0.5 * n * lh)
        sim.walls.set_all(0)
        sim.walls.set_all(None)
        assert sim.walls.printed_layers(u.id) == pytest.approx(n)
        assert sim.walls.printed_layers(other.id) == pytest.approx(w.walls.n_layers)
        sim.walls.set_layers(u.id, w.walls.n_layers)  # the world's count: clipped
        assert sim.walls.printed_layers(u.id) == pytest.approx(n)


@pytest.mark.parametrize(("cap", "expected"), [(None, 8), (5, 5)])
def test_printer_prints_the_units_own_layers(tmp_path, cap, expected):
    """A real mission (fast printing) over the two units' stations: the 0.42 m unit stands
    with its own 8 layers (or the --layers cap), the other with the world's (or the cap).
    Read off the simulation's walls, not from the printer's own arithmetic."""
    from twin.mission.config import MissionConfig
    from twin.mission.loop import mission_world, run_mission
    from twin.mission.maps import landmark_maps, survey_map
    from twin.sim.simulation import Simulation

    w = _world_with(tmp_path, 0.42)
    low, other = w.units[UNIT], w.units[0]
    order = tuple(next(s.id for s in w.stations if s.unit == u.id) for u in (other, low))
    seed = 2  # a seed whose two stations both localize well enough to print (checked below)
    lmap = landmark_maps(w, survey_map(w, seed))["optimized"]
    cfg = MissionConfig(fast_print=True, scan_hz_driving=10.0, layers=cap, station_order=order)
    with Simulation(mission_world(w, cfg)) as sim:
        res = run_mission(w, lmap, cfg, seed, progress=False, sim=sim)
        assert [s.printed for s in res.stations] == [True, True], \
            [s.skip_reason for s in res.stations]
        assert sim.walls.printed_layers(low.id) == pytest.approx(expected)
        full = w.walls.n_layers if cap is None else min(cap, w.walls.n_layers)
        assert sim.walls.printed_layers(other.id) == pytest.approx(full)
