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


def test_the_torque_limit_is_a_constraint_that_keeps_the_measured_error():
    """An excess scales as 1 / limit (peak / L - 1), and the objective does not move."""
    from delta_pin.tuning.objective import evaluate

    config = _config()
    spec = config.setup.controller("pd_only")
    free = evaluate(config, spec, (1,), ("error",), np.full(3, np.inf))
    one = evaluate(config, spec, (1,), ("error",), np.full(3, 1.0))
    two = evaluate(config, spec, (1,), ("error",), np.full(3, 2.0))
    assert free.failure is one.failure is None
    assert one.values == free.values == two.values  # no cliff: the error stays the error
    assert free.torque_excess == -1.0 and free.over_limit is None
    peak = one.torque_excess + 1.0  # [N m] against a 1 N m limit
    assert two.torque_excess == pytest.approx(peak / 2.0 - 1.0, rel=1e-12)
    assert one.torque_excess > 0 and "exceeds the motor limit 1 N m" in one.over_limit


def test_the_result_is_the_best_trial_within_the_limit(tmp_path):
    import optuna

    from delta_pin.tuning.tuner import HAND_RULE, TuningPlan, result_of

    def trial(value, excess, **attrs):
        return optuna.trial.create_trial(
            params={"kp": value}, distributions={"kp": optuna.distributions.FloatDistribution(
                1.0, 100.0)}, value=value,
            user_attrs={"errors_mm": [value], "failure": None, "torque_excess": excess,
                        **attrs})

    study = optuna.create_study()
    study.add_trials([trial(5.0, -0.2, **{HAND_RULE: True}), trial(1.0, 0.3),
                      trial(3.0, 0.0), trial(2.0, 1e-9)])
    plan = TuningPlan(_config(), "pd_only", (), 4, (1,), ("error",), "memory", "t", 0)
    result = result_of(plan, study)
    assert result.best[0].value == 3.0  # 1.0 and 2.0 exceed the limit, 3.0 is at it


@pytest.mark.slow
def test_repeats_differ_only_in_the_sampler_seed_and_report_their_spread(tmp_path):
    """Repeat k is the single tuning seeded seed + k; the spread is over their scores."""
    import statistics

    from delta_pin.tuning import tune_repeated

    config = _config()
    repeated = tune_repeated(config, "pd_only", tmp_path / "r", 3, trials=6, seeds=1,
                             params=("kp",), seed=11, progress=False)
    alone = tune(config, "pd_only", tmp_path / "alone", trials=6, seeds=1, params=("kp",),
                 seed=12, progress=False)
    assert [r.plan.seed for r in repeated.results] == [11, 12, 13]
    assert [t.params for t in repeated.results[1].trials] == [t.params for t in alone.trials]
    scores = [min(t.value for t in r.trials  # within the torque limit, not failed
                  if not t.user_attrs["failure"] and t.user_attrs["torque_excess"] <= 0)
              for r in repeated.results]
    assert repeated.spread()["sd"] == pytest.approx(statistics.stdev(scores))
    assert repeated.best.best_error_ci()[0] == min(scores)
    from _figures import hidden_pixels

    import delta_pin.tuning.outputs as outputs

    drawn, real = {}, outputs.save
    with pytest.MonkeyPatch.context() as patch:  # keep each figure to look at it
        patch.setattr(outputs, "save", lambda fig, out, name, *a, **k: drawn.setdefault(
            name, fig) and real(fig, out, name, *a, **k))
        paths = write_tuning(repeated, tmp_path / "r")
    assert tmp_path / "r" / "convergence.png" in paths
    for name in ("history", "convergence"):  # every series drawn shows
        shown = hidden_pixels(drawn[name])
        assert len(shown) >= 3 and min(shown.values()) > 30, (name, shown)
    tuned = tomllib.loads((tmp_path / "r" / "tuned.toml").read_text())
    provenance = tuned["controllers"]["pd_only"]["tuned"]
    assert provenance["repeat_errors_mm"] == pytest.approx(scores)
    assert tuned["controllers"]["pd_only"]["kp"] == repeated.best.best_params["kp"]
