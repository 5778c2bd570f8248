"""The package's layering (docs/architecture.md): `lint-imports` checks the contracts in
pyproject.toml (each package imports only from the layers below it; no import cycle at any
depth), reading imports inside functions too, so an upward import fails the tests."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dfgrasp.paths import REPO_ROOT


def _lint(config: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("import-linter is not installed (the dev extra): pip install -e '.[dev]'")
    return subprocess.run([exe, "--config", str(config), "--no-cache"], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=120)


def test_every_import_goes_down_the_layers_and_none_makes_a_cycle():
    done = _lint(REPO_ROOT / "pyproject.toml")
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert "2 kept, 0 broken" in done.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    """The check can fail: the same layers, with the environment placed below the simulator
    it runs on, are broken (env imports sim)."""
    text = (REPO_ROOT / "pyproject.toml").read_text()
    upside_down = text.replace('    "dfgrasp.env",\n    "dfgrasp.sim | dfgrasp.scoring | dfgrasp.perception",\n',
                               '    "dfgrasp.sim | dfgrasp.scoring | dfgrasp.perception",\n    "dfgrasp.env",\n')
    assert upside_down != text
    (tmp_path / "pyproject.toml").write_text(upside_down)
    done = _lint(tmp_path / "pyproject.toml")
    assert done.returncode != 0 and "dfgrasp.env is not allowed to import dfgrasp.sim" in done.stdout


def test_each_registry_loads_only_its_own_plugins():
    """The learned package fills the methods, estimators and planners from above through one
    entry-point group each: reading the methods brings the learned method, and no estimator,
    planner or open3d with it (a fresh interpreter, so nothing was imported before)."""
    probe = ("import sys\n"
             "from dfgrasp.methods import METHODS\n"
             "assert 'learned' in METHODS.names()\n"
             "print(sorted(m for m in ('dfgrasp.learned.method', 'dfgrasp.learned.estimator',\n"
             "    'dfgrasp.learned.grasp_planner', 'dfgrasp.learned.ranked_planner', 'open3d')\n"
             "    if m in sys.modules))\n"
             "from dfgrasp.perception import ESTIMATORS\n"
             "from dfgrasp.perception.grasp import GRASP_PLANNERS\n"
             "print('learned-fused' in ESTIMATORS, 'learned' in GRASP_PLANNERS,\n"
             "      'ranked' in GRASP_PLANNERS)\n")
    done = subprocess.run([sys.executable, "-c", probe], cwd=REPO_ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.splitlines() == ["['dfgrasp.learned.method']", "True True True"]
