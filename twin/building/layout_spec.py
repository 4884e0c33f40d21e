"""A reflector-layout plan spec for an imported building (issue 29, item 4): where the
planner (``twin plan-layout``, :mod:`twin.plan`) may put reflectors around and inside it.

Candidates (the same places the default layout of :mod:`twin.building.reflectors` uses, now
for the planner to choose from):

- a band ``BAND_M`` outside the site's plan rectangle (the default ring stands 0.5 m out;
  assumption: a site fence within 2 m of it), a grid every ``BAND_SPACING_M``;
- the faces of every unit inside the building's outline, ``FACE_GAP_M`` off the face, every
  ``FACE_SPACING_M`` (``in_plan``: exempt from the plan keep-out), both sides of an interior
  wall: once the shell closes, only these serve the rooms.

Keep-out: the plan (but the face lines), the station footprints, the drives between them and
the arm's sweep at every station (a face candidate on the printing side would be hit);
the survey gauge is kept. Requirements: the mission's print gate (predicted protection level
within DIN 18202 at every station's arrival phase), k = 4 with one-out. The triangle-matching
margin is off: on a site of 30-40 reflectors, triangles within the matcher's 0.3 m / 10 deg
of each other are unavoidable over the whole layout (the planner's repair then never ends);
the mission's matcher only meets the triangles in view at one pose, and its integrity checks
(`docs/integrity.md`) refuse an ambiguous fix.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from twin.world import World

BAND_M = (0.3, 2.0)  # assumption: beside the ring's 0.5 m, inside a fence 2 m out
BAND_SPACING_M = 0.75  # assumption: finer than the 1 m minimum spacing, a few hundred candidates
FACE_GAP_M = 0.2  # off the wall face: the importer's inside reflectors stand 0.15-0.30 m off
FACE_SPACING_M = 0.5  # assumption: half the minimum spacing along a face
OUTLINE_MARGIN_M = 0.1  # assumption: face candidates this far inside the outline box


def _band(x0: float, y0: float, x1: float, y1: float) -> list[dict[str, Any]]:
    a, b = BAND_M
    boxes = {"band_south": (x0 - b, y0 - b, x1 + b, y0 - a),
             "band_north": (x0 - b, y1 + a, x1 + b, y1 + b),
             "band_west": (x0 - b, y0 - a, x0 - a, y1 + a),
             "band_east": (x1 + a, y0 - a, x1 + b, y1 + a)}
    return [{"name": n, "polygon": [[p, q], [r, q], [r, s], [p, s]], "spacing_m": BAND_SPACING_M}
            for n, (p, q, r, s) in boxes.items()]


def _faces(world: World) -> list[dict[str, Any]]:
    allpts = np.vstack([u.geometry.points(0.05) for u in world.units])
    lo, hi = allpts.min(axis=0) + OUTLINE_MARGIN_M, allpts.max(axis=0) - OUTLINE_MARGIN_M
    out = []
    for u in world.units:
        pts = u.geometry.points(FACE_SPACING_M / 2)
        if len(pts) < 2:
            continue
        d = np.gradient(pts, axis=0)
        d /= np.linalg.norm(d, axis=1)[:, None]
        normal = np.stack([-d[:, 1], d[:, 0]], axis=1)
        off = 0.5 * u.wall_thickness_m(world.walls) + FACE_GAP_M
        for side, sign in (("left", 1.0), ("right", -1.0)):
            q = pts + sign * off * normal
            q = q[np.all((q > lo) & (q < hi), axis=1)]
            if len(q) >= 2:
                out.append({"name": f"face_{u.id}_{side}",
                            "points": [[round(float(x), 3), round(float(y), 3)] for x, y in q],
                            "spacing_m": FACE_SPACING_M, "in_plan": True})
    return out


def house_plan_spec(world: World, world_path: Path, spec_path: Path) -> dict[str, Any]:
    """The plan spec (a ``twin plan-layout --spec`` document) for ``world``, read from
    ``world_path``, to be written at ``spec_path`` (its ``base_world`` relative to it)."""
    (x0, y0), (sx, sy) = world.plan.origin_xy, world.plan.size_xy
    base = os.path.relpath(Path(world_path).resolve(), Path(spec_path).resolve().parent)
    return {
        "name": f"{world.name}_layout",
        "description": "Reflectors in a band outside the site and on the walls' faces inside "
                       "the building (twin.building.layout_spec); gauge kept; the print gate, "
                       "k = 4 with one-out at every station's arrival.",
        "base_world": base,
        "candidates": {"regions": _band(x0, y0, x0 + sx, y0 + sy), "lines": _faces(world)},
        "keep_out": {"plan": True, "stations": True, "corridors": True, "arm_sweeps": True},
        "fixed": list(world.survey.gauge),
        "requirements": {"k": 4, "one_out": True, "phases": "arrival", "pl_gate": True,
                         "min_spacing_m": 1.0, "matching": {"enabled": False}},
        "objective": {"kind": "count"},
    }
