"""The layouts and station orders of a sweep spec (``params.layouts``, ``params.station_order``;
the format: :mod:`twin.sweep.spec`): each layout resolved to its final reflector list with
the spec key each reflector came from, for error messages."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from twin.errors import InputError
from twin.sweep import variants
from twin.sweep.variants import ReflectorXY
from twin.tools.validate import Node, check_vec
from twin.world import World

LAYOUT_KEYS = ("name", "reflectors", "random", "add", "remove", "inject_failure")


@dataclass(frozen=True)
class Layout:
    """A resolved reflector layout: the final list, and where each reflector came from."""

    name: str
    reflectors: tuple[ReflectorXY, ...]
    origins: tuple[str, ...]  # spec key of each reflector (for error messages)
    key: str  # spec key of the layout, e.g. "params.layouts[2]"
    inject_failure: bool = False

    def canonical(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name,
                               "reflectors": [[i, x, y] for i, x, y in self.reflectors]}
        if self.inject_failure:
            out["inject_failure"] = True
        return out


def as_list(node: Node, key: str) -> list[tuple[str, Any]]:
    v = node.raw(key, None)
    if v is None:
        return []
    if not isinstance(v, list):
        return [(node.sub(key), v)]
    if not v:
        raise node.error(key, "at least one value")
    return node.items(key)


def _reflector_list(node: Node, key: str) -> tuple[list[ReflectorXY], list[str]]:
    out: list[ReflectorXY] = []
    keys: list[str] = []
    for k, raw in node.items(key):
        n = Node(node.source, k, raw, ("id", "xy"))
        x, y = n.vec("xy", 2)
        out.append((n.text("id"), x, y))
        keys.append(k)
    return out, keys


def parse_layouts(pn: Node, base: World, diameter_m: float) -> list[Layout]:
    raw = pn.raw("layouts", None)
    if raw is None:
        return [Layout("base", tuple(variants.base_layout(base)),
                       tuple(f"base_world (reflector {r.id})" for r in base.reflectors),
                       "params.layouts")]
    out: list[Layout] = []
    for key, item in as_list(pn, "layouts"):
        n = Node(pn.source, key, item, LAYOUT_KEYS)
        name = n.text("name")
        if any(lay.name == name for lay in out):
            raise n.error("name", f"a unique layout name ({name!r} is used twice)")
        if n.has("reflectors") and n.has("random"):
            raise n.error("random", "either reflectors or random, not both")
        if n.has("reflectors"):
            refl, origins = _reflector_list(n, "reflectors")
        elif n.has("random"):
            refl, origins = _random(n, base, diameter_m)
        else:
            refl = variants.base_layout(base)
            origins = [f"base_world (reflector {r.id})" for r in base.reflectors]
        for k, rid in n.items("remove", []):
            ids = [r[0] for r in refl]
            if not isinstance(rid, str) or rid not in ids:
                raise InputError(n.source, k, f"the id of a reflector of this layout "
                                 f"({', '.join(ids)}), got {rid!r}")
            j = ids.index(rid)
            del refl[j], origins[j]
        added, add_keys = _reflector_list(n, "add") if n.has("add") else ([], [])
        for (rid, x, y), k in zip(added, add_keys, strict=True):
            if rid in [r[0] for r in refl]:
                raise InputError(n.source, f"{k}.id", f"a new reflector id ({rid!r} exists)")
            refl.append((rid, x, y))
            origins.append(k)
        out.append(Layout(name, tuple(refl), tuple(origins), key,
                          n.boolean("inject_failure", False)))
    return out


def _random(n: Node, base: World, diameter_m: float) -> tuple[list[ReflectorXY], list[str]]:
    rn = n.child("random", ("count", "regions", "min_spacing_m", "seed", "prefix"))
    count = rn.integer("count", lo=3, hi=500)
    regions = []
    for k, raw in rn.items("regions"):
        reg = Node(n.source, k, raw, ("min", "max"))
        lo = check_vec(n.source, f"{k}.min", reg.raw("min"), 2)
        hi = check_vec(n.source, f"{k}.max", reg.raw("max"), 2)
        if not (hi[0] > lo[0] and hi[1] > lo[1]):
            raise InputError(n.source, f"{k}.max", "a corner above and right of min")
        regions.append(((lo[0], lo[1]), (hi[0], hi[1])))
    if not regions:
        raise rn.error("regions", "at least one region")
    spacing = rn.num("min_spacing_m", 0.5, lo=0.0)
    prefix = rn.text("prefix", "r")
    got = variants.random_layout(base, count, regions, spacing, rn.integer("seed", lo=0),
                                 diameter_m, prefix)
    if got is None:
        raise rn.error("count", f"a count that fits: cannot place {count} reflectors "
                       f"{spacing:g} m apart off the walls and station footprints in the regions")
    return list(got), [f"{rn.key} (reflector {r[0]})" for r in got]


def station_orders(pn: Node, base: World) -> list[dict[str, Any]]:
    ids = [s.id for s in base.stations]
    raw = pn.raw("station_order", None)
    if raw is None:
        return [{"name": "world", "order": ids}]
    out: list[dict[str, Any]] = []
    for key, item in as_list(pn, "station_order"):
        if item == "world":
            entry = {"name": "world", "order": ids}
        elif item == "reversed":
            entry = {"name": "reversed", "order": ids[::-1]}
        else:
            if not isinstance(item, dict):
                raise InputError(pn.source, key, "world, reversed or {name, order: [station ids]}")
            n = Node(pn.source, key, item, ("name", "order"))
            order = [v for _, v in n.items("order")]
            if sorted(map(str, order)) != sorted(ids) or len(order) != len(ids):
                raise n.error("order", f"a permutation of the stations {', '.join(ids)}")
            entry = {"name": n.text("name"), "order": [str(v) for v in order]}
        if any(e["name"] == entry["name"] for e in out):
            raise InputError(pn.source, key, f"a unique order name ({entry['name']!r} twice)")
        out.append(entry)
    return out
