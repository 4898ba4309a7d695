"""Offscreen images of rollouts, where the machine can render (OpenGL through EGL, OSMesa or a
display). Nothing else in :mod:`arcade.sim` needs rendering.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is first imported; on a machine
without a display ``arcade.sim`` sets ``MUJOCO_GL=egl`` beforehand if libEGL is installed and the
variable is unset (``MUJOCO_GL=osmesa`` is the software fallback; set it yourself before
importing). :func:`make_renderer` raises :class:`RenderError` with the reason when no context
can be made::

    from arcade.sim import TaskEnv, replay_demo
    from arcade.sim.render import make_renderer, frame_recorder, save_contact_sheet
    env = TaskEnv("push")
    with make_renderer(env, 320, 240) as renderer:
        r = replay_demo(env, demo, record_frames=frame_recorder(env, renderer))
    save_contact_sheet("push.png", r.frames)
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from arcade.errors import ArcadeError

if TYPE_CHECKING:
    from arcade.sim.env import TaskEnv


class RenderError(ArcadeError):
    """No OpenGL context could be made (no display, no EGL, no OSMesa)."""


def make_renderer(env: TaskEnv, width: int = 320, height: int = 240) -> Any:
    """An offscreen ``mujoco.Renderer`` for ``env``'s model; raises :class:`RenderError`.
    Close it (``renderer.close()``, or use it in a ``with`` block) when done: a GL context freed
    later by the garbage collector can crash the process."""
    try:
        return mujoco.Renderer(env.model, height=height, width=width)
    except Exception as e:  # backends fail with ImportError, AttributeError, FatalError, ...
        backend = os.environ.get("MUJOCO_GL", "default")
        raise RenderError(
            f"cannot render offscreen (MUJOCO_GL={backend}): {type(e).__name__}: {e}; "
            "set MUJOCO_GL=egl or MUJOCO_GL=osmesa before starting Python"
        ) from e


def default_camera(env: TaskEnv) -> Any:
    """A camera looking at the table from the front left, above the robot's shoulder."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [0.7, 0.0, 0.75]
    cam.distance = 1.6
    cam.azimuth = 200.0
    cam.elevation = -30.0
    return cam


def frame_recorder(
    env: TaskEnv, renderer: Any, camera: Any | None = None
) -> Callable[[TaskEnv], np.ndarray]:
    """A ``record_frames`` callback for :meth:`TaskEnv.run` (and :func:`rollout`, :func:`replay`)
    that renders the current state to an (H, W, 3) uint8 image."""
    cam = camera if camera is not None else default_camera(env)

    def record(e: TaskEnv) -> np.ndarray:
        renderer.update_scene(e.data, camera=cam)
        return renderer.render().copy()

    return record


def save_contact_sheet(
    path: str | os.PathLike[str],
    frames: Sequence[np.ndarray],
    columns: int = 6,
    max_frames: int = 12,
) -> None:
    """Writes up to ``max_frames`` frames, evenly spaced, as one PNG grid (needs matplotlib)."""
    if not frames:
        raise RenderError("no frames to write")
    idx = np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round().astype(int)
    pick = [frames[i] for i in idx]
    h, w, c = pick[0].shape
    cols = min(columns, len(pick))
    rows = -(-len(pick) // cols)
    sheet = np.full((rows * h, cols * w, c), 255, dtype=np.uint8)
    for k, f in enumerate(pick):
        r, q = divmod(k, cols)
        sheet[r * h : (r + 1) * h, q * w : (q + 1) * w] = f
    import matplotlib.image

    path = os.fspath(path)
    tmp = f"{path}.tmp-{os.getpid()}.png"
    matplotlib.image.imsave(tmp, sheet)
    os.replace(tmp, path)
