"""Rank a sweep's parameter points and draw its plots (everything from the sweep directory).

A point (one layout with one value of every other axis) is summarized over its seeds and over
all its (station, phase) rows:

* ``not_ok``: rows whose status is not ``ok`` (degraded, lost, ambiguous), out of all rows;
* ``worst_error_m`` / ``worst_station``: the largest position error of any row with an
  estimate; ``mean_error_m``: the mean over those rows; ``worst_heading_rad`` likewise;
* ``mean_visible`` / ``min_visible``: true reflectors seen (see :mod:`twin.sweep.static`).

Ranking: points with a failed run last, then fewest not-ok rows, then smallest worst error,
then smallest mean error. Plots (matplotlib, Agg) under ``DIR/plots``: error against reflector
count, a map of each point's layout with the stations coloured by their worst phase, and for the
best point and the base world's layout a stations x phases heatmap of the visible reflectors.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twin.sweep.store import ResultStore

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
        frac = self.not_ok / self.n_rows if self.n_rows else math.inf
        worst = self.worst_error_m if self.worst_error_m is not None else math.inf
        mean = self.mean_error_m if self.mean_error_m is not None else math.inf
        return (float(self.runs_failed > 0 or self.runs_ok == 0), frac, worst, mean,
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
        rows = [row for r in runs if r["status"] == "ok" for row in rows_by_run[r["run_key"]]]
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
            worst_error_m=worst[0] if worst else None, worst_station=worst[1] if worst else None,
            mean_error_m=float(np.mean([e for e, _ in errs])) if errs else None,
            worst_heading_rad=max(heads) if heads else None,
            mean_visible=float(np.mean(vis)) if vis else None,
            min_visible=min(vis) if vis else None, station_quality=quality,
            station_min_visible=minvis, visible_grid=grid, bad_grid=bad, station_order=order))
    return sorted(out, key=PointSummary.rank_key)


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.1f}"


def format_table(points: list[PointSummary]) -> str:
    w = max([len(p.label) + (7 if p.is_base_layout else 0) for p in points] + [6])
    head = (f"{'rank':>4}  {'layout':<{w}} {'refl':>4} {'runs':>6} {'worst':>7} {'at':>4} "
            f"{'mean':>6} {'worst':>7} {'not ok':>9} {'mean':>5} {'min':>4}")
    unit = (f"{'':>4}  {'':<{w}} {'':>4} {'ok/all':>6} {'[mm]':>7} {'':>4} {'[mm]':>6} "
            f"{'[deg]':>7} {'rows':>9} {'vis':>5} {'vis':>4}")
    lines = [head, unit]
    for i, p in enumerate(points, 1):
        name = p.label + (" (base)" if p.is_base_layout else "")
        hd = "-" if p.worst_heading_rad is None else f"{math.degrees(p.worst_heading_rad):.3f}"
        lines.append(
            f"{i:>4}  {name:<{w}} {p.n_reflectors:>4} "
            f"{p.runs_ok:>2}/{p.runs_ok + p.runs_failed:<3} "
            f"{_mm(p.worst_error_m):>7} {p.worst_station or '-':>4} {_mm(p.mean_error_m):>6} "
            f"{hd:>7} {f'{p.not_ok}/{p.n_rows}':>9} "
            f"{'-' if p.mean_visible is None else f'{p.mean_visible:.2f}':>5} "
            f"{'-' if p.min_visible is None else p.min_visible:>4}")
    return "\n".join(lines)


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


# -- plots ---------------------------------------------------------------------------------
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:80]


def plot_error_vs_count(points: list[PointSummary], path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for p in points:
        if p.mean_error_m is None:
            continue
        ax.scatter(p.n_reflectors, p.mean_error_m * 1e3, color="tab:blue", zorder=3)
        ax.scatter(p.n_reflectors, (p.worst_error_m or 0.0) * 1e3, color="tab:red", marker="v",
                   zorder=3)
        ax.annotate(p.label, (p.n_reflectors, (p.worst_error_m or 0.0) * 1e3), fontsize=7,
                    xytext=(4, 2), textcoords="offset points")
    ax.scatter([], [], color="tab:blue", label="mean error over stations and phases")
    ax.scatter([], [], color="tab:red", marker="v", label="worst station error")
    ax.set_xlabel("reflectors in the layout")
    ax.set_ylabel("position error [mm]")
    ax.set_title("Localization error against reflector count")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_layout_map(p: PointSummary, geometry: dict[str, Any], path: Path, rank: int) -> None:
    plt = _pyplot()
    from matplotlib.patches import Polygon, Rectangle

    colours = {"ok": "tab:green", "degraded": "tab:orange", "lost": "tab:red"}
    fig, ax = plt.subplots(figsize=(8, 8))
    plan = geometry.get("plan")
    if plan:
        ax.add_patch(Rectangle(plan["origin_xy"], *plan["size_xy"], fill=False, lw=1,
                               ls="--", color="0.4"))
    for uid, polys in geometry.get("units", {}).items():
        for poly in polys:
            a = np.asarray(poly)
            ax.plot(a[:, 0], a[:, 1], color="0.25", lw=3, solid_capstyle="butt")
        ax.annotate(uid, polys[0][0], fontsize=6, color="0.35")
    L, W = geometry.get("footprint_m", [2.4, 1.4])
    base_ids = {r[0]: (r[1], r[2]) for r in geometry.get("base_reflectors", [])}
    for s in geometry.get("stations", []):
        q = p.station_quality.get(s["id"])
        c, sn = math.cos(s["yaw_rad"]), math.sin(s["yaw_rad"])
        corners = [(s["xy"][0] + c * dx - sn * dy, s["xy"][1] + sn * dx + c * dy)
                   for dx, dy in ((L / 2, W / 2), (-L / 2, W / 2), (-L / 2, -W / 2),
                                  (L / 2, -W / 2))]
        ax.add_patch(Polygon(corners, closed=True, fill=False, lw=0.4, color="0.75"))
        ax.scatter(*s["xy"], s=70, color=colours.get(q or "", "0.7"), edgecolor="k", zorder=4)
        mv = p.station_min_visible.get(s["id"])
        ax.annotate(f"{s['id']}" + ("" if mv is None else f" ({mv})"), s["xy"], fontsize=6,
                    xytext=(5, -3), textcoords="offset points", zorder=5)
    for rid, x, y in p.reflectors:
        kept = base_ids.get(rid) == (x, y)
        ax.scatter(x, y, marker="^", s=60, color="tab:blue" if kept else "tab:purple",
                   edgecolor="k", zorder=4)
        ax.annotate(rid, (x, y), fontsize=7, xytext=(4, 4), textcoords="offset points")
    for q, col in colours.items():
        ax.scatter([], [], color=col, edgecolor="k", label=f"station worst phase: {q}")
    ax.scatter([], [], marker="^", color="tab:blue", edgecolor="k", label="reflector (base)")
    ax.scatter([], [], marker="^", color="tab:purple", edgecolor="k", label="reflector (new)")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.2)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"#{rank} {p.label}: {p.n_reflectors} reflectors, not ok {p.not_ok}/{p.n_rows}\n"
                 "(n) = fewest reflectors visible at the station over phases", fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_visible_heatmap(p: PointSummary, path: Path, title: str) -> None:
    plt = _pyplot()
    g = p.visible_grid
    fig, ax = plt.subplots(figsize=(1.2 + 0.45 * g.shape[1], 1.2 + 0.35 * g.shape[0]))
    im = ax.imshow(np.ma.masked_invalid(g), cmap="viridis", aspect="auto",
                   vmin=0, vmax=max(3.0, float(np.nanmax(g)) if np.isfinite(g).any() else 3.0))
    for i in range(g.shape[0]):
        for k in range(g.shape[1]):
            if np.isfinite(g[i, k]):
                ax.text(k, i, f"{g[i, k]:.0f}" if g[i, k] == round(g[i, k]) else f"{g[i, k]:.1f}",
                        ha="center", va="center", fontsize=6,
                        color="red" if p.bad_grid[i, k] else "white")
    ax.set_yticks(range(g.shape[0]), p.station_order, fontsize=7)
    ax.set_xticks(range(g.shape[1]), [str(k) for k in range(g.shape[1])], fontsize=7)
    ax.set_xlabel("build phase k (units of the first k stations printed)")
    ax.set_ylabel("station")
    ax.set_title(f"{title}\nvisible reflectors (red: not ok)", fontsize=8)
    fig.colorbar(im, ax=ax, label="visible reflectors (mean over seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_plots(data: SweepData, points: list[PointSummary], plot_dir: Path) -> list[Path]:
    plot_dir.mkdir(parents=True, exist_ok=True)
    out = []
    path = plot_dir / "error_vs_reflector_count.png"
    plot_error_vs_count(points, path)
    out.append(path)
    for rank, p in enumerate(points, 1):
        path = plot_dir / f"layout_{rank:02d}_{_safe(p.label)}.png"
        plot_layout_map(p, data.geometry, path, rank)
        out.append(path)
    picks: list[tuple[str, PointSummary]] = []
    if points:
        picks.append(("best", points[0]))
    base = next((p for p in points if p.is_base_layout), None)
    if base is not None and (not points or base is not points[0]):
        picks.append(("base", base))
    for tag, p in picks:
        path = plot_dir / f"visible_{tag}_{_safe(p.label)}.png"
        plot_visible_heatmap(p, path, f"{tag}: {p.label} ({p.n_reflectors} reflectors)")
        out.append(path)
    return out
