"""What a run with online map refinement (``--refine-map``) leaves behind (issue 28).

- ``DIR/map_final.yaml``: the map the robot ended with, in the map file format (every command
  loads it): refined positions, the learned reflectors marked ``learned: true`` with the
  station where they were first seen, the joint covariance (``refined:``); the survey of the
  map it started from.
- ``DIR/map_history.csv``: the map at each adoption (``t_s, station, id, x_m, y_m``), the
  input map first (``start``) and the final one last (``end``).
- ``DIR/renders/map_refinement.png``: each reflector's error over the run when the truth is
  known (a simulated world), else its displacement from the input map (a real robot's bag).
- the summary keys (:func:`refinement_summary`): ``learned_reflectors``, ``map_updates`` and,
  with the truth, ``map_error_before_m`` / ``map_error_after_m`` (the surveyed reflectors less
  the gauge, as ``twin map`` prints it) and each learned reflector's distance from the
  nearest true one.

``truth``: reflector id -> true centre (``{r.id: r.xy for r in world.reflectors}``), or None.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.landmarks import LandmarkMap
from twin.core.mapping import MapResult
from twin.core.slam.refiner import Refinement
from twin.tools.mapfile import MapFile, refined_map_file, write_map

FloatArray = NDArray[np.float64]
Truth = Mapping[str, Sequence[float]]


def _nearest(truth: Truth, xy: FloatArray) -> tuple[str, float]:
    return min(((rid, float(np.hypot(*(np.asarray(p, float) - xy)))) for rid, p in truth.items()),
               key=lambda t: t[1])


def map_error_m(lm: LandmarkMap, truth: Truth, skip: set[str]) -> float:
    """Mean error of the map's reflectors the truth knows, ``skip`` (gauge, learned) apart."""
    err = [float(np.hypot(*(lm.xy_m[i] - np.asarray(truth[n], float))))
           for i, n in enumerate(lm.ids) if n not in skip and n in truth]
    return float(np.mean(err)) if err else float("nan")


def refinement_summary(ref: Refinement, start: LandmarkMap, gauge: Sequence[str],
                       truth: Truth | None) -> dict[str, Any]:
    """The summary keys of a refining run."""
    pos = {n: ref.landmarks.xy_m[i] for i, n in enumerate(ref.landmarks.ids)}
    learned = []
    for lr in ref.learned:
        row: dict[str, Any] = {"id": lr.id, "first_seen": lr.first_seen, "views": lr.views,
                               "xy_m": [float(v) for v in pos[lr.id]]}
        if truth:
            near, d = _nearest(truth, pos[lr.id])
            row |= {"nearest_true": near, "error_m": d}
        learned.append(row)
    out: dict[str, Any] = {"learned_reflectors": learned, "map_updates": len(ref.history),
                           "slam_updates": ref.n_updates}
    if truth:
        skip = {*gauge, *(lr.id for lr in ref.learned)}
        out["map_error_before_m"] = map_error_m(start, truth, skip)
        out["map_error_after_m"] = map_error_m(ref.landmarks, truth, skip)
    return out


def write_refinement(out: Path, ref: Refinement, base: MapResult | MapFile,
                     start: LandmarkMap, truth: Truth | None) -> dict[str, Any]:
    """``map_final.yaml``, ``map_history.csv`` and the plot under ``out``; the summary keys."""
    final = ref.landmarks
    learned = {lr.id: lr.first_seen for lr in ref.learned}
    write_map(out / "map_final.yaml", refined_map_file(base, final, learned, ref.n_updates),
              {n: float(final.diameter_m[i]) for i, n in enumerate(final.ids)})
    rows = [(0.0, "start", start.ids, start.xy_m), *ref.history,
            (ref.t_end_s, "end", final.ids, final.xy_m)]
    with (out / "map_history.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "station", "id", "x_m", "y_m"])
        for t, st, ids, xy in rows:
            for n, p in zip(ids, xy, strict=True):
                w.writerow([f"{t:.3f}", st, n, repr(float(p[0])), repr(float(p[1]))])
    from twin.tools.refinement_plot import plot_map_refinement

    (out / "renders").mkdir(exist_ok=True)
    plot_map_refinement(out / "map_history.csv", out / "renders" / "map_refinement.png",
                        truth, tuple(base.gauge), set(learned))
    return refinement_summary(ref, start, base.gauge, truth)
