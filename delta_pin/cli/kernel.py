"""``delta-pin kernel``: the compiled plant kernel, built and checked ahead of time."""

from __future__ import annotations

import argparse
import sys

from .command import Command


def _arguments(p: argparse.ArgumentParser) -> None:
    """No arguments."""


def _run(args: argparse.Namespace) -> int:
    from ..kernel.build import check_kernel, kernel_path

    ok, what = check_kernel()
    if ok:
        print(f"plant kernel ready: {what}")
        return 0
    print(f"delta-pin: the plant kernel is unavailable: {what}\n(expected at {kernel_path()}; "
          "runs will use the Python plant, 4-5x slower)", file=sys.stderr)
    return 1


COMMAND = Command(
    "kernel", "build and check the compiled plant kernel ahead of time",
    "Build the C++ plant kernel if it is not cached (about a minute, once), verify the cached "
    "library's checksum and load it in a fresh process; exit 1 with the reason when it cannot "
    "be had (runs then use the Python plant). For images and CI.", _arguments, _run)
