"""The map's Fig. 13 and the site top view of a ``twin compare`` run (:mod:`twin.mission.plots`
draws the station figures and calls these)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.text import Text
from matplotlib.transforms import Bbox
from numpy.typing import NDArray
from scipy.optimize import brentq
from scipy.stats import norm

from twin.mission.plots import COLOURS, MAPS, _save, legend_below, plt, printed_mask
from twin.tools.mapfile import load_map_file
from twin.world.schema import World

FloatArray = NDArray[np.float64]
QUANTILE = 0.99  # "where 99 % of surveys would put the error" (issue 31)


def radius_quantile_m(cov_xy: FloatArray, q: float) -> float:
    """Radius r with P(|e| <= r) = q for a 2-D error e ~ N(0, cov_xy). With the covariance's
    eigenvalues l1, l2 and the whitened error in polar coordinates (s, t), |e| <= r is
    s <= r / sqrt(l1 cos^2 t + l2 sin^2 t), so P = mean over t of 1 - exp(-r^2 / (2 (l1 cos^2 t
    + l2 sin^2 t))); the mean over a uniform grid of t converges exponentially (periodic)."""
    lam = np.clip(np.linalg.eigvalsh(np.asarray(cov_xy, float)), 0.0, None)
    if float(lam[1]) <= 1e-30:
        return 0.0
    t = np.linspace(0.0, 2.0 * np.pi, 512, endpoint=False)
    qt = np.maximum(lam[1] * np.cos(t) ** 2 + lam[0] * np.sin(t) ** 2, 1e-300)

    def cdf(r: float) -> float:
        return float(np.mean(1.0 - np.exp(-r * r / (2.0 * qt))))

    hi = math.sqrt(float(lam[1])) * 10.0
    return float(brentq(lambda r: cdf(r) - q, 0.0, hi, xtol=1e-9 * hi))


def plot_map_errors(compare_dir: Path, world: World, out: Path) -> Path:
    """Fig. 13: per-reflector error of the initial and the optimized map against truth (this
    one survey), beside where 99 % of surveys would put the optimized map's error (the
    quantile of its marginal covariance: one survey's bars mostly sit well below it)."""
    mf = load_map_file(compare_dir / "map.yaml")
    truth = np.array([world.reflector(i).xy for i in mf.ids])
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6), sharex=True)
    x = np.arange(len(mf.ids), dtype=float)
    for k, (name, xy) in enumerate((("initial", mf.initial_xy_m),
                                    ("optimized", mf.optimized_xy_m))):
        e = np.abs(xy - truth) * 1e3
        for ax, v in zip(axes, (e[:, 0], e[:, 1], np.hypot(e[:, 0], e[:, 1])), strict=True):
            ax.bar(x + (k - 0.5) * 0.38, v, width=0.38, color=COLOURS[name],
                   label=f"{name} map: this survey's error")
    z = norm.ppf(0.5 + 0.5 * QUANTILE)
    for j, ax in enumerate(axes[:2]):
        ax.plot(x + 0.19, z * np.sqrt(mf.cov_xy[:, j, j]) * 1e3, "k_", ms=12, mew=2,
                label=f"{QUANTILE * 100:.0f} % of surveys within (optimized map's covariance)")
    r99 = [radius_quantile_m(c, QUANTILE) * 1e3 for c in mf.cov_xy]
    r50 = [radius_quantile_m(c, 0.5) * 1e3 for c in mf.cov_xy]
    axes[2].plot(x + 0.19, r99, "k_", ms=12, mew=2)
    axes[2].plot(x + 0.19, r50, "_", color="0.5", ms=12, mew=2,
                 label="50 % of surveys within (median error, same covariance)")
    for ax, lab in zip(axes, ("x", "y", "total"), strict=True):
        ax.set_title(f"map error in {lab} (mm)")
        ax.set_xticks(x, mf.ids)
        ax.grid(alpha=0.3)
    fig.suptitle(f"map error of one survey (bars) against its spread over surveys (ticks: "
                 f"quantiles of the optimized map's marginal covariance); {mf.gauge[0]}, "
                 f"{mf.gauge[1]} fix the frame", fontsize=9)
    legend_below(fig, list(axes), ncol=2)
    return _save(fig, out)


def _tum_xy(path: Path) -> FloatArray:
    if not path.is_file():
        return np.empty((0, 2))
    data = np.loadtxt(path, ndmin=2)
    return data[:, 1:3] if data.size else np.empty((0, 2))


# label offsets tried in turn (points): right-above first, then the other quadrants
_OFFSETS = ((4.0, 3.0), (4.0, -10.0), (-4.0, 3.0), (-4.0, -10.0), (6.0, -3.5), (-6.0, -3.5),
            (0.0, 7.0), (0.0, -14.0))


def place_labels(ax: plt.Axes, points: FloatArray, texts: list[str], fontsize: float,
                 boxes: list[Bbox]) -> list[Text]:
    """Annotate each point with the first offset whose text box overlaps none in ``boxes``
    (greedy, display coordinates of the final axes limits); ``boxes`` grows by the new ones."""
    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]  # Agg
    placed: list[Text] = []
    for p, t in zip(points, texts, strict=True):
        best = None
        for dx, dy in _OFFSETS:
            ann = ax.annotate(t, p, textcoords="offset points", xytext=(dx, dy),
                              fontsize=fontsize, ha="left" if dx >= 0 else "right")
            bb = ann.get_window_extent(renderer).expanded(1.05, 1.1)
            if not any(bb.overlaps(b) for b in boxes):
                best = (ann, bb)
                break
            ann.remove()
        if best is None:  # crowded everywhere: the first choice
            ann = ax.annotate(t, p, textcoords="offset points", xytext=_OFFSETS[0],
                              fontsize=fontsize)
            best = (ann, ann.get_window_extent(renderer))
        placed.append(best[0])
        boxes.append(best[1])
    return placed


def plot_site(compare_dir: Path, world: World, runs: dict[str, list[dict[str, str]]],
              out: Path) -> Path:
    """Top view: plan, units (printed or skipped in the optimized map's run), reflectors,
    stations and both runs' true paths; the legend to the right of the axes."""
    fig, ax = plt.subplots(figsize=(9, 9))
    x0, y0 = world.plan.origin_xy
    sx, sy = world.plan.size_xy
    ax.add_patch(plt.Rectangle((x0, y0), sx, sy, fill=False, ec="tab:blue", lw=1.5,
                               label="plan area"))
    rows = runs["optimized"]
    printed = {r["station"]: bool(v) for r, v in zip(rows, printed_mask(rows), strict=True)}
    styles = {True: ("0.35", "-", "unit printed (optimized map's run)"),
              False: ("tab:orange", "-", "unit not printed: skipped or failed (same run)"),
              None: ("0.7", ":", "unit of a station not in the run")}
    for st in world.stations:
        colour, ls, _ = styles[printed.get(st.id)]
        for poly in world.unit(st.unit).geometry.polylines:
            ax.plot(poly[:, 0], poly[:, 1], ls, color=colour, lw=3, solid_capstyle="butt")
    for key in (True, False, None):
        if key in printed.values() or (key is None and len(printed) < len(world.stations)):
            colour, ls, lab = styles[key]
            ax.plot([], [], ls, color=colour, lw=3, label=lab)
    for name in MAPS:
        xy = _tum_xy(compare_dir / name / "traj_truth.tum")
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], "-", color=COLOURS[name], lw=0.8, alpha=0.7,
                    label=f"true path, {name} map's run")
    r_xy = np.array([r.xy for r in world.reflectors])
    ax.plot(r_xy[:, 0], r_xy[:, 1], "r^", ms=9, label="reflectors (true)")
    s_xy = np.array([st.xy for st in world.stations])
    ax.plot(s_xy[:, 0], s_xy[:, 1], "o", color=COLOURS["truth"], ms=4, label="stations")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"site {world.name}: units coloured by the optimized map's run, "
                 f"paths of both maps' runs", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    boxes: list[Bbox] = []
    place_labels(ax, r_xy, [r.id for r in world.reflectors], 9, boxes)
    place_labels(ax, s_xy, [st.id for st in world.stations], 7, boxes)
    return _save(fig, out)
