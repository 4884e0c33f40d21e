"""Model files carried inside a sweep task, so a Ray node needs no copy of the repository.

The parent reads the robot model's directory (``robot.xml``, ``scene.xml`` and any mesh or
texture beside them) into the task as base64; a worker writes them once per process into a
temporary directory named by their digest and points the world document's ``robot.model``
there. The results do not change: the same bytes are compiled.
"""

from __future__ import annotations

import base64
import copy
import hashlib
import tempfile
from pathlib import Path
from typing import Any

#: Assumption: a robot model directory of a few MB at most (ours is 30 kB); larger files
#: (documentation renders) are not model assets and stay home.
MAX_ASSET_BYTES = 16 * 1024 * 1024
_DIRS: dict[str, Path] = {}


def model_files(model_path: str) -> dict[str, str]:
    """Every file beside the robot model (not ``*.md``), name -> base64 content."""
    d = Path(model_path).parent
    out = {}
    for p in sorted(d.iterdir()):
        if p.is_file() and p.suffix != ".md" and p.stat().st_size <= MAX_ASSET_BYTES:
            out[p.name] = base64.b64encode(p.read_bytes()).decode("ascii")
    return out


def localize_model(doc: dict[str, Any], files: dict[str, str]) -> dict[str, Any]:
    """``doc`` with ``robot.model`` pointing at the carried files, written (once per process
    and content) into a temporary directory."""
    key = hashlib.sha256("".join(f"{k}:{v}" for k, v in sorted(files.items())).encode()
                         ).hexdigest()[:16]
    d = _DIRS.get(key)
    if d is None or not d.is_dir():
        d = Path(tempfile.mkdtemp(prefix=f"twin-model-{key}-"))
        for name, data in files.items():
            (d / Path(name).name).write_bytes(base64.b64decode(data))
        _DIRS[key] = d
    out = copy.deepcopy(doc)
    name = Path(str(doc["robot"]["model"])).name
    out["robot"] = {**out["robot"], "model": str(d / name)}
    return out
