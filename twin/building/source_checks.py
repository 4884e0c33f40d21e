"""Checks of an imported drawing before and after its entities are read (issue 32): the file
exists and fits the size budget, an IFC (STEP) file is whole, and the plan it makes fits the
site limit, so a cut file or a drawing in the wrong units is refused by name instead of giving
a wrong building, or a plan whose grids would exhaust memory."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from twin.building.model import Wall
from twin.errors import InputError
from twin.world.loader import MAX_PLAN_M

#: Largest IFC or DXF file read (bytes). Assumption: a one-storey house is a few MB (the
#: FZK-Haus, 2.6 MB, is a whole two-storey house with furniture); 256 MB is a large office
#: building's model. ifcopenshell and ezdxf hold the whole file in memory, several times over.
MAX_IMPORT_BYTES = 256 * 1024 * 1024
#: How far from the end a STEP file's closing ``END-ISO-10303-21;`` is looked for (bytes):
#: it is the last statement, followed at most by white space or a comment line.
_TAIL_BYTES = 4096


def check_import_file(path: str | Path, option: str) -> Path:
    """An existing regular file within MAX_IMPORT_BYTES (a symlink loop, a directory or a
    device is refused by name)."""
    p = Path(path)
    try:
        st = p.stat()
        if not p.is_file():
            raise InputError(str(p), "<file>", f"a regular {option[2:].upper()} file")
    except OSError as exc:
        raise InputError(str(p), "<file>", f"a readable {option[2:].upper()} file "
                         f"({exc.strerror})") from None
    except ValueError as exc:  # an embedded NUL in the path
        raise InputError(str(p), "<file>", f"a valid path ({exc})") from None
    if st.st_size > MAX_IMPORT_BYTES:
        raise InputError(str(p), "<file>", f"a file of at most {MAX_IMPORT_BYTES} bytes (this "
                         f"one has {st.st_size})")
    return p


def check_step_complete(path: Path) -> None:
    """An IFC (STEP, ISO 10303-21) file that starts with its header and ends with
    ``ENDSEC;`` and ``END-ISO-10303-21;``: a file cut short (a failed download or copy) would
    otherwise import the walls before the cut without a word."""
    src = str(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
            size = fh.seek(0, 2)
            fh.seek(max(0, size - _TAIL_BYTES))
            tail = fh.read()
    except OSError as exc:
        raise InputError(src, "<file>", f"a readable IFC file ({exc.strerror})") from None
    if not head.lstrip().upper().startswith(b"ISO-10303-21;"):
        raise InputError(src, "<file>", "an IFC (STEP) file starting with ISO-10303-21;")
    end = tail.upper().rfind(b"END-ISO-10303-21;")
    if end < 0 or b"ENDSEC;" not in tail[:end].upper() or tail[end + 17:].strip(b" \t\r\n"):
        raise InputError(src, "<file>", "a complete IFC file (it does not end with ENDSEC; "
                         "and END-ISO-10303-21;: the file is cut short, e.g. a failed "
                         "download or copy)")


def check_extent(src: str, walls: Sequence[Wall],
                 reflectors: Sequence[tuple[str, float, float, float]], hint: str = "") -> None:
    """The walls and reflectors span at most MAX_PLAN_M in x and y (the world loader's plan
    limit, checked here before any plan grid is made); ``hint`` says what may be wrong."""
    xs: list[float] = []
    ys: list[float] = []
    for w in walls:
        if w.center is not None:
            xs += [w.center[0] - w.radius_m, w.center[0] + w.radius_m]
            ys += [w.center[1] - w.radius_m, w.center[1] + w.radius_m]
        else:
            xs += [w.start[0], w.end[0]]
            ys += [w.start[1], w.end[1]]
    xs += [r[1] for r in reflectors]
    ys += [r[2] for r in reflectors]
    if not xs:
        return
    span = (max(xs) - min(xs), max(ys) - min(ys))
    if not max(span) <= MAX_PLAN_M:  # also NaN
        raise InputError(src, "<plan>", f"a plan of at most {MAX_PLAN_M:g} m a side (this one "
                         f"spans {span[0]:.4g} x {span[1]:.4g} m{hint})")
