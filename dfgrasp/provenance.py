"""Where a result came from: the package's and its main dependencies' versions, and the commit
of the checkout (``-dirty`` when it has uncommitted changes). Run folders record both; a Ray
worker compares them with its driver's."""

from __future__ import annotations

import platform
import subprocess
import sys

import mujoco
import numpy

import dfgrasp
from dfgrasp.paths import REPO_ROOT


def git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
                             capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(REPO_ROOT), "status", "--porcelain"],
                               capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def versions() -> dict[str, str]:
    out = {"dfgrasp": dfgrasp.__version__, "mujoco": mujoco.__version__,
           "numpy": numpy.__version__, "python": sys.version.split()[0],
           "platform": platform.platform()}
    try:
        import open3d  # optional here: open3d is slow to import and not every caller has it

        out["open3d"] = open3d.__version__
    except ImportError:
        pass
    return out
