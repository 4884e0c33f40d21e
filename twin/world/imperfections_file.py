"""Reading the world file's ``imperfections:`` section (:mod:`twin.world.imperfections`):
the preset's terms overridden key by key by the file's, every number range-checked."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from twin.tools.validate import Node
from twin.world.imperfections import (
    PRESETS,
    PRESETS_NAMES,
    FloorRegion,
    FloorTerms,
    Imperfections,
    RobotTerms,
    ScannerModel,
    ScannerTerms,
    SiteTerms,
)

_SCANNER_KEYS = tuple(f.name for f in fields(ScannerTerms))
_MODEL_KEYS = tuple(f.name for f in fields(ScannerModel))


def _merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) and k != "regions":
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def parse_imperfections(parent: Node, key: str = "imperfections",
                        preset: str | None = None) -> Imperfections:
    """The validated section ``key`` of ``parent`` (absent: the ideal preset); ``preset``
    replaces the section's own preset (its other keys still override it)."""
    top = ("preset", "scanner", "scanner_defaults", "scanners", "robot", "floor", "site")
    user = parent.child(key, top, {})
    if preset is None:
        preset = user.text("preset", "ideal", choices=PRESETS_NAMES)
    elif preset not in PRESETS_NAMES:
        raise user.error("preset", f"one of {', '.join(PRESETS_NAMES)}, got {preset!r}")
    raw = _merge(PRESETS[preset], {k: v for k, v in user.value.items() if k != "preset"})
    n = Node(user.source, user.key, raw, top)
    d = ScannerTerms()
    base = _terms(n.child("scanner_defaults", _SCANNER_KEYS, {}), d)
    sn = n.child("scanners", tuple(dict(n.raw("scanners", {}) or {})), {})
    scanners = tuple((str(name), _terms(sn.child(str(name), _SCANNER_KEYS), base))
                     for name in sn.value)
    return Imperfections(preset=preset, scanner=_model_terms(n.child("scanner", _MODEL_KEYS, {})),
                         scanner_defaults=base, scanners=scanners, robot=_robot(n),
                         floor=_floor(n), site=_site_terms(n))


def _terms(n: Node, d: ScannerTerms) -> ScannerTerms:
    me = n.vec("mount_error", 3, list(d.mount_error))
    if abs(me[0]) > 0.5 or abs(me[1]) > 0.5 or abs(me[2]) > 0.5:
        raise n.error("mount_error", "[dx_m, dy_m, dyaw_rad] each within +-0.5")
    tilt = n.vec("mount_tilt_rad", 2, list(d.mount_tilt_rad))
    if max(abs(t) for t in tilt) > 0.2:
        raise n.error("mount_tilt_rad", "[roll_rad, pitch_rad] each within +-0.2")
    return ScannerTerms(
        mount_error=me,  # type: ignore[arg-type]
        mount_tilt_rad=tilt,  # type: ignore[arg-type]
        range_offset_m=n.num("range_offset_m", d.range_offset_m, lo=-1.0, hi=1.0),
        range_scale=n.num("range_scale", d.range_scale, lo=-0.1, hi=0.1),
        angle_offset_rad=n.num("angle_offset_rad", d.angle_offset_rad, lo=-0.2, hi=0.2),
        time_offset_s=n.num("time_offset_s", d.time_offset_s, lo=-0.5, hi=0.5))


def _model_terms(n: Node) -> ScannerModel:
    d = ScannerModel()
    return ScannerModel(
        per_beam_time=n.boolean("per_beam_time", d.per_beam_time),
        motion_chunks=n.integer("motion_chunks", d.motion_chunks, lo=1, hi=3600),
        exit_diameter_m=n.num("exit_diameter_m", d.exit_diameter_m, lo=0.0, hi=0.1),
        divergence_rad=n.num("divergence_rad", d.divergence_rad, lo=0.0, hi=0.05),
        sub_beams=n.integer("sub_beams", d.sub_beams, lo=2, hi=15),
        range_walk_m=n.num("range_walk_m", d.range_walk_m, lo=-0.2, hi=0.2),
        range_sigma_per_m=n.num("range_sigma_per_m", d.range_sigma_per_m, lo=0.0, hi=0.01),
        angle_jitter_rad=n.num("angle_jitter_rad", d.angle_jitter_rad, lo=0.0, hi=0.01),
        dropout_prob=n.num("dropout_prob", d.dropout_prob, lo=0.0, hi=0.5),
        spurious_prob=n.num("spurious_prob", d.spurious_prob, lo=0.0, hi=0.5))


def _robot(parent: Node) -> RobotTerms:
    n = parent.child("robot", ("odometry_scale", "slip_per_m_s2"), {})
    d = RobotTerms()
    sc = n.vec("odometry_scale", 3, list(d.odometry_scale))
    if max(abs(v) for v in sc) > 0.2:
        raise n.error("odometry_scale", "[sx, sy, syaw] each within +-0.2")
    return RobotTerms(sc, n.num("slip_per_m_s2", d.slip_per_m_s2, lo=0.0, hi=1.0))  # type: ignore[arg-type]


def _floor(parent: Node) -> FloorTerms:
    n = parent.child("floor", ("slope_rad", "unevenness_rad", "wavelength_m", "regions"), {})
    d = FloorTerms()
    regions = []
    for key, raw in n.items("regions", []):
        rn = Node(n.source, key, raw, ("origin_m", "size_m", "slope_rad"))
        size = rn.vec("size_m", 2)
        if min(size) <= 0:
            raise rn.error("size_m", "two positive lengths")
        regions.append(FloorRegion(rn.vec("origin_m", 2), size,  # type: ignore[arg-type]
                                   _slope(rn, (0.0, 0.0))))
    return FloorTerms(_slope(n, d.slope_rad),
                      n.num("unevenness_rad", d.unevenness_rad, lo=0.0, hi=0.1),
                      n.num("wavelength_m", d.wavelength_m, lo=0.1, lo_open=True),
                      tuple(regions))


def _slope(n: Node, default: tuple[float, float]) -> tuple[float, float]:
    s = n.vec("slope_rad", 2, list(default))
    if max(abs(v) for v in s) > 0.1:
        raise n.error("slope_rad", "[about_x_rad, about_y_rad] each within +-0.1")
    return s  # type: ignore[return-value]


def _site_terms(parent: Node) -> SiteTerms:
    keys = tuple(f.name for f in fields(SiteTerms))
    n = parent.child("site", keys, {})
    d = SiteTerms()
    return SiteTerms(
        pole_tilt_rad=n.num("pole_tilt_rad", d.pole_tilt_rad, lo=0.0, hi=0.2),
        bump_m=n.num("bump_m", d.bump_m, lo=0.0, hi=1.0),
        bump_fraction=n.num("bump_fraction", d.bump_fraction, lo=0.0, hi=1.0),
        diameter_error_m=n.num("diameter_error_m", d.diameter_error_m, lo=-0.05, hi=0.05),
        survey_sigma_rel=n.num("survey_sigma_rel", d.survey_sigma_rel, lo=0.0, hi=0.05),
        seed=n.integer("seed", d.seed, lo=0))
