"""What ``twin plan-layout`` prints and draws: the comparison table, the site plot, the heat map.

Plots (matplotlib, Agg) under ``DIR/plots``: ``site.png`` (plan, walls, station footprints,
candidates, rejected candidates, the chosen reflectors with their ids) and ``visible.png``
(visible reflectors per station x build phase: the planner's ray-cast prediction beside the
count the static sweep's scans measured).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from twin.world import World
from twin.world.units import footprint_corners


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fmt(v: float | None, scale: float = 1.0, digits: int = 1) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v * scale:.{digits}f}"


def comparison_table(rows: list[dict[str, Any]]) -> str:
    """Layouts side by side: count, worst visible, worst GDOP, worst error, mean error over
    seeds with its 95 % t interval (several seeds), rows without a fix, stations skipped."""
    head = (f"{'layout':<26}{'n':>4}{'min vis':>9}{'worst GDOP':>12}{'worst err mm':>14}"
            f"{'mean err mm':>13}{'95% over seeds':>16}{'no fix':>8}{'not ok':>8}{'ambig':>7}"
            "  skipped")
    out = [head]
    for r in rows:
        ci = r.get("mean_error_ci95_m")
        cis = (f"[{ci[0] * 1e3:.1f}, {ci[1] * 1e3:.1f}]" if ci else
               f"({r.get('n_seeds', 1)} seed{'s' if r.get('n_seeds', 1) != 1 else ''})")
        out.append(f"{r['name']:<26}{r['n_reflectors']:>4}{r['min_visible'] or 0:>9}"
                   f"{_fmt(r['worst_gdop'], 1, 2):>12}{_fmt(r['worst_error_m'], 1e3):>14}"
                   f"{_fmt(r['mean_error_m'], 1e3):>13}{cis:>16}"
                   f"{r.get('rows_no_fix', 0):>8}{r['rows_not_ok']:>5}/{r['n_rows']:<3}"
                   f"{r['rows_ambiguous']:>6}  {','.join(r['stations_skipped']) or '-'}")
    return "\n".join(out)


def _draw_site(ax: Any, world: World) -> None:
    (x0, y0), (sx, sy) = world.plan.origin_xy, world.plan.size_xy
    ax.add_patch(_rect(x0, y0, sx, sy))
    for u in world.units:
        for poly in u.geometry.polylines:
            ax.plot(poly[:, 0], poly[:, 1], color="0.35", lw=2.5, solid_capstyle="butt")
    L, W = world.robot.footprint_m
    for s in world.stations:
        c = footprint_corners(s.xy[0], s.xy[1], s.yaw_rad, L, W)
        ax.fill(c[:, 0], c[:, 1], color="tab:green", alpha=0.06, lw=0)
        ax.plot(s.xy[0], s.xy[1], "+", color="tab:green", ms=5)
        ax.annotate(s.id, s.xy, fontsize=6, color="tab:green", xytext=(2, 2),
                    textcoords="offset points")


def _rect(x: float, y: float, w: float, h: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, fill=False, ec="tab:blue", lw=1.0, ls="--")


def plot_site(world: World, cand_xy: np.ndarray, rejected_xy: np.ndarray,
              chosen: list[tuple[str, float, float, bool]], path: Path, title: str) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 9))
    _draw_site(ax, world)
    if len(cand_xy):
        ax.scatter(cand_xy[:, 0], cand_xy[:, 1], s=3, color="0.7", label="candidates")
    if len(rejected_xy):
        ax.scatter(rejected_xy[:, 0], rejected_xy[:, 1], s=6, marker="x", color="tab:red",
                   alpha=0.5, lw=0.6, label="rejected (keep-out)")
    for rid, x, y, fixed in chosen:
        ax.plot(x, y, "s" if fixed else "o", color="black" if fixed else "tab:orange",
                ms=8, mec="black")
        ax.annotate(rid, (x, y), fontsize=8, xytext=(4, 4), textcoords="offset points")
    ax.plot([], [], "o", color="tab:orange", mec="black", label="planned")
    ax.plot([], [], "s", color="black", label="fixed")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_heatmaps(stations: list[str], grids: list[tuple[str, np.ndarray]], k: int,
                  path: Path) -> None:
    """Visible count per station (rows) and phase (columns), one panel per grid; a cell below
    ``k`` (too few reflectors for a fix) is framed in red, each number in black or white,
    whichever reads on its cell's colour."""
    plt = _pyplot()
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(1, len(grids), figsize=(5.2 * len(grids), 5.4), squeeze=False)
    vmax = max(float(np.nanmax(g)) if np.isfinite(g).any() else 1.0 for _, g in grids)
    for ax, (title, g) in zip(axes[0], grids, strict=True):
        im = ax.imshow(g, cmap="viridis", vmin=0, vmax=vmax, aspect="auto")
        for (i, j), v in np.ndenumerate(g):
            if not np.isfinite(v):
                continue
            r, gg, b, _ = im.cmap(im.norm(v))
            light = 0.299 * r + 0.587 * gg + 0.114 * b > 0.5  # luma of the cell's colour
            ax.text(j, i, f"{v:.0f}", ha="center", va="center", fontsize=6,
                    color="black" if light else "white", fontweight="bold" if v < k else None)
            if v < k:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="red", lw=1.2))
        ax.set_yticks(range(len(stations)), stations, fontsize=7)
        ax.set_xticks(range(g.shape[1]), [str(j) for j in range(g.shape[1])], fontsize=7)
        ax.set_xlabel("phase (units printed)")
        ax.set_title(title, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8, label="reflectors visible at the station")
    fig.text(0.5, 0.01, f"red frame: fewer than {k} reflectors visible (no fix of the "
             "required quality)", ha="center", fontsize=8, color="red")
    fig.tight_layout(rect=(0.0, 0.04, 1.0, 1.0))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_verification(v: dict[str, Any], promised: int | None, n_stations: int,
                      path: Path) -> None:
    """Stations printed per survey seed and world (bars), wrong prints (red, hatched on top),
    the plan's promise (dashed line)."""
    plt = _pyplot()
    names = [n for n in ("planned", "world", "world_resurveyed") if n in v]
    seeds = v["seeds"]
    fig, ax = plt.subplots(figsize=(2.4 + 1.4 * len(seeds) * len(names) / 2, 4.6))
    w = 0.8 / len(names)
    for j, n in enumerate(names):
        xs = [i + (j - (len(names) - 1) / 2) * w for i in range(len(seeds))]
        good = [r.get("n_printed", 0) - r.get("n_wrong", 0) for r in v[n]]
        bad = [r.get("n_wrong", 0) for r in v[n]]
        ax.bar(xs, good, w, label=f"{n}: printed within tolerance")
        ax.bar(xs, bad, w, bottom=good, color="tab:red", hatch="//",
               label="wrong print (error > tolerance)" if j == 0 else None)
    if promised is not None:
        ax.axhline(promised, color="black", ls="--", lw=1, label=f"promised ({promised})")
    ax.set_xticks(range(len(seeds)), [f"survey seed {s}" for s in seeds])
    ax.set_ylim(0, n_stations + 0.5)
    ax.set_ylabel(f"stations printed (of {n_stations})")
    ax.set_title(f"reduced missions: verified {str(v['verified']).lower()}", fontsize=9)
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
