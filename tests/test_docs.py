"""Examples in the documentation run: every ```python block of README.md and docs/*.md, and the
doctests of the public modules; docs/architecture.md's module table lists every module."""

import doctest
import importlib
import inspect
import pkgutil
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


MODULES = sorted(m.name for m in pkgutil.walk_packages(vbident.__path__, "vbident."))
"""Every module of the package: their docstring examples run (most have none)."""


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    failures, _ = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert failures == 0


@pytest.mark.parametrize("module", [vbident.simulate, vbident.bridge.continuous, vbident.road])
def test_the_doctests_are_found(module):
    assert doctest.testmod(module, optionflags=doctest.ELLIPSIS).attempted > 0


def _public_api():
    """(name, callable) of the public API: the classes and functions of ``vbident.__all__``
    with their public methods, and the library's entry points named in docs/architecture.md."""
    items = []
    for name in vbident.__all__:
        obj = getattr(vbident, name)
        if inspect.isclass(obj):
            items.append((name, obj))
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, (staticmethod, classmethod)):
                    items.append((f"{name}.{attr}", getattr(obj, attr)))
                elif inspect.isfunction(member):
                    items.append((f"{name}.{attr}", member))
        elif inspect.isfunction(obj):
            items.append((name, obj))
    for module, fn in (("vbident.identify", "identify"), ("vbident.measured", "read_measured_csv"),
                       ("vbident.interaction", "contact_geometry"), ("vbident.scenario", "load_scenario")):
        items.append((f"{module}.{fn}", getattr(importlib.import_module(module), fn)))
    return items


def test_every_public_function_documents_its_parameters():
    """As python-control does: every parameter of the public API is named in its docstring (a
    numpydoc Parameters section or the prose); a class's fields in the class docstring."""
    undocumented = {}
    for name, obj in _public_api():
        if inspect.isclass(obj) and issubclass(obj, Exception):
            continue                                    # an error type: its message is its argument
        params = [p for p, v in inspect.signature(obj).parameters.items()
                  if p not in ("self", "cls") and not p.startswith("_")
                  and v.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)]
        doc = inspect.getdoc(obj) or ""
        missing = [p for p in params if not re.search(rf"(?<!\w){re.escape(p)}(?!\w)", doc)]
        if missing:
            undocumented[name] = missing
    assert not undocumented, f"parameters not named in the docstring: {undocumented}"


def test_the_main_entry_points_have_numpydoc_sections():
    for name, obj in _public_api():
        if name in ("Crossing.simulate", "vbident.identify.identify", "vbident.measured.read_measured_csv",
                    "vbident.interaction.contact_geometry"):
            doc = inspect.getdoc(obj)
            assert "Parameters\n----------" in doc and "Returns\n-------" in doc, name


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
