"""The MuJoCo world: the only package that imports mujoco.

Headless by default: without a display, offscreen rendering uses EGL (`MUJOCO_GL=egl`) unless
the user chose a back-end; this must happen before mujoco is first imported.
"""

import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")
