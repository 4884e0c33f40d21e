"""User-facing input errors: one line naming the file, the key and what was expected."""

from __future__ import annotations


class InputError(Exception):
    """Bad user input (world, map, spec, scan file, CLI value).

    The CLI prints ``str(err)`` as a single line and exits with code 2.
    """

    def __init__(self, source: str, key: str, expected: str) -> None:
        self.source = source
        self.key = key
        self.expected = expected
        super().__init__(f"{source}: {key}: {expected}")
