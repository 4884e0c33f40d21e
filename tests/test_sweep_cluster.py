"""A sweep on a local multi-node Ray cluster (ray.cluster_utils.Cluster) survives a worker
node killed mid-sweep: every run is stored exactly once, ok (issue 16, item 6). The tasks
carry the robot model files and the twin package travels as a runtime-env module.

Marked slow: a three-node cluster takes tens of seconds to start on a loaded machine.
"""

from __future__ import annotations

import importlib.util
import sqlite3
import threading
import time
from pathlib import Path

import pytest
from conftest import ROOT

from twin.sweep.payload import localize_model, model_files

SMOKE = ROOT / "sweeps" / "smoke.yaml"


def test_model_files_travel_with_the_task(tmp_path: Path) -> None:
    model = ROOT / "models" / "robot" / "robot.xml"
    files = model_files(str(model))
    assert {"robot.xml", "scene.xml"} <= set(files) and "README.md" not in files
    doc = localize_model({"robot": {"model": str(model)}, "name": "x"}, files)
    local = Path(doc["robot"]["model"])
    assert local != model and local.read_bytes() == model.read_bytes()
    assert (local.parent / "scene.xml").read_bytes() == model.with_name("scene.xml").read_bytes()


def _n_stored(out: Path) -> int:
    db = out / "results.sqlite"
    if not db.is_file():
        return 0
    try:
        con = sqlite3.connect(str(db), timeout=1.0)
        try:
            return int(con.execute("SELECT count(*) FROM runs").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray not installed")
def test_sweep_survives_a_killed_node(tmp_path: Path) -> None:
    from ray.cluster_utils import Cluster

    from twin.sweep.executor import run_sweep
    from twin.sweep.spec import load_spec

    spec = load_spec(SMOKE)
    out = tmp_path / "sweep"
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    try:
        victim = cluster.add_node(num_cpus=1)
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        errors: list[BaseException] = []

        def sweep() -> None:
            try:
                run_sweep(spec, out, workers=2, backend="ray", address=cluster.address,
                          progress=False)
            except BaseException as exc:  # reported by the main thread
                errors.append(exc)

        th = threading.Thread(target=sweep)
        th.start()
        # kill the node once the first run is stored: the other runs are in flight on both
        # workers then (4 runs, 2 CPUs, a run takes seconds)
        t_end = time.monotonic() + 300
        while time.monotonic() < t_end and not _n_stored(out):
            time.sleep(0.2)
        assert _n_stored(out) < 4
        cluster.remove_node(victim)
        th.join(timeout=600)
        assert not th.is_alive() and not errors, errors
    finally:
        cluster.shutdown()
    con = sqlite3.connect(str(out / "results.sqlite"))
    runs = con.execute("SELECT run_key, status, attempts FROM runs").fetchall()
    con.close()
    assert len(runs) == 4  # smoke: 2 layouts x 2 seeds
    assert len({r[0] for r in runs}) == 4
    assert all(status == "ok" and attempts == 1 for _, status, attempts in runs), runs
