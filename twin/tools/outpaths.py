"""Output paths checked before anything is written: a file or a directory in a writable place."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from twin.errors import InputError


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


