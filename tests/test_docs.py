"""Examples in the documentation run: every ```python block of README.md and docs/*.md, and the
doctests of the public modules; docs/architecture.md's module table lists every module."""

import doctest
import re
from pathlib import Path

import pytest

import vbident.bridge.continuous
import vbident.road
import vbident.simulate

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCKS = [(p.name, i, code) for p in DOCS
          for i, code in enumerate(re.findall(r"```python\n(.*?)```", p.read_text(), flags=re.S))]


@pytest.mark.parametrize("name, index, code", BLOCKS, ids=[f"{n}-{i}" for n, i, _ in BLOCKS])
def test_documentation_example_runs(name, index, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"{name}[{index}]", "exec"), {})


def test_there_are_examples():
    assert any(n == "README.md" for n, _, _ in BLOCKS)


@pytest.mark.parametrize("module", [vbident.simulate, vbident.bridge.continuous, vbident.road])
def test_doctests(module):
    failures, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0


def _architecture_modules() -> list[str]:
    """The first column of the module table of docs/architecture.md ("## Modules"): one row per
    module, written as a path under src/, e.g. `vbident/simulate.py`."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = re.search(r"^## Modules\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert section, "docs/architecture.md has no '## Modules' section"
    return re.findall(r"^\|\s*`(vbident/[^`]+\.py)`\s*\|", section.group(1), flags=re.M)


def test_architecture_lists_every_module():
    rows = _architecture_modules()
    modules = {p.relative_to(ROOT / "src").as_posix() for p in (ROOT / "src" / "vbident").rglob("*.py")}
    missing = sorted(modules - set(rows))
    assert not missing, f"modules without a row in docs/architecture.md's module table: {missing}"
    stale = sorted(set(rows) - modules)
    assert not stale, f"rows of docs/architecture.md's module table for modules that do not exist: {stale}"
    assert len(rows) == len(set(rows)), "a module has two rows in docs/architecture.md's module table"
