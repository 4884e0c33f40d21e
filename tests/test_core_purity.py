"""The estimation core never imports mujoco (it must run on a real robot's data)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "twin" / "core"


def test_core_modules_import_without_mujoco():
    mods = sorted(p.stem for p in CORE.glob("*.py") if p.stem != "__init__")
    assert len(mods) >= 3
    code = (
        "import sys, importlib\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'mujoco': raise ImportError('mujoco is blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        f"for m in {mods!r}: importlib.import_module('twin.core.' + m)\n"
        "assert 'mujoco' not in sys.modules\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_core_sources_do_not_mention_mujoco_imports():
    for p in CORE.glob("*.py"):
        assert not re.search(r"^\s*(import|from)\s+mujoco", p.read_text(), re.M), p
