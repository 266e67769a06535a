"""Pictures of the system with MuJoCo's renderer (an edge: offscreen OpenGL, files).

Offscreen rendering needs an OpenGL backend: ``MUJOCO_GL=egl`` (Mesa's EGL on a CPU
machine: Debian packages ``libegl-mesa0`` and ``libgl1-mesa-dri``; the NVIDIA driver's on a
GPU machine) or ``MUJOCO_GL=osmesa`` (``libosmesa6``). MuJoCo reads the variable when it
is first imported; ``srl-jax render`` sets ``MUJOCO_GL=egl`` unless it is set. From Python,
set it before importing mujoco (or srl_jax).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from srl_jax.io import files
from srl_jax.physics.mjcf import to_mjcf
from srl_jax.physics.trunk import trunk_motion
from srl_jax.setup.build import (
    body_of,
    build_analytic_system,
    build_trunk,
    mjcf_path,
    t10_height,
    trunk_pivot,
)
from srl_jax.setup.models import compiled_model

__all__ = ["render_episode_gif", "render_fig1", "render_posture"]


def _model(config):
    import mujoco

    pivot = None if config.wearer.motion is None else trunk_pivot(config)
    if config.model is not None:  # a user's MJCF (on the trunk's hinges where it moves)
        if pivot is not None:
            return compiled_model(config, pivot)[0]
        return mujoco.MjModel.from_xml_path(str(mjcf_path(config)))

    xml = to_mjcf(
        build_analytic_system(config),
        body=body_of(config),
        t10_height=t10_height(config),
        trunk_pivot=pivot,
    )
    return mujoco.MjModel.from_xml_string(xml)


def _trunk_dofs(config) -> int:
    return 0 if config.wearer.motion is None else 3


def _camera(mujoco):
    cam = mujoco.MjvCamera()
    cam.azimuth, cam.elevation, cam.distance = 235.0, -15.0, 3.0  # behind-left
    cam.lookat[:] = (0.0, 0.0, -0.35)
    return cam


def render_posture(
    config, thetas, *, width: int = 640, height: int = 480, trunk=None
) -> list[np.ndarray]:
    """RGB images (height, width, 3) of the system at each joint-angle vector (rad).

    ``trunk``: the wearer's trunk angles (rad) at each, (K, 3), where it moves (a config
    with ``wearer.motion``); None: upright.
    """
    import mujoco

    model = _model(config)
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height, width)
    cam = _camera(mujoco)
    images = []
    k = _trunk_dofs(config)
    trunk = np.zeros((len(thetas), k)) if trunk is None or not k else np.asarray(trunk, float)
    try:
        for theta, angles in zip(thetas, trunk, strict=True):
            data.qpos[:] = np.concatenate([angles, np.asarray(theta, dtype=float)])
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images


def render_fig1(config, out: Path, *, width: int = 640, height: int = 480) -> Path:
    """The paper's Fig. 1: (a) the neutral posture, (b) the disturbing limb at its target.

    With a moving trunk (``wearer.motion``), (b) also has the trunk at its largest angle of
    the episode's motion (a bend: its angles).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(config.limb_names)
    unbalanced = np.zeros(n)
    unbalanced[config.disturbing_limb] = np.radians(config.disturbance.target_deg)
    trunk = None
    if _trunk_dofs(config):
        t = np.arange(config.planner.n_steps) * config.planner.control_period_s
        angles = np.asarray(trunk_motion(build_trunk(config), t).angle, float)
        trunk = [np.zeros(3), angles[np.argmax(np.linalg.norm(angles, axis=1))]]
    images = render_posture(
        config, [np.zeros(n), unbalanced], width=width, height=height, trunk=trunk
    )
    fig, axes = plt.subplots(1, 2, figsize=(2 * width / 100, height / 100 + 0.4), dpi=100)
    for ax, img, title in zip(
        axes, images, ("(a) neutral posture", "(b) unbalanced posture"), strict=True
    ):
        ax.imshow(img)
        ax.set_title(title)
        ax.axis("off")
    fig.tight_layout()
    path = Path(out) / "fig1_postures.png"
    files.write_atomic(path, lambda p: fig.savefig(p, format="png"))
    plt.close(fig)
    return path


def render_episode_gif(
    config, result, out: Path, *, every: int = 5, width: int = 320, height: int = 240
) -> Path:
    """A GIF of an episode (every ``every``-th control step)."""
    from PIL import Image

    trunk = None if result.trunk is None else np.asarray(result.trunk)[::every]
    frames = render_posture(
        config, np.asarray(result.theta)[::every], width=width, height=height, trunk=trunk
    )
    images = [Image.fromarray(f) for f in frames]
    dt_ms = int(round(1000 * config.planner.control_period_s * every))
    path = Path(out) / "episode.gif"
    files.write_atomic(
        path,
        lambda p: images[0].save(
            p, format="GIF", save_all=True, append_images=images[1:], duration=dt_ms, loop=0
        ),
    )
    return path
