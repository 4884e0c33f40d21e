"""Figures of a ``twin compare`` run in the manner of the paper's Figs. 13-17.

Reads only files (``map.yaml``, ``initial/stations.csv``, ``optimized/stations.csv``, the
TUM trajectories) so it can redraw any finished run: ``make_plots(compare_dir, world)``.
Errors are drawn in mm per station as bars or markers (no line joins two stations: they are
not a series in time or space); every legend sits outside the axes, below the panels.
"""

from __future__ import annotations

import csv
import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.artist import Artist  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from twin.world.schema import World  # noqa: E402

COLOURS = {"initial": "tab:blue", "optimized": "tab:red", "truth": "tab:green"}
MAPS = ("initial", "optimized")
OFFSET = 0.19  # horizontal offset of the two maps' bars / markers (half a bar width)


def read_stations(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _col(rows: list[dict[str, str]], key: str) -> NDArray[np.float64]:
    return np.array([float(r[key]) if r[key] not in ("", "nan", "None") else np.nan for r in rows])


def _est(rows: list[dict[str, str]], c: str) -> NDArray[np.float64]:
    """Estimated coordinate ``c`` per station; NaN (no bar, no point) where the estimate was
    ``lost``: its pose is the prior echoed, not a measurement."""
    v = _col(rows, f"est_{c}")
    v[[r.get("status") == "lost" for r in rows]] = np.nan
    return v


def printed_mask(rows: list[dict[str, str]]) -> NDArray[np.bool_]:
    """True where the station's unit was printed (skipped and failed prints: False)."""
    return np.array([r.get("printed", "").lower() in ("true", "1") for r in rows], bool)


def legend_below(fig: plt.Figure, axes: list[plt.Axes], ncol: int = 4,
                 extra: tuple[list[Artist], list[str]] | None = None,
                 reserve: float = 0.0) -> None:
    """One legend for all panels, under them (outside every axes' data area); ``reserve``: a
    figure fraction kept free beneath it (for a note)."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if extra is not None:
        handles += extra[0]
        labels += extra[1]
    rows = (len(labels) + ncol - 1) // ncol
    fig.tight_layout(rect=(0.0, reserve + 0.05 * rows + 0.03, 1.0, 1.0))
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, reserve))


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=120, bbox_inches="tight")  # legends outside the axes included
    plt.close(fig)
    return path


def _station_err_mm(rows: list[dict[str, str]]) -> NDArray[np.float64]:
    """(n, 2) estimate minus truth in x and y [mm] per station (NaN where lost)."""
    return np.stack([_est(rows, "x") - _col(rows, "true_x"),
                     _est(rows, "y") - _col(rows, "true_y")], axis=1) * 1e3


def _markers(ax: plt.Axes, x: NDArray[np.float64], v: NDArray[np.float64], name: str,
             label: str, printed: NDArray[np.bool_] | None = None) -> None:
    """Signed values as stems from zero with a marker: one per station, no joining line;
    hollow where the station was not printed (``printed`` False)."""
    ok = np.ones(len(v), bool) if printed is None else printed
    ax.vlines(x, 0.0, v, color=COLOURS[name], lw=1.2)
    ax.plot(x[ok], v[ok], "o", color=COLOURS[name], ms=5, ls="none", label=label)
    ax.plot(x[~ok], v[~ok], "o", mfc="white", mec=COLOURS[name], ms=6, ls="none")


def plot_station_coordinates(runs: dict[str, list[dict[str, str]]], out: Path) -> Path:
    """Fig. 15: the station coordinates estimated with both maps, as their error against the
    truth in x and y [mm] per station (the truth is the zero line)."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.3), sharey=True)
    ids = [r["station"] for r in runs["optimized"]]
    x = np.arange(len(ids), dtype=float)
    for k, name in enumerate(MAPS):
        err = _station_err_mm(runs[name])
        for j, ax in enumerate(axes):
            _markers(ax, x + (2 * k - 1) * OFFSET, err[:, j], name, f"{name} map",
                     printed_mask(runs[name]))
    for ax, c in zip(axes, ("x", "y"), strict=True):
        ax.axhline(0.0, color=COLOURS["truth"], lw=1.5, label="truth (zero error)")
        ax.set_xticks(x, ids, fontsize=8)
        ax.set_ylabel(f"estimated minus true {c} (mm)")
        ax.set_title(f"station coordinates: error in {c} (mm)")
        ax.grid(alpha=0.3)
    hollow = plt.Line2D([], [], marker="o", mfc="white", mec="0.3", ls="none")
    legend_below(fig, list(axes), ncol=4, extra=([hollow], ["hollow: station not printed"]))
    return _save(fig, out)


def plot_relative_errors(runs: dict[str, list[dict[str, str]]], out: Path) -> Path:
    """Fig. 16: distance between adjacent stations, estimated minus true [mm] per pair (left:
    the true distances for scale)."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.3), gridspec_kw={"width_ratios": (1, 2)})
    ids = [r["station"] for r in runs["optimized"]]
    labels = [f"{a}-{b}" for a, b in zip(ids[:-1], ids[1:], strict=True)]
    x = np.arange(len(labels), dtype=float)

    def dist(rows: list[dict[str, str]], which: str) -> NDArray[np.float64]:
        xy = (np.stack([_col(rows, "true_x"), _col(rows, "true_y")], 1) if which == "true"
              else np.stack([_est(rows, "x"), _est(rows, "y")], 1))
        return np.linalg.norm(np.diff(xy, axis=0), axis=1)

    axes[0].bar(x, dist(runs["optimized"], "true"), color="0.6",
                label="true distance (optimized map's run)")
    axes[0].set_ylabel("true distance (m)")
    axes[0].set_title("distance of adjacent stations (m)")
    for k, name in enumerate(MAPS):  # each run against its own truth: the robot stops
        rows = runs[name]  # where its estimate says, a few mm apart between the runs
        _markers(axes[1], x + (2 * k - 1) * OFFSET, (dist(rows, "est") - dist(rows, "true"))
                 * 1e3, name, f"{name} map: estimated minus true")
    axes[1].axhline(0.0, color=COLOURS["truth"], lw=1.5)
    axes[1].set_ylabel("estimated minus true (mm)")
    axes[1].set_title("relative error of adjacent stations (mm)")
    for ax in axes:
        ax.set_xticks(x, labels, rotation=60, fontsize=7)
        ax.grid(alpha=0.3)
    legend_below(fig, list(axes), ncol=3)
    return _save(fig, out)


def _skip_note(rows: list[dict[str, str]], name: str) -> list[str]:
    """'initial map not printed: S4 (protection level 52.7 mm above ...); ...' wrapped to
    the figure's width (lines)."""
    out = []
    for r in rows:
        if printed_mask([r])[0]:
            continue
        why = (r.get("skip_reason") or r.get("print_status") or "skipped").split(";")[0]
        why = why.removeprefix("estimate degraded: ").removeprefix("estimate ")
        out.append(f"{r['station']} ({why[:60]})")
    return textwrap.wrap(f"{name} map not printed: " + ("; ".join(out) if out else "none"),
                         230)


def plot_absolute_errors(runs: dict[str, list[dict[str, str]]], out: Path) -> Path:
    """Fig. 17: absolute localization errors per station (x, y, total) for both maps; the means
    are over the printed stations, skipped ones hatched and named with their reason."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6))
    ids = [r["station"] for r in runs["optimized"]]
    x = np.arange(len(ids), dtype=float)
    means: dict[str, list[str]] = {"x": [], "y": [], "total": []}
    for k, name in enumerate(MAPS):
        rows = runs[name]
        e = np.abs(_station_err_mm(rows))
        ok = printed_mask(rows)
        xs = x + (2 * k - 1) * OFFSET
        for ax, v, lab in zip(axes, (e[:, 0], e[:, 1], np.hypot(e[:, 0], e[:, 1])),
                              ("x", "y", "total"), strict=True):
            mean = float(np.nanmean(v[ok])) if np.isfinite(v[ok]).any() else float("nan")
            means[lab].append(f"{name} {mean:.1f} mm (n={int(ok.sum())})" if math.isfinite(mean)
                              else f"{name} - (none printed)")
            ax.bar(xs[ok], v[ok], width=2 * OFFSET, color=COLOURS[name], label=f"{name} map")
            ax.bar(xs[~ok], v[~ok], width=2 * OFFSET, color="none", ec=COLOURS[name],
                   hatch="///", lw=0.8)
    for ax, lab in zip(axes, ("x", "y", "total"), strict=True):
        ax.set_title(f"absolute error in {lab} (mm)\nmean of the printed: "
                     f"{', '.join(means[lab])}", fontsize=8.5)
    for ax in axes:
        ax.set_xticks(x, ids, fontsize=7)
        ax.grid(alpha=0.3)
    skipped = Patch(facecolor="none", edgecolor="0.3", hatch="///")
    note = [line for m in MAPS for line in _skip_note(runs[m], m)]
    legend_below(fig, list(axes), ncol=3,
                 extra=([skipped], ["hatched: station not printed (not in the means)"]),
                 reserve=0.028 * len(note) + 0.01)
    fig.text(0.01, 0.005, "\n".join(note), fontsize=6.5, va="bottom", color="0.25")
    return _save(fig, out)


def make_plots(compare_dir: Path, world: World) -> list[Path]:
    """Write every figure under ``compare_dir/renders`` and return their paths (a step bar on
    a terminal: the five figures take some seconds)."""
    from twin.mission.plots_site import plot_map_errors, plot_site
    from twin.tools.progress import step_bar

    compare_dir = Path(compare_dir)
    out = compare_dir / "renders"
    out.mkdir(parents=True, exist_ok=True)
    runs = {m: read_stations(compare_dir / m / "stations.csv") for m in MAPS}
    has_map = (compare_dir / "map.yaml").is_file()
    paths = []
    with step_bar("figures", 4 + int(has_map)) as step:
        if has_map:
            step("Fig. 13 map errors")
            paths.append(plot_map_errors(compare_dir, world, out / "fig13_map_errors.png"))
        step("Fig. 15 station coordinates")
        paths.append(plot_station_coordinates(runs, out / "fig15_station_coordinates.png"))
        step("Fig. 16 relative errors")
        paths.append(plot_relative_errors(runs, out / "fig16_relative_errors.png"))
        step("Fig. 17 absolute errors")
        paths.append(plot_absolute_errors(runs, out / "fig17_absolute_errors.png"))
        step("site top view")
        paths.append(plot_site(compare_dir, world, runs, out / "site_top_view.png"))
    return paths
