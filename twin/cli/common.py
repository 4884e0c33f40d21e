"""Argument helpers shared by the sub-commands: the world, seeds, output paths, station lists.

Every check runs before anything is written; :func:`output_dir` removes a directory it made
when the command then fails on bad input, so a failed run leaves no empty folder behind.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
from collections.abc import Iterator
from pathlib import Path

from twin.errors import InputError
from twin.experiment.checks import (
    BUILTIN_CAMERAS as BUILTIN_CAMERAS,
)
from twin.experiment.checks import (
    check_video_options as check_video_options,
)
from twin.experiment.checks import (
    model_cameras as model_cameras,
)
from twin.experiment.checks import (
    station_list as station_list,
)
from twin.tools.outpaths import check_out_dir as check_out_dir
from twin.tools.outpaths import check_out_file as check_out_file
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
