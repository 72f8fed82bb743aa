"""Studies anyone can write: their robot, controllers, gains, crossed factors and paths."""

import json
import os
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from delta_pin import DeltaParameters
from delta_pin.cli import main
from delta_pin.controllers import PDController
from delta_pin.exceptions import ConfigError
from delta_pin.study import count_tasks, expand, load_config, parse_config, run_study

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies"
#: Closure residual every run of a study on another Delta must keep [m].
CLOSURE_BOUND_M = 1e-10


def _study(**parts):
    data = {"study": {"name": "open", "duration": 0.2, "replicates": 1, "seed": 1,
                      "controllers": ["pd_only"]},
            "sweep": [{"kind": "noise", "levels": [0.0]}]}
    for key, value in parts.items():
        if key == "study":
            data["study"].update(value)
        else:
            data[key] = value
    return data


def test_a_grid_of_3_by_3_levels_makes_9_cells():
    data = _study(study={"replicates": 2, "controllers": ["pd_only", "linear_eso"]},
                  grid=[{"payload": [0.0, 0.2, 0.4], "noise": [0.0, 1e-4, 1e-3]}])
    del data["sweep"]
    config = parse_config(data)
    tasks = expand(config)
    assert count_tasks(config) == len(tasks) == 9 * 2 * 2
    cells = {t.cell for t in tasks}
    assert len(cells) == 9 and "payload=0.2, noise=0.0001" in cells
    # Common random numbers: both controllers of a cell and replicate share the seed.
    by_cell = {}
    for t in tasks:
        by_cell.setdefault((t.level_index, t.replicate), set()).add(t.seed)
    assert all(len(seeds) == 1 for seeds in by_cell.values())
    t = next(t for t in tasks if t.cell == "payload=0.4, noise=0.001")
    assert (t.payload, t.noise_variance) == (0.4, 1e-3)


@pytest.mark.slow
def test_a_gain_axis_changes_one_controller_only(tmp_path):
    data = _study(study={"controllers": ["pd_only", "linear_eso"]},
                  sweep=[{"kind": "gain", "controller": "linear_eso", "parameter": "bandwidth",
                          "levels": [100.0, 400.0]}])
    config = parse_config(data)
    records = run_study(config, tmp_path, progress=False)
    eso = [r for r in records if r["task"]["controller"] == "linear_eso"]
    pd = [r for r in records if r["task"]["controller"] == "pd_only"]
    assert [r["spec"]["controller"]["params"]["bandwidth"] for r in eso] == [100.0, 400.0]
    assert pd[0]["metrics"] == pd[1]["metrics"]  # PD is the same run at both levels
    assert eso[0]["metrics"] != eso[1]["metrics"]
    from delta_pin.study import write_study_report

    write_study_report(records, config, tmp_path)
    header = (tmp_path / "results.csv").read_text().splitlines()[0]
    assert "gain_linear_eso_bandwidth" in header


def test_a_controller_table_gives_its_gains_to_the_controller(tmp_path):
    data = _study(study={"controllers": ["stiff"]},
                  controllers={"stiff": {"type": "pd", "kp": 50.0, "kd": 2.0}})
    config = parse_config(data)
    record = run_study(config, tmp_path, progress=False)[0]
    assert record["spec"]["controller"] == {
        "label": "stiff", "type": "pd",
        "params": {"kp": 50.0, "kd": 2.0, "n": 100.0, "discretisation": "backward_euler"}}


def test_editing_a_controller_redoes_its_runs(tmp_path):
    data = _study(study={"controllers": ["mine"]},
                  controllers={"mine": {"type": "pd", "kp": 30.0}})
    run_study(parse_config(data), tmp_path, progress=False)
    data["controllers"]["mine"]["kp"] = 40.0
    said = []
    run_study(parse_config(data), tmp_path, progress=False, announce=said.append)
    assert "1 records of a changed task redone" in said[0]


@pytest.mark.slow
def test_another_delta_keeps_its_closures_and_model_identities(tmp_path):
    from delta_pin.robot.model_check import run_model_check

    robot = {"parameters": {"upper_arm_length": 0.25, "lower_arm_length": 0.6,
                            "base_radius": 0.15, "platform_radius": 0.05,
                            "platform_mass": 0.4},
             "friction": {"gamma4": [0.3, 0.3, 0.3]}}
    data = _study(study={"controllers": ["pd_only", "computed_torque_model", "virtual_sensor"]},
                  robot=robot, sweep=[{"kind": "payload", "levels": [0.0, 0.3]},
                                      {"kind": "mass", "levels": [0.2]}])
    config = parse_config(data)
    records = run_study(config, tmp_path, progress=False)
    assert all(r["error"] is None for r in records), [r["error"] for r in records]
    assert max(r["metrics"]["closure_residual_max"] for r in records) < CLOSURE_BOUND_M
    assert records[0]["spec"]["robot"]["parameters"]["lower_arm_length"] == 0.6
    assert records[0]["spec"]["robot"]["friction"]["gamma4"] == [0.3, 0.3, 0.3]
    report = run_model_check(30, 0, DeltaParameters(**robot["parameters"]))
    assert report.passed, [c.name for c in report.failures()]


def test_a_robot_from_a_urdf(tmp_path):
    from delta_pin.robot.urdf_writer import urdf_text

    params = DeltaParameters(lower_arm_length=0.5)
    (tmp_path / "mine.urdf").write_text(urdf_text(params))
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "urdf"\nduration = 0.2\nreplicates = 1\n'
                     'controllers = ["pd_only", "computed_torque_model"]\n'
                     '[robot]\nurdf = "mine.urdf"\n[[sweep]]\nkind = "noise"\nlevels = [0.0]\n')
    records = run_study(load_config(study), tmp_path / "out", progress=False)
    assert all(r["error"] is None for r in records)
    by_params = run_study(parse_config(_study(
        study={"controllers": ["pd_only", "computed_torque_model"]},
        robot={"parameters": {"lower_arm_length": 0.5}})), tmp_path / "p", progress=False)
    for a, b in zip(records, by_params, strict=True):  # the same robot, two descriptions
        np.testing.assert_allclose(a["metrics"]["ee_error_rms_mm"],
                                   b["metrics"]["ee_error_rms_mm"], rtol=1e-9)


def test_a_waypoint_path_and_a_csv_path(tmp_path):
    z = -0.38
    (tmp_path / "path.csv").write_text(
        "t,x,y,z\n" + "\n".join(f"{t:.3f},{0.03 * np.sin(t)},{0.0},{z}"
                                for t in np.linspace(0, 1.0, 21)) + "\n")
    study = tmp_path / "s.toml"
    study.write_text(
        '[study]\nname = "paths"\nduration = 0.3\nreplicates = 1\ncontrollers = ["pd_only"]\n'
        f'[trajectories.hop]\nwaypoints = [[0, 0, {z}], [0.03, 0, {z}], [0.03, 0, {z}], '
        f'[0, 0, {z}]]\ndurations = [0.1, 0.05, 0.1]\nrepeat = true\n'
        '[trajectories.logged]\ncsv = "path.csv"\n'
        '[[sweep]]\nkind = "trajectory"\nlevels = ["hop", "logged", "circle"]\n')
    config = load_config(study)
    records = run_study(config, tmp_path / "out", progress=False)
    assert [r["task"]["trajectory"] for r in records] == ["hop", "logged", "circle"]
    assert all(r["error"] is None for r in records)


class NotAController:
    pass


def make_pd(context, kp=25.0):
    assert context.known_inertia.shape == (3, 3)
    assert context.model.known_inertia.shape == (3, 3)
    return PDController()


def make_nothing(context):
    return NotAController()


@pytest.mark.parametrize("mutate, key, expected", [
    (lambda d: d["controllers"]["mine"].update(kp="stiff"), "controllers.mine.kp",
     "not a number"),
    (lambda d: d["controllers"]["mine"].update(kp=-1.0), "controllers.mine.kp", "outside"),
    (lambda d: d["controllers"]["mine"].update(stiffness=1.0), "controllers.mine.stiffness",
     "unknown parameter"),
    (lambda d: d["controllers"]["mine"].update(type="mpc"), "controllers.mine.type",
     "built-in kind"),
    (lambda d: d["controllers"]["mine"].update(type="no_such_module:make"),
     "controllers.mine.type", "cannot import"),
    (lambda d: d["controllers"]["mine"].update(type="json:no_such_factory"),
     "controllers.mine.type", "no callable"),
    (lambda d: d["controllers"].update(extra={"type": "pd"}), "controllers.extra",
     "not listed"),
    (lambda d: d.update(robot={"parameters": {"lower_arm_length": "long"}}),
     "robot.parameters.lower_arm_length", "not a number"),
    (lambda d: d.update(robot={"parameters": {"lower_arm_length": -1.0}}),
     "robot.parameters.lower_arm_length", "lower_arm_length"),
    (lambda d: d.update(robot={"parameters": {"arm_colour": 1.0}}),
     "robot.parameters.arm_colour", "unknown field"),
    (lambda d: d.update(robot={"friction": {"gamma9": [1, 1, 1]}}), "robot.friction.gamma9",
     "unknown field"),
    (lambda d: d.update(grid=[{"wind": [1.0]}]), "grid[0].wind", "unknown key"),
    (lambda d: d.update(grid=[{"payload": [9.0]}]), "grid[0].payload[0]", "outside"),
    (lambda d: d["sweep"].append({"kind": "gain", "controller": "mine", "parameter": "kq",
                                  "levels": [1.0]}), "sweep[1].parameter", "not a parameter"),
    (lambda d: d["sweep"].append({"kind": "gain", "controller": "nobody", "parameter": "kp",
                                  "levels": [1.0]}), "sweep[1].controller", "nobody"),
    (lambda d: d["sweep"].append({"kind": "gain", "controller": "mine", "parameter": "kp",
                                  "levels": [1e9]}), "sweep[1].levels[0]", "outside"),
    (lambda d: d.update(trajectories={"far": {"waypoints": [[0, 0, -0.38], [0.9, 0, -0.38]],
                                              "durations": [1.0]}}),
     "trajectories.far.waypoints[1]", "unreachable"),
    (lambda d: d.update(trajectories={"fast": {"waypoints": [[0, 0, -0.38], [0.05, 0, -0.38]],
                                               "durations": [0.005]}}),
     "trajectories.fast.durations[0]", "too fast"),
])
def test_bad_study_keys_are_named(mutate, key, expected):
    data = _study(study={"controllers": ["mine"]}, controllers={"mine": {"type": "pd"}})
    mutate(data)
    with pytest.raises(ConfigError) as info:
        parse_config(data)
    assert info.value.key == key, str(info.value)
    assert expected in str(info.value)


def test_a_urdf_without_closures_is_not_a_delta(tmp_path):
    from delta_pin.robot.serial import EXAMPLE_ARMS, example_robot_data_dir

    ur5 = example_robot_data_dir() / EXAMPLE_ARMS["ur5"]
    with pytest.raises(ConfigError, match="not a Delta") as info:
        parse_config(_study(robot={"urdf": str(ur5)}))
    assert info.value.key == "robot.urdf"


def test_a_factory_returning_no_controller_is_refused_before_any_run(tmp_path):
    data = _study(study={"controllers": ["bad"]}, controllers={"bad": {"type": make_nothing}})
    with pytest.raises(ConfigError, match="not a delta_pin.controllers.Controller"):
        run_study(parse_config(data), tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_cli_names_the_file_and_the_key(tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text('[study]\ncontrollers = ["mine"]\n[controllers.mine]\ntype = "linear_eso"\n'
                     'bandwidth = -5.0\n[[sweep]]\nkind = "noise"\nlevels = [0.0]\n')
    assert main(["compare", "--config", str(study), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{study}: controllers.mine.bandwidth" in err and "-5.0" in err


def _factory_study(tmp_path: Path) -> Path:
    """A study whose controller lives in a module outside the package, beside the file."""
    (tmp_path / "my_controllers.py").write_text(
        "from dataclasses import dataclass\n"
        "from delta_pin.controllers import CompensatedPD\n"
        "from delta_pin.observers import AdaptiveGain\n"
        "from delta_pin.observers.estimators import LinearESO, EstimatorTuning\n"
        "from delta_pin.controllers import param\n\n"
        "@dataclass(frozen=True)\n"
        "class P:\n"
        "    bandwidth: float = param(150.0, 'rad/s', (1.0, 1e4), 'bandwidth')\n\n"
        "def make(context, bandwidth):\n"
        "    est = LinearESO(context.known_inertia, EstimatorTuning(bandwidth=bandwidth))\n"
        "    return CompensatedPD(est, adaptive=AdaptiveGain(enabled=False), name='mine')\n\n"
        "make.parameters = P\n")
    study = tmp_path / "study.toml"
    study.write_text('[study]\nname = "factory"\nduration = 0.3\nreplicates = 2\n'
                     'controllers = ["pd_only", "mine"]\n'
                     '[controllers.mine]\ntype = "my_controllers:make"\nbandwidth = 200.0\n'
                     '[[sweep]]\nkind = "payload"\nlevels = [0.0, 0.3]\n')
    return study


@pytest.mark.slow
def test_a_user_controller_gives_the_same_records_on_1_and_2_workers_and_dask(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    study = _factory_study(tmp_path)
    try:
        config = load_config(study)
        one = run_study(config, tmp_path / "one", workers=1, progress=False)
        two = run_study(config, tmp_path / "two", workers=2, progress=False)
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None) as cluster:
            dask = run_study(config, tmp_path / "dask", scheduler=cluster.scheduler_address,
                             progress=False)
    finally:
        sys.modules.pop("my_controllers", None)
        if str(tmp_path) in sys.path:
            sys.path.remove(str(tmp_path))

    def strip(records):
        return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in records]

    assert strip(one) == strip(two) == strip(dask)
    assert all(r["error"] is None for r in one)
    assert one[1]["spec"]["controller"]["params"] == {"bandwidth": 200.0}


def test_a_study_built_in_python_with_a_factory_from_the_script(tmp_path):
    data = _study(study={"controllers": ["pd_only", "scripted"]},
                  controllers={"scripted": {"type": make_pd, "kp": 30.0}})
    config = parse_config(data)
    one = run_study(config, tmp_path / "a", workers=1, progress=False)
    two = run_study(config, tmp_path / "b", workers=2, progress=False)
    assert [r["metrics"] for r in one] == [r["metrics"] for r in two]
    assert one[1]["spec"]["controller"]["type"].endswith(":make_pd")


#: Every example study: the studies folder's files and the custom controller's (robot files,
#: in studies/robots/, and tuned fragments, in studies/tuned/, are not studies).
EXAMPLE_STUDIES = sorted(p.relative_to(STUDIES).as_posix() for p in [
    *STUDIES.glob("*.toml"), STUDIES / "custom_controller" / "study.toml"])


def test_the_example_studies_are_found():
    assert {"quick.toml", "mismatch.toml", "realistic.toml", "rl5_1450.toml",
            "custom_controller/study.toml"} <= set(EXAMPLE_STUDIES)


@pytest.mark.parametrize("path", EXAMPLE_STUDIES)
@pytest.mark.slow
def test_every_example_study_runs_on_a_short_horizon(path, tmp_path):
    """Each example with 0.2 s runs, one draw, and the first cell of each axis."""
    file = STUDIES / path
    if "$DELTA_PIN_RL5" in file.read_text() and not os.environ.get("DELTA_PIN_RL5"):
        pytest.skip("DELTA_PIN_RL5 names no clone of testbedCIIRC/delta-robot-public")
    data = tomllib.loads(file.read_text())
    data["study"].update(duration=0.2, replicates=1)
    for sweep in data.get("sweep", []):
        sweep["levels"] = sweep["levels"][:1]
    for grid in data.get("grid", []):
        for key, value in grid.items():
            if isinstance(value, list):
                grid[key] = value[:1]
    config = parse_config(data, str(file))
    records = run_study(config, tmp_path, progress=False)
    # Every run finishes, or stops as a simulation may (a tuned estimator without friction
    # can leave the workspace): no run fails for its configuration.
    errors = [r["error"] for r in records if r["error"]]
    assert records and all(e.startswith("SimulationError") for e in errors), errors
    assert len(errors) < len(records) / 4


def test_predefined_labels_equal_their_tables(tmp_path):
    """virtual_sensor_standard_k1 as a label and as a table: the same records."""
    label = run_study(parse_config(_study(study={"controllers": ["virtual_sensor_standard_k1"]})),
                      tmp_path / "a", progress=False)
    table = run_study(parse_config(_study(
        study={"controllers": ["vs"]},
        controllers={"vs": {"type": "virtual_sensor", "z2_form": "standard",
                            "adaptive": False}})), tmp_path / "b", progress=False)
    assert label[0]["metrics"] == table[0]["metrics"]
    assert json.dumps(label[0]["spec"]["controller"]["params"]) == \
        json.dumps(table[0]["spec"]["controller"]["params"])


@pytest.mark.slow
def test_the_documented_example_study_runs(tmp_path):
    import shutil

    page = (ROOT / "docs" / "explanation" / "studies.md").read_text()
    block = page[page.index("```toml\n") + 8:]
    block = block[:block.index("```")]
    shutil.copy(STUDIES / "custom_controller" / "dob.py", tmp_path / "dob.py")
    data = tomllib.loads(block)
    data["study"].update(duration=0.3, replicates=1)
    try:
        config = parse_config(data, str(tmp_path / "mine.toml"))
        assert count_tasks(config) == (3 + 4) * 1 * 4
        records = run_study(config, tmp_path / "out", progress=False)
    finally:
        sys.modules.pop("dob", None)
        if str(tmp_path) in sys.path:
            sys.path.remove(str(tmp_path))
    assert all(r["error"] is None for r in records), [r["error"] for r in records]


def test_the_trajectory_sweep_runs_every_built_in_path(tmp_path):
    """The circle, the 0.5 s circle and pick-and-place, by index and by name."""
    data = _study(study={"duration": 0.3},
                  sweep=[{"kind": "trajectory", "levels": [0, "fast_circle", 2]}])
    records = run_study(parse_config(data), tmp_path, progress=False)
    assert [r["task"]["trajectory"] for r in records] == ["circle", "fast_circle",
                                                          "pick_and_place"]
    assert [r["spec"]["trajectory"].get("period_s") for r in records[:2]] == [2.0, 0.5]
    assert records[2]["spec"]["trajectory"]["cycle_s"] == 0.5
    errors = [r["metrics"]["ee_error_rms_mm"] for r in records]
    assert all(r["error"] is None for r in records)
    assert errors[0] < errors[1] < errors[2]  # faster paths, larger PD errors
