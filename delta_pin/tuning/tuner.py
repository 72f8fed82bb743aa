"""Equal-budget tuning of one controller of a study, on Optuna.

Every controller gets the same optimiser (Optuna's TPE sampler, seeded; for two objectives
its multi-objective form), the same number of trials and the same noise seeds. The first
trial is the controller's own parameters (the hand rule), so the result is never worse
than where it started, and the report shows both.

The trials live in an Optuna RDB storage, by default a SQLite file in the output folder:
an interrupted tuning resumes, and ``trials`` counts the total, not the increment.
``storage`` may name any database Optuna reaches, so several processes or machines can
work on one tuning; ``workers`` starts that many local processes on it. The analysis reads
the first ``trials`` finished trials by number, so the budget is exact even when parallel
workers overshoot it by a trial or two.

What an interruption leaves is never mistaken for a result:

- a trial counts once it is COMPLETE with its errors stored; one stopped by Ctrl-C (FAIL,
  no errors) is run again, and one whose process was killed (left RUNNING) is failed on
  the next start when its process, on this host, is gone (heartbeats fail those of other
  hosts after :data:`HEARTBEAT_GRACE_S`);
- the hand rule is the trial marked ``hand_rule``, enqueued again until one finishes, never
  "the first trial" (which after a kill may be a random one);
- the sampler draws each trial from a seed of the study's seed and the trial's number, so
  a resumed tuning, or two processes on one storage, never repeat a trial, and an
  uninterrupted tuning is reproducible.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import logging
import math
import multiprocessing
import os
import signal
import socket
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..console import Progress, note
from ..controllers.registry import ControllerSpec
from ..exceptions import DeltaPinError, ParameterError
from ..study.config import StudyConfig
from ..study.executors import Signalled, signals_raise
from .objective import evaluate, mean_ci95, parse_objectives, torque_limit, tuning_seeds

#: Seconds a database server has to answer before the tuning gives up.
STORAGE_TIMEOUT_S = 5
#: TPE's random start-up trials before it models the objective.
STARTUP_TRIALS = 10
#: Seconds between a running trial's heartbeats in the storage.
HEARTBEAT_S = 30
#: Seconds without a heartbeat after which another process fails a RUNNING trial.
HEARTBEAT_GRACE_S = 120
#: The user attribute that marks the hand-rule trial.
HAND_RULE = "hand_rule"


class TuningError(DeltaPinError):
    """A tuning cannot start or cannot go on; the message says why and what is kept."""


@dataclass(frozen=True)
class Dimension:
    """One tuned parameter: its name, range, scale and unit."""

    name: str
    low: float
    high: float
    log: bool
    unit: str


def search_space(spec: ControllerSpec, names: tuple[str, ...] | None = None,
                 ranges: dict[str, tuple[float, float]] | None = None) -> tuple[Dimension, ...]:
    """The dimensions to search: ``names`` (default: the kind's tunable ones) and ranges.

    Raises:
        ParameterError: for a parameter that is not declared, has no tuning range, or a
            range outside its declaration.

    """
    declaration = spec.declaration
    if declaration is None:
        raise ParameterError("--controller", spec.label, "a controller whose parameters are "
                             "declared (a factory needs a 'parameters' dataclass)")
    fields = {f.name: f for f in dataclasses.fields(declaration)}
    names = tuple(names) if names else spec.tunable
    if not names:
        raise ParameterError("--params", "", f"names of {spec.label}'s parameters; it declares "
                                              "no tunable ones")
    ranges = ranges or {}
    for key in ranges:
        if key not in names:
            raise ParameterError("--range", key, f"one of the tuned parameters {list(names)}")
    out = []
    for name in names:
        if name not in fields:
            raise ParameterError("--params", name, f"a parameter of {spec.label}: "
                                                   f"{sorted(fields)}")
        meta = fields[name].metadata
        valid, tune = meta["valid"], meta.get("tune")
        lo, hi = ranges.get(name, tune or (None, None))
        if lo is None:
            raise ParameterError("--params", name, "a parameter with a tuning range (give one "
                                                   f"with --range {name}=LOW:HIGH)")
        if not (valid[0] <= lo < hi <= valid[1]):
            raise ParameterError("--range", f"{name}={lo:g}:{hi:g}",
                                 f"LOW < HIGH inside the declared range [{valid[0]:g}, "
                                 f"{valid[1]:g}] {meta['unit']}")
        log = meta["scale"] == "log"
        if log and lo <= 0:
            lo = max(lo, hi * 1e-6)
        out.append(Dimension(name, float(lo), float(hi), log, meta["unit"]))
    return tuple(out)


@dataclass(frozen=True)
class TuningPlan:
    """Everything a tuning process needs (plain data: it travels to worker processes)."""

    config: StudyConfig
    label: str
    dimensions: tuple[Dimension, ...]
    trials: int
    seeds: tuple[int, ...]
    objectives: tuple[str, ...]
    storage: str
    study_name: str
    seed: int


def _quiet_optuna() -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    logging.getLogger("sqlalchemy").setLevel(logging.ERROR)


def open_storage(url: str):
    """An Optuna RDB storage at ``url``, or a one-line error within a few seconds."""
    import optuna

    connect = {"timeout": 30} if url.startswith("sqlite") else {
        "connect_timeout": STORAGE_TIMEOUT_S}
    for attempt in range(2):
        try:
            return optuna.storages.RDBStorage(
                url, engine_kwargs={"connect_args": connect, "pool_pre_ping": True},
                heartbeat_interval=HEARTBEAT_S, grace_period=HEARTBEAT_GRACE_S)
        except Exception as exc:  # sqlalchemy and driver errors, whatever their class
            if attempt == 0 and "already exists" in str(exc):
                continue  # another process created the tables meanwhile: open them
            reason = " ".join(str(exc).split())[:200] or type(exc).__name__
            raise ParameterError("--storage", url, f"a database Optuna can reach; it could "
                                                   f"not be opened ({type(exc).__name__}: "
                                                   f"{reason})") from None
    raise AssertionError("unreachable")


def trial_seed(seed: int, number: int) -> int:
    """The sampler's seed for trial ``number`` of a tuning seeded ``seed`` (32 bits)."""
    digest = hashlib.sha256(f"{seed}/trial/{number}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def torque_constraint(trial) -> tuple[float]:
    """The trial's torque excess, peak / limit - 1 (feasible at or below 0).

    The objective gives it to Optuna (``Trial.set_constraint``: TPE ranks infeasible trials
    by it); a trial stored before the limit was a constraint, or one that failed, counts as
    feasible.
    """
    return (float(trial.user_attrs.get("torque_excess", 0.0)),)


def feasible(trial) -> bool:
    """Whether a finished trial kept every joint within the motors' torque limit."""
    return torque_constraint(trial)[0] <= 0.0


def _sampler(plan: TuningPlan):
    import optuna

    class TrialSeededTPE(optuna.samplers.BaseSampler):
        """Optuna's TPE, seeded afresh for each trial from the trial's number.

        TPE keeps no state between trials but its random stream; seeding that from the
        trial's number (unique in the storage) makes every trial's draw its own, whatever
        process or session runs it.
        """

        def __init__(self) -> None:
            self._tpe = self._make(0)

        @staticmethod
        def _make(number: int):
            return optuna.samplers.TPESampler(
                seed=trial_seed(plan.seed, number), n_startup_trials=STARTUP_TRIALS,
                multivariate=True, constant_liar=True)

        def before_trial(self, study, trial) -> None:
            self._tpe = self._make(trial.number)
            self._tpe.before_trial(study, trial)

        def infer_relative_search_space(self, study, trial):
            return self._tpe.infer_relative_search_space(study, trial)

        def sample_relative(self, study, trial, search_space):
            return self._tpe.sample_relative(study, trial, search_space)

        def sample_independent(self, study, trial, param_name, param_distribution):
            return self._tpe.sample_independent(study, trial, param_name,
                                                param_distribution)

        def after_trial(self, study, trial, state, values) -> None:
            self._tpe.after_trial(study, trial, state, values)

    return TrialSeededTPE()


def _spec_for(plan: TuningPlan, params: dict[str, float]) -> ControllerSpec:
    spec = plan.config.setup.controller(plan.label)
    for name, value in params.items():
        spec = spec.with_parameter(name, float(value))
    return spec


def _load(plan: TuningPlan):
    import optuna

    return optuna.load_study(study_name=plan.study_name, storage=open_storage(plan.storage),
                             sampler=_sampler(plan))


def _finished(study) -> list:
    """The trials that count: COMPLETE with their errors stored, by number."""
    import optuna

    return sorted((t for t in study.get_trials(deepcopy=False)
                   if t.state == optuna.trial.TrialState.COMPLETE
                   and "errors_mm" in t.user_attrs), key=lambda t: t.number)


def _owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _gone(owner: str) -> bool:
    """Whether ``owner`` (``host:pid``) is a process of this host that no longer runs."""
    host, _, pid = owner.rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return False


def fail_abandoned(study) -> int:
    """Fail the RUNNING trials whose process, on this host, is gone; how many."""
    import optuna

    running = optuna.trial.TrialState.RUNNING
    failed = 0
    for trial in study.get_trials(deepcopy=False, states=(running,)):
        if _gone(trial.user_attrs.get("owner", "")):
            with contextlib.suppress(Exception):  # another process failed it first
                study._storage.set_trial_state_values(trial._trial_id,
                                                      optuna.trial.TrialState.FAIL)
                failed += 1
    return failed


def _ensure_hand_rule(study, plan: TuningPlan) -> None:
    """Enqueue the hand rule unless a hand-rule trial is finished, waiting or running."""
    import optuna

    live = (optuna.trial.TrialState.WAITING, optuna.trial.TrialState.RUNNING)
    for trial in study.get_trials(deepcopy=False):
        if trial.user_attrs.get(HAND_RULE) and (
                trial.state in live or (trial.state == optuna.trial.TrialState.COMPLETE
                                        and "errors_mm" in trial.user_attrs)):
            return
    resolved = plan.config.setup.controller(plan.label).resolved()
    study.enqueue_trial({d.name: min(max(float(resolved[d.name]), d.low), d.high)
                         for d in plan.dimensions}, user_attrs={HAND_RULE: True})


def _earlier_hand_rule(trial) -> bool:
    """Whether a hand-rule trial numbered before ``trial`` is live or finished."""
    import optuna

    failed = (optuna.trial.TrialState.FAIL,)
    return any(t.user_attrs.get(HAND_RULE) and t.number < trial.number and t.state not in failed
               for t in trial.study.get_trials(deepcopy=False))


class _DuplicateHandRule(Exception):
    """A trial that is a second copy of the hand rule: failed unrun, seen by no sampler."""


def _objective(plan: TuningPlan):
    limit = torque_limit(plan.config)

    def objective(trial) -> float | tuple[float, ...]:
        trial.set_user_attr("owner", _owner())
        if trial.user_attrs.get(HAND_RULE) and _earlier_hand_rule(trial):
            # Two processes started together can each enqueue the hand rule (each looked
            # before the other wrote); the later copy stops here, drawn by nobody.
            trial.set_user_attr(HAND_RULE, False)
            trial.set_user_attr("duplicate_of_hand_rule", True)
            raise _DuplicateHandRule("a copy of the hand rule enqueued by another process")
        params = {d.name: trial.suggest_float(d.name, d.low, d.high, log=d.log)
                  for d in plan.dimensions}
        outcome = evaluate(plan.config, _spec_for(plan, params), plan.seeds, plan.objectives,
                           limit)
        trial.set_user_attr("errors_mm", list(outcome.errors_mm))
        trial.set_user_attr("failure", outcome.failure)
        trial.set_user_attr("torque_excess", outcome.torque_excess)
        trial.set_constraint("torque_excess", outcome.torque_excess)  # TPE's constraint
        trial.set_user_attr("over_limit", outcome.over_limit)
        return outcome.values[0] if len(outcome.values) == 1 else outcome.values

    return objective


def _work(plan: TuningPlan, worker: int, progress: bool) -> None:
    """One process's share: trials until the storage holds ``plan.trials`` finished ones."""
    _quiet_optuna()
    study = _load(plan)
    objective = _objective(plan)
    bar = Progress(f"{plan.label} trials", plan.trials, progress and worker == 0, unit="trial")
    bar.update(len(_finished(study)))
    while len(_finished(study)) < plan.trials:
        optimize_one(study, objective)
        bar.update(min(len(_finished(study)), plan.trials))
    bar.close()


def optimize_one(study, objective) -> bool:
    """One trial of ``study``; False when another process finished the same trial first.

    Two processes on one SQLite storage can both claim the same enqueued trial (SQLite
    ignores the row lock Optuna's claim relies on): both run it with its fixed
    parameters, the first to finish stores it, and Optuna refuses the second's result
    ("Cannot tell a COMPLETE trial"). The stored result is the same evaluation; the
    second is dropped, and the process goes on to its next trial.
    """
    try:
        study.optimize(objective, n_trials=1, catch=(_DuplicateHandRule,))
    except ValueError as exc:
        if not str(exc).startswith(_ALREADY_FINISHED):
            raise
        return False
    return True


#: How Optuna refuses the result of a trial another process has finished.
_ALREADY_FINISHED = ("Cannot tell a COMPLETE trial", "Cannot tell a FAIL trial",
                     "Cannot tell a PRUNED trial")


def _worker_main(plan: TuningPlan, worker: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from ..study.local_pool import prepare_worker

    prepare_worker(os.getppid())
    try:
        _work(plan, worker, False)
    except Exception as exc:  # one line from the worker; the parent reports its status
        print(f"delta-pin: tuning worker {worker}: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        os._exit(1)


@dataclass(frozen=True)
class TuningResult:
    """A finished tuning: its plan, the trials used and the best one."""

    plan: TuningPlan
    trials: tuple  # optuna FrozenTrial, the first plan.trials finished ones
    best: tuple  # the best trial (one) or the Pareto front (two objectives)
    hand_rule: object  # the first trial: the controller's own parameters

    @property
    def best_params(self) -> dict[str, float]:
        """The best parameters (for two objectives: the front's lowest error)."""
        return dict(self.best[0].params)

    def best_error_ci(self) -> tuple[float, float]:
        """The best trial's error over the seeds: mean and 95 % half-width [mm]."""
        return mean_ci95(tuple(self.best[0].user_attrs["errors_mm"]))

    @property
    def hand_rule_stopped(self) -> str | None:
        """Why a run of the hand rule stopped (it then has no error), or None."""
        return self.hand_rule.user_attrs.get("failure")

    def hand_rule_error_ci(self) -> tuple[float, float]:
        """The hand rule's error over the same seeds [mm] (NaN when a run stopped)."""
        if self.hand_rule_stopped:
            return math.nan, math.nan
        return mean_ci95(tuple(self.hand_rule.user_attrs["errors_mm"]))

    @property
    def hand_rule_failure(self) -> str | None:
        """Why the controller's own parameters failed the nominal point, or None.

        A run that stopped, or one whose torque exceeded the motors' limit.
        """
        attrs = self.hand_rule.user_attrs
        return attrs.get("failure") or attrs.get("over_limit")

    def hand_rule_text(self) -> str:
        """The hand rule's result in words."""
        attrs = self.hand_rule.user_attrs
        if self.hand_rule_stopped:
            return f"fails ({self.hand_rule_stopped})"
        hand, half = self.hand_rule_error_ci()
        over = f", over the torque limit ({attrs['over_limit']})" if attrs.get("over_limit") \
            else ""
        return f"{hand:.3f} ± {half:.3f} mm{over}"


def tune(config: StudyConfig, label: str, out: str | Path, trials: int = 30, seeds: int = 3,
         workers: int = 1, storage: str | None = None, objective: str = "error",
         params: tuple[str, ...] | None = None,
         ranges: dict[str, tuple[float, float]] | None = None, seed: int | None = None,
         progress: bool = True, study_suffix: str = "") -> TuningResult:
    """Tune ``label`` of ``config`` at its nominal point; trials are stored as they finish.

    ``study_suffix`` is appended to the name the storage keeps the tuning under
    (``<study>/<label>``), so that repeats can share one storage.

    Raises:
        ParameterError: for an unknown label (the message lists the study's), a parameter
            without a range, a range outside the declaration, bad counts, or a storage that
            cannot be reached.
        TuningError: when every trial failed (the storage is kept).

    """
    _quiet_optuna()
    if label not in config.controllers:
        raise ParameterError("--controller", label, f"one of the study's controllers "
                                                    f"{list(config.controllers)}")
    for name, value, lo in (("--trials", trials, 1), ("--seeds", seeds, 1),
                            ("--workers", workers, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise ParameterError(name, value, f"an integer >= {lo}")
    objectives = parse_objectives(objective)
    spec = config.setup.controller(label)
    dimensions = search_space(spec, params, ranges)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("--out", str(out), "a folder to write into (this is a file)")
    out.mkdir(parents=True, exist_ok=True)
    url = storage or f"sqlite:///{(out / 'tuning.db').resolve()}"
    plan = TuningPlan(config, label, dimensions, trials, tuning_seeds(config, seeds), objectives,
                      url, f"{config.name}/{label}{study_suffix}",
                      config.seed if seed is None else seed)
    study = _create(plan, len(objectives))
    _check_same_plan(study, plan)
    abandoned = fail_abandoned(study)
    _ensure_hand_rule(study, plan)  # the tuning can only improve on the hand rule
    done = len(_finished(study))
    again = f"; {abandoned} abandoned trial(s) failed, to run again" if abandoned else ""
    note(f"tuning {label}: {done} of {trials} trials stored, {max(trials - done, 0)} to run, "
         f"{len(plan.seeds)} seeds each, {len(dimensions)} parameters "
         f"({', '.join(d.name for d in dimensions)}), objective {objective}; storage {url}"
         f"{again}")
    with signals_raise() as seen:
        try:
            _run_workers(plan, workers, progress)
        except Signalled as sig:
            raise _interrupted(plan, sig.signum, study) from None
        except Exception:
            if seen:  # an error the signal caused inside Optuna (its tell's UnboundLocalError)
                raise _interrupted(plan, seen[0], study) from None
            raise
    return result_of(plan, study)


def _create(plan: TuningPlan, objectives: int):
    """The plan's Optuna study, created or loaded (two processes may create it at once)."""
    import optuna

    for attempt in range(2):
        try:
            return optuna.create_study(study_name=plan.study_name,
                                       storage=open_storage(plan.storage),
                                       directions=["minimize"] * objectives,
                                       sampler=_sampler(plan), load_if_exists=True)
        except optuna.exceptions.DuplicatedStudyError:
            if attempt:
                raise
        except Exception as exc:  # "already exists" from a table or row created meanwhile
            if attempt or "already exists" not in str(exc) and "UNIQUE" not in str(exc):
                raise
    raise AssertionError("unreachable")


def _interrupted(plan: TuningPlan, signum: int, study):
    """The interruption a stopped tuning ends in, saying what is stored."""
    from ..exceptions import StudyInterrupted

    try:
        done = len(_finished(study))
    except Exception:  # the storage itself may be what the signal cut
        done = -1
    stored = f"{done} of {plan.trials} trials are stored" if done >= 0 else "finished trials " \
        "are stored"
    return StudyInterrupted(f"tuning of {plan.label} stopped by "
                            f"{signal.Signals(signum).name}: {stored} in {plan.storage}; run "
                            "the same command again to resume", 128 + signum, max(done, 0))


def _check_same_plan(study, plan: TuningPlan) -> None:
    """Record the plan in the storage, or refuse one that holds another.

    Key by key: a key not there yet is written (two processes creating one storage at once
    write the same values), a key there must be this plan's.
    """
    attrs = study.user_attrs
    mine = {"seeds": list(plan.seeds), "objectives": list(plan.objectives),
            "dimensions": [dataclasses.asdict(d) for d in plan.dimensions]}
    for key, value in mine.items():
        if key not in attrs:
            study.set_user_attr(key, value)
            continue
        if attrs.get(key) != value:
            raise ParameterError("--out", plan.storage, f"a storage of the same tuning; it holds "
                                                        f"another {key} ({attrs.get(key)}); use "
                                                        "another --out or --storage")


def _run_workers(plan: TuningPlan, workers: int, progress: bool) -> None:
    if workers == 1:
        _work(plan, 0, progress)
        return
    import optuna

    study = _load(plan)
    waiting = optuna.trial.TrialState.WAITING
    if any(t.state == waiting for t in study.get_trials(deepcopy=False)):
        # The enqueued hand rule runs here, alone: two workers popping one waiting trial
        # from SQLite can both claim it.
        _quiet_optuna()
        study.optimize(_objective(plan), n_trials=1, catch=(_DuplicateHandRule,))
    ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    procs = [ctx.Process(target=_worker_main, args=(plan, k), daemon=True)
             for k in range(1, workers)]
    for proc in procs:
        proc.start()
    try:
        _work(plan, 0, progress)  # this process is worker 0
        for proc in procs:
            proc.join()
    finally:
        for proc in procs:
            if proc.is_alive():
                with contextlib.suppress(Exception):
                    proc.kill()
    bad = [p.exitcode for p in procs if p.exitcode not in (0, None)]
    if bad:
        raise TuningError(f"{len(bad)} tuning worker(s) ended with exit status {bad}; the "
                          f"finished trials are kept in {plan.storage}")


def result_of(plan: TuningPlan, study) -> TuningResult:
    """The result of a stored tuning (the first ``plan.trials`` finished trials)."""
    finished = _finished(study)
    hands = [t for t in finished if t.user_attrs.get(HAND_RULE)]
    if not hands:
        raise TuningError(f"the hand-rule trial of {plan.label} has not finished (another "
                          f"process may still run it); the trials are kept in "
                          f"{plan.storage}; run the same command again")
    hand = hands[0]
    others = [t for t in finished if t is not hand][:plan.trials - 1]
    trials = tuple(sorted([hand, *others], key=lambda t: t.number))
    complete = [t for t in trials if t.user_attrs.get("failure") is None and feasible(t)]
    if not complete:
        first = trials[0].user_attrs if trials else {}
        raise TuningError(f"every one of the {len(trials)} trials of {plan.label} failed or "
                          f"exceeded the torque limit (first: "
                          f"{first.get('failure') or first.get('over_limit') or '-'}); the "
                          f"nominal point may be out of reach; the trials are kept in "
                          f"{plan.storage}")
    if len(plan.objectives) == 1:
        best = (min(complete, key=lambda t: t.value),)
    else:
        front = [t for t in complete if not any(
            all(a <= b for a, b in zip(o.values, t.values, strict=True)) and o.values != t.values
            for o in complete)]
        best = tuple(sorted(front, key=lambda t: t.values[0]))
    return TuningResult(plan, trials, best, hand)


def stored_result(plan: TuningPlan) -> TuningResult:
    """The result held by a plan's storage (no trials run)."""
    return result_of(plan, _load(plan))


__all__ = ["Dimension", "TuningError", "TuningPlan", "TuningResult", "search_space",
           "tune"]
