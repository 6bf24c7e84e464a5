"""The on-disk caches of short commands (iterplan_compiler/cache.py): a hit is exactly the work's
result, a change of input misses, a damaged entry is ignored, and bad input is never cached."""

from __future__ import annotations

import pytest

from iterplan_compiler.errors import TaskError
from iterplan_compiler.fsp import parser, trees
from iterplan_compiler.schema_messages import check_schema
from iterplan_compiler.yamlsource import load_yaml_text

SPEC = """P = (a -> b -> P).
||S = (P).
"""
SCHEMA = {"type": "object", "properties": {"speed": {"type": "number", "exclusiveMinimum": 0}},
          "required": ["speed"]}


@pytest.fixture(autouse=True)
def own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("ITERPLAN_NO_CACHE", raising=False)
    return tmp_path / "cache" / "iterplan"


def cached_trees(folder):
    return sorted((folder / "fsp-trees").iterdir()) if (folder / "fsp-trees").exists() else []


def test_a_spec_parsed_again_comes_from_the_cache_and_equals_a_fresh_parse(own_cache, monkeypatch):
    first = parser.parse(SPEC)
    assert len(cached_trees(own_cache)) == 1
    monkeypatch.setattr(parser, "_parser", lambda: pytest.fail("parsed again"))
    assert parser.parse(SPEC) == first


def test_another_text_misses(own_cache):
    parser.parse(SPEC)
    parser.parse(SPEC.replace("b ->", "c ->"))
    assert len(cached_trees(own_cache)) == 2


def test_a_damaged_entry_is_parsed_again(own_cache):
    good = parser.parse(SPEC)
    (entry,) = cached_trees(own_cache)
    entry.write_bytes(b"not a pickle")
    assert parser.parse(SPEC) == good


def test_syntax_errors_are_never_cached(own_cache):
    from iterplan_compiler.fsp.errors import FspError

    for _ in range(2):
        with pytest.raises(FspError):
            parser.parse("P = (a -> .")
    assert cached_trees(own_cache) == []


def test_no_cache_when_turned_off(own_cache, monkeypatch):
    monkeypatch.setenv("ITERPLAN_NO_CACHE", "1")
    parser.parse(SPEC)
    assert cached_trees(own_cache) == []
    assert trees.load(trees.key(SPEC, parser._grammar_key())) is None


def test_only_valid_documents_are_remembered(own_cache):
    good = load_yaml_text("speed: 17\n", "t.yaml")
    check_schema(good, SCHEMA, good.data, ())
    assert len(list((own_cache / "schema-valid").iterdir())) == 1
    bad = load_yaml_text("speed: -3\n", "t.yaml")
    for _ in range(2):   # refused each time, with its location, never from the cache
        with pytest.raises(TaskError, match="t.yaml:1:8"):
            check_schema(bad, SCHEMA, bad.data, ())
    assert len(list((own_cache / "schema-valid").iterdir())) == 1
