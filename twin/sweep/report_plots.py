"""Plots of a sweep report (matplotlib, Agg) under ``DIR/plots``: error against reflector
count (mean over seeds with its 95 % interval), a map of each point's layout with the stations
coloured by their worst phase, and for the best point and the base world's layout a stations x
phases heatmap of the visible reflectors (:mod:`twin.sweep.report` ranks the points)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.robot_dims import FOOTPRINT_M
from twin.sweep.report import PointSummary, SweepData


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
        m = p.mean_error_m * 1e3
        lo, hi = (p.seed_errors.ci95 if p.seed_errors.ci95 is not None
                  else (p.mean_error_m, p.mean_error_m))
        ax.errorbar(p.n_reflectors, m, yerr=[[m - lo * 1e3], [hi * 1e3 - m]], fmt="o",
                    color="tab:blue", capsize=3, zorder=3)
        ax.scatter(p.n_reflectors, (p.worst_error_m or 0.0) * 1e3, color="tab:red", marker="v",
                   zorder=3)
        ax.annotate(p.label, (p.n_reflectors, (p.worst_error_m or 0.0) * 1e3), fontsize=7,
                    xytext=(4, 2), textcoords="offset points")
    ax.scatter([], [], color="tab:blue", label="mean error over seeds, 95 % t interval "
               "(of each seed's mean over stations and phases)")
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
    L, W = geometry.get("footprint_m", list(FOOTPRINT_M))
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
    ax.set_title(f"#{rank} {p.label}: {p.n_reflectors} reflectors, no fix {p.no_fix}/"
                 f"{p.n_rows}, not ok {p.not_ok}/{p.n_rows}, mean error "
                 f"{'-' if p.mean_error_m is None else f'{p.mean_error_m * 1e3:.1f}'} mm\n"
                 "(n) = fewest reflectors visible at the station over phases", fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_visible_heatmap(p: PointSummary, path: Path, title: str) -> None:
    plt = _pyplot()
    from matplotlib.patches import Rectangle

    g = p.visible_grid
    fig, ax = plt.subplots(figsize=(1.2 + 0.45 * g.shape[1], 1.2 + 0.35 * g.shape[0]))
    im = ax.imshow(np.ma.masked_invalid(g), cmap="viridis", aspect="auto",
                   vmin=0, vmax=max(3.0, float(np.nanmax(g)) if np.isfinite(g).any() else 3.0))
    norm = im.norm
    for i in range(g.shape[0]):
        for k in range(g.shape[1]):
            if np.isfinite(g[i, k]):
                # text readable on its cell: dark on viridis' light (yellow-green) end, white
                # on its dark (purple-blue) end; not-ok cells framed in red, not red text
                light = float(norm(g[i, k])) > 0.55
                ax.text(k, i, f"{g[i, k]:.0f}" if g[i, k] == round(g[i, k]) else f"{g[i, k]:.1f}",
                        ha="center", va="center", fontsize=6,
                        color="black" if light else "white",
                        fontweight="bold" if p.bad_grid[i, k] else "normal")
                if p.bad_grid[i, k]:
                    ax.add_patch(Rectangle((k - 0.5, i - 0.5), 1, 1, fill=False, lw=1.5,
                                           edgecolor="red"))
    ax.set_yticks(range(g.shape[0]), p.station_order, fontsize=7)
    ax.set_xticks(range(g.shape[1]), [str(k) for k in range(g.shape[1])], fontsize=7)
    ax.set_xlabel("build phase k (units of the first k stations printed)")
    ax.set_ylabel("station")
    ax.set_title(f"{title}\nvisible reflectors (red frame: not ok for some seed)", fontsize=8)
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
