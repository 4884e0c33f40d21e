"""The ``twin`` argument parser's manners: usage errors in one line (exit 2) with a
"did you mean" for a misspelt sub-command or option."""

from __future__ import annotations

import argparse
import difflib
import re
from collections.abc import Sequence
from typing import NoReturn


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit 2), like every
    other input error of the CLI (``twin --help`` still prints the full usage)."""

    argv: Sequence[str] = ()  # the command line being parsed (for "did you mean")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}{suggestion(self, message)} "
                  "(see --help)\n")


def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            return dict(a.choices)
    return {}


def suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    """``; did you mean X?`` for a misspelt sub-command or option (difflib's closest match
    at its default cutoff, 0.6), else the empty string. Options are looked for on the command
    line itself: argparse may complain first of a required option the typo was meant to be."""
    argv = list(getattr(parser, "argv", ()))
    m = re.search(r"invalid choice: '([^']*)'", message)
    if m:
        pool = list(subparsers(parser))
        bad = [m.group(1)]
    else:
        subs = subparsers(parser)
        chosen = next((subs[t] for t in argv if t in subs), parser)
        pool = [o for a in chosen._actions for o in a.option_strings]
        opts = [t.split("=", 1)[0] for t in argv if t.startswith("-") and len(t) > 1
                and not t[1:2].isdigit()]
        bad = [t for t in opts if not any(o.startswith(t) for o in pool)]
    hits = [(b, c[0]) for b in bad if (c := difflib.get_close_matches(b, pool, n=1))]
    if len(hits) == 1:
        return f"; did you mean {hits[0][1]}?"
    return f"; did you mean {', '.join(f'{c} (for {b})' for b, c in hits)}?" if hits else ""
