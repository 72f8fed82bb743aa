"""Declarations once, contracts where parts meet, and what derives from them."""

import dataclasses
import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from delta_pin import DeltaModel, FrictionParameters, ParameterError
from delta_pin.cli import reference
from delta_pin.controllers import KINDS, NAMED, ControllerContext, ControllerSpec
from delta_pin.declarations import declared_fields, field_of
from delta_pin.exceptions import ConfigError
from delta_pin.robot.contract import check_robot_model
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.study import parse_config
from delta_pin.study.sweeps import SWEEPS, nominal_factors
from delta_pin.trajectories import Circle, joint_reference

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model():
    return DeltaModel.from_parameters()


def _context(model):
    friction = FrictionParameters()
    return ControllerContext(known_inertia=model.known_inertia,
                             belief_parameters=model.parameters, friction=friction,
                             plant_model=model, plant_friction=friction)


def test_every_declared_parameter_has_a_unit_a_range_and_a_meaning():
    for kind in KINDS.values():
        for f in declared_fields(kind.parameters):
            meta = f.metadata
            assert meta["unit"] and meta["doc"], (kind.name, f.name)
            if isinstance(f.default, bool):
                assert meta["valid"] == (False, True)
            elif isinstance(f.default, str):
                assert f.default in meta["valid"], (kind.name, f.name)
            else:
                lo, hi = meta["valid"]
                assert lo <= f.default <= hi, (kind.name, f.name)
            if meta["tune"] is not None:
                assert lo <= meta["tune"][0] < meta["tune"][1] <= hi


def test_a_kind_exposes_its_laws_declarations_unchanged():
    """The virtual sensor's lambda2 is the observer's, its kt the adaptive gain's: one
    declaration each (unit, range, meaning, default), whatever kind shows it."""
    from delta_pin.observers import AdaptiveGain, ObserverGains

    vs = KINDS["virtual_sensor"].parameters
    for owner, name in ((ObserverGains, "lambda2"), (AdaptiveGain, "kt")):
        assert field_of(vs, name).metadata == field_of(owner, name).metadata
        assert field_of(vs, name).default == field_of(owner, name).default
    # The flag is the adaptive gain's `enabled`, shown as `adaptive`; the estimators start
    # with it off (their own default, the declaration's meaning).
    assert field_of(vs, "adaptive").metadata["doc"] == field_of(AdaptiveGain, "enabled"
                                                                ).metadata["doc"]
    assert field_of(KINDS["linear_eso"].parameters, "adaptive").default is False


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_builds_from_its_declaration_and_runs(kind, model):
    """Each registered kind, at its declared defaults, gives a controller that runs a short
    noiseless run on the plant without leaving the workspace."""
    spec = ControllerSpec(kind, kind, ())
    controller = spec.build(_context(model))
    settings = SimulationSettings(duration=0.05, noise_variance=0.0)
    result = simulate(model, controller, settings=settings)
    assert result.n == 50 and np.all(np.isfinite(result.tau))
    assert controller.name == kind


def test_the_named_controllers_are_the_reproductions_and_build():
    from delta_pin.reproduction import paper_runs

    assert {run.controller for run in paper_runs()} <= set(NAMED)
    for named in NAMED.values():
        assert named.kind in KINDS
        KINDS[named.kind].parameters(**dict(named.params))  # every parameter is declared


def test_every_nominal_key_is_a_declared_factor_and_takes_its_default():
    config = parse_config({"study": {"controllers": ["pd_only"]},
                           "sweep": [{"kind": "noise", "levels": [0.0]}]})
    nominal = dict(config.nominal)
    assert set(nominal) == {k.nominal for k in nominal_factors()}
    for k in nominal_factors():
        default = (field_of(SimulationSettings, k.nominal).default if k.setting
                   else k.nominal_default)
        assert nominal[k.nominal] == default
    assert {"encoder_counts", "measurement_delay", "torque_limit", "actuator_bandwidth"} <= set(
        nominal)  # the sensor and actuator chain, declared once in SimulationSettings
    with pytest.raises(ConfigError, match=r"nominal.sample_period: 0.5 is outside "
                                          r"\[0.0001, 0.02\]"):
        parse_config({"study": {"controllers": ["pd_only"]}, "nominal": {"sample_period": 0.5},
                      "sweep": [{"kind": "noise", "levels": [0.0]}]})
    keys = sorted(k.nominal for k in nominal_factors())
    with pytest.raises(ConfigError, match=r"nominal.colour: unknown key; expected one of "
                                          + re.escape(str(keys))):
        parse_config({"study": {"controllers": ["pd_only"]}, "nominal": {"colour": 1},
                      "sweep": [{"kind": "noise", "levels": [0.0]}]})


def test_a_scheme_is_a_factor_like_any_other(tmp_path):
    from delta_pin.study import run_study

    config = parse_config({"study": {"name": "schemes", "duration": 0.1, "replicates": 1,
                                     "controllers": ["pd_only"]},
                           "nominal": {"noise_variance": 0.0},
                           "sweep": [{"kind": "scheme", "levels": ["multirate", "rk4"]}]})
    records = run_study(config, tmp_path, progress=False)
    assert [r["task"]["scheme"] for r in records] == ["multirate", "rk4"]
    a, b = (np.array(r["metrics"]["ee_error_rms_mm"]) for r in records)
    assert abs(a - b) < 1e-3 * abs(a)  # two schemes, one motion
    assert SWEEPS["scheme"].choices(()) == ("multirate", "multistep", "rk4")


def test_the_reference_pages_are_generated():
    assert reference.stale_pages(ROOT / "docs" / "reference") == []


# --- contracts ------------------------------------------------------------------------------


def test_a_model_without_the_contract_is_refused_in_one_line():
    class Half:
        source = "mine"
        known_inertia = np.eye(3)

    with pytest.raises(ParameterError, match=r"^plant_model='Half' is invalid: expected a robot "
                                             r"model .*; it lacks idx_act, full_state, "
                                             r"dynamics, forward_dynamics, inverse_dynamics$"):
        simulate(Half(), None)
    check_robot_model(DeltaModel.from_parameters())  # meets it


def test_a_controller_that_is_not_one_is_refused(model):
    with pytest.raises(ParameterError, match=r"^controller='object' is invalid: expected a "
                                             r"delta_pin.controllers.Controller$"):
        simulate(model, object())


def _dob():
    spec = importlib.util.spec_from_file_location(
        "dob", ROOT / "studies" / "custom_controller" / "dob.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def _records(controller, model, period):
    settings = SimulationSettings(duration=0.06, sample_period=period, seed=3)
    reference_ = joint_reference(Circle(), model.geometry, settings.times())
    r = simulate(model, controller, reference_, settings)
    return r.tau.copy(), r.theta.copy()


@pytest.mark.parametrize("kind", list(KINDS) + ["dob"])
def test_a_controller_reused_at_another_period_gives_a_fresh_ones_records(kind, model):
    """reset(T) makes every period-dependent part anew: a controller run at 1 ms and then at
    5 ms gives, at 5 ms, the records of one built fresh for 5 ms (it kept the 1 ms
    discretisation before: the ESO's and the TDE's matrices, the filtered STO's lag)."""
    context = _context(model)
    if kind == "dob":
        make = _dob().make

        def build():
            return make(context, bandwidth=200.0)
    else:
        def build():
            return ControllerSpec(kind, kind, ()).build(context)
    reused = build()
    _records(reused, model, 1e-3)
    again = _records(reused, model, 5e-3)
    fresh = _records(build(), model, 5e-3)
    for a, b in zip(again, fresh, strict=True):
        assert np.array_equal(a, b), kind


def test_the_parameter_declaration_refuses_a_tuning_range_outside_its_range():
    from delta_pin.declarations import param

    with pytest.raises(ValueError, match="outside the valid range"):
        param(1.0, "-", (0.0, 2.0), "x", "log", (0.5, 3.0))
    with pytest.raises(ValueError, match="expected linear or log"):
        param(1.0, "-", (0.0, 2.0), "x", "cubic")


def test_a_kinds_tunable_parameters_all_have_ranges():
    from delta_pin.controllers import ControllerKind, PDGains

    for kind in KINDS.values():
        assert set(kind.tunable) <= {f.name for f in dataclasses.fields(kind.parameters)
                                     if f.metadata.get("tune")}
    with pytest.raises(ValueError, match=r"\['discretisation'\] have no tuning range"):
        ControllerKind("x", "x", PDGains, lambda c, p: None, ("kp", "discretisation"))
