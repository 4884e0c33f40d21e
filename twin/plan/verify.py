"""Verification of a planned layout: the world file, the static sweep, global relocalization.

* :func:`write_planned_world`: the base world's document with the planned reflectors (through
  :func:`twin.sweep.variants.world_document`, so gauge and sides follow the sweep's rules),
  the robot model path made relative to the output directory, read back by the world loader.
* :func:`verification_sweep`: a static sweep spec (every station x every phase, map from a
  simulated survey, optimized) over the paper's layout, the hand-made layouts of a sweep spec
  and the planned one, run by :func:`twin.sweep.executor.run_sweep` (local or Ray).
* :func:`relocalization_check`: the real matcher (:func:`twin.core.matching.match_global`) on
  the true base-frame centres of the reflectors visible at every pose and phase, against the
  planned map: the status must be ``ok`` and the pose the true one.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from twin.core.geometry import inverse, transform_points, wrap_angle
from twin.core.matching import MatchingConfig, TriangleIndex, match_global
from twin.sweep import variants
from twin.sweep.spec import load_spec
from twin.tools.validate import load_yaml
from twin.world import World, load_world

PLANNED = "planned"
POSE_OK_M = 0.05  # assumption: a relocalization within 5 cm / 2 deg is the true pose
POSE_OK_RAD = float(np.deg2rad(2.0))


def planned_document(base_world: str, reflectors: list[tuple[str, float, float]],
                     out_dir: Path) -> dict[str, Any]:
    wp = Path(base_world)
    doc = variants.base_document(load_yaml(wp), wp)
    doc = variants.world_document(doc, {"layout": {"name": PLANNED, "reflectors": reflectors}})
    model = doc["robot"]["model"]
    doc["robot"]["model"] = os.path.relpath(model, out_dir.resolve())
    doc["name"] = f"{doc.get('name', 'world')}_planned"
    doc["description"] = f"{doc.get('description', '')} Reflectors planned by twin plan-layout."
    return doc


def write_planned_world(base_world: str, reflectors: list[tuple[str, float, float]],
                        out_dir: Path) -> tuple[Path, World]:
    """DIR/world.yaml (checked by the loader before it replaces anything)."""
    doc = planned_document(base_world, reflectors, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "world.yaml"
    tmp = out_dir / ".world.yaml.tmp"
    tmp.write_text("# written by twin plan-layout: the base world with the planned reflectors\n"
                   + yaml.safe_dump(doc, sort_keys=False))
    try:
        load_world(tmp)  # the loader's rules, before anything is replaced
    except Exception:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    return path, load_world(path)


def hand_layouts(sweep_spec: str | None) -> list[dict[str, Any]]:
    """The layouts of a sweep spec, resolved (random ones drawn) as explicit lists."""
    if sweep_spec is None:
        return []
    sp = load_spec(sweep_spec)
    return [{"name": lay.name, "reflectors": [[i, x, y] for i, x, y in lay.reflectors]}
            for lay in sp.layouts]


def verification_spec(base_world: str, planned: list[tuple[str, float, float]],
                      hand: list[dict[str, Any]], out_dir: Path, seeds: tuple[int, ...] = (0,),
                      phases: str = "all") -> Path:
    """Write DIR/verify.yaml: paper layout, hand-made layouts, planned; static mode."""
    layouts: list[dict[str, Any]] = [{"name": "paper"}]
    layouts += [h for h in hand if h["name"] not in ("paper", PLANNED)]
    layouts.append({"name": PLANNED, "reflectors": [{"id": i, "xy": [x, y]}
                                                    for i, x, y in planned]})
    for h in layouts[1:-1]:
        h["reflectors"] = [{"id": i, "xy": [x, y]} for i, x, y in h["reflectors"]]
    doc = {"name": "plan_verification",
           "description": "twin plan-layout: paper vs hand-made vs planned, static, all phases",
           "base_world": os.path.relpath(base_world, out_dir.resolve()), "mode": "static",
           "map_source": "optimized", "phases": phases, "seeds": list(seeds),
           "sampling": {"kind": "grid"}, "params": {"layouts": layouts}}
    path = out_dir / "verify.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@dataclass(frozen=True)
class LayoutVerdict:
    name: str
    n_reflectors: int
    min_visible: int | None
    worst_gdop: float | None
    worst_error_m: float | None
    mean_error_m: float | None
    rows_not_ok: int
    rows_ambiguous: int
    n_rows: int
    stations_skipped: tuple[str, ...]  # not ok at arrival (what a mission would skip)

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def verdicts(sweep_dir: Path) -> list[LayoutVerdict]:
    """Per layout of a finished verification sweep, from its rows."""
    import json

    from twin.sweep.report import load
    data = load(sweep_dir)
    layout_of: dict[str, dict[str, Any]] = {}
    for r in data.runs:
        layout_of[r["run_key"]] = json.loads(r["params_json"])["layout"]
    by_name: dict[str, list[dict[str, Any]]] = {}
    n_refl: dict[str, int] = {}
    for row in data.rows:
        lay = layout_of[row["run_key"]]
        by_name.setdefault(lay["name"], []).append(row)
        n_refl[lay["name"]] = len(lay["reflectors"])
    out = []
    for name, rows in by_name.items():
        vis = [r["n_visible"] for r in rows if r["n_visible"] is not None]
        gd = [r["gdop_visible"] if r["gdop_visible"] is not None else float("inf")
              for r in rows]
        err = [r["pos_error_m"] for r in rows if r["pos_error_m"] is not None]
        skipped = sorted({r["station"] for r in rows if r["phase"] == r["station_index"]
                          and r["status"] != "ok"})
        out.append(LayoutVerdict(name, n_refl[name], min(vis) if vis else None,
                                 max(gd) if gd else None, max(err) if err else None,
                                 float(np.mean(err)) if err else None,
                                 sum(r["status"] != "ok" for r in rows),
                                 sum(r["status"] == "ambiguous" for r in rows), len(rows),
                                 tuple(skipped)))
    return out


def best_hand(verdict_list: list[LayoutVerdict]) -> LayoutVerdict | None:
    """The hand-made layout with fewest rows not ok, then smallest worst error (the sweep
    report's ranking, :mod:`twin.sweep.report`)."""
    hand = [v for v in verdict_list if v.name not in ("paper", PLANNED)]
    if not hand:
        return None
    return min(hand, key=lambda v: (v.rows_not_ok / max(v.n_rows, 1),
                                    v.worst_error_m if v.worst_error_m is not None else 1e9))


@dataclass(frozen=True)
class RelocCheck:
    n_poses: int
    n_ok: int
    n_ambiguous: int
    n_wrong: int  # ok but not the true pose
    n_none: int


def relocalization_check(map_xy: np.ndarray, T_world_base: np.ndarray,
                         visible: np.ndarray, cfg: MatchingConfig | None = None) -> RelocCheck:
    """match_global at every pose from the true centres of its visible reflectors (P, m)."""
    cfg = cfg or MatchingConfig()
    index = TriangleIndex(np.asarray(map_xy, float), cfg)
    n_ok = n_amb = n_wrong = n_none = 0
    for T, vis in zip(np.asarray(T_world_base, float), np.asarray(visible, bool), strict=True):
        pts = transform_points(inverse(T), map_xy[vis])
        res = match_global(pts, index)
        if res.status == "ambiguous":
            n_amb += 1
        elif res.status != "ok":
            n_none += 1
        elif (np.hypot(*(res.T_map_base[:2] - T[:2])) > POSE_OK_M
              or abs(float(wrap_angle(res.T_map_base[2] - T[2]))) > POSE_OK_RAD):
            n_wrong += 1
        else:
            n_ok += 1
    return RelocCheck(len(T_world_base), n_ok, n_amb, n_wrong, n_none)
