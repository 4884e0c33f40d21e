"""Mission checkpoints (issue 16, item 3; issue 32, item 1): the whole running mission after
each finished station, as data that cannot run code.

A checkpoint is :class:`MissionRun` written by :mod:`twin.tools.statefile` (the graph as JSON,
its arrays as ``.npy`` members, MjModel/MjData as MuJoCo's own binary state) into one zip file:
the simulation with its models and data whole (the walls' layers and offsets live in the model,
the physics state and warm start in the data), the wall and fault-schedule bookkeeping, the
plant's random generators and clock, the estimator, the recent scans, the trajectories and the
report rows so far. Resuming from it continues the same run bit for bit (tested: the same
``stations.csv`` as a run never stopped). Observers (video, ROS bag) and hooks are not in it:
a resumed mission runs without recorders.

Reading never unpickles and never calls anything the file names; it refuses, as one line
(:class:`~twin.errors.InputError`): a file of another format or of another code version (the
package version and source digest that wrote it must be this installation's: the file holds
private state of many classes), a file or member beyond the size budget, any malformed member.
Written atomically (temporary file, then rename), deflated (level 1: the MjData arenas are
mostly zeros).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.landmarks import LandmarkMap
from twin.errors import InputError
from twin.mission.closed_loop import ClosedLoop
from twin.mission.config import MissionConfig
from twin.mission.drive import Driver
from twin.mission.faults import MissionFaults
from twin.mission.plant import Plant
from twin.mission.printer import Printer
from twin.mission.results import StationResult
from twin.robot.monitor import MissionMonitor
from twin.tools.statefile import Decoder, Encoder, StateError
from twin.tools.version import package_version, source_digest
from twin.world.schema import Station, World

CHECKPOINT_NAME = "checkpoint.zip"
LEGACY_NAMES = ("checkpoint.pkl.z",)  # the pickle checkpoints before issue 32: never read
FORMAT = "twin-mission-checkpoint"
FORMAT_VERSION = 2
_DOC = "state.json"
#: Largest checkpoint read, file and uncompressed members (bytes). Assumption: 15x the 35 MB a
#: full paper mission's state takes; anything larger is not one of ours.
MAX_CHECKPOINT_BYTES = 512 * 1024 * 1024


@dataclass
class MissionRun:
    """Everything a mission holds between two stations."""

    world: World
    landmarks: LandmarkMap
    config: MissionConfig
    seed: int
    map_name: str
    plant: Plant
    loop: ClosedLoop
    driver: Driver
    printer: Printer
    faults: MissionFaults | None
    monitor: MissionMonitor
    stations: list[Station]
    results: list[StationResult] = field(default_factory=list)
    wall_s: float = 0.0  # wall time spent before the last resume

    @property
    def next_station(self) -> str:
        n = len(self.results)
        return self.stations[n].id if n < len(self.stations) else ""


_FIELD_TYPES: dict[str, Any] = {
    "world": World, "landmarks": LandmarkMap, "config": MissionConfig, "seed": int,
    "map_name": str, "plant": Plant, "loop": ClosedLoop, "driver": Driver, "printer": Printer,
    "faults": (MissionFaults, type(None)), "monitor": MissionMonitor, "stations": list,
    "results": list, "wall_s": float}


def _header() -> dict[str, Any]:
    return {"format": FORMAT, "format_version": FORMAT_VERSION,
            "twin_version": package_version(), "sources": source_digest()}


def save_checkpoint(run: MissionRun, out_dir: Path) -> Path:
    """Write ``out_dir/checkpoint.zip`` atomically; returns its path."""
    path = Path(out_dir) / CHECKPOINT_NAME
    tmp = path.with_name(path.name + ".tmp")
    enc = Encoder()
    doc = {**_header(), "root": enc.encode(run)}
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            zf.writestr(_DOC, json.dumps(doc))
            for key, arr in enc.arrays.items():
                with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                    np.lib.format.write_array(fh, np.ascontiguousarray(arr),
                                              allow_pickle=False)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(out_dir: str | Path, option: str = "--resume") -> MissionRun:
    """The mission checkpoint in ``out_dir``; an InputError when there is none, it is not
    one of ours, or another version of twin wrote it. Runs no code the file names."""
    d = Path(out_dir)
    path = d / CHECKPOINT_NAME
    if not path.is_file():
        legacy = [n for n in LEGACY_NAMES if (d / n).exists()]
        if legacy:
            raise InputError(str(d / legacy[0]), "<file>", "a checkpoint of this version of "
                             "twin (this is the pickle format of an older one, never read: it "
                             "could run code; start the run again)")
        raise InputError(option, str(out_dir), f"a mission output directory with a "
                         f"{CHECKPOINT_NAME} (a failed or interrupted run)")
    src = str(path)
    try:
        doc, arrays = _read(path)
        _check_header(src, doc)
        run = Decoder(arrays).decode(doc.get("root"))
    except InputError:
        raise
    except Exception as exc:  # malformed in any way (no code the file names has run)
        raise InputError(src, "<file>", f"a readable mission checkpoint ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0][:200] if str(exc) else 'malformed'})"
                         ) from None
    _check_run(src, run)
    return run


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The JSON document and the arrays of a checkpoint file, within the size budget."""
    size = path.stat().st_size
    if size > MAX_CHECKPOINT_BYTES:
        raise InputError(str(path), "<file>", f"a checkpoint of at most {MAX_CHECKPOINT_BYTES} "
                         f"bytes (this one has {size})")
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        total = sum(i.file_size for i in infos)
        if total > MAX_CHECKPOINT_BYTES:
            raise InputError(str(path), "<file>", f"a checkpoint of at most "
                             f"{MAX_CHECKPOINT_BYTES} bytes uncompressed (its members "
                             f"declare {total})")
        names = {i.filename: i for i in infos}
        if _DOC not in names:
            raise StateError(f"a {_DOC} member")
        doc = json.loads(zf.read(_DOC).decode("utf-8"))
        if not isinstance(doc, dict):
            raise StateError(f"a mapping in {_DOC}")
        arrays = {}
        for name, info in names.items():
            if name == _DOC:
                continue
            if not name.endswith(".npy") or "/" in name:
                raise StateError(f"only {_DOC} and .npy members, got {name[:60]!r}")
            with zf.open(info) as fh:
                arrays[name[:-4]] = _read_npy(fh, info.file_size)
    return doc, arrays


def _read_npy(fh: Any, member_bytes: int) -> np.ndarray:
    """One ``.npy`` member: the header's dtype must hold no objects and its shape must fit the
    member's size, checked before anything is allocated."""
    major, _ = np.lib.format.read_magic(fh)
    read_header = (np.lib.format.read_array_header_1_0 if major == 1
                   else np.lib.format.read_array_header_2_0)
    shape, fortran, dtype = read_header(fh)
    if dtype.hasobject:
        raise StateError("arrays without Python objects")
    n = int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
    if n > member_bytes:
        raise StateError(f"an array that fits its member ({n} bytes declared in "
                         f"{member_bytes})")
    data = fh.read(n)
    if len(data) != n:
        raise StateError("a whole array (the member is cut short)")
    arr = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    return arr.copy()  # writable, owning its memory, like the arrays that were saved


def _check_header(src: str, doc: dict[str, Any]) -> None:
    if doc.get("format") != FORMAT or doc.get("format_version") != FORMAT_VERSION:
        raise InputError(src, "format", f"{FORMAT} version {FORMAT_VERSION}, got "
                         f"{str(doc.get('format'))[:60]!r} version "
                         f"{str(doc.get('format_version'))[:20]}")
    mine = _header()
    theirs = (str(doc.get("twin_version"))[:40], str(doc.get("sources"))[:40])
    if theirs != (mine["twin_version"], mine["sources"]):
        raise InputError(src, "sources", f"a checkpoint written by this version of twin "
                         f"({mine['twin_version']}, sources {mine['sources']}); this one is "
                         f"from {theirs[0]}, sources {theirs[1]}: start the run again")


def _check_run(src: str, run: Any) -> None:
    if not isinstance(run, MissionRun):
        raise InputError(src, "root", "a MissionRun")
    for f in fields(MissionRun):
        v = getattr(run, f.name, None)
        if not isinstance(v, _FIELD_TYPES[f.name]) or isinstance(v, bool):
            raise InputError(src, f"root.{f.name}", f"a {f.type}, got {type(v).__name__}")
    if not all(isinstance(s, Station) for s in run.stations) or \
            not all(isinstance(r, StationResult) for r in run.results) or \
            len(run.results) > len(run.stations):
        raise InputError(src, "root.stations", "the stations and their results so far")


def remove_checkpoint(out_dir: Path) -> None:
    (Path(out_dir) / CHECKPOINT_NAME).unlink(missing_ok=True)
