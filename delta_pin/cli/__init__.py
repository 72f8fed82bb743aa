"""The ``delta-pin`` command line: one module per command, each an adapter over the library.

A command module declares its :class:`~delta_pin.cli.command.Command` (name, help,
arguments, adapter); :mod:`.app` assembles the parser from them. An adapter parses, calls
the library function that does the work (the same call a script makes), and prints what
it found. Adapters import the library inside ``run``: ``delta-pin --help`` then loads only
what the arguments need.
"""

from .app import COMMANDS, build_parser, main

__all__ = ["COMMANDS", "build_parser", "main"]
