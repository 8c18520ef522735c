"""Docs that execute: every example plugin of docs/plugins/kinds.md (one per kind) and the
tutorial's Part 1 package is written out from its Markdown, imported, registered beside the
built-ins and put through the conformance checks of its kind (`opnav check`'s)."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

from opnav.core.kinds import KINDS
from opnav.testing import check_component, registry_with

DOCS = Path(__file__).resolve().parents[2] / "docs" / "plugins"
#: a runnable block: a fenced code block whose first line names the file it is
BLOCK = re.compile(r"^```(?:python|toml)\n# file: (\S+)\n(.*?)^```$", re.MULTILINE | re.DOTALL)


def files_of(doc: str) -> dict[str, str]:
    """path -> text of each runnable block of `doc` (docs/plugins/DOC)."""
    return {path: text for path, text in BLOCK.findall((DOCS / doc).read_text())}


def write_out(files: dict[str, str], root: Path) -> None:
    for path, text in files.items():
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(text)


def imported(module: str, root: Path, monkeypatch) -> object:
    monkeypatch.syspath_prepend(str(root))
    sys.modules.pop(module, None)
    return importlib.import_module(module)


EXAMPLES = files_of("kinds.md")


def test_kinds_md_has_one_example_per_kind() -> None:
    assert sorted(EXAMPLES) == sorted(f"opnav_example_{kind}.py" for kind in KINDS)


@pytest.mark.parametrize("kind", list(KINDS))
def test_each_kinds_example_passes_the_conformance_checks(kind, tmp_path, monkeypatch) -> None:
    write_out(EXAMPLES, tmp_path)
    module = imported(f"opnav_example_{kind}", tmp_path, monkeypatch)
    registry = registry_with(module)
    (name,) = [n for n in registry.names(kind) if registry.get(kind, n).plugin == module.__name__]
    report = check_component(kind, name, registry=registry)
    assert report.ok and not report.failed


def test_the_tutorials_package_passes_its_checks_and_imports_nothing_heavy(tmp_path, monkeypatch) -> None:
    files = files_of("tutorial.md")
    assert {"opnav-beeline/pyproject.toml", "opnav-beeline/opnav_beeline/__init__.py"} <= set(files)
    write_out(files, tmp_path)
    package = tmp_path / "opnav-beeline"
    module = imported("opnav_beeline", package, monkeypatch)
    registry = registry_with(module)
    assert registry.get("learner", "beeline").plugin == "opnav_beeline"
    check_component("learner", "beeline", registry=registry)
    # What loading the plugin costs every `opnav` command: neither numpy nor pydantic.
    probe = "import sys, opnav_beeline; print(sorted({'numpy', 'pydantic'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], cwd=package, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
