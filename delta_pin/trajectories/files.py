"""A robot's own joint paths from its files: MATLAB ``.mat`` (v5) with ``Qrad`` and ``time``.

The layout is the one the Autonox24 RL5-1450's public Simscape model uses
(testbedCIIRC/delta-robot-public, ``Trj*_RL5_1450_6kg_Ts_1ms.mat``): ``Qrad`` holds one row
a sample, the angles of every axis first, then their rates, then their accelerations
(n_axes columns each, in rad, rad/s, rad/s^2), and ``time`` (one column) the sample times
[s]. The Delta's three actuated axes are the first three of each block; the robot's joint
convention maps them to the model's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io
from scipy.io.matlab import MatReadError

from ..exceptions import LogError
from ..robot.convention import IDENTITY, JointConvention
from .joint import JointPath

#: The arrays a joint-path file must hold.
MAT_ARRAYS = ("Qrad", "time")


def read_mat_path(path: str | Path, convention: JointConvention = IDENTITY,
                  name: str | None = None) -> JointPath:
    """The joint path of a ``.mat`` file, in the model's convention.

    Raises:
        LogError: naming the file and what is missing or wrong: not a MATLAB v5 file, no
            ``Qrad`` or ``time``, a ``Qrad`` whose columns are not three blocks of at least
            three axes, a ``time`` of another length, or times that do not increase.

    """
    path = Path(path)
    try:
        data = scipy.io.loadmat(str(path))
    except (OSError, ValueError, NotImplementedError, TypeError, MatReadError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise LogError(f"{path} is not a MATLAB v5 .mat file ({reason})") from None
    missing = [k for k in MAT_ARRAYS if k not in data]
    if missing:
        found = sorted(k for k in data if not k.startswith("__"))
        raise LogError(f"{path} has no {' or '.join(missing)} (it holds {found}); "
                       "expected Qrad (angles, rates, accelerations) and time")
    q = np.asarray(data["Qrad"], dtype=float)
    t = np.asarray(data["time"], dtype=float).ravel()
    if q.ndim != 2 or q.shape[1] % 3 or q.shape[1] < 9:
        raise LogError(f"{path}: Qrad is {q.shape}; expected one row a sample of the "
                       "angles, rates and accelerations of 3 axes or more")
    if len(t) != len(q):
        raise LogError(f"{path}: time has {len(t)} samples and Qrad {len(q)}")
    axes = q.shape[1] // 3
    angles, rates, accels = q[:, :3], q[:, axes:axes + 3], q[:, 2 * axes:2 * axes + 3]
    try:
        return JointPath(t, convention.to_model(angles), convention.scale(rates),
                         convention.scale(accels), name=name or path.stem, source=str(path))
    except Exception as exc:  # the path's own checks (increasing, finite)
        raise LogError(f"{path}: {exc}") from None
