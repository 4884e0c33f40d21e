"""Reflector map files (YAML): what ``twin map`` writes and the localizer reads.

Layout (every key required, unknown keys rejected)::

    gauge: [l1, l2]
    solver: {iterations: 5, rms_m: 0.0071, method: lm, loss: linear}
    reflectors:
      - id: l3
        diameter_m: 0.08
        initial: [6.2430, 1.1661]          # Eqs. 2-3 ("original" map)
        optimized: [6.2490, 1.1350]        # Eqs. 4-13
        cov: [[sxx, sxy], [sxy, syy]]      # m^2, zeros for the gauge
    measurements:
      - {a: l1, b: l3, distance_m: 6.3513, sigma_m: 0.01}   # optional: blunder: true

Optional keys (a map the robot refined online, ``DIR/map_final.yaml`` of ``--refine-map``;
files without them read as before): per reflector ``learned: true`` and ``first_seen: S12``
(a reflector the robot found and mapped itself: no survey distance; its ``initial`` is where it
was promoted), and at the top ``refined: {updates: N, cov_joint: [[...], ...]}``: the SLAM
back end's joint covariance of the map (2k x 2k, rows x0, y0, x1, ...; zeros for the gauge),
which the localizer then uses instead of re-deriving one from the survey.

Floats are written at full precision (``repr``) so the optimum can be re-derived from the
file's own measurements. Files are written atomically (temporary file + rename).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.landmarks import LandmarkMap
from twin.core.mapping import LOSSES, METHODS, MapResult, survey_joint_covariance
from twin.core.survey import Measurement, Survey
from twin.errors import InputError
from twin.tools.scanfile import file_mode
from twin.tools.validate import (
    MAX_COORD_M,
    MAX_REFLECTOR_M,
    Node,
    check_float,
    check_vec,
    dump_yaml,
    load_yaml,
)

FloatArray = NDArray[np.float64]
#: Largest survey distance sigma (m). Assumption: a tape measure is good to 0.01 m, a
#: distance known to worse than 1 m is not a survey.
MAX_SIGMA_M = 1.0


@dataclass(frozen=True)
class MapFile:
    """A map file's contents; array rows follow ``ids``."""

    ids: tuple[str, ...]
    diameter_m: FloatArray
    initial_xy_m: FloatArray
    optimized_xy_m: FloatArray
    cov_xy: FloatArray
    measurements: tuple[Measurement, ...]
    blunders: tuple[Measurement, ...]
    gauge: tuple[str, str]
    iterations: int
    rms_m: float
    method: str
    loss: str
    learned: dict[str, str] = field(default_factory=dict)  # learned id -> first_seen
    cov_joint: FloatArray | None = None  # a refined map's joint covariance (``refined:``)
    refine_updates: int = 0

    def survey(self, include_blunders: bool = False) -> Survey:
        """The survey the map was solved from (blunders left out unless asked for)."""
        ms = self.measurements + (self.blunders if include_blunders else ())
        keep = [i for i, n in enumerate(self.ids) if n not in self.learned]  # never surveyed
        return Survey.of_map([self.ids[i] for i in keep], ms, self.gauge,
                             self.optimized_xy_m[keep])


def _xy(v: FloatArray) -> list[float]:
    return [float(v[0]), float(v[1])]


def write_map(path: str | Path, result: MapResult | MapFile,
              diameter_m: float | Mapping[str, float]) -> None:
    """Write ``result`` to ``path`` atomically; ``diameter_m`` is D_r, one value or per id."""
    diam = {i: float(diameter_m if isinstance(diameter_m, (int, float)) else diameter_m[i])
            for i in result.ids}
    learned = result.learned if isinstance(result, MapFile) else {}
    bad = {(m.a, m.b) for m in result.blunders}
    doc: dict[str, Any] = {
        "gauge": list(result.gauge),
        "solver": {"iterations": int(result.iterations), "rms_m": float(result.rms_m),
                   "method": result.method, "loss": result.loss},
        "reflectors": [
            {"id": rid, "diameter_m": diam[rid], "initial": _xy(result.initial_xy_m[i]),
             "optimized": _xy(result.optimized_xy_m[i]),
             "cov": [_xy(result.cov_xy[i, 0]), _xy(result.cov_xy[i, 1])],
             **({"learned": True, "first_seen": learned[rid]} if rid in learned else {})}
            for i, rid in enumerate(result.ids)
        ],
        "measurements": [
            {"a": m.a, "b": m.b, "distance_m": float(m.distance_m), "sigma_m": float(m.sigma_m),
             **({"blunder": True} if (m.a, m.b) in bad else {})}
            for m in (*result.measurements, *(result.blunders if isinstance(result, MapFile)
                                              else ()))
        ],
    }
    if isinstance(result, MapFile) and result.cov_joint is not None:
        doc["refined"] = {"updates": int(result.refine_updates),
                          "cov_joint": [[float(v) for v in row] for row in result.cov_joint]}
    _write_text(Path(path), dump_yaml(doc, sort_keys=False, default_flow_style=None, width=100))


def refined_map_file(base: MapResult | MapFile, refined: LandmarkMap,
                     learned: Mapping[str, str], updates: int) -> MapFile:
    """The map file of a map the robot refined: ``base``'s survey and solver, ``refined``'s
    positions and covariances (its rows: ``base``'s, then the learned ones)."""
    if refined.cov_xy is None or refined.cov_joint is None:
        raise ValueError("a refined map carries its marginal and joint covariances")
    n = len(base.ids)
    if refined.ids[:n] != tuple(base.ids) or set(refined.ids[n:]) != set(learned):
        raise ValueError("the refined map's rows are the base map's, then the learned ones")
    initial = np.vstack([base.initial_xy_m, refined.xy_m[n:]])
    return MapFile(ids=refined.ids, diameter_m=refined.diameter_m.copy(),
                   initial_xy_m=initial, optimized_xy_m=refined.xy_m.copy(),
                   cov_xy=refined.cov_xy.copy(), measurements=tuple(base.measurements),
                   blunders=tuple(base.blunders), gauge=base.gauge,
                   iterations=base.iterations, rms_m=base.rms_m, method=base.method,
                   loss=base.loss, learned=dict(learned), cov_joint=refined.cov_joint.copy(),
                   refine_updates=updates)


def _write_text(p: Path, text: str) -> None:
    try:
        fd, tmp = tempfile.mkstemp(dir=p.parent if str(p.parent) else ".",
                                   prefix=f".{p.name}.", suffix=".tmp")
    except OSError as exc:
        raise InputError(str(p), "<file>", f"a writable path ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            os.fchmod(fh.fileno(), file_mode())  # mkstemp made it private (0600)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def load_map_file(path: str | Path) -> MapFile:
    """Read and validate a map file; any problem raises InputError(file, key, expected)."""
    src = str(path)
    root = Node(src, "", load_yaml(path),
                ("gauge", "solver", "reflectors", "measurements", "refined"))
    sn = root.child("solver", ("iterations", "rms_m", "method", "loss"))
    ids: list[str] = []
    rows: list[tuple[float, ...]] = []
    learned: dict[str, str] = {}
    for key, raw in root.items("reflectors"):
        n = Node(src, key, raw, ("id", "diameter_m", "initial", "optimized", "cov", "learned",
                                 "first_seen"))
        rid = n.ident("id")
        flag = n.raw("learned", False)
        if not isinstance(flag, bool):
            raise n.error("learned", f"true or false, got {flag!r}")
        if flag:
            learned[rid] = n.text("first_seen") if n.raw("first_seen", None) is not None else ""
        if rid in ids:
            raise n.error("id", f"a unique reflector id ({rid!r} repeats)")
        cov = n.raw("cov")
        if not isinstance(cov, list) or len(cov) != 2:
            raise n.error("cov", "a 2x2 list [[sxx, sxy], [sxy, syy]]")
        c = [check_vec(src, n.sub("cov") + f"[{r}]", cov[r], 2) for r in range(2)]
        sym = abs(c[0][1] - c[1][0]) <= 1e-9 * (abs(c[0][0]) + abs(c[1][1]) + 1e-300)
        if not sym or c[0][0] < 0 or c[1][1] < 0 or c[0][0] * c[1][1] - c[0][1] ** 2 < -1e-18:
            raise n.error("cov", "a symmetric positive semi-definite 2x2 covariance")
        ids.append(rid)
        rows.append((n.num("diameter_m", lo=0.0, lo_open=True, hi=MAX_REFLECTOR_M),
                     *n.vec("initial", 2),
                     *n.vec("optimized", 2), c[0][0], c[0][1], c[1][0], c[1][1]))
    if len(ids) < 3:
        raise root.error("reflectors", "at least 3 reflectors")
    known = set(ids)
    gauge = root.raw("gauge")
    if (not isinstance(gauge, list) or len(gauge) != 2 or gauge[0] == gauge[1]
            or any(not isinstance(g, str) or g not in known for g in gauge)):
        raise root.error("gauge", f"two distinct known reflector ids, got {gauge!r}")
    good: list[Measurement] = []
    blunders: list[Measurement] = []
    for key, raw in root.items("measurements"):
        n = Node(src, key, raw, ("a", "b", "distance_m", "sigma_m", "blunder"))
        a, b = n.text("a"), n.text("b")
        for end, k in ((a, "a"), (b, "b")):
            if end not in known:
                raise n.error(k, f"a known reflector id, got {end!r}")
        m = Measurement(a, b, check_float(src, n.sub("distance_m"), n.raw("distance_m"),
                                          lo=0.0, lo_open=True, abs_max=MAX_COORD_M),
                        n.num("sigma_m", lo=0.0, lo_open=True, hi=MAX_SIGMA_M))
        flag = n.raw("blunder", False)
        if not isinstance(flag, bool):
            raise n.error("blunder", f"true or false, got {flag!r}")
        (blunders if flag else good).append(m)
    arr = np.array(rows, dtype=float)
    _check_apart(root, ids, arr[:, 0], arr[:, 3:5], "optimized")
    _check_apart(root, ids, arr[:, 0], arr[:, 1:3], "initial")
    joint, updates = _refined(root, len(ids), arr[:, 5:9].reshape(-1, 2, 2))
    return MapFile(
        ids=tuple(ids), diameter_m=arr[:, 0], initial_xy_m=arr[:, 1:3],
        optimized_xy_m=arr[:, 3:5], cov_xy=arr[:, 5:9].reshape(-1, 2, 2),
        measurements=tuple(good), blunders=tuple(blunders), gauge=(gauge[0], gauge[1]),
        iterations=sn.integer("iterations", lo=0), rms_m=sn.num("rms_m", lo=0.0),
        method=sn.text("method", choices=METHODS), loss=sn.text("loss", choices=LOSSES),
        learned=learned, cov_joint=joint, refine_updates=updates,
    )


def _refined(root: Node, k: int, cov_xy: FloatArray) -> tuple[FloatArray | None, int]:
    """The optional ``refined:`` section: (joint covariance, updates), or (None, 0)."""
    if root.raw("refined", None) is None:
        return None, 0
    rn = root.child("refined", ("updates", "cov_joint"))
    raw = rn.raw("cov_joint")
    if not isinstance(raw, list) or len(raw) != 2 * k:
        raise rn.error("cov_joint", f"a {2 * k} x {2 * k} list of rows (2 per reflector)")
    joint = np.array([check_vec(root.source, rn.sub("cov_joint") + f"[{r}]", row, 2 * k)
                      for r, row in enumerate(raw)], dtype=float)
    blocks = np.stack([joint[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(k)])
    scale = float(np.max(np.abs(joint))) + 1e-300
    if (np.max(np.abs(joint - joint.T)) > 1e-9 * scale
            or float(np.linalg.eigvalsh(0.5 * (joint + joint.T)).min()) < -1e-9 * scale
            or np.max(np.abs(blocks - cov_xy)) > 1e-9 * scale):
        raise rn.error("cov_joint", "a symmetric positive semi-definite matrix whose 2x2 "
                       "diagonal blocks are the reflectors' cov")
    return joint, rn.integer("updates", lo=0)


def _check_apart(root: Node, ids: list[str], diameter_m: FloatArray, xy_m: FloatArray,
                 which: str) -> None:
    """Two reflectors closer than their radii sum are one reflector twice (the matcher would
    pair one detection with both)."""
    d = np.linalg.norm(xy_m[:, None, :] - xy_m[None, :, :], axis=2)
    limit = 0.5 * (diameter_m[:, None] + diameter_m[None, :])
    close = np.argwhere(np.triu(d < limit, k=1))
    if close.size:
        i, j = (int(v) for v in close[0])
        raise root.error(f"reflectors[{j}].{which}", f"a position apart from {ids[i]} "
                         f"({ids[i]} and {ids[j]} are {d[i, j]:.3f} m apart, less than their "
                         f"radii)")


def load_map(path: str | Path, source: str = "optimized") -> LandmarkMap:
    """The reflector map for the localizer: ``source`` "optimized" (with covariances) or
    "initial" (the paper's original map, no covariance). The optimized map's joint covariance
    (cross terms between reflectors) is re-derived from the file's measurements."""
    if source not in ("initial", "optimized"):
        raise InputError(str(path), "source", f"'initial' or 'optimized', got {source!r}")
    mf = load_map_file(path)
    if source == "initial":
        return LandmarkMap(ids=mf.ids, xy_m=mf.initial_xy_m.copy(), diameter_m=mf.diameter_m)
    # the cross terms between reflectors: a refined map's own, else from the file's survey
    joint = (mf.cov_joint.copy() if mf.cov_joint is not None
             else survey_joint_covariance(mf.survey(), mf.optimized_xy_m))
    return LandmarkMap(ids=mf.ids, xy_m=mf.optimized_xy_m.copy(), diameter_m=mf.diameter_m,
                       cov_xy=mf.cov_xy.copy(), cov_joint=joint)
