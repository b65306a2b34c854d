"""Command line: `convoy-mav <command> ...`.

Each sub-command lives in its own module `convoy_mav/cli/<name>_cmd.py` that defines
  NAME: str, HELP: str, ORDER: int,
  add_arguments(parser: argparse.ArgumentParser) -> None,
  run(args: argparse.Namespace) -> int   (exit code).
They are discovered here, so adding a command touches no shared file. The CLI is thin: it
parses, calls the library, prints, and turns every ConvoyMavError into one line on stderr
with exit code 2 (never a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
from collections.abc import Sequence

from convoy_mav import __version__
from convoy_mav.errors import ConvoyMavError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors as one line and exit code 2 (argparse's own convention)."""

    def error(self, message: str):  # noqa: D102 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _commands():
    import convoy_mav.cli as pkg

    mods = []
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.endswith("_cmd"):
            mods.append(importlib.import_module(f"convoy_mav.cli.{info.name}"))
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.NAME))


def create_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="convoy-mav",
        description="Plan, export, upload and dry-run MAVLink missions that keep a stationary "
        "ground convoy under continuous watch with a team of fixed-wing UAVs.",
    )
    parser.add_argument("--version", action="version", version=f"convoy-mav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _commands():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = create_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args._run(args) or 0)
    except ConvoyMavError as exc:
        print(f"convoy-mav {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"convoy-mav {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`| head`): stop quietly, as other Unix tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
