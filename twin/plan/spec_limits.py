"""Limits of a plan spec's candidate set (issue 32): names that identify the candidates once,
and a size budget counted from the regions' boxes and the lines' lengths before any grid of
points is made (:func:`twin.plan.candidates.grid_in` allocates the whole box)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from twin.errors import InputError

if TYPE_CHECKING:
    from twin.plan.spec_types import Line, Region

#: Most candidate places a spec may make. Assumption: the planner works per candidate
#: (visibility from every station sample, then the MILP); 100 000 is a 79 m square at the
#: examples' 0.25 m spacing, beyond what the solver does in its time limit. More is a spec
#: error (a spacing in mm, a polygon in mm) that would only exhaust memory.
MAX_CANDIDATES = 100_000


def check_candidates(src: str, regions: Sequence[Region], lines: Sequence[Line]) -> None:
    """Region and line names unique (they name the candidates), and the grid they make within
    MAX_CANDIDATES, counted from the bounding boxes and lengths before any grid is made."""
    names: set[str] = set()
    for key, name in [(r.polygon.key, r.polygon.name) for r in regions] + \
            [(ln.key, ln.name) for ln in lines]:
        if name in names:
            raise InputError(src, f"{key}.name", f"a unique region/line name ({name!r} twice)")
        names.add(name)
    total = 0.0
    for r in regions:
        p = np.asarray(r.polygon.xy)
        w, h = p.max(axis=0) - p.min(axis=0)
        total += (w / r.spacing_m + 1.0) * (h / r.spacing_m + 1.0)
    for ln in lines:
        total += sum(math.dist(a, b) for a, b in zip(ln.points[:-1], ln.points[1:],
                                                     strict=True)) / ln.spacing_m + 1.0
    if total > MAX_CANDIDATES:
        raise InputError(src, "candidates", f"at most {MAX_CANDIDATES} candidate places "
                         f"(these regions and lines make about {total:.3g}: a larger spacing_m)")
