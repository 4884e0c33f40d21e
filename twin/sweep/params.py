"""Expand a sweep spec into runs (one parameter point x one seed), each with a stable hash.

A point's canonical parameters are a JSON-able dict: the base world's digest, the mode, the map
source, the phases and one value per axis (a layout as its full reflector list, a station order
as its full id list). ``point_key`` hashes them; ``run_key`` hashes them with the seed. Hashes
are SHA-256 of sorted compact JSON, so they do not depend on dict order, on the Python process
or on the spec's file name, and they change whenever anything that decides a result changes.

Grid sampling is the cartesian product of the axes (canonical axis order, values in spec order);
random sampling draws ``n`` distinct grid points with ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.sweep.spec import FORMAT, SweepSpec
from twin.sweep.variants import digest

_AXIS_PARAM = {"layouts": "layout"}  # axis name -> parameter name (others are the same)


@dataclass(frozen=True)
class Run:
    index: int  # position in the sweep (point-major, then seed)
    point_index: int
    point_key: str
    run_key: str
    seed: int
    params: dict[str, Any]


def point_params(spec: SweepSpec, values: dict[str, Any]) -> dict[str, Any]:
    p: dict[str, Any] = {"format": FORMAT, "base_world_sha256": spec.base_sha256,
                         "mode": spec.mode, "map_source": spec.map_source, "phases": spec.phases}
    if spec.mode == "mission":
        p["mission"] = dict(spec.mission)
    for axis, v in values.items():
        p[_AXIS_PARAM.get(axis, axis)] = v
    return p


def run_key(params: dict[str, Any], seed: int) -> str:
    return digest({"params": params, "seed": int(seed)})


def grid_size(spec: SweepSpec) -> int:
    return math.prod(len(v) for _, v in spec.axes)


def point_indices(spec: SweepSpec) -> list[tuple[int, ...]]:
    """Per point, the index of its value on every axis."""
    sizes = [len(v) for _, v in spec.axes]
    if spec.sampling.kind == "grid":
        return list(itertools.product(*(range(s) for s in sizes)))
    total = math.prod(sizes)
    rng = np.random.default_rng(spec.sampling.seed)
    flat = sorted(int(i) for i in rng.choice(total, size=spec.sampling.n, replace=False))
    out = []
    for f in flat:
        idx = []
        for s in reversed(sizes):
            idx.append(f % s)
            f //= s
        out.append(tuple(reversed(idx)))
    return out


def expand(spec: SweepSpec) -> list[Run]:
    runs: list[Run] = []
    for pi, idx in enumerate(point_indices(spec)):
        values = {axis: vals[i] for (axis, vals), i in zip(spec.axes, idx, strict=True)}
        params = point_params(spec, values)
        pk = digest(params)
        for seed in spec.seeds:
            runs.append(Run(len(runs), pi, pk, run_key(params, seed), seed, params))
    return runs
