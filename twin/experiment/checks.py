"""Checks of a command's world-dependent options (stations, cameras, stills) before a run."""

from __future__ import annotations

from pathlib import Path

from twin.errors import InputError
from twin.world import World


def station_list(world: World, text: str | None, option: str = "--stations"
                 ) -> tuple[str, ...] | None:
    """Comma-separated station ids of the world, each at most once (None: the option was not
    given, the world's order). An empty list (``''``, ``',,,'``) is an error."""
    if text is None:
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


#: Cameras every view model has (twin/sim/builder.py adds site_top and site_overview).
BUILTIN_CAMERAS = ("top", "perspective", "follow", "site_top", "site_overview")


def model_cameras(world: World) -> list[str]:
    """Camera names a render may use: the built-in ones and those of the robot's MJCF files."""
    from xml.etree import ElementTree

    names = list(BUILTIN_CAMERAS)
    model = Path(world.robot.model)
    for f in (model, model.with_name("scene.xml")):
        try:
            names += [c.get("name", "") for c in ElementTree.parse(f).iter("camera")]
        except (OSError, ElementTree.ParseError):
            continue  # the world loader has checked the model; scene.xml is optional here
    return [n for n in names if n]


def check_video_options(world: World, video: bool, camera: str, stills: str) -> list[str]:
    """``--camera`` and ``--stills`` checked before a mission starts (not after its first
    frame): the camera exists, stills are station ids of the world and need ``--video``."""
    ids = [t.strip() for t in stills.split(",") if t.strip()]
    if ids and not video:
        raise InputError("--stills", stills, "given with --video (a still is a frame of the "
                         "video recording)")
    if video:
        cams = model_cameras(world)
        if camera not in cams:
            raise InputError("--camera", camera, f"one of {', '.join(cams)}")
        if ids:
            station_list(world, stills, "--stills")
    return ids


