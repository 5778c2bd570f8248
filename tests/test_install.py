"""A normal install runs: the wheel carries the MJCF models and suites, and outside a checkout
instances and runs go to per-user folders (or where the variables say), with a clear error
naming the variable when the default cannot be written."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dfgrasp import paths
from dfgrasp.cli import main
from dfgrasp.paths import REPO_ROOT


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("DFGRASP_", "XDG_")) and k != "PYTHONPATH"}
    return {**env, **extra}


@pytest.mark.timeout(300)
def test_a_wheel_installed_elsewhere_runs_from_an_empty_folder(tmp_path):
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    src, dist, target, cwd, home = (tmp_path / n for n in ("src", "dist", "site", "empty", "home"))
    cwd.mkdir()
    # a copy of the sources, so that the build leaves nothing in the checkout
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO_ROOT / name, src / name)
    shutil.copytree(REPO_ROOT / "dfgrasp", src / "dfgrasp",
                    ignore=shutil.ignore_patterns("__pycache__"))
    # offline: the build uses this interpreter's setuptools, the install nothing but the wheel
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(dist),
                    str(src)], check=True, env=_clean_env(), capture_output=True)
    wheel = next(dist.glob("dfgrasp-*.whl"))
    subprocess.run([*pip, "install", "--no-deps", "--no-index", "--target", str(target),
                    str(wheel)], check=True, env=_clean_env(), capture_output=True)
    assert (target / "dfgrasp" / "mjcf" / "scenes" / "tabletop.xml").is_file()
    assert (target / "dfgrasp" / "bench" / "suites" / "default.toml").is_file()

    env = _clean_env(PYTHONPATH=str(target), HOME=str(home))  # the wheel before any other copy
    where = subprocess.run([sys.executable, "-c", "import dfgrasp; print(dfgrasp.__file__)"],
                           cwd=cwd, env=env, capture_output=True, text=True, check=True)
    assert Path(where.stdout.strip()).is_relative_to(target)
    done = subprocess.run([sys.executable, "-m", "dfgrasp.cli", "run", "--produce", "apple",
                           "--instances", "1", "--methods", "oracle", "--no-progress",
                           "--workers", "1"], cwd=cwd, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    data = home / ".local" / "share" / "dfgrasp"
    assert (data / "produce_meshes" / "apple" / "apple-000" / "meta.json").is_file()
    (run_dir,) = (data / "runs").iterdir()
    assert (run_dir / "report" / "summary.md").is_file()
    rows = [json.loads(line) for line in (run_dir / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == 3 and {r["instance"] for r in rows} == {"apple-000"}
    assert list(cwd.iterdir()) == []  # nothing written into the folder it ran from


def test_locations_outside_a_checkout_and_the_variables_that_move_them(monkeypatch, tmp_path):
    for var in ("DFGRASP_ASSETS_DIR", "DFGRASP_RUNS_DIR", "DFGRASP_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(var, raising=False)
    assert paths.in_checkout()  # the tests run from the repository
    assert paths.produce_dir() == REPO_ROOT / "assets" / "produce_meshes"
    assert paths.runs_dir() == Path("runs")
    monkeypatch.setattr(paths, "in_checkout", lambda: False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert paths.produce_dir() == tmp_path / "data" / "dfgrasp" / "produce_meshes"
    assert paths.runs_dir() == tmp_path / "data" / "dfgrasp" / "runs"
    assert paths.cache_dir() == tmp_path / "home" / ".cache" / "dfgrasp"
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "mine"))
    monkeypatch.setenv("DFGRASP_RUNS_DIR", str(tmp_path / "myruns"))
    assert paths.produce_dir() == tmp_path / "mine" and paths.runs_dir() == tmp_path / "myruns"
    with pytest.raises(Exception, match="repository"):
        paths.benchmarks_dir()


@pytest.mark.parametrize(("variable", "argv"), [
    ("DFGRASP_RUNS_DIR", ["run", "--produce", "apple", "--instances", "1", "--methods", "oracle"]),
    ("DFGRASP_ASSETS_DIR", ["assets", "generate", "--produce", "apple", "--instances", "1"]),
])
def test_an_unwritable_location_names_the_variable_to_set(monkeypatch, tmp_path, capsys,
                                                          variable, argv):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    for var in ("DFGRASP_ASSETS_DIR", "DFGRASP_RUNS_DIR"):
        monkeypatch.setenv(var, str(tmp_path / var))
    monkeypatch.setenv(variable, str(blocker / "dfgrasp"))  # cannot be made, even by root
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("bench: error: cannot write to ") and f"set {variable}" in err


@pytest.mark.parametrize("given, used", [(None, "egl"), ("", "egl"), (" ", "egl"),
                                         ("osmesa", "osmesa")])
def test_rendering_defaults_to_egl_unless_a_backend_is_named(given, used):
    env = {k: v for k, v in _clean_env().items() if k != "MUJOCO_GL"}
    if given is not None:
        env["MUJOCO_GL"] = given
    code = "import os, dfgrasp; print(os.environ['MUJOCO_GL'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, cwd=REPO_ROOT)
    assert out.stdout.strip() == used
