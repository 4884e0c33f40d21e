"""The paper world file and the validating loader."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import PAPER_WORLD, paper_table

from twin.errors import InputError
from twin.world import load_world
from twin.world.units import UNIT_TYPES


def test_reflectors_are_table2_optimized(paper_world):
    rows = paper_table("table2_reflectors.csv")
    for row in rows:
        r = paper_world.reflector(row["reflector"])
        np.testing.assert_allclose(r.xy, (float(row["x_optimized_m"]), float(row["y_optimized_m"])),
                                   atol=1e-9)
    assert len(paper_world.reflectors) == len(rows) == 9


def test_stations_are_table3_truth(paper_world):
    rows = paper_table("table3_stations.csv")
    assert [s.id for s in paper_world.stations] == [r["station"] for r in rows]
    for row, s in zip(rows, paper_world.stations, strict=True):
        np.testing.assert_allclose(s.xy, (float(row["x_truth_m"]), float(row["y_truth_m"])),
                                   atol=1e-9)


def test_plan_size_and_placement(paper_world):
    plan = paper_world.plan
    assert sorted(plan.size_xy) == [4.96, 10.2]
    for s in paper_world.stations:
        assert plan.contains(*s.xy)
    for r in paper_world.reflectors:
        assert not plan.contains(*r.xy), r.id


def test_units_cover_the_five_types(paper_world):
    assert {u.type for u in paper_world.units} == set(UNIT_TYPES)
    assert len(paper_world.units) == 15
    assert paper_world.walls.height_m > paper_world.scanner.height_m


def _write(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load(PAPER_WORLD.read_text())
    mutate(data)
    p = tmp_path / "world.yaml"
    data["robot"]["model"] = str((PAPER_WORLD.parent / data["robot"]["model"]).resolve())
    p.write_text(yaml.safe_dump(data))
    return p


def _set(path: str, value):
    def mutate(d):
        keys = path.split(".")
        node = d
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        node[int(last) if last.isdigit() else last] = value
    return mutate


BAD = [
    ("unknown top key", lambda d: d.update(colour="red"), "colour"),
    ("unknown nested key", _set("scanner.sample", 10), "scanner.sample"),
    ("missing plan", lambda d: d.pop("plan"), "plan"),
    ("mistyped number", _set("walls.height_m", "tall"), "walls.height_m"),
    ("wrong vector", _set("reflectors.3.xy", [1.0]), "reflectors[3].xy"),
    ("duplicate reflector", _set("reflectors.3.id", "l2"), "reflectors[3]"),
    ("coincident reflectors", _set("reflectors.4.xy", [6.63, 7.98]), "reflectors[4].xy"),
    ("station outside plan", _set("stations.0.xy", [9.0, 3.0]), "stations[0].xy"),
    ("station on a wall", _set("stations.0.xy", [2.5, 3.0]), "stations[0].xy"),
    ("unknown unit", _set("stations.0.unit", "U99"), "stations[0].unit"),
    ("unit out of reach", _set("units.0.end", [2.0, 7.5]), "stations[0].unit"),
    ("bad unit type", _set("units.0.type", "round"), "units[0].type"),
    ("wall below scanner", _set("walls.height_m", 0.3), "walls.height_m"),
    ("R2000 sample limit", _set("scanner.samples", 25200), "scanner.samples"),
    ("bad side", _set("reflectors.5.side", "up"), "reflectors[5].side"),
]


@pytest.mark.parametrize(("case", "mutate", "key"), BAD, ids=[b[0] for b in BAD])
def test_malformed_world_names_file_and_key(tmp_path, case, mutate, key):
    p = _write(tmp_path, mutate)
    with pytest.raises(InputError) as err:
        load_world(p)
    assert err.value.source == str(p)
    assert err.value.key.startswith(key), (case, str(err.value))


def test_cli_prints_one_line_and_exits_2(tmp_path):
    p = _write(tmp_path, _set("walls.height_m", "tall"))
    out = tmp_path / "scan.json"
    proc = subprocess.run([sys.executable, "-m", "twin.cli.main", "scan", "--world", str(p),
                           "--x", "3", "--y", "4", "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "walls.height_m" in lines[0] and str(p) in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_unreadable_yaml(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(InputError, match="valid YAML"):
        load_world(p)
