"""The record of one closed-loop run: arrays per sample plus every setting that made it."""

from __future__ import annotations

import json
import math
import zipfile
import zlib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError, ResultFileError
from ..io.bags import write_bag
from ..io.logs import write_log
from ..robot.convention import IDENTITY, JointConvention
from ..robot.model import DeltaModel
from ..robot.parameters import DeltaParameters

#: Per-sample arrays, their shapes after the sample axis ("joints": one per joint), units.
ARRAYS = {
    "t": ((), "s"),
    "theta": (("joints",), "rad"),
    "theta_dot": (("joints",), "rad/s"),
    "theta_ddot": (("joints",), "rad/s^2"),
    "theta_measured": (("joints",), "rad"),
    "theta_ref": (("joints",), "rad"),
    "theta_dot_ref": (("joints",), "rad/s"),
    "tau": (("joints",), "N m"),
    "tau_command": (("joints",), "N m"),
    "friction": (("joints",), "N m"),
    "zeta": (("joints",), "N m"),
    "zeta_hat": (("joints",), "N m"),
    "x1_hat": (("joints",), "rad"),
    "x2_hat": (("joints",), "rad/s"),
    "gain": (("joints",), "-"),
    "platform": ((3,), "m"),
    "platform_ref": ((3,), "m"),
    "closure_residual": ((), "m"),
}


#: Arrays a run saved before the actuator chain lacks, and what stands in for them.
_ADDED_LATER = {"tau_command": "tau"}


def _read_arrays(npz: Path) -> dict[str, np.ndarray]:
    """The arrays of a saved run, checked: every one there, numeric, of one length."""
    try:
        with np.load(npz, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ResultFileError(npz, "a single array, not a run's archive")
            missing = [n for n in ARRAYS if n not in data.files and n not in _ADDED_LATER]
            if missing:
                raise ResultFileError(npz, f"no array {', '.join(map(repr, missing))}")
            arrays = {name: data[name] for name in ARRAYS if name in data.files}
    except ResultFileError:
        raise
    except FileNotFoundError:
        raise ResultFileError(npz, "no such file") from None
    except (OSError, EOFError, ValueError, zipfile.BadZipFile, zlib.error) as exc:
        raise ResultFileError(npz, f"damaged or not a NumPy archive ({type(exc).__name__}: "
                                   f"{exc})") from None
    for later, stand_in in _ADDED_LATER.items():
        arrays.setdefault(later, arrays[stand_in])
    theta = arrays["theta"]
    joints = theta.shape[1] if theta.ndim == 2 else 0
    n = len(arrays["t"])
    for name, value in arrays.items():
        if value.dtype.kind not in "fiu":
            raise ResultFileError(npz, f"array {name!r} holds {value.dtype}, not numbers")
        expected = (n, *(joints if d == "joints" else d for d in ARRAYS[name][0]))
        if value.shape != expected or (name == "t" and value.ndim != 1) or joints < 1:
            raise ResultFileError(npz, f"array {name!r} has shape {value.shape}, not "
                                       f"{expected} (samples of t, joints of theta)")
    return {name: value.astype(float, copy=False) for name, value in arrays.items()}


@dataclass
class SimulationResult:
    """One run, sample by sample (arrays of length n along axis 0) and its configuration.

    Quantities a controller does not have (zeta_hat for PD, say) are NaN. ``tau`` is what
    the plant received at each sample, ``tau_command`` what the controller asked for (they
    differ only through the actuator chain: a torque limit, a lag). ``zeta`` is the
    true lumped disturbance I theta_ddot - tau with the plant's theta_ddot at the sample
    (docs/reading-the-paper.md, errata "Eq. (4)"); ``closure_residual`` is measured before each
    projection, so it shows the integrator's drift.
    """

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    theta_measured: np.ndarray
    theta_ref: np.ndarray
    theta_dot_ref: np.ndarray
    tau: np.ndarray
    tau_command: np.ndarray
    friction: np.ndarray
    zeta: np.ndarray
    zeta_hat: np.ndarray
    x1_hat: np.ndarray
    x2_hat: np.ndarray
    gain: np.ndarray
    platform: np.ndarray
    platform_ref: np.ndarray
    closure_residual: np.ndarray
    config: dict = field(default_factory=dict)
    error: str | None = None

    @classmethod
    def empty(cls, n: int, config: dict, n_joints: int = 3) -> SimulationResult:
        """Preallocated arrays for ``n`` samples of ``n_joints`` joints (NaN until written).

        They are views into one block: a single allocation costs a twentieth of eighteen
        separate ones (each of which the system maps and faults in afresh).
        """
        shapes = {name: (n, *(n_joints if d == "joints" else d for d in shape))
                  for name, (shape, _) in ARRAYS.items()}
        block = np.full(sum(math.prod(s) for s in shapes.values()), np.nan)
        arrays, at = {}, 0
        for name, shape in shapes.items():
            size = math.prod(shape)
            arrays[name] = block[at:at + size].reshape(shape)
            at += size
        return cls(**arrays, config=config)

    def truncated(self, n: int, error: str | None = None) -> SimulationResult:
        """The first ``n`` samples (what a run that stopped early had logged)."""
        arrays = {name: getattr(self, name)[:n].copy() for name in ARRAYS}
        return SimulationResult(**arrays, config=self.config, error=error)

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.t)

    @property
    def has_estimate(self) -> bool:
        """True when the controller produced a disturbance estimate."""
        return bool(np.any(np.isfinite(self.zeta_hat)))

    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``path``.npz (arrays) and ``path``.json (configuration, units, error)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        npz, meta = path.with_suffix(".npz"), path.with_suffix(".json")
        np.savez_compressed(npz, **{name: getattr(self, name) for name in ARRAYS})
        meta.write_text(json.dumps({"config": self.config, "error": self.error,
                                    "units": {k: u for k, (_, u) in ARRAYS.items()}},
                                   indent=2, default=json_default) + "\n")
        return npz, meta

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save` (either file's path, or the stem).

        Raises:
            ResultFileError: for a missing, truncated or foreign file, a missing array, an
                array of the wrong type or shape, or a configuration that is not JSON;
                the message names the file.

        """
        path = Path(path)
        npz, meta = path.with_suffix(".npz"), path.with_suffix(".json")
        arrays = _read_arrays(npz)
        try:
            info = json.loads(meta.read_text())
        except FileNotFoundError:
            raise ResultFileError(meta, "no such file") from None
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ResultFileError(meta, f"not readable as JSON ({type(exc).__name__}: "
                                        f"{exc})") from None
        if not isinstance(info, dict) or not isinstance(info.get("config"), dict):
            raise ResultFileError(meta, "no 'config' table")
        error = info.get("error")
        return cls(**arrays, config=info["config"], error=error if isinstance(error, str)
                   else None)

    def write_joint_log(self, path: str | Path, measured: bool = False) -> Path:
        """Write the run as a joint log, the format ``delta-pin validate`` reads.

        Columns: t, the true theta, theta_dot, theta_ddot, tau and, where there is one,
        zeta_hat. With ``measured``: t, the measured (noisy) theta and tau only, what a
        robot's own log would hold. The torque is what the plant received (the actuator
        chain's output), and a robot with a joint convention of its own gets its own angles.
        """
        c = self.joint_convention
        tau = c.scale(self.tau)
        if measured:
            return write_log(path, self.t, theta=c.from_model(self.theta_measured), tau=tau)
        return write_log(path, self.t, theta=c.from_model(self.theta), tau=tau,
                         theta_dot=c.scale(self.theta_dot), theta_ddot=c.scale(self.theta_ddot),
                         zeta_hat=c.scale(self.zeta_hat) if self.has_estimate else None)

    def write_joint_bag(self, path: str | Path, joint_names) -> Path:
        """Write the run as a ROS 2 bag (a bare MCAP file).

        JointState on /joint_states (theta, theta_dot, tau) and, where there is one,
        zeta_hat on /zeta_hat, in the robot's own joint convention.
        """
        c = self.joint_convention
        return write_bag(path, self.t, c.from_model(self.theta), c.scale(self.theta_dot),
                         c.scale(self.tau), joint_names,
                         c.scale(self.zeta_hat) if self.has_estimate else None)

    @property
    def joint_convention(self) -> JointConvention:
        """The plant robot's joint convention, as the run recorded it (else the model's)."""
        recorded = (self.config.get("plant") or {}).get("joint_convention")
        if not recorded:
            return IDENTITY
        return JointConvention(tuple(recorded["sign"]), tuple(recorded["offset_rad"]))

    def plant_model(self):
        """The DeltaModel of the run's plant, rebuilt from its configuration.

        Raises:
            ParameterError: when the configuration does not say where the plant came from
                (a model built from text, or a URDF file that has since gone).

        """
        plant = self.config.get("plant") or {}
        source = str(plant.get("source", ""))
        if source.startswith("generated:") and plant.get("parameters") is not None:
            model = DeltaModel.from_parameters(DeltaParameters(**plant["parameters"]),
                                               mass_model=source.split(":", 1)[1])
        elif source and Path(source).is_file():
            model = DeltaModel.from_urdf(source)
        else:
            model = None
        if model is not None:
            model.joint_convention = self.joint_convention
            return model
        raise ParameterError("the run's plant", source or "not recorded",
                             "a generated model or a URDF file that exists; name the model "
                             "with --model")

    def equals(self, other: SimulationResult) -> bool:
        """Bit-for-bit equality of every array (NaN equal to NaN)."""
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name), equal_nan=True)
                   for f in fields(self) if f.name in ARRAYS)


def json_default(obj: object) -> object:
    """Numpy arrays and scalars as plain JSON values (``json.dumps(..., default=...)``)."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")
