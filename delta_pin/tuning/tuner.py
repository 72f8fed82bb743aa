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
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import multiprocessing
import os
import signal
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..console import Progress, note
from ..controllers.registry import ControllerSpec
from ..exceptions import DeltaPinError, ParameterError
from ..study.config import StudyConfig
from .objective import evaluate, mean_ci95, parse_objectives, torque_limit, tuning_seeds

#: Seconds a database server has to answer before the tuning gives up.
STORAGE_TIMEOUT_S = 5
#: TPE's random start-up trials before it models the objective.
STARTUP_TRIALS = 10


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
    try:
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": connect,
                                                              "pool_pre_ping": True})
    except Exception as exc:  # sqlalchemy and driver errors, whatever their class
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise ParameterError("--storage", url, f"a database Optuna can reach; it could not "
                                               f"be opened ({type(exc).__name__}: {reason})") \
            from None


def _sampler(plan: TuningPlan, worker: int = 0):
    import optuna

    return optuna.samplers.TPESampler(seed=plan.seed + worker, n_startup_trials=STARTUP_TRIALS,
                                      multivariate=True, constant_liar=True)


def _spec_for(plan: TuningPlan, params: dict[str, float]) -> ControllerSpec:
    spec = plan.config.setup.controller(plan.label)
    for name, value in params.items():
        spec = spec.with_parameter(name, float(value))
    return spec


def _load(plan: TuningPlan, worker: int = 0):
    import optuna

    return optuna.load_study(study_name=plan.study_name, storage=open_storage(plan.storage),
                             sampler=_sampler(plan, worker))


def _finished(study) -> list:
    import optuna

    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
    return sorted((t for t in study.get_trials(deepcopy=False) if t.state in done),
                  key=lambda t: t.number)


def _objective(plan: TuningPlan):
    limit = torque_limit(plan.config)

    def objective(trial) -> float | tuple[float, ...]:
        params = {d.name: trial.suggest_float(d.name, d.low, d.high, log=d.log)
                  for d in plan.dimensions}
        outcome = evaluate(plan.config, _spec_for(plan, params), plan.seeds, plan.objectives,
                           limit)
        trial.set_user_attr("errors_mm", list(outcome.errors_mm))
        trial.set_user_attr("failure", outcome.failure)
        return outcome.values[0] if len(outcome.values) == 1 else outcome.values

    return objective


def _work(plan: TuningPlan, worker: int, progress: bool) -> None:
    """One process's share: trials until the storage holds ``plan.trials`` finished ones."""
    _quiet_optuna()
    study = _load(plan, worker)
    objective = _objective(plan)
    bar = Progress(f"{plan.label} trials", plan.trials, progress and worker == 0, unit="trial")
    bar.update(len(_finished(study)))
    while len(_finished(study)) < plan.trials:
        study.optimize(objective, n_trials=1, catch=())
        bar.update(min(len(_finished(study)), plan.trials))
    bar.close()


def _worker_main(plan: TuningPlan, worker: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from ..study.executors import prepare_worker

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

    def hand_rule_error_ci(self) -> tuple[float, float]:
        """The hand rule's error over the same seeds [mm] (NaN when it failed)."""
        if self.hand_rule_failure:
            return math.nan, math.nan
        return mean_ci95(tuple(self.hand_rule.user_attrs["errors_mm"]))

    @property
    def hand_rule_failure(self) -> str | None:
        """Why the controller's own parameters failed the nominal point, or None."""
        return self.hand_rule.user_attrs.get("failure")

    def hand_rule_text(self) -> str:
        """The hand rule's result in words."""
        if self.hand_rule_failure:
            return f"fails ({self.hand_rule_failure})"
        hand, half = self.hand_rule_error_ci()
        return f"{hand:.3f} ± {half:.3f} mm"


def tune(config: StudyConfig, label: str, out: str | Path, trials: int = 30, seeds: int = 3,
         workers: int = 1, storage: str | None = None, objective: str = "error",
         params: tuple[str, ...] | None = None,
         ranges: dict[str, tuple[float, float]] | None = None, seed: int | None = None,
         progress: bool = True) -> TuningResult:
    """Tune ``label`` of ``config`` at its nominal point; trials are stored as they finish.

    Raises:
        ParameterError: for an unknown label (the message lists the study's), a parameter
            without a range, a range outside the declaration, bad counts, or a storage that
            cannot be reached.
        TuningError: when every trial failed (the storage is kept).

    """
    import optuna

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
                      url, f"{config.name}/{label}", config.seed if seed is None else seed)
    store = open_storage(url)
    study = optuna.create_study(study_name=plan.study_name, storage=store,
                                directions=["minimize"] * len(objectives),
                                sampler=_sampler(plan), load_if_exists=True)
    _check_same_plan(study, plan)
    if not study.trials:  # the hand rule first: the tuning can only improve on it
        resolved = spec.resolved()
        study.enqueue_trial({d.name: min(max(float(resolved[d.name]), d.low), d.high)
                             for d in dimensions})
    done = len(_finished(study))
    note(f"tuning {label}: {done} of {trials} trials stored, {max(trials - done, 0)} to run, "
         f"{len(plan.seeds)} seeds each, {len(dimensions)} parameters "
         f"({', '.join(d.name for d in dimensions)}), objective {objective}; storage {url}")
    _run_workers(plan, workers, progress)
    return result_of(plan, study)


def _check_same_plan(study, plan: TuningPlan) -> None:
    attrs = study.user_attrs
    mine = {"seeds": list(plan.seeds), "objectives": list(plan.objectives),
            "dimensions": [dataclasses.asdict(d) for d in plan.dimensions]}
    if not attrs:
        for key, value in mine.items():
            study.set_user_attr(key, value)
        return
    for key, value in mine.items():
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
        study.optimize(_objective(plan), n_trials=1, catch=())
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
    import optuna

    trials = tuple(_finished(study)[:plan.trials])
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE
                and t.user_attrs.get("failure") is None]
    if not complete:
        raise TuningError(f"every one of the {len(trials)} trials of {plan.label} failed "
                          f"(first: {trials[0].user_attrs.get('failure') if trials else '-'}); "
                          f"the nominal point may be out of reach; the trials are kept in "
                          f"{plan.storage}")
    if len(plan.objectives) == 1:
        best = (min(complete, key=lambda t: t.value),)
    else:
        front = [t for t in complete if not any(
            all(a <= b for a, b in zip(o.values, t.values, strict=True)) and o.values != t.values
            for o in complete)]
        best = tuple(sorted(front, key=lambda t: t.values[0]))
    hand = trials[0]
    return TuningResult(plan, trials, best, hand)


def stored_result(plan: TuningPlan) -> TuningResult:
    """The result held by a plan's storage (no trials run)."""
    return result_of(plan, _load(plan))


__all__ = ["Dimension", "TuningError", "TuningPlan", "TuningResult", "search_space",
           "tune"]
