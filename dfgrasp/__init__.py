"""dfgrasp: a MuJoCo benchmark for damage-free grasping of delicate produce."""

import os

# Offscreen rendering on machines without a display (CI, servers) needs EGL; MuJoCo reads this
# when it is first imported, so it is set before any submodule imports mujoco. MuJoCo takes an
# empty value as unset (its GLFW default, which needs a display), and so does this.
if not os.environ.get("MUJOCO_GL", "").strip():
    os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
