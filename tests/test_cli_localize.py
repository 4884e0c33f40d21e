"""``twin scan`` -> ``twin localize`` end to end, and the one-line errors on bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from twin.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
WORLD = str(ROOT / "worlds" / "paper_workshop.yaml")
STATION = (3.3520, 3.8559, 90.0)  # S1 of Table 3, heading in degrees


def _write_true_map(path: Path, world) -> None:
    """The world's reflector xy as both the initial and the optimized map (zero covariance)."""
    doc = {"gauge": [world.reflectors[0].id, world.reflectors[1].id],
           "solver": {"iterations": 0, "rms_m": 0.0, "method": "lm", "loss": "linear"},
           "reflectors": [{"id": r.id, "diameter_m": r.diameter_m, "initial": list(r.xy),
                           "optimized": list(r.xy), "cov": [[0.0, 0.0], [0.0, 0.0]]}
                          for r in world.reflectors],
           "measurements": []}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


@pytest.fixture(scope="module")
def files(tmp_path_factory, paper_world) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("loc")
    _write_true_map(d / "map.yaml", paper_world)
    x, y, yaw = STATION
    assert main(["scan", "--world", WORLD, "--x", str(x), "--y", str(y), "--yaw", str(yaw),
                 "--yaw-deg", "--seed", "3", "--out", str(d / "scan.json")]) == 0
    return {"dir": d, "map": d / "map.yaml", "scan": d / "scan.json"}


def _localize(files: dict[str, Path], out: Path, *extra: str) -> int:
    return main(["localize", "--world", WORLD, "--map", str(files["map"]), "--scan",
                 str(files["scan"]), "--out", str(out), *extra])


@pytest.mark.parametrize("source", ["optimized", "initial"])
def test_scan_then_localize_global(files, capsys, source: str) -> None:
    out = files["dir"] / f"pose_{source}.json"
    assert _localize(files, out, "--map-source", source) == 0
    pose = json.loads(out.read_text())
    assert {"x", "y", "yaw", "cov", "status", "used", "residual_m"} <= set(pose)
    assert pose["status"] == "ok" and pose["method"] == "global"
    # the CRLB at S1 is ~0.7 mm (tests/test_localize_sim.py); 5 mm is ~7 sigma
    np.testing.assert_allclose([pose["x"], pose["y"]], STATION[:2], rtol=0, atol=0.005)
    np.testing.assert_allclose(pose["yaw"], math.radians(STATION[2]), rtol=0,
                               atol=math.radians(0.2))
    assert len(pose["used"]) >= 8 and 0 < pose["residual_m"] < 0.01
    assert np.array(pose["cov"]).shape == (3, 3)
    line = capsys.readouterr().out.strip().splitlines()
    assert len(line) == 1 and line[0].startswith("ok:") and "global" in line[0]


def test_localize_with_prior_tracks(files) -> None:
    out = files["dir"] / "pose_prior.json"
    x, y, yaw = STATION
    assert _localize(files, out, "--prior", str(x + 0.05), str(y - 0.04),
                     str(math.radians(yaw) + 0.01)) == 0
    pose = json.loads(out.read_text())
    assert pose["status"] == "ok" and pose["method"] == "tracking"
    np.testing.assert_allclose([pose["x"], pose["y"]], STATION[:2], rtol=0, atol=0.005)


@pytest.mark.parametrize("case", ["missing_scan", "missing_map", "malformed_scan", "bad_source",
                                  "prior_two", "prior_text", "missing_world", "bad_scanner"])
def test_bad_input_is_one_line_exit_2(files, capsys, case: str) -> None:
    d = files["dir"]
    out = d / f"never_{case}.json"
    args = {"world": WORLD, "map": str(files["map"]), "scan": str(files["scan"])}
    extra: list[str] = []
    if case == "missing_scan":
        args["scan"] = str(d / "nope.json")
    elif case == "missing_map":
        args["map"] = str(d / "nope.yaml")
    elif case == "malformed_scan":
        (d / "bad.json").write_text('{"scanners": [')
        args["scan"] = str(d / "bad.json")
    elif case == "bad_source":
        extra = ["--map-source", "surveyed"]
    elif case == "prior_two":
        extra = ["--prior", "1.0", "2.0"]
    elif case == "prior_text":
        extra = ["--prior", "1.0", "two", "0.5"]
    elif case == "missing_world":
        args["world"] = str(d / "nope_world.yaml")
    elif case == "bad_scanner":
        raw = json.loads(files["scan"].read_text())
        raw["scanners"][0]["name"] = "lidar_x"
        (d / "renamed.json").write_text(json.dumps(raw))
        args["scan"] = str(d / "renamed.json")
    capsys.readouterr()
    rc = main(["localize", "--world", args["world"], "--map", args["map"], "--scan",
               args["scan"], "--out", str(out), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("twin localize: error:"), err
    assert "Traceback" not in err[0]
    assert not out.exists()
