"""Sweep spec: the one place a sweep YAML file is read and validated.

Format (every key but ``base_world`` optional; unknown keys are errors)::

    name: paper_layouts
    description: free text
    base_world: ../worlds/paper_workshop.yaml   # relative to this file
    mode: static                 # static | mission
    map_source: truth            # truth | initial | optimized (map from a simulated survey)
    phases: arrival              # arrival: station k+1 with the units of stations 1..k printed
                                 # all: every station at every phase k = 0..n-1
    seeds: [0, 1]
    sampling: {kind: grid}       # or {kind: random, n: 20, seed: 7} (N distinct grid points)
    mission: {}                  # MissionConfig overrides (mode: mission only); nested
                                 # configs by dotted keys: controller.max_speed_m_s
    params:                      # each axis: one value or a list of values
      layouts:
        - {name: paper}                                    # the base world's reflectors
        - {name: plus2, add: [{id: a1, xy: [1.0, 6.3]}], remove: [l5]}
        - {name: mine, reflectors: [{id: l1, xy: [0, 0]}, ...]}
        - {name: ring, random: {count: 10, regions: [{min: [-2, -1], max: [8, 0]}],
                                min_spacing_m: 1.5, seed: 3}}
      reflector_diameter_m: [0.08, 0.1]
      reflector_height_m: 1.2
      scanner_range_sigma_m: [0.005, 0.01]
      scanner_samples: [720, 3600]
      scanner_rate_hz: 50
      survey_sigma_m: 0.01
      wall_height_m: [1.0, 2.0]
      station_order: [world, reversed, {name: odd_first, order: [S1, S3, ...]}]

A layout is one source of reflectors (the base world's, an explicit ``reflectors`` list or a
``random`` placement), then ``remove`` (ids), then ``add``. Every variant is built into a World
through the world loader (:mod:`twin.sweep.variants`), so its rules (off the walls, not
coincident, at least three, scanner limits, ...) apply; in addition no reflector may stand in a
station footprint. ``inject_failure: true`` on a layout is a test hook: its runs raise in the
worker (to check that a failed run is recorded and the sweep goes on).

Errors are :class:`~twin.errors.InputError` naming the spec file and the dotted key.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twin.errors import InputError
from twin.sweep import variants
from twin.sweep.spec_layouts import Layout as Layout  # its home before the split
from twin.sweep.spec_layouts import as_list, parse_layouts, station_orders
from twin.tools.validate import Node, check_float, load_yaml, spec_header
from twin.world import World, load_world
from twin.world.layout_checks import footprint_conflict

TOP_KEYS = ("name", "description", "base_world", "mode", "map_source", "phases", "seeds",
            "sampling", "params", "mission")
MODES = ("static", "mission")
MAP_SOURCES = ("truth", "initial", "optimized")
PHASES = ("arrival", "all")
#: Parameter axes in their canonical order (the order of the grid's cartesian product).
AXES = ("layouts", "reflector_diameter_m", "reflector_height_m", "scanner_range_sigma_m",
        "scanner_samples", "scanner_rate_hz", "survey_sigma_m", "wall_height_m",
        "station_order")
FORMAT = 1


@dataclass(frozen=True)
class Sampling:
    kind: str  # "grid" | "random"
    n: int = 0
    seed: int = 0


@dataclass(frozen=True)
class SweepSpec:
    source: str
    name: str
    base_world: str  # absolute path of the base world file
    base_doc: dict[str, Any]  # its YAML document (robot model made absolute)
    base_sha256: str  # digest of that document (part of every run's hash)
    mode: str
    map_source: str
    phases: str
    seeds: tuple[int, ...]
    sampling: Sampling
    axes: tuple[tuple[str, tuple[Any, ...]], ...]  # canonical (JSON-able) values per axis
    mission: dict[str, Any]
    layouts: tuple[Layout, ...]

    def canonical(self) -> dict[str, Any]:
        """Everything that decides the results (not the file name, not the description)."""
        return {"format": FORMAT, "name": self.name, "base_world_sha256": self.base_sha256,
                "mode": self.mode, "map_source": self.map_source, "phases": self.phases,
                "seeds": list(self.seeds),
                "sampling": {"kind": self.sampling.kind, "n": self.sampling.n,
                             "seed": self.sampling.seed},
                "axes": [[k, list(v)] for k, v in self.axes], "mission": self.mission}

    @property
    def digest(self) -> str:
        return variants.digest(self.canonical())


def load_spec(path: str | Path) -> SweepSpec:
    """Read, validate and resolve a sweep spec (random layouts drawn, variants checked)."""
    p = Path(path)
    src = str(p)
    root = Node(src, "", load_yaml(p), TOP_KEYS)
    name, world_path = spec_header(root, p)
    base = load_world(world_path)  # errors name the world file
    base_doc = variants.base_document(load_yaml(world_path), world_path)
    mode = root.text("mode", "static", choices=MODES)
    map_source = root.text("map_source", "truth", choices=MAP_SOURCES)
    phases = root.text("phases", "arrival", choices=PHASES)
    seeds = _seeds(root)
    sampling = _sampling(root)
    mission = _mission(root, mode)
    pn = root.child("params", AXES, {})
    axes: list[tuple[str, tuple[Any, ...]]] = []
    diameters = _numbers(pn, "reflector_diameter_m", lo=0.01, hi=1.0)
    d_max = max(diameters) if diameters else max(r.diameter_m for r in base.reflectors)
    layouts = parse_layouts(pn, base, d_max)
    axes.append(("layouts", tuple(lay.canonical() for lay in layouts)))
    if diameters:
        axes.append(("reflector_diameter_m", tuple(diameters)))
    for key, lo, hi in (("reflector_height_m", 0.01, 10.0),
                        ("scanner_range_sigma_m", 0.0, 1.0)):
        vals = _numbers(pn, key, lo=lo, hi=hi)
        if vals:
            axes.append((key, tuple(vals)))
    samples = _integers(pn, "scanner_samples", lo=72, hi=25200)
    if samples:
        axes.append(("scanner_samples", tuple(samples)))
    for key, lo, hi in (("scanner_rate_hz", 10.0, 50.0), ("survey_sigma_m", 1e-6, 1.0),
                        ("wall_height_m", 0.01, 5.0)):
        vals = _numbers(pn, key, lo=lo, hi=hi)
        if vals:
            axes.append((key, tuple(vals)))
    orders = station_orders(pn, base)
    axes.append(("station_order", tuple(orders)))
    spec = SweepSpec(source=src, name=name, base_world=str(world_path), base_doc=base_doc,
                     base_sha256=variants.digest(base_doc), mode=mode, map_source=map_source,
                     phases=phases, seeds=seeds, sampling=sampling, axes=tuple(axes),
                     mission=mission, layouts=tuple(layouts))
    n_points = math.prod(len(v) for _, v in spec.axes)
    if sampling.kind == "random" and sampling.n > n_points:
        raise InputError(src, "sampling.n", f"at most the {n_points} distinct points of the grid "
                         f"(the axes' values), got {sampling.n}")
    _check_variants(spec, base)
    return spec


# -- readers ------------------------------------------------------------------------------
def _seeds(root: Node) -> tuple[int, ...]:
    out: list[int] = []
    for key, v in root.items("seeds", [0]):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise InputError(root.source, key, f"a non-negative integer seed, got {v!r}")
        if v in out:
            raise InputError(root.source, key, f"a seed not already listed ({v} is twice)")
        out.append(v)
    if not out:
        raise root.error("seeds", "at least one seed")
    return tuple(out)


def _sampling(root: Node) -> Sampling:
    n = root.child("sampling", ("kind", "n", "seed"), {"kind": "grid"})
    kind = n.text("kind", "grid", choices=("grid", "random"))
    if kind == "grid":
        for k in ("n", "seed"):
            if n.has(k):
                raise n.error(k, "no value with kind grid (grid runs every point)")
        return Sampling("grid")
    return Sampling("random", n.integer("n", lo=1), n.integer("seed", lo=0))


def _mission(root: Node, mode: str) -> dict[str, Any]:
    """MissionConfig overrides: its field names, dotted for nested configs
    (``controller.max_speed_m_s``, ``arrival.max_reapproaches``)."""
    from twin.mission.config import MissionConfig, override_keys, with_overrides

    raw = root.raw("mission", None)
    if raw is None:
        return {}
    if mode != "mission":
        raise root.error("mission", "no mission overrides unless mode is mission")
    node = Node(root.source, "mission", raw, override_keys())
    for k, v in node.value.items():
        if isinstance(v, dict):
            raise node.error(str(k), "a number, string, boolean or list (nested configs by "
                             "dotted keys, e.g. controller.max_speed_m_s)")
    try:
        with_overrides(MissionConfig(), node.value)
    except (TypeError, ValueError) as exc:
        raise root.error("mission", f"valid MissionConfig values ({exc})") from None
    return dict(node.value)


def _numbers(node: Node, key: str, *, lo: float, hi: float) -> list[float]:
    out: list[float] = []
    for k, v in as_list(node, key):
        f = check_float(node.source, k, v, lo=lo, hi=hi)
        if f in out:
            raise InputError(node.source, k, f"a value not already listed ({f:g} is twice)")
        out.append(f)
    return out


def _integers(node: Node, key: str, *, lo: int, hi: int) -> list[int]:
    out: list[int] = []
    for k, v in as_list(node, key):
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise InputError(node.source, k, f"an integer in [{lo}, {hi}], got {v!r}")
        if v in out:
            raise InputError(node.source, k, f"a value not already listed ({v} is twice)")
        out.append(v)
    return out


# -- every variant through the world loader ---------------------------------------------------
def _check_variants(spec: SweepSpec, base: World) -> None:
    """Build the variants the loader's rules can tell apart: every layout with every reflector
    diameter, every samples x rate pair, every other axis value on its own."""
    ax = dict(spec.axes)
    layouts = {lay.name: lay for lay in spec.layouts}
    for lay_c in ax["layouts"]:
        lay = layouts[lay_c["name"]]
        for d in ax.get("reflector_diameter_m", (None,)):
            params: dict[str, Any] = {"layout": lay_c}
            if d is not None:
                params["reflector_diameter_m"] = d
            world = _build(spec, params, lay, "params.reflector_diameter_m")
            hit = footprint_conflict(world)
            if hit is not None:
                i, sid, gap = hit
                raise InputError(spec.source, f"{lay.origins[i]}",
                                 f"a place clear of the station footprints (reflector "
                                 f"{lay.reflectors[i][0]} is {gap:.2f} m from station {sid}'s "
                                 f"footprint; clearance {world.robot.clearance_m} m)")
    for s, r in itertools.product(ax.get("scanner_samples", (None,)),
                                  ax.get("scanner_rate_hz", (None,))):
        params = {}
        if s is not None:
            params["scanner_samples"] = s
        if r is not None:
            params["scanner_rate_hz"] = r
        if params:
            _build(spec, params, None, "params.scanner_samples")
    for key in ("reflector_height_m", "scanner_range_sigma_m", "survey_sigma_m", "wall_height_m"):
        for j, v in enumerate(ax.get(key, ())):
            _build(spec, {key: v}, None, f"params.{key}[{j}]")
    del base


def _build(spec: SweepSpec, params: dict[str, Any], layout: Layout | None,
           fallback_key: str) -> World:
    doc = variants.world_document(spec.base_doc, params)
    try:
        return variants.build_world(doc, spec.base_world)
    except InputError as err:
        key, expected = err.key, err.expected
        if layout is not None and key.startswith("reflectors["):
            idx = int(key[len("reflectors["):key.index("]")])
            rest = key[key.index("]") + 1:]
            raise InputError(spec.source, layout.origins[idx] + rest,
                             f"{expected} (world rule)") from None
        if layout is not None and key == "reflectors":
            raise InputError(spec.source, layout.key, f"{expected} (world rule)") from None
        if key.startswith("scanner.rate_hz"):
            fallback_key = "params.scanner_rate_hz"
        raise InputError(spec.source, fallback_key, f"{expected} (world rule, {key})") from None
