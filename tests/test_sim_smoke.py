"""Every world under worlds/ compiles into MuJoCo and steps without a warning."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.sim.simulation import Simulation
from twin.world import load_world

WORLDS = sorted((Path(__file__).resolve().parents[1] / "worlds").glob("*.yaml"))


@pytest.mark.parametrize("path", WORLDS, ids=[p.stem for p in WORLDS])
def test_world_compiles_and_steps_without_warnings(path):
    world = load_world(path)
    with Simulation(world, threads=False) as sim:
        for printed in (0, None):
            sim.reset()
            sim.walls.set_all(printed)
            sim.data.ctrl[sim.base_actuators] = (0.2, 0.1, 0.05)
            sim.step(500)
            sim.scan(np.random.default_rng(0))
            for data in (sim.data, sim.scan_data):
                warnings = {mujoco.mjtWarning(i).name: int(data.warning[i].number)
                            for i in range(len(data.warning)) if data.warning[i].number}
                assert not warnings, warnings
            assert np.all(np.isfinite(sim.data.qpos))


def test_each_scanner_casts_into_its_own_mjdata(paper_sim):
    """mj_multiRay allocates on the mjData's stack (not thread-safe): scanners that cast on
    the thread pool must not share one mjData (the cause of a rare non-determinism, issue 16)."""
    import numpy as np

    datas = paper_sim.scan_datas
    assert len(datas) == len(paper_sim.scanners)
    assert len({id(d) for d in datas}) == len(datas)
    paper_sim.sync_scan_model()
    for d in datas[1:]:
        np.testing.assert_array_equal(d.qpos, datas[0].qpos)
        np.testing.assert_array_equal(d.site_xpos, datas[0].site_xpos)
