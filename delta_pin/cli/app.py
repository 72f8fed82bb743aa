"""The ``delta-pin`` parser, assembled from the commands' declarations, and ``main``.

Every error a user can cause ends in one line on stderr, ``delta-pin: error: ...``, that
names the bad value and what was expected, with exit status 2; a study stopped by SIGINT
or SIGTERM exits 130 or 143 after saying how many runs are stored. No traceback reaches
the user for a bad input: a traceback means a bug in delta-pin.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from .. import __version__
from ..exceptions import DeltaPinError, StudyInterrupted
from . import (
    animate,
    bench,
    compare,
    excite,
    export,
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
    model_check, reproduce, validate, gains, compare, animate, excite, identify, tune, export,
    bench, urdf, kernel))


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


def _ignore_signals() -> None:
    """Ignore SIGINT and SIGTERM from here on: the command is ending with its status.

    SIG_IGN, not a Python handler: the interpreter puts SIG_DFL back in place of its own
    handlers as it shuts down, and a SIGTERM then would still kill the process.
    """
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_IGN)


def main(argv: list[str] | None = None) -> int:
    """Run ``delta-pin`` with ``argv`` (``sys.argv[1:]`` when None); return the exit status.

    With ``argv`` None the call is the process's command (the console script, ``python -m
    delta_pin``): once a signal has stopped it, further SIGINT or SIGTERM are ignored while
    it says so and exits, so the first signal's status is the one the caller gets. A call
    with ``argv`` (a test, a notebook) leaves the process's signal handling alone.
    """
    owns_process = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return int(exc.code or 0)
    args.argv = argv
    try:
        return int(args.func(args))
    except StudyInterrupted as exc:
        if owns_process:  # the first signal decides: a second one close behind is not news
            _ignore_signals()
        print(f"delta-pin: {exc}", file=sys.stderr)
        return exc.exit_status
    except DeltaPinError as exc:
        print(f"delta-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if owns_process:
            _ignore_signals()
        print("delta-pin: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file that cannot be read or written: the user's to mend
        where = f" {exc.filename}:" if exc.filename else ""
        print(f"delta-pin: error:{where} {exc.strerror or exc}", file=sys.stderr)
        return 2
