"""Figures of ``--runs N`` as distributions over the draws (DIR/renders).

* ``fig17_station_errors_box.png``: Fig. 17 of the paper (absolute station errors) as box
  plots over the draws, per station, initial next to optimized map;
* ``mean_error_draws.png``: each map's mean station error per draw (points) with the mean
  and its 95 % interval (:mod:`twin.core.spread`).

A station's error of a draw counts where it was measured (status not ``lost``, finite error,
as :meth:`twin.mission.results.MissionResult.errors_m`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from twin.experiment.draws import DrawPlan
from twin.experiment.summary import DrawsSummary

COLOURS = {"initial": "tab:orange", "optimized": "tab:blue"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def station_errors(path: Path) -> dict[str, float]:
    """Measured station errors [m] of one mission's stations.csv."""
    out: dict[str, float] = {}
    try:
        with path.open() as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return out
    for r in rows:
        try:
            e = float(r.get("pos_err_m") or "nan")
        except ValueError:
            continue
        if r.get("status") != "lost" and math.isfinite(e):
            out[r["station"]] = e
    return out


def errors_over_draws(plan: DrawPlan, maps: list[str]) -> dict[str, dict[str, list[float]]]:
    """map -> station -> errors over the draws (in the world's station order of draw 0)."""
    out: dict[str, dict[str, list[float]]] = {m: {} for m in maps}
    for i, _ in enumerate(plan.seeds):
        for m in maps:
            sub = plan.run_dir(i) / m if plan.kind == "compare" else plan.run_dir(i)
            for sid, e in station_errors(sub / "stations.csv").items():
                out[m].setdefault(sid, []).append(e)
    return out


def plot_station_boxes(errs: dict[str, dict[str, list[float]]], n_draws: int,
                       path: Path) -> Path:
    plt = _pyplot()
    maps = list(errs)
    stations = list(dict.fromkeys(s for m in maps for s in errs[m]))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * len(stations) + 2), 4.5))
    width = 0.8 / max(len(maps), 1)
    for k, m in enumerate(maps):
        pos = [i + (k - (len(maps) - 1) / 2) * width for i in range(len(stations))]
        data = [[e * 1e3 for e in errs[m].get(s, [])] for s in stations]
        keep = [(p, d) for p, d in zip(pos, data, strict=True) if d]
        if not keep:
            continue
        bp = ax.boxplot([d for _, d in keep], positions=[p for p, _ in keep],
                        widths=width * 0.9, patch_artist=True, manage_ticks=False)
        for b in bp["boxes"]:
            b.set_facecolor(COLOURS.get(m, "0.7"))
            b.set_alpha(0.6)
        ax.plot([], [], "s", color=COLOURS.get(m, "0.7"), label=f"{m} map")
    ax.set_xticks(range(len(stations)), stations, fontsize=8)
    ax.set_xlabel("station")
    ax.set_ylabel("absolute position error [mm]")
    ax.set_title(f"Fig. 17 over {n_draws} draws: station errors (box: quartiles, whiskers "
                 "1.5 IQR)", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_mean_errors(summary: DrawsSummary, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    for k, (m, figs) in enumerate(summary.maps.items()):
        s = figs["mean_error_m"]
        vals = [v * 1e3 for v in s.values if v is not None]
        ax.scatter([k] * len(vals), vals, color=COLOURS.get(m, "0.5"), alpha=0.7, zorder=3)
        if s.mean is not None:
            lo, hi = s.ci95 if s.ci95 is not None else (s.mean, s.mean)
            ax.errorbar(k + 0.15, s.mean * 1e3, yerr=[[(s.mean - lo) * 1e3],
                                                      [(hi - s.mean) * 1e3]],
                        fmt="o", color="k", capsize=4, zorder=4)
    ax.set_xticks(range(len(summary.maps)), [f"{m} map" for m in summary.maps])
    ax.set_xlim(-0.6, len(summary.maps) - 0.4)
    ax.set_ylabel("mean station error of a draw [mm]")
    ax.set_title(f"{len(summary.seeds)} draws; black: mean with 95 % t interval", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def make_draw_plots(plan: DrawPlan, summary: DrawsSummary) -> list[Path]:
    out = plan.out / "renders"
    out.mkdir(parents=True, exist_ok=True)
    maps = list(summary.maps)
    return [plot_station_boxes(errors_over_draws(plan, maps), len(plan.seeds),
                               out / "fig17_station_errors_box.png"),
            plot_mean_errors(summary, out / "mean_error_draws.png")]
