"""The README's example of each shipped task is the shipped file itself, word for word."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXCERPT = re.compile(r"`tasks/(\w+)\.yaml`[^`]*?\n\n```yaml\n(.*?)```", re.S)


def excerpts() -> dict[str, str]:
    return {m.group(1): m.group(2) for m in EXCERPT.finditer((ROOT / "README.md").read_text())}


def test_every_shipped_task_has_its_example():
    assert sorted(excerpts()) == sorted(p.stem for p in (ROOT / "tasks").glob("*.yaml"))


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "tasks").glob("*.yaml")))
def test_the_example_is_the_file(name):
    assert excerpts()[name] == (ROOT / "tasks" / f"{name}.yaml").read_text()
