"""Work-precision diagrams of the exact plant, MuJoCo and Drake (``delta-pin bench
--precision``), as a script:

    python benchmarks/precision.py [--json out/precision.json] [--rounds 3]
"""

import sys

from delta_pin.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if "--json" not in args:
        args += ["--json", "out/precision.json"]
    sys.exit(main(["bench", "--precision", *args]))
