"""The virtual sensor on serial arms (UR5, Panda) with ground truth from Pinocchio.

Usage: python studies/serial_arm.py [--out DIR] [--duration S] [--arms ur5,panda]
"""

import argparse
import dataclasses

from delta_pin.study.serial_arms import SerialStudySettings, run_serial_study, write_serial_report


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/serial_arm")
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--arms", default="ur5,panda")
    args = parser.parse_args(argv)
    settings = dataclasses.replace(SerialStudySettings(), duration=args.duration,
                                   arms=tuple(args.arms.split(",")))
    study = run_serial_study(settings, progress=True)
    for path in write_serial_report(study, settings, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
