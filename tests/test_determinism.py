"""Determinism (issue 16, item 5): one reduced mission, run three times with one seed, writes
the same bytes in every output file except the wall-clock fields of summary.json.

The cause of the rare difference seen on main (1 initial-map mission in 17 differed from S5
on) was a data race: the two scanners cast on a thread pool into ONE mjData, and
mj_multiRay allocates its per-geom buffers on that mjData's stack (see
twin/sim/simulation.py). This test runs the threaded path; the race was rare (not seen in
6000 double scans here), so a pass is necessary, not sufficient: the structural check is
tests/test_sim_smoke.py::test_each_scanner_casts_into_its_own_mjdata.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import PAPER_WORLD

from twin.cli.main import main

WALL_CLOCK = ("wall_s", "real_time_factor")


def _outputs(d: Path) -> dict[str, bytes]:
    out = {}
    for p in sorted(d.rglob("*")):
        if not p.is_file():
            continue
        data = p.read_bytes()
        if p.name == "summary.json":
            doc = json.loads(data)
            for k in WALL_CLOCK:
                doc.pop(k, None)
            data = json.dumps(doc, sort_keys=True).encode()
        out[str(p.relative_to(d))] = data
    return out


@pytest.mark.numeric
def test_three_runs_write_the_same_bytes(tmp_path: Path) -> None:
    world = str(PAPER_WORLD)
    assert main(["map", "--world", world, "--seed", "2", "--out", str(tmp_path / "m.yaml")]) == 0
    runs = []
    for i in range(3):
        out = tmp_path / f"run{i}"
        assert main(["run", "--world", world, "--map", str(tmp_path / "m.yaml"), "--seed", "2",
                     "--fast", "--samples", "720", "--scan-rate", "10", "--layers", "1",
                     "--stations", "S1,S2", "--no-progress", "--out", str(out)]) == 0
        runs.append(_outputs(out))
    assert set(runs[0]) >= {"stations.csv", "summary.json", "traj_est.tum", "traj_truth.tum"}
    for other in runs[1:]:
        assert other.keys() == runs[0].keys()
        for name, data in runs[0].items():
            assert other[name] == data, name
