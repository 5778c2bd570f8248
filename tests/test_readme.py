"""The Python examples of the README and of the documentation site's pages run as written
(against a temporary asset folder). A page's blocks run in order in one namespace, as a reader
pastes them, and each page's examples must print what they show."""

from __future__ import annotations

import re

import pytest

from dfgrasp.paths import REPO_ROOT

PAGES = [REPO_ROOT / "README.md", *sorted((REPO_ROOT / "docs").rglob("*.md"))]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def _pages_with_examples() -> list:
    return [p for p in PAGES if python_blocks(p.read_text())]


def test_the_site_and_readme_have_python_examples():
    names = {p.relative_to(REPO_ROOT).as_posix() for p in _pages_with_examples()}
    assert {"docs/getting-started.md", "docs/guides/policy.md"} <= names


@pytest.mark.parametrize("page", _pages_with_examples(),
                         ids=lambda p: p.relative_to(REPO_ROOT).as_posix())
def test_python_examples_run(page, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "assets"))
    namespace = {"__name__": "__docs__"}
    for block in python_blocks(page.read_text()):
        exec(compile(block, str(page.relative_to(REPO_ROOT)), "exec"), namespace)
    assert capsys.readouterr().out.strip(), f"{page.name}: its examples print nothing"


def test_a_failing_example_fails(tmp_path):
    page = "```python\nraise ValueError('broken example')\n```\n"
    with pytest.raises(ValueError, match="broken example"):
        for block in python_blocks(page):
            exec(compile(block, "page.md", "exec"), {})
