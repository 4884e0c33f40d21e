"""Files of the as-built QA (:mod:`twin.mission.asbuilt`): ``asbuilt.csv`` (one row per printed
unit), ``asbuilt_joints.csv`` (one row per joint between printed units) and ``asbuilt.png``
(the plan, every printed chunk coloured by its lateral deviation, a colour bar in mm)."""

from __future__ import annotations

import csv
from pathlib import Path

from twin.mission.asbuilt import AsBuiltReport

UNIT_COLUMNS = ("unit", "station", "n_layers", "n_chunks", "mean_dev_m", "max_dev_m",
                "mean_disp_m", "height_err_m", "max_disp_m", "print_tolerance_m",
                "within_tolerance")
JOINT_COLUMNS = ("unit_a", "end_a", "station_a", "unit_b", "end_b", "station_b", "n_layers",
                 "gap_m", "step_m", "max_abs_gap_m")


def write_asbuilt(report: AsBuiltReport, out_dir: Path, source: str = "") -> list[Path]:
    """The two CSV files and the figure (``source``: what the run was, e.g. "optimized map",
    named in the figure's title)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "asbuilt.csv", out_dir / "asbuilt_joints.csv"]
    with open(paths[0], "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(UNIT_COLUMNS)
        for u in report.units:
            w.writerow([u.unit, u.station, u.n_layers, u.n_chunks, f"{u.mean_dev_m:.5f}",
                        f"{u.max_dev_m:.5f}", f"{u.mean_disp_m:.5f}", f"{u.height_err_m:.5f}",
                        f"{u.max_disp_m:.5f}", f"{u.tolerance_m:.5f}",
                        int(u.within_tolerance)])
    with open(paths[1], "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(JOINT_COLUMNS)
        for j in report.joints:
            w.writerow([j.unit_a, j.end_a, j.station_a, j.unit_b, j.end_b, j.station_b,
                        j.n_layers, f"{j.gap_m:.5f}", f"{j.step_m:.5f}",
                        f"{j.max_abs_gap_m:.5f}"])
    paths.append(plot_asbuilt(report, out_dir / "asbuilt.png", source))
    return paths


def plot_asbuilt(report: AsBuiltReport, path: Path, source: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, ax = plt.subplots(figsize=(7, 9))
    for _, polys in report.design:
        for p in polys:
            ax.plot(p[:, 0], p[:, 1], color="0.6", lw=0.8, ls="--", zorder=1)
    # the top chunk of every column is drawn last: its colour is the column's worst layer
    worst: dict[tuple[str, float], float] = {}
    top: dict[tuple[str, float], tuple[int, object]] = {}
    for c in report.chunks:
        key = (c.unit, c.s0_m)
        worst[key] = max(worst.get(key, 0.0), c.max_dev_m)
        if key not in top or c.layer >= top[key][0]:
            top[key] = (c.layer, c.footprint)
    quads, vals = [], []
    for key, (_, fp) in top.items():
        for q in fp:  # type: ignore[attr-defined]
            quads.append(q)
            vals.append(worst[key] * 1e3)
    if quads:
        pc = PolyCollection(quads, array=vals, cmap="RdYlGn_r", edgecolors="k",
                            linewidths=0.2, zorder=2)
        pc.set_clim(0.0, max(5.0, max(vals)))
        ax.add_collection(pc)
        fig.colorbar(pc, ax=ax, label="lateral deviation from the design [mm]", shrink=0.7)
    for u in report.units:
        polys = dict(report.design)[u.unit]
        x, y = polys[0][len(polys[0]) // 2]
        ax.annotate(f"{u.unit}\n{u.max_dev_m * 1e3:.1f}", (x, y), fontsize=6, ha="center",
                    va="bottom", zorder=3)
    for j in report.joints:  # at the joint: a blue ring and the mean gap
        polys = dict(report.design)[j.unit_a]
        p = polys[-1][-1] if j.end_a == "end" else polys[0][0]
        ax.plot(p[0], p[1], "o", ms=9, mfc="none", mec="tab:blue", mew=1.5, zorder=4)
        ax.annotate(f"{j.gap_m * 1e3:+.1f}", (p[0], p[1]), xytext=(6, -10),
                    textcoords="offset points", fontsize=7, color="tab:blue", zorder=4)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    joints = ("blue ring: joint, its mean gap [mm] (+ open, - overlap)" if report.joints
              else "no joints between printed units")
    fig.suptitle(f"as built vs design{', ' + source if source else ''}\ncolour: worst layer's "
                 f"lateral deviation; labels: max per unit [mm]\ndashed: design, not printed; "
                 f"{joints}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
