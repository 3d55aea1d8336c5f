"""The OpenGL backend MuJoCo renders with when no backend is asked for.

MuJoCo reads `MUJOCO_GL` once, when it is first imported, and without it picks GLFW, which needs a
display. `gym_grasp.base` (the one gym-grasp module that imports MuJoCo) calls
`choose_gl_backend()` just before that import, so that `render()` works on headless machines
(CI, `lerobot-eval` videos) through Mesa's EGL. A user's `MUJOCO_GL` always wins, and with a
display (the teleop viewer) MuJoCo's own default stays.
"""

from __future__ import annotations

import os


def choose_gl_backend() -> str | None:
    """Set `MUJOCO_GL=egl` if it is unset and there is no display; return the backend in effect."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL")
