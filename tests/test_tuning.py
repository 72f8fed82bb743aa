"""Equal-budget tuning: search spaces, the objective, storage, resume and the outputs."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from delta_pin.cli import main
from delta_pin.exceptions import ParameterError
from delta_pin.study import parse_config, run_study
from delta_pin.tuning import TuningError, search_space, tune, write_tuning

#: Short runs keep a trial at a fraction of a second.
DURATION_S = 0.3


def _config(controllers=("pd_only", "linear_eso"), **study):
    return parse_config({"study": {"name": "tuning", "duration": DURATION_S, "replicates": 1,
                                   "seed": 4, "controllers": list(controllers), **study},
                         "nominal": {"noise_variance": 1e-3},
                         "sweep": [{"kind": "noise", "levels": [0.0]}]})


def test_search_space_comes_from_the_declarations():
    config = _config(controllers=("virtual_sensor",))
    space = search_space(config.setup.controller("virtual_sensor"))
    assert [d.name for d in space] == ["kp", "kd", "lambda1", "lambda2", "kt"]
    assert {d.name: d.log for d in space}["kt"] is False
    lam2 = next(d for d in space if d.name == "lambda2")
    assert (lam2.low, lam2.high, lam2.unit) == (100.0, 1e5, "rad/s^2")


@pytest.mark.parametrize("names, ranges, match", [
    (("gamma",), None, "a parameter of virtual_sensor"),
    (("x1_hat0",), None, "tuning range"),
    (("lambda2",), {"lambda2": (1.0, 1e12)}, "inside the declared range"),
    (("lambda2",), {"lambda2": (500.0, 100.0)}, "LOW < HIGH"),
    (("lambda2",), {"kp": (1.0, 2.0)}, "one of the tuned parameters"),
])
def test_bad_search_spaces_are_named(names, ranges, match):
    spec = _config(controllers=("virtual_sensor",)).setup.controller("virtual_sensor")
    with pytest.raises(ParameterError, match=match):
        search_space(spec, names, ranges)


def test_an_unknown_label_lists_the_studys(tmp_path):
    with pytest.raises(ParameterError, match=r"\['pd_only', 'linear_eso'\]"):
        tune(_config(), "mpc", tmp_path, trials=2, seeds=1, progress=False)


@pytest.mark.slow
def test_same_seed_same_trials_and_never_worse_than_the_hand_rule(tmp_path):
    config = _config()
    a = tune(config, "linear_eso", tmp_path / "a", trials=6, seeds=2, params=("bandwidth",),
             progress=False)
    b = tune(config, "linear_eso", tmp_path / "b", trials=6, seeds=2, params=("bandwidth",),
             progress=False)
    assert [t.params for t in a.trials] == [t.params for t in b.trials]
    assert [t.values for t in a.trials] == [t.values for t in b.trials]
    # The first trial is the hand rule (236.4 rad/s), so the best is at most its error.
    assert a.hand_rule.params["bandwidth"] == pytest.approx(236.41, abs=0.01)
    assert a.best_error_ci()[0] <= a.hand_rule_error_ci()[0]
    # Common random numbers: every trial ran on the same two seeds.
    assert len(set(a.plan.seeds)) == 2
    for t in a.trials:  # each trial ran both seeds, or says which one failed and why
        assert len(t.user_attrs["errors_mm"]) == 2 or t.user_attrs["failure"].startswith("seed")


@pytest.mark.slow
def test_an_interrupted_tuning_resumes_and_trials_count_the_total(tmp_path, monkeypatch):
    import delta_pin.tuning.tuner as tuner

    calls = []
    real = tuner.evaluate

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(tuner, "evaluate", counting)
    config = _config()
    tune(config, "pd_only", tmp_path, trials=3, seeds=1, params=("kp",), progress=False)
    result = tune(config, "pd_only", tmp_path, trials=5, seeds=1, params=("kp",),
                  progress=False)
    assert len(calls) == 5 and len(result.trials) == 5
    with pytest.raises(ParameterError, match="another seeds"):
        tune(config, "pd_only", tmp_path, trials=5, seeds=2, params=("kp",), progress=False)


@pytest.mark.slow
def test_two_workers_share_one_storage(tmp_path):
    result = tune(_config(), "pd_only", tmp_path, trials=6, seeds=1, params=("kp", "kd"),
                  workers=2, progress=False)
    assert len(result.trials) == 6
    assert [t.number for t in result.trials] == sorted(t.number for t in result.trials)


def test_a_storage_that_cannot_be_reached_is_one_line(tmp_path):
    with pytest.raises(ParameterError, match="--storage"):
        tune(_config(), "pd_only", tmp_path, trials=2, seeds=1,
             storage="sqlite:////nonexistent/folder/t.db", progress=False)


@pytest.mark.slow
def test_when_every_trial_fails_the_tuning_stops_and_keeps_its_storage(tmp_path, monkeypatch):
    import delta_pin.tuning.tuner as tuner

    monkeypatch.setattr(tuner, "torque_limit", lambda config: np.zeros(3))  # all exceed it
    with pytest.raises(TuningError, match="every one of the 3 trials"):
        tune(_config(), "pd_only", tmp_path, trials=3, seeds=1, params=("kp",),
             progress=False)
    assert (tmp_path / "tuning.db").stat().st_size > 0


@pytest.mark.slow
def test_two_objectives_give_a_pareto_front(tmp_path):
    result = tune(_config(), "linear_eso", tmp_path, trials=8, seeds=1,
                  params=("bandwidth", "kp"), objective="error,torque", progress=False)
    front = [t.values for t in result.best]
    assert front == sorted(front)  # by error; so torque falls along it
    assert all(b[1] <= a[1] for a, b in zip(front, front[1:], strict=False))
    paths = write_tuning(result, tmp_path)
    assert tmp_path / "pareto.png" in paths and tmp_path / "importance.png" in paths


@pytest.mark.slow
def test_the_fragment_is_a_study_table_with_its_provenance(tmp_path):
    config = _config()
    result = tune(config, "linear_eso", tmp_path / "t", trials=4, seeds=2,
                  params=("bandwidth",), progress=False)
    write_tuning(result, tmp_path / "t")
    fragment = tomllib.loads((tmp_path / "t" / "tuned.toml").read_text())
    table = fragment["controllers"]["linear_eso"]
    assert table["bandwidth"] == result.best_params["bandwidth"]
    assert table["tuned"]["trials"] == 4 and table["tuned"]["seeds"] == list(result.plan.seeds)
    (tmp_path / "tuned").mkdir()
    (tmp_path / "tuned" / "linear_eso.toml").write_text((tmp_path / "t" / "tuned.toml")
                                                        .read_text())
    study = tmp_path / "study.toml"
    study.write_text('include = ["tuned/*.toml"]\n[study]\nname = "inc"\nduration = 0.3\n'
                     'replicates = 1\ncontrollers = ["pd_only", "linear_eso"]\n'
                     '[[sweep]]\nkind = "noise"\nlevels = [0.0]\n')
    from delta_pin.study import load_config

    records = run_study(load_config(study), tmp_path / "out", progress=False)
    eso = records[1]["spec"]["controller"]
    assert eso["params"]["bandwidth"] == result.best_params["bandwidth"]
    assert eso["tuned"]["source"].startswith("delta-pin tune --controller linear_eso")


@pytest.mark.slow
def test_compare_tune_first_gives_every_controller_the_same_budget(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "first"\nduration = 0.3\nreplicates = 1\n'
                     'controllers = ["pd_only", "linear_eso"]\n'
                     '[[sweep]]\nkind = "payload"\nlevels = [0.0, 0.2]\n')
    out = tmp_path / "out"
    assert main(["compare", "--config", str(study), "--out", str(out), "--tune-first",
                 "--trials", "3", "--seeds", "2", "--quiet"]) == 0
    records = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]
    provenance = [r["spec"]["controller"]["tuned"] for r in records]
    assert {p["trials"] for p in provenance} == {3}
    assert len({tuple(p["seeds"]) for p in provenance}) == 1
    assert sorted(Path(p).name for p in (out / "tuned").glob("*.toml")) == [
        "linear_eso.toml", "pd_only.toml"]
    assert "tuned pd_only:" in capsys.readouterr().out


def test_cli_tune_errors_are_one_line(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "cli"\nduration = 0.3\nreplicates = 1\n'
                     'controllers = ["pd_only"]\n[[sweep]]\nkind = "noise"\nlevels = [0.0]\n')
    for argv, needle in (
            (["--controller", "eso"], "['pd_only']"),
            (["--controller", "pd_only", "--params", "lambda2"], "lambda2"),
            (["--controller", "pd_only", "--range", "kp=1:1e9"], "kp=1:1e+09"),
            (["--controller", "pd_only", "--range", "kp"], "kp"),
            (["--controller", "pd_only", "--objective", "torque"], "torque"),
            (["--controller", "pd_only", "--trials", "0"], "'0'")):
        status = main(["tune", "--config", str(study), "--out", str(tmp_path / "o"), *argv])
        err = capsys.readouterr().err.strip()
        assert status == 2 and len(err.splitlines()) == 1 and needle in err, err
