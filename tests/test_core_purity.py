"""The estimation core and the robot's software never import mujoco (they must run on a real
robot's data)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

TWIN = Path(__file__).resolve().parents[1] / "twin"
PURE = ("core", "robot")  # packages that must not import mujoco


@pytest.mark.parametrize("package", PURE)
def test_pure_modules_import_without_mujoco(package: str):
    mods = sorted(p.stem for p in (TWIN / package).glob("*.py") if p.stem != "__init__")
    assert len(mods) >= 3
    code = (
        "import sys, importlib\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'mujoco': raise ImportError('mujoco is blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        f"for m in {mods!r}: importlib.import_module('twin.{package}.' + m)\n"
        "assert 'mujoco' not in sys.modules\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("package", PURE)
def test_pure_sources_do_not_mention_mujoco_imports(package: str):
    for p in (TWIN / package).rglob("*.py"):
        assert not re.search(r"^\s*(import|from)\s+mujoco", p.read_text(), re.M), p
