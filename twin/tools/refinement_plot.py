"""The map's evolution under online refinement: one line per reflector over the run.

Reads ``map_history.csv`` (:mod:`twin.tools.refinement`), so any finished run can be
redrawn. With the world's truth each reflector's error (mm) against where it stands; without
(a real robot's bag), its displacement from the input map. The gauge reflectors define the map
frame and never move: they are left out. Learned reflectors start where they were promoted.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_map_refinement(history_csv: Path, out_png: Path,
                        truth_xy: Mapping[str, Sequence[float]] | None,
                        gauge: tuple[str, ...], learned: set[str]) -> None:
    series: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    ticks: dict[float, str] = {}
    with history_csv.open() as f:
        for r in csv.DictReader(f):
            t = float(r["t_s"])
            series[r["id"]].append((t, float(r["x_m"]), float(r["y_m"])))
            ticks[t] = r["station"]
    truth = {k: np.asarray(v, float) for k, v in (truth_xy or {}).items()}
    known = bool(truth)
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=110)
    for rid, pts in sorted(series.items()):
        if rid in gauge:
            continue
        a = np.array(pts)
        ref = truth.get(rid, a[0, 1:]) if known else a[0, 1:]
        if known and rid in learned:  # learned: against the nearest true one
            ref = min(truth.values(), key=lambda p: float(np.hypot(*(p - a[-1, 1:]))))
        err_mm = 1e3 * np.hypot(a[:, 1] - ref[0], a[:, 2] - ref[1])
        style = "--" if rid in learned else "-"
        ax.plot(a[:, 0], err_mm, style, marker=".", label=rid + (" (learned)" if rid in learned
                                                              else ""))
    ts = sorted(ticks)
    ax.set_xticks(ts, [ticks[t] for t in ts], rotation=90, fontsize=7)
    ax.set_xlabel("station at which the robot adopted the map (simulated time order)")
    ax.set_ylabel("error against the truth (mm)" if known
                  else "displacement from the input map (mm)")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.set_title("Online map refinement: each reflector's "
                 + ("error" if known else "displacement") + " over the run")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(out_png)
    plt.close(fig)
