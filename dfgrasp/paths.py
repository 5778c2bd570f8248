"""Where the benchmark's files live: shipped models and suites, instances, caches, runs.

The MJCF models (``dfgrasp/mjcf/``) and the suites (``dfgrasp/bench/suites/``) are package
data, so an installed wheel finds them wherever it runs. The real scans (``data/scans/``) and
``benchmarks/`` are the repository's, found in a checkout only. What the benchmark writes goes to:

- instances: ``$DFGRASP_ASSETS_DIR``, else ``<checkout>/assets/produce_meshes`` in a checkout,
  else ``<data>/produce_meshes``;
- runs: ``$DFGRASP_RUNS_DIR``, else ``./runs`` (the current folder) in a checkout, else
  ``<data>/runs``;
- caches (LLM replies): ``$DFGRASP_CACHE_DIR``, else ``<cache>``.

``<data>`` is ``$XDG_DATA_HOME/dfgrasp`` (default ``~/.local/share/dfgrasp``), ``<cache>``
``$XDG_CACHE_HOME/dfgrasp`` (default ``~/.cache/dfgrasp``). A checkout is the source tree
the package is imported from (it holds ``pyproject.toml`` beside ``dfgrasp/``), as with
``pip install -e .``.
"""

from __future__ import annotations

import os
from pathlib import Path

from dfgrasp.errors import AssetError

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent  # the checkout, when there is one (see in_checkout)

ASSETS_VAR = "DFGRASP_ASSETS_DIR"
RUNS_VAR = "DFGRASP_RUNS_DIR"
CACHE_VAR = "DFGRASP_CACHE_DIR"


def in_checkout() -> bool:
    """True when dfgrasp is imported from its source tree rather than an installed wheel."""
    return (REPO_ROOT / "pyproject.toml").is_file()


def _package_dir(*parts: str) -> Path:
    path = PACKAGE_DIR.joinpath(*parts)
    if not path.is_dir():
        raise AssetError(f"{path} is missing from the dfgrasp package; reinstall dfgrasp")
    return path


def gripper_dir() -> Path:
    return _package_dir("mjcf", "gripper")


def scenes_dir() -> Path:
    return _package_dir("mjcf", "scenes")


def suites_dir() -> Path:
    return _package_dir("bench", "suites")


def benchmarks_dir() -> Path:
    """The repository's ``benchmarks/`` (speed scripts, CI baseline): a checkout only."""
    path = REPO_ROOT / "benchmarks"
    if not in_checkout() or not path.is_dir():
        raise AssetError("benchmarks/ (speed scripts and the CI baseline) is in the dfgrasp "
                         "repository, not in the installed package; clone the repository")
    return path


def scans_manifest(given: str) -> Path:
    """A suite's scans manifest (its ``scans`` key): an absolute path as it is, a relative one
    inside the checkout, where ``data/scans/`` ships the real scans (an installed wheel has no
    ``data/``). A missing manifest is an error naming the folder and the fix."""
    path = Path(given)
    if not path.is_absolute():
        if not in_checkout():
            raise AssetError(f"the scans manifest {given} is in the dfgrasp repository, not in the "
                             "installed package; clone the repository and install it from there "
                             "(pip install -e .), or give the manifest's absolute path in the "
                             "suite's scans key")
        path = REPO_ROOT / path
    if not path.is_file():
        raise AssetError(f"the scans manifest {path} does not exist (its folder {path.parent} "
                         "holds it beside the scans); restore it (`git checkout -- "
                         f"{path.parent}` in a checkout) or point the suite's scans key at a "
                         "manifest that exists")
    return path


def _xdg(variable: str, default: str) -> Path:
    return Path(os.environ.get(variable) or Path.home() / default) / "dfgrasp"


def data_dir() -> Path:
    """Per-user data outside a checkout: ``$XDG_DATA_HOME/dfgrasp`` or ``~/.local/share/dfgrasp``."""
    return _xdg("XDG_DATA_HOME", ".local/share")


def produce_dir() -> Path:
    """Generated and imported instances (see the module's table)."""
    env = os.environ.get(ASSETS_VAR)
    if env:
        return Path(env).absolute()  # a scene's MJCF names each mesh by this path
    return REPO_ROOT / "assets" / "produce_meshes" if in_checkout() else data_dir() / "produce_meshes"


def runs_dir() -> Path:
    """The parent folder of run folders (see the module's table)."""
    env = os.environ.get(RUNS_VAR)
    if env:
        return Path(env)
    return Path("runs") if in_checkout() else data_dir() / "runs"


def cache_dir() -> Path:
    """LLM response cache and other reusable results: ``$DFGRASP_CACHE_DIR`` or ``<cache>``."""
    env = os.environ.get(CACHE_VAR)
    return Path(env) if env else _xdg("XDG_CACHE_HOME", ".cache")


def writable(path: Path, variable: str) -> Path:
    """``path``, or an error naming the variable that moves it when it cannot be written.

    Nothing is created: the folder, or its nearest existing parent, must be a writable folder.
    """
    existing = Path(path).absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not (existing.is_dir() and os.access(existing, os.W_OK | os.X_OK)):
        why = "not a folder" if not existing.is_dir() else "no write permission"
        raise AssetError(f"cannot write to {path} ({existing}: {why}); set {variable} to a "
                         "folder you can write to")
    return path
