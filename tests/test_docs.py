"""Examples in the documentation run: every ```python block of README.md and docs/*.md, and the
doctests of the public modules."""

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
