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


class RunFailed(Exception):
    """A run that started and then failed (a mission that stopped early): the CLI prints
    ``str(err)`` as one line and exits with ``exit_code`` (1; 130 when interrupted). What the
    run had is written by then (see ``twin.experiment.mission.mission_report``)."""

    def __init__(self, message: str, exit_code: int = 1) -> None:
        super().__init__(message)
        self.exit_code = exit_code
