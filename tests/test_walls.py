"""Printed walls: the lighter scan model sees exactly what the full model sees."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from twin.sim.simulation import Simulation
from twin.sim.wall_chunks import layer_chunks


@pytest.fixture(scope="module")
def sim_off_boundary(paper_world):
    # A scan height inside a layer (0.42 m): the full model's mesh faces are then never grazed.
    world = replace(paper_world, scanner=replace(paper_world.scanner, height_m=0.42))
    with Simulation(world, threads=False) as sim:
        yield sim


def _cast_full(sim, k):
    """Cast scanner k in the full (view) model against every geom group (no culling)."""
    s = sim.scanners[k]
    m, d = sim.view_model, sim.view()
    site = m.site(f"{s.name}_site").id
    vec = s._local @ d.site_xmat[site].reshape(3, 3).T
    n = vec.shape[0]
    gid = np.empty(n, np.int32)
    dist = np.empty(n)
    # Leave out only the collision-only group (never visible, alpha 0 when disabled anyway).
    groups = np.array([1, 1, 1, 0, 1, 1], np.uint8)
    mujoco.mj_multiRay(m, d, d.site_xpos[site], vec.ravel(), groups, 1, m.body(s.name).id, gid,
                       dist, None, n, 30.0)
    return np.where(gid >= 0, dist, np.inf)


@pytest.mark.parametrize("printed", [0.0, 3.0, 8.6, 9.0, 12.5, None])
@pytest.mark.parametrize("sid", ["S1", "S7", "S12"])
def test_scan_model_matches_full_model(sim_off_boundary, printed, sid):
    sim = sim_off_boundary
    st = sim.world.station(sid)
    sim.set_base_pose((*st.xy, st.yaw_rad + 0.1))
    sim.walls.set_all(printed)
    for k, s in enumerate(sim.scanners):
        sim.sync_scan_model()
        fast, _, _ = s.cast(sim.scan_model, sim.scan_data)
        full = _cast_full(sim, k)
        np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(full))
        both = np.isfinite(fast)
        np.testing.assert_allclose(fast[both], full[both], atol=1e-6)
    sim.walls.set_all(0)


def test_walls_grow_chunk_by_chunk(paper_world):
    with Simulation(paper_world, threads=False) as sim:
        unit = paper_world.units[1]
        L = unit.geometry.length_m
        chunks = layer_chunks(unit, paper_world.walls.n_layers, 0.6)
        gid = {c.name: sim.view_model.geom(c.name).id for c in chunks}
        sim.walls.set_progress(unit.id, 1.5 * L)  # one and a half layers
        shown = {c.name for c in chunks if sim.view_model.geom_rgba[gid[c.name], 3] > 0}
        expected = {c.name for c in chunks if c.layer == 0 or (c.layer == 1 and c.s1_m <= 0.5 * L)}
        assert shown == expected
        assert sim.walls.printed_layers(unit.id) == pytest.approx(1.5)


def test_printed_wall_blocks_the_robot(paper_world):
    """Collision boxes are real obstacles once a unit is printed (base pushed into U4)."""
    with Simulation(paper_world, threads=False) as sim:
        st = paper_world.station("S4")
        for printed in (False, True):
            sim.reset()
            sim.walls.set_all(None if printed else 0)
            sim.set_base_pose((*st.xy, st.yaw_rad))
            sim.data.ctrl[sim.base_actuators] = (0.0, -0.5, 0.0)  # drive towards the wall
            sim.step(2000)  # 4 s
            y = sim.base_pose()[1]
            wall_face = 1.49 + 0.06
            if printed:
                assert y - 1.2 > wall_face - 0.03  # stopped at the wall (contact margin)
            else:
                assert y - 1.2 < wall_face - 0.5  # drove on through the empty plan


def test_offset_moves_the_unit_for_scans(paper_world):
    with Simulation(paper_world, threads=False) as sim:
        st = paper_world.station("S4")
        sim.set_base_pose((*st.xy, st.yaw_rad))
        sim.walls.set_all(None)
        sim.sync_scan_model()
        before = sim.scanners[0].cast(sim.scan_model, sim.scan_data)[0]
        sim.walls.set_offset("U4", np.array([0.0, -0.03, 0.0]))
        sim.sync_scan_model()
        after = sim.scanners[0].cast(sim.scan_model, sim.scan_data)[0]
        ids_after = sim.scanners[0].cast(sim.scan_model, sim.scan_data)[1]
        names = [sim.scan_model.geom(int(g)).name if g >= 0 else "" for g in ids_after]
        on_u4 = np.array([n.startswith("wall_U4") for n in names])
        assert on_u4.sum() > 20
        # U4 runs along x: a beam at world angle a travels 0.03 / |sin a| further to the
        # wall moved 3 cm away (only beams that still meet U4 after the move)
        a = sim.scanners[0].angles_rad + sim.scanners[0].pose_world(sim.scan_data)[2]
        with np.errstate(invalid="ignore"):
            delta = after - before  # inf - inf where a beam meets nothing either time
        still = on_u4 & (np.abs(np.sin(a)) > 0.3) & np.isfinite(delta)
        assert still.sum() > 20
        np.testing.assert_allclose(delta[still] * np.abs(np.sin(a[still])), 0.03, atol=1e-6)


@pytest.mark.parametrize(("layers", "height_m"), [(0.0, 0.0), (0.5, 0.05), (3.0, 0.15),
                                                  (3.2, 0.20), (20.0, 1.0)])
def test_collision_boxes_stand_as_high_as_the_layers_begun(paper_world, layers, height_m):
    with Simulation(paper_world, threads=False) as sim:
        sim.walls.set_layers("U4", layers)
        gid = sim.model.geom("wallcol_U4_00").id
        on = sim.model.geom_contype[gid] != 0
        assert on == (height_m > 0)
        if on:
            np.testing.assert_allclose(2 * sim.model.geom_size[gid, 2], height_m, atol=1e-12)
            np.testing.assert_allclose(sim.model.geom_pos[gid, 2], height_m / 2, atol=1e-12)


def test_chunk_mesh_equals_trimesh_boxes(paper_world) -> None:
    """The numpy-built chunk solid is exactly trimesh's boxes concatenated (outward faces)."""
    import trimesh

    from twin.sim.wall_chunks import chunk_mesh, chunk_pieces

    for unit in paper_world.units[:6]:
        for ch in layer_chunks(unit, 2, 0.25)[::3]:
            got = chunk_mesh(unit, ch, 0.1, 0.05, 0.1)
            parts = []
            for centre, yaw, length in chunk_pieces(unit, ch, 0.1):
                T = np.eye(4)
                T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
                T[:3, 3] = (centre[0], centre[1], 0.075)
                parts.append(trimesh.creation.box(extents=(length, 0.1, 0.05), transform=T))
            ref = trimesh.util.concatenate(parts)
            np.testing.assert_allclose(got.vertices, ref.vertices, atol=1e-12)
            np.testing.assert_array_equal(got.faces, ref.faces)
            assert got.volume > 0.0


def test_stepped_model_has_no_render_only_geoms(paper_world):
    """mj_step computes every geom's pose each step: the stepped model carries the walls'
    collision boxes but none of the render chunks, which the view model keeps."""
    with Simulation(paper_world, threads=False) as sim:
        names = {sim.model.geom(g).name for g in range(sim.model.ngeom)}
        view = {sim.view_model.geom(g).name for g in range(sim.view_model.ngeom)}
        chunks = {c.name for u in paper_world.units
                  for c in layer_chunks(u, u.n_layers(paper_world.walls), 0.6)}
        assert chunks <= view and not chunks & names
        assert {n for n in view if n.startswith("wallcol_")} <= names
        assert sim.model.nq == sim.view_model.nq


def _site_changes(sim: Simulation) -> None:
    """Walls printed, a unit misplaced, a chunk laid off its design, faults started."""
    from twin.sim.faults import FaultSchedule

    sim.walls.set_progress("U1", 2.5 * sim.walls.length_m["U1"])
    sim.walls.set_offset("U4", np.array([0.02, -0.03, 0.01]))
    sim.walls.set_layers("U4", 3.0)
    ch = sim.walls.chunks["U4"][1]
    sim.walls.place_chunk("U4", ch.name, np.array([0.05, 0.01, 0.002]), 0.004)
    FaultSchedule.of(sim).apply(sim, 0.0, "S1")


def test_view_built_late_shows_what_one_built_first_shows(tmp_path):
    """The view model is compiled on its first use: built after the walls grew, a unit moved,
    a chunk was laid elsewhere and faults hid, moved and added reflectors, it shows exactly
    what a view model bound from the start shows."""
    from conftest import mutated_paper_world

    from twin.world import load_world

    def faults(d):
        d["faults"] = [
            {"kind": "reflector_moved", "reflector": "l9", "xy": [-1.8, 2.5], "at": {"time_s": 0}},
            {"kind": "reflector_removed", "reflector": "l2", "at": {"time_s": 0}},
            {"kind": "spurious_targets", "xy": [[0.25, 0.2]], "at": {"time_s": 0}}]

    world = load_world(mutated_paper_world(tmp_path, faults))
    with Simulation(world, threads=False) as early, Simulation(world, threads=False) as late:
        early.view()  # bound before any change
        for sim in (early, late):
            sim.set_base_pose((3.0, -1.0, 0.4))
            _site_changes(sim)
        a, b = early.view(), late.view()
        for f in ("geom_pos", "geom_quat", "geom_rgba", "geom_contype", "geom_size", "body_pos"):
            np.testing.assert_array_equal(getattr(late.view_model, f),
                                          getattr(early.view_model, f), err_msg=f)
        np.testing.assert_allclose(b.geom_xpos, a.geom_xpos, rtol=0, atol=1e-12)
        assert late.view_model.geom_rgba[late.view_model.geom("reflector_l2").id, 3] == 0


@pytest.mark.parametrize("flush", [False, True])
def test_flush_ends_stop_the_solid_at_the_path_ends(paper_world, flush):
    """Every chunk's boxes (and the collision boxes) span the path plus half the thickness at
    both ends, or, for a ``flush_ends`` unit, exactly the path at its two ends."""
    from twin.sim.wall_chunks import chunk_pieces

    unit = replace(paper_world.units[0], flush_ends=flush)
    t = unit.wall_thickness_m(paper_world.walls)
    (poly,) = unit.geometry.polylines
    d = (poly[-1] - poly[0]) / np.linalg.norm(poly[-1] - poly[0])
    ext = []
    for ch in layer_chunks(unit, 1, 0.4):
        for centre, _yaw, length in chunk_pieces(unit, ch, t):
            s = float((centre - poly[0]) @ d)
            ext.append((s - 0.5 * length, s + 0.5 * length))
    lo, hi = min(e[0] for e in ext), max(e[1] for e in ext)
    over = 0.0 if flush else 0.5 * t
    np.testing.assert_allclose([lo, hi], [-over, unit.geometry.length_m + over], atol=1e-9)
    world = replace(paper_world, units=(unit, *paper_world.units[1:]))
    with Simulation(world, threads=False) as sim:
        m = sim.model
        g = m.geom(f"wallcol_{unit.id}_00")
        np.testing.assert_allclose(2 * g.size[0], unit.geometry.length_m + 2 * over, atol=1e-9)
