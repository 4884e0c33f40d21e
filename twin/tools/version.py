"""The code version of this installation: the package version and a digest of its sources.

``twin --version`` prints both; a mission checkpoint records them and is resumed only by the
very code that wrote it (:mod:`twin.mission.checkpoint`): a checkpoint holds the private state
of many classes, and another version of them may read it wrongly without a word.
"""

from __future__ import annotations

import functools
import hashlib
from importlib import metadata
from pathlib import Path

import twin


def package_version() -> str:
    """The installed distribution's version (``pyproject.toml``), ``unknown`` if not installed."""
    try:
        return metadata.version("twin")
    except metadata.PackageNotFoundError:
        return "unknown"


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 (first 16 hex digits) over the path and bytes of every ``twin/**/*.py``."""
    root = Path(twin.__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def version_text() -> str:
    return f"twin {package_version()} (sources {source_digest()})"
