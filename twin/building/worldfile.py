"""Write a planned site as a world YAML file (``twin.world.loader`` format), editable by hand.

Units, stations (in print order) and reflectors are written one per line in flow style; what
was not imported (skipped elements, lintels over windows, uncovered pieces) is listed in
comments at the top. The file is checked with the world loader before it replaces ``out``:
nothing is written half-way.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.building.model import Building
from twin.building.pieces import LAYER_HEIGHT_M
from twin.building.plan import SitePlan
from twin.errors import InputError
from twin.world import World, load_world

REPO = Path(__file__).resolve().parents[2]
ROBOT_XML = REPO / "models" / "robot" / "robot.xml"


def _v(p: object) -> str:
    return json.dumps(p)


def _num(x: float) -> str:
    return f"{round(float(x), 4):g}"


def _xy(p: np.ndarray | tuple[float, float]) -> str:
    return f"[{_num(p[0])}, {_num(p[1])}]"


@dataclass(frozen=True)
class InsideReflectors:
    """How the reflectors inside the outline stand (issue 28): in the survey (default), or
    not surveyed (``surveyed: false``: the robot learns them online, ``--refine-map``), and
    optionally set up only when the robot arrives at station ``installed_at``."""

    surveyed: bool = True
    installed_at: str | None = None

    def keys(self) -> str:
        """The optional world-file keys of an inside reflector ('' by default)."""
        out = "" if self.surveyed and self.installed_at is None else ", surveyed: false"
        return out + ("" if self.installed_at is None else f", installed_at: {self.installed_at}")


def world_text(site: SitePlan, name: str, out_dir: Path,
               inside: InsideReflectors = InsideReflectors()) -> str:
    b = site.building
    src_name = Path(b.file).name
    walls = [p.wall for p in site.pieces] or list(b.walls)
    height = max(w.height_m for w in walls)
    thick = max(w.thickness_m for w in walls)
    lines = [
        f"# Imported by `twin import` from {src_name}" + (f", storey {b.storey!r}" if b.storey
                                                          else "") + ".",
        "# Units are the printable wall pieces (doors and windows cut out, a sill piece below each",
        "# window, long runs split so one station prints each); stations are listed in print",
        "# order (no robot walled in, the exit is home); reflectors are the default layout",
        "# (twin/building/reflectors.py).",
        f"# Walls: {len(b.walls)}; units: {len(site.pieces)}; stations: {len(site.stations)}.",
        f"# World wall height: {height:g} m (the tallest wall); a unit of a lower wall (and each",
        "# sill) carries its own height_m. Units end flush with their paths (flush_ends). Walls:",
    ]
    for w in b.walls:
        lines.append(f"#   {w.entity} {w.name}: height {w.height_m:.3f} m, thickness "
                     f"{w.thickness_m:.3f} m, length {w.length_m:.3f} m")
    lines += _lintel_lines(b)
    if site.joints:
        lines.append("# Wall joints (ends moved face to face, twin/building/joints.py):")
        lines += [f"#   {j.wall} {j.end}: {j.kind} with {j.other}, moved {j.moved_m:+.3f} m"
                  for j in site.joints]
    if site.uncovered:
        lines.append("# Wall stretches not printed (left out), with the reason:")
        lines += [f"#   {p.wall.entity} {p.wall.name} s {p.s0_m:.2f}..{p.s1_m:.2f} m: {why}"
                  for p, why in site.uncovered]
    if site.order_problems:
        lines.append("# Print order problems: " + "; ".join(site.order_problems))
    if b.skipped:
        lines.append(f"# Not printed ({len(b.skipped)} elements):")
        lines += [f"#   {s.entity} {s.name}: {s.reason}" for s in b.skipped]
    model = os.path.relpath(ROBOT_XML, out_dir.resolve())
    r = site.robot
    lines += [
        f"name: {_v(name)}",
        f"description: {_v(f'{src_name}: {len(site.pieces)} units from {len(b.walls)} walls')}",
        "",
        "robot:",
        f"  model: {_v(model)}",
        f"  footprint_m: {_xy(r.footprint_m)}",
        f"  arm_base_xy_m: {_xy(r.arm_base_xy_m)}",
        f"  reach_m: {_xy(r.reach_m)}",
        f"  clearance_m: {_num(r.clearance_m)}",
        "",
        "reflector_defaults: {diameter_m: 0.08, height_m: 1.2, reflectivity: 1.0}",
        "reflectors:",
    ]
    # ids tell the layout's parts apart: r = default ring, i = inside, d = drawn in the plan
    refl = [f"r{k + 1}" for k in range(len(site.reflectors_ring))]
    refl += [f"i{k + 1}" for k in range(len(site.reflectors_inside))]
    refl += [f"d{k + 1}" for k in range(len(site.reflectors_drawn))]
    pts = np.concatenate([site.reflectors_ring, site.reflectors_inside, site.reflectors_drawn])
    a, bb = pts[0], pts[1]
    for k, (rid, p) in enumerate(zip(refl, pts, strict=True)):
        cross = (bb[0] - a[0]) * (p[1] - a[1]) - (bb[1] - a[1]) * (p[0] - a[0])
        side = "gauge" if k < 2 else ("left" if cross > 0 else "right")
        extra = inside.keys() if rid.startswith("i") else ""
        lines.append(f"  - {{id: {rid}, xy: {_xy(p)}, side: {side}{extra}}}")
    lo, hi = site.plan_lo, site.plan_hi
    lines += [
        "", f"survey: {{sigma_m: 0.01, gauge: [{refl[0]}, {refl[1]}]}}", "",
        f"plan: {{origin_m: {_xy(lo)}, size_m: {_xy(hi - lo)}}}", "",
        f"walls: {{thickness_m: {_num(thick)}, layer_height_m: {LAYER_HEIGHT_M}, "
        f"height_m: {_num(height)}}}", "",
        "units:",
    ]
    for k, p in enumerate(site.pieces):
        prm = p.params()
        body = ", ".join(f"{key}: {val if isinstance(val, str) else _v(val)}"
                         for key, val in prm.items())
        src = f"{{file: {_v(src_name)}, entity: {_v(p.wall.entity)}}}"
        own_h = "" if p.height_m is None else f"height_m: {_num(p.height_m)}, "
        lines.append(f"  - {{id: U{k + 1}, {body}, thickness_m: {_num(p.wall.thickness_m)}, "
                     f"{own_h}flush_ends: true, source: {src}}}")
    lines += ["", "stations:  # print order"]
    for k, st in enumerate(site.stations):
        lines.append(f"  - {{id: S{k + 1}, xy: {_xy(st.xy)}, yaw_deg: {_num(st.yaw_deg)}, "
                     f"unit: U{k + 1}}}  # reach margin {st.reach_margin_m:.2f} m")
    hx, hy, hyaw = site.home
    lines += ["", f"home: {{xy: {_xy((hx, hy))}, yaw_deg: {_num(math.degrees(hyaw))}}}", ""]
    return "\n".join(lines)


def _lintel_lines(b: Building) -> list[str]:
    """Header lines for the windows: the wall above each one is not printed."""
    wins = [(w, o) for w in b.walls for o in w.openings if o.kind == "window"]
    if not wins:
        return []
    return ["# Windows (cut; the units below them are the sills, height_m = sill height). The "
            "wall above a window is not printed:"] + [
        f"#   lintel over window {o.entity}: place a precast lintel ({w.name}, s "
        f"{o.s0_m:.3f}..{o.s1_m:.3f} m, sill {o.z0_m:.3f} m, head {o.z1_m:.3f} m, wall top "
        f"{w.height_m:.3f} m)" for w, o in wins]


def write_world(site: SitePlan, out: str | Path, name: str | None = None,
                inside: InsideReflectors = InsideReflectors()) -> World:
    """Write the world file (checked by the loader first) and return the loaded world."""
    ids = [f"S{k + 1}" for k in range(len(site.stations))]
    if inside.installed_at is not None and inside.installed_at not in ids:
        raise InputError("--inside-installed-at", inside.installed_at,
                         f"a station of the import, S1..S{len(ids)}")
    out_p = Path(out)
    out_p.parent.mkdir(parents=True, exist_ok=True)
    text = world_text(site, name or out_p.stem, out_p.parent, inside)
    fd, tmp = tempfile.mkstemp(suffix=".yaml", dir=out_p.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        load_world(tmp)  # the checks, before anything replaces out
        os.chmod(tmp, 0o644)  # mkstemp made it private
        os.replace(tmp, out_p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return load_world(out_p)
