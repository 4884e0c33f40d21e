"""Sweep spec validation and expansion (no simulation: fast)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from twin.errors import InputError
from twin.sweep.params import expand, grid_size
from twin.sweep.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "worlds" / "paper_workshop.yaml"
TWIN = [sys.executable, "-m", "twin.cli.main"]


def write(tmp_path: Path, body: str, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(f"base_world: {PAPER}\n" + body)
    return p


def error_of(path: Path) -> InputError:
    with pytest.raises(InputError) as ei:
        load_spec(path)
    return ei.value


@pytest.mark.parametrize("body, key, expected", [
    ("colour: red\n", "colour", "a known key"),
    ("params: {layouts: [{name: a, colour: red}]}\n", "params.layouts[0].colour", "a known key"),
    ("params: {wall_hieght_m: 2}\n", "params.wall_hieght_m", "a known key"),
    ("seeds: seven\n", "seeds", "a list"),
    ("seeds: [0, 1.5]\n", "seeds[1]", "integer"),
    ("mode: dynamic\n", "mode", "one of static, mission"),
    ("params: {scanner_samples: [720, 1.5]}\n", "params.scanner_samples[1]", "an integer"),
    ("params: {reflector_diameter_m: wide}\n", "params.reflector_diameter_m", "a finite number"),
    ("sampling: {kind: random, n: 3}\n", "sampling.seed", "required key is missing"),
    ("sampling: {kind: grid, n: 3}\n", "sampling.n", "no value with kind grid"),
    ("sampling: {kind: random, n: 5, seed: 1}\n", "sampling.n", "at most the 1 distinct points"),
    # a reflector on wall U1 (x = 2.0, y 2.0..3.3): the world loader's rule
    ("params: {layouts: [{name: a, add: [{id: w1, xy: [2.0, 2.5]}]}]}\n",
     "params.layouts[0].add[0].xy", "a place off wall unit U1"),
    # a reflector where the robot stands at S1
    ("params: {layouts: [{name: a}, {name: b, add: [{id: f1, xy: [3.35, 3.86]}]}]}\n",
     "params.layouts[1].add[0]", "clear of the station footprints"),
    ("params: {layouts: [{name: a, remove: [l42]}]}\n", "params.layouts[0].remove[0]",
     "the id of a reflector"),
    ("params: {layouts: [{name: a, add: [{id: l3, xy: [9, 9]}]}]}\n",
     "params.layouts[0].add[0].id", "a new reflector id"),
    ("params: {layouts: [{name: a, reflectors: [{id: a, xy: [-1, -1]}, {id: b, xy: [9, -1]}]}]}\n",
     "params.layouts[0]", "at least 3 reflectors"),
    ("params: {scanner_samples: 25200}\n", "params.scanner_samples", "252000"),
    ("params: {wall_height_m: 0.3}\n", "params.wall_height_m[0]", "above the scanner plane"),
    ("params: {station_order: [{name: x, order: [S1, S2]}]}\n", "params.station_order[0].order",
     "a permutation"),
])
def test_bad_spec_is_one_line_error(tmp_path: Path, body: str, key: str, expected: str) -> None:
    p = write(tmp_path, body)
    err = error_of(p)
    assert err.source == str(p)
    assert err.key == key
    assert expected in err.expected
    assert "\n" not in str(err)


def test_unknown_base_world(tmp_path: Path) -> None:
    p = tmp_path / "spec.yaml"
    p.write_text("base_world: ../nowhere/world.yaml\n")
    err = error_of(p)
    assert (err.source, err.key) == (str(p), "base_world")
    assert "an existing world file" in err.expected


def test_cli_bad_spec_exit_2_nothing_written(tmp_path: Path) -> None:
    p = write(tmp_path, "params: {layouts: [{name: a, add: [{id: w1, xy: [2.0, 2.5]}]}]}\n")
    out = tmp_path / "out"
    res = subprocess.run([*TWIN, "sweep", str(p), "--out", str(out)], capture_output=True,
                         text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert str(p) in lines[0] and "params.layouts[0].add[0].xy" in lines[0]
    assert not out.exists()


GRID = """
seeds: [0, 1, 2]
params:
  layouts:
    - {name: paper}
    - {name: gap, add: [{id: g1, xy: [3.05, 11.57]}]}
    - {name: ring, random: {count: 8, regions: [{min: [-1.5, -1.0], max: [7.5, 0.5]},
                                                {min: [6.3, 0.5], max: [7.5, 13.5]}],
                            min_spacing_m: 1.0, seed: 5}}
  scanner_samples: [720, 1800]
  wall_height_m: [1.0, 2.0]
"""


def test_grid_count_and_stable_hashes(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, GRID))
    runs = expand(spec)
    assert grid_size(spec) == 3 * 2 * 2
    assert len(runs) == 12 * 3
    assert len({r.run_key for r in runs}) == len(runs)
    assert len({r.point_key for r in runs}) == 12
    # the same spec written with other key order and formatting: same hashes
    other = write(tmp_path, "params:\n  wall_height_m: [1.0, 2.0]\n  scanner_samples: [720, 1800]\n"
                  + GRID.split("params:\n")[1].split("  scanner_samples")[0]
                  + "seeds: [0, 1, 2]\n", "other.yaml")
    assert [r.run_key for r in expand(load_spec(other))] == [r.run_key for r in runs]
    # and in another process
    code = ("import json, sys; from twin.sweep.spec import load_spec; "
            "from twin.sweep.params import expand; "
            "print(json.dumps([r.run_key for r in expand(load_spec(sys.argv[1]))]))")
    res = subprocess.run([sys.executable, "-c", code, str(tmp_path / "spec.yaml")],
                         capture_output=True, text=True, check=True, timeout=60)
    assert json.loads(res.stdout) == [r.run_key for r in runs]
    # a changed value changes the hashes of its points only
    changed = load_spec(write(tmp_path, GRID.replace("1800", "3600"), "changed.yaml"))
    keys = {r.run_key for r in expand(changed)}
    assert len(keys & {r.run_key for r in runs}) == 18  # the 720-beam half is the same


def test_random_layout_and_sampling_deterministic(tmp_path: Path) -> None:
    body = GRID + "sampling: {kind: random, n: 5, seed: 3}\n"
    a = expand(load_spec(write(tmp_path, body, "a.yaml")))
    b = expand(load_spec(write(tmp_path, body, "b.yaml")))
    assert [r.run_key for r in a] == [r.run_key for r in b]
    assert len({r.point_key for r in a}) == 5 and len(a) == 15
    c = expand(load_spec(write(tmp_path, body.replace("seed: 3", "seed: 4"), "c.yaml")))
    assert {r.point_key for r in c} != {r.point_key for r in a}
    grid_points = {r.point_key for r in expand(load_spec(write(tmp_path, GRID, "g.yaml")))}
    assert {r.point_key for r in a} <= grid_points
    ring = next(lay for lay in load_spec(tmp_path / "a.yaml").layouts if lay.name == "ring")
    assert len(ring.reflectors) == 8
    xy = [(x, y) for _, x, y in ring.reflectors]
    assert min(((x1 - x2) ** 2 + (y1 - y2) ** 2) ** 0.5
               for i, (x1, y1) in enumerate(xy) for (x2, y2) in xy[i + 1:]) >= 1.0


def test_example_specs_load() -> None:
    for p in sorted((ROOT / "sweeps").glob("*.yaml")):
        spec = load_spec(p)
        assert expand(spec), p
    smoke = load_spec(ROOT / "sweeps" / "smoke.yaml")
    assert len(expand(smoke)) <= 8
    assert dict(smoke.axes)["scanner_samples"] == (720,)
