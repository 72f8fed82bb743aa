"""The RL5-1450's forward kinematics against the tool point its makers' Simscape model computed.

    DELTA_PIN_RL5=/path/to/delta-robot-public python benchmarks/rl5_tcp.py

Trj1 of the public repository testbedCIIRC/delta-robot-public holds, beside the joint
angles, `TCP`: the tool point H its Simscape model computed from the same angles. The
model's forward kinematics gives the platform point D from the three actuated angles (in
the robot's convention, studies/robots/rl5_1450.toml); the 5-axis wrist adds
H = D + (cos q4 (r4 + r5 sin q5), sin q4 (r4 + r5 sin q5), -h4 - r5 cos q5) with the offsets
of the robot file's [tool] table (the repository's Hpos_c). Prints the largest error.
"""

import os
import sys
import tomllib
from pathlib import Path

import numpy as np
import scipy.io

from delta_pin import load_robot

ROBOT = Path(__file__).resolve().parents[1] / "studies" / "robots" / "rl5_1450.toml"


def tool_point_error(folder: Path) -> tuple[float, int]:
    """The largest |H - TCP| over Trj1 [m], and the number of samples."""
    data = scipy.io.loadmat(str(folder / "Trj1_RL5_1450_6kg_Ts_1ms.mat"))
    q, tcp = data["Qrad"], data["TCP"]
    model = load_robot(ROBOT)
    tool = tomllib.loads(ROBOT.read_text())["tool"]
    theta = model.joint_convention.to_model(q[:, :3])
    d = np.array([model.geometry.forward_kinematics(th) for th in theta])
    q4, q5 = q[:, 3], q[:, 4]
    reach = tool["r4"] + tool["r5"] * np.sin(q5)
    h = d + np.column_stack([np.cos(q4) * reach, np.sin(q4) * reach,
                             -tool["h4"] - tool["r5"] * np.cos(q5)])
    return float(np.max(np.linalg.norm(h - tcp, axis=1))), len(q)


if __name__ == "__main__":
    folder = os.environ.get("DELTA_PIN_RL5")
    if not folder:
        sys.exit("set DELTA_PIN_RL5 to a clone of testbedCIIRC/delta-robot-public")
    error, samples = tool_point_error(Path(folder))
    print(f"Trj1: largest |H - TCP| over {samples} samples: {error:.3g} m")
