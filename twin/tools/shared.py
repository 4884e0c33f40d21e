"""Where the team's shared data lives (``shared/data``): one helper for code, tests and make.

``TWIN_SHARED`` names the ``shared`` directory (or ``shared/data`` itself); without it the
parents of this repository are searched for ``shared/data`` (the main clone has it beside the
repository, a worktree under ``/work/wt/N`` two levels further up).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from twin.errors import InputError


def shared_data_dir() -> Path | None:
    """The ``shared/data`` directory, or None when none is found."""
    env = os.environ.get("TWIN_SHARED")
    if env:
        p = Path(env).expanduser()
        for cand in (p / "data", p):
            if cand.is_dir() and cand.name == "data":
                return cand.resolve()
        return None
    for parent in Path(__file__).resolve().parents:
        cand = parent / "shared" / "data"
        if cand.is_dir():
            return cand
    return None


def shared_data(relative: str) -> Path:
    """A file under ``shared/data`` (e.g. ``ifc/AC20-FZK-Haus.ifc``); InputError if absent."""
    d = shared_data_dir()
    p = d / relative if d is not None else None
    if p is None or not p.exists():
        raise InputError("shared/data", relative, "an existing file under shared/data (set "
                         "TWIN_SHARED to the shared directory)")
    return p


if __name__ == "__main__":  # `python -m twin.tools.shared ifc/X.ifc` prints the path (make)
    try:
        print(shared_data(sys.argv[1]))
    except InputError as err:
        print(err, file=sys.stderr)
        sys.exit(2)
