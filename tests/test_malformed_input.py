"""Malformed-input corpus: every case ends with exit code 2, exactly one stderr line naming the
file (or option) and the key, no traceback, and nothing written (issue 16, item 4).

Each case builds its bad input under ``tmp_path/in``; the command's outputs go under
``tmp_path/out``, which must not exist afterwards (no half-written files, no empty folders).
"""

from __future__ import annotations

import copy
import json
import os
import sqlite3
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import PAPER_WORLD, ROOT

from twin.cli.main import main
from twin.tools.validate import dump_yaml

MODEL = str(ROOT / "models" / "robot" / "robot.xml")
BASE_DOC: dict[str, Any] = yaml.safe_load(PAPER_WORLD.read_text())
BASE_DOC["robot"]["model"] = MODEL


def _doc(edit: Callable[[dict[str, Any]], None]) -> str:
    d = copy.deepcopy(BASE_DOC)
    edit(d)
    return dump_yaml(d, sort_keys=False)


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    """Edit of one dotted key (``reflectors.0.id``) of the world document."""
    def edit(d: dict[str, Any]) -> None:
        *head, last = path.split(".")
        node: Any = d
        for k in head:
            node = node[int(k)] if isinstance(node, list) else node[k]
        node[int(last) if isinstance(node, list) else last] = value
    return edit


def _add_reflector(xy: list[float]) -> Callable[[dict[str, Any]], None]:
    def edit(d: dict[str, Any]) -> None:
        d["reflectors"].append({"id": "x1", "xy": xy, "side": "left"})
    return edit


def _map_doc() -> dict[str, Any]:
    """A valid map document (the paper's reflectors as their own map)."""
    refl = [{"id": r["id"], "diameter_m": 0.08, "initial": r["xy"], "optimized": r["xy"],
             "cov": [[0.0, 0.0], [0.0, 0.0]]} for r in BASE_DOC["reflectors"]]
    return {"gauge": ["l1", "l2"], "solver": {"iterations": 3, "rms_m": 0.005, "method": "lm",
                                              "loss": "linear"},
            "reflectors": refl,
            "measurements": [{"a": "l1", "b": "l3", "distance_m": 6.35, "sigma_m": 0.01}]}


def _scan_doc(n: int = 8) -> dict[str, Any]:
    return {"scanners": [{"name": "scanner_front_left", "pose_world": None, "t_s": 0.0,
                          "angles_rad": [i * 6.283185 / n - 3.14159 for i in range(n)],
                          "ranges_m": [5.0] * n, "intensity": [100.0] * n,
                          "flag": [False] * n, "self_hit": [False] * n}]}


BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi",
                                                                strict=True))
DUP = PAPER_WORLD.read_text().replace("name: paper_workshop", "name: paper_workshop\nname: dup")
DUP = DUP.replace("../models/robot/robot.xml", MODEL)
SPEC = {"name": "t", "base_world": str(PAPER_WORLD), "mode": "static", "seeds": [0],
        "params": {"scanner_samples": 720}}

# id -> (files to write under IN: {name: text | bytes}, argv (IN/OUT substituted),
#        words the one line must contain)
Case = tuple[dict[str, str | bytes], list[str], tuple[str, ...]]
MAP = ["map", "--world", "IN/w.yaml", "--out", "IN/new_map.yaml"]
WORLD_OK = {"w.yaml": _doc(lambda d: None)}


def _world_case(edit: Callable[[dict[str, Any]], None], *words: str) -> Case:
    return {"w.yaml": _doc(edit)}, MAP, ("w.yaml", *words)


def _run(*extra: str) -> list[str]:
    return ["run", "--world", "IN/w.yaml", "--map", "IN/m.yaml", "--out", "OUT/run", *extra]


def _localize(out: str = "OUT/pose.json") -> list[str]:
    return ["localize", "--world", "IN/w.yaml", "--map", "IN/m.yaml", "--scan", "IN/s.json",
            "--out", out]


def _map_with(edit: Callable[[dict[str, Any]], None]) -> str:
    d = _map_doc()
    edit(d)
    return dump_yaml(d)


def _scan_with(edit: Callable[[dict[str, Any]], None]) -> str:
    d = _scan_doc()
    edit(d)
    return json.dumps(d)


LOCALIZE_OK = {**WORLD_OK, "m.yaml": dump_yaml(_map_doc()), "s.json": json.dumps(_scan_doc())}

CASES: dict[str, Case] = {
    # undecodable files
    "world binary": ({"w.yaml": bytes(range(256)) * 8}, MAP, ("w.yaml", "UTF-8")),
    "world UTF-16": ({"w.yaml": DUP.encode("utf-16")}, MAP, ("w.yaml", "UTF-8")),
    "world NUL bytes": ({"w.yaml": b"name: a\x00b\n"}, MAP, ("w.yaml", "NUL")),
    "map UTF-16": ({**LOCALIZE_OK, "m.yaml": dump_yaml(_map_doc()).encode("utf-16")},
                   _localize(), ("m.yaml", "UTF-8")),
    "scan binary": ({**LOCALIZE_OK, "s.json": bytes(range(255, 0, -1)) * 4}, _localize(),
                    ("s.json", "UTF-8")),
    "spec UTF-16": ({"s.yaml": dump_yaml(SPEC).encode("utf-16")},
                    ["sweep", "IN/s.yaml", "--out", "OUT/sw"], ("s.yaml", "UTF-8")),
    # lists where names are expected
    "reflector id a list": _world_case(_set("reflectors.0.id", ["l1", "l2"]), "reflectors[0].id"),
    "gauge of lists": _world_case(_set("survey.gauge", [["l1"], ["l2"]]), "survey.gauge"),
    "survey pair of lists": _world_case(_set("survey.pairs", [[["l1"], ["l2"]]]),
                                        "survey.pairs[0]"),
    "station unit a list": _world_case(_set("stations.0.unit", ["U1"]), "stations[0].unit"),
    "unit type a list": _world_case(_set("units.0.type", ["straight"]), "units[0].type"),
    "map gauge of lists": ({**LOCALIZE_OK, "m.yaml": _map_with(_set("gauge", [["l1"], ["l2"]]))},
                           _localize(), ("m.yaml", "gauge")),
    "scan name a list": ({**LOCALIZE_OK, "s.json": _scan_with(
        _set("scanners.0.name", ["scanner_front_left"]))}, _localize(),
        ("s.json", "scanners[0].name")),
    # degenerate geometry
    "triangle equal vertices": _world_case(_set("units.5.vertices", [[5.0, 4.9]] * 3),
                                           "units[5].vertices"),
    "triangle collinear": _world_case(_set("units.5.vertices", [[5.0, 4.9], [5.3, 4.9],
                                                                [5.6, 4.9]]), "units[5].vertices"),
    "arc start = end": _world_case(_set("units.1.end_deg", -15), "units[1].end_deg"),
    "arc over 360 deg": _world_case(_set("units.1.end_deg", 1e6), "units[1].end_deg"),
    "straight start = end": _world_case(_set("units.0.end", [2.0, 2.0]), "units[0].end"),
    "flange zero": _world_case(_set("units.4.flange_m", 0.0), "units[4].flange_m"),
    # absurd magnitudes
    "1e300 coordinate": _world_case(_set("reflectors.2.xy", [1.0e300, 1.0]), "reflectors[2].xy[0]"),
    "1e9 m plan": _world_case(_set("plan.size_m", [1.0e9, 1.0e9]), "plan.size_m"),
    "huge integer": ({"w.yaml": DUP.replace("name: dup\n", "").replace(
        "samples: 3600", "samples: " + "9" * 5000)}, MAP, ("w.yaml",)),
    "1e300 range": _world_case(_set("scanner.range_max_m", 1.0e300), "scanner.range_max_m"),
    "1e300 station yaw": _world_case(_set("stations.0.yaw_deg", 1.0e300), "stations[0].yaw_deg"),
    "map 1e300 coordinate": ({**LOCALIZE_OK, "m.yaml": _map_with(
        _set("reflectors.3.optimized", [1e300, 0.0]))}, _localize(),
        ("m.yaml", "reflectors[3].optimized[0]")),
    "scan 1e300 range": ({**LOCALIZE_OK, "s.json": _scan_with(
        _set("scanners.0.ranges_m", [1e300] * 8))}, _localize(),
        ("s.json", "scanners[0].ranges_m[0]")),
    # robot model
    "robot model not XML": ({**WORLD_OK, "robot.xml": "just some text\n", "w.yaml": _doc(
        _set("robot.model", "robot.xml"))}, MAP, ("w.yaml", "robot.model", "MJCF")),
    "robot model not MJCF": ({**WORLD_OK, "robot.xml": "<html><body/></html>\n", "w.yaml": _doc(
        _set("robot.model", "robot.xml"))}, MAP, ("w.yaml", "robot.model", "<mujoco>")),
    "robot model binary": ({**WORLD_OK, "robot.xml": bytes(range(256)), "w.yaml": _doc(
        _set("robot.model", "robot.xml"))}, MAP, ("w.yaml", "robot.model")),
    # YAML structure
    "alias bomb": ({"w.yaml": BOMB}, MAP, ("w.yaml", "anchors")),
    "alias only": ({"w.yaml": DUP.replace("name: dup\n", "").replace(
        "home: {xy: [3.0, 3.0], yaw_deg: 90}", "home: {xy: &p [3.0, 3.0], yaw_deg: 90}")},
        MAP, ("w.yaml", "line 97")),
    "duplicate key": ({"w.yaml": DUP}, MAP, ("w.yaml", "line 9", "'name' repeats")),
    "map duplicate key": ({**LOCALIZE_OK, "m.yaml": "gauge: [l1, l2]\ngauge: [l1, l3]\n"},
                          _localize(), ("m.yaml", "line 2", "repeats")),
    "spec duplicate key": ({"s.yaml": dump_yaml(SPEC) + "name: again\n"},
                           ["sweep", "IN/s.yaml", "--out", "OUT/sw"], ("s.yaml", "repeats")),
    "deep nesting": ({"w.yaml": "name: " + "[" * 500 + "]" * 500 + "\n"}, MAP,
                     ("w.yaml", "nested")),
    # layout rules
    "reflector in a station footprint": _world_case(_add_reflector([3.352, 3.8559]),
                                                    "reflectors[9]", "footprint"),
    "two map reflectors at one point": ({**LOCALIZE_OK, "m.yaml": _map_with(
        _set("reflectors.3.optimized", BASE_DOC["reflectors"][2]["xy"]))}, _localize(),
        ("m.yaml", "reflectors[3].optimized", "l3")),
    # scan JSON
    "bare NaN in scan": ({**LOCALIZE_OK, "s.json": json.dumps(_scan_doc()).replace(
        "100.0", "NaN", 1)}, _localize(), ("s.json", "NaN")),
    "Infinity in scan": ({**LOCALIZE_OK, "s.json": json.dumps(_scan_doc()).replace(
        "5.0", "Infinity", 1)}, _localize(), ("s.json", "Infinity")),
    "scan flags not booleans": ({**LOCALIZE_OK, "s.json": _scan_with(
        _set("scanners.0.flag", [1] * 8))}, _localize(), ("s.json", "scanners[0].flag")),
    "scan unknown key": ({**LOCALIZE_OK, "s.json": _scan_with(
        _set("scanners.0.rangez", []))}, _localize(), ("s.json", "scanners[0].rangez")),
    # results database
    "corrupt results database": ({"sw/results.sqlite": b"SQLite format 3\x00" + b"\x13" * 5000},
                                 ["sweep-report", "IN/sw", "--no-plots"],
                                 ("results.sqlite", "database")),
    "results database of no sweep": ({"sw/results.sqlite": "SQLITE"},
                                     ["sweep-report", "IN/sw"], ("results.sqlite",)),
    # command-line values
    "negative seed": (WORLD_OK, [*MAP, "--seed", "-1"], ("--seed", "non-negative")),
    "seed not a number": (WORLD_OK, [*MAP, "--seed", "one"], ("--seed",)),
    "map --out an existing directory": ({**WORLD_OK, "d/keep": ""},
                                        ["map", "--world", "IN/w.yaml", "--out", "IN/d"],
                                        ("--out", "directory")),
    "scan --out an existing directory": ({**WORLD_OK, "d/keep": ""},
                                         ["scan", "--world", "IN/w.yaml", "--x", "3", "--y", "3",
                                          "--out", "IN/d"], ("--out", "directory")),
    "localize --out an existing directory": ({**LOCALIZE_OK, "d/keep": ""}, _localize("IN/d"),
                                             ("--out", "directory")),
    "map --out read-only place": (WORLD_OK, ["map", "--world", "IN/w.yaml", "--out",
                                             "/proc/twin_m.yaml"], ("--out", "writable")),
    "run --out read-only place": ({**LOCALIZE_OK}, ["run", "--world", "IN/w.yaml", "--map",
                                                    "IN/m.yaml", "--out", "/proc/twin/run"],
                                  ("--out", "writable")),
    "run --out a file": ({**LOCALIZE_OK, "f": "x"}, ["run", "--world", "IN/w.yaml", "--map",
                                                     "IN/m.yaml", "--out", "IN/f"],
                         ("--out", "a file is in the way")),
    "--samples above R2000": (LOCALIZE_OK, _run("--samples", "30000"), ("--samples", "25200")),
    "--samples below R2000": (LOCALIZE_OK, _run("--samples", "8"), ("--samples", "72")),
    "--samples x rate above R2000": (LOCALIZE_OK, _run("--samples", "25200"),
                                     ("--samples", "252000")),
    "--scan-rate above R2000": (LOCALIZE_OK, _run("--scan-rate", "100"), ("--scan-rate", "50")),
    "--scan-rate nan": (LOCALIZE_OK, _run("--scan-rate", "nan"), ("--scan-rate", "finite")),
    "--stations S1,S1": (LOCALIZE_OK, _run("--stations", "S1,S1"), ("--stations", "S1", "twice")),
    "--stations unknown": (LOCALIZE_OK, _run("--stations", "S1,S99"), ("--stations", "S99")),
    "sweep --out a file": ({"s.yaml": dump_yaml(SPEC), "f": "x"},
                           ["sweep", "IN/s.yaml", "--out", "IN/f"], ("--out", "file")),
    "sweep --out with a corrupt database": (
        {"s.yaml": dump_yaml(SPEC), "sw/results.sqlite": bytes(range(256)) * 20},
        ["sweep", "IN/s.yaml", "--out", "IN/sw"], ("results.sqlite", "database")),
    "scan --x 1e300": (WORLD_OK, ["scan", "--world", "IN/w.yaml", "--x", "1e300", "--y", "3",
                                  "--out", "OUT/s.json"], ("--x",)),
}


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(root.rglob("*"))}


@pytest.mark.parametrize("name", list(CASES))
def test_malformed_input_is_one_line_exit_2(name: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    check_case(CASES[name], tmp_path, capsys)


def check_case(case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Write the case's files under tmp_path/in, run it: exit 2, one line with its words,
    nothing written."""
    files, argv, words = case
    src, out = tmp_path / "in", tmp_path / "out"
    for rel, content in files.items():
        p = src / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
    before = _snapshot(tmp_path)
    args = [a.replace("IN", str(src)).replace("OUT", str(out)) for a in argv]
    capsys.readouterr()
    try:
        rc = main(args)
    except SystemExit as exc:  # argparse usage errors
        rc = exc.code  # type: ignore[assignment]
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    # one line; a YAML syntax error adds the line at fault with a caret (issue 31)
    assert len(lines) == 1 or (len(lines) == 3 and lines[1].lstrip()[0].isdigit()
                               and lines[2].rstrip().endswith("^")), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert _snapshot(tmp_path) == before  # nothing written, no empty folder
    assert not out.exists()


def test_a_rejected_run_leaves_no_folder(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    """The output folder of `twin run` is made only after the checks: a bad map file (read
    after the world) leaves no empty OUT behind."""
    (tmp_path / "w.yaml").write_text(_doc(lambda d: None))
    (tmp_path / "m.yaml").write_text("gauge: [l1\n")
    out = tmp_path / "nested" / "run"
    assert main(["run", "--world", str(tmp_path / "w.yaml"), "--map", str(tmp_path / "m.yaml"),
                 "--out", str(out)]) == 2
    assert "m.yaml" in capsys.readouterr().err
    assert not (tmp_path / "nested").exists()


@pytest.mark.skipif(os.name != "posix", reason="sqlite file locking differs")
def test_store_check_accepts_a_real_store(tmp_path: Path) -> None:
    """The corrupt-database check must not reject a store the sweep wrote (a test that can
    fail: a too strict check would)."""
    from twin.sweep.store import ResultStore

    with ResultStore.create_or_resume(tmp_path, "abc", {"spec_canonical": "{}"}):
        pass
    with ResultStore.open_existing(tmp_path) as st:
        assert st.meta()["spec_digest"] == "abc"
    con = sqlite3.connect(str(tmp_path / "results.sqlite"))
    con.execute("DROP TABLE rows")
    con.commit()
    con.close()
    from twin.errors import InputError

    with pytest.raises(InputError, match="meta.format"):
        ResultStore.open_existing(tmp_path)
