"""What the commands share: argument types that name the bad value, and common options."""

from __future__ import annotations

import argparse
import math
import shlex
from pathlib import Path

from ..exceptions import ParameterError


def number(kind: type, test, expected: str):
    """An argparse type: ``kind(text)`` that passes ``test``, else the text and ``expected``."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {expected}") from None
        if kind is float and not math.isfinite(value) or not test(value):
            raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected {expected}")
        return value

    parse.__name__ = expected  # argparse shows it in "invalid <name> value"
    return parse


POSITIVE_INT = number(int, lambda v: v >= 1, "an integer >= 1")
NATURAL_INT = number(int, lambda v: v >= 0, "an integer >= 0")
POSITIVE = number(float, lambda v: v > 0, "a number > 0")
NON_NEGATIVE = number(float, lambda v: v >= 0, "a number >= 0")
AT_LEAST_ONE = number(float, lambda v: v >= 1, "a number >= 1")


def folder(option: str, path: str) -> Path:
    """``path`` as an output folder, refused up front when it is a file."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(option, path, "a folder to write into (this is a file)")
    return out


def command_line(args: argparse.Namespace) -> str:
    """The command that produced a report, from the arguments ``main`` was given."""
    return "delta-pin " + " ".join(shlex.quote(a) for a in args.argv)


def add_model_options(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """The options that choose the model, its known I and its friction."""
    p.add_argument("--model", default="distributed",
                   help=prefix + "distributed, lumped, a URDF (with loop_joint closures for "
                                 "a Delta; a serial arm otherwise) or a robot TOML ([robot], "
                                 "as identify writes)")
    p.add_argument("--joints", help=prefix + "comma-separated joint names of a serial URDF")
    p.add_argument("--inertia", help=prefix + "the known I: one value or one per joint "
                                              "[kg m^2]")
    p.add_argument("--friction", default=None,
                   help=prefix + "default (Table I), none, or a JSON file with gamma1..gamma6 "
                                 "(by default: a robot TOML's friction, else Table I)")


def add_gain_options(p: argparse.ArgumentParser) -> None:
    """The observer gains whose conditions are checked."""
    p.add_argument("--lambda1", type=POSITIVE, default=50.0, help="observer gain l1")
    p.add_argument("--lambda2", type=POSITIVE, default=5000.0, help="observer gain l2")
