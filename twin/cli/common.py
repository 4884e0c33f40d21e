"""Argument helpers shared by the sub-commands."""

from __future__ import annotations

import argparse

from twin.errors import InputError
from twin.world import World, load_world


def add_world(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", required=True,
                   help="world YAML file (e.g. worlds/paper_workshop.yaml)")


def world_from(args: argparse.Namespace) -> World:
    return load_world(args.world)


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
            out.append(by_station[tok])
        elif tok in units:
            out.append(tok)
        else:
            raise InputError("--printed", tok, "none, all, or station/unit ids of the world "
                             f"(e.g. {', '.join(list(by_station)[:3])})")
    return out
