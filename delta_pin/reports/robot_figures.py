"""Draw the Delta at given poses (from yourdfpy's link transforms) and its workspace."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..exceptions import DeltaPinError
from ..robot.model import DeltaModel
from .figure import subplots


def _yourdfpy_points(text: str, model: DeltaModel, q: np.ndarray) -> dict[str, np.ndarray]:
    """World positions of link origins and closure points, computed by yourdfpy."""
    import yourdfpy

    robot = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_scene_graph=True)
    cfg = {name: q[model.model.joints[model.model.getJointId(name)].idx_q]
           for name in robot.actuated_joint_names}
    robot.update_cfg(cfg)
    points = {link: robot.get_transform(frame_to=link, frame_from=robot.base_link)[:3, 3]
              for link in robot.link_map}
    for c in model.extensions.closures:
        t = robot.get_transform(frame_to=c.link1, frame_from=robot.base_link)
        points[c.name] = t[:3, :3] @ np.array(c.xyz1) + t[:3, 3]
    return points


def draw_poses(model: DeltaModel, urdf: str, thetas: Sequence[np.ndarray], path: str | Path,
               title: str = "Delta robot at sample poses (yourdfpy link transforms)") -> Path:
    """Draw the robot at each of ``thetas`` [rad] in 3D and save a PNG at ``path``."""
    fig = Figure(figsize=(4.2 * len(thetas), 4.6))
    for k, theta in enumerate(thetas):
        state = model.full_state(np.asarray(theta, dtype=float))
        pts = _yourdfpy_points(urdf, model, state.q)
        ax = fig.add_subplot(1, len(thetas), k + 1, projection="3d")
        shoulders = [pts[f"upper_arm_{i}"] for i in (1, 2, 3)]
        tri = np.array(shoulders + shoulders[:1])
        ax.plot(tri[:, 0], tri[:, 1], tri[:, 2], color="0.4", lw=2, label="base")
        joints = [pts[c.name] for c in model.extensions.closures]
        plat = np.array(joints + joints[:1])
        ax.plot(plat[:, 0], plat[:, 1], plat[:, 2], color="tab:green", lw=2, label="platform")
        for i, c in zip((1, 2, 3), model.extensions.closures, strict=True):
            elbow = pts[f"elbow_cross_{i}"]
            arm = np.array([pts[f"upper_arm_{i}"], elbow])
            rod = np.array([elbow, pts[c.name]])
            ax.plot(arm[:, 0], arm[:, 1], arm[:, 2], color="tab:blue", lw=3,
                    label="upper arm" if i == 1 else None)
            ax.plot(rod[:, 0], rod[:, 1], rod[:, 2], color="tab:orange", lw=1.5,
                    label="lower arm" if i == 1 else None)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_xlim(-0.3, 0.3)
        ax.set_ylim(-0.3, 0.3)
        ax.set_zlim(-0.55, 0.05)
        deg = ", ".join(f"{np.degrees(t):.0f}" for t in theta)
        where = ", ".join(f"{x:.3f}" for x in state.platform_position)
        ax.set_title(f"theta = ({deg}) deg\np = ({where}) m",
                     fontsize=9)
        if k == 0:
            ax.legend(loc="upper left", fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def draw_workspace(model: DeltaModel, path: str | Path, n: int = 20000, seed: int = 0) -> Path:
    """Scatter the reachable platform positions for random theta in [-90, 90] deg."""
    rng = np.random.default_rng(seed)
    geom = model.geometry
    pts, conds = [], []
    for theta in rng.uniform(-np.pi / 2, np.pi / 2, size=(n, 3)):
        try:
            p = geom.forward_kinematics(theta)
            conds.append(np.log10(np.linalg.cond(geom.jacobian(theta, p))))
        except DeltaPinError:
            continue
        pts.append(p)
    pts_a = np.array(pts)
    fig, axes = subplots(1, 2, figsize=(11, 4.8))
    for ax, (i, j, labels) in zip(axes, ((0, 1, ("x [m]", "y [m]")), (0, 2, ("x [m]", "z [m]"))),
                                  strict=True):
        sc = ax.scatter(pts_a[:, i], pts_a[:, j], c=conds, s=1, cmap="viridis")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_aspect("equal")
    axes[0].set_title("top view")
    axes[1].set_title("side view")
    fig.colorbar(sc, ax=axes, label="log10 cond(J)")
    fig.suptitle(f"Reachable platform positions, {len(pts)} of {n} random joint angles "
                 "in [-90, 90] deg assemble")
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


#: The poses ``delta-pin model-check`` draws [rad]: rest, and two asymmetric ones.
CHECK_POSES = ((0.0, 0.0, 0.0), (0.6, 0.1, -0.3), (-0.2, 0.9, 0.4))


def write_model_figures(model: DeltaModel, urdf: str, out: str | Path) -> list[Path]:
    """The robot at :data:`CHECK_POSES` and its workspace, as PNGs in ``out``."""
    out = Path(out)
    return [draw_poses(model, urdf, CHECK_POSES, out / "robot_poses.png"),
            draw_workspace(model, out / "workspace.png")]
