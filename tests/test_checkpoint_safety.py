"""Checkpoints cannot run code (issue 32, item 1): a crafted, foreign, old or malformed
checkpoint is one line and exit code 2, and nothing it names is called. The resume itself
(the same report as a run never stopped) is tests/test_mission_resume.py."""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from twin.cli.main import main
from twin.core.landmarks import LandmarkMap
from twin.errors import InputError
from twin.mission.checkpoint import CHECKPOINT_NAME, LEGACY_NAMES, _header, load_checkpoint
from twin.tools.statefile import Decoder, Encoder, StateError


class _Payload:
    """Unpickling this creates the marker directory: proof that code ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, ...]:
        return (os.mkdir, (str(self.marker),))


def _resume_fails_cleanly(d: Path, capsys: pytest.CaptureFixture[str]) -> str:
    before = sorted(p.name for p in d.iterdir())
    assert main(["run", "--resume", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert sorted(p.name for p in d.iterdir()) == before  # nothing written
    return err


def _zip(path: Path, doc: Any, arrays: dict[str, bytes] | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("state.json", json.dumps(doc))
        for name, data in (arrays or {}).items():
            zf.writestr(name, data)
    return path


def test_a_pickle_payload_never_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                     ) -> None:
    marker = tmp_path / "pwned"
    payload = pickle.dumps(_Payload(marker))
    assert not marker.exists()
    # the old format's file with its right magic header (what ran its payload on main)
    old = tmp_path / "old"
    old.mkdir()
    (old / LEGACY_NAMES[0]).write_bytes(b"twin-mission-checkpoint-1\n" + zlib.compress(payload))
    assert "pickle" in _resume_fails_cleanly(old, capsys)
    # the same bytes under the new name, and a raw pickle
    for i, data in enumerate((b"twin-mission-checkpoint-1\n" + zlib.compress(payload),
                              payload)):
        d = tmp_path / f"new{i}"
        d.mkdir()
        (d / CHECKPOINT_NAME).write_bytes(data)
        _resume_fails_cleanly(d, capsys)
    # a pickle inside an object-dtype .npy member of a well-formed checkpoint
    buf = io.BytesIO()
    np.save(buf, np.array([_Payload(marker)], dtype=object), allow_pickle=True)
    d = tmp_path / "npy"
    d.mkdir()
    _zip(d / CHECKPOINT_NAME, {**_header(), "root": {"t": "ndarray", "i": 0, "k": "a0"}},
         {"a0.npy": buf.getvalue()})
    assert "Python objects" in _resume_fails_cleanly(d, capsys)
    assert not marker.exists()


@pytest.mark.parametrize("cls", ["os:system", "builtins:eval", "subprocess:Popen",
                                 "twin.cli.main:main", "twin.mission.checkpoint:zipfile",
                                 "twin.mission.checkpoint:Path", "twin.nope:X"])
def test_a_document_naming_anything_but_a_twin_class_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], cls: str) -> None:
    _zip(tmp_path / CHECKPOINT_NAME, {**_header(), "root": {
        "t": "object", "i": 0, "c": cls, "s": {"t": "dict", "i": 1, "k": ["x"], "v": ["ls"]}}})
    assert "class" in _resume_fails_cleanly(tmp_path, capsys)


def test_another_code_version_or_format_is_refused(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    doc = {**_header(), "sources": "0123456789abcdef", "root": None}
    _zip(tmp_path / CHECKPOINT_NAME, doc)
    err = _resume_fails_cleanly(tmp_path, capsys)
    assert "this version of twin" in err and "0123456789abcdef" in err
    _zip(tmp_path / CHECKPOINT_NAME, {**_header(), "format_version": 1, "root": None})
    assert "version 2" in _resume_fails_cleanly(tmp_path, capsys)
    _zip(tmp_path / CHECKPOINT_NAME, {**_header(), "root": None})  # right header, no run
    assert "MissionRun" in _resume_fails_cleanly(tmp_path, capsys)


def test_sizes_are_checked_before_anything_is_allocated(tmp_path: Path) -> None:
    """A member whose header declares a 8 TB array is refused from its header."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False,
                                               "shape": (10**12,)})
    _zip(tmp_path / CHECKPOINT_NAME, {**_header(), "root": None},
         {"a0.npy": buf.getvalue() + b"\0" * 64})
    with pytest.raises(InputError, match="fits its member"):
        load_checkpoint(tmp_path)


def test_the_state_format_keeps_shared_objects_cycles_and_random_streams() -> None:
    lm = LandmarkMap(("a", "b"), np.array([[0.0, 1.0], [2.0, 3.0]]), np.full(2, 0.08))
    rng = np.random.default_rng(7)
    rng.normal(size=3)
    cyc: list[Any] = []
    cyc.append(cyc)
    graph = {"lm": lm, "again": lm, "rng": rng, "cyc": cyc, "t": (1, 2.5, None, "x"),
             "s": {1, 2}, "p": Path("a/b"), "n": np.float64(0.1),
             "b": b"\x00\x01", 3: [np.arange(4, dtype=np.int32)]}
    enc = Encoder()
    doc = json.loads(json.dumps(enc.encode(graph)))
    out = Decoder(dict(enc.arrays)).decode(doc)
    assert out["lm"] is out["again"] and out["cyc"][0] is out["cyc"]
    np.testing.assert_array_equal(out["lm"].xy_m, lm.xy_m)
    assert out["lm"].ids == ("a", "b")
    # the generator continues the same stream, bit for bit (one process)
    np.testing.assert_array_equal(out["rng"].normal(size=5), rng.normal(size=5))
    assert out["t"] == (1, 2.5, None, "x") and out["s"] == {1, 2} and out["p"] == Path("a/b")
    assert type(out["n"]) is np.float64 and out["b"] == b"\x00\x01"
    assert out[3][0].dtype == np.int32
    # anything else is refused when saving (a bug of ours, found by the resume test)
    with pytest.raises(StateError):
        Encoder().encode({"f": os.getcwd.__class__})
