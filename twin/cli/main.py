"""``twin`` console script: dispatches to one module per sub-command.

Each sub-command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. Modules are imported lazily so ``twin --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import Any

import twin.experiment  # noqa: F401  (the jobs' headless GL backend, before mujoco loads)
from twin.cli.parser import OneLineParser, subparsers
from twin.errors import InputError, RunFailed
from twin.tools.threads import limit_blas_threads

COMMANDS: dict[str, str] = {
    "scan": "twin.cli.scan",
    "render": "twin.cli.render",
    "map": "twin.cli.map",
    "localize": "twin.cli.localize",
    "run": "twin.cli.run",
    "compare": "twin.cli.compare",
    "calibrate": "twin.cli.calibrate",
    "sweep": "twin.cli.sweep",
    "sweep-report": "twin.cli.sweep_report",
    "budget": "twin.cli.budget",
    "plan-layout": "twin.cli.plan_layout",
    "import": "twin.cli.importer",
    "replay": "twin.cli.replay",
    "regress": "twin.cli.regress",
}


def _available() -> dict[str, object]:
    mods: dict[str, object] = {}
    for name, modname in COMMANDS.items():
        try:
            mods[name] = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
    return mods


class _Version(argparse.Action):
    """``--version``: the package version and the digest of its sources (computed only when
    asked: it reads every source file)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> None:
        from twin.tools.version import version_text

        print(version_text())
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="twin", description="Digital twin of a mobile 3D-printing construction robot that "
        "localizes against retro-reflective landmarks (MuJoCo, headless).")
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, mod in _available().items():
        text = getattr(mod, "HELP", "")
        p = sub.add_parser(name, help=text, description=text)
        mod.add_arguments(p)  # type: ignore[attr-defined]
        p.set_defaults(_run=mod.run)  # type: ignore[attr-defined]
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:  # bare `twin`: the help, not an error
        parser.print_help()
        return 0
    for p in (parser, *subparsers(parser).values()):
        p.argv = argv  # type: ignore[attr-defined]
    args = parser.parse_args(argv)
    limit_blas_threads()  # twin's own threads and processes do the parallel work
    try:
        return int(args._run(args))
    except InputError as err:
        print(f"twin {args.command}: error: {err}", file=sys.stderr)
        if getattr(err, "snippet", ""):  # e.g. the YAML line at fault, with a caret
            print(err.snippet, file=sys.stderr)  # type: ignore[attr-defined]
        return 2
    except RunFailed as err:
        print(f"twin {args.command}: failed: {err}", file=sys.stderr)
        return err.exit_code
    except (PermissionError, IsADirectoryError, NotADirectoryError, FileExistsError) as exc:
        # An output path the checks could not foresee (e.g. made read-only meanwhile).
        print(f"twin {args.command}: error: {exc.filename}: <file>: a writable path "
              f"({exc.strerror})", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("twin: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
