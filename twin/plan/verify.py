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
                     out_dir: Path, survey: dict[str, Any] | None = None
                     ) -> dict[str, Any]:
    """The planned world's document; ``survey``: keys of the planned survey (``pairs``,
    ``sigma_m``, ``sigma_rel``: what ``twin map`` on the planned world measures)."""
    wp = Path(base_world)
    doc = variants.base_document(load_yaml(wp), wp)
    doc = variants.world_document(doc, {"layout": {"name": PLANNED, "reflectors": reflectors}})
    if survey is not None:
        doc["survey"] = {**doc.get("survey", {}), **survey}
    model = doc["robot"]["model"]
    doc["robot"]["model"] = os.path.relpath(model, out_dir.resolve())
    doc["name"] = f"{doc.get('name', 'world')}_planned"
    doc["description"] = f"{doc.get('description', '')} Reflectors planned by twin plan-layout."
    return doc


def write_planned_world(base_world: str, reflectors: list[tuple[str, float, float]],
                        out_dir: Path, survey: dict[str, Any] | None = None,
                        name: str = "world.yaml") -> tuple[Path, World]:
    """DIR/world.yaml (checked by the loader before it replaces anything)."""
    doc = planned_document(base_world, reflectors, out_dir, survey)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    tmp = out_dir / f".{name}.tmp"
    tmp.write_text("# written by twin plan-layout: the base world with the planned reflectors"
                   + (" and survey" if survey else "") + "\n"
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
    mean_error_m: float | None  # mean over seeds of each seed's mean error (as the report)
    rows_not_ok: int
    rows_ambiguous: int
    n_rows: int
    stations_skipped: tuple[str, ...]  # not ok at arrival (what a mission would skip)
    rows_no_fix: int = 0  # lost or ambiguous
    rows_no_fix_arrival: int = 0  # of those at arrival (the report's first ranking figure)
    n_seeds: int = 1
    mean_error_ci95_m: tuple[float, float] | None = None  # t interval over seeds (>= 2 seeds)

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}

    def rank_key(self) -> tuple[float, ...]:
        """The sweep report's ranking (:data:`twin.sweep.report.RANKING`): fewest arrival
        rows without a fix, the smallest mean error over seeds, fewest rows without a fix,
        the smallest worst error."""
        inf = float("inf")
        return (self.rows_no_fix_arrival / max(self.n_seeds, 1),
                self.mean_error_m if self.mean_error_m is not None else inf,
                self.rows_no_fix / max(self.n_rows, 1),
                self.worst_error_m if self.worst_error_m is not None else inf)


def verdicts(sweep_dir: Path) -> list[LayoutVerdict]:
    """Per layout of a finished verification sweep, from its rows; the error's spread over
    the sweep's seeds from the sweep report's summary (:func:`twin.sweep.report.summarize`)."""
    from twin.sweep.report import load, summarize

    data = load(sweep_dir)
    out = []
    for pt in summarize(data):
        keys = {r["run_key"] for r in data.runs if r["point_key"] == pt.point_key}
        rows = [r for r in data.rows if r["run_key"] in keys]
        gd = [r["gdop_visible"] if r["gdop_visible"] is not None else float("inf")
              for r in rows]
        skipped = sorted({r["station"] for r in rows if r["phase"] == r["station_index"]
                          and r["status"] != "ok"})
        out.append(LayoutVerdict(pt.layout, pt.n_reflectors, pt.min_visible,
                                 max(gd) if gd else None, pt.worst_error_m, pt.mean_error_m,
                                 pt.not_ok, sum(r["status"] == "ambiguous" for r in rows),
                                 pt.n_rows, tuple(skipped), pt.no_fix, pt.no_fix_arrival,
                                 pt.seed_errors.n, pt.seed_errors.ci95))
    return out


def best_hand(verdict_list: list[LayoutVerdict]) -> LayoutVerdict | None:
    """The best hand-made layout by the sweep report's ranking (:meth:`LayoutVerdict.rank_key`)."""
    hand = [v for v in verdict_list if v.name not in ("paper", PLANNED)]
    if not hand:
        return None
    return min(hand, key=LayoutVerdict.rank_key)


def verification_heading(n_seeds: int) -> str:
    """What the verification table shows and how the best hand-made layout is chosen."""
    from twin.sweep.report import RANKING

    return (f"static sweep, every station x phase, optimized map from a simulated survey, "
            f"seeds 0..{n_seeds - 1} (95 % t interval of the mean error over seeds with >= 2); "
            f"best hand layout {RANKING.replace('ranked', 'chosen')}:")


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
