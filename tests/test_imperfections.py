"""The imperfection section of the world file: contract, presets, validation, sources."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from twin.errors import InputError
from twin.world import SOURCES, active_sources, load_world
from twin.world.imperfections import Imperfections

PAPER_WORLD = Path(__file__).resolve().parents[1] / "worlds" / "paper_workshop.yaml"


def world_with(tmp_path: Path, section: object) -> Path:
    raw = yaml.safe_load(PAPER_WORLD.read_text())
    raw["robot"]["model"] = str((PAPER_WORLD.parent / raw["robot"]["model"]).resolve())
    raw["imperfections"] = section
    p = tmp_path / "w.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_absent_section_is_ideal(paper_world) -> None:
    imp = paper_world.imperfections
    assert imp == Imperfections() and imp.is_ideal and active_sources(imp) == ()


def test_contract_overrides_the_preset(tmp_path: Path) -> None:
    p = world_with(tmp_path, {"preset": "datasheet", "scanners": {
        "scanner_front_left": {"mount_error": [0.01, -0.02, 0.003], "range_offset_m": 0.04}}})
    imp = load_world(p).imperfections
    t = imp.terms("scanner_front_left")
    assert t.mount_error == (0.01, -0.02, 0.003) and t.range_offset_m == 0.04
    # keys not given keep the preset's value
    assert t.range_scale == pytest.approx(1e-4)
    assert imp.terms("scanner_rear_right").range_offset_m == pytest.approx(-0.005)
    assert set(active_sources(imp)) == set(SOURCES)


def test_cli_preset_replaces_the_file_preset_and_keeps_its_keys(tmp_path: Path) -> None:
    p = world_with(tmp_path, {"scanners": {"scanner_rear_right": {"range_offset_m": 0.03}}})
    assert active_sources(load_world(p).imperfections) == ("range_bias",)
    imp = load_world(p, preset="datasheet").imperfections
    assert imp.preset == "datasheet"
    assert imp.terms("scanner_rear_right").range_offset_m == 0.03
    assert imp.scanner.per_beam_time


@pytest.mark.parametrize("section, key", [
    ({"preset": "perfect"}, "imperfections.preset"),
    ({"scanner": {"beams": 3}}, "imperfections.scanner.beams"),
    ({"scanners": {"scanner_front_left": {"mount_error": [0.0, 0.0]}}},
     "imperfections.scanners.scanner_front_left.mount_error"),
    ({"site": {"pole_tilt_rad": -0.1}}, "imperfections.site.pole_tilt_rad"),
    ({"floor": {"regions": [{"origin_m": [0, 0], "size_m": [0, 1]}]}},
     "imperfections.floor.regions[0].size_m"),
])
def test_bad_sections_name_the_key(tmp_path: Path, section: object, key: str) -> None:
    with pytest.raises(InputError) as exc:
        load_world(world_with(tmp_path, section))
    assert exc.value.key == key


def test_unknown_scanner_name_is_rejected_by_the_simulation(tmp_path: Path) -> None:
    from twin.sim.simulation import Simulation

    w = load_world(world_with(tmp_path, {"scanners": {"lidar_top": {"range_offset_m": 0.01}}}))
    with pytest.raises(InputError, match="scanner body name"):
        Simulation(w, threads=False)


@pytest.mark.parametrize("source", sorted(SOURCES))
def test_each_source_alone(source: str) -> None:
    imp = load_world(PAPER_WORLD, preset="datasheet").imperfections
    assert active_sources(imp.restricted([source])) == (source,)
    assert source not in active_sources(imp.restricted(set(SOURCES) - {source}))


def test_paper_preset_is_the_fit_within_its_bounds() -> None:
    """``paper`` = datasheet + the terms scripts/fit_paper.py fitted, each within the plausible
    bounds that script states before the fit (mounts 10 mm / 0.5 deg, ranges 30 mm, bump 50 mm,
    pole tilt 1 deg); the other datasheet terms unchanged."""
    d = load_world(PAPER_WORLD, preset="datasheet").imperfections
    p = load_world(PAPER_WORLD, preset="paper").imperfections
    for name in ("scanner_front_left", "scanner_rear_right"):
        t = p.terms(name)
        assert max(abs(v) for v in t.mount_error[:2]) <= 0.010 + 1e-12
        assert abs(t.mount_error[2]) <= math.radians(0.5) + 1e-9
        assert abs(t.range_offset_m) <= 0.030 + 1e-12
        assert t.mount_tilt_rad == d.terms(name).mount_tilt_rad
        assert t.mount_error != d.terms(name).mount_error
    assert p.site.bump_m <= 0.05 + 1e-12 and p.site.pole_tilt_rad <= math.radians(1.0) + 1e-9
    assert p.scanner == d.scanner and p.robot == d.robot and p.floor == d.floor
