"""IFC import of the FZK-Haus ground floor against ifcopenshell's own BaseQuantities."""

from __future__ import annotations

import numpy as np
import pytest

from twin.errors import InputError
from twin.tools.shared import shared_data_dir

pytest.importorskip("ifcopenshell")
import ifcopenshell  # noqa: E402
import ifcopenshell.util.element  # noqa: E402

from twin.building.ifc import read_ifc  # noqa: E402

_DATA = shared_data_dir()
FZK = None if _DATA is None else _DATA / "ifc" / "AC20-FZK-Haus.ifc"
needs_fzk = pytest.mark.skipif(FZK is None or not FZK.is_file(), reason="shared/data not found")
TOL_M = 0.01  # the check: BaseQuantities within 1 cm


@pytest.fixture(scope="module")
def fzk():
    assert FZK is not None
    return read_ifc(FZK), ifcopenshell.open(str(FZK))


def _qto(f, gid):
    """The wall's base quantities (IFC4 name Qto_WallBaseQuantities; ArchiCAD 20 writes them
    as "BaseQuantities")."""
    q = ifcopenshell.util.element.get_psets(f.by_guid(gid), qtos_only=True)
    return q.get("Qto_WallBaseQuantities") or q["BaseQuantities"]


@needs_fzk
def test_every_ground_floor_wall_matches_base_quantities(fzk):
    b, f = fzk
    ground = [w for w in f.by_type("IfcWall")
              if ifcopenshell.util.element.get_container(w).Name == "Erdgeschoss"]
    assert sorted(w.entity for w in b.walls) == sorted(w.GlobalId for w in ground)
    assert len(b.walls) == 9  # README: four exterior and five interior walls
    for w in b.walls:
        q = _qto(f, w.entity)
        np.testing.assert_allclose(w.length_m, q["Length"], atol=TOL_M, err_msg=w.name)
        np.testing.assert_allclose(w.thickness_m, q["Width"], atol=TOL_M, err_msg=w.name)
        np.testing.assert_allclose(w.height_m, q["Height"], atol=TOL_M, err_msg=w.name)


@needs_fzk
def test_every_door_is_a_gap_and_windows_start_at_their_sill(fzk):
    b, f = fzk
    doors = {o.entity for w in b.walls for o in w.openings if o.kind == "door"}
    expected = {rel.RelatingOpeningElement.GlobalId for d in f.by_type("IfcDoor")
                for rel in d.FillsVoids}
    assert doors == expected and len(doors) == 5
    windows = [o for w in b.walls for o in w.openings if o.kind == "window"]
    ground = {o.GlobalId for w in f.by_type("IfcWall")
              if ifcopenshell.util.element.get_container(w).Name == "Erdgeschoss"
              for o in (r.RelatedOpeningElement for r in w.HasOpenings)
              if o.HasFillings[0].RelatedBuildingElement.is_a("IfcWindow")}
    assert {o.entity for o in windows} == ground and len(ground) == 9  # 2 more upstairs
    assert min(o.z0_m for o in windows) >= 0.8 - TOL_M  # sills at 0.80 and 0.95 m
    for w in b.walls:
        for o in w.openings:
            if o.kind != "door":
                continue
            gaps = [(a1, b0) for (_, a1), (b0, _) in zip(w.solid_intervals()[:-1],
                                                          w.solid_intervals()[1:], strict=True)]
            assert any(abs(a1 - o.s0_m) < 1e-9 and abs(b0 - o.s1_m) < 1e-9 for a1, b0 in gaps)


@needs_fzk
def test_upper_storey_slabs_and_roof_are_listed_not_imported(fzk):
    b, _ = fzk
    kinds = {s.kind for s in b.skipped}
    assert {"IfcSlab", "IfcStair", "IfcMember"} <= kinds
    upper = [s for s in b.skipped if "above the first storey" in s.reason]
    assert len(upper) == 4


@needs_fzk
def test_unknown_storey_is_one_line_error(fzk):
    with pytest.raises(InputError, match="--storey: one of the storeys"):
        read_ifc(FZK, storey="Keller")


def test_not_an_ifc_file_is_one_line_error(tmp_path):
    p = tmp_path / "x.ifc"
    p.write_text("hello\n")
    with pytest.raises(InputError) as e:
        read_ifc(p)
    assert str(e.value).startswith(f"{p}: <file>: an IFC") and "\n" not in str(e.value)
