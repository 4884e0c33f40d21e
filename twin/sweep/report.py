"""Rank a sweep's parameter points (everything from the sweep directory; plots:
:mod:`twin.sweep.report_plots`).

A point (one layout with one value of every other axis) is summarized over its seeds and over
all its (station, phase) rows:

* ``no_fix``: rows without a usable fix (status ``lost`` or ``ambiguous``: no estimate, a
  mission there cannot print); ``no_fix_arrival``: those at the station's arrival phase
  (phase = station index: what a mission built in this order meets; the other phases are the
  same station with more or fewer walls standing); ``not_ok``: rows whose status is not ``ok``
  (``degraded`` too);
* ``seed_errors``: per seed (run) the mean position error over its rows with an estimate, and
  their spread over the seeds (mean, 95 % Student t interval: :func:`twin.core.spread.spread`);
  ``mean_error_m`` is that mean over seeds; ``worst_error_m`` / ``worst_station`` the largest
  error of any row; ``worst_heading_rad`` likewise;
* ``mean_visible`` / ``min_visible``: true reflectors seen (see :mod:`twin.sweep.static`).

Ranking (:data:`RANKING`, printed with the table): points with a failed run last, then the
fewest arrival rows without a fix (a station the mission would skip, whatever the error
elsewhere), then the smallest mean error over seeds, then the fewest rows without a fix at
any phase, then the smallest worst error. ``degraded`` rows have an estimate: their error is in
the mean, their count is shown, not ranked.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.spread import Spread, spread
from twin.sweep.store import ResultStore

RANKING = ("ranked by: failed runs last; then fewest stations without a fix (lost/ambiguous) "
           "at arrival; then mean station error over seeds (lower first; 95 % t interval "
           "over seeds shown); then fewest rows without a fix at any phase; then worst error")
NO_FIX = ("lost", "ambiguous")
QUALITY = ("ok", "degraded", "lost")  # worst-phase classes of a station (ambiguous = lost)


@dataclass(frozen=True)
class PointSummary:
    point_key: str
    point_index: int
    label: str
    layout: str
    reflectors: tuple[tuple[str, float, float], ...]
    params: dict[str, Any]
    is_base_layout: bool
    runs_ok: int
    runs_failed: int
    n_rows: int
    not_ok: int
    no_fix: int  # rows lost or ambiguous
    no_fix_arrival: int  # of those, rows at the station's arrival phase
    seed_errors: Spread  # per seed: mean error of its rows; mean and t interval over seeds
    worst_error_m: float | None
    worst_station: str | None
    mean_error_m: float | None
    worst_heading_rad: float | None
    mean_visible: float | None
    min_visible: int | None
    station_quality: dict[str, str]  # station -> worst class over phases and seeds
    station_min_visible: dict[str, int]
    visible_grid: np.ndarray  # (stations in order, phases) mean visible over seeds, nan if none
    bad_grid: np.ndarray  # (stations, phases) True where some seed was not ok
    station_order: tuple[str, ...]

    @property
    def n_reflectors(self) -> int:
        return len(self.reflectors)

    def rank_key(self) -> tuple[float, ...]:
        """:data:`RANKING`."""
        frac = self.no_fix / self.n_rows if self.n_rows else math.inf
        worst = self.worst_error_m if self.worst_error_m is not None else math.inf
        mean = self.mean_error_m if self.mean_error_m is not None else math.inf
        return (float(self.runs_failed > 0 or self.runs_ok == 0),
                self.no_fix_arrival / max(self.runs_ok, 1), mean, frac, worst,
                float(self.point_index))


@dataclass(frozen=True)
class SweepData:
    meta: dict[str, str]
    geometry: dict[str, Any]
    runs: list[dict[str, Any]]
    rows: list[dict[str, Any]]


def load(out_dir: Path) -> SweepData:
    with ResultStore.open_existing(out_dir) as st:
        meta = st.meta()
        return SweepData(meta, json.loads(meta.get("geometry", "{}")), st.runs(), st.rows())


def _varying(points: dict[str, dict[str, Any]]) -> list[str]:
    keys = sorted({k for p in points.values() for k in p})
    skip = {"layout", "format", "base_world_sha256"}
    out = []
    for k in keys:
        if k in skip:
            continue
        vals = {json.dumps(p.get(k), sort_keys=True) for p in points.values()}
        if len(vals) > 1:
            out.append(k)
    return out


def _short(k: str, v: Any) -> str:
    if k == "station_order":
        return f"order={v['name']}"
    if isinstance(v, float):
        return f"{k}={v:g}"
    return f"{k}={v}"


def summarize(data: SweepData) -> list[PointSummary]:
    """One summary per point, ranked best first."""
    by_point: dict[str, list[dict[str, Any]]] = defaultdict(list)
    params: dict[str, dict[str, Any]] = {}
    for r in data.runs:
        by_point[r["point_key"]].append(r)
        params[r["point_key"]] = json.loads(r["params_json"])
    rows_by_run: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in data.rows:
        rows_by_run[row["run_key"]].append(row)
    varying = _varying(params)
    base = [tuple(x) for x in data.geometry.get("base_reflectors", [])]
    out = []
    for pk, runs in by_point.items():
        p = params[pk]
        layout = p["layout"]
        refl = tuple((str(i), float(x), float(y)) for i, x, y in layout["reflectors"])
        order = tuple(p.get("station_order", {}).get("order")
                      or [s["id"] for s in data.geometry.get("stations", [])])
        ok_runs = [r for r in runs if r["status"] == "ok"]
        rows = [row for r in ok_runs for row in rows_by_run[r["run_key"]]]
        per_seed = spread([_mean([row["pos_error_m"] for row in rows_by_run[r["run_key"]]])
                           for r in ok_runs])
        errs = [(row["pos_error_m"], row["station"]) for row in rows
                if row["pos_error_m"] is not None]
        heads = [row["heading_error_rad"] for row in rows if row["heading_error_rad"] is not None]
        vis = [row["n_visible"] for row in rows if row["n_visible"] is not None]
        n_ph = max([row["phase"] for row in rows] + [len(order) - 1]) + 1
        idx = {sid: i for i, sid in enumerate(order)}
        vsum = np.zeros((len(order), n_ph))
        vcnt = np.zeros((len(order), n_ph))
        bad = np.zeros((len(order), n_ph), dtype=bool)
        quality: dict[str, str] = {}
        minvis: dict[str, int] = {}
        for row in rows:
            i, k = idx.get(row["station"]), row["phase"]
            if i is None:
                continue
            if row["n_visible"] is not None:
                vsum[i, k] += row["n_visible"]
                vcnt[i, k] += 1
                minvis[row["station"]] = min(minvis.get(row["station"], 10**6), row["n_visible"])
            cls = "ok" if row["status"] == "ok" else (
                "degraded" if row["status"] == "degraded" else "lost")
            bad[i, k] |= cls != "ok"
            prev = quality.get(row["station"], "ok")
            quality[row["station"]] = max(prev, cls, key=QUALITY.index)
        with np.errstate(invalid="ignore"):
            grid = np.where(vcnt > 0, vsum / np.maximum(vcnt, 1), np.nan)
        worst = max(errs) if errs else None
        label = layout["name"] + "".join(f" {_short(k, p[k])}" for k in varying if k in p)
        out.append(PointSummary(
            point_key=pk, point_index=int(runs[0]["point_index"]), label=label,
            layout=layout["name"], reflectors=refl, params=p,
            is_base_layout=list(map(tuple, refl)) == base,
            runs_ok=sum(r["status"] == "ok" for r in runs),
            runs_failed=sum(r["status"] != "ok" for r in runs), n_rows=len(rows),
            not_ok=sum(row["status"] != "ok" for row in rows),
            no_fix=sum(row["status"] in NO_FIX for row in rows),
            no_fix_arrival=sum(row["status"] in NO_FIX and row["phase"] == row["station_index"]
                               for row in rows), seed_errors=per_seed,
            worst_error_m=worst[0] if worst else None, worst_station=worst[1] if worst else None,
            mean_error_m=per_seed.mean,
            worst_heading_rad=max(heads) if heads else None,
            mean_visible=float(np.mean(vis)) if vis else None,
            min_visible=min(vis) if vis else None, station_quality=quality,
            station_min_visible=minvis, visible_grid=grid, bad_grid=bad, station_order=order))
    return sorted(out, key=PointSummary.rank_key)


def _mean(errors: list[float | None]) -> float | None:
    e = [v for v in errors if v is not None]
    return float(np.mean(e)) if e else None


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.1f}"


def format_table(points: list[PointSummary]) -> str:
    w = max([len(p.label) + (7 if p.is_base_layout else 0) for p in points] + [6])
    head = (f"{'rank':>4}  {'layout':<{w}} {'refl':>4} {'runs':>6} {'no fix':>11} "
            f"{'mean':>6} {'95% over seeds':>15} {'worst':>7} {'at':>4} "
            f"{'worst':>7} {'not ok':>9} {'mean':>5} {'min':>4}")
    unit = (f"{'':>4}  {'':<{w}} {'':>4} {'ok/all':>6} {'arr/all rows':>11} {'[mm]':>6} "
            f"{'[mm]':>15} "
            f"{'[mm]':>7} {'':>4} {'[deg]':>7} {'rows':>9} {'vis':>5} {'vis':>4}")
    lines = [RANKING, head, unit]
    for i, p in enumerate(points, 1):
        name = p.label + (" (base)" if p.is_base_layout else "")
        hd = "-" if p.worst_heading_rad is None else f"{math.degrees(p.worst_heading_rad):.3f}"
        lines.append(
            f"{i:>4}  {name:<{w}} {p.n_reflectors:>4} "
            f"{p.runs_ok:>2}/{p.runs_ok + p.runs_failed:<3} "
            f"{f'{p.no_fix_arrival}/{p.no_fix}/{p.n_rows}':>11} "
            f"{_mm(p.mean_error_m):>6} {_ci(p.seed_errors):>15} "
            f"{_mm(p.worst_error_m):>7} {p.worst_station or '-':>4} "
            f"{hd:>7} {f'{p.not_ok}/{p.n_rows}':>9} "
            f"{'-' if p.mean_visible is None else f'{p.mean_visible:.2f}':>5} "
            f"{'-' if p.min_visible is None else p.min_visible:>4}")
    return "\n".join(lines)


def _ci(s: Spread) -> str:
    if s.ci95 is None:
        return f"({s.n} seed{'s' if s.n != 1 else ''})"
    return f"[{s.ci95[0] * 1e3:.1f}, {s.ci95[1] * 1e3:.1f}]"


def weakest_stations(p: PointSummary, n: int = 5) -> str:
    """The stations that lose most reflectors as the walls grow (first vs last phase seen)."""
    drops = []
    for i, sid in enumerate(p.station_order):
        row = p.visible_grid[i]
        seen = np.flatnonzero(np.isfinite(row))
        if seen.size:
            drops.append((row[seen[-1]], -(row[seen[0]] - row[seen[-1]]), sid,
                          row[seen[0]], int(seen[-1])))
    drops.sort()
    return ", ".join(f"{sid} {a:.1f}->{b:.1f} (phase {k})" if a != b or k == 0 else
                     f"{sid} {b:.1f} (phase {k})" for b, _, sid, a, k in drops[:n])

