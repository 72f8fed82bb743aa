"""The 3D animation page: its scene against the run, offline, and drawn by a real browser."""

import base64
import json
import re

import numpy as np
import pytest
import umsgpack

from delta_pin.cli import main
from delta_pin.exceptions import ParameterError
from delta_pin.io.browser import find_chromium, screenshot
from delta_pin.reports.animation import AnimationSettings, animation_html
from delta_pin.reproduction import run_reproduction

#: The visuals' placements come from Pinocchio's kinematics at the assembled configuration,
#: the logged platform from the simulator's; both are the same closed chain to round-off.
PLACEMENT_TOL = 1e-9
#: The paths are drawn in float32.
LINE_TOL = 1e-7
CHROMIUM = find_chromium()


@pytest.fixture(scope="module")
def run():
    rep = run_reproduction(duration=1.0, progress=False, only=["virtual_sensor"])
    return rep.runs["virtual_sensor"].result


@pytest.fixture(scope="module")
def page(run):
    return animation_html(run, run.plant_model(), AnimationSettings(fps=50))


def _commands(page: str) -> list[dict]:
    blobs = json.loads(re.search(r"var blobs = (\[.*?\]);", page).group(1))
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_the_platform_moves_as_the_run_logged_it(run, page):
    commands = _commands(page)
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    assert commands[-1] is anim  # after every object it binds to
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    platform = clips["/meshcat/delta/visuals/platform_0"]
    assert platform["fps"] == 50
    (position,) = [tr for tr in platform["tracks"] if tr["name"] == ".position"]
    frames = np.array([k["time"] for k in position["keys"]])
    values = np.array([k["value"] for k in position["keys"]])
    # One frame per 20 samples of the 1 kHz run, and the last sample.
    samples = np.append(np.arange(0, run.n, 20), run.n - 1)
    assert np.array_equal(frames, np.arange(len(samples)))
    assert np.allclose(frames[:-1] / 50.0, run.t[samples[:-1]], atol=1e-12)
    assert np.max(np.abs(values - run.platform[samples])) < PLACEMENT_TOL
    # The paths: the reference and the platform's, at the frames' samples.
    objects = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}
    for name, logged in (("reference", run.platform_ref), ("platform", run.platform)):
        geometry = objects[f"/meshcat/paths/{name}"]["geometries"][0]
        raw = geometry["data"]["attributes"]["position"]["array"]
        points = np.frombuffer(raw.data, dtype=np.float32).reshape(-1, 3)
        assert np.max(np.abs(points - logged[samples])) < LINE_TOL


def test_the_page_is_self_contained(page):
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", page)
    assert "fetch(" not in page.split("var viewer")[1]  # the scene is inline, not fetched
    assert "Animations" in page  # meshcat's play/pause/time controls


def test_a_run_that_stopped_says_when(run, page):
    stopped = run.truncated(500, "UnreachableError: the platform left the workspace")
    text = animation_html(stopped, run.plant_model())
    assert "the run stopped at 0.499 s</b>: UnreachableError" in text
    assert "the run stopped" not in page


def test_bad_settings_are_refused():
    with pytest.raises(ParameterError, match="fps=0.0 is invalid"):
        AnimationSettings(fps=0.0)


@pytest.mark.slow
def test_animate_writes_a_page_for_a_saved_run_and_for_a_study_record(run, tmp_path, capsys):
    run.save(tmp_path / "runs" / "vs")
    assert main(["animate", str(tmp_path / "runs" / "vs.npz"),
                 "--out", str(tmp_path / "vs.html")]) == 0
    assert "self-contained" in capsys.readouterr().out
    assert _commands((tmp_path / "vs.html").read_text())
    study = tmp_path / "study.toml"
    study.write_text("[study]\nname = 'tiny'\nduration = 0.3\nreplicates = 1\n"
                     "controllers = ['pd_only']\n[[sweep]]\nkind = 'payload'\n"
                     "levels = [0.0]\n")
    assert main(["compare", "--config", str(study), "--out", str(tmp_path / "s"), "--quiet",
                 "--animate", "payload-0-r0-pd_only"]) == 0
    report = (tmp_path / "s" / "report.md").read_text()
    assert "[run payload-0-r0-pd_only in 3D](animation_payload-0-r0-pd_only.html)" in report
    html_report = (tmp_path / "s" / "report.html").read_text()
    assert html_report.count("<iframe title=") == 1
    # The record alone (and the folder's study.json) is enough to see the run again.
    record = tmp_path / "s" / "runs" / "payload-0-r0-pd_only.json"
    assert main(["animate", str(record), "--out", str(tmp_path / "r.html")]) == 0
    again = _commands((tmp_path / "r.html").read_text())[-1]
    shown = _commands((tmp_path / "s" / "animation_payload-0-r0-pd_only.html").read_text())[-1]
    assert again["type"] == "set_animation"
    assert again == shown  # the same run, sample for sample


def _render(tmp_path, html_text: str, name: str):
    from PIL import Image

    path = tmp_path / f"{name}.html"
    path.write_text(html_text)
    errors = screenshot(path, tmp_path / f"{name}.png", size=(800, 600))
    return np.asarray(Image.open(tmp_path / f"{name}.png").convert("RGB")), errors


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed "
                                             "(apt-get install chromium)")
def test_a_browser_draws_the_robot_without_a_javascript_error(page, tmp_path):
    image, errors = _render(tmp_path, page, "scene")
    assert errors == []
    empty, _ = _render(tmp_path, re.sub(r"var blobs = \[.*?\];", "var blobs = [];", page),
                       "empty")
    # The robot covers part of the view: many pixels differ from the empty scene, in many
    # colours (shading); a blank canvas or a failed script gives neither.
    changed = np.any(image != empty, axis=2)
    assert changed.mean() > 0.02
    assert len(np.unique(image[changed], axis=0)) > 200
    # And a script error would be seen.
    _, caught = _render(tmp_path, page.replace("var viewer", "undefinedCall(); var viewer"),
                        "broken")
    assert caught
