"""Command line: `convoy-mav <command> ...`.

Each sub-command lives in its own module `convoy_mav/cli/<name>_cmd.py` that defines
  NAME: str, HELP: str, ORDER: int,
  add_arguments(parser: argparse.ArgumentParser) -> None,
  run(args: argparse.Namespace) -> int   (exit code).
They are discovered here, so adding a command touches no shared file. The CLI is thin: it
parses, calls the library, prints, and turns every ConvoyMavError into one line on stderr
(a refusal with several reasons: its headline, then one line per reason) with exit code 2
(never a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import re
import sys
from collections.abc import Sequence

from convoy_mav import __version__
from convoy_mav.errors import ConvoyMavError

EXIT_USAGE = 2


# A value that starts with '-' and a digit is a signed number, or a list of them
# ("-35.363262,149.165237", "-33.4,-70.6,520", "-1e3"), never an option: no option of ours
# starts with a digit. argparse's own pattern only knows a lone number, so `--home -35.36,149.16`
# failed with "expected one argument" and only `--home=-35.36,...` worked.
_SIGNED_VALUE = re.compile(r"^-\.?\d")


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors as one line and exit code 2 (argparse's own convention),
    and takes signed values (negative coordinates) after an option as people type them."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse consults this (in _parse_optional) to tell a negative number from an option;
        # every sub-command parser is a _Parser too, so all options of all commands get it
        self._negative_number_matcher = _SIGNED_VALUE

    def error(self, message: str):  # noqa: D102 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _commands(only: str | None = None):
    """The command modules, in ORDER; `only`: just the module of that command when its file is
    `<only>_cmd.py` and says NAME = only (None: every one). Importing one module, not all, keeps
    a command's start-up to what it uses (`upload` does not import the planner's numpy users)."""
    import convoy_mav.cli as pkg

    names = [info.name for info in pkgutil.iter_modules(pkg.__path__) if info.name.endswith("_cmd")]
    if only is not None and f"{only}_cmd" in names:
        mod = importlib.import_module(f"convoy_mav.cli.{only}_cmd")
        if mod.NAME == only:
            return [mod]
    mods = [importlib.import_module(f"convoy_mav.cli.{n}") for n in names]
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.NAME))


def _command_of(argv: Sequence[str]) -> str | None:
    """The sub-command `argv` runs, if its first word names one (options first: None)."""
    return argv[0] if argv and re.fullmatch(r"[a-z][a-z0-9_]*", argv[0]) else None


def create_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or (`only`) of that one command alone."""
    parser = _Parser(
        prog="convoy-mav",
        description="Plan, export, upload and dry-run MAVLink missions that keep a stationary "
        "ground convoy under continuous watch with a team of fixed-wing UAVs.",
    )
    parser.add_argument("--version", action="version", version=f"convoy-mav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _commands(only):
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def print_error(command: str, exc: ConvoyMavError, file=None) -> None:
    """One line on stderr; a refusal with several reasons: its headline, then one indented line
    per aircraft and reason."""
    first, *rest = exc.lines() if hasattr(exc, "lines") else [str(exc)]
    out = sys.stderr if file is None else file
    print(f"convoy-mav {command}: error: {first}", file=out)
    for line in rest:
        print(f"  {line}", file=out)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = create_parser(_command_of(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args._run(args) or 0)
    except ConvoyMavError as exc:
        print_error(args.command, exc)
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
