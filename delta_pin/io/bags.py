"""ROS 2 bags as joint logs: ``sensor_msgs/JointState`` in, and the simulator's runs out.

Real Delta robots log through ROS 2. A bag (a rosbag2 folder, or a bare ``.mcap`` or
``.db3`` file) is read with the pure-Python `rosbags` library, so no ROS install is needed:

- the joint topic (``sensor_msgs/msg/JointState``) gives t, theta, theta_dot (when the
  messages carry velocities) and tau (their efforts), picked out of each message by joint
  name;
- an optional estimate topic (``std_msgs/msg/Float64MultiArray``, one value per joint)
  gives zeta_hat.

Time is the messages' header stamps (the instant of the measurement), or the bag's receive
times when every header stamp is zero, and the summary says which. JointState has no
accelerations, so the validator estimates theta_ddot from theta_dot. Irregular stamps are
refused with the spacing found, unless ``resample=True`` puts the log on a uniform grid
(linear interpolation at the median step), which the summary records.

The result is a :class:`~delta_pin.io.logs.JointLog` that went through the same checks as a
CSV log (:func:`delta_pin.io.logs.check_columns`).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..exceptions import LogError, ParameterError
from .logs import JointLog, check_columns, time_steps

#: The message types read and written, in rosbags' spelling.
JOINT_STATE = "sensor_msgs/msg/JointState"
ESTIMATE = "std_msgs/msg/Float64MultiArray"
#: The suffixes of bare storage files (a rosbag2 folder is recognised by metadata.yaml).
BAG_SUFFIXES = (".mcap", ".db3")
#: Topics of the bags this project writes.
JOINT_TOPIC = "/joint_states"
ESTIMATE_TOPIC = "/zeta_hat"


def is_bag(path: str | Path) -> bool:
    """True for a rosbag2 folder (with ``metadata.yaml``) or an ``.mcap``/``.db3`` file."""
    path = Path(path)
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or \
        path.suffix.lower() in BAG_SUFFIXES


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _messages(path: Path, topics: dict[str, str]) -> dict[str, list]:
    """The deserialised messages of ``topics`` (name: expected type), by receive time.

    Returns ``{topic: [(receive_ns, message), ...]}``.
    """
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise LogError(f"no such bag {path}")
    out: dict[str, list] = {t: [] for t in topics}
    try:
        with AnyReader([path], default_typestore=_typestore()) as reader:
            found = {name: info.msgtype for name, info in reader.topics.items()}
            missing = [t for t in topics if t not in found]
            if missing:
                listed = ", ".join(f"{n} ({m})" for n, m in sorted(found.items())) or "none"
                raise LogError(f"{path} has no topic {missing[0]}; its topics: {listed}")
            for topic, expected in topics.items():
                if found[topic] != expected:
                    raise LogError(f"topic {topic} of {path} carries {found[topic]}; "
                                   f"expected {expected}")
            connections = [c for c in reader.connections if c.topic in out]
            for conn, stamp, raw in reader.messages(connections=connections):
                out[conn.topic].append((int(stamp), reader.deserialize(raw, conn.msgtype)))
            return out
    except LogError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of a foreign format's reader
        raise LogError(f"{path} cannot be read as a ROS 2 bag ({type(exc).__name__}: "
                       f"{exc}); expected a rosbag2 folder, an .mcap or a .db3 file") from None


def _pick_joints(names_found: Sequence[str], wanted: Sequence[str] | None,
                 default: Sequence[str], n_joints: int, topic: str) -> list[int]:
    """Indices into a JointState's arrays of the model's joints, in the model's order."""
    names_found = list(names_found)
    if wanted is not None:
        if len(wanted) != n_joints:
            raise LogError(f"--joint-names gives {len(wanted)} names ({', '.join(wanted)}); "
                           f"the model has {n_joints} joints")
        absent = [n for n in wanted if n not in names_found]
        if absent:
            raise LogError(f"joint {absent[0]!r} is not in the messages of {topic}; the "
                           f"names found: {', '.join(names_found) or 'none'}")
        return [names_found.index(n) for n in wanted]
    if default and all(n in names_found for n in default):
        return [names_found.index(n) for n in default]
    if len(names_found) == n_joints:
        return list(range(n_joints))
    raise LogError(f"the messages of {topic} name {len(names_found)} joints "
                   f"({', '.join(names_found) or 'none'}), not the model's "
                   f"{', '.join(default)}; choose them with --joint-names")


def _resample(t: np.ndarray, columns: dict[str, np.ndarray]) -> tuple[np.ndarray, dict, str]:
    steps, median, _ = time_steps(t)
    n = int(np.floor((t[-1] - t[0]) / median + 1e-9)) + 1
    grid = t[0] + median * np.arange(n)
    out = {name: np.interp(grid, t, col) for name, col in columns.items()}
    note = (f"resampled onto a uniform grid of {median:.9g} s ({n} samples, linear "
            f"interpolation; the stamps' steps ran from {steps.min():.9g} to "
            f"{steps.max():.9g} s)")
    return grid, out, note


def read_bag(path: str | Path, n_joints: int, topic: str = JOINT_TOPIC, *,
             joint_names: Sequence[str] | None = None,
             default_names: Sequence[str] = (),
             estimate_topic: str | None = None,
             resample: bool = False) -> JointLog:
    """Read a ROS 2 bag's joint states (and estimates) as a checked joint log.

    Args:
        path: a rosbag2 folder or a bare ``.mcap``/``.db3`` file.
        n_joints: the model's number of joints.
        topic: the ``sensor_msgs/JointState`` topic.
        joint_names: the joints to read, in the model's order; None for ``default_names``
            when every one is in the messages, or else all of a message's joints when
            there are ``n_joints`` of them.
        default_names: the model's joint names (``DeltaModel.actuated_names``).
        estimate_topic: a ``std_msgs/Float64MultiArray`` topic of zeta_hat, paired with the
            joint states by receive time (interpolated linearly when the times differ).
        resample: put irregular stamps on a uniform grid instead of refusing them.

    Raises:
        LogError: a missing topic (with the topics the bag has), a topic of another type,
            joint names not in the messages (with the names found), an empty topic, a file
            that is not a bag, or any check of :func:`~delta_pin.io.logs.check_columns`.

    """
    path = Path(path)
    topics = {topic: JOINT_STATE, **({estimate_topic: ESTIMATE} if estimate_topic else {})}
    messages = _messages(path, topics)
    states = messages[topic]
    if len(states) == 0:
        raise LogError(f"topic {topic} of {path} has no messages")
    index = _pick_joints(states[0][1].name, joint_names, default_names, n_joints, topic)
    receive = np.array([s for s, _ in states], dtype=np.int64)
    header = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                       for _, m in states], dtype=np.int64)
    use_header = bool(np.any(header != 0))
    stamps = header if use_header else receive
    base = "header stamps" if use_header else "receive times (every header stamp is zero)"
    notes = [f"time: the {base} of {topic}, from {stamps[0] * 1e-9:.9f} s"]
    t = (stamps - stamps[0]) * 1e-9

    def field(name: str, required: bool) -> np.ndarray | None:
        rows = []
        for k, (_, m) in enumerate(states):
            values = np.asarray(getattr(m, name), dtype=float)
            if len(values) == 0 and not required and k == 0:
                return None
            if len(values) != len(m.name):
                raise LogError(f"message {k} of {topic} has {len(values)} {name} values for "
                               f"{len(m.name)} joints")
            if list(m.name) != list(states[0][1].name):
                raise LogError(f"message {k} of {topic} names the joints "
                               f"{', '.join(m.name)}; message 0 named "
                               f"{', '.join(states[0][1].name)}")
            rows.append(values[index])
        return np.array(rows)

    columns: dict[str, np.ndarray] = {}
    for group, name, required in (("theta", "position", True),
                                  ("theta_dot", "velocity", False),
                                  ("tau", "effort", True)):
        values = field(name, required)
        if values is None:
            continue
        if values.shape[0] == 0 or values.shape[1] == 0:
            raise LogError(f"the messages of {topic} carry no {name}s")
        for j in range(n_joints):
            columns[f"{group}_{j + 1}"] = values[:, j]
    if estimate_topic:
        est = messages[estimate_topic]
        if not est:
            raise LogError(f"topic {estimate_topic} of {path} has no messages")
        times = np.array([s for s, _ in est], dtype=np.int64)
        values = []
        for k, (_, m) in enumerate(est):
            data = np.asarray(m.data, dtype=float)
            if len(data) != n_joints:
                raise LogError(f"message {k} of {estimate_topic} has {len(data)} values; "
                               f"expected one per joint ({n_joints})")
            values.append(data)
        values = np.array(values)
        if np.array_equal(times, receive):
            zeta_hat = values
        else:
            if times[0] > receive[0] or times[-1] < receive[-1]:
                raise LogError(f"the estimates of {estimate_topic} span "
                               f"{(times[0] - receive[0]) * 1e-9:.6g} to "
                               f"{(times[-1] - receive[0]) * 1e-9:.6g} s of the joint states' "
                               f"0 to {(receive[-1] - receive[0]) * 1e-9:.6g} s; they must "
                               "cover them")
            zeta_hat = np.column_stack([np.interp(receive, times, values[:, j])
                                        for j in range(n_joints)])
            notes.append(f"zeta_hat: {estimate_topic} interpolated linearly onto the joint "
                         "states' receive times")
        for j in range(n_joints):
            columns[f"zeta_hat_{j + 1}"] = zeta_hat[:, j]
    resampled = False
    if resample and len(t) > 2:
        _, _, off = time_steps(t)
        if len(off):
            if np.any(np.diff(t) <= 0):
                raise LogError(f"the stamps of {topic} do not increase; resampling needs "
                               "increasing times")
            t, columns, note = _resample(t, columns)
            notes.append(note)
            resampled = True
    columns = {"t": t, **columns}
    return check_columns(columns, n_joints, f"{path} ({topic})", notes=tuple(notes),
                         resampled=resampled)


def write_bag(path: str | Path, t: np.ndarray, theta: np.ndarray, theta_dot: np.ndarray,
              tau: np.ndarray, joint_names: Sequence[str],
              zeta_hat: np.ndarray | None = None) -> Path:
    """Write a run as a bare storage file, MCAP (``.mcap``) or SQLite3 (``.db3``).

    JointState on ``/joint_states``, zeta_hat on ``/zeta_hat`` (when given), stamped with
    the run's time in nanoseconds.

    An existing file at ``path`` is replaced.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugins = {".mcap": StoragePlugin.MCAP, ".db3": StoragePlugin.SQLITE3}
    if Path(path).suffix.lower() not in plugins:
        raise ParameterError("bag", str(path), "a file name ending in .mcap or .db3")

    store = _typestore()
    joint_state, header_t = store.types[JOINT_STATE], store.types["std_msgs/msg/Header"]
    time_t, multi = store.types["builtin_interfaces/msg/Time"], store.types[ESTIMATE]
    layout = store.types["std_msgs/msg/MultiArrayLayout"]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(joint_names)
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        folder = Path(tmp) / "bag"
        plugin = plugins[path.suffix.lower()]
        with Writer(folder, version=9, storage_plugin=plugin) as writer:
            joints = writer.add_connection(JOINT_TOPIC, JOINT_STATE, typestore=store)
            estimate = (writer.add_connection(ESTIMATE_TOPIC, ESTIMATE, typestore=store)
                        if zeta_hat is not None else None)
            for k in range(len(t)):
                ns = int(round(float(t[k]) * 1e9))
                stamp = time_t(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                msg = joint_state(header=header_t(stamp=stamp, frame_id=""), name=names,
                                  position=np.ascontiguousarray(theta[k], dtype=float),
                                  velocity=np.ascontiguousarray(theta_dot[k], dtype=float),
                                  effort=np.ascontiguousarray(tau[k], dtype=float))
                writer.write(joints, ns, store.serialize_cdr(msg, JOINT_STATE))
                if estimate is not None:
                    est = multi(layout=layout(dim=[], data_offset=0),
                                data=np.ascontiguousarray(zeta_hat[k], dtype=float))
                    writer.write(estimate, ns, store.serialize_cdr(est, ESTIMATE))
        (stored,) = folder.glob("*" + path.suffix.lower())
        shutil.move(str(stored), path)
    return path
