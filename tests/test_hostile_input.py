"""Hostile input (issue 32, item 2): every case of the adversarial run that got through is one
line, exit code 2, nothing written, and memory bounded (sizes checked before anything is
allocated). Each case fails on main (b3a52b0): a traceback, exit 0/1, or a silent acceptance
(except "reflector inside the real footprint at S1", the control: what the tiny footprint
hid)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from test_malformed_input import (
    LOCALIZE_OK,
    MAP,
    WORLD_OK,
    Case,
    _doc,
    _localize,
    _run,
    _scan_doc,
    _set,
    _world_case,
    check_case,
)
from test_plan_spec import write as write_plan_spec

from twin.cli.main import main
from twin.errors import InputError
from twin.plan.spec import load_plan_spec
from twin.tools.validate import MAX_ID_CHARS


def _two_scanners() -> str:
    d = _scan_doc()
    d["scanners"].append(dict(d["scanners"][0]))
    return json.dumps(d)


def _add_reflector_at_s1(d: dict[str, Any]) -> None:
    s1 = d["stations"][0]["xy"]
    d["reflectors"].append({"id": "x1", "xy": [s1[0] + 0.3, s1[1]], "side": "left"})


def _tiny_footprint(d: dict[str, Any]) -> None:
    d["robot"]["footprint_m"] = [0.01, 0.01]
    _add_reflector_at_s1(d)


RUN_OK = {**LOCALIZE_OK}

CASES: dict[str, Case] = {
    "footprint [0, 0]": _world_case(_set("robot.footprint_m", [0, 0]), "robot.footprint_m",
                                    "positive"),
    "footprint too small for its scanners, reflector inside the robot": _world_case(
        _tiny_footprint, "robot.footprint_m", "scanner"),
    "reflector inside the real footprint at S1": _world_case(_add_reflector_at_s1,
                                                             "reflectors[9]", "S1"),
    "home outside the plan": _world_case(_set("home.xy", [-50.0, -50.0]), "home.xy", "plan"),
    "reflector id of 100000 characters": _world_case(
        _set("reflectors.3.id", "r" * 100_000), "reflectors[3].id", str(MAX_ID_CHARS)),
    "plan beyond the grid budget": _world_case(_set("plan.size_m", [999.0, 999.0]),
                                               "plan.size_m", "16000000 cells"),
    "scan file with a scanner twice": ({**LOCALIZE_OK, "s.json": _two_scanners()}, _localize(),
                                       ("s.json", "scanners[1].name", "twice")),
    "--stations ''": (RUN_OK, _run("--stations", ""), ("--stations", "at least one")),
    "--stations ',,,'": (RUN_OK, _run("--stations", ",,,"), ("--stations", "at least one")),
    "--stills without --video": (RUN_OK, _run("--stills", "S1"), ("--stills", "--video")),
    "--stills S99": (RUN_OK, _run("--video", "--stills", "S99"), ("--stills", "S99")),
    "--video --camera bogus": (RUN_OK, _run("--video", "--camera", "bogus"),
                               ("--camera", "bogus", "perspective")),
    "import --seed -1": ({"p.dxf": "0\nEOF\n"}, ["import", "--dxf", "IN/p.dxf", "--seed", "-1",
                                                  "--out", "OUT/w.yaml"], ("--seed",)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_hostile_input_is_one_line_exit_2(name: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    check_case(CASES[name], tmp_path, capsys)


def test_a_symlink_loop_as_robot_model(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    loop = tmp_path / "loop.xml"
    loop.symlink_to(tmp_path / "loop2.xml")
    (tmp_path / "loop2.xml").symlink_to(loop)
    w = tmp_path / "w.yaml"
    w.write_text(_doc(_set("robot.model", str(loop))))
    assert main(["map", "--world", str(w), "--out", str(tmp_path / "m.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "robot.model" in err and "Traceback" not in err, err
    assert not (tmp_path / "m.yaml").exists()


def test_empty_and_comma_only_station_lists_say_the_same(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    """The two spellings of "no station" get one message, not one run of all 15."""
    msgs = []
    for text in ("", ",,,"):
        argv = [a.replace("IN", str(tmp_path)).replace("OUT", str(tmp_path / "o"))
                for a in _run("--stations", text)]
        for rel, content in RUN_OK.items():
            (tmp_path / rel).write_text(content)
        assert main(argv) == 2
        msgs.append(capsys.readouterr().err.split(":", 3)[-1].strip())
    assert msgs[0].replace("''", "',,,'") == msgs[1].replace("''", "',,,'") or \
        msgs[0].endswith("at least one station id") and msgs[1].endswith("at least one "
                                                                          "station id"), msgs


def test_two_regions_of_one_name(tmp_path: Path) -> None:
    body = ("candidates: {regions: [{name: west, polygon: [[-1.6, 0.5], [0.5, 0.5], "
            "[0.5, 3.5]], spacing_m: 0.5}, {name: west, polygon: [[-1.6, 5.5], [0.5, 5.5], "
            "[0.5, 8.5]], spacing_m: 0.5}]}\n")
    with pytest.raises(InputError) as ei:
        load_plan_spec(write_plan_spec(tmp_path, body))
    assert ei.value.key == "candidates.regions[1].name" and "twice" in ei.value.expected


def test_a_candidate_grid_beyond_the_budget_is_refused_before_it_is_made(tmp_path: Path
                                                                         ) -> None:
    """1 km square at 5 cm: 4e8 grid points (6.4 GB as float64 pairs) counted, not made."""
    body = ("candidates: {regions: [{polygon: [[0, 0], [1000, 0], [1000, 1000]], "
            "spacing_m: 0.05}]}\n")
    with pytest.raises(InputError) as ei:
        load_plan_spec(write_plan_spec(tmp_path, body))
    assert ei.value.key == "candidates" and "at most 100000" in ei.value.expected


def test_dxf_in_millimetres_without_insunits_is_refused_with_the_plan_limit(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ezdxf = pytest.importorskip("ezdxf")
    doc = ezdxf.new()
    if "$INSUNITS" in doc.header:
        del doc.header["$INSUNITS"]
    doc.layers.add("WALLS")
    msp = doc.modelspace()
    corners = [(0, 0), (8000, 0), (8000, 6000), (0, 6000)]
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        msp.add_line(a, b, dxfattribs={"layer": "WALLS"})
    p = tmp_path / "mm.dxf"
    doc.saveas(p)
    out = tmp_path / "w.yaml"
    assert main(["import", "--dxf", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "at most 1000 m a side" in err and "8000 x 6000 m" in err and "$INSUNITS" in err
    assert not out.exists()
    # the same drawing with its unit named imports as the 8 x 6 m building it is
    from twin.building.dxf import UNIT_NAMES, DxfOptions, read_dxf

    b = read_dxf(p, DxfOptions(units_m=UNIT_NAMES["mm"]))
    assert max(math.dist(w.start, w.end) for w in b.walls) == pytest.approx(8.0, abs=1e-9)


@pytest.mark.parametrize("cut", ["fifth wall", 0.5, 0.95])
def test_a_truncated_ifc_is_refused_naming_the_cut(tmp_path: Path, cut: Any,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("ifcopenshell")
    from test_import_roundtrip import _write_ifc

    whole = tmp_path / "whole.ifc"
    _write_ifc(whole)
    text = whole.read_text()
    if cut == "fifth wall":  # just after the second IFCWALL line (the file has three)
        i = [k for k in range(len(text)) if text.startswith("IFCWALL(", k)][1]
        n = text.index("\n", i) + 1
    else:
        n = int(len(text) * cut)
    p = tmp_path / "cut.ifc"
    p.write_text(text[:n])
    out = tmp_path / "w.yaml"
    assert main(["import", "--ifc", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cut short" in err, err
    assert not out.exists()


def test_import_files_beyond_the_size_budget(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    import twin.building.source_checks as sc

    p = tmp_path / "x.dxf"
    p.write_text("0\nEOF\n" * 10)
    monkeypatch.setattr(sc, "MAX_IMPORT_BYTES", 20)
    with pytest.raises(InputError, match="at most 20 bytes"):
        sc.check_import_file(p, "--dxf")


def test_a_bag_beyond_the_size_budget_is_refused_before_it_is_opened(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("rosbags")
    import twin.ros.bagread as br

    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("x" * 100)
    (bag / "bag_0.mcap").write_bytes(b"\0" * 100)
    monkeypatch.setattr(br, "MAX_BAG_BYTES", 150)
    with pytest.raises(InputError, match="at most 150 bytes .this one has 200"):
        br.Bag(bag)


def test_walls_beyond_the_chunk_budget(monkeypatch: pytest.MonkeyPatch,
                                       paper_world: Any) -> None:
    import twin.world.limits as lim

    lim.check_wall_chunks(paper_world)  # the paper world's ~850 chunks pass
    monkeypatch.setattr(lim, "MAX_WALL_CHUNKS", 100)
    with pytest.raises(InputError, match="at most 100 mesh chunks"):
        lim.check_wall_chunks(paper_world)


def test_the_path_planner_refuses_a_grid_beyond_the_budget() -> None:
    from twin.robot.path_planner import GridPathPlanner

    with pytest.raises(InputError, match="16000000 cells"):
        GridPathPlanner((0.0, 0.0, 900.0, 900.0), [], (2.4, 1.4), 0.05)


def test_the_world_corpus_base_is_valid(tmp_path: Path) -> None:
    """The cases above fail for their edit, not for the base (it maps cleanly)."""
    (tmp_path / "w.yaml").write_text(WORLD_OK["w.yaml"])
    argv = [a.replace("IN", str(tmp_path)) for a in MAP]
    assert main(argv) == 0
