"""Property-based fuzzing of the file readers beyond YAML/JSON (issue 32, item 4): IFC, DXF,
ROS bags and mission checkpoints. Any input either reads or raises the one-line
:class:`~twin.errors.InputError`, never another exception, and never runs code.

Inputs are a small valid file of each kind with bytes cut, replaced or inserted (a truncated
download, a flipped bit, a crafted header); checkpoints also with their JSON document's nodes
replaced by arbitrary values. Bounded ``max_examples``, no deadline.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from test_fuzz_readers import VALUES, _paths  # noqa: E402

from twin.core.landmarks import LandmarkMap  # noqa: E402
from twin.errors import InputError  # noqa: E402
from twin.mission.checkpoint import CHECKPOINT_NAME, _header, load_checkpoint  # noqa: E402
from twin.tools.statefile import Encoder  # noqa: E402

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


@st.composite
def _damaged(draw: st.DrawFn, data: bytes) -> bytes:
    """``data`` cut short, or with one span replaced by random bytes, or with bytes inserted."""
    kind = draw(st.sampled_from(["cut", "replace", "insert"]))
    i = draw(st.integers(0, max(0, len(data) - 1)))
    if kind == "cut":
        return data[:i]
    junk = draw(st.binary(min_size=1, max_size=16))
    return data[:i] + junk + data[i + (len(junk) if kind == "replace" else 0):]


def _one_line(fn: Any, *args: Any) -> None:
    try:
        fn(*args)
    except InputError as err:
        assert "\n" not in str(err)


# -- DXF -----------------------------------------------------------------------------------
def _dxf_bytes() -> bytes:
    ezdxf = pytest.importorskip("ezdxf")
    import io

    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 6
    for name in ("WALLS", "DOORS", "REFLECTORS"):
        doc.layers.add(name)
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (5, 0), (5, 4)], dxfattribs={"layer": "WALLS",
                                                            "const_width": 0.2})
    msp.add_line((1, 0), (2, 0), dxfattribs={"layer": "DOORS"})
    msp.add_circle((3, 3), 0.04, dxfattribs={"layer": "REFLECTORS"})
    buf = io.StringIO()
    doc.write(buf)
    return buf.getvalue().encode()


DXF = _dxf_bytes() if pytest.importorskip("ezdxf") else b""


@SETTINGS
@given(data=_damaged(DXF))
def test_dxf_reader(tmp_path: Path, data: bytes) -> None:
    from twin.building.dxf import read_dxf

    p = tmp_path / "p.dxf"
    p.write_bytes(data)
    _one_line(read_dxf, p)


# -- IFC -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ifc_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    pytest.importorskip("ifcopenshell")
    from test_import_roundtrip import _write_ifc

    p = tmp_path_factory.mktemp("ifc") / "small.ifc"
    _write_ifc(p)
    return p.read_bytes()


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_ifc_reader(tmp_path: Path, ifc_bytes: bytes, data: st.DataObject) -> None:
    from twin.building.ifc import read_ifc

    p = tmp_path / "p.ifc"
    p.write_bytes(data.draw(_damaged(ifc_bytes)))
    _one_line(read_ifc, p)


# -- ROS bags --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def bag_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import StoragePlugin, Writer

    from twin.core.scan import Scan
    from twin.ros import messages as M

    d = tmp_path_factory.mktemp("bag") / "b"
    n = 16
    with Writer(d, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=M.TYPESTORE)
        for k in range(3):
            scan = Scan("laser", 0.1 * k, np.linspace(-3.0, 3.0, n), np.full(n, 4.0),
                        np.full(n, 900.0), np.zeros(n, bool), np.zeros(n, bool),
                        np.full(3, np.nan))
            msg = M.laser_scan(scan, 100_000_000 * k, 10.0, 0.1, 30.0)
            w.write(c, 100_000_000 * k, M.TYPESTORE.serialize_cdr(msg, c.msgtype))
    (f,) = sorted(d.glob("*.mcap"))
    return f.read_bytes()


def _read_bag(path: Path) -> None:
    from twin.ros.bagread import Bag, scan_from_msg

    with Bag(path) as bag:
        for _, _, msg in bag.messages(bag.topics_of("sensor_msgs/msg/LaserScan")):
            scan_from_msg(msg, 500.0)


def test_the_bag_base_reads(tmp_path: Path, bag_bytes: bytes) -> None:
    p = tmp_path / "b.mcap"
    p.write_bytes(bag_bytes)
    _read_bag(p)


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_bag_reader(tmp_path: Path, bag_bytes: bytes, data: st.DataObject) -> None:
    p = tmp_path / "b.mcap"
    p.write_bytes(data.draw(_damaged(bag_bytes)))
    _one_line(_read_bag, p)


# -- checkpoints ---------------------------------------------------------------------------
def _checkpoint_doc() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A header-valid checkpoint document (its root a twin object, not a MissionRun: the
    fuzzing exercises the reader and the decoder, which a real mission's size would slow)."""
    enc = Encoder()
    lm = LandmarkMap(("a", "b"), np.array([[0.0, 1.0], [2.0, 3.0]]), np.full(2, 0.08))
    root = enc.encode({"lm": lm, "again": lm, "rng": np.random.default_rng(1), "t": (1, "x")})
    return {**_header(), "root": root}, enc.arrays


def _write_checkpoint(d: Path, doc: Any, arrays: dict[str, np.ndarray]) -> Path:
    with zipfile.ZipFile(d / CHECKPOINT_NAME, "w") as zf:
        zf.writestr("state.json", json.dumps(doc))
        for k, a in arrays.items():
            with zf.open(f"{k}.npy", "w") as fh:
                np.lib.format.write_array(fh, a, allow_pickle=False)
    return d / CHECKPOINT_NAME


DOC, ARRAYS = _checkpoint_doc()
DOC_PATHS = _paths(DOC)


@SETTINGS
@given(path=st.sampled_from(DOC_PATHS), value=VALUES)
def test_checkpoint_documents(tmp_path: Path, path: tuple[Any, ...], value: Any) -> None:
    import copy

    doc = copy.deepcopy(DOC)
    node: Any = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    _write_checkpoint(tmp_path, doc, ARRAYS)
    with pytest.raises(InputError) as ei:  # never a MissionRun: always refused, one line
        load_checkpoint(tmp_path)
    assert "\n" not in str(ei.value)


@SETTINGS
@given(data=st.data())
def test_checkpoint_bytes(tmp_path: Path, data: st.DataObject) -> None:
    p = _write_checkpoint(tmp_path, DOC, ARRAYS)
    p.write_bytes(data.draw(_damaged(p.read_bytes())))
    with pytest.raises(InputError) as ei:
        load_checkpoint(tmp_path)
    assert "\n" not in str(ei.value)
