"""Tuning after faults: a killed or interrupted trial, a resume, two processes at once.

Each fault is made in a child process of its own (a tuning killed by SIGKILL, one that
receives SIGINT inside a trial or inside Optuna's ``tell``), then the storage it left is
resumed here. What must hold: the hand rule is the controller's own parameters, not
whatever trial came first; no trial is drawn twice; the result equals an uninterrupted
tuning's; an interruption ends in one line and its exit status.
"""

import subprocess
import sys
import textwrap

import pytest

from delta_pin.study import parse_config
from delta_pin.tuning import tune
from delta_pin.tuning.tuner import HAND_RULE

DURATION_S = 0.3
STUDY = {"study": {"name": "tuning", "duration": DURATION_S, "replicates": 1, "seed": 4,
                   "controllers": ["pd_only"]},
         "nominal": {"noise_variance": 1e-3},
         "sweep": [{"kind": "noise", "levels": [0.0]}]}


def _config():
    return parse_config(STUDY)


def _hand_rule_kp() -> float:
    return float(_config().setup.controller("pd_only").resolved()["kp"])


def _child(tmp_path, body: str, *argv: str) -> subprocess.CompletedProcess:
    """Run ``delta-pin tune`` in a child after ``body`` (a fault) is patched in."""
    script = tmp_path / "child.py"
    script.write_text(textwrap.dedent(f"""
        import os, signal, sys, time
        import delta_pin.tuning.tuner as tuner
        {textwrap.indent(textwrap.dedent(body), '        ').strip()}
        from delta_pin.cli import main
        sys.exit(main(sys.argv[1:]))
    """))
    return subprocess.run([sys.executable, str(script), "tune", "--config",
                           str(_study_file(tmp_path)), "--controller", "pd_only",
                           "--out", str(tmp_path / "out"), "--params", "kp", "--seeds", "1",
                           "--quiet", *argv], capture_output=True, text=True, timeout=300)


def _study_file(folder):
    study = folder / "study.toml"
    study.write_text(f"""
[study]
name = "tuning"
duration = {DURATION_S}
replicates = 1
seed = 4
controllers = ["pd_only"]
[nominal]
noise_variance = 1e-3
[[sweep]]
kind = "noise"
levels = [0.0]
""")
    return study


@pytest.mark.slow
def test_a_resumed_tuning_repeats_no_trial_and_equals_an_uninterrupted_one(tmp_path):
    config = _config()
    tune(config, "pd_only", tmp_path / "a", trials=4, seeds=1, params=("kp",),
         progress=False)
    resumed = tune(config, "pd_only", tmp_path / "a", trials=8, seeds=1, params=("kp",),
                   progress=False)
    whole = tune(config, "pd_only", tmp_path / "b", trials=8, seeds=1, params=("kp",),
                 progress=False)
    drawn = [t.params["kp"] for t in resumed.trials]
    assert len(set(drawn)) == len(drawn) == 8
    assert drawn == [t.params["kp"] for t in whole.trials]


@pytest.mark.slow
def test_a_hand_rule_killed_by_sigkill_is_failed_and_run_again(tmp_path):
    done = _child(tmp_path, """
        def killed(*args, **kwargs):
            os.kill(os.getpid(), signal.SIGKILL)
        tuner.evaluate = killed
    """, "--trials", "3")
    assert done.returncode == -9, done.stderr
    result = tune(_config(), "pd_only", tmp_path / "out", trials=3, seeds=1, params=("kp",),
                  progress=False)
    assert result.hand_rule.user_attrs[HAND_RULE]
    assert result.hand_rule.params["kp"] == pytest.approx(_hand_rule_kp())
    assert result.best_error_ci()[0] <= result.hand_rule_error_ci()[0]
    assert len(result.trials) == 3


@pytest.mark.slow
@pytest.mark.parametrize("where", ["trial", "tell"])
def test_sigint_in_a_trial_or_in_optunas_tell_is_one_line_and_resumes(tmp_path, where):
    prelude, target = {"trial": ("", "tuner.evaluate"),
                       "tell": ("import optuna.study._optimize as optimize",
                                "optimize._tell_with_warning")}[where]
    fault = f"""
        {prelude}
        real = {target}
        def interrupted(*args, **kwargs):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
            return real(*args, **kwargs)
        {target} = interrupted
    """
    done = _child(tmp_path, fault, "--trials", "3")
    assert done.returncode == 130, done.stderr
    lines = done.stderr.strip().splitlines()
    assert "Traceback" not in done.stderr
    assert "stopped by SIGINT" in lines[-1] and "resume" in lines[-1]
    result = tune(_config(), "pd_only", tmp_path / "out", trials=3, seeds=1, params=("kp",),
                  progress=False)
    assert result.hand_rule.params["kp"] == pytest.approx(_hand_rule_kp())
    assert len(result.trials) == 3
    assert all("errors_mm" in t.user_attrs for t in result.trials)


@pytest.mark.slow
def test_two_tunings_started_together_on_one_storage_draw_no_trial_twice(tmp_path):
    import optuna

    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    children = []
    for k in range(2):
        (tmp_path / str(k)).mkdir()
        children.append(subprocess.Popen(
            [sys.executable, "-c", "import sys; from delta_pin.cli import main; "
             "sys.exit(main(sys.argv[1:]))", "tune", "--config",
             str(_study_file(tmp_path / str(k))), "--controller", "pd_only",
             "--out", str(tmp_path / str(k) / "out"), "--params", "kp", "--seeds", "1",
             "--trials", "6", "--storage", storage, "--quiet"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    for child in children:
        _, err = child.communicate(timeout=300)
        assert child.returncode == 0, err
    study = optuna.load_study(study_name="tuning/pd_only", storage=storage)
    drawn = [t.params["kp"] for t in study.trials
             if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(drawn) >= 6
    assert len(set(drawn)) == len(drawn)
    assert sum(bool(t.user_attrs.get(HAND_RULE)) for t in study.trials) == 1


@pytest.mark.slow
def test_a_hand_rule_enqueued_twice_by_two_processes_runs_once(tmp_path, monkeypatch):
    """The race above made certain: a second copy is enqueued after the first is."""
    import optuna

    import delta_pin.tuning.tuner as tuner

    real = tuner._ensure_hand_rule

    def racing(study, plan):
        real(study, plan)  # this process enqueues the hand rule; another that looked
        # before this one wrote enqueues it too
        study.enqueue_trial({"kp": _hand_rule_kp()}, user_attrs={HAND_RULE: True})

    monkeypatch.setattr(tuner, "_ensure_hand_rule", racing)
    result = tune(_config(), "pd_only", tmp_path, trials=3, seeds=1, params=("kp",),
                  progress=False)
    drawn = [t.params["kp"] for t in result.trials]
    assert len(set(drawn)) == len(drawn) == 3
    study = optuna.load_study(study_name="tuning/pd_only", storage=result.plan.storage)
    completed = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert sum(t.params["kp"] == pytest.approx(_hand_rule_kp()) for t in completed) == 1


def test_a_trial_another_process_finished_first_is_dropped_not_fatal():
    """Two processes that claimed one enqueued trial (SQLite ignores the row lock): the
    second to finish finds it COMPLETE; its result is dropped and the work goes on."""
    import optuna

    from delta_pin.tuning.tuner import optimize_one

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    study = optuna.create_study()

    def finished_elsewhere(trial):
        # What the other process did meanwhile: the same trial, told complete.
        study._storage.set_trial_state_values(trial._trial_id,
                                              optuna.trial.TrialState.COMPLETE, [1.0])
        return 2.0

    assert optimize_one(study, finished_elsewhere) is False
    assert [t.value for t in study.trials] == [1.0]  # the first result stands
    assert optimize_one(study, lambda trial: 3.0) is True
    with pytest.raises(ValueError, match="boom"):
        optimize_one(study, lambda trial: (_ for _ in ()).throw(ValueError("boom")))
