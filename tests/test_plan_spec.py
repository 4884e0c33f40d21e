"""Plan spec validation: malformed specs get one-line errors naming file and key (fast)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from twin.errors import InputError
from twin.plan.spec import load_plan_spec

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "worlds" / "paper_workshop.yaml"
OK_CANDS = "candidates: {points: [{id: a, xy: [-1.0, 5.0]}]}\n"


def write(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "plan.yaml"
    p.write_text(f"base_world: {PAPER}\n" + body)
    return p


@pytest.mark.parametrize("body, key, expected", [
    ("colour: red\n" + OK_CANDS, "colour", "a known key"),
    ("candidates: {}\n", "candidates.regions", "at least one region, line or point"),
    ("candidates: {regions: [{polygon: [[0, 0], [1, 0]], spacing_m: 0.5}]}\n",
     "candidates.regions[0].polygon", "at least 3"),
    ("candidates: {regions: [{polygon: [[0, 0], [1, 0], [2, 0]], spacing_m: 0.5}]}\n",
     "candidates.regions[0].polygon", "non-zero area"),
    ("candidates: {regions: [{polygon: [[0, 0], [1, 0], [1, 1]], spacing_m: 0.01}]}\n",
     "candidates.regions[0].spacing_m", ">= 0.05"),
    ("candidates: {lines: [{points: [[0, 0], [0, 0]], spacing_m: 0.5}]}\n",
     "candidates.lines[0].points", "non-zero length"),
    ("candidates: {lines: [{points: [[0, 0], [1, 0]], spacing: 0.5}]}\n",
     "candidates.lines[0].spacing", "a known key"),
    ("candidates: {points: [{id: a, xy: [1, 2]}, {id: a, xy: [3, 4]}]}\n",
     "candidates.points[1].id", "a unique candidate id"),
    (OK_CANDS + "fixed: [l1, l42]\n", "fixed[1]", "a reflector id of the base world"),
    (OK_CANDS + "requirements: {k: 5}\n", "requirements.k", "an integer in [3, 4]"),
    (OK_CANDS + "requirements: {phases: some}\n", "requirements.phases", "one of all, arrival"),
    (OK_CANDS + "requirements: {max_gdop: 0.5}\n", "requirements.max_gdop", ">= 1.0"),
    (OK_CANDS + "requirements: {matching: {side_tol: 0.3}}\n", "requirements.matching.side_tol",
     "a known key"),
    (OK_CANDS + "requirements: {arm_postures: [waving]}\n", "requirements.arm_postures[0]",
     "a robot keyframe"),
    (OK_CANDS + "requirements: {one_out: maybe}\n", "requirements.one_out", "true or false"),
    (OK_CANDS + "objective: {kind: cheapest}\n", "objective.kind", "one of count, weighted"),
    (OK_CANDS + "objective: {costs: [{polygon: [[0, 0], [1, 0], [1, 1]], cost: 2}]}\n",
     "objective.costs", "no costs unless kind is weighted"),
    (OK_CANDS + "keep_out: {areas: [{name: x, polygon: [[0, 0], [1, 1]]}]}\n",
     "keep_out.areas[0].polygon", "at least 3"),
    (OK_CANDS + "optimizer: {time_limit_s: 0}\n", "optimizer.time_limit_s", ">= 0.1"),
    (OK_CANDS + "compare: nowhere.yaml\n", "compare", "an existing sweep spec"),
])
def test_malformed_spec_names_the_key(tmp_path: Path, body: str, key: str, expected: str) -> None:
    with pytest.raises(InputError) as ei:
        load_plan_spec(write(tmp_path, body))
    assert ei.value.key == key
    assert expected in ei.value.expected
    assert "\n" not in str(ei.value)


def test_missing_base_world(tmp_path: Path) -> None:
    p = tmp_path / "plan.yaml"
    p.write_text(OK_CANDS)
    with pytest.raises(InputError) as ei:
        load_plan_spec(p)
    assert ei.value.key == "base_world"


def test_examples_load() -> None:
    """Every example spec loads to what its file says: every candidate entry kept with its
    spacing and points, the base world resolved beside the file, fixed and requirements read
    (not left at the defaults)."""
    paths = sorted((ROOT / "plans").glob("*.yaml"))
    assert paths
    for p in paths:
        raw = yaml.safe_load(p.read_text())
        spec = load_plan_spec(p)
        assert spec.name == raw["name"]
        assert Path(spec.base_world) == (p.parent / raw["base_world"]).resolve()
        cand = raw["candidates"]
        assert len(spec.regions) == len(cand.get("regions", []))
        assert len(spec.lines) == len(cand.get("lines", []))
        assert len(spec.points) == len(cand.get("points", []))
        for got, want in zip(spec.regions, cand.get("regions", []), strict=True):
            assert got.polygon.name == want["name"] and got.spacing_m == want["spacing_m"]
            np.testing.assert_allclose(got.polygon.xy, want["polygon"],
                                       atol=0.0)  # copied numbers, exactly
        for got_l, want_l in zip(spec.lines, cand.get("lines", []), strict=True):
            assert got_l.name == want_l["name"] and got_l.spacing_m == want_l["spacing_m"]
            assert got_l.in_plan == want_l.get("in_plan", False)
            np.testing.assert_allclose(got_l.points, want_l["points"], atol=0.0)
        assert spec.fixed == tuple(raw.get("fixed", ()))
        req = raw.get("requirements", {})
        for key in ("k", "phases", "max_gdop", "min_spacing_m"):
            if key in req:
                assert getattr(spec.requirements, key) == req[key], key


def test_cli_one_line_error_exit_2(tmp_path: Path) -> None:
    p = write(tmp_path, OK_CANDS + "requirements: {k: 7}\n")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "twin.cli.main", "plan-layout", "--spec", str(p),
                        "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "requirements.k" in lines[0]
    assert not out.exists()  # nothing written half-way
