"""``delta-pin animate``: a run as a 3D animation in one offline HTML page."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..exceptions import ParameterError
from .command import Command
from .options import POSITIVE


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", metavar="RUN", help="the run's .npz or .json (or its stem)")
    p.add_argument("--out", default="out/animation.html", help="the HTML file to write")
    p.add_argument("--fps", type=POSITIVE, default=50.0,
                   help="frames per second of simulated time [Hz]")
    p.add_argument("--model", help="the plant's model when the run's own cannot be rebuilt "
                                   "(distributed, lumped or a URDF)")
    p.add_argument("--trust-code", action="store_true",
                   help="for a study's record: import the user modules its folder's "
                        "study.json names (a results folder runs no code unless asked)")
    p.add_argument("--screenshot", metavar="PNG",
                   help="also save a picture of the page's first frame (needs Chromium); "
                        "exit 1 if the page's scripts report an error")


def _run(args: argparse.Namespace) -> int:
    from ..io.browser import screenshot
    from ..reports.animation import AnimationSettings, write_animation
    from ..study.replay import load_run

    out = Path(args.out)
    if out.is_dir():
        raise ParameterError("--out", args.out, "an HTML file to write (this is a folder)")
    settings = AnimationSettings(fps=args.fps)  # checked before the run is read
    result, model, label = load_run(args.run, args.model, args.trust_code)
    path = write_animation(result, model, out, settings, label)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, self-contained; open it in a "
          "browser)")
    if args.screenshot:
        errors = screenshot(path, args.screenshot)
        print(f"wrote {args.screenshot} (headless Chromium)")
        for line in errors:
            print(f"the page reported: {line}", file=sys.stderr)
        return 1 if errors else 0
    return 0


COMMAND = Command(
    "animate", "a run as a 3D animation in one offline HTML page",
    "Write a self-contained HTML page (meshcat, no network) in which the robot's URDF visuals "
    "move through a run, with the reference path, the platform's path, play/pause and a time "
    "slider. RUN is a run's .npz/.json (reproduce's runs/) or a study's record (compare's "
    "runs/<id>.json: the run is simulated again from the folder's study.json).",
    _arguments, _run)
