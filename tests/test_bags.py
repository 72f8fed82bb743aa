"""ROS 2 bags in the validator: the round trip against the CSV, resampling, and bad bags."""

import csv
import json
import math

import numpy as np
import pytest

from delta_pin.cli import main
from delta_pin.exceptions import LogError
from delta_pin.io.bags import read_bag, write_bag
from delta_pin.reproduction import run_reproduction

#: The bag and the CSV hold the same float64 values; only t goes through integer
#: nanoseconds, which moves a 1 kHz grid by at most an ulp. The figures agree to round-off.
ROUND_TRIP_TOL = 1e-12
NAMES = ("motor_1", "motor_2", "motor_3")


@pytest.fixture(scope="module")
def run():
    rep = run_reproduction(duration=1.0, progress=False, only=["virtual_sensor"])
    return rep.runs["virtual_sensor"].result


def _csv_without_accelerations(result, path):
    """The CSV log of ``result`` minus theta_ddot, which a JointState cannot carry."""
    result.write_joint_log(path)
    rows = list(csv.reader(path.open()))
    keep = [i for i, name in enumerate(rows[0]) if not name.startswith("theta_ddot")]
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([[r[i] for i in keep] for r in rows])
    return path


def _figures(summary: dict) -> dict:
    """The numeric figures of a summary (the log's name and notes differ by design)."""
    return {k: v for k, v in summary.items() if k not in ("log", "log_notes")}


def _close(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float):
        return math.isclose(a, b, rel_tol=ROUND_TRIP_TOL, abs_tol=ROUND_TRIP_TOL)
    return a == b


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".mcap", ".db3"])
def test_a_bag_validates_to_the_same_figures_as_the_csv(run, tmp_path, suffix):
    bag = run.write_joint_bag(tmp_path / f"log{suffix}", NAMES)
    log_csv = _csv_without_accelerations(run, tmp_path / "log.csv")
    assert main(["validate", str(bag), "--estimate-topic", "/zeta_hat",
                 "--out", str(tmp_path / "bag")]) == 0
    assert main(["validate", str(log_csv), "--out", str(tmp_path / "csv")]) == 0
    from_bag = json.loads((tmp_path / "bag" / "summary.json").read_text())
    from_csv = json.loads((tmp_path / "csv" / "summary.json").read_text())
    assert from_bag["samples"] == from_csv["samples"] == run.n
    assert from_bag["zeta_error_rms"] is not None
    assert _close(_figures(from_bag), _figures(from_csv))
    assert from_bag["log_notes"] == ["time: the header stamps of /joint_states, from "
                                     "0.000000000 s"]
    # The bag's arrays are the run's own, bit for bit.
    log = read_bag(bag, 3, default_names=NAMES, estimate_topic="/zeta_hat")
    assert np.array_equal(log.theta, run.theta) and np.array_equal(log.tau, run.tau)
    assert np.array_equal(log.theta_dot, run.theta_dot)
    assert np.array_equal(log.zeta_hat, run.zeta_hat)
    assert log.theta_ddot is None


def test_joint_names_pick_and_order_the_columns(run, tmp_path):
    bag = write_bag(tmp_path / "b.mcap", run.t[:50], run.theta[:50], run.theta_dot[:50],
                    run.tau[:50], ["c", "a", "b"])
    log = read_bag(bag, 3, joint_names=["a", "b", "c"])
    assert np.array_equal(log.theta, run.theta[:50][:, [1, 2, 0]])
    # Without names: the model's names are absent, and the message has 3 joints: in order.
    assert np.array_equal(read_bag(bag, 3, default_names=NAMES).theta, run.theta[:50])


def _jittered_bag(tmp_path, zero_header=False):
    """A bag of known sinusoids at 1 kHz with stamps jittered by up to 0.2 ms."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    js = store.types["sensor_msgs/msg/JointState"]
    header, stamp_t = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    rng = np.random.default_rng(3)
    ns = (np.arange(400) * 1_000_000 + rng.integers(-200_000, 200_000, 400)).astype(np.int64)
    ns[0] = 0
    t = ns * 1e-9
    folder = tmp_path / "jittered"
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/joint_states", js.__msgtype__, typestore=store)
        for k, stamp in enumerate(ns):
            hs = 0 if zero_header else int(stamp)
            msg = js(header=header(stamp=stamp_t(sec=hs // 10**9, nanosec=hs % 10**9),
                                   frame_id=""),
                     name=list(NAMES), position=np.sin(2 * np.pi * 3 * t[k] + np.arange(3)),
                     velocity=np.array([], dtype=float), effort=np.full(3, 0.5))
            w.write(conn, int(stamp) + 10**9, store.serialize_cdr(msg, js.__msgtype__))
    return folder, t


def test_irregular_stamps_are_refused_unless_resampled(tmp_path):
    folder, t = _jittered_bag(tmp_path)
    with pytest.raises(LogError, match="irregular time spacing: steps from"):
        read_bag(folder, 3, default_names=NAMES)
    log = read_bag(folder, 3, default_names=NAMES, resample=True)
    steps = np.diff(log.t)
    assert np.allclose(steps, steps[0], rtol=1e-12, atol=0)
    assert log.theta_dot is None  # the messages carried no velocities
    # Linear interpolation of sin(w t + phi) errs by at most h^2 w^2 / 8 (h the largest
    # stamp step, 1.4 ms here): 1.8e-3 rad at 3 Hz.
    h, w = np.max(np.diff(t)), 2 * np.pi * 3
    exact = np.sin(w * log.t[:, None] + np.arange(3))
    assert np.max(np.abs(log.theta - exact)) <= h**2 * w**2 / 8
    assert any(note.startswith("resampled onto a uniform grid") for note in log.notes)


def test_the_summary_says_a_log_was_resampled(tmp_path, distributed):
    folder, _ = _jittered_bag(tmp_path)
    assert main(["validate", str(folder), "--resample", "--friction", "none",
                 "--out", str(tmp_path / "v")]) == 0
    summary = json.loads((tmp_path / "v" / "summary.json").read_text())
    assert summary["resampled"] is True
    assert "resampled onto a uniform grid" in " ".join(summary["log_notes"])


def test_zero_header_stamps_fall_back_to_receive_times_and_say_so(tmp_path):
    folder, _ = _jittered_bag(tmp_path, zero_header=True)
    log = read_bag(folder, 3, default_names=NAMES, resample=True)
    assert log.notes[0].startswith("time: the receive times (every header stamp is zero)")


# --- bad bags: one line each, status 2, nothing written ----------------------------------


def _bad_bags(tmp_path, run):
    good = run.write_joint_bag(tmp_path / "good.mcap", NAMES)
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(good.read_bytes()[:2000])
    not_a_bag = tmp_path / "notes.mcap"
    not_a_bag.write_text("these are my notes\n")
    empty = write_bag(tmp_path / "empty.mcap", run.t[:0], run.theta[:0], run.theta_dot[:0],
                      run.tau[:0], NAMES)
    return {
        "no such topic": ([str(good), "--topic", "/joints"],
                          ("has no topic /joints; its topics: /joint_states "
                           "(sensor_msgs/msg/JointState), /zeta_hat",)),
        "names not in the messages": ([str(good), "--joint-names", "a,b,c"],
                                      ("joint 'a' is not in the messages of /joint_states; "
                                       "the names found: motor_1, motor_2, motor_3",)),
        "wrong message type": ([str(good), "--topic", "/zeta_hat"],
                               ("topic /zeta_hat of ", " carries std_msgs/msg/Float64MultiArray; "
                                "expected sensor_msgs/msg/JointState")),
        "estimate of the wrong type": ([str(good), "--estimate-topic", "/joint_states"],
                                       ("carries sensor_msgs/msg/JointState; expected "
                                        "std_msgs/msg/Float64MultiArray",)),
        "truncated": ([str(truncated)], ("truncated.mcap cannot be read as a ROS 2 bag",)),
        "not a bag": ([str(not_a_bag)], ("notes.mcap cannot be read as a ROS 2 bag",)),
        "empty topic": ([str(empty)], ("topic /joint_states of ", " has no messages")),
        "bag option on a CSV": ([str(tmp_path / "x.csv"), "--topic", "/j"],
                                ("--topic='/j' is invalid: expected nothing for",)),
        "too few names": ([str(good), "--joint-names", "motor_1"],
                          ("--joint-names gives 1 names",)),
    }


CASES = ["no such topic", "names not in the messages", "wrong message type",
         "estimate of the wrong type", "truncated", "not a bag", "empty topic",
         "bag option on a CSV", "too few names"]


@pytest.mark.parametrize("case", CASES)
def test_bad_bags_fail_in_one_line_and_write_nothing(run, tmp_path, capsys, case):
    (tmp_path / "x.csv").write_text("t,theta_1\n0,0\n")
    argv, expected = _bad_bags(tmp_path, run)[case]
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["validate", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("delta-pin: error: "), err
    assert all(part in err for part in expected), err
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
def test_the_validator_reads_a_bag_path_itself(run, tmp_path, distributed):
    """validate() given a bag's path (no CLI in between) reads it with the model's joint
    names, and gives the CSV's figures."""
    from delta_pin.analysis.validation import validate

    bag = run.write_joint_bag(tmp_path / "log.mcap", NAMES)
    log_csv = _csv_without_accelerations(run, tmp_path / "log.csv")
    from_bag = validate(bag, distributed).summary
    from_csv = validate(log_csv, distributed).summary
    assert from_bag["log"] == f"{bag} (/joint_states)"
    assert from_bag["samples"] == from_csv["samples"]
    # A bag's estimate is on a topic of its own, which only the CLI is told about
    # (--estimate-topic): the figures other than the estimate's error agree.
    assert from_bag["zeta_error_rms"] is None and from_csv["zeta_error_rms"] is not None
    skip = ("zeta_error_rms", "zeta_error_max")
    assert _close(*({k: v for k, v in _figures(s).items() if k not in skip}
                    for s in (from_bag, from_csv)))


@pytest.mark.slow
def test_a_model_without_joint_names_reads_a_bags_three_joints_in_order(run, tmp_path,
                                                                        distributed):
    """validate() takes any model with dynamics() and known_inertia. One without
    ``actuated_names`` reads a bag of exactly three joints in the messages' order (it used
    to pick none of them), and gives the named model's figures; a bag of four joints is
    refused, naming what it found."""
    from delta_pin.analysis.validation import validate
    from delta_pin.exceptions import LogError

    class Bare:  # the protocol and nothing else
        known_inertia = distributed.known_inertia

        def dynamics(self, theta, theta_dot):
            return distributed.dynamics(theta, theta_dot)

    bag = run.write_joint_bag(tmp_path / "log.mcap", ("a", "b", "c"))
    bare = validate(bag, Bare()).summary
    named = validate(run.write_joint_bag(tmp_path / "named.mcap", NAMES), distributed).summary
    assert bare.pop("model") == "Bare" and named.pop("model") == "generated:distributed"
    # A model of its own is used as it is (a Delta's dynamics come from the kernel).
    assert bare.pop("dynamics") == "the model's own" and named.pop("dynamics")
    assert _close(_figures(bare), _figures(named))
    four = run.write_joint_bag(tmp_path / "four.mcap", ("a", "b", "c", "d"))
    with pytest.raises(LogError, match=r"name 4 joints \(a, b, c, d\)"):
        validate(four, Bare())


@pytest.mark.slow
def test_the_validator_picks_the_models_joints_out_of_a_bag_with_more(run, tmp_path,
                                                                      distributed):
    """A bag with a gripper joint before the three motors, the motors out of order: the
    model's joint names pick its three, in its order, and the figures are those of the bag
    that holds only them."""
    from delta_pin.analysis.validation import validate
    from delta_pin.io.bags import write_bag

    order = [2, 0, 1]  # the bag's motor columns: motor_3, motor_1, motor_2

    def shuffled(x):
        # column_stack gives these Fortran-ordered, so their rows are not contiguous
        return np.column_stack([np.zeros(len(x)), x[:, order]])

    bag = write_bag(tmp_path / "more.mcap", run.t, shuffled(run.theta), shuffled(run.theta_dot),
                    shuffled(run.tau), ("gripper",) + tuple(NAMES[i] for i in order))
    more = validate(bag, distributed).summary
    only = validate(run.write_joint_bag(tmp_path / "only.mcap", NAMES), distributed).summary
    assert _close(_figures(more), _figures(only))
