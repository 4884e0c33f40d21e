"""Scanner settings of a world: the ``scanner:`` default, the per-scanner ``scanners:``
entries, the CLI's overrides (one set of rules for all three), and the scanner bodies and
MJCF checks of the robot model."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

from twin.errors import InputError
from twin.tools.validate import Node, read_text
from twin.world.schema import IntensityModel, ScannerConfig, ScannerOverride, World

#: Largest scanner range (m). Datasheet: Pepperl+Fuchs R2000 HD, 60 m on reflectors; 250 m
#: leaves room for other models while keeping ray lengths sane.
MAX_RANGE_M = 250.0
#: Largest exponent of the intensity model (assumption: physical fits are 0..4).
MAX_EXPONENT = 10.0

#: Assumption: a corner scanner sits in a pocket of the platform within 0.3 m of its footprint
#: rectangle (0.15 m in the paper robot's model, models/robot/robot.xml).
OWN_POCKET_M = 0.3


def mjcf_scanners(n: Node, base: Path
                  ) -> tuple[Path, tuple[str, ...], ElementTree.Element]:
    """The robot model path, checked to be an MJCF file (``<mujoco>`` root, well-formed XML),
    its ``scene.xml`` beside it, the model's scanner bodies (every body NAME with a site
    NAME_site, in model order) and its parsed XML."""
    try:
        model = (base / n.text("model")).resolve()
        exists = model.is_file()
    except (OSError, ValueError):
        raise n.error("model", "a valid file path") from None
    except RuntimeError as exc:  # Path.resolve on a symlink loop (Python 3.11)
        raise n.error("model", f"a file path without a symlink loop ({exc})") from None
    if not exists:
        raise n.error("model", f"an existing MJCF file (no file at {model})")
    try:
        xml = ElementTree.fromstring(read_text(model))
        root_tag = xml.tag
    except ElementTree.ParseError as exc:
        raise n.error("model", f"an MJCF file (XML), {model} is not XML ({exc})") from None
    except InputError as err:
        raise n.error("model", f"an MJCF file ({err})") from None
    if root_tag != "mujoco":
        raise n.error("model", f"an MJCF file (<mujoco> root), {model} has <{root_tag}>")
    if not model.with_name("scene.xml").is_file():
        raise n.error("model", f"a model with scene.xml beside it (none in {model.parent})")
    scanners = tuple(b.get("name", "") for b in xml.iter("body")
                     if any(s.get("name") == f"{b.get('name')}_site" for s in b.findall("site")))
    if not scanners:
        raise n.error("model", "a robot model with scanner bodies (a body NAME with a site "
                      "NAME_site)")
    return model, scanners, xml


def scanner_overrides(root: Node, default: ScannerConfig, names: tuple[str, ...]
                       ) -> tuple[ScannerOverride, ...]:
    """``scanners: {NAME: {enabled, <scanner keys>}}``: each scanner's own settings over the
    ``scanner:`` defaults, validated by the same rules (merged)."""
    sn = root.child("scanners", names, {})
    out = []
    for name in names:
        if not sn.has(name):
            continue
        n = sn.child(name, (*SCANNER_KEYS, "enabled"))
        merged = scanner_config(n, default)
        values = tuple((k, getattr(merged, k)) for k in SCANNER_KEYS if n.has(k))
        out.append(ScannerOverride(name, values, n.boolean("enabled", True)))
    if out and not any(o.enabled for o in out) and len(out) == len(names):
        raise sn.error(out[0].name, "at least one scanner enabled")
    return tuple(out)


SCANNER_KEYS = ("height_m", "samples", "rate_hz", "range_min_m", "range_max_m",
                "range_sigma_m", "intensity")


def with_scanner_overrides(world: World, values: dict[str, Any], option_names: dict[str, str]
                           ) -> World:
    """``world`` with scanner values replaced (e.g. ``--samples``), checked by the same rules
    as the world file's ``scanner:`` section; errors name the option (``option_names``)."""
    given = {k: v for k, v in values.items() if v is not None}
    if not given:
        return world
    sc = world.scanner
    doc: dict[str, Any] = {k: getattr(sc, k) for k in SCANNER_KEYS if k != "intensity"}
    doc.update(given)
    try:
        cfg = scanner_config(Node("command line", "", doc, SCANNER_KEYS), sc)
    except InputError as err:
        key = option_names.get(err.key, err.key)
        raise InputError(key, str(doc.get(err.key, "")), err.expected) from None
    return dataclasses.replace(world, scanner=dataclasses.replace(cfg, intensity=sc.intensity))


def scanner_config(n: Node, d: ScannerConfig) -> ScannerConfig:
    """One scanner's settings from a ``scanner:`` mapping, defaults from ``d``."""
    inn = n.child("intensity", ("r_ref_m", "range_exponent", "incidence_exponent", "noise_rel",
                                "threshold"), {})
    di = d.intensity
    intensity = IntensityModel(
        inn.num("r_ref_m", di.r_ref_m, lo=0.0, lo_open=True, hi=MAX_RANGE_M),
        inn.num("range_exponent", di.range_exponent, lo=0.0, hi=MAX_EXPONENT),
        inn.num("incidence_exponent", di.incidence_exponent, lo=0.0,
                hi=MAX_EXPONENT),
        inn.num("noise_rel", di.noise_rel, lo=0.0, hi=1.0),
        inn.num("threshold", di.threshold, lo=32.0, hi=4095.0),
    )
    cfg = ScannerConfig(
        height_m=n.num("height_m", d.height_m, lo=0.05, hi=3.0),
        samples=n.integer("samples", d.samples, lo=72, hi=25200),
        rate_hz=n.num("rate_hz", d.rate_hz, lo=10.0, hi=50.0),
        range_min_m=n.num("range_min_m", d.range_min_m, lo=0.0, hi=MAX_RANGE_M),
        range_max_m=n.num("range_max_m", d.range_max_m, lo=0.0, lo_open=True,
                          hi=MAX_RANGE_M),
        range_sigma_m=n.num("range_sigma_m", d.range_sigma_m, lo=0.0, hi=1.0),
        intensity=intensity,
    )
    # R2000: the sample rate is capped near 252 kHz (sensors-and-peers.md).
    if cfg.samples * cfg.rate_hz > 252_000 * 1.0001:
        raise n.error("samples", f"samples x rate_hz <= 252000 (R2000 limit), got "
                      f"{cfg.samples} x {cfg.rate_hz:g}")
    if cfg.range_min_m >= cfg.range_max_m:
        raise n.error("range_min_m", "a value below range_max_m")
    return cfg


def check_footprint(n: Node, footprint: tuple[float, ...], xml: ElementTree.Element,
                     scanners: tuple[str, ...]) -> None:
    """The footprint is the platform the scanners sit on: positive, and reaching each scanner
    body of the model to within OWN_POCKET_M (a corner scanner sits in a pocket of the body,
    twin/mission/monitor.py). A smaller one would let reflectors stand inside the robot."""
    if min(footprint) <= 0:
        raise n.error("footprint_m", f"two positive lengths [L, W] in m, got {list(footprint)}")
    for b in xml.iter("body"):
        if b.get("name") not in scanners:
            continue
        try:
            x, y = (abs(float(v)) for v in (b.get("pos") or "0 0 0").split()[:2])
        except ValueError:
            continue  # the model's own problem, reported by MuJoCo when it is compiled
        if x > footprint[0] / 2 + OWN_POCKET_M or y > footprint[1] / 2 + OWN_POCKET_M:
            raise n.error("footprint_m", f"the platform's [L, W] reaching its scanners "
                          f"(scanner {b.get('name')} sits at ({x:.2f}, {y:.2f}) m from the "
                          f"centre, outside {list(footprint)} by more than {OWN_POCKET_M} m)")
