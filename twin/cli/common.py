"""Argument helpers shared by the sub-commands: the world, seeds, output paths, station lists.

Every check runs before anything is written; :func:`output_dir` removes a directory it made
when the command then fails on bad input, so a failed run leaves no empty folder behind.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from twin.errors import InputError
from twin.world import World, load_world


def add_world(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", required=True,
                   help="world YAML file (e.g. worlds/paper_workshop.yaml)")


def world_from(args: argparse.Namespace) -> World:
    return load_world(args.world)


def seed(text: str) -> int:
    """argparse type of ``--seed``: a non-negative integer (numpy's generators need one)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a non-negative integer seed, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"a non-negative integer seed, got {v}")
    return v


def _writable_parent(path: Path, option: str) -> None:
    """The nearest existing ancestor of ``path`` is a writable directory."""
    anc = path.absolute().parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise InputError(option, str(path), f"a path under a directory ({anc} is a file)")
    _probe(anc, option, path)


def _probe(directory: Path, option: str, path: Path) -> None:
    """Create (and drop) a temporary file in ``directory``: the only test of writability that
    also holds for root and read-only file systems."""
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        raise InputError(option, str(path), f"a writable place ({directory}: "
                         f"{exc.strerror})") from None


def check_out_file(path: str | Path, option: str = "--out", *,
                   parent_must_exist: bool = False) -> Path:
    """An output file path: not a directory, in a writable place."""
    p = Path(path)
    if p.is_dir():
        raise InputError(option, str(p), "a file name (this is an existing directory)")
    if parent_must_exist and not p.absolute().parent.is_dir():
        raise InputError(option, str(p), f"a path in an existing directory ({p.parent})")
    _writable_parent(p, option)
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(option, str(p), "a writable file (it is read-only)")
    return p


def check_out_dir(path: str | Path, option: str = "--out") -> Path:
    """An output directory path: not an existing file, in a writable place."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(option, str(p), "a directory (a file is in the way)")
    if p.is_dir():
        _probe(p, option, p)
    else:
        _writable_parent(p, option)
    return p


@contextlib.contextmanager
def output_dir(path: Path) -> Iterator[Path]:
    """Create ``path`` (checked by :func:`check_out_dir`); on an InputError inside, remove it
    again if this call created it, so a rejected run leaves nothing behind."""
    existed = path.exists()
    path.mkdir(parents=True, exist_ok=True)
    try:
        yield path
    except InputError:
        if not existed:
            shutil.rmtree(path, ignore_errors=True)
        raise


def station_list(world: World, text: str | None, option: str = "--stations"
                 ) -> tuple[str, ...] | None:
    """Comma-separated station ids of the world, each at most once (None: the world's order)."""
    if not text:
        return None
    known = [s.id for s in world.stations]
    out: list[str] = []
    for t in (t.strip() for t in text.split(",")):
        if not t:
            continue
        if t not in known:
            raise InputError(option, t, f"a station id of the world ({', '.join(known)})")
        if t in out:
            raise InputError(option, t, "each station at most once (it is listed twice)")
        out.append(t)
    if not out:
        raise InputError(option, text, "at least one station id")
    return tuple(out)


def parse_printed(world: World, text: str) -> list[str]:
    """``none`` | ``all`` | comma-separated station ids (their units) or unit ids."""
    if text == "none":
        return []
    if text == "all":
        return [u.id for u in world.units]
    out = []
    by_station = {s.id: s.unit for s in world.stations}
    units = {u.id for u in world.units}
    for tok in (t.strip() for t in text.split(",")):
        if tok in by_station:
            unit = by_station[tok]
        elif tok in units:
            unit = tok
        else:
            raise InputError("--printed", tok, "none, all, or station/unit ids of the world "
                             f"(e.g. {', '.join(list(by_station)[:3])})")
        if unit not in out:
            out.append(unit)
    return out
