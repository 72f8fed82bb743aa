"""The ``delta-pin`` parser, assembled from the commands' declarations, and ``main``.

Every error a user can cause ends in one line on stderr, ``delta-pin: error: ...``, that
names the bad value and what was expected, with exit status 2; a study stopped by SIGINT
or SIGTERM exits 130 or 143 after saying how many runs are stored. No traceback reaches
the user for a bad input: a traceback means a bug in delta-pin.
"""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..exceptions import DeltaPinError, StudyInterrupted
from . import (
    animate,
    bench,
    compare,
    excite,
    gains,
    identify,
    kernel,
    model_check,
    reproduce,
    tune,
    urdf,
    validate,
)
from .command import Command

#: The commands, in the order ``delta-pin --help`` lists them.
COMMANDS: tuple[Command, ...] = tuple(m.COMMAND for m in (
    model_check, reproduce, validate, gains, compare, animate, excite, identify, tune, bench,
    urdf, kernel))


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors that point at ``--help``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


class _Help(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help that shows every option's default."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``delta-pin``, one subparser per command of :data:`COMMANDS`."""
    parser = _Parser(
        prog="delta-pin", formatter_class=_Help,
        description="Exact Delta robot dynamics through Pinocchio, and controller studies.")
    parser.add_argument("--version", action="version", version=f"delta-pin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command in COMMANDS:
        p = sub.add_parser(command.name, help=command.help, description=command.description,
                           formatter_class=_Help)
        command.arguments(p)
        p.set_defaults(func=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``delta-pin`` with ``argv`` (``sys.argv[1:]`` when None); return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return int(exc.code or 0)
    args.argv = argv
    try:
        return int(args.func(args))
    except StudyInterrupted as exc:
        print(f"delta-pin: {exc}", file=sys.stderr)
        return exc.exit_status
    except DeltaPinError as exc:
        print(f"delta-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("delta-pin: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file that cannot be read or written: the user's to mend
        where = f" {exc.filename}" if exc.filename else ""
        print(f"delta-pin: error:{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
