"""The ``faults:`` schedule of a world file: what goes wrong on site, and when.

Each entry has a ``kind``, a trigger ``at`` and, for faults that last, an optional ``until``.
A trigger is ``{time_s: T}`` (simulated seconds since the mission start) or ``{station: S}``
(the first moment the mission serves station S: driving to it or printing there)::

    faults:
      - {kind: reflector_moved, reflector: l4, xy: [6.9, 8.2], at: {station: S5}}
      - {kind: reflector_removed, reflector: l6, at: {time_s: 120}}
      - {kind: reflector_added, id: n1, xy: [-1.0, 9.0], at: {station: S3}}   # + diameter_m,
                                                       # height_m, reflectivity (defaults)
      - {kind: scanner_dead, scanner: scanner_rear_right, at: {time_s: 60},
         until: {time_s: 300}}
      - {kind: scanner_degraded, scanner: scanner_front_left, range_sigma_m: 0.02,
         dropout: 0.3, at: {station: S2}, until: {station: S4}}
      - {kind: spurious_targets, xy: [[2.0, 0.8], [5.5, 12.0]], at: {time_s: 30},
         until: {time_s: 90}}                         # + diameter_m, reflectivity
      - {kind: kidnap, dxy_m: [0.5, -0.2], dyaw_deg: 8, at: {station: S7}}   # base frame
      - {kind: arm_slowed, speed_scale: 0.02, at: {station: S3}}   # drives at 2 % of rated
      - {kind: joint_limit, joint: a1, range_deg: [-20, 20], at: {station: S4},
         until: {station: S5}}                        # A1's limits shrunk (controller and stop)

A reflector of the world with ``installed_at: S`` (issue 28) becomes one more entry of the
schedule, kind ``reflector_installed`` at ``{station: S}`` (:func:`installations`, not written
in ``faults:``): the builder compiles it hidden, like an added reflector, and the schedule shows
it when the mission first serves S.

Validated like the rest of the world (unknown keys, unknown ids, bad magnitudes are one
:class:`~twin.errors.InputError`); applied in the simulation by :mod:`twin.sim.faults`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from twin.errors import InputError
from twin.tools.validate import Node, check_vec

KINDS: dict[str, tuple[str, ...]] = {
    "reflector_moved": ("reflector", "xy"),
    "reflector_removed": ("reflector",),
    "reflector_added": ("id", "xy", "diameter_m", "height_m", "reflectivity"),
    "scanner_dead": ("scanner",),
    "scanner_degraded": ("scanner", "range_sigma_m", "dropout"),
    "spurious_targets": ("xy", "diameter_m", "reflectivity"),
    "kidnap": ("dxy_m", "dyaw_deg"),
    "arm_slowed": ("speed_scale",),
    "joint_limit": ("joint", "range_deg"),
}
LASTING = ("scanner_dead", "scanner_degraded", "spurious_targets", "arm_slowed", "joint_limit")
ARM_AXES = tuple(f"a{i}" for i in range(1, 7))  # KUKA A1..A6: joints a1_joint..a6_joint
#: Assumption: the largest push a kidnap test needs (a forklift shoving the robot).
MAX_KIDNAP_M = 5.0


@dataclass(frozen=True)
class Trigger:
    time_s: float | None = None
    station: str | None = None

    def due(self, t_s: float, station: str | None, seen: Iterable[str]) -> bool:
        """Has this trigger fired by time ``t_s`` with the mission at ``station`` (``seen``:
        the stations served so far)?"""
        if self.time_s is not None:
            return t_s >= self.time_s
        return self.station == station or self.station in set(seen)

    def describe(self) -> str:
        return f"t={self.time_s:g} s" if self.time_s is not None else f"station {self.station}"


@dataclass(frozen=True)
class Fault:
    """One scheduled fault; fields unused by its kind keep their defaults."""

    index: int  # position in the world's faults list (names its geoms, keys its events)
    kind: str
    at: Trigger
    until: Trigger | None = None
    reflector: str | None = None  # moved / removed: the mapped reflector; added: its new id
    xy: tuple[tuple[float, float], ...] = ()  # moved / added: one point; spurious: each target
    diameter_m: float = 0.08
    height_m: float = 1.2
    reflectivity: float = 1.0
    scanner: str | None = None
    range_sigma_m: float = 0.0  # degraded: added range noise (1 sigma)
    dropout: float = 0.0  # degraded: fraction of beams without return
    delta_base: tuple[float, float, float] = (0.0, 0.0, 0.0)  # kidnap: (dx, dy, dyaw_rad)
    speed_scale: float = 1.0  # arm_slowed: fraction of the datasheet joint speeds the drives reach
    joint: str | None = None  # joint_limit: the axis (a1..a6)
    range_rad: tuple[float, float] = (0.0, 0.0)  # joint_limit: its new [lower, upper]

    @property
    def key(self) -> str:
        return f"faults[{self.index}]"

    def describe(self) -> str:
        what = {"reflector_moved": f"reflector {self.reflector} moved to {self._xy()}",
                "reflector_removed": f"reflector {self.reflector} removed",
                "reflector_added": f"reflector {self.reflector} added at {self._xy()}",
                "reflector_installed": f"reflector {self.reflector} installed",
                "scanner_dead": f"scanner {self.scanner} dead",
                "scanner_degraded": f"scanner {self.scanner} degraded (+{self.range_sigma_m:g} m "
                                    f"range noise, {self.dropout:.0%} dropout)",
                "spurious_targets": f"{len(self.xy)} spurious reflective target(s)",
                "kidnap": f"robot pushed by ({self.delta_base[0]:g}, {self.delta_base[1]:g}) m, "
                          f"{math.degrees(self.delta_base[2]):g} deg",
                "arm_slowed": f"arm slowed to {self.speed_scale:.0%} of its joint speeds",
                "joint_limit": f"joint {self.joint} limited to [{math.degrees(self.range_rad[0]):g}"
                               f", {math.degrees(self.range_rad[1]):g}] deg"}[self.kind]
        span = f" until {self.until.describe()}" if self.until is not None else ""
        return f"{what} at {self.at.describe()}{span}"

    def _xy(self) -> str:
        return ", ".join(f"({x:.2f}, {y:.2f})" for x, y in self.xy)


def parse_faults(root: Node, reflectors: dict[str, tuple[float, float, float]],
                 stations: Iterable[str], scanners: Iterable[str]) -> tuple[Fault, ...]:
    """The world's ``faults:`` list. ``reflectors``: id -> (diameter, height, reflectivity)
    defaults of the world; ``stations`` and ``scanners``: the valid ids."""
    station_ids, scanner_ids = tuple(stations), tuple(scanners)
    out: list[Fault] = []
    added: set[str] = set()
    for i, (key, raw) in enumerate(root.items("faults", None)):
        kind = raw.get("kind") if isinstance(raw, dict) else None
        if not isinstance(kind, str) or kind not in KINDS:
            raise InputError(root.source, f"{key}.kind", f"one of {', '.join(KINDS)}, got "
                             f"{kind!r}")
        n = Node(root.source, key, raw, ("kind", "at", "until", *KINDS[kind]))
        at = _trigger(n, "at", station_ids)
        until = _trigger(n, "until", station_ids) if n.has("until") else None
        if until is not None and kind not in LASTING:
            raise n.error("until", f"no end for a {kind} (only {', '.join(LASTING)} last)")
        if (until is not None and at.time_s is not None and until.time_s is not None
                and until.time_s <= at.time_s):
            raise n.error("until.time_s", f"a time after at.time_s ({at.time_s:g} s)")
        f = Fault(i, kind, at, until)
        d = reflectors[next(iter(reflectors))] if reflectors else (0.08, 1.2, 1.0)
        if kind in ("reflector_moved", "reflector_removed"):
            rid = n.text("reflector")
            if rid not in reflectors:
                raise n.error("reflector", f"a reflector id of the world, got {rid!r}")
            f = _with(f, reflector=rid, diameter_m=reflectors[rid][0])
            if kind == "reflector_moved":
                f = _with(f, xy=(_xy(n.vec("xy", 2)),))
        elif kind == "reflector_added":
            rid = n.ident("id")
            if rid in reflectors or rid in added:
                raise n.error("id", f"a new reflector id ({rid!r} exists)")
            added.add(rid)
            f = _with(f, reflector=rid, xy=(_xy(n.vec("xy", 2)),),
                      diameter_m=n.num("diameter_m", d[0], lo=0.0, lo_open=True, hi=1.0),
                      height_m=n.num("height_m", d[1], lo=0.0, lo_open=True, hi=10.0),
                      reflectivity=n.num("reflectivity", d[2], lo=0.0, hi=1.0))
        elif kind in ("scanner_dead", "scanner_degraded"):
            name = n.text("scanner")
            if name not in scanner_ids:
                raise n.error("scanner", f"a scanner of the robot ({', '.join(scanner_ids)}), "
                              f"got {name!r}")
            f = _with(f, scanner=name)
            if kind == "scanner_degraded":
                f = _with(f, range_sigma_m=n.num("range_sigma_m", 0.0, lo=0.0, hi=1.0),
                          dropout=n.num("dropout", 0.0, lo=0.0, hi=1.0))
        elif kind == "spurious_targets":
            pts = tuple(_xy(_point(root, k, v)) for k, v in n.items("xy"))
            if not pts:
                raise n.error("xy", "at least one [x, y] target")
            f = _with(f, xy=pts, diameter_m=n.num("diameter_m", d[0], lo=0.0, lo_open=True,
                                                  hi=1.0),
                      reflectivity=n.num("reflectivity", 1.0, lo=0.0, hi=1.0))
        elif kind == "arm_slowed":
            f = _with(f, speed_scale=n.num("speed_scale", lo=0.0, lo_open=True, hi=1.0))
        elif kind == "joint_limit":
            axis = n.text("joint")
            if axis not in ARM_AXES:
                raise n.error("joint", f"an arm axis ({', '.join(ARM_AXES)}), got {axis!r}")
            lo, hi = n.vec("range_deg", 2, abs_max=360.0)
            if not lo < hi:
                raise n.error("range_deg", f"[lower, upper] with lower < upper, got [{lo:g}, "
                              f"{hi:g}]")
            f = _with(f, joint=axis, range_rad=(math.radians(lo), math.radians(hi)))
        else:  # kidnap
            dx, dy = n.vec("dxy_m", 2, abs_max=MAX_KIDNAP_M)
            f = _with(f, delta_base=(dx, dy, math.radians(n.num("dyaw_deg", 0.0,
                                                                 abs_max=180.0))))
        out.append(f)
    return tuple(out)


def installations(source: str, reflectors: Iterable[Any], stations: Iterable[str],
                  first_index: int) -> tuple[Fault, ...]:
    """A ``reflector_installed`` fault per reflector with ``installed_at`` (indices from
    ``first_index``, after the file's ``faults:``); an unknown station id is an InputError."""
    station_ids = set(stations)
    out: list[Fault] = []
    for j, r in enumerate(reflectors):
        if r.installed_at is None:
            continue
        if r.installed_at not in station_ids:
            raise InputError(source, f"reflectors[{j}].installed_at",
                             f"a station id of the world, got {r.installed_at!r}")
        out.append(Fault(first_index + len(out), "reflector_installed",
                         Trigger(station=r.installed_at), reflector=r.id, xy=(r.xy,),
                         diameter_m=r.diameter_m))
    return tuple(out)


def _trigger(n: Node, k: str, stations: tuple[str, ...]) -> Trigger:
    tn = n.child(k, ("time_s", "station"))
    if tn.has("time_s") == tn.has("station"):
        raise n.error(k, "either {time_s: T} or {station: S}")
    if tn.has("time_s"):
        return Trigger(time_s=tn.num("time_s", lo=0.0, hi=1e7))
    sid = tn.text("station")
    if sid not in stations:
        raise tn.error("station", f"a station id of the world, got {sid!r}")
    return Trigger(station=sid)


def _point(root: Node, key: str, v: object) -> tuple[float, ...]:
    return check_vec(root.source, key, v, 2)


def _xy(v: tuple[float, ...]) -> tuple[float, float]:
    return (float(v[0]), float(v[1]))


def _with(f: Fault, **kw: object) -> Fault:
    return dataclasses.replace(f, **kw)  # type: ignore[arg-type]
