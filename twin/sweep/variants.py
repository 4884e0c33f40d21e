"""A parameter point of a sweep as a World, built through the world loader.

The base world's YAML document is copied, the point's values are written into it (reflector
list, diameters, heights, scanner noise, samples, rate, survey noise, wall height, station
order) and the result is read back with :func:`twin.world.load_world`, so every rule of the
loader (reflectors off the walls, not coincident, scanner sample-rate limit, walls above the
scan plane, ...) applies to every variant exactly as it does to a hand-written world.

One rule is added here because the loader has no reason to know it: a reflector must stand
clear of every station footprint (the robot would stand on it).
:func:`twin.world.layout_checks.footprint_conflict`
checks it with the loader's own footprint distance.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twin.tools.validate import dump_yaml
from twin.world import World, load_world
from twin.world.units import distance_to_footprint

#: A reflector of a layout: (id, x_m, y_m).
ReflectorXY = tuple[str, float, float]


def canonical_json(obj: Any) -> str:
    """Sorted, compact JSON: the text every hash of the sweep is taken over."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def digest(obj: Any, n_hex: int = 24) -> str:
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()[:n_hex]


def base_document(raw: Mapping[str, Any], world_path: Path) -> dict[str, Any]:
    """The base world's parsed YAML with the robot model made absolute (it is re-read from a
    temporary file elsewhere)."""
    doc = copy.deepcopy(dict(raw))
    robot = dict(doc.get("robot") or {})
    if isinstance(robot.get("model"), str):
        robot["model"] = str((world_path.parent / robot["model"]).resolve())
    doc["robot"] = robot
    return doc


def base_layout(world: World) -> list[ReflectorXY]:
    return [(r.id, float(r.xy[0]), float(r.xy[1])) for r in world.reflectors]


def gauge_for(ids: Sequence[str], base_gauge: tuple[str, str]) -> tuple[str, str]:
    """The base world's gauge when both reflectors remain, else the first two of the layout."""
    if base_gauge[0] in ids and base_gauge[1] in ids:
        return base_gauge
    return (ids[0], ids[1])


def world_document(base_doc: Mapping[str, Any], params: Mapping[str, Any]) -> dict[str, Any]:
    """The world YAML document of one parameter point (see :mod:`twin.sweep.params`)."""
    doc = copy.deepcopy(dict(base_doc))
    base_refl = {str(r.get("id")): r for r in doc.get("reflectors") or [] if isinstance(r, dict)}
    layout = params.get("layout")
    if layout is not None:
        refl = [(str(i), float(x), float(y)) for i, x, y in layout["reflectors"]]
        ids = [r[0] for r in refl]
        survey = dict(doc.get("survey") or {})
        g = tuple(survey.get("gauge") or ("l1", "l2"))
        gauge = gauge_for(ids, (str(g[0]), str(g[1])))
        xy = {i: (x, y) for i, x, y in refl}
        g1, g2 = np.array(xy[gauge[0]]), np.array(xy[gauge[1]])
        out = []
        for rid, x, y in refl:
            entry = dict(base_refl.get(rid, {}))
            entry.update({"id": rid, "xy": [x, y]})
            if rid in gauge:
                entry["side"] = "gauge"
            else:
                e, p = g2 - g1, np.array([x, y]) - g1
                entry["side"] = "left" if e[0] * p[1] - e[1] * p[0] >= 0.0 else "right"
            out.append(entry)
        doc["reflectors"] = out
        survey["gauge"] = list(gauge)
        if [r[0] for r in layout["reflectors"]] != list(base_refl) or any(
                list(base_refl[i].get("xy", [])) != [x, y] for i, x, y in refl):
            survey.pop("pairs", None)  # explicit pairs belong to the base layout
        doc["survey"] = survey
    for axis, section, key in (("reflector_diameter_m", "reflector_defaults", "diameter_m"),
                               ("reflector_height_m", "reflector_defaults", "height_m")):
        if axis in params:
            sec = dict(doc.get(section) or {})
            sec[key] = params[axis]
            doc[section] = sec
            doc["reflectors"] = [{k: v for k, v in r.items() if k != key}
                                 if isinstance(r, dict) else r for r in doc["reflectors"]]
    for axis, section, key in (("scanner_range_sigma_m", "scanner", "range_sigma_m"),
                               ("scanner_samples", "scanner", "samples"),
                               ("scanner_rate_hz", "scanner", "rate_hz"),
                               ("survey_sigma_m", "survey", "sigma_m"),
                               ("wall_height_m", "walls", "height_m")):
        if axis in params:
            sec = dict(doc.get(section) or {})
            sec[key] = params[axis]
            doc[section] = sec
    order = params.get("station_order")
    if order is not None:
        by_id = {str(s.get("id")): s for s in doc.get("stations") or [] if isinstance(s, dict)}
        doc["stations"] = [by_id[sid] for sid in order["order"]]
    return doc


def build_world(doc: Mapping[str, Any], source: str) -> World:
    """Read a world document through :func:`load_world` (temporary file), named ``source``.

    An :class:`~twin.errors.InputError` keeps the loader's key; its source is the temporary
    file, so callers that report to a user map it back (see :mod:`twin.sweep.spec`).
    """
    with tempfile.TemporaryDirectory(prefix="twin-sweep-") as tmp:
        path = Path(tmp) / "world.yaml"
        path.write_text(dump_yaml(dict(doc), sort_keys=False))
        world = load_world(path)
    return dataclasses.replace(world, source=source)


def placement_ok(world: World, xy: tuple[float, float], diameter_m: float,
                 margin_m: float = 0.02) -> bool:
    """Quick pre-filter for random placements: off every wall (with a margin) and clear of every
    station footprint. The loader (through :func:`build_world`) has the last word."""
    half_t = 0.5 * world.walls.thickness_m
    p = np.asarray(xy, dtype=float)
    for u in world.units:
        pts = u.geometry.points(0.05)
        if float(np.linalg.norm(pts - p, axis=1).min()) < half_t + 0.5 * diameter_m + margin_m:
            return False
    L, W = world.robot.footprint_m
    for s in world.stations:
        gap = float(distance_to_footprint(p[None], s.xy[0], s.xy[1], s.yaw_rad, L, W)[0])
        if gap - 0.5 * diameter_m < world.robot.clearance_m:
            return False
    return True


def random_layout(world: World, count: int, regions: Sequence[tuple[tuple[float, float],
                                                                    tuple[float, float]]],
                  min_spacing_m: float, seed: int, diameter_m: float, prefix: str = "r",
                  max_tries: int = 20000) -> list[ReflectorXY] | None:
    """``count`` reflectors uniform in the union of ``regions`` (area-weighted), at least
    ``min_spacing_m`` apart, off the walls and the station footprints; None if impossible."""
    rng = np.random.default_rng(seed)
    areas = np.array([max((b[0] - a[0]) * (b[1] - a[1]), 0.0) for a, b in regions])
    if areas.sum() <= 0.0:
        return None
    probs = areas / areas.sum()
    placed: list[tuple[float, float]] = []
    tries = 0
    while len(placed) < count:
        tries += 1
        if tries > max_tries:
            return None
        k = int(rng.choice(len(regions), p=probs))
        (x0, y0), (x1, y1) = regions[k]
        x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        if any(math.dist((x, y), q) < min_spacing_m for q in placed):
            continue
        if not placement_ok(world, (x, y), diameter_m):
            continue
        placed.append((round(x, 4), round(y, 4)))
    return [(f"{prefix}{i + 1}", x, y) for i, (x, y) in enumerate(placed)]
