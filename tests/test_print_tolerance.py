"""Print tolerance from DIN 18202 Table 2 (issue 27, item 1): table lookup at its bounds, the
world section (optional, validated) and the paper workshop's tolerances."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from twin.errors import InputError
from twin.world import load_world
from twin.world.tolerance import DIN18202_PLAN, PrintTolerance

PAPER_WORLD = Path(__file__).resolve().parents[1] / "worlds" / "paper_workshop.yaml"


@pytest.mark.parametrize(("distance_m", "tol_mm"), [
    (0.0, 12), (2.999, 12), (3.0, 12), (3.0001, 16), (6.0, 16), (6.0001, 20), (15.0, 20),
    (15.0001, 24), (30.0, 24), (45.0, 24)])
def test_din_table_bounds_are_inclusive(distance_m: float, tol_mm: int) -> None:
    """'bis 3 m' includes 3 m; beyond 30 m the last row holds (conservative)."""
    assert PrintTolerance().at_distance_m(distance_m) == pytest.approx(tol_mm * 1e-3, abs=1e-12)


def test_fixed_value_overrides_the_table() -> None:
    assert PrintTolerance(fixed_m=0.03).at_distance_m(1.0) == 0.03


def test_paper_workshop_tolerances_are_din_and_at_most_24_mm() -> None:
    w = load_world(PAPER_WORLD)
    tol = [w.unit_tolerance_m(s.unit) for s in w.stations]
    allowed = {t for _, t in DIN18202_PLAN}
    assert all(t in allowed and t <= 0.024 for t in tol)
    # the unit nearest the reference point l1 (the origin) gets the tightest row
    assert min(tol) == 0.012


def _world(tmp_path: Path, section: object) -> Path:
    doc = yaml.safe_load(PAPER_WORLD.read_text())
    doc["robot"]["model"] = str(PAPER_WORLD.parents[1] / "models" / "robot" / "robot.xml")
    doc["print_tolerance"] = section
    p = tmp_path / "world.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_world_section_table_fixed_and_reference(tmp_path: Path) -> None:
    w = load_world(_world(tmp_path, {"fixed_m": 0.015}))
    assert {w.unit_tolerance_m(u.id) for u in w.units} == {0.015}
    w = load_world(_world(tmp_path, {"table": [[100, 0.01]]}))
    assert {w.unit_tolerance_m(u.id) for u in w.units} == {0.01}
    far = load_world(_world(tmp_path, {"reference": [500.0, 500.0]}))
    assert {far.unit_tolerance_m(u.id) for u in far.units} == {0.024}


@pytest.mark.parametrize(("section", "key"), [
    ({"tolerance": 0.02}, "print_tolerance.tolerance"),
    ({"fixed_m": 0.0}, "print_tolerance.fixed_m"),
    ({"fixed_m": 0.02, "table": [[3, 0.01]]}, "print_tolerance.fixed_m"),
    ({"table": [[6, 0.016], [3, 0.012]]}, "print_tolerance.table[1]"),
    ({"table": [[3, "x"]]}, "print_tolerance.table[0][1]"),
    ({"reference": "l99"}, "print_tolerance.reference"),
])
def test_bad_section_is_one_line_naming_the_key(tmp_path: Path, section: object,
                                                 key: str) -> None:
    with pytest.raises(InputError) as err:
        load_world(_world(tmp_path, section))
    msg = str(err.value)
    assert key in msg and "\n" not in msg, msg
