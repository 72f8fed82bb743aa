"""A run as a 3D animation: one self-contained HTML page that plays offline.

The URDF's visuals are placed by Pinocchio's ``MeshcatVisualizer`` at each frame's full
configuration (the run's theta with the passive joints assembled on the closures), and the
frames become a meshcat animation (play, pause and a time slider, under "Animations" in the
page's controls). The reference path and the platform's path are drawn as lines, with a
marker that moves along the reference, so the lag between the two is seen; a panel names
the run, its error and, for a run that stopped early, when and why.

No meshcat server runs: the scene's commands are recorded in this process (the server's
scene tree, fed by the same command objects) and written into a page with meshcat's viewer
script, the same form as meshcat's own static export. The page loads nothing from the
network.
"""

from __future__ import annotations

import html
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError

#: Opacity of the platform's visuals, so the paths beneath it show.
PLATFORM_OPACITY = 0.4


@dataclass(frozen=True)
class AnimationSettings:
    """How a run is shown.

    Attributes:
        fps: frames per second of simulated time [Hz]; the run's samples are subsampled to
            it (the page plays in real time).
        camera_distance: distance of the camera from the workspace's centre [m].

    """

    fps: float = 50.0
    camera_distance: float = 0.8

    def __post_init__(self) -> None:
        if not (np.isfinite(self.fps) and 1.0 <= self.fps <= 1000.0):
            raise ParameterError("fps", self.fps, "a frame rate from 1 to 1000 Hz")
        if not (np.isfinite(self.camera_distance) and self.camera_distance > 0):
            raise ParameterError("camera_distance", self.camera_distance, "a distance > 0 [m]")


def _import_meshcat():
    """meshcat, imported once without the deprecation warning its server module raises."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.servers.tree
        import pinocchio.visualize  # noqa: F401 (its meshcat module imports meshcat's)
    return meshcat


class SceneRecorder:
    """A meshcat window that keeps the scene in this process instead of sending it.

    It stands in for ``meshcat.visualizer.ViewerWindow``: ``send`` takes the command
    objects meshcat's ``Visualizer`` makes and files them in a scene tree as meshcat's
    server does; :meth:`page` writes the tree as a static page.
    """

    def __init__(self) -> None:
        _import_meshcat()
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        path = [p for p in data["path"].split("/") if p]
        blob = umsgpack.packb(data)
        node = find_node(self.tree, path)
        kind = data["type"]
        if kind == "set_transform":
            node.transform = blob
        elif kind == "set_object":
            node.object, node.properties = blob, []
        elif kind == "set_property":
            node.properties.append(blob)
        elif kind == "set_animation":
            node.animation = blob
        elif kind == "delete":
            if path:
                find_node(self.tree, path[:-1]).pop(path[-1], None)
            else:
                self.tree = SceneTree()

    def commands(self) -> list[bytes]:
        """The scene as meshcat commands.

        Parents come before children, and animations last: they bind to objects that must
        exist.
        """
        from meshcat.servers.tree import walk

        out, animations = [], []
        for node in walk(self.tree):
            out += [node.object] if node.object is not None else []
            out += node.properties
            out += [node.transform] if node.transform is not None else []
            animations += [node.animation] if node.animation is not None else []
        return out + animations

    def page(self, title: str, panel: str) -> str:
        """The scene as one HTML page with meshcat's viewer script inlined."""
        import base64

        import meshcat

        script = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text()
        blobs = json.dumps([base64.b64encode(c).decode() for c in self.commands()])
        return _PAGE.format(title=html.escape(title), script=script, blobs=blobs,
                            panel=panel)


# The viewer, the scene's commands (base64 msgpack, as meshcat's static export sends them)
# and an information panel. Commands are applied in order, each after the previous.
_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{margin: 0; font-family: sans-serif}}
#meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden}}
#panel {{position: absolute; left: 8px; top: 8px; max-width: 40em; padding: 6px 10px;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; font-size: 13px}}
#panel h1 {{font-size: 15px; margin: 0 0 4px 0}}
.key {{display: inline-block; width: 1.6em; height: 0.3em; vertical-align: middle}}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="panel">{panel}</div>
<script>{script}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var blobs = {blobs};
for (var i = 0; i < blobs.length; i++) {{
  var bytes = Uint8Array.from(atob(blobs[i]), function (c) {{ return c.charCodeAt(0); }});
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body></html>
"""


def _translation(p) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = p
    return out


def _line(points: np.ndarray, colour: int, width: float):
    import meshcat.geometry as g

    geometry = g.PointsGeometry(np.ascontiguousarray(points.T, dtype=np.float32))
    return g.Line(geometry, g.LineBasicMaterial(color=colour, linewidth=width))


def _frames(result, fps: float) -> np.ndarray:
    """Indices of the samples shown: one per 1/fps of simulated time, and the last."""
    t = np.asarray(result.t)
    shown = np.isfinite(t) & np.all(np.isfinite(result.theta), axis=1)
    n = int(np.count_nonzero(shown))
    if n == 0:
        raise ParameterError("run", result.config.get("label", "?"),
                             "a run with at least one sample to show")
    dt = float(np.median(np.diff(t[:n]))) if n > 1 else 1.0
    step = max(1, int(round(1.0 / (fps * dt))))
    index = np.arange(0, n, step)
    return index if index[-1] == n - 1 else np.append(index, n - 1)


def _panel(result, label: str, fps: float, frames: int) -> str:
    t = np.asarray(result.t)
    valid = np.isfinite(t)
    end = float(t[valid][-1]) if np.any(valid) else 0.0
    err = np.linalg.norm(result.platform - result.platform_ref, axis=1) * 1e3
    err = err[np.isfinite(err)]
    lines = [f"<h1>{html.escape(label)}</h1>",
             f"{end:.3f} s simulated; {frames} frames at {fps:g} Hz, played in real time "
             "(Open Controls, then Animations: play, pause, time).",
             f"<br>platform error: RMS {np.sqrt(np.mean(err ** 2)):.2f} mm, max "
             f"{np.max(err):.2f} mm" if len(err) else ""]
    lines.append('<br><span class="key" style="background:#1f77b4"></span> reference path '
                 '(the sphere: the reference now) '
                 '<span class="key" style="background:#d62728"></span> platform path')
    if result.error:
        lines.append(f"<br><b>the run stopped at {end:.3f} s</b>: {html.escape(result.error)}")
    return "\n".join(lines)


def animation_html(result, model, settings: AnimationSettings | None = None,
                   label: str | None = None) -> str:
    """The page that animates ``result`` (a SimulationResult) on ``model`` (a DeltaModel).

    Raises:
        ParameterError: a run with no sample to show, or settings out of range.
        ModelError: a sample whose angles cannot be assembled on the closures.

    """
    import pinocchio as pin

    meshcat = _import_meshcat()
    import meshcat.geometry as g
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

    settings = settings or AnimationSettings()
    label = label or str(result.config.get("label", "run"))
    frames = _frames(result, settings.fps)
    visuals = pin.buildGeomFromUrdfString(model.model, model.urdf_text, pin.VISUAL)
    recorder = SceneRecorder()
    root = meshcat.Visualizer(window=recorder)
    viz = MeshcatVisualizer(model.model, None, visuals)
    viz.initViewer(viewer=root)
    viz.loadViewerModel(rootNodeName="delta")
    configurations = [model.full_state(result.theta[k]).q for k in frames]
    viz.display(configurations[0])
    for geom in visuals.geometryObjects:  # a translucent platform shows the paths under it
        if model.model.frames[geom.parentFrame].name == model.platform_link:
            rgba = [float(c) for c in geom.meshColor[:3]] + [PLATFORM_OPACITY]
            root[viz.getViewerNodeName(geom, pin.GeometryType.VISUAL)].set_property(
                "color", rgba)

    ref = np.asarray(result.platform_ref)[frames]
    path = np.asarray(result.platform)[frames]
    root["paths/reference"].set_object(_line(ref, 0x1F77B4, 2.0))
    root["paths/platform"].set_object(_line(path, 0xD62728, 2.0))
    root["paths/target"].set_object(g.Sphere(0.008), g.MeshLambertMaterial(color=0x1F77B4))
    root["paths/target"].set_transform(_translation(ref[0]))

    animation = Animation(default_framerate=settings.fps)
    for i, q in enumerate(configurations):
        with animation.at_frame(root, i) as frame:
            viz.viewer = frame  # the visualiser's placements go into this frame
            viz.display(q)
            frame["paths/target"].set_transform(_translation(ref[i]))
    viz.viewer = root

    # The camera orbits the origin: the scene is shifted to put the robot's middle there
    # (half-way from the base, at z = 0, to the middle of the platform's path).
    centre = 0.5 * (np.min(path, axis=0) + np.max(path, axis=0)) * [1.0, 1.0, 0.5]
    root.set_transform(_translation(-centre))
    root["/Grid"].set_property("visible", False)
    root["/Axes"].set_property("visible", False)
    d = settings.camera_distance  # the camera node is y-up (three.js)
    root["/Cameras/default/rotated/<object>"].set_property(
        "position", [0.7 * d, 0.55 * d, 0.45 * d])
    root["/Background"].set_property("top_color", [0.95, 0.95, 0.97])
    root["/Background"].set_property("bottom_color", [0.75, 0.78, 0.85])
    root.set_animation(animation, play=False)
    return recorder.page(f"delta-pin: {label}", _panel(result, label, settings.fps,
                                                       len(frames)))


def write_animation(result, model, path: str | Path,
                    settings: AnimationSettings | None = None,
                    label: str | None = None) -> Path:
    """Write :func:`animation_html` to ``path`` (folders made as needed)."""
    page = animation_html(result, model, settings, label)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page)
    return path
