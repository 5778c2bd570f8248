"""The documentation site builds with `mkdocs build --strict`: no broken link or anchor, no
page missing from the navigation, no API object that fails to render, the CLI reference
generated from the parser."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

from dfgrasp.paths import REPO_ROOT

pytest.importorskip("mkdocs", reason="mkdocs is not installed (the `docs` extra); "
                                     "pip install mkdocs-material mkdocstrings-python")
pytest.importorskip("mkdocstrings_handlers.python", reason="mkdocstrings-python is not installed")
pytest.importorskip("material", reason="mkdocs-material is not installed")


def _build(config, site) -> subprocess.CompletedProcess:
    # not --quiet: it hides the warnings that --strict counts, and the build then passes
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "-f", str(config), "-d", str(site)],
                          capture_output=True, text=True, cwd=config.parent,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})


def test_site_builds_strictly(tmp_path):
    done = _build(REPO_ROOT / "mkdocs.yml", tmp_path / "site")
    assert done.returncode == 0, done.stderr + done.stdout
    cli = (tmp_path / "site" / "reference" / "cli" / "index.html").read_text()
    assert "bench run" in cli and "--resume" in cli  # generated from the parser
    api = (tmp_path / "site" / "reference" / "api" / "index.html").read_text()
    assert 'id="dfgrasp.env.make"' in api and 'id="dfgrasp.registry.Registry"' in api


def test_a_broken_link_fails_the_build(tmp_path):
    root = tmp_path / "repo"
    shutil.copytree(REPO_ROOT / "docs", root / "docs")
    shutil.copy(REPO_ROOT / "mkdocs.yml", root / "mkdocs.yml")
    shutil.copytree(REPO_ROOT / "dfgrasp", root / "dfgrasp")
    with (root / "docs" / "index.md").open("a") as f:
        f.write("\nSee [a page that is not there](guides/missing.md).\n")
    done = _build(root / "mkdocs.yml", tmp_path / "site")
    assert done.returncode != 0
    assert "guides/missing.md" in done.stderr + done.stdout
