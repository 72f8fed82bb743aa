"""A command of ``delta-pin``, declared once: its name, help, arguments and adapter."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """One subcommand.

    Attributes:
        name: what the user types (``delta-pin <name>``).
        help: one line for ``delta-pin --help``.
        description: the paragraph of ``delta-pin <name> --help``.
        arguments: adds the command's arguments to its parser.
        run: the adapter: calls the library with the parsed arguments, prints what it
            found, returns the exit status.

    """

    name: str
    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
