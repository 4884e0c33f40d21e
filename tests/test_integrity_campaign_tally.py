"""The integrity campaign's tally (scripts/integrity_campaign.py, issue 27 item 3): the
initial global fix and every relocalization are fixes (heard from the mission's events, with
the truth of their instant), not stations; a PL miss is an error above a FINITE protection
level whatever the status, an HMI one with status ok."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import integrity_campaign as ic  # noqa: E402


def test_global_fixes_are_heard_with_the_truth_of_their_instant() -> None:
    g = ic.GlobalFixes()
    g.on_truth(0.0, np.array([1.0, 2.0, 0.0]))
    g.on_fix(0.0, 0.02)
    g.on_event(0.0, "", "reset", "global ok")
    g.on_estimate(0.0, np.array([1.03, 2.04, 0.0]), np.eye(3), "ok")
    g.on_estimate(0.1, np.array([5.0, 5.0, 0.0]), np.eye(3), "tracking")  # not a fix
    g.on_truth(3.0, np.array([4.0, 4.0, 0.0]))
    g.on_event(3.0, "", "relocalized", f"ok {math.inf!r}")
    g.on_estimate(3.0, np.array([4.0, 4.01, 0.0]), np.eye(3), "tracking")
    g.on_station_start(4.0, "S1")  # every other callback is a no-op
    assert [r["station"] for r in g.rows] == ["initial", "reloc@3.0"]
    assert abs(g.rows[0]["pos_err_m"] - 0.05) < 1e-12 and g.rows[0]["pl_m"] == 0.02
    assert abs(g.rows[1]["pos_err_m"] - 0.01) < 1e-12 and math.isinf(g.rows[1]["pl_m"])


def test_tally_counts_global_fixes_and_pl_misses() -> None:
    def row(st: str, status: str, err: float, pl: float, printed: bool = False) -> dict:  # type: ignore[type-arg]
        return {"station": st, "status": status, "printed": printed, "pos_err_m": err,
                "pl_m": pl, "placement_m": 0.005, "tol_m": 0.012, "measured": True}
    rows = [row("S1", "ok", 0.004, 0.01, True), row("S2", "degraded", 0.2, 0.05),
            row("S3", "degraded", 0.2, math.inf), row("initial", "ok", 0.11, 0.05),
            row("reloc@2.0", "ok", 0.001, 0.01)]
    t = ic.tally(rows)
    assert t["stations"] == 3 and t["fixes"] == 5 and t["global_fixes"] == 2
    assert t["finite_pl"] == 4 and t["pl_miss"] == 2 and t["hmi"] == 1 and t["ok"] == 3
    assert t["printed"] == 1 and t["wrong_prints"] == 0
