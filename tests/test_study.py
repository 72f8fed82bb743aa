import json

import pytest
from _markdown import assert_tables_parse

from delta_pin.cli import main
from delta_pin.study import (
    ConfigError,
    expand,
    load_config,
    parse_config,
    run_study,
    write_study_report,
)

TINY = {
    "study": {"name": "tiny", "duration": 0.3, "replicates": 2, "seed": 3,
              "tolerance_mm": 50.0, "controllers": ["pd_only", "virtual_sensor", "linear_eso"]},
    "nominal": {"noise_variance": 1e-3, "sample_period": 1e-3, "trajectory": "circle"},
    "sweep": [{"kind": "payload", "levels": [0.0, 0.5]}],
}


def _tiny(**study):
    data = json.loads(json.dumps(TINY))
    data["study"].update(study)
    return parse_config(data, "tiny.toml")


@pytest.mark.parametrize("mutate, key", [
    (lambda d: d["study"].update(colour="red"), "study.colour"),
    (lambda d: d["study"]["controllers"].append("mpc"), "study.controllers[3]"),
    (lambda d: d["sweep"][0]["levels"].append(-1.0), "sweep[0].levels[2]"),
    (lambda d: d["sweep"][0].update(kind="wind"), "sweep[0].kind"),
    (lambda d: d["nominal"].update(noise_variance=-1.0), "nominal.noise_variance"),
    (lambda d: d["nominal"].update(scheme="euler"), "nominal.scheme"),
    (lambda d: d["study"].update(replicates=2.5), "study.replicates"),
    (lambda d: d.pop("study"), "study"),
    (lambda d: d.update(extra={}), "extra"),
])
def test_config_errors_name_the_key(mutate, key):
    data = json.loads(json.dumps(TINY))
    mutate(data)
    with pytest.raises(ConfigError) as info:
        parse_config(data)
    assert info.value.key == key and key in str(info.value)


def test_committed_studies_load():
    for name in ("quick", "mismatch"):
        config = load_config(f"studies/{name}.toml")
        assert len(expand(config)) > 0


def test_the_plant_scheme_reaches_every_run():
    data = json.loads(json.dumps(TINY))
    data["nominal"]["scheme"] = "rk4"
    data["study"]["duration"] = 0.05
    config = parse_config(data)
    task = expand(config)[0]
    assert task.scheme == "rk4" and _tiny().scheme == "multirate"
    from delta_pin.study.execution import execute

    record = execute(task)
    assert record["error"] is None and record["task"]["scheme"] == "rk4"


def test_common_random_numbers_across_controllers():
    tasks = expand(_tiny())
    assert len(tasks) == 2 * 2 * 3
    by_cell = {}
    for t in tasks:
        by_cell.setdefault((t.kind, t.level_index, t.replicate), set()).add(t.seed)
    assert all(len(seeds) == 1 for seeds in by_cell.values())
    assert len({next(iter(s)) for s in by_cell.values()}) == len(by_cell)


@pytest.mark.slow
def test_tiny_study_end_to_end_and_rerun_is_identical(tmp_path):
    config = _tiny()
    a = run_study(config, tmp_path / "a", progress=False)
    paths = write_study_report(a, config, tmp_path / "a")
    assert {p.name for p in paths} >= {"results.csv", "report.md", "report.html",
                                       "heatmap.png", "cost.png", "error_payload.png"}
    rows = (tmp_path / "a" / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 12
    b = run_study(config, tmp_path / "b", progress=False)
    write_study_report(b, config, tmp_path / "b")
    assert (tmp_path / "a" / "results.csv").read_bytes() == \
        (tmp_path / "b" / "results.csv").read_bytes()
    report = (tmp_path / "a" / "report.md").read_text()
    assert "## Ranking" in report and "linear_eso" in report


def test_resume_reruns_only_missing_runs(tmp_path, monkeypatch):
    import delta_pin.study.executors as runner

    config = _tiny()
    run_study(config, tmp_path, progress=False)
    removed = sorted((tmp_path / "runs").glob("*.json"))[:2]
    for path in removed:
        path.unlink()
    calls = []
    real = runner.execute

    def counting(task, setup=None):
        calls.append(task.run_id)
        return real(task, setup)

    monkeypatch.setattr(runner, "execute", counting)
    records = run_study(config, tmp_path, progress=False)
    assert sorted(calls) == sorted(p.stem for p in removed)
    assert len(records) == 12


def test_failed_run_is_recorded_and_others_go_on(tmp_path, monkeypatch):
    import delta_pin.study.execution as grid

    real = grid._context

    def broken(task, setup, plant, friction):
        if task.controller == "linear_eso" and task.level_index == 1:
            raise RuntimeError("injected failure")
        return real(task, setup, plant, friction)

    monkeypatch.setattr(grid, "_context", broken)
    records = run_study(_tiny(), tmp_path, progress=False)
    failed = [r for r in records if r["error"]]
    assert len(failed) == 2 and all("injected failure" in r["error"] for r in failed)
    assert sum(r["metrics"] is not None for r in records) == 10


def test_two_workers_give_the_same_results(tmp_path):
    config = _tiny(controllers=["pd_only", "virtual_sensor"])
    one = run_study(config, tmp_path / "one", workers=1, progress=False)
    two = run_study(config, tmp_path / "two", workers=2, progress=False)
    assert [r["metrics"] for r in one] == [r["metrics"] for r in two]


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    config = _tiny(controllers=["pd_only", "linear_eso"])
    local = run_study(config, tmp_path / "local", progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = run_study(config, tmp_path / "dask", scheduler=cluster.scheduler_address,
                           progress=False)
    assert [r["metrics"] for r in local] == [r["metrics"] for r in remote]


@pytest.mark.slow
def test_cli_compare(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "cli"\nduration = 0.2\nreplicates = 1\n'
                     'controllers = ["pd_only"]\n[[sweep]]\nkind = "noise"\nlevels = [0.0]\n')
    assert main(["compare", "--config", str(study), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    assert (tmp_path / "o" / "report.html").exists()
    report = (tmp_path / "o" / "report.md").read_text()
    assert assert_tables_parse(report) == 3  # ranking, how sure (IQM), cells
    assert "plant_backend" in (tmp_path / "o" / "results.csv").read_text().splitlines()[0]
    out = capsys.readouterr().out
    assert "1. pd_only" in out and f"report: {tmp_path / 'o' / 'report.md'}" in out
    study.write_text('[study]\ncontrollers = ["nope"]\n[[sweep]]\nkind = "noise"\n'
                     'levels = [0.0]\n')
    assert main(["compare", "--config", str(study), "--out", str(tmp_path / "p")]) == 2


@pytest.mark.slow
def test_report_only_from_a_partial_study(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "part"\nduration = 0.2\nreplicates = 1\n'
                     'controllers = ["pd_only", "linear_eso"]\n'
                     '[[sweep]]\nkind = "noise"\nlevels = [0.0, 1e-4]\n'
                     '[[sweep]]\nkind = "payload"\nlevels = [0.5]\n')
    out = tmp_path / "o"
    assert main(["compare", "--config", str(study), "--out", str(out), "--quiet"]) == 0
    for path in (out / "runs").glob("payload-*.json"):
        path.unlink()
    assert main(["compare", "--config", str(study), "--out", str(out), "--report-only"]) == 0
    report = (out / "report.md").read_text()
    assert "**Partial:** 4 of the 6 planned runs" in report
    assert not (out / "runs").joinpath("payload-0-r0-pd_only.json").exists()  # none were run
    assert main(["compare", "--config", str(study), "--out", str(tmp_path / "empty"),
                 "--report-only"]) == 2
