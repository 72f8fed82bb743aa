import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from delta_pin import DeltaParameters, ModelError  # noqa: E402
from delta_pin.bench.crosscheck import OPEN_LOOP_AGREEMENT_RAD, cross_check  # noqa: E402
from delta_pin.bench.mjcf import mjcf_text  # noqa: E402
from delta_pin.bench.mujoco_plant import MujocoPlant  # noqa: E402


def test_mjcf_matches_the_urdf_model(distributed):
    mj = mujoco.MjModel.from_xml_string(mjcf_text())
    assert (mj.nq, mj.nv, mj.neq, mj.nu) == (12, 12, 3, 3)
    total = sum(mj.body_mass)
    urdf_total = sum(i.mass for i in distributed.model.inertias)
    assert total == pytest.approx(urdf_total, abs=1e-5)  # only the 1e-6 kg placeholders
    plant = MujocoPlant(distributed)
    state = distributed.full_state(np.array([0.2, -0.1, 0.3]))
    plant.set_state(state.q, state.v)
    assert plant.closure_violation() < 1e-12  # the assembled state closes in MuJoCo too
    np.testing.assert_allclose(plant.mj_data.xpos[plant._platform], state.platform_position,
                               atol=1e-12)


def test_mjcf_follows_the_parameters():
    heavy = mujoco.MjModel.from_xml_string(mjcf_text(DeltaParameters(payload_mass=1.0)))
    assert sum(heavy.body_mass) == pytest.approx(
        sum(mujoco.MjModel.from_xml_string(mjcf_text()).body_mass) + 1.0)


def test_open_loop_replay_agrees_and_converges():
    coarse = cross_check(duration=0.5, mujoco_timestep=1e-3)
    fine = cross_check(duration=0.5, mujoco_timestep=2.5e-4)
    assert coarse.agrees and coarse.max_joint_difference_rad < OPEN_LOOP_AGREEMENT_RAD
    # MuJoCo approaches the exact plant as its step shrinks (an independent engine).
    assert fine.max_joint_difference_rad < 0.2 * coarse.max_joint_difference_rad
    assert coarse.closure_violation_ours_m < 1e-10 < coarse.closure_violation_mujoco_m


def test_timestep_must_divide_the_period(distributed):
    plant = MujocoPlant(distributed, timestep=3e-4)
    state = distributed.full_state(np.zeros(3))
    with pytest.raises(ModelError, match="does not divide"):
        plant.advance(state.q, state.v, np.zeros(3), 1e-3)


def test_bench_reports_the_required_keys(tmp_path):
    from delta_pin.cli import main

    out = tmp_path / "bench.json"
    assert main(["bench", "--rounds", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    in_kernel = ("plant_eval_over_constraint_dynamics", "multirate_node_over_constraint_dynamics")
    if data["kernel"] != "available":  # the figures timed inside the kernel are absent
        assert all(data.get(key) is None for key in in_kernel)
        in_kernel = ()
    for key in (*in_kernel, "rtf_ours", "rtf_mujoco", "closure_violation_ours_m",
                "closure_violation_mujoco_m", "plant_period_mujoco_over_ours",
                "mj_step_over_plant_period_ours"):
        assert isinstance(data[key], float) and data[key] > 0, key
    assert data["closure_violation_ours_m"] < 1e-10


def test_a_mujoco_run_records_mujocos_integrator(distributed):
    import dataclasses

    from delta_pin.controllers import PDController
    from delta_pin.simulation.simulator import SimulationSettings, simulate

    settings = dataclasses.replace(SimulationSettings(duration=0.05), closure_bound=0.1)
    r = simulate(distributed, PDController(), None, settings,
                 plant=MujocoPlant(distributed, timestep=5e-4))
    assert r.config["integration"]["scheme"] == "mujoco"
    assert r.config["integration"]["timestep"] == 5e-4
