"""The Table 3 analysis of scripts/fit_paper.py: the paper's own statistics (the fit's targets)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import fit_paper  # noqa: E402


def test_targets_and_rigid_residual_match_the_issue() -> None:
    truth, est = fit_paper.table3()
    s = fit_paper.stats({m: e - truth for m, e in est.items()})
    # the issue: 254 / 326 mm mean error, 149 / 191 mm after the best rigid transform; the
    # paper: -21 % (Table 3 gives 22.2 %); rounding of the published figures: 1 mm, 1 point
    np.testing.assert_allclose(s[:2] * 1e3, [326.2, 253.8], atol=1.0)
    np.testing.assert_allclose(s[6] * 100, 22.2, atol=1.0)
    r = [fit_paper.rigid_residual(est[m], truth) * 1e3 for m in ("original", "optimized")]
    np.testing.assert_allclose(r, [191.0, 148.8], atol=1.0)
    # a frame offset dominates: the mean +y offset is over 3/4 of each map's mean error
    # (258 / 326 and 213 / 254 mm), the mean x offset under 1/5
    assert s[3] > 0.75 * s[0] and s[5] > 0.75 * s[1]
    assert abs(s[2]) < 0.2 * s[0] and abs(s[4]) < 0.2 * s[1]


def test_rigid_residual_is_zero_for_a_rigid_motion() -> None:
    rng = np.random.default_rng(1)
    truth = rng.uniform(0, 10, (15, 2))
    c, s_ = np.cos(0.1), np.sin(0.1)
    est = truth @ np.array([[c, -s_], [s_, c]]).T + (0.3, -0.2)
    assert fit_paper.rigid_residual(est, truth) < 1e-9
