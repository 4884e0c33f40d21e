"""The emulated other host of ``make test``'s numeric pass: scripts/npy_other_host.py names
numpy's dispatched features above its baseline, numpy accepts them (no warning, no error) and
runs with every one of them off."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from npy_other_host import dispatched_features  # noqa: E402

PROBE = ("import numpy, sys; from numpy._core import _multiarray_umath as m; "
         "on = [f for f in sys.argv[1:] if m.__cpu_features__.get(f)]; print(on)")


def test_the_named_features_are_dispatched_and_can_all_be_disabled() -> None:
    from numpy._core import _multiarray_umath as m

    names = dispatched_features()
    assert set(names) <= set(m.__cpu_dispatch__) and not set(names) & set(m.__cpu_baseline__)
    out = subprocess.run(
        [sys.executable, "-W", "error", "-c", PROBE, *names], capture_output=True, text=True,
        env={**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(names)}, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr  # every one of them off
