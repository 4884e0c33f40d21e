"""A tiny ``mode: mission`` sweep end to end through the CLI: one layout, one seed, two
stations, fast printing, reduced beams; the rows carry the mission's own GDOP and residual."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

from twin.sweep.store import ResultStore

ROOT = Path(__file__).resolve().parents[1]
SPEC = """name: mission_smoke
base_world: {world}
mode: mission
map_source: optimized
seeds: [0]
mission:
  fast_print: true
  station_order: [S1, S2]
  scan_hz_driving: 10
  arrival.max_reapproaches: 1
params:
  layouts: [{{name: paper}}]
  scanner_samples: 720
"""
# filled from the mission; the rest needs the truth of the visible set (static mode only)
FILLED = ("station", "station_index", "phase", "n_visible", "n_matched", "matched_ids",
          "n_detections", "pos_error_m", "heading_error_rad", "status", "gdop_used",
          "residual_m", "printed")


def test_tiny_mission_sweep(tmp_path: Path) -> None:
    spec = tmp_path / "mission.yaml"
    spec.write_text(SPEC.format(world=ROOT / "worlds" / "paper_workshop.yaml"))
    out = tmp_path / "sweep"
    res = subprocess.run([sys.executable, "-m", "twin.cli.main", "sweep", str(spec), "--out",
                          str(out), "--no-progress", "--workers", "1"],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr
    with ResultStore.open_existing(out) as st:
        runs, rows = st.runs(), st.rows()
    assert [r["status"] for r in runs] == ["ok"], runs
    assert [r["station"] for r in rows] == ["S1", "S2"]
    for r in rows:
        for k in FILLED:
            assert r[k] is not None, (r["station"], k)
        if r["status"] == "ok":  # integrity: GDOP <= 6, mean residual <= 50 mm
            assert 0.0 < r["gdop_used"] <= 6.0 and 0.0 <= r["residual_m"] <= 0.05
        assert math.isfinite(r["pos_error_m"]) and r["pos_error_m"] < 0.05


def test_dotted_override_unknown_key_is_an_input_error(tmp_path: Path) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(SPEC.format(world=ROOT / "worlds" / "paper_workshop.yaml")
                    .replace("arrival.max_reapproaches", "arrival.max_reapproachez"))
    res = subprocess.run([sys.executable, "-m", "twin.cli.main", "sweep", str(spec), "--out",
                          str(tmp_path / "o"), "--no-progress"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert res.returncode == 2 and "arrival.max_reapproachez" in res.stderr + res.stdout
    assert not (tmp_path / "o").exists()
