"""Property-based fuzzing of the input readers (world, map, scan, sweep spec): any input
either loads or raises the project's one-line :class:`~twin.errors.InputError`, never
another exception (issue 16, item 4).

Inputs are valid documents with one or two keys replaced by arbitrary values (numbers huge,
NaN, negative; strings; lists; mappings), keys deleted, or arbitrary bytes/text. Bounded
``max_examples`` and no deadline keep each reader to about a second.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import PAPER_WORLD, ROOT

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from twin.errors import InputError  # noqa: E402
from twin.sweep.spec import load_spec  # noqa: E402
from twin.tools.mapfile import load_map_file  # noqa: E402
from twin.tools.scanfile import read_scans  # noqa: E402
from twin.tools.validate import dump_yaml  # noqa: E402
from twin.world import load_world  # noqa: E402

WORLD: dict[str, Any] = yaml.safe_load(PAPER_WORLD.read_text())
WORLD["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
WORLD["scanners"] = {"scanner_rear_right": {"enabled": False, "range_sigma_m": 0.01}}
WORLD["faults"] = [
    {"kind": "reflector_moved", "reflector": "l4", "xy": [7.1, 8.3], "at": {"station": "S2"}},
    {"kind": "scanner_degraded", "scanner": "scanner_front_left", "range_sigma_m": 0.05,
     "dropout": 0.5, "at": {"time_s": 40}, "until": {"station": "S4"}},
    {"kind": "spurious_targets", "xy": [[0.3, 1.0]], "at": {"time_s": 50}},
    {"kind": "kidnap", "dxy_m": [0.4, -0.2], "dyaw_deg": 5, "at": {"time_s": 70}},
]
MAP: dict[str, Any] = {
    "gauge": ["l1", "l2"],
    "solver": {"iterations": 3, "rms_m": 0.005, "method": "lm", "loss": "linear"},
    "reflectors": [{"id": r["id"], "diameter_m": 0.08, "initial": list(r["xy"]),
                    "optimized": list(r["xy"]), "cov": [[1e-4, 0.0], [0.0, 1e-4]]}
                   for r in WORLD["reflectors"]],
    "measurements": [{"a": "l1", "b": "l3", "distance_m": 6.35, "sigma_m": 0.01},
                     {"a": "l2", "b": "l3", "distance_m": 3.77, "sigma_m": 0.01,
                      "blunder": True}],
}
SCAN: dict[str, Any] = {"scanners": [{
    "name": "scanner_front_left", "pose_world": [1.0, 2.0, 0.5], "t_s": 0.0,
    "angles_rad": [-3.0, -1.0, 1.0, 3.0], "ranges_m": [5.0, None, 2.5, 7.0],
    "intensity": [100.0, None, 2000.0, 300.0], "flag": [False, False, True, False],
    "self_hit": [False, False, False, False]}]}
SPEC: dict[str, Any] = {
    "name": "fuzz", "base_world": str(PAPER_WORLD), "mode": "static", "map_source": "truth",
    "seeds": [0, 1], "sampling": {"kind": "grid"},
    "params": {"layouts": [{"name": "paper"},
                           {"name": "plus", "add": [{"id": "g1", "xy": [3.05, 11.57]}],
                            "remove": ["l5"]}],
               "scanner_samples": [720, 3600], "reflector_diameter_m": 0.08,
               "station_order": ["world", "reversed"]},
}

SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["l1", "U1", "S1", "straight", "arc", "left", "gauge", "box", "grid",
                     "random", "static", "lm", "linear", "world", "reversed"]),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=8)
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path of a document (mapping keys and list indices)."""
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


def _mutated(base: dict[str, Any]) -> st.SearchStrategy[dict[str, Any]]:
    paths = _paths(base)

    @st.composite
    def build(draw: st.DrawFn) -> dict[str, Any]:
        doc = copy.deepcopy(base)
        for _ in range(draw(st.integers(1, 2))):
            path = draw(st.sampled_from(paths))
            node: Any = doc
            try:
                for k in path[:-1]:
                    node = node[k]
                if draw(st.booleans()) and isinstance(node, dict):
                    node.pop(path[-1], None)
                else:
                    node[path[-1]] = draw(VALUES)
            except (KeyError, IndexError, TypeError):
                continue  # an earlier mutation removed the path
        return doc
    return build()


def _check(reader: Callable[[Path], Any], path: Path) -> None:
    try:
        reader(path)
    except InputError as err:
        assert "\n" not in str(err)


def _write_yaml(path: Path, doc: Any) -> Path:
    path.write_text(dump_yaml(doc, sort_keys=False))
    return path


@SETTINGS
@given(doc=_mutated(WORLD))
def test_world_reader(tmp_path: Path, doc: dict[str, Any]) -> None:
    _check(load_world, _write_yaml(tmp_path / "w.yaml", doc))


@SETTINGS
@given(doc=_mutated(MAP))
def test_map_reader(tmp_path: Path, doc: dict[str, Any]) -> None:
    _check(load_map_file, _write_yaml(tmp_path / "m.yaml", doc))


@SETTINGS
@given(doc=_mutated(SCAN))
def test_scan_reader(tmp_path: Path, doc: dict[str, Any]) -> None:
    p = tmp_path / "s.json"
    p.write_text(json.dumps(doc))  # NaN/Infinity floats become bare NaN tokens: rejected
    _check(read_scans, p)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(doc=_mutated(SPEC))
def test_spec_reader(tmp_path: Path, doc: dict[str, Any]) -> None:
    _check(load_spec, _write_yaml(tmp_path / "spec.yaml", doc))


@SETTINGS
@given(data=st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode)))
def test_any_bytes(tmp_path: Path, data: bytes) -> None:
    for name, reader in (("w.yaml", load_world), ("m.yaml", load_map_file),
                         ("s.json", read_scans), ("spec.yaml", load_spec)):
        p = tmp_path / name
        p.write_bytes(data)
        _check(reader, p)


def test_the_valid_documents_load(tmp_path: Path) -> None:
    """The bases of the fuzzing load (else every mutation would fail the same early way)."""
    load_world(_write_yaml(tmp_path / "w.yaml", WORLD))
    assert len(load_map_file(_write_yaml(tmp_path / "m.yaml", MAP)).ids) == 9
    (tmp_path / "s.json").write_text(json.dumps(SCAN))
    assert read_scans(tmp_path / "s.json")[0].flag.sum() == 1
    assert len(load_spec(_write_yaml(tmp_path / "spec.yaml", SPEC)).layouts) == 2
